#pragma once
// Atomic output directories: files are written into a hidden sibling staging directory and the
// whole directory is renamed into place by commit(). A crash, Ctrl-C or error before commit()
// leaves the previous results untouched and no half-written files under the final name.
#include <filesystem>
#include <string>
#include <string_view>

namespace flgrip::report {

class OutputDir {
 public:
  /// Creates the staging directory next to `final_dir` (creating parents). Throws InputError
  /// naming the directory when it cannot be created or written.
  explicit OutputDir(std::filesystem::path final_dir);
  ~OutputDir();  ///< removes the staging directory unless committed
  OutputDir(const OutputDir&) = delete;
  OutputDir& operator=(const OutputDir&) = delete;

  /// Path of `name` inside the staging directory.
  std::filesystem::path path(std::string_view name) const { return staging_ / std::string(name); }
  const std::filesystem::path& staging() const { return staging_; }
  const std::filesystem::path& final_dir() const { return final_; }

  /// Writes `content` to `name` in the staging directory; throws std::runtime_error on failure.
  void write(std::string_view name, std::string_view content) const;

  /// Replaces final_dir with the staging directory (the old one is removed after the rename).
  void commit();

 private:
  std::filesystem::path final_, staging_;
  bool committed_ = false;
};

}  // namespace flgrip::report
