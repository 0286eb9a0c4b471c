#include "flgrip/cli/study_work.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <system_error>

#include "flgrip/core/error.hpp"

namespace flgrip::cli {
namespace {

namespace fs = std::filesystem;

constexpr const char* kKeyFile = "study.key";

std::string key_text(std::uint64_t key) {
  char text[64];
  std::snprintf(text, sizeof text, "flgrip study work folder\nkey %016llx\n", static_cast<unsigned long long>(key));
  return text;
}

// The contents of `name` in the folder `dir_fd`, never through a symlink; nullopt when absent.
std::optional<std::string> read_at(int dir_fd, const std::string& name) {
  const int fd = ::openat(dir_fd, name.c_str(), O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) return std::nullopt;
  std::string text;
  char buffer[256];
  for (ssize_t n; (n = ::read(fd, buffer, sizeof buffer)) > 0 && text.size() < 4096;) text.append(buffer, static_cast<std::size_t>(n));
  ::close(fd);
  return text;
}

// Writes `name` in `dir_fd` atomically: a temporary file (never through a symlink), fsynced, renamed.
void write_at(int dir_fd, const fs::path& dir, const std::string& name, const std::string& text) {
  const std::string tmp = name + ".tmp";
  ::unlinkat(dir_fd, tmp.c_str(), 0);
  const int fd = ::openat(dir_fd, tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  bool ok = fd >= 0 && ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()) && ::fsync(fd) == 0;
  if (fd >= 0) ok = ::close(fd) == 0 && ok;
  ok = ok && ::renameat(dir_fd, tmp.c_str(), dir_fd, name.c_str()) == 0 && ::fsync(dir_fd) == 0;
  if (!ok) throw std::runtime_error("cannot write " + (dir / name).string() + ": " + std::strerror(errno));
}

bool bookkeeping(const std::string& name) {
  const auto ends_with = [&](const char* suffix) {
    const std::size_t n = std::strlen(suffix);
    return name.size() >= n && name.compare(name.size() - n, n, suffix) == 0;
  };
  return name.empty() || name[0] == '.' || name.rfind(kKeyFile, 0) == 0 || ends_with(".done") || ends_with(".done.tmp");
}

void place(const fs::path& from, const fs::path& to) {
  const fs::file_status st = fs::symlink_status(from);
  if (fs::is_directory(st)) {
    fs::create_directory(to);
    for (const fs::directory_entry& e : fs::directory_iterator(from)) place(e.path(), to / e.path().filename());
    return;
  }
  if (!fs::is_regular_file(st)) return;  // symlinks and the rest: never followed, never placed
  std::error_code ec;
  fs::create_hard_link(from, to, ec);
  if (ec) fs::copy_file(from, to);  // a filesystem without hard links
}

}  // namespace

StudyWork::StudyWork(const fs::path& final_dir, std::uint64_t key)
    : path_(final_dir.parent_path() / std::string(".").append(final_dir.filename().string()).append(".work")) {
  const std::string where = "output dir " + final_dir.string() + ": work folder " + path_.string();
  std::error_code ec;
  const bool created = fs::create_directory(path_, ec);  // mkdir: fails on anything already there
  const std::error_code made = ec;
  const fs::file_status st = fs::symlink_status(path_, ec);
  if (!fs::exists(st)) throw InputError(where + ": cannot create: " + made.message());
  if (fs::is_symlink(st) || !fs::is_directory(st))
    throw InputError(where + ": is a symbolic link or not a directory; refusing to use it");
  fd_ = ::open(path_.c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  if (fd_ < 0) throw InputError(where + ": cannot open: " + std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd_);
    fd_ = -1;
    throw InputError(where + ": another flgrip study is running into it (locked)");
  }
  const std::string expected = key_text(key);
  if (const std::optional<std::string> found = read_at(fd_, kKeyFile)) {
    if (*found != expected) {
      ::close(fd_);
      fd_ = -1;
      throw InputError(where + ": holds the unfinished work of another configuration (or flgrip version) of this "
                       "output; rerun that configuration to finish it, or delete the work folder to start afresh");
    }
    resumed_ = true;
    return;
  }
  // No key: a folder this run just made, or one a run was killed in before it wrote the key.
  if (!created)
    for (const fs::directory_entry& e : fs::directory_iterator(path_)) {
      if (e.path().filename().string().rfind(kKeyFile, 0) == 0) continue;
      ::close(fd_);
      fd_ = -1;
      throw InputError(where + ": exists and is not a flgrip study work folder; refusing to use it");
    }
  write_at(fd_, path_, kKeyFile, expected);
}

StudyWork::~StudyWork() {
  if (discard_ && !removed_) remove();
  if (fd_ >= 0) ::close(fd_);
}

std::optional<int> StudyWork::done(const std::string& name) const {
  const std::optional<std::string> text = read_at(fd_, name + ".done");
  int code = -1;
  char end = 0;
  if (!text || std::sscanf(text->c_str(), "exit %d%c", &code, &end) != 2 || end != '\n') return std::nullopt;
  std::error_code ec;
  if (!fs::is_directory(fs::symlink_status(path_ / name, ec))) return std::nullopt;
  return code;
}

void StudyWork::mark_done(const std::string& name, int code) {
  write_at(fd_, path_, name + ".done", "exit " + std::to_string(code) + "\n");
}

void StudyWork::export_to(const fs::path& destination) const {
  for (const fs::directory_entry& e : fs::directory_iterator(path_)) {
    const std::string name = e.path().filename().string();
    if (!bookkeeping(name)) place(e.path(), destination / name);
  }
}

void StudyWork::remove() {
  std::error_code ec;
  fs::remove_all(path_, ec);  // removes links, never what they point to
  removed_ = true;
}

}  // namespace flgrip::cli
