// Fault tests of the flgrip executable: a Monte-Carlo campaign killed with SIGKILL at seeded random
// points resumes to byte-identical results; an external SIGINT stops it cleanly with a partial
// result marked partial; a full disk (RLIMIT_FSIZE) is an I/O error (exit 1) that leaves earlier
// results intact; samples that make the integrator fail or draw non-physical parameters are
// counted with their reason, never lost. (cli_test covers the hidden --abort-after-chunks and
// --interrupt-after-chunks hooks; these use real signals from outside.)
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "smoke.hpp"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

std::string read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class TempDir {
 public:
  TempDir() {
    path_ = fs::temp_directory_path() / ("flgrip-fault-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter_++));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  fs::path write(const std::string& name, const std::string& text) const {
    std::ofstream(path_ / name, std::ios::binary) << text;
    return path_ / name;
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
  static inline int counter_ = 0;
};

// A running flgrip process (fork + exec), stdout and stderr to files.
class Process {
 public:
  /// `file_size_limit` > 0 limits the size of every file the process writes (RLIMIT_FSIZE), which
  /// makes writes beyond it fail with EFBIG as on a full disk (SIGXFSZ is ignored).
  Process(const std::vector<std::string>& args, const fs::path& log_dir, rlim_t file_size_limit = 0)
      : out_(log_dir / "stdout"), err_(log_dir / "stderr") {
    std::vector<std::string> argv = {FLGRIP_EXE};
    argv.insert(argv.end(), args.begin(), args.end());
    pid_ = ::fork();
    if (pid_ == 0) {
      const int o = ::open(out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int e = ::open(err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(o, STDOUT_FILENO);
      ::dup2(e, STDERR_FILENO);
      if (file_size_limit > 0) {
        ::signal(SIGXFSZ, SIG_IGN);  // stays ignored across exec
        const rlimit limit{file_size_limit, file_size_limit};
        ::setrlimit(RLIMIT_FSIZE, &limit);
      }
      std::vector<char*> c;
      for (std::string& a : argv) c.push_back(a.data());
      c.push_back(nullptr);
      ::execv(c[0], c.data());
      ::_exit(127);
    }
  }
  void signal(int sig) const { ::kill(pid_, sig); }
  /// True while the process has not exited.
  bool running() {
    if (done_) return false;
    const pid_t r = ::waitpid(pid_, &status_, WNOHANG);
    if (r == pid_) done_ = true;
    return !done_;
  }
  /// Waits for the end; the exit code, or 128 + the signal that killed it.
  int wait() {
    if (!done_) {
      ::waitpid(pid_, &status_, 0);
      done_ = true;
    }
    return WIFEXITED(status_) ? WEXITSTATUS(status_) : 128 + WTERMSIG(status_);
  }
  std::string err() const { return read(err_); }
  std::string out() const { return read(out_); }

 private:
  pid_t pid_ = -1;
  int status_ = 0;
  bool done_ = false;
  fs::path out_, err_;
};

int run(const std::vector<std::string>& args, const fs::path& log_dir, std::string* err = nullptr,
        rlim_t file_size_limit = 0) {
  Process p(args, log_dir, file_size_limit);
  const int code = p.wait();
  if (err != nullptr) *err = p.err();
  return code;
}

// Every file under `dir` with its bytes.
std::map<std::string, std::string> snapshot(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const fs::directory_entry& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) files[fs::relative(e.path(), dir).string()] = read(e.path());
  return files;
}

// Names in `dir` that are staging or old directories of an output directory.
std::vector<std::string> leftovers(const fs::path& dir) {
  std::vector<std::string> names;
  for (const fs::directory_entry& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.find(".staging-") != std::string::npos || n.find(".old-") != std::string::npos) names.push_back(n);
  }
  return names;
}

// Sleeps until `done` is true or the process ends; polls every millisecond.
template <class Done>
void wait_until(Process& p, Done done) {
  while (p.running() && !done()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

// rows of samples.csv as column -> text
std::vector<std::map<std::string, std::string>> csv_rows(const std::string& text) {
  std::istringstream in(text);
  std::string line, field;
  std::getline(in, line);
  std::vector<std::string> names;
  for (std::istringstream h(line); std::getline(h, field, ',');) names.push_back(field);
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(in, line)) {
    std::map<std::string, std::string> row;
    std::size_t k = 0;
    std::istringstream s(line);
    while (std::getline(s, field, ',')) row[names.at(k++)] = field;
    rows.push_back(row);
  }
  return rows;
}

// A campaign long enough to be interrupted: 40 chunks of 256 samples on one thread (10 chunks at
// smoke size, tests/smoke.hpp: the kill delays scale with the run's own duration). A loose
// final-error spec (1 rad): the default 1 mrad is missed by nearly every sample, a flagged result.
std::size_t campaign_samples() { return flgrip::test::full_or_smoke("campaign samples", 10240, 2560); }
std::string campaign() {
  return "[uncertainty]\nm1 = uniform 10%\nl2 = normal 5% truncate 0.03 0.05\n"
         "[robustness]\nsamples = " + std::to_string(campaign_samples()) +
         "\nseed = 4\nthreads = 1\nsweeps = false\nenvelope_samples = 0\n"
         "final_error_limit1 = 1\nfinal_error_limit2 = 1\n"
         "[sim]\nintegrator = rkf78\n[output]\nplots = false\n";
}

}  // namespace

TEST(Faults, SigkillAtSeededRandomPointsResumesToIdenticalResults) {
  const TempDir dir;
  const fs::path study = dir.write("c.ini", campaign()), fresh = dir.path() / "fresh", out = dir.path() / "out";
  const fs::path checkpoint = dir.path() / ".out.checkpoint";
  const auto start = std::chrono::steady_clock::now();
  ASSERT_EQ(run({"robustness", study.string(), "--out", fresh.string()}, dir.path()), 0);
  // The uninterrupted run's duration only scales the kill delays; nothing asserts on it.
  const double reference_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  std::mt19937_64 rng(20261213);  // 4 kills, each at a seeded random point of what is left of the run
  std::uniform_real_distribution<double> fraction(0.05, 0.3);
  int killed = 0, resumed = 0;
  for (int k = 0; k < 4; ++k) {
    SCOPED_TRACE("kill " + std::to_string(k));
    Process p({"robustness", study.string(), "--out", out.string()}, dir.path());
    // From the moment the checkpoint exists (the campaign has started), a random delay.
    wait_until(p, [&] { return fs::exists(checkpoint); });
    std::this_thread::sleep_for(std::chrono::duration<double>(fraction(rng) * reference_s));
    p.signal(SIGKILL);
    const int code = p.wait();
    resumed += p.err().find("resuming after") != std::string::npos;
    if (code != 128 + SIGKILL) break;  // it finished first
    ++killed;
    EXPECT_FALSE(fs::exists(out)) << "a killed run must leave nothing under the output name";
  }
  EXPECT_GE(killed, 2) << "the kills must land inside the campaign for this test to mean something";
  std::string err;
  ASSERT_EQ(run({"robustness", study.string(), "--out", out.string()}, dir.path(), &err), 0) << err;
  resumed += err.find("resuming after") != std::string::npos;
  EXPECT_GE(resumed, 1);
  std::printf("  %d SIGKILLs inside the campaign, %d runs resumed from a checkpoint\n", killed, resumed);
  EXPECT_EQ(read(out / "samples.csv"), read(fresh / "samples.csv"));
  const json a = json::parse(read(out / "summary.json")), b = json::parse(read(fresh / "summary.json"));
  for (const char* key : {"metrics", "specs", "samples", "failures", "failure_reasons", "convergence", "non_physical"})
    EXPECT_EQ(a[key], b[key]) << key;
  EXPECT_FALSE(a["partial"].get<bool>());
  EXPECT_FALSE(fs::exists(checkpoint));
  EXPECT_TRUE(leftovers(dir.path()).empty());
}

TEST(Faults, SigintStopsCleanlyWithAPartialResultMarkedPartial) {
  const TempDir dir;
  const fs::path study = dir.write("c.ini", campaign()), fresh = dir.path() / "fresh", out = dir.path() / "out";
  ASSERT_EQ(run({"robustness", study.string(), "--out", fresh.string()}, dir.path()), 0);
  Process p({"robustness", study.string(), "--out", out.string()}, dir.path());
  wait_until(p, [&] { return fs::exists(dir.path() / ".out.checkpoint"); });
  p.signal(SIGINT);  // as Ctrl-C: the running chunk completes, then a partial result is written
  ASSERT_EQ(p.wait(), 130) << p.err();
  EXPECT_NE(p.err().find("interrupted after"), std::string::npos) << p.err();
  const json partial = json::parse(read(out / "summary.json"));
  EXPECT_TRUE(partial["partial"].get<bool>());
  const std::size_t samples = partial["samples"].get<std::size_t>();
  EXPECT_EQ(partial["samples_planned"], campaign_samples());
  EXPECT_LT(samples, 10240u);
  EXPECT_EQ(samples % 256, 0u) << "a partial result holds whole chunks";
  const auto rows = csv_rows(read(out / "samples.csv"));
  EXPECT_EQ(rows.size(), samples);
  // The rows it has are those of the full run.
  const auto full = csv_rows(read(fresh / "samples.csv"));
  for (std::size_t i = 0; i < rows.size(); ++i) EXPECT_EQ(rows[i], full[i]) << i;
  EXPECT_NE(read(out / "report.md").find("Partial result"), std::string::npos);
  EXPECT_TRUE(leftovers(dir.path()).empty());
  // The same command completes it.
  ASSERT_EQ(run({"robustness", study.string(), "--out", out.string()}, dir.path()), 0);
  EXPECT_EQ(read(out / "samples.csv"), read(fresh / "samples.csv"));
}

TEST(Faults, FullDiskIsAnIoErrorThatLeavesEarlierResultsIntact) {
  const TempDir dir;
  const fs::path study = dir.write("r.ini",
                                   "[uncertainty]\nm1 = uniform 10%\n[robustness]\nsamples = 300\nsweeps = false\n"
                                   "envelope_samples = 0\nfinal_error_limit1 = 1\nfinal_error_limit2 = 1\n[sim]\nt_end = 1\n"
                                   "[output]\nplots = false\n");
  const fs::path earlier = dir.path() / "earlier", other = dir.path() / "other", fresh = dir.path() / "fresh";
  ASSERT_EQ(run({"robustness", study.string(), "--out", earlier.string()}, dir.path()), 0);
  const auto before = snapshot(earlier);
  ASSERT_FALSE(before.empty());
  // Files may not grow beyond 8 KiB: the checkpoint or samples.csv hits the limit, as on a full disk.
  for (const fs::path& target : {earlier, other}) {
    SCOPED_TRACE(target.filename().string());
    std::string err;
    const int code = run({"robustness", study.string(), "--robustness.seed", "2", "--out", target.string()}, dir.path(),
                         &err, 8192);
    EXPECT_EQ(code, 1) << err;
    std::printf("  %s", err.c_str());
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_NE(err.find("flgrip robustness: failed: cannot "), std::string::npos) << err;
    EXPECT_EQ(snapshot(earlier), before) << "the earlier results changed";
    EXPECT_TRUE(leftovers(dir.path()).empty());
  }
  EXPECT_FALSE(fs::exists(other));
  // With room again, the same command gives what a fresh run gives (the failed attempt corrupted nothing).
  ASSERT_EQ(run({"robustness", study.string(), "--robustness.seed", "2", "--out", other.string()}, dir.path()), 0);
  ASSERT_EQ(run({"robustness", study.string(), "--robustness.seed", "2", "--out", fresh.string()}, dir.path()), 0);
  EXPECT_EQ(read(other / "samples.csv"), read(fresh / "samples.csv"));

  // simulate: the same for a single run's outputs.
  const fs::path sim_study = dir.write("s.ini", "[sim]\nt_end = 2\n[output]\nplots = false\n");
  const fs::path sim_out = dir.path() / "sim";
  ASSERT_EQ(run({"simulate", sim_study.string(), "--out", sim_out.string()}, dir.path()), 0);
  const auto sim_before = snapshot(sim_out);
  std::string err;
  EXPECT_EQ(run({"simulate", sim_study.string(), "--out", sim_out.string(), "--sim.output_dt", "1e-4"}, dir.path(), &err,
                8192),
            1)
      << err;
  EXPECT_NE(err.find("flgrip simulate: failed: cannot write"), std::string::npos) << err;
  EXPECT_EQ(snapshot(sim_out), sim_before);
  EXPECT_TRUE(leftovers(dir.path()).empty());
}

TEST(Faults, SamplesThatMakeTheIntegratorFailAreCountedNotLost) {
  const TempDir dir;
  // A short sample period means many controller updates, each a breakpoint of the integration:
  // with a step limit, the fastest controllers exceed it.
  const fs::path study = dir.write("r.ini",
                                   "[uncertainty]\nsample_period = uniform 0.0002 0.01\n[robustness]\nsamples = 200\n"
                                   "sweeps = false\nenvelope_samples = 0\nfinal_error_limit1 = 1\nfinal_error_limit2 = 1\n"
                                   "[sim]\nt_end = 1\nmax_steps = 1500\n"
                                   "[output]\nplots = false\n");
  const fs::path out = dir.path() / "out";
  // Failed samples make the campaign a flagged result (exit 3), the failures counted.
  ASSERT_EQ(run({"robustness", study.string(), "--out", out.string()}, dir.path()), 3);
  const json j = json::parse(read(out / "summary.json"));
  ASSERT_EQ(j["flags"].size(), 1u) << j["flags"];
  EXPECT_EQ(j["flags"][0]["check"], "failed_samples");
  const auto rows = csv_rows(read(out / "samples.csv"));
  ASSERT_EQ(rows.size(), 200u);
  EXPECT_EQ(j["samples"], 200);
  std::size_t failed = 0, first = rows.size(), first_ok = rows.size();
  double slowest_failed = 0.0, fastest_ok = 1.0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const double ts = std::stod(rows[i].at("sample_period"));
    if (rows[i].at("status") == "success") {
      fastest_ok = std::min(fastest_ok, ts);
      first_ok = std::min(first_ok, i);
      continue;
    }
    EXPECT_EQ(rows[i].at("status"), "max_steps");
    EXPECT_TRUE(rows[i].at("max_abs_error1").empty()) << "a failed sample has no metrics";
    slowest_failed = std::max(slowest_failed, ts);
    first = std::min(first, i);
    ++failed;
  }
  ASSERT_GT(failed, 0u) << "the step limit must make some samples fail for this test to mean something";
  ASSERT_LT(failed, rows.size());
  EXPECT_EQ(j["failures"], failed);
  EXPECT_EQ(j["failure_reasons"]["max_steps"]["count"], failed);
  EXPECT_EQ(j["failure_reasons"]["max_steps"]["first_sample"], first);
  EXPECT_LT(slowest_failed, fastest_ok) << "the failures are the fastest controllers";
  EXPECT_NE(read(out / "report.md").find("Failed samples"), std::string::npos);
  // Replayed alone, the first failed sample fails again (exit 3) and a good one succeeds.
  EXPECT_EQ(run({"robustness", study.string(), "--replay", std::to_string(first), "--out", (dir.path() / "r1").string()},
                dir.path()),
            3);
  EXPECT_EQ(run({"robustness", study.string(), "--replay", std::to_string(first_ok), "--out", (dir.path() / "r2").string()},
                dir.path()),
            0);
}

TEST(Faults, NonPhysicalDrawsAreCountedInTheSummaryAndReportByPolicy) {
  const TempDir dir;
  // m1 ~ N(nominal, (0.8 nominal)^2): about 11 % of the draws are <= 0.
  const fs::path study = dir.write("r.ini",
                                   "[plant]\nm1 = 0.008\n[uncertainty]\nm1 = normal 80%\n[robustness]\nsamples = 300\nseed = 6\n"
                                   "sweeps = false\nenvelope_samples = 0\nfinal_error_limit1 = 100\nfinal_error_limit2 = 100\n"
                                   "[sim]\nt_end = 1\n[output]\nplots = false\n");
  std::map<std::string, json> summary;
  std::map<std::string, std::vector<std::map<std::string, std::string>>> rows;
  for (const char* policy : {"reject", "resample", "truncate"}) {
    const fs::path out = dir.path() / policy;
    // Rejected draws leave fewer samples than asked for: a flagged result (exit 3).
    const bool reject = std::string(policy) == "reject";
    ASSERT_EQ(run({"robustness", study.string(), "--uncertainty.non_physical", policy, "--out", out.string()}, dir.path()),
              reject ? 3 : 0);
    summary[policy] = json::parse(read(out / "summary.json"));
    EXPECT_EQ(summary[policy]["flags"].size(), reject ? 1u : 0u) << summary[policy]["flags"];
    if (reject) {
      EXPECT_EQ(summary[policy]["flags"][0]["check"], "non_physical_draws");
    }
    rows[policy] = csv_rows(read(out / "samples.csv"));
    ASSERT_EQ(rows[policy].size(), 300u);
    EXPECT_EQ(summary[policy]["non_physical"]["policy"], policy);
  }
  std::size_t negative = 0;
  for (const auto& r : rows["reject"]) {
    const bool bad = std::stod(r.at("m1")) <= 0.0;
    negative += bad;
    EXPECT_EQ(r.at("status") == "non_physical", bad);
  }
  ASSERT_GT(negative, 0u);
  const json& reject = summary["reject"];
  EXPECT_EQ(reject["non_physical"]["rejected"], negative);
  EXPECT_EQ(reject["failure_reasons"]["non_physical"]["count"], negative);
  EXPECT_EQ(reject["failures"], negative);
  EXPECT_NE(read(dir.path() / "reject" / "report.md").find("Non-physical draws"), std::string::npos);
  // resample and truncate: the same samples are affected, none is left non-physical or failed.
  EXPECT_EQ(summary["resample"]["non_physical"]["resampled"], negative);
  EXPECT_EQ(summary["truncate"]["non_physical"]["truncated"], negative);
  const double m1 = 0.008;  // the study's nominal; truncate puts 1e-3 of it
  for (std::size_t i = 0; i < 300; ++i) {
    const double before = std::stod(rows["reject"][i].at("m1"));
    EXPECT_GT(std::stod(rows["resample"][i].at("m1")), 0.0);
    const double truncated = std::stod(rows["truncate"][i].at("m1"));
    if (before > 0) EXPECT_EQ(truncated, before);
    else EXPECT_NEAR(truncated, 1e-3 * m1, 1e-3 * m1 * 1e-12);
  }
  EXPECT_EQ(summary["resample"]["failure_reasons"].count("non_physical"), 0u);
  // Threads do not change a resampled campaign.
  ASSERT_EQ(run({"robustness", study.string(), "--uncertainty.non_physical", "resample", "--robustness.threads", "1",
                 "--out", (dir.path() / "one").string()},
                dir.path()),
            0);
  EXPECT_EQ(read(dir.path() / "one" / "samples.csv"), read(dir.path() / "resample" / "samples.csv"));
}

TEST(Faults, NonPhysicalJointDrawsFromAnIdentificationFollowThePolicy) {
  const TempDir dir;
  // m2 and l2 jointly normal, 80 % standard deviations, correlation 0.5: a fair share of the
  // draws has a component <= 0.
  const double m2 = 0.005, l2 = 0.045, s1 = 0.8 * m2, s2 = 0.8 * l2, c12 = 0.5 * s1 * s2;
  std::ostringstream est;
  est.precision(17);
  est << R"({"names": ["m2", "l2"], "parameters": {"m2": {"value": )" << m2 << R"(}, "l2": {"value": )" << l2
      << R"(}}, "covariance": [[)" << s1 * s1 << ", " << c12 << "], [" << c12 << ", " << s2 * s2 << "]]}\n";
  dir.write("est.json", est.str());
  const fs::path study = dir.write("r.ini",
                                   "[uncertainty]\nfrom_identification = est.json\n[robustness]\nsamples = 300\n"
                                   "sweeps = false\nenvelope_samples = 0\nfinal_error_limit1 = 1\nfinal_error_limit2 = 1\n"
                                   "[sim]\nt_end = 1\nmax_steps = 20000\n"
                                   "[output]\nplots = false\n");
  // (A link clipped to 1e-3 of its length is a very stiff plant: the step limit fails it quickly.)
  std::map<std::string, json> summary;
  std::map<std::string, std::vector<std::map<std::string, std::string>>> rows;
  for (const char* policy : {"reject", "resample", "truncate"}) {
    const fs::path out = dir.path() / policy;
    std::string err;
    const int code = run({"robustness", study.string(), "--uncertainty.non_physical", policy, "--out", out.string()}, dir.path(),
                         &err);
    ASSERT_TRUE(code == 0 || code == 3) << err;
    summary[policy] = json::parse(read(out / "summary.json"));
    EXPECT_EQ(code, summary[policy]["flags"].empty() ? 0 : 3) << "exit 3 exactly when flagged";
    EXPECT_EQ(summary[policy]["failures"].get<std::size_t>() > 0, !summary[policy]["flags"].empty());
    rows[policy] = csv_rows(read(out / "samples.csv"));
    ASSERT_EQ(rows[policy].size(), 300u);
  }
  std::size_t bad = 0;
  for (std::size_t i = 0; i < 300; ++i) {
    const double a = std::stod(rows["reject"][i].at("m2")), b = std::stod(rows["reject"][i].at("l2"));
    const bool non_physical = a <= 0.0 || b <= 0.0;
    bad += non_physical;
    EXPECT_EQ(rows["reject"][i].at("status") == "non_physical", non_physical) << i;
    EXPECT_GT(std::stod(rows["resample"][i].at("m2")), 0.0) << i;
    EXPECT_GT(std::stod(rows["resample"][i].at("l2")), 0.0) << i;
    const double ta = std::stod(rows["truncate"][i].at("m2")), tb = std::stod(rows["truncate"][i].at("l2"));
    EXPECT_EQ(ta, a > 0.0 ? a : 1e-3 * m2) << i;
    EXPECT_EQ(tb, b > 0.0 ? b : 1e-3 * l2) << i;
  }
  ASSERT_GT(bad, 0u);
  EXPECT_EQ(summary["reject"]["non_physical"]["rejected"], bad);
  EXPECT_EQ(summary["reject"]["failure_reasons"]["non_physical"]["count"], bad);
  EXPECT_EQ(summary["resample"]["non_physical"]["resampled"], bad);
  EXPECT_EQ(summary["truncate"]["non_physical"]["truncated"], bad);
  EXPECT_EQ(summary["resample"]["failure_reasons"].count("non_physical"), 0u);
  EXPECT_EQ(summary["truncate"]["failure_reasons"].count("non_physical"), 0u);
}

TEST(Faults, RobustTuningEnsembleUsesTheSamePolicy) {
  const TempDir dir;
  const fs::path study = dir.write("t.ini",
                                   "[uncertainty]\nm1 = normal 80%\n[tuning]\nrobust = true\nomega0_1 = 5 15\n"
                                   "max_evaluations = 3\nensemble_samples = 16\nverification_samples = 200\n"
                                   "[sim]\nt_end = 1\n[output]\nplots = false\n");
  std::map<std::string, std::size_t> failures;
  for (const char* policy : {"reject", "resample"}) {
    const fs::path out = dir.path() / policy;
    std::string err;
    const int code = run({"tune", study.string(), "--uncertainty.non_physical", policy, "--out", out.string()}, dir.path(), &err);
    ASSERT_TRUE(code == 0 || code == 3) << err;
    failures[policy] = json::parse(read(out / "summary.json"))["robust"]["fresh_ensemble"]["tuned"]["failures"].get<std::size_t>();
  }
  // reject: the verification ensemble's non-physical draws are failures; resample leaves none.
  EXPECT_GT(failures["reject"], 0u);
  EXPECT_EQ(failures["resample"], 0u);
}

// Resuming a killed `flgrip tune` or `flgrip study` (docs/study.md, "Interrupted runs"; docs/tuning.md,
// "Resuming"): the rerun of the same command keeps what was finished, replays the checkpointed
// evaluations and gives the outputs of an uninterrupted run, byte for byte, timing fields aside.
namespace {

void strip_timing(json& j) {
  if (j.is_object()) {
    // Timing, and the run's own accounting of what it computed and what it resumed.
    for (const char* key : {"time_s", "wall_time_s", "samples_per_s", "samples_computed", "samples_resumed", "threads",
                            "checkpoint"})
      j.erase(key);
    for (auto& [key, value] : j.items()) strip_timing(value);
  } else if (j.is_array()) {
    for (json& value : j) strip_timing(value);
  }
}

// A result file with its timing aside: JSON without its time keys; text with durations and rates masked.
std::string without_timing(const std::string& name, const std::string& text) {
  if (fs::path(name).extension() == ".json") {
    json j = json::parse(text);
    strip_timing(j);
    return j.dump(1);
  }
  static const std::regex timing(R"([0-9][0-9.e+-]*( ms\b| s\b| samples/s| computed in| threads))");
  static const std::regex resumed(R"(, [0-9]+ resumed from a checkpoint)");
  return std::regex_replace(std::regex_replace(text, resumed, ""), timing, "#$1");
}

// Every file under a and b, the same names and the same bytes (timing aside).
void expect_same_result(const fs::path& a, const fs::path& b) {
  const auto x = snapshot(a), y = snapshot(b);
  std::vector<std::string> names_x, names_y;
  for (const auto& [name, text] : x) names_x.push_back(name);
  for (const auto& [name, text] : y) names_y.push_back(name);
  ASSERT_EQ(names_x, names_y);
  ASSERT_GT(names_x.size(), 3u);
  for (const auto& [name, text] : x) EXPECT_EQ(without_timing(name, text), without_timing(name, y.at(name))) << name;
}

std::uintmax_t size_of(const fs::path& p) {
  std::error_code ec;
  const std::uintmax_t n = fs::file_size(p, ec);
  return ec ? 0 : n;
}

bool has_entry(const fs::path& dir, const std::string& prefix) {
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(dir, ec))
    if (e.path().filename().string().rfind(prefix, 0) == 0) return true;
  return false;
}

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

struct Finished {
  int code;
  std::string out, err;
};
Finished finish(const std::vector<std::string>& args, const fs::path& log_dir) {
  Process p(args, log_dir);
  const int code = p.wait();
  return {code, p.out(), p.err()};
}

// A digital tuning problem under torque limits (COBYLA), small.
const char* kTuning =
    "[controller]\nsample_period = 0.001\ndelay_samples = 1\n[tuning]\nomega0_1 = 3 30\nomega0_2 = 3 30\nzeta1 = 0.4 1.6\n"
    "ta = 0.8 3\ntau_max1 = 0.006\ntau_max2 = 0.002\nmax_evaluations = 40\n[sim]\nt_end = 7\n[output]\nplots = false\n";

}  // namespace

