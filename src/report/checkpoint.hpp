#pragma once
// Checkpoints of long Monte-Carlo campaigns: after every completed chunk the chunk's samples are
// appended as fixed-size binary records to a hidden file next to the output directory. A run
// interrupted at any point (even kill -9) and restarted with the same configuration resumes after
// the last complete chunk; since every sample is deterministic, the result is identical to an
// uninterrupted run. A torn last record (killed mid-write) is ignored.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>

#include "robust/campaign.hpp"

namespace flgrip::report {

class CampaignCheckpoint {
 public:
  /// Opens (or creates) the checkpoint `path` for a campaign identified by `key` (a hash of its
  /// resolved configuration) with `samples` samples of `dimensions` parameters. A file with another
  /// key, size or version is discarded. Throws std::runtime_error if the file cannot be written.
  CampaignCheckpoint(std::filesystem::path path, std::uint64_t key, std::size_t samples, int dimensions);
  ~CampaignCheckpoint();
  CampaignCheckpoint(const CampaignCheckpoint&) = delete;
  CampaignCheckpoint& operator=(const CampaignCheckpoint&) = delete;

  /// Reads the completed samples into campaign.samples[0, n) and returns n.
  std::size_t load(robust::Campaign& campaign);
  /// Appends samples [first, first + count) and flushes them to the disk.
  void append(const robust::Campaign& campaign, std::size_t first, std::size_t count);
  /// Deletes the file (after the results are committed).
  void remove();

  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  std::FILE* file_ = nullptr;
  std::size_t samples_ = 0;
  int dimensions_ = 0;
  std::size_t record_bytes_ = 0;
};

/// A 64-bit hash of `text` (FNV-1a, then mixed), for checkpoint keys.
std::uint64_t hash_text(const std::string& text);

}  // namespace flgrip::report
