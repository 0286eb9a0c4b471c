// Fault tests of the flgrip executable: a Monte-Carlo campaign killed with SIGKILL at seeded random
// points resumes to byte-identical results; an external SIGINT stops it cleanly with a partial
// result marked partial; a full disk (RLIMIT_FSIZE) is an I/O error (exit 1) that leaves earlier
// results intact; samples that make the integrator fail or draw non-physical parameters are
// counted with their reason, never lost. (cli_test covers the hidden --abort-after-chunks and
// --interrupt-after-chunks hooks; these use real signals from outside.)
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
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
// smoke size, tests/smoke.hpp: the kill delays scale with the run's own duration).
std::size_t campaign_samples() { return flgrip::test::full_or_smoke("campaign samples", 10240, 2560); }
std::string campaign() {
  return "[uncertainty]\nm1 = uniform 10%\nl2 = normal 5% truncate 0.03 0.05\n"
         "[robustness]\nsamples = " + std::to_string(campaign_samples()) +
         "\nseed = 4\nthreads = 1\nsweeps = false\nenvelope_samples = 0\n"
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
  EXPECT_LT(samples, campaign_samples());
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
                                   "envelope_samples = 0\n[sim]\nt_end = 1\n[output]\nplots = false\n");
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
                                   "sweeps = false\nenvelope_samples = 0\n[sim]\nt_end = 1\nmax_steps = 1500\n"
                                   "[output]\nplots = false\n");
  const fs::path out = dir.path() / "out";
  ASSERT_EQ(run({"robustness", study.string(), "--out", out.string()}, dir.path()), 0);
  const json j = json::parse(read(out / "summary.json"));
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
                                   "sweeps = false\nenvelope_samples = 0\n[sim]\nt_end = 1\n[output]\nplots = false\n");
  std::map<std::string, json> summary;
  std::map<std::string, std::vector<std::map<std::string, std::string>>> rows;
  for (const char* policy : {"reject", "resample", "truncate"}) {
    const fs::path out = dir.path() / policy;
    ASSERT_EQ(run({"robustness", study.string(), "--uncertainty.non_physical", policy, "--out", out.string()}, dir.path()), 0);
    summary[policy] = json::parse(read(out / "summary.json"));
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
                                   "sweeps = false\nenvelope_samples = 0\n[sim]\nt_end = 1\nmax_steps = 20000\n"
                                   "[output]\nplots = false\n");
  // (A link clipped to 1e-3 of its length is a very stiff plant: the step limit fails it quickly.)
  std::map<std::string, json> summary;
  std::map<std::string, std::vector<std::map<std::string, std::string>>> rows;
  for (const char* policy : {"reject", "resample", "truncate"}) {
    const fs::path out = dir.path() / policy;
    std::string err;
    ASSERT_EQ(run({"robustness", study.string(), "--uncertainty.non_physical", policy, "--out", out.string()}, dir.path(),
                  &err),
              0)
        << err;
    summary[policy] = json::parse(read(out / "summary.json"));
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
