#include "flgrip/report/checkpoint.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <boost/crc.hpp>
#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "flgrip/core/error.hpp"
#include "flgrip/core/random.hpp"

namespace flgrip::report {
namespace {

constexpr char kMagic[8] = {'F', 'L', 'G', 'C', 'K', 'P', 'T', '2'};  // 2: records carry a CRC-32
struct Header {
  char magic[8];
  std::uint64_t key, samples, dimensions;
};

// CRC-32 of a record's doubles and its index (a record copied to another place fails too).
std::uint64_t record_checksum(const double* values, std::size_t doubles, std::size_t index) {
  boost::crc_32_type crc;
  const std::uint64_t i = index;
  crc.process_bytes(&i, sizeof i);
  crc.process_bytes(values, doubles * sizeof(double));
  return crc.checksum();
}

bool read_all(int fd, void* data, std::size_t bytes, off_t offset) {
  auto* p = static_cast<char*>(data);
  while (bytes > 0) {
    const ssize_t n = ::pread(fd, p, bytes, offset);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    p += n;
    bytes -= static_cast<std::size_t>(n);
    offset += n;
  }
  return true;
}

bool write_all(int fd, const void* data, std::size_t bytes, off_t offset) {
  const auto* p = static_cast<const char*>(data);
  while (bytes > 0) {
    const ssize_t n = ::pwrite(fd, p, bytes, offset);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    p += n;
    bytes -= static_cast<std::size_t>(n);
    offset += n;
  }
  return true;
}

}  // namespace

std::uint64_t hash_text(const std::string& text) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : text) h = (h ^ c) * 0x100000001b3ULL;
  return mix64(h);
}

CampaignCheckpoint::CampaignCheckpoint(std::filesystem::path path, std::uint64_t key, std::size_t samples,
                                       int dimensions)
    : path_(std::move(path)), samples_(samples), dimensions_(dimensions),
      record_bytes_(sizeof(double) * robust::sample_record_doubles(dimensions) + sizeof(std::uint64_t)) {
  const std::string name = path_.string();
  const std::string how = "give another --out, or remove the file yourself if no run uses it";
  // Never through a link (O_NOFOLLOW, also for a dangling one); O_NONBLOCK: a FIFO does not block.
  fd_ = ::open(name.c_str(), O_RDWR | O_CREAT | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC, 0644);
  if (fd_ < 0 && errno == ELOOP)
    throw InputError(name + ": the campaign checkpoint is a symbolic link: flgrip does not write through it; " + how);
  if (fd_ < 0 && errno == EISDIR)
    throw InputError(name + ": the campaign checkpoint is not a regular file: flgrip does not write into it; " + how);
  if (fd_ < 0) throw std::runtime_error("cannot write checkpoint " + name + ": " + std::strerror(errno));
  const auto refuse = [&](const std::string& why) {
    ::close(fd_);
    fd_ = -1;
    throw InputError(name + ": " + why);
  };
  struct stat st {};
  if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode))
    refuse("the campaign checkpoint is not a regular file: flgrip does not write into it; " + how);
  ::fcntl(fd_, F_SETFL, ::fcntl(fd_, F_GETFL) & ~O_NONBLOCK);
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0)
    refuse("the campaign checkpoint is locked by another flgrip run into the same output: wait for it to end, or "
           "give another --out");
  Header expected{};
  std::memcpy(expected.magic, kMagic, sizeof kMagic);
  expected.key = key;
  expected.samples = samples;
  expected.dimensions = static_cast<std::uint64_t>(dimensions);
  const std::size_t size = static_cast<std::size_t>(st.st_size);
  bool fresh = size == 0;
  if (size > 0) {
    Header found{};
    const std::size_t n = std::min(size, sizeof found);
    if (!read_all(fd_, &found, n, 0)) throw std::runtime_error("cannot read checkpoint " + name);
    if (n < sizeof found && std::memcmp(&found, &expected, n) == 0) fresh = true;  // killed while writing the header
    else if (n < sizeof found || std::memcmp(found.magic, kMagic, sizeof kMagic) != 0)
      refuse("not a campaign checkpoint of this flgrip version: it is not used or overwritten; " + how);
    else if (std::memcmp(&found, &expected, sizeof found) != 0)
      refuse("the campaign checkpoint belongs to another configuration of this output (another seed, design, sample "
             "count, study or flgrip version): the command that started it resumes it; to start this one, " + how);
  }
  if (fresh && (::ftruncate(fd_, 0) != 0 || !write_all(fd_, &expected, sizeof expected, 0) || ::fsync(fd_) != 0))
    throw std::runtime_error("cannot write checkpoint " + name + ": " + std::strerror(errno));
}