TEST(StudyResumeTune, KilledAfterSomeEvaluationsReplaysThemToIdenticalOutputs) {
  const TempDir dir;
  const fs::path nominal = dir.write("n.ini", kTuning);
  // Robust over an ensemble (killed in its second back-off round, after 10 + 4 evaluations), and the smooth evaluator with exact gradients.
  std::string robust_text = kTuning;
  robust_text.replace(robust_text.find("max_evaluations = 40"), 20, "max_evaluations = 10");
  const fs::path robust = dir.write("r.ini", robust_text +
                                                 "[uncertainty]\nm1 = uniform 10%\npayload_mass = uniform 0 0.002\n"
                                                 "[tuning]\nrobust = true\nensemble_samples = 8\n"
                                                 "verification_samples = 60\nbackoff_rounds = 2\n");
  const fs::path smooth = dir.write("g.ini", "[tuning]\nalgorithm = slsqp\nomega0_1 = 5 20\nta = 0.8 3\n"
                                             "tau_max1 = 0.0048065\nmax_evaluations = 20\n[output]\nplots = false\n");
  const fs::path out = dir.path() / "out", reference = dir.path() / "reference";
  const fs::path checkpoint = dir.path() / ".out.tune-checkpoint";
  for (const auto& [study, abort_after] : {std::pair{nominal, 7}, std::pair{robust, 14}, std::pair{smooth, 4}}) {
    SCOPED_TRACE(study.filename().string());
    const Finished fresh = finish({"tune", study.string(), "--out", out.string()}, dir.path());
    ASSERT_TRUE(fresh.code == 0 || fresh.code == 3) << fresh.err;
    EXPECT_FALSE(fs::exists(checkpoint)) << "a finished tuning removes its checkpoint";
    fs::remove_all(reference);
    fs::rename(out, reference);
    const int killed = finish({"tune", study.string(), "--out", out.string(), "--abort-after-evaluations",
                               std::to_string(abort_after)}, dir.path()).code;
    ASSERT_EQ(killed, 137);
    EXPECT_FALSE(fs::exists(out));
    ASSERT_TRUE(fs::exists(checkpoint));
    const Finished again = finish({"tune", study.string(), "--out", out.string()}, dir.path());
    EXPECT_EQ(again.code, fresh.code) << again.err;
    EXPECT_NE(again.err.find("resuming: " + std::to_string(abort_after) + " checkpointed evaluations"), std::string::npos)
        << again.err;
    EXPECT_NE(again.err.find(std::to_string(abort_after) + " evaluations replayed from the checkpoint"), std::string::npos)
        << again.err;
    expect_same_result(reference, out);
    EXPECT_FALSE(fs::exists(checkpoint));
    fs::remove_all(out);
  }
}

