// OutputDir: which existing folders it replaces (empty, or marked by the same study file or
// configuration), which it refuses before any work (a user's folder, another study's result, a
// symbolic link, '', '.', '..'), and that it refuses at commit a target that changed meanwhile;
// identified.ini's [controller_model] section.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "test_files.hpp"
#include "flgrip/core/error.hpp"
#include "flgrip/model/parameters.hpp"
#include "flgrip/report/identification_report.hpp"
#include "flgrip/report/output_dir.hpp"

namespace fs = std::filesystem;
using flgrip::test::read_file;
using flgrip::InputError;
using flgrip::report::OutputDir;
using flgrip::report::OutputOwner;

namespace {

class TempDir {
 public:
  TempDir() : path_(fs::temp_directory_path() / ("flgrip-output-test-" + std::to_string(::getpid()) + "-" + std::to_string(n_++))) {
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
  static inline int n_ = 0;
};

// Every entry under `dir` (links not followed) with the bytes of its regular files.
std::map<std::string, std::string> snapshot(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const fs::directory_entry& e : fs::recursive_directory_iterator(dir))
    files[fs::relative(e.path(), dir).string()] = fs::is_regular_file(e.symlink_status()) ? read_file(e.path()) : "<other>";
  return files;
}

const OutputOwner kA{"simulate", "a", "config-a", "file-a"};
const OutputOwner kB{"simulate", "b", "config-b", "file-b"};

// The message of the InputError that `f` throws ("" if none).
template <class F>
std::string refusal(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

void make_result(const fs::path& dir, const OutputOwner& owner, const std::string& content) {
  OutputDir out(dir, owner);
  out.write("result.txt", content);
  out.commit();
}

}  // namespace

TEST(OutputDir, CommitsAFolderWithAMarkerThatHoldsNoPath) {
  const TempDir t;
  make_result(t.path() / "out", kA, "1");
  EXPECT_EQ(read_file(t.path() / "out" / "result.txt"), "1");
  const std::string marker = read_file(t.path() / "out" / flgrip::report::kResultMarker);
  EXPECT_NE(marker.find("\"configuration_hash\": \"config-a\""), std::string::npos) << marker;
  EXPECT_NE(marker.find("\"study_file_hash\": \"file-a\""), std::string::npos) << marker;
  EXPECT_EQ(marker.find(t.path().string()), std::string::npos) << "an absolute path in the marker: " << marker;
  EXPECT_FALSE(fs::exists(t.path() / "out" / ".flgrip-staging"));
}

TEST(OutputDir, ReplacesAnEmptyFolderAndItsOwnResultBySameFileOrSameConfiguration) {
  const TempDir t;
  fs::create_directory(t.path() / "empty");
  make_result(t.path() / "empty", kA, "1");
  EXPECT_EQ(read_file(t.path() / "empty" / "result.txt"), "1");
  make_result(t.path() / "empty", kA, "2");  // the same study again
  EXPECT_EQ(read_file(t.path() / "empty" / "result.txt"), "2");
  make_result(t.path() / "empty", {"simulate", "a", "config-changed", "file-a"}, "3");  // same file, a changed key
  EXPECT_EQ(read_file(t.path() / "empty" / "result.txt"), "3");
  make_result(t.path() / "empty", {"simulate", "a", "config-changed", "file-copy"}, "4");  // same configuration
  EXPECT_EQ(read_file(t.path() / "empty" / "result.txt"), "4");
}

TEST(OutputDir, RefusesAUsersFolderAndAnotherStudysResultBeforeAnyWork) {
  const TempDir t;
  const fs::path mine = t.path() / "myexp";
  fs::create_directory(mine);
  std::ofstream(mine / "study.ini") << "[sim]\nt_end = 1\n";
  std::ofstream(mine / "notes.txt") << "my notes\n";
  const auto before = snapshot(mine);
  const std::string m = refusal([&] { OutputDir out(mine, kA); });
  EXPECT_NE(m.find("output dir " + mine.string() + ": exists, is not empty and holds no .flgrip-result marker"),
            std::string::npos) << m;
  EXPECT_NE(m.find("another --out"), std::string::npos) << m;
  EXPECT_EQ(snapshot(mine), before);

  make_result(t.path() / "a", kA, "a");
  const auto a = snapshot(t.path() / "a");
  const std::string other = refusal([&] { OutputDir out(t.path() / "a", kB); });
  EXPECT_NE(other.find("holds the result of study \"a\""), std::string::npos) << other;
  EXPECT_NE(other.find("another study file with another configuration"), std::string::npos) << other;
  EXPECT_EQ(snapshot(t.path() / "a"), a);
  // Nothing was staged beside them.
  for (const fs::directory_entry& e : fs::directory_iterator(t.path()))
    EXPECT_EQ(e.path().filename().string().find(".staging-"), std::string::npos) << e.path();
}

TEST(OutputDir, RefusesALinkAndEmptyDotAndDotDotNames) {
  const TempDir t;
  fs::create_directory(t.path() / "real");
  fs::create_directory_symlink(t.path() / "real", t.path() / "link");
  EXPECT_NE(refusal([&] { OutputDir out(t.path() / "link", kA); }).find("is a symbolic link"), std::string::npos);
  EXPECT_TRUE(fs::is_symlink(t.path() / "link"));
  // A dangling link too: the target would be created through it.
  fs::create_symlink(t.path() / "nowhere", t.path() / "dangling");
  EXPECT_NE(refusal([&] { OutputDir out(t.path() / "dangling", kA); }).find("is a symbolic link"), std::string::npos);
  EXPECT_FALSE(fs::exists(t.path() / "nowhere"));
  // Folders above may be links.
  make_result(t.path() / "link" / "out", kA, "x");
  EXPECT_EQ(read_file(t.path() / "real" / "out" / "result.txt"), "x");
  for (const std::string bad : {"", ".", "..", "a/.", "a/..", "a/../", "/"})
    EXPECT_NE(refusal([&] { OutputDir out(bad.empty() ? fs::path() : t.path() / bad, kA); }), "") << "'" << bad << "'";
  EXPECT_NE(refusal([&] { OutputDir out(fs::path(), kA); }).find("output dir '': must name a folder"), std::string::npos);
  EXPECT_NE(refusal([&] { OutputDir out(".", kA); }).find("ends in '.'"), std::string::npos);
}

TEST(OutputDir, RefusesAtCommitATargetThatChangedMeanwhile) {
  const TempDir t;
  const fs::path out_path = t.path() / "out";
  {
    OutputDir out(out_path, kA);  // the target does not exist yet
    out.write("result.txt", "mine");
    fs::create_directory(out_path);  // meanwhile a user puts files there
    std::ofstream(out_path / "notes.txt") << "keep me\n";
    const std::string m = refusal([&] { out.commit(); });
    EXPECT_NE(m.find("changed while flgrip ran"), std::string::npos) << m;
  }
  EXPECT_EQ(read_file(out_path / "notes.txt"), "keep me\n");
  EXPECT_FALSE(fs::exists(out_path / "result.txt"));
  const fs::path link_path = t.path() / "later-link";
  {
    OutputDir out(link_path, kA);
    fs::create_directory_symlink(t.path(), link_path);
    EXPECT_NE(refusal([&] { out.commit(); }).find("is now a symbolic link"), std::string::npos);
  }
  EXPECT_TRUE(fs::is_symlink(link_path));
  for (const fs::directory_entry& e : fs::directory_iterator(t.path()))
    EXPECT_EQ(e.path().filename().string().find(".staging-"), std::string::npos) << "left behind: " << e.path();
}

TEST(OutputDir, WriteDoesNotFollowALinkInsideItsFolder) {
  const TempDir t;
  std::ofstream(t.path() / "victim") << "precious";
  OutputDir out(t.path() / "out", kA);
  fs::create_symlink(t.path() / "victim", out.path("report.md"));
  EXPECT_THROW(out.write("report.md", "overwritten"), std::runtime_error);
  EXPECT_EQ(read_file(t.path() / "victim"), "precious");
}

TEST(OutputDir, RemovesOnlyItsOwnStaleStagingFolders) {
  const TempDir t;
  // A pid that is not running: a child that has exited and been reaped.
  const pid_t dead = ::fork();
  if (dead == 0) ::_exit(0);
  int status = 0;
  ::waitpid(dead, &status, 0);
  const std::string stale = ".out.staging-" + std::to_string(dead);
  fs::create_directory(t.path() / stale);  // flgrip's own: it holds the staging marker
  std::ofstream(t.path() / stale / ".flgrip-staging");
  const std::string user = ".out.staging-" + std::to_string(dead + 100000);  // a user's folder of that name pattern
  fs::create_directory(t.path() / user);
  std::ofstream(t.path() / user / "data") << "mine";
  fs::create_directory(t.path() / "elsewhere");
  std::ofstream(t.path() / "elsewhere" / ".flgrip-staging");
  std::ofstream(t.path() / "elsewhere" / "data") << "mine";
  const std::string link = ".out.staging-" + std::to_string(dead + 200000);  // a link to a marked folder
  fs::create_directory_symlink(t.path() / "elsewhere", t.path() / link);
  {
    OutputDir out(t.path() / "out", kA);
  }
  EXPECT_FALSE(fs::exists(t.path() / stale));
  EXPECT_EQ(read_file(t.path() / user / "data"), "mine");
  EXPECT_TRUE(fs::is_symlink(t.path() / link));
  EXPECT_EQ(read_file(t.path() / "elsewhere" / "data"), "mine");
}

// identified.ini's [controller_model] section carries every field of the estimate: read back
// through model::parameter_fields() (format_number round-trips), it is the same Parameters.
TEST(IdentifiedIni, TheControllerModelSectionReadsBackAsTheEstimatedParameters) {
  const flgrip::ident::Dataset measured;
  const flgrip::ident::IdentificationOptions options;
  flgrip::ident::IdentificationResult result;
  flgrip::model::Parameters& p = result.nls.parameters;
  p.m1 = 0.008293207070403147;
  p.l1 = 0.059975667254740954;
  p.m2 = 1.0 / 3.0 * 0.01;
  p.l2 = 0.044315978526821155;
  p.g = 9.79;
  p.payload_mass = 1.5e-3;
  p.viscous = flgrip::Vec2(1e-5, 2.5e-5);
  p.coulomb = flgrip::Vec2(3e-5, 1.0 / 7.0 * 1e-4);
  p.coulomb_velocity = 2e-3;
  const flgrip::report::IdentificationRun run{"s",    "s.ini", "simulated experiment", measured, options, result,
                                              std::nullopt, std::nullopt, nullptr, {}};
  std::istringstream ini(flgrip::report::identified_ini(run));
  std::string line;
  while (std::getline(ini, line) && line != "[controller_model]") {
  }
  ASSERT_EQ(line, "[controller_model]");
  flgrip::model::Parameters read;
  std::vector<std::string> names;
  while (std::getline(ini, line)) {
    const std::size_t eq = line.find(" = ");
    ASSERT_NE(eq, std::string::npos) << line;
    const flgrip::model::ParameterField* f = flgrip::model::find_parameter_field(line.substr(0, eq));
    ASSERT_NE(f, nullptr) << line;
    f->field(read) = f->from_study(std::stod(line.substr(eq + 3)));
    names.push_back(line.substr(0, eq));
  }
  EXPECT_TRUE(read == p);
  std::vector<std::string> expected;
  for (const flgrip::model::ParameterField& f : flgrip::model::parameter_fields()) expected.emplace_back(f.name);
  EXPECT_EQ(names, expected);  // each field once, in the table's order
}