CampaignCheckpoint::~CampaignCheckpoint() {
  if (fd_ >= 0) ::close(fd_);
}

std::size_t CampaignCheckpoint::load(robust::Campaign& c) {
  struct stat st {};
  if (::fstat(fd_, &st) != 0) throw std::runtime_error("cannot read checkpoint " + path_.string());
  const std::size_t size = static_cast<std::size_t>(st.st_size);
  const std::size_t records = std::min(samples_, size > sizeof(Header) ? (size - sizeof(Header)) / record_bytes_ : 0);
  const std::size_t doubles = robust::sample_record_doubles(dimensions_);
  std::vector<double> buffer(doubles + 1);
  corrupt_.clear();
  for (std::size_t i = 0; i < records; ++i) {
    if (!read_all(fd_, buffer.data(), record_bytes_, static_cast<off_t>(sizeof(Header) + i * record_bytes_)))
      throw std::runtime_error("cannot read checkpoint " + path_.string());
    std::uint64_t stored = 0;
    std::memcpy(&stored, buffer.data() + doubles, sizeof stored);
    if (stored != record_checksum(buffer.data(), doubles, i)) {
      corrupt_.push_back(i);
      c.samples[i] = robust::SampleResult{};
      continue;
    }
    robust::unpack_sample(buffer.data(), dimensions_, c.samples[i]);
  }
  // Drop a torn last record so that appends continue at a record boundary.
  if (::ftruncate(fd_, static_cast<off_t>(sizeof(Header) + records * record_bytes_)) != 0)
    throw std::runtime_error("cannot truncate checkpoint " + path_.string());
  records_ = records;
  return records;
}

void CampaignCheckpoint::write_records(const robust::Campaign& c, std::size_t first, std::size_t count) {
  const std::size_t doubles = robust::sample_record_doubles(dimensions_);
  std::vector<double> buffer(doubles + 1);
  for (std::size_t i = first; i < first + count; ++i) {
    robust::pack_sample(c.samples[i], dimensions_, buffer.data());
    const std::uint64_t crc = record_checksum(buffer.data(), doubles, i);
    std::memcpy(buffer.data() + doubles, &crc, sizeof crc);
    if (!write_all(fd_, buffer.data(), record_bytes_, static_cast<off_t>(sizeof(Header) + i * record_bytes_)))
      throw std::runtime_error("cannot write checkpoint " + path_.string() + ": " + std::strerror(errno));
  }
  if (::fsync(fd_) != 0) throw std::runtime_error("cannot flush checkpoint " + path_.string());
}

void CampaignCheckpoint::rewrite(const robust::Campaign& c, std::size_t first, std::size_t count) {
  FLGRIP_DEMAND(first + count <= records_);
  write_records(c, first, count);
}

void CampaignCheckpoint::append(const robust::Campaign& c, std::size_t first, std::size_t count) {
  FLGRIP_DEMAND(first == records_);
  write_records(c, first, count);
  records_ = first + count;
}

void CampaignCheckpoint::remove() {
  if (fd_ < 0) return;
  ::unlink(path_.c_str());  // while still locked: no other run can take the file over in between
  ::close(fd_);
  fd_ = -1;
}

}  // namespace flgrip::report