TEST(TuneResume, TornAndCorruptRecordsAreDroppedAndRecomputedAndAForeignCheckpointRefused) {
  const TempDir dir;
  const fs::path study = dir.write("n.ini", kTuning), out = dir.path() / "out", reference = dir.path() / "reference";
  const fs::path checkpoint = dir.path() / ".out.tune-checkpoint";
  const int code = finish({"tune", study.string(), "--out", reference.string()}, dir.path()).code;
  ASSERT_TRUE(code == 0 || code == 3) << code;  // 3: flagged (kTuning's optimum sits on its bounds)
  ASSERT_EQ(finish({"tune", study.string(), "--out", out.string(), "--abort-after-evaluations", "9"}, dir.path()).code, 137);
  // A torn last record (killed mid-write): dropped, the 8 before it replay.
  fs::resize_file(checkpoint, size_of(checkpoint) - 10);
  const Finished torn = finish({"tune", study.string(), "--out", out.string(), "--abort-after-evaluations", "1"}, dir.path());
  EXPECT_EQ(torn.code, 137);
  EXPECT_NE(torn.err.find("resuming: 8 checkpointed evaluations"), std::string::npos) << torn.err;
  EXPECT_EQ(torn.err.find("corrupt"), std::string::npos) << torn.err;
  // Zero-fill a record in the middle (as a crash of the file system might): it and all after it go.
  const std::uintmax_t size = size_of(checkpoint);
  ASSERT_GT(size, 1000u);
  {
    std::fstream f(checkpoint, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(size / 2));
    const std::string zeros(64, '\0');
    f.write(zeros.data(), static_cast<std::streamsize>(zeros.size()));
  }
  const fs::path kept = dir.path() / "kept";
  fs::copy_file(checkpoint, kept);
  // Another configuration into the same output: refused, one line, exit 2, the checkpoint untouched.
  const Finished other = finish({"tune", study.string(), "--out", out.string(), "--tuning.seed", "7"}, dir.path());
  EXPECT_EQ(other.code, 2) << other.err;
  EXPECT_EQ(std::count(other.err.begin(), other.err.end(), '\n'), 1) << other.err;
  EXPECT_NE(other.err.find("another configuration"), std::string::npos) << other.err;
  EXPECT_EQ(read(checkpoint), read(kept));
  EXPECT_FALSE(fs::exists(out));
  const Finished again = finish({"tune", study.string(), "--out", out.string()}, dir.path());
  EXPECT_EQ(again.code, code) << again.err;
  EXPECT_NE(again.err.find("corrupt record"), std::string::npos) << again.err;
  EXPECT_NE(again.err.find("resuming: "), std::string::npos) << again.err;
  EXPECT_EQ(again.err.find("resuming: 9 "), std::string::npos) << "the corrupt record must not be replayed";
  EXPECT_EQ(again.err.find(" 0 evaluations replayed"), std::string::npos) << again.err;
  EXPECT_EQ(read(out / "history.csv"), read(reference / "history.csv"));
  EXPECT_EQ(read(out / "tuned.ini"), read(reference / "tuned.ini"));
  // A symlink planted as the checkpoint: refused, its target untouched.
  const fs::path target = dir.write("target.txt", "precious\n");
  fs::create_symlink(target, dir.path() / ".linked.tune-checkpoint");
  const Finished linked = finish({"tune", study.string(), "--out", (dir.path() / "linked").string()}, dir.path());
  EXPECT_EQ(linked.code, 2) << linked.err;
  EXPECT_NE(linked.err.find("symbolic link"), std::string::npos) << linked.err;
  EXPECT_EQ(read(target), "precious\n");
  EXPECT_FALSE(fs::exists(dir.path() / "linked"));
}

