// Replays the committed inputs of one fuzz target (FLGRIP_FUZZ_TARGET) through its
// LLVMFuzzerTestOneInput, in the normal and the sanitizer builds: fuzz/corpus/<target>/ (the
// seeds) and fuzz/regressions/<target>/ (inputs that once crashed or broke a property). Each must
// end in success or InputError; another exception fails the test, a crash or a broken property
// aborts it.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

std::vector<std::filesystem::path> files_in(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> files;
  if (std::filesystem::is_directory(dir))
    for (const auto& entry : std::filesystem::directory_iterator(dir))
      if (entry.is_regular_file() && entry.path().filename() != "README.md") files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  return files;
}

void replay(const std::filesystem::path& file) {
  SCOPED_TRACE(file.string());
  std::ifstream in(file, std::ios::binary);
  ASSERT_TRUE(in) << "cannot open " << file;
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NO_THROW(LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()));
}

const std::filesystem::path kFuzzDir = FLGRIP_FUZZ_DIR;

}  // namespace

TEST(FuzzReplay, EverySeedIsAcceptedOrRejectedWithInputError) {
  const auto files = files_in(kFuzzDir / "corpus" / FLGRIP_FUZZ_TARGET);
  ASSERT_FALSE(files.empty()) << "no seeds in fuzz/corpus/" << FLGRIP_FUZZ_TARGET;
  for (const auto& f : files) replay(f);
}

TEST(FuzzReplay, EveryRegressionIsAcceptedOrRejectedWithInputError) {
  for (const auto& f : files_in(kFuzzDir / "regressions" / FLGRIP_FUZZ_TARGET)) replay(f);
}
