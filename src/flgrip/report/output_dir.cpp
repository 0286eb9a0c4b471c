#include "flgrip/report/output_dir.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <system_error>

#include "flgrip/core/error.hpp"
#include "flgrip/core/version.hpp"

namespace flgrip::report {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Inside a staging folder: says that flgrip made it (only such folders are ever removed as stale).
constexpr const char* kStagingMarker = ".flgrip-staging";
constexpr std::size_t kMaxMarkerBytes = 64 * 1024;

// How a path is named in messages: as given ('' for the empty path).
std::string shown(const fs::path& p) { return p.empty() ? std::string("''") : p.string(); }

const char* kHowToProceed = "give another --out (or [output] dir), or move or remove the folder yourself";

// The kind of what stands at `p` without following a link: 0 nothing, else its st_mode.
mode_t lstat_mode(const fs::path& p) {
  struct stat st {};
  return ::lstat(p.c_str(), &st) == 0 ? st.st_mode : 0;
}

// The contents of `name` in the open folder `dir_fd`, a regular file (not a link) of at most
// `max_bytes`; nullopt-like empty result with ok = false otherwise.
bool read_regular_at(int dir_fd, const char* name, std::size_t max_bytes, std::string& text) {
  const int fd = ::openat(dir_fd, name, O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return false;
  struct stat st {};
  bool ok = ::fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && static_cast<std::size_t>(st.st_size) <= max_bytes;
  text.clear();
  char buffer[4096];
  while (ok) {
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      ok = n == 0;
      break;
    }
    text.append(buffer, static_cast<std::size_t>(n));
    ok = text.size() <= max_bytes;
  }
  ::close(fd);
  return ok;
}

bool all_digits(const std::string& s) {
  if (s.empty()) return false;
  for (char c : s)
    if (c < '0' || c > '9') return false;
  return true;
}

// A staging folder of flgrip: a real folder (not a link) holding the staging marker.
bool is_own_staging(const fs::path& p) {
  if (!S_ISDIR(lstat_mode(p))) return false;
  return S_ISREG(lstat_mode(p / kStagingMarker));
}

// Staging directories of runs that were killed (their pid is gone) are removed: only folders named
// PREFIX<pid> that flgrip marked as its staging, never a link or anything else.
void remove_stale_staging(const fs::path& parent, const std::string& prefix) {
  std::error_code ec;
  for (const fs::directory_entry& entry : fs::directory_iterator(parent, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(prefix, 0) != 0 || !all_digits(name.substr(prefix.size()))) continue;
    const long pid = std::strtol(name.c_str() + prefix.size(), nullptr, 10);
    if (pid <= 0 || pid == ::getpid() || ::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;
    std::error_code remove_ec;
    if (is_own_staging(entry.path())) fs::remove_all(entry.path(), remove_ec);  // remove_all does not follow links
  }
}

std::string owner_json(const OutputOwner& o) {
  const json j = {{"flgrip_version", std::string(version())},
                  {"command", o.command},
                  {"study", o.study},
                  {"configuration_hash", o.configuration},
                  {"study_file_hash", o.study_file}};
  return j.dump(2, ' ', false, json::error_handler_t::replace) + "\n";
}

}  // namespace

void write_file_nofollow(const fs::path& p, std::string_view content) {
  const int fd = ::open(p.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error("cannot write " + p.string() + ": " + std::strerror(errno));
  std::size_t done = 0;
  while (done < content.size()) {
    const ssize_t n = ::write(fd, content.data() + done, content.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int error = errno;
      ::close(fd);
      throw std::runtime_error("cannot write " + p.string() + ": " + std::strerror(error));
    }
    done += static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0) throw std::runtime_error("cannot write " + p.string() + ": " + std::strerror(errno));
}

std::string replace_refusal(const fs::path& dir, const OutputOwner& owner) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) return std::string("cannot be read: ") + std::strerror(errno);
  const int listing_fd = ::dup(fd);
  DIR* listing = listing_fd < 0 ? nullptr : ::fdopendir(listing_fd);
  if (listing == nullptr) {
    ::close(fd);
    if (listing_fd >= 0) ::close(listing_fd);
    return "cannot be listed";
  }
  bool empty = true, marked = false;
  while (const dirent* e = ::readdir(listing)) {
    const std::string name = e->d_name;
    if (name == "." || name == "..") continue;
    empty = false;
    marked = marked || name == kResultMarker;
  }
  ::closedir(listing);
  std::string text;
  const bool read = marked && read_regular_at(fd, kResultMarker, kMaxMarkerBytes, text);
  ::close(fd);
  if (empty) return "";
  if (!marked)
    return std::string("exists, is not empty and holds no ") + kResultMarker +
           " marker: flgrip replaces only a folder it made; " + kHowToProceed;
  json marker;
  try {
    if (!read) throw std::runtime_error("not a regular file");
    marker = json::parse(text);
    if (!marker.is_object()) throw std::runtime_error("not an object");
  } catch (const std::exception&) {
    return std::string("holds an unreadable ") + kResultMarker + " marker: flgrip replaces only a folder it made; " +
           kHowToProceed;
  }
  const auto field = [&](const char* key) {
    return marker.contains(key) && marker[key].is_string() ? marker[key].get<std::string>() : std::string();
  };
  if ((!owner.study_file.empty() && field("study_file_hash") == owner.study_file) ||
      (!owner.configuration.empty() && field("configuration_hash") == owner.configuration))
    return "";
  // The name as JSON (quoted, escaped): the message stays on one line whatever the marker holds.
  return "holds the result of study " + json(field("study")).dump(-1, ' ', false, json::error_handler_t::replace) +
         " (flgrip " + json(field("command")).dump(-1, ' ', false, json::error_handler_t::replace) +
         ") made by another study file with another configuration: flgrip replaces a result folder only for the "
         "study file or the configuration that made it; " + kHowToProceed;
}