namespace {

// The flagship on a reduced size (as in cli_test), its robustness stage in 3 chunks (256, 256, 8).
std::vector<std::string> small_study(const fs::path& out, const std::vector<std::string>& more = {}) {
  std::vector<std::string> args = {"study", std::string(FLGRIP_SOURCE_DIR) + "/studies/gripper.ini", "--out", out.string(),
                                   "--identification.repetitions", "0", "--identification.design_evaluations", "60",
                                   // the reduced design may flag the identification (m1 near 5 %): go on
                                   "--identification.continue_when_flagged", "true",
                                   "--tuning.max_evaluations", "15", "--tuning.ensemble_samples", "8",
                                   "--tuning.verification_samples", "60", "--tuning.backoff_rounds", "1",
                                   "--robustness.samples", "520", "--robustness.envelope_samples", "0",
                                   "--robustness.sweeps", "false", "--output.plots", "false"};
  args.insert(args.end(), more.begin(), more.end());
  return args;
}

// One uninterrupted run of the reduced flagship for the suite, made under the name the tests use.
class StudyResume : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    const Finished r = finish(small_study(dir_->path() / "out"), dir_->path());
    code_ = r.code;
    fs::rename(dir_->path() / "out", dir_->path() / "reference");
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  void SetUp() override { ASSERT_TRUE(code_ == 0 || code_ == 3) << "the reference run failed"; }
  void TearDown() override {
    fs::remove_all(out());
    fs::remove_all(work());
  }
  static fs::path dir() { return dir_->path(); }
  static fs::path out() { return dir() / "out"; }
  static fs::path work() { return dir() / ".out.work"; }
  static fs::path reference() { return dir() / "reference"; }
  // Starts the study and sends `sig` as soon as `ready` holds; the test fails unless it landed.
  template <class Ready>
  static Finished signal_when(const std::vector<std::string>& args, int sig, Ready ready) {
    Process p(args, dir());
    wait_until(p, ready);
    const bool landed = p.running();
    p.signal(sig);
    const int code = p.wait();
    EXPECT_TRUE(landed) << "the study ended before the signal: " << p.err();
    return {code, p.out(), p.err()};
  }
  static inline TempDir* dir_ = nullptr;
  static inline int code_ = -1;
};

}  // namespace

