#include "report/checkpoint.hpp"

#include <unistd.h>

#include <cstring>
#include <stdexcept>
#include <vector>

#include "core/error.hpp"
#include "core/random.hpp"

namespace flgrip::report {
namespace {

constexpr char kMagic[8] = {'F', 'L', 'G', 'C', 'K', 'P', 'T', '1'};
struct Header {
  char magic[8];
  std::uint64_t key, samples, dimensions;
};

}  // namespace

std::uint64_t hash_text(const std::string& text) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : text) h = (h ^ c) * 0x100000001b3ULL;
  return mix64(h);
}

CampaignCheckpoint::CampaignCheckpoint(std::filesystem::path path, std::uint64_t key, std::size_t samples,
                                       int dimensions)
    : path_(std::move(path)), samples_(samples), dimensions_(dimensions),
      record_bytes_(sizeof(double) * robust::sample_record_doubles(dimensions)) {
  Header expected{};
  std::memcpy(expected.magic, kMagic, sizeof kMagic);
  expected.key = key;
  expected.samples = samples;
  expected.dimensions = static_cast<std::uint64_t>(dimensions);
  bool reuse = false;
  if (std::FILE* f = std::fopen(path_.string().c_str(), "rb")) {
    Header found{};
    reuse = std::fread(&found, sizeof found, 1, f) == 1 && std::memcmp(&found, &expected, sizeof found) == 0;
    std::fclose(f);
  }
  file_ = std::fopen(path_.string().c_str(), reuse ? "r+b" : "w+b");
  if (file_ == nullptr) throw std::runtime_error("cannot write checkpoint " + path_.string() + ": " + std::strerror(errno));
  if (!reuse && std::fwrite(&expected, sizeof expected, 1, file_) != 1)
    throw std::runtime_error("cannot write checkpoint " + path_.string());
  std::fflush(file_);
}

CampaignCheckpoint::~CampaignCheckpoint() {
  if (file_ != nullptr) std::fclose(file_);
}

std::size_t CampaignCheckpoint::load(robust::Campaign& c) {
  std::fseek(file_, 0, SEEK_END);
  const long size = std::ftell(file_);
  const std::size_t records =
      std::min(samples_, size > static_cast<long>(sizeof(Header)) ? (size - sizeof(Header)) / record_bytes_ : 0);
  std::fseek(file_, sizeof(Header), SEEK_SET);
  std::vector<double> buffer(record_bytes_ / sizeof(double));
  for (std::size_t i = 0; i < records; ++i) {
    if (std::fread(buffer.data(), record_bytes_, 1, file_) != 1) return i;
    robust::unpack_sample(buffer.data(), dimensions_, c.samples[i]);
  }
  // Drop a torn last record so that appends continue at a record boundary.
  if (::ftruncate(::fileno(file_), static_cast<off_t>(sizeof(Header) + records * record_bytes_)) != 0)
    throw std::runtime_error("cannot truncate checkpoint " + path_.string());
  std::fseek(file_, 0, SEEK_END);
  return records;
}

void CampaignCheckpoint::append(const robust::Campaign& c, std::size_t first, std::size_t count) {
  std::vector<double> buffer(record_bytes_ / sizeof(double));
  for (std::size_t i = first; i < first + count; ++i) {
    robust::pack_sample(c.samples[i], dimensions_, buffer.data());
    if (std::fwrite(buffer.data(), record_bytes_, 1, file_) != 1)
      throw std::runtime_error("cannot write checkpoint " + path_.string());
  }
  if (std::fflush(file_) != 0 || ::fsync(::fileno(file_)) != 0)
    throw std::runtime_error("cannot flush checkpoint " + path_.string());
}

void CampaignCheckpoint::remove() {
  if (file_ != nullptr) std::fclose(file_);
  file_ = nullptr;
  std::error_code ec;
  std::filesystem::remove(path_, ec);
}

}  // namespace flgrip::report