OutputDir::OutputDir(fs::path final_dir, OutputOwner owner) : final_(std::move(final_dir)), owner_(std::move(owner)) {
  const std::string given = shown(final_);
  const auto refuse = [&](const std::string& rule) { throw InputError("output dir " + given + ": " + rule); };
  if (final_.empty()) refuse("must name a folder");
  std::string text = final_.string();
  while (text.size() > 1 && text.back() == '/') text.pop_back();  // "dir/" -> "dir"
  const std::string last = text.substr(text.rfind('/') == std::string::npos ? 0 : text.rfind('/') + 1);
  if (text == "/" || last.empty()) refuse("is the root folder: name a folder for the results");
  if (last == "." || last == "..")
    refuse("ends in '" + last + "': name the result folder itself (e.g. results/NAME), not the current or a parent folder");
  final_ = text;
  const mode_t mode = lstat_mode(final_);
  if (S_ISLNK(mode))
    refuse("is a symbolic link: flgrip does not write through a link at the last component of an output folder "
           "(folders above it may be links); give the folder it points to, or another --out");
  if (mode != 0 && !S_ISDIR(mode)) refuse("exists and is not a directory");
  if (mode != 0)
    if (const std::string why = replace_refusal(final_, owner_); !why.empty()) refuse(why);

  const fs::path parent = final_.has_parent_path() ? final_.parent_path() : fs::path(".");
  std::error_code ec;
  fs::create_directories(parent, ec);
  if (ec) refuse("cannot create parent " + parent.string() + ": " + ec.message());
  const std::string prefix = std::string(".") + final_.filename().string() + ".staging-";
  staging_ = parent / (prefix + std::to_string(::getpid()));
  remove_stale_staging(parent, prefix);
  if (lstat_mode(staging_) != 0) {  // left by an earlier process with this pid
    if (!is_own_staging(staging_)) refuse("cannot stage: " + staging_.string() + " exists and was not made by flgrip");
    fs::remove_all(staging_, ec);
  }
  if (::mkdir(staging_.c_str(), 0755) != 0) refuse("cannot write in " + parent.string() + ": " + std::strerror(errno));
  try {
    write_file_nofollow(staging_ / kStagingMarker, "");
  } catch (const std::exception& e) {
    fs::remove_all(staging_, ec);
    refuse(std::string("cannot write in ") + parent.string() + ": " + e.what());
  }
}

OutputDir::~OutputDir() {
  if (!committed_ && S_ISDIR(lstat_mode(staging_))) {  // the folder this object made (a link is left alone)
    std::error_code ec;
    fs::remove_all(staging_, ec);
  }
}

void OutputDir::write(std::string_view name, std::string_view content) const { write_file_nofollow(path(name), content); }

void OutputDir::commit() {
  const auto refuse = [&](const std::string& rule) {
    throw InputError("output dir " + final_.string() + ": changed while flgrip ran and " + rule +
                     " (nothing was replaced)");
  };
  // The target again: it may have changed since the run started.
  const auto check = [&](const fs::path& dir) {
    const mode_t mode = lstat_mode(dir);
    if (S_ISLNK(mode)) refuse("is now a symbolic link");
    if (mode != 0 && !S_ISDIR(mode)) refuse("is now not a directory");
    if (mode != 0)
      if (const std::string why = replace_refusal(dir, owner_); !why.empty()) refuse(why);
    return mode != 0;
  };
  const bool exists = check(final_);
  std::error_code ec;
  fs::remove(staging_ / kStagingMarker, ec);
  const int fd = ::open((staging_ / kResultMarker).c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error("cannot write " + (staging_ / kResultMarker).string() + ": " + std::strerror(errno));
  ::close(fd);
  write_file_nofollow(staging_ / kResultMarker, owner_json(owner_));
  fs::path old;
  if (exists) {
    old = final_.parent_path() / (std::string(".") + final_.filename().string() + ".old-" + std::to_string(::getpid()));
    if (S_ISDIR(lstat_mode(old))) fs::remove_all(old, ec);  // a leftover of an earlier process with this pid
    if (::rename(final_.c_str(), old.c_str()) != 0)
      throw std::runtime_error("cannot move aside " + final_.string() + ": " + std::strerror(errno));
    // What was moved aside is what was checked (not swapped in between): else put it back.
    const mode_t mode = lstat_mode(old);
    const std::string why = S_ISDIR(mode) ? replace_refusal(old, owner_) : std::string("is not a directory");
    if (!why.empty()) {
      ::rename(old.c_str(), final_.c_str());
      refuse(why);
    }
  }
  if (::rename(staging_.c_str(), final_.c_str()) != 0) {
    const int error = errno;
    if (!old.empty()) ::rename(old.c_str(), final_.c_str());
    throw std::runtime_error("cannot rename " + staging_.string() + " to " + final_.string() + ": " + std::strerror(error));
  }
  committed_ = true;
  if (!old.empty()) fs::remove_all(old, ec);
}

}  // namespace flgrip::report