TEST_F(StudyResume, KilledInEveryStageAndBetweenStagesResumesToIdenticalOutputs) {
  const std::vector<std::string> args = small_study(out());
  // 1. kill -9 during the identification.
  Finished r = signal_when(args, SIGKILL, [&] { return has_entry(work(), ".identify.staging-"); });
  EXPECT_EQ(r.code, 128 + SIGKILL);
  EXPECT_FALSE(fs::exists(out()));
  EXPECT_FALSE(fs::exists(work() / "identify.done"));
  // 2. killed between stages: right after the identification is marked done.
  std::vector<std::string> between = args;
  between.insert(between.end(), {"--abort-after-stage", "identify"});
  r = finish(between, dir());
  EXPECT_EQ(r.code, 137) << r.err;
  EXPECT_NE(r.err.find("resuming in"), std::string::npos) << r.err;
  EXPECT_TRUE(fs::exists(work() / "identify.done"));
  // 3. Ctrl-C during the nominal tuning, once a few evaluations are checkpointed.
  r = signal_when(args, SIGINT, [&] { return size_of(work() / ".tune-nominal.tune-checkpoint") > 300; });
  EXPECT_EQ(r.code, 130) << r.err;
  EXPECT_NE(r.err.find("interrupted; the finished stages and the checkpoints are kept"), std::string::npos) << r.err;
  EXPECT_EQ(count(r.out, "finished by an earlier run"), 1u) << r.out;  // the identification is kept
  EXPECT_FALSE(fs::exists(work() / "tune-nominal.done"));
  // 4. kill -9 during the robust tuning: the nominal one replayed its checkpoint first.
  r = signal_when(args, SIGKILL, [&] { return size_of(work() / ".tune-robust.tune-checkpoint") > 300; });
  EXPECT_EQ(r.code, 128 + SIGKILL);
  EXPECT_NE(r.err.find("flgrip tune: resuming: "), std::string::npos) << r.err;
  EXPECT_TRUE(fs::exists(work() / "tune-nominal.done"));
  EXPECT_FALSE(fs::exists(work() / "tune-robust.done"));
  // 5. kill -9 during the robustness campaign, after its first chunk is checkpointed.
  const fs::path campaign = work() / ".robustness.checkpoint";
  std::uintmax_t first = 0;
  r = signal_when(args, SIGKILL, [&] {
    const std::uintmax_t n = size_of(campaign);
    if (first == 0) first = n;
    return first > 0 && n > first;
  });
  EXPECT_EQ(r.code, 128 + SIGKILL);
  EXPECT_NE(r.err.find("flgrip tune: resuming: "), std::string::npos) << r.err;
  EXPECT_EQ(count(r.out, "finished by an earlier run"), 2u) << r.out;
  EXPECT_FALSE(fs::exists(out()));
  // 6. The same command completes it, from the campaign's checkpoint.
  r = finish(args, dir());
  EXPECT_EQ(r.code, code_) << r.err;
  EXPECT_EQ(count(r.out, "finished by an earlier run"), 3u) << r.out;
  EXPECT_NE(r.err.find("flgrip robustness: resuming after"), std::string::npos) << r.err;
  expect_same_result(reference(), out());
  EXPECT_FALSE(fs::exists(work())) << "a completed study removes its work folder";
  EXPECT_TRUE(leftovers(dir()).empty());
}

TEST_F(StudyResume, SigintInTheRobustnessStageKeepsAResumableStateAndARerunAfterCompletionStartsAfresh) {
  const std::vector<std::string> args = small_study(out());
  const fs::path campaign = work() / ".robustness.checkpoint";
  std::uintmax_t first = 0;
  Finished r = signal_when(args, SIGINT, [&] {
    const std::uintmax_t n = size_of(campaign);
    if (first == 0) first = n;
    return first > 0 && n > first;
  });
  ASSERT_EQ(r.code, 130) << r.err;
  EXPECT_NE(r.err.find("interrupted in the robustness stage"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out())) << "an interrupted study commits nothing under its name";
  // What the message promises: the finished stages, the campaign's partial result and checkpoint.
  for (const char* stage : {"identify.done", "tune-nominal.done", "tune-robust.done"}) EXPECT_TRUE(fs::exists(work() / stage)) << stage;
  EXPECT_FALSE(fs::exists(work() / "robustness.done"));
  EXPECT_TRUE(json::parse(read(work() / "robustness" / "summary.json"))["partial"].get<bool>());
  EXPECT_TRUE(fs::exists(campaign));
  r = finish(args, dir());
  EXPECT_EQ(r.code, code_) << r.err;
  EXPECT_EQ(count(r.out, "finished by an earlier run"), 3u) << r.out;
  EXPECT_NE(r.err.find("flgrip robustness: resuming after"), std::string::npos) << r.err;
  expect_same_result(reference(), out());
  EXPECT_FALSE(fs::exists(work()));
  // A rerun after completion runs every stage again and replaces the study's folder.
  r = finish(small_study(out(), {"--robustness.seed", "2028"}), dir());
  EXPECT_EQ(r.code, code_) << r.err;
  EXPECT_EQ(count(r.out, "finished by an earlier run"), 0u) << r.out;
  EXPECT_NE(read(out() / "robustness" / "samples.csv"), read(reference() / "robustness" / "samples.csv"));
  EXPECT_EQ(without_timing("x.json", read(out() / "tune-robust" / "summary.json")),
            without_timing("x.json", read(reference() / "tune-robust" / "summary.json")));
  EXPECT_FALSE(fs::exists(work()));
  EXPECT_TRUE(leftovers(dir()).empty());
}

TEST_F(StudyResume, AWorkFolderOfAnotherConfigurationOrInUseIsRefused) {
  std::vector<std::string> args = small_study(out());
  args.insert(args.end(), {"--abort-after-stage", "identify"});
  ASSERT_EQ(finish(args, dir()).code, 137);
  const auto before = snapshot(work());
  // Another configuration into the same output: refused before any work, exit 2, one line.
  Finished r = finish(small_study(out(), {"--robustness.seed", "9"}), dir());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find(".out.work"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("another configuration"), std::string::npos) << r.err;
  EXPECT_EQ(r.out.find("== 1/4"), std::string::npos) << "no stage may start";
  EXPECT_EQ(snapshot(work()), before);
  // A running study holds the work folder's lock: a second one is refused.
  const int fd = ::open(work().c_str(), O_RDONLY | O_DIRECTORY);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX | LOCK_NB), 0);
  r = finish(small_study(out()), dir());
  ::close(fd);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("locked"), std::string::npos) << r.err;
  EXPECT_EQ(snapshot(work()), before);
  // A symlink planted as the work folder: refused, its target untouched.
  fs::remove_all(work());
  const fs::path target = dir() / "elsewhere";
  fs::create_directory(target);
  std::ofstream(target / "notes.txt") << "mine\n";
  fs::create_directory_symlink(target, work());
  r = finish(small_study(out()), dir());
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("symbolic link"), std::string::npos) << r.err;
  EXPECT_EQ(read(target / "notes.txt"), "mine\n");
  EXPECT_EQ(std::distance(fs::directory_iterator(target), fs::directory_iterator()), 1);
  fs::remove(work());
  fs::remove_all(target);
}

TEST_F(StudyResume, AnIoErrorInAStageLeavesTheWorkFolderForTheSameCommand) {
  std::vector<std::string> args = small_study(out());
  std::vector<std::string> tuned = args;
  tuned.insert(tuned.end(), {"--abort-after-stage", "tune-robust"});
  ASSERT_EQ(finish(tuned, dir()).code, 137);
  // Files may not grow beyond 32 KiB, as on a full disk: the campaign's first chunk cannot be written.
  std::string err;
  EXPECT_EQ(run(args, dir(), &err, 32768), 1) << err;
  EXPECT_NE(err.find("flgrip study: failed: "), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(out()));
  for (const char* stage : {"identify.done", "tune-nominal.done", "tune-robust.done"}) EXPECT_TRUE(fs::exists(work() / stage)) << stage;
  const Finished r = finish(args, dir());
  EXPECT_EQ(r.code, code_) << r.err;
  EXPECT_EQ(count(r.out, "finished by an earlier run"), 3u) << r.out;
  expect_same_result(reference(), out());
  EXPECT_FALSE(fs::exists(work()));
}

