#include "flgrip/report/tuning_checkpoint.hpp"

#include <boost/crc.hpp>

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <stdexcept>
#include <string>

#include "flgrip/core/error.hpp"

namespace flgrip::report {
namespace {

constexpr char kMagic[8] = {'F', 'L', 'G', 'T', 'U', 'N', 'E', '2'};  // 2: CRC-32 records
constexpr std::size_t kHeaderBytes = 16;  // magic, key
struct RecordHeader {
  std::uint32_t kind, nx, nv, zero;
  std::uint64_t checksum;
};
constexpr std::uint32_t kMaxX = 64, kMaxValues = 1u << 22;

// CRC-32 (Boost.CRC, as the campaign checkpoint's records) of the record's fields and payload.
std::uint64_t checksum(const RecordHeader& h, const double* payload) {
  const std::uint32_t fields[4] = {h.kind, h.nx, h.nv, h.zero};
  boost::crc_32_type crc;
  crc.process_bytes(fields, sizeof fields);
  crc.process_bytes(payload, sizeof(double) * (h.nx + h.nv));
  return crc.checksum();
}

void write_all(int fd, const void* data, std::size_t bytes, const std::filesystem::path& path) {
  const char* p = static_cast<const char*>(data);
  while (bytes > 0) {
    const ssize_t n = ::write(fd, p, bytes);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw std::runtime_error("cannot write checkpoint " + path.string() + ": " + std::strerror(errno));
    p += n;
    bytes -= static_cast<std::size_t>(n);
  }
}

std::string hex(std::uint64_t v) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(v));
  return text;
}

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

TuningCheckpoint::TuningCheckpoint(std::filesystem::path path, std::uint64_t key) : path_(std::move(path)) {
  const std::string where = "checkpoint " + path_.string();
  fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    if (errno == ELOOP) throw InputError(where + ": is a symbolic link; flgrip does not write through one");
    throw std::runtime_error("cannot open " + where + ": " + std::strerror(errno));
  }
  struct stat st {};
  if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd_);
    fd_ = -1;
    throw InputError(where + ": is not a regular file");
  }
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd_);
    fd_ = -1;
    throw InputError(where + ": another flgrip run is using it (locked)");
  }
  std::vector<char> bytes(static_cast<std::size_t>(st.st_size));
  std::size_t got = 0;
  while (got < bytes.size()) {
    const ssize_t n = ::pread(fd_, bytes.data() + got, bytes.size() - got, static_cast<off_t>(got));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    got += static_cast<std::size_t>(n);
  }
  bytes.resize(got);
  char header[kHeaderBytes];
  std::memcpy(header, kMagic, sizeof kMagic);
  std::memcpy(header + sizeof kMagic, &key, sizeof key);
  const bool ours_prefix = bytes.empty() || std::memcmp(bytes.data(), kMagic, std::min(bytes.size(), sizeof kMagic)) == 0;
  if (bytes.size() < kHeaderBytes) {
    // Empty, or torn while its header was written: (re)start it. Anything else is not ours.
    if (!ours_prefix) {
      ::close(fd_);
      fd_ = -1;
      throw InputError(where + ": is not a flgrip tuning checkpoint; refusing to overwrite it");
    }
    truncate(0);
    write_all(fd_, header, sizeof header, path_);
    size_ = kHeaderBytes;
    return;
  }
  if (!ours_prefix) {
    ::close(fd_);
    fd_ = -1;
    throw InputError(where + ": is not a flgrip tuning checkpoint; refusing to overwrite it");
  }
  std::uint64_t found = 0;
  std::memcpy(&found, bytes.data() + sizeof kMagic, sizeof found);
  if (found != key) {
    ::close(fd_);
    fd_ = -1;
    throw InputError(where + ": belongs to another configuration (key " + hex(found) + ", this run " + hex(key) +
                     "): rerun that configuration to finish it, or delete the file to start afresh");
  }
  std::size_t at = kHeaderBytes;
  while (at + sizeof(RecordHeader) <= bytes.size()) {
    RecordHeader h{};
    std::memcpy(&h, bytes.data() + at, sizeof h);
    const bool sane = h.kind >= simulation && h.kind <= smooth_gradient && h.nx >= 1 && h.nx <= kMaxX &&
                      h.nv <= kMaxValues && h.zero == 0;
    const std::size_t payload = sane ? sizeof(double) * (h.nx + h.nv) : 0;
    if (!sane || at + sizeof h + payload > bytes.size()) {
      corrupt_ = corrupt_ || !sane;  // a short last record is torn, not corrupt
      break;
    }
    std::vector<double> values(h.nx + h.nv);
    std::memcpy(values.data(), bytes.data() + at + sizeof h, payload);
    if (checksum(h, values.data()) != h.checksum) {
      corrupt_ = true;
      break;
    }
    Record r{static_cast<Kind>(h.kind), std::vector<double>(values.begin(), values.begin() + h.nx),
             std::vector<double>(values.begin() + h.nx, values.end()), static_cast<long long>(at)};
    records_.push_back(std::move(r));
    at += sizeof h + payload;
  }
  if (at != bytes.size()) truncate(static_cast<long long>(at));
  size_ = static_cast<long long>(at);
}

