#include "fuzz_support.hpp"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <system_error>

namespace flgrip::fuzz {
namespace {

struct ScratchDir {
  std::filesystem::path path;
  ScratchDir() {
    std::string pattern = (std::filesystem::temp_directory_path() / "flgrip-fuzz-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) {
      std::perror("flgrip fuzz: mkdtemp");
      std::abort();
    }
    path = pattern;
  }
  ~ScratchDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path, ignored);
  }
};

}  // namespace

const std::filesystem::path& scratch_dir() {
  static const ScratchDir dir;
  return dir.path;
}

std::string write_scratch(const std::string& name, std::string_view text) {
  const std::filesystem::path path = scratch_dir() / name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(text.data(), static_cast<std::streamsize>(text.size()));
  out.close();
  require_property(static_cast<bool>(out), "cannot write " + path.string());
  return path.string();
}

std::pair<std::string_view, std::vector<std::string>> split_file_and_args(std::string_view input) {
  std::size_t marker = std::string_view::npos;
  if (input.substr(0, 3) == "%%\n") marker = 0;
  else if (const std::size_t p = input.find("\n%%\n"); p != std::string_view::npos) marker = p + 1;
  if (marker == std::string_view::npos) return {input, {}};
  std::vector<std::string> args;
  std::string_view rest = input.substr(marker + 3);
  while (!rest.empty()) {
    const std::size_t end = rest.find('\n');
    std::string_view arg = rest.substr(0, end);
    if (!arg.empty() && arg.back() == '\r') arg.remove_suffix(1);
    args.emplace_back(arg);
    if (end == std::string_view::npos) break;
    rest.remove_prefix(end + 1);
  }
  return {input.substr(0, marker), std::move(args)};
}

void require_property(bool ok, const std::string& what) {
  if (ok) return;
  std::fprintf(stderr, "fuzz property failed: %s\n", what.c_str());
  std::abort();
}

void check_input_error_message(const char* message) {
  const std::string_view m(message);
  require_property(!m.empty(), "InputError with an empty message");
  require_property(m.find('\n') == std::string_view::npos, "InputError message spans lines: " + std::string(m));
}

}  // namespace flgrip::fuzz
