#pragma once
// Files in tests: the whole bytes of a file, for comparing outputs.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace flgrip::test {

/// The bytes of `path` ("" if it cannot be opened).
inline std::string read_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

}  // namespace flgrip::test
