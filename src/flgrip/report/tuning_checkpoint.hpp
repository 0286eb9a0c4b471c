#pragma once
// The checkpoint of a tuning run: every evaluation the optimizer asked for (its kind, the design
// vector x and the values it got back: objective, limits, gradients), appended as one checksummed
// record per evaluation. A restarted run of the same configuration re-runs the optimizer from the
// start and answers its requests from the records while they match bit for bit, so it follows the
// interrupted run's path without simulating and then goes on live (docs/tuning.md, "Resuming").
#include <cstdint>
#include <filesystem>
#include <vector>

#include "flgrip/tune/tuning.hpp"

namespace flgrip::report {

class TuningCheckpoint final : public tune::EvaluationJournal {
 public:
  /// Opens or creates the checkpoint `path` of the tuning identified by `key` (a hash of its
  /// resolved configuration) and reads its records. Never follows a symlink at `path`; locks the
  /// file against a concurrent run. Throws InputError naming the file when it is not a tuning
  /// checkpoint, belongs to another configuration or is locked, std::runtime_error on I/O errors.
  /// A torn last record (killed mid-write) or a corrupt one (bad checksum) is dropped with all that
  /// follows it, and will be recomputed.
  TuningCheckpoint(std::filesystem::path path, std::uint64_t key);
  ~TuningCheckpoint() override;
  TuningCheckpoint(const TuningCheckpoint&) = delete;
  TuningCheckpoint& operator=(const TuningCheckpoint&) = delete;

  const std::vector<double>* replay(Kind kind, const std::vector<double>& x) override;
  /// Appends with one write(2) (a kill -9 loses nothing written); fsyncs at most twice a second.
  void record(Kind kind, const std::vector<double>& x, const std::vector<double>& values) override;

  std::size_t loaded() const { return records_.size(); }      ///< records read at opening
  bool dropped_corrupt() const { return corrupt_; }           ///< a bad checksum was found
  std::size_t replayed() const { return replayed_; }          ///< requests answered so far
  std::size_t recorded() const { return recorded_; }          ///< live evaluations appended
  /// Deletes the file (after the results are committed).
  void remove();
  const std::filesystem::path& path() const { return path_; }

 private:
  struct Record {
    Kind kind;
    std::vector<double> x, values;
    long long offset;  // where the record starts in the file
  };
  void truncate(long long size);
  std::filesystem::path path_;
  int fd_ = -1;
  std::vector<Record> records_;
  std::size_t next_ = 0, replayed_ = 0, recorded_ = 0;
  bool diverged_ = false, corrupt_ = false;
  long long size_ = 0;
  double last_sync_ = 0.0;
};

}  // namespace flgrip::report