// ---- data loss (issue 10): flgrip replaces only a folder it made ---------------------------------

namespace {

const char* kShortSim = "[sim]\nt_end = 1\n[output]\nplots = false\n";

// Every entry under `dir` (links not followed): a regular file's bytes, else its kind.
std::map<std::string, std::string> entries(const fs::path& dir) {
  std::map<std::string, std::string> files;
  for (const fs::directory_entry& e : fs::recursive_directory_iterator(dir)) {
    const fs::file_status s = e.symlink_status();
    files[fs::relative(e.path(), dir).string()] =
        fs::is_regular_file(s) ? read(e.path()) : fs::is_symlink(s) ? "-> " + fs::read_symlink(e.path()).string() : "<dir>";
  }
  return files;
}

}  // namespace

TEST(Faults, OutputFoldersWithTheUsersFilesAreLeftByteIdentical) {
  const TempDir dir;
  const fs::path myexp = dir.path() / "myexp";
  fs::create_directories(myexp / "raw");
  std::ofstream(myexp / "study.ini") << kShortSim;
  std::ofstream(myexp / "notes.txt") << "what I did on Monday\n";
  std::ofstream(myexp / "raw" / "run1.csv") << "t,q1\n0,1\n";
  // [output] dir in an included file names the user's folder too.
  dir.write("part.ini", "[output]\ndir = " + myexp.string() + "\n");
  const fs::path with_include = dir.write("inc.ini", "[study]\ninclude = part.ini\n[sim]\nt_end = 1\n");
  const fs::path robust = dir.write("r.ini", "[uncertainty]\nm1 = uniform 10%\n[robustness]\nsamples = 20\n[sim]\nt_end = 1\n");
  const fs::path tune = dir.write("t.ini", "[tuning]\nomega0_1 = 5 15\nmax_evaluations = 3\n[sim]\nt_end = 1\n");
  const auto before = entries(myexp);
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"simulate", (myexp / "study.ini").string(), "--out", myexp.string()},
        {"simulate", with_include.string()},
        {"robustness", robust.string(), "--out", myexp.string() + "/"},
        {"tune", tune.string(), "--out", myexp.string()},
        {"study", tune.string(), "--out", myexp.string()},
        {"identify", with_include.string()}}) {
    SCOPED_TRACE(args[0] + " " + args[1]);
    std::string err;
    EXPECT_EQ(run(args, dir.path(), &err), 2) << err;
    EXPECT_NE(err.find("output dir " + myexp.string()), std::string::npos) << err;
    EXPECT_NE(err.find("holds no .flgrip-result marker"), std::string::npos) << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
    EXPECT_EQ(entries(myexp), before) << "the user's folder changed";
    EXPECT_TRUE(leftovers(dir.path()).empty());
  }
}

TEST(Faults, OutputFolderThatIsASymlinkIsRefusedAndKept) {
  const TempDir dir;
  const fs::path study = dir.write("s.ini", kShortSim), real = dir.path() / "real";
  fs::create_directory(real);
  std::ofstream(real / "keep.txt") << "keep\n";
  fs::create_directory_symlink(real, dir.path() / "link");
  std::string err;
  EXPECT_EQ(run({"simulate", study.string(), "--out", (dir.path() / "link").string()}, dir.path(), &err), 2) << err;
  EXPECT_NE(err.find("is a symbolic link"), std::string::npos) << err;
  EXPECT_TRUE(fs::is_symlink(dir.path() / "link"));
  EXPECT_EQ(entries(real), (std::map<std::string, std::string>{{"keep.txt", "keep\n"}}));
  // A folder above the output may be a link.
  ASSERT_EQ(run({"simulate", study.string(), "--out", (dir.path() / "link" / "out").string()}, dir.path(), &err), 0) << err;
  EXPECT_TRUE(fs::exists(real / "out" / "trajectory.csv"));
}

TEST(Faults, RerunOfAStudyReplacesItsOwnFolderAndAVariantStudyIsRefused) {
  const TempDir dir;
  const fs::path study = dir.write("s.ini", kShortSim), out = dir.path() / "res";
  std::string err;
  ASSERT_EQ(run({"simulate", study.string(), "--out", out.string()}, dir.path(), &err), 0) << err;
  ASSERT_TRUE(fs::exists(out / ".flgrip-result"));
  EXPECT_EQ(read(out / ".flgrip-result").find(dir.path().string()), std::string::npos) << "a path in the marker";
  // The same study file again, with a changed key: its own folder is replaced.
  ASSERT_EQ(run({"simulate", study.string(), "--sim.t_end", "2", "--out", out.string()}, dir.path(), &err), 0) << err;
  EXPECT_NE(read(out / "resolved.ini").find("t_end = 2"), std::string::npos);
  // resolved.ini repeats the run: the same configuration, so it may replace the folder it lies in.
  ASSERT_EQ(run({"simulate", (out / "resolved.ini").string()}, dir.path(), &err), 0) << err;
  // A variant that includes the earlier resolved.ini inherits its name and [output] dir: refused.
  const auto before = entries(out);
  const fs::path variant = dir.write("variant.ini", "[study]\ninclude = res/resolved.ini\n[controller]\nomega0_1 = 12\n");
  EXPECT_EQ(run({"simulate", variant.string()}, dir.path(), &err), 2) << err;
  EXPECT_NE(err.find("output dir " + out.string()), std::string::npos) << err;
  EXPECT_NE(err.find("another study file with another configuration"), std::string::npos) << err;
  EXPECT_NE(err.find("another --out"), std::string::npos) << err;
  EXPECT_EQ(entries(out), before) << "the earlier result changed";
  // With its own output folder the variant runs.
  ASSERT_EQ(run({"simulate", variant.string(), "--out", (dir.path() / "variant").string()}, dir.path(), &err), 0) << err;
  EXPECT_TRUE(leftovers(dir.path()).empty());
}

TEST(Faults, StudyFileNamesWithSpacesWork) {
  const TempDir dir;
  const fs::path study = dir.write("my study.ini", kShortSim);
  std::string err;
  ASSERT_EQ(run({"simulate", study.string(), "--out", (dir.path() / "my results").string()}, dir.path(), &err), 0) << err;
  EXPECT_EQ(json::parse(read(dir.path() / "my results" / "summary.json"))["study"], "my_study");
}

// ---- campaign checkpoints (issue 10) ------------------------------------------------------------------

TEST(Faults, SymlinkPlantedAsTheCheckpointNeverHasItsTargetWritten) {
  const TempDir dir;
  const fs::path study = dir.write("c.ini", campaign()), victim = dir.write("victim", "precious\n");
  fs::create_symlink(victim, dir.path() / ".out.checkpoint");
  std::string err;
  EXPECT_EQ(run({"robustness", study.string(), "--out", (dir.path() / "out").string()}, dir.path(), &err), 2) << err;
  EXPECT_NE(err.find((dir.path() / ".out.checkpoint").string() + ": the campaign checkpoint is a symbolic link"),
            std::string::npos) << err;
  EXPECT_EQ(read(victim), "precious\n");
  EXPECT_TRUE(fs::is_symlink(dir.path() / ".out.checkpoint"));
  EXPECT_FALSE(fs::exists(dir.path() / "out"));
  EXPECT_TRUE(leftovers(dir.path()).empty());
}

TEST(Faults, CheckpointOfAnotherSeedIsRefusedAndAConcurrentRunIsLockedOut) {
  const TempDir dir;
  const fs::path study = dir.write("c.ini", campaign()), out = dir.path() / "out", fresh = dir.path() / "fresh";
  const fs::path checkpoint = dir.path() / ".out.checkpoint";
  ASSERT_EQ(run({"robustness", study.string(), "--out", fresh.string()}, dir.path()), 0);
  // Campaign A (the study's seed 4) is killed after 2 chunks; campaign B (seed 5) into the same output.
  ASSERT_EQ(run({"robustness", study.string(), "--abort-after-chunks", "2", "--out", out.string()}, dir.path()), 137);
  const std::string kept = read(checkpoint);
  std::string err;
  EXPECT_EQ(run({"robustness", study.string(), "--robustness.seed", "5", "--out", out.string()}, dir.path(), &err), 2);
  EXPECT_NE(err.find(checkpoint.string() + ": the campaign checkpoint belongs to another configuration"), std::string::npos)
      << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_EQ(read(checkpoint), kept) << "the other campaign's checkpoint was touched";
  // While A resumes, a second run into the same output (even the same campaign) is refused.
  Process a({"robustness", study.string(), "--out", out.string()}, dir.path());
  wait_until(a, [&] { return a.err().find("resuming after") != std::string::npos; });  // A holds the checkpoint
  const bool a_running = a.running();
  const fs::path logs = dir.path() / "second";
  fs::create_directory(logs);
  const int second = run({"robustness", study.string(), "--out", out.string()}, logs, &err);
  ASSERT_EQ(a.wait(), 0) << a.err();
  if (a_running) {  // (if A had already finished, there was nothing to lock out)
    EXPECT_EQ(second, 2) << err;
    EXPECT_NE(err.find("locked by another flgrip run"), std::string::npos) << err;
  }
  EXPECT_NE(a.err().find("resuming after 512 completed samples"), std::string::npos) << a.err();
  // A ends with its own samples only.
  EXPECT_EQ(read(out / "samples.csv"), read(fresh / "samples.csv"));
  EXPECT_FALSE(fs::exists(checkpoint));
}

