#include "report/output_dir.hpp"

#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>

#include <fstream>
#include <stdexcept>
#include <system_error>

#include "core/error.hpp"

namespace flgrip::report {
namespace fs = std::filesystem;

namespace {
// Staging directories of runs that were killed (their pid is gone) are removed.
void remove_stale_staging(const fs::path& parent, const std::string& prefix) {
  std::error_code ec;
  for (const fs::directory_entry& entry : fs::directory_iterator(parent, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(prefix, 0) != 0) continue;
    const long pid = std::strtol(name.c_str() + prefix.size(), nullptr, 10);
    if (pid > 0 && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) fs::remove_all(entry.path(), ec);
  }
}
}  // namespace

OutputDir::OutputDir(fs::path final_dir) : final_(std::move(final_dir)) {
  if (final_.filename().empty()) final_ = final_.parent_path();  // "dir/" -> "dir"
  const fs::path parent = final_.has_parent_path() ? final_.parent_path() : fs::path(".");
  std::error_code ec;
  if (fs::exists(final_, ec) && !fs::is_directory(final_, ec))
    throw InputError(std::string("output dir ") + final_.string() + ": exists and is not a directory");
  fs::create_directories(parent, ec);
  if (ec)
    throw InputError(std::string("output dir ") + final_.string() + ": cannot create parent " + parent.string() +
                     ": " + ec.message());
  const std::string prefix = std::string(".") + final_.filename().string() + ".staging-";
  staging_ = parent / (prefix + std::to_string(::getpid()));
  remove_stale_staging(parent, prefix);
  fs::remove_all(staging_, ec);
  fs::create_directory(staging_, ec);
  if (ec)
    throw InputError(std::string("output dir ") + final_.string() + ": cannot write in " + parent.string() + ": " +
                     ec.message());
}

OutputDir::~OutputDir() {
  if (!committed_) {
    std::error_code ec;
    fs::remove_all(staging_, ec);
  }
}

void OutputDir::write(std::string_view name, std::string_view content) const {
  const fs::path p = path(name);
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(content.data(), static_cast<std::streamsize>(content.size()));
  out.close();
  if (!out) throw std::runtime_error("cannot write " + p.string());
}

void OutputDir::commit() {
  std::error_code ec;
  fs::path old;
  if (fs::exists(final_, ec)) {
    old = final_.parent_path() / (std::string(".") + final_.filename().string() + ".old-" + std::to_string(::getpid()));
    fs::remove_all(old, ec);
    fs::rename(final_, old, ec);
    if (ec) throw std::runtime_error("cannot move aside " + final_.string() + ": " + ec.message());
  }
  fs::rename(staging_, final_, ec);
  if (ec) {
    if (!old.empty()) fs::rename(old, final_, ec);
    throw std::runtime_error("cannot rename " + staging_.string() + " to " + final_.string());
  }
  committed_ = true;
  if (!old.empty()) fs::remove_all(old, ec);
}

}  // namespace flgrip::report