TuningCheckpoint::~TuningCheckpoint() {
  if (fd_ >= 0) ::close(fd_);
}

void TuningCheckpoint::truncate(long long size) {
  if (::ftruncate(fd_, static_cast<off_t>(size)) != 0 || ::lseek(fd_, static_cast<off_t>(size), SEEK_SET) < 0)
    throw std::runtime_error("cannot truncate checkpoint " + path_.string() + ": " + std::strerror(errno));
  size_ = size;
}

const std::vector<double>* TuningCheckpoint::replay(Kind kind, const std::vector<double>& x) {
  if (diverged_ || next_ >= records_.size()) return nullptr;
  const Record& r = records_[next_];
  if (r.kind == kind && r.x.size() == x.size() && std::memcmp(r.x.data(), x.data(), sizeof(double) * x.size()) == 0) {
    ++next_;
    ++replayed_;
    return &r.values;
  }
  // Another path than the recorded one (it cannot happen with a deterministic optimizer): the rest
  // of the record is of no use; live evaluations are appended from here on.
  diverged_ = true;
  truncate(r.offset);
  return nullptr;
}

void TuningCheckpoint::record(Kind kind, const std::vector<double>& x, const std::vector<double>& values) {
  FLGRIP_DEMAND(fd_ >= 0 && !x.empty() && x.size() <= kMaxX && values.size() <= kMaxValues);
  // Appending ends the replay: later requests are all live.
  if (!diverged_ && next_ < records_.size()) truncate(records_[next_].offset);
  diverged_ = true;
  RecordHeader h{static_cast<std::uint32_t>(kind), static_cast<std::uint32_t>(x.size()),
                 static_cast<std::uint32_t>(values.size()), 0, 0};
  std::vector<char> bytes(sizeof h + sizeof(double) * (x.size() + values.size()));
  std::memcpy(bytes.data() + sizeof h, x.data(), sizeof(double) * x.size());
  std::memcpy(bytes.data() + sizeof h + sizeof(double) * x.size(), values.data(), sizeof(double) * values.size());
  h.checksum = checksum(h, reinterpret_cast<const double*>(bytes.data() + sizeof h));
  std::memcpy(bytes.data(), &h, sizeof h);
  write_all(fd_, bytes.data(), bytes.size(), path_);
  size_ += static_cast<long long>(bytes.size());
  ++recorded_;
  const double t = now_s();
  if (t - last_sync_ >= 0.5) {  // durability against power loss; a kill -9 loses nothing written
    if (::fsync(fd_) != 0) throw std::runtime_error("cannot flush checkpoint " + path_.string() + ": " + std::strerror(errno));
    last_sync_ = t;
  }
}

void TuningCheckpoint::remove() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  std::error_code ec;
  std::filesystem::remove(path_, ec);
}

}  // namespace flgrip::report