TEST(Faults, ZeroFilledCheckpointRecordsAreRecomputedAndSaid) {
  const TempDir dir;
  const fs::path study = dir.write("c.ini", campaign()), out = dir.path() / "out", fresh = dir.path() / "fresh";
  const fs::path checkpoint = dir.path() / ".out.checkpoint";
  ASSERT_EQ(run({"robustness", study.string(), "--out", fresh.string()}, dir.path()), 0);
  ASSERT_EQ(run({"robustness", study.string(), "--abort-after-chunks", "4", "--out", out.string()}, dir.path()), 137);
  const std::size_t header = 32, records = 1024, size = fs::file_size(checkpoint);
  ASSERT_EQ((size - header) % records, 0u);
  const std::size_t record = (size - header) / records;
  {  // zero-fill records 100..109 and 700, as a lost disk block would
    std::fstream f(checkpoint, std::ios::in | std::ios::out | std::ios::binary);
    const std::string zeros(10 * record, '\0');
    f.seekp(static_cast<std::streamoff>(header + 100 * record));
    f.write(zeros.data(), static_cast<std::streamsize>(zeros.size()));
    f.seekp(static_cast<std::streamoff>(header + 700 * record));
    f.write(zeros.data(), static_cast<std::streamsize>(record));
  }
  std::string err;
  ASSERT_EQ(run({"robustness", study.string(), "--out", out.string()}, dir.path(), &err), 0) << err;
  EXPECT_NE(err.find("11 corrupt record(s) (bad checksum, first: sample 100) dropped; recomputing them"), std::string::npos)
      << err;
  const json summary = json::parse(read(out / "summary.json"));
  EXPECT_EQ(summary["checkpoint"]["resumed_samples"], 1024);
  EXPECT_EQ(summary["checkpoint"]["corrupt_records_recomputed"], 11);
  EXPECT_EQ(read(out / "samples.csv"), read(fresh / "samples.csv"));
  EXPECT_EQ(json::parse(read(fresh / "summary.json"))["checkpoint"]["corrupt_records_recomputed"], 0);
}

