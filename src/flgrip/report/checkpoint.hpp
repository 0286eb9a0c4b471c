#pragma once
// Checkpoints of long Monte-Carlo campaigns: after every completed chunk the chunk's samples are
// appended as fixed-size binary records, each with a CRC-32 of its bytes and index, to a hidden
// file next to the output directory. A run interrupted at any point (even kill -9) and restarted
// with the same configuration resumes after the last complete chunk; since every sample is
// deterministic, the result is identical to an uninterrupted run. A torn last record (killed
// mid-write) is ignored; a record with a bad checksum is reported by load() for recomputation.
// The file is bound to one configuration (its key), never followed if it is a symbolic link, and
// locked (flock) while a run uses it.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "flgrip/robust/campaign.hpp"

namespace flgrip::report {

class CampaignCheckpoint {
 public:
  /// Opens (or creates) the checkpoint `path` for a campaign identified by `key` (a hash of its
  /// resolved configuration and of the flgrip version) with `samples` samples of `dimensions`
  /// parameters, and locks it. Throws InputError naming the file when it is a symbolic link or not
  /// a regular file, when another run holds its lock, or when it belongs to another configuration
  /// (another key, sample count, dimension or format); std::runtime_error if it cannot be written.
  CampaignCheckpoint(std::filesystem::path path, std::uint64_t key, std::size_t samples, int dimensions);
  ~CampaignCheckpoint();  ///< closes the file (which releases the lock)
  CampaignCheckpoint(const CampaignCheckpoint&) = delete;
  CampaignCheckpoint& operator=(const CampaignCheckpoint&) = delete;

  /// Reads the completed samples into campaign.samples[0, n) and returns n. A record whose checksum
  /// fails (e.g. zero-filled) is not used: its index is listed in corrupt(), to be recomputed and
  /// rewritten with rewrite().
  std::size_t load(robust::Campaign& campaign);
  /// Indices of the records load() found corrupt, ascending.
  const std::vector<std::size_t>& corrupt() const { return corrupt_; }
  /// Overwrites the records [first, first + count) (already in the file) and flushes them.
  void rewrite(const robust::Campaign& campaign, std::size_t first, std::size_t count);
  /// Appends samples [first, first + count) and flushes them to the disk.
  void append(const robust::Campaign& campaign, std::size_t first, std::size_t count);
  /// Deletes the file (after the results are committed) and releases the lock.
  void remove();

  const std::filesystem::path& path() const { return path_; }

 private:
  void write_records(const robust::Campaign& campaign, std::size_t first, std::size_t count);

  std::filesystem::path path_;
  int fd_ = -1;
  std::size_t samples_ = 0;
  int dimensions_ = 0;
  std::size_t record_bytes_ = 0;  ///< the doubles of a sample and its checksum
  std::size_t records_ = 0;       ///< records in the file
  std::vector<std::size_t> corrupt_;
};

/// A 64-bit hash of `text` (FNV-1a, then mixed), for checkpoint keys.
std::uint64_t hash_text(const std::string& text);

}  // namespace flgrip::report
