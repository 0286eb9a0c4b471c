#pragma once
// Atomic output directories that flgrip owns: files are written into a hidden sibling staging
// directory and the whole directory is renamed into place by commit(). A crash, Ctrl-C or error
// before commit() leaves the previous results untouched and no half-written files under the final
// name. Every committed folder holds a marker (kResultMarker) that says who made it; an existing
// folder is replaced only if it is empty or its marker names the same study file or the same
// configuration (docs/architecture.md, "Outputs"). Anything else is refused with InputError.
#include <filesystem>
#include <string>
#include <string_view>

namespace flgrip::report {

/// The marker file of every folder flgrip commits (JSON, no absolute path in it).
inline constexpr const char* kResultMarker = ".flgrip-result";

/// Who makes an output folder: written into its marker, compared with an existing folder's.
struct OutputOwner {
  std::string command;        ///< the subcommand, e.g. "simulate"
  std::string study;          ///< the study name
  std::string configuration;  ///< hash (hex) of the resolved configuration
  std::string study_file;     ///< hash (hex) of the study file's canonical path
};

class OutputDir {
 public:
  /// Checks that `final_dir` may be written (not '', '.', '..' or a path ending in them, not a
  /// symbolic link, not a file; if it exists, empty or made by `owner`'s study file or
  /// configuration), then creates the staging directory next to it (creating parents). Throws
  /// InputError naming the directory and the rule otherwise, or when it cannot be created.
  OutputDir(std::filesystem::path final_dir, OutputOwner owner);
  ~OutputDir();  ///< removes the staging directory unless committed
  OutputDir(const OutputDir&) = delete;
  OutputDir& operator=(const OutputDir&) = delete;

  /// Path of `name` inside the staging directory.
  std::filesystem::path path(std::string_view name) const { return staging_ / std::string(name); }
  const std::filesystem::path& staging() const { return staging_; }
  const std::filesystem::path& final_dir() const { return final_; }

  /// Writes `content` to `name` in the staging directory without following a symbolic link;
  /// throws std::runtime_error on failure.
  void write(std::string_view name, std::string_view content) const;

  /// Writes the marker and replaces final_dir with the staging directory (the old one is removed
  /// after the rename). Checks the target again first: if it changed meanwhile into something
  /// flgrip may not replace, throws InputError and replaces nothing.
  void commit();

 private:
  std::filesystem::path final_, staging_;
  OutputOwner owner_;
  bool committed_ = false;
};

/// Writes `content` to `path` (created or truncated) without following a symbolic link at its last
/// component; throws std::runtime_error naming the file on failure.
void write_file_nofollow(const std::filesystem::path& path, std::string_view content);

/// Why the existing `dir` may not be replaced by `owner`'s result, or "" if it may (it is empty or
/// its marker names the same study file or configuration). `dir` must not be a symbolic link.
std::string replace_refusal(const std::filesystem::path& dir, const OutputOwner& owner);

}  // namespace flgrip::report