// ---- Paths never executed; Ctrl-C in every phase; the memory bound; resumed runs' figures ----
namespace {

// Like Process, with a working directory, an address-space limit (RLIMIT_AS, as `ulimit -v`) and
// any program (looked up on PATH), e.g. mpirun.
class Child {
 public:
  Child(const std::vector<std::string>& argv, const fs::path& log_dir, const fs::path& cwd = {}, rlim_t address_space = 0)
      : out_(log_dir / "stdout"), err_(log_dir / "stderr") {
    pid_ = ::fork();
    if (pid_ == 0) {
      ::setpgid(0, 0);  // its own process group: the test signals only what it started
      const int o = ::open(out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int e = ::open(err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      ::dup2(o, STDOUT_FILENO);
      ::dup2(e, STDERR_FILENO);
      if (!cwd.empty() && ::chdir(cwd.c_str()) != 0) ::_exit(126);
      if (address_space > 0) {
        const rlimit limit{address_space, address_space};
        ::setrlimit(RLIMIT_AS, &limit);
      }
      ::setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
      ::setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
      std::vector<std::string> args = argv;
      std::vector<char*> c;
      for (std::string& a : args) c.push_back(a.data());
      c.push_back(nullptr);
      ::execvp(c[0], c.data());
      ::_exit(127);
    }
  }
  void signal(int sig) const { ::kill(pid_, sig); }
  bool running() {
    if (done_) return false;
    if (::waitpid(pid_, &status_, WNOHANG) == pid_) done_ = true;
    return !done_;
  }
  int wait() {
    if (!done_) {
      ::waitpid(pid_, &status_, 0);
      done_ = true;
    }
    return WIFEXITED(status_) ? WEXITSTATUS(status_) : 128 + WTERMSIG(status_);
  }
  std::string out() const { return read(out_); }
  std::string err() const { return read(err_); }

 private:
  pid_t pid_ = -1;
  int status_ = 0;
  bool done_ = false;
  fs::path out_, err_;
};

bool on_path(const std::string& program) {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path != nullptr ? path : "");
  for (std::string d; std::getline(dirs, d, ':');)
    if (!d.empty() && ::access((fs::path(d) / program).c_str(), X_OK) == 0) return true;
  return false;
}

std::vector<std::string> files_starting_with(const fs::path& dir, const std::string& prefix) {
  std::vector<std::string> names;
  for (const fs::directory_entry& e : fs::recursive_directory_iterator(dir))
    if (e.path().filename().string().rfind(prefix, 0) == 0) names.push_back(e.path().string());
  return names;
}

// The size of the checkpoint that a campaign of `study` leaves once its every chunk is in: taken
// from a twin run killed after its last chunk (--abort-after-chunks), whatever the format.
std::uintmax_t full_checkpoint_size(const TempDir& dir, const fs::path& study, const std::string& twin, int chunks) {
  Child p({FLGRIP_EXE, "robustness", study.string(), "--out", (dir.path() / twin).string(), "--abort-after-chunks",
           std::to_string(chunks)},
          dir.path());
  EXPECT_EQ(p.wait(), 137) << p.err();
  const fs::path checkpoint = dir.path() / ("." + twin + ".checkpoint");
  const std::uintmax_t size = fs::file_size(checkpoint);
  fs::remove(checkpoint);
  for (const std::string& name : leftovers(dir.path()))  // the killed twin's staging folder
    if (name.rfind("." + twin + ".", 0) == 0) fs::remove_all(dir.path() / name);
  return size;
}

// Ctrl-C once the campaign's samples are all checkpointed, i.e. in the phase after it: the result
// is partial (every sample, without the phase), exit 130, and the same command completes it.
// `has_phase(out)`: whether the result in `out` holds what the phase computes.
void expect_interrupt_in_phase(const std::string& config, const std::string& phase,
                               const std::function<bool(const fs::path&)>& has_phase) {
  const TempDir dir;
  // A loose final-error spec: these campaigns are about Ctrl-C, not about a flagged result.
  std::string text = config;
  text.replace(text.find("[robustness]\n"), 13, "[robustness]\nfinal_error_limit1 = 1\nfinal_error_limit2 = 1\n");
  const fs::path study = dir.write("c.ini", text), out = dir.path() / "out1";
  const std::uintmax_t full = full_checkpoint_size(dir, study, "out0", 1);  // same length of name, same identity size
  Child p({FLGRIP_EXE, "robustness", study.string(), "--out", out.string()}, dir.path());
  const fs::path checkpoint = dir.path() / ".out1.checkpoint";
  while (p.running() && !(fs::exists(checkpoint) && fs::file_size(checkpoint) >= full))
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  p.signal(SIGINT);
  ASSERT_EQ(p.wait(), 130) << "the phase must still be running when Ctrl-C comes: " << p.err();
  EXPECT_NE(p.err().find("interrupted during " + phase), std::string::npos) << p.err();
  const json partial = json::parse(read(out / "summary.json"));
  EXPECT_TRUE(partial["partial"].get<bool>());
  EXPECT_EQ(partial["interrupted_in"], phase);
  EXPECT_EQ(partial["samples"], 256);
  EXPECT_FALSE(has_phase(out)) << "a partial result without " << phase;
  EXPECT_NE(read(out / "report.md").find("Partial result"), std::string::npos);
  EXPECT_TRUE(fs::exists(checkpoint));
  const std::string rows = read(out / "samples.csv");
  std::string err;
  ASSERT_EQ(run({"robustness", study.string(), "--out", out.string()}, dir.path(), &err), 0) << err;
  const json done = json::parse(read(out / "summary.json"));
  EXPECT_FALSE(done["partial"].get<bool>());
  EXPECT_TRUE(has_phase(out)) << phase;
  EXPECT_EQ(done["samples_resumed"], 256);
  EXPECT_EQ(done["samples_computed"], 0);
  EXPECT_EQ(read(out / "samples.csv"), rows);
  EXPECT_FALSE(fs::exists(checkpoint));
  EXPECT_TRUE(leftovers(dir.path()).empty());
}

}  // namespace

TEST(Faults, HostileOutputNameRunsNothingAndGetsItsFigures) {
  if (!on_path("gnuplot")) GTEST_SKIP() << "gnuplot is not installed";
  const TempDir dir;
  const fs::path study = dir.write("s.ini", "[sim]\nt_end = 7\n");
  // Quotes, semicolons, $(), backticks and spaces: each would create a PWNED file if run by a shell
  // (in the working directory, here dir) or by gnuplot.
  const std::string name = "o';touch PWNED1;' \"$(touch PWNED2)\" `touch PWNED3`; touch PWNED4";
  Child p({FLGRIP_EXE, "simulate", study.string(), "--out", name}, dir.path(), dir.path());
  ASSERT_EQ(p.wait(), 0) << p.err();
  EXPECT_TRUE(files_starting_with(dir.path(), "PWNED").empty());
  const fs::path out = dir.path() / name;
  for (const char* figure : {"position_link1.png", "position_link1.svg", "tracking_errors.png", "torques.svg"})
    EXPECT_TRUE(fs::exists(out / figure)) << figure;
  EXPECT_EQ(p.out().find("note:"), std::string::npos) << p.out();
  EXPECT_FALSE(fs::exists(out / "gnuplot.log"));
}

TEST(Faults, SigintDuringTheSobolPhaseLeavesAResumablePartialResult) {
  expect_interrupt_in_phase(
      "[uncertainty]\nm1 = uniform 10%\nl2 = uniform 10%\n[robustness]\nsamples = 256\nseed = 4\nthreads = 1\n"
      "sensitivity = true\nsensitivity_samples = 5000\nsweeps = false\nenvelope_samples = 0\n[output]\nplots = false\n",
      "the Sobol indices", [](const fs::path& out) { return !json::parse(read(out / "summary.json"))["sensitivity"].is_null(); });
}

TEST(Faults, SigintDuringTheSweepsLeavesAResumablePartialResult) {
  expect_interrupt_in_phase(
      "[uncertainty]\nm1 = uniform 10%\nl1 = uniform 10%\nm2 = uniform 10%\nl2 = uniform 10%\npayload_mass = uniform 0 "
      "0.001\n[robustness]\nsamples = 256\nseed = 4\nthreads = 1\nsweeps = true\nsweep_points = 1001\n"
      "envelope_samples = 0\n[output]\nplots = false\n",
      "the sweeps", [](const fs::path& out) { return fs::exists(out / "oat.csv") && fs::exists(out / "corners.csv"); });
}

TEST(Faults, SigintDuringTheEnvelopesLeavesAResumablePartialResult) {
  expect_interrupt_in_phase(
      "[uncertainty]\nm1 = uniform 10%\n[robustness]\nsamples = 256\nseed = 4\nthreads = 1\nsweeps = false\n"
      "envelope_samples = 256\n[controller]\nsample_period = 0.001\n[output]\nplots = false\n",
      "the envelopes", [](const fs::path& out) { return fs::exists(out / "envelopes.csv"); });
}

TEST(Faults, ACampaignLargerThanTheMemoryLimitIsRefusedBeforeAnyWork) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer reserves terabytes of shadow memory at start, beyond any ulimit -v (build/ runs it)";
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
  GTEST_SKIP() << "AddressSanitizer reserves terabytes of shadow memory at start, beyond any ulimit -v (build/ runs it)";
#endif
#endif
  const TempDir dir;
  const fs::path study = dir.write("c.ini", campaign()), out = dir.path() / "out";
  // 1e7 samples hold about 6 GB; under `ulimit -v` of 1 GB it used to die with std::bad_alloc (exit 1).
  const rlim_t limit = rlim_t{1} << 30;
  Child big({FLGRIP_EXE, "robustness", study.string(), "--robustness.samples", "10000000", "--out", out.string()},
            dir.path(), {}, limit);
  ASSERT_EQ(big.wait(), 2) << big.err();
  const std::string err = big.err();
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_NE(err.find("robustness.samples = 10000000: needs about "), std::string::npos) << err;
  EXPECT_NE(err.find(" GB of memory, more than the "), std::string::npos) << err;
  EXPECT_NE(err.find("RLIMIT_AS"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(dir.path() / ".out.checkpoint"));
  EXPECT_TRUE(leftovers(dir.path()).empty());
  // Under the same limit a campaign that fits runs.
  Child small({FLGRIP_EXE, "robustness", study.string(), "--robustness.samples", "1000", "--out", out.string()},
              dir.path(), {}, limit);
  EXPECT_EQ(small.wait(), 0) << small.err();
}

TEST(Faults, SigintToMpirunMpiRanksLeaveAResumablePartialResult) {
  if (!on_path("mpirun")) GTEST_SKIP() << "mpirun is not installed";
  const TempDir dir;
  // The full-size campaign on a four times longer move (the same chunks of 256), at smoke size too:
  // two ranks finish the usual campaign in about a second, less than mpirun may take to pass the
  // signal on.
  std::string text = campaign();
  const std::string samples_key = "samples = " + std::to_string(campaign_samples());
  text.replace(text.find(samples_key), samples_key.size(), "samples = 10240");
  text.replace(text.find("[sim]\n"), 6, "[sim]\nt_end = 32\n");
  const fs::path study = dir.write("c.ini", text), fresh = dir.path() / "fresh", out = dir.path() / "out";
  ASSERT_EQ(run({"robustness", study.string(), "--out", fresh.string()}, dir.path()), 0);
  const std::vector<std::string> mpirun = {"mpirun", "--oversubscribe", "--bind-to", "none", "-np", "2", FLGRIP_EXE,
                                           "robustness", study.string(), "--out", out.string()};
  Child p(mpirun, dir.path());
  // Once a chunk is checkpointed (the checkpoint grew), Ctrl-C: mpirun sends the ranks SIGTERM.
  const fs::path checkpoint = dir.path() / ".out.checkpoint";
  while (p.running() && !fs::exists(checkpoint)) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  std::error_code ec;
  const std::uintmax_t opened = fs::file_size(checkpoint, ec);
  while (p.running() && fs::file_size(checkpoint, ec) == opened) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  ASSERT_TRUE(p.running()) << "the campaign must still run when Ctrl-C comes: " << p.err();
  p.signal(SIGINT);
  p.wait();  // mpirun's own exit code says only that the job was interrupted
  EXPECT_NE(p.err().find("interrupted after"), std::string::npos) << p.err();
  const json partial = json::parse(read(out / "summary.json"));
  EXPECT_TRUE(partial["partial"].get<bool>());
  EXPECT_EQ(partial["ranks"], 2);
  const std::size_t samples = partial["samples"].get<std::size_t>();
  EXPECT_GT(samples, 0u);
  EXPECT_LT(samples, 10240u);
  EXPECT_EQ(samples % 256, 0u) << "a partial result holds whole chunks";
  const auto rows = csv_rows(read(out / "samples.csv")), full = csv_rows(read(fresh / "samples.csv"));
  ASSERT_EQ(rows.size(), samples);
  for (std::size_t i = 0; i < rows.size(); ++i) EXPECT_EQ(rows[i], full[i]) << i;
  EXPECT_TRUE(leftovers(dir.path()).empty());
  // The same command completes it.
  Child again(mpirun, dir.path());
  ASSERT_EQ(again.wait(), 0) << again.err();
  EXPECT_EQ(read(out / "samples.csv"), read(fresh / "samples.csv"));
  EXPECT_EQ(json::parse(read(out / "summary.json"))["samples_resumed"], samples);
}

// Killed after its last stage: the rerun keeps all four and reads each one's result from its folder
// with the readers a user's files go through (report/*_report.hpp), as the uninterrupted run handed
// them over in memory, and ends with the same outputs.
TEST_F(StudyResume, KilledAfterTheLastStageResumesFromTheStageFoldersToIdenticalOutputs) {
  const std::vector<std::string> args = small_study(out());
  std::vector<std::string> killed = args;
  killed.insert(killed.end(), {"--abort-after-stage", "robustness"});
  Finished r = finish(killed, dir());
  EXPECT_EQ(r.code, 137) << r.err;
  EXPECT_TRUE(fs::exists(work() / "robustness.done"));
  EXPECT_FALSE(fs::exists(out()));
  r = finish(args, dir());
  EXPECT_EQ(r.code, code_) << r.err;
  EXPECT_EQ(count(r.out, "finished by an earlier run"), 4u) << r.out;
  expect_same_result(reference(), out());
  EXPECT_FALSE(fs::exists(work()));
}
