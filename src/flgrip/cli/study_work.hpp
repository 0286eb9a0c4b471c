#pragma once
// The work folder of `flgrip study` (docs/study.md, "Interrupted runs"): `.<name>.work` next to the
// final folder, bound to one resolved configuration, locked against a concurrent run, that survives
// a kill. Each stage runs into its own folder in it and is marked done (a marker written and renamed
// into place after the stage's own atomic commit); a rerun of the same command keeps the stages
// marked done and resumes the others from their checkpoints, which live in the work folder too.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>

namespace flgrip::cli {

class StudyWork {
 public:
  /// Creates, or adopts after a killed or interrupted run, the work folder of the output `final_dir`
  /// for the study identified by `key`, and locks it. Throws InputError naming the folder when it
  /// is a symbolic link or not a directory, is not flgrip's, belongs to another configuration, or
  /// is locked by a running study; std::runtime_error on I/O errors.
  StudyWork(const std::filesystem::path& final_dir, std::uint64_t key);
  /// Releases the lock; removes the folder only after discard(). A kill, Ctrl-C or an error leaves
  /// it for the same command to resume.
  ~StudyWork();
  StudyWork(const StudyWork&) = delete;
  StudyWork& operator=(const StudyWork&) = delete;

  const std::filesystem::path& path() const { return path_; }
  bool resumed() const { return resumed_; }  ///< the folder was there, of this configuration

  /// The exit code that stage `name` finished with in an earlier run, when it is marked done.
  std::optional<int> done(const std::string& name) const;
  /// Marks stage `name` (its folder complete) done with its exit code.
  void mark_done(const std::string& name, int code);

  /// Places the study's results (every entry but the folder's bookkeeping and hidden entries) into
  /// `destination`: files as hard links (copies where links fail), as they are (the stages wrote
  /// the final folder's names into them). Symbolic links are skipped.
  void export_to(const std::filesystem::path& destination) const;

  /// The folder is of no use to a rerun (a stage refused its input: the study must change): it
  /// goes when this object does.
  void discard() { discard_ = true; }
  /// Deletes the folder (after the commit).
  void remove();

 private:
  std::filesystem::path path_;
  int fd_ = -1;
  bool resumed_ = false, discard_ = false, removed_ = false;
};

}  // namespace flgrip::cli
