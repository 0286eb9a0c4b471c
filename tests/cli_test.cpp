// Study-file loading and the flgrip executable end to end: every bad input gives exit code 2 and
// a one-line message naming the file (and line or key), the value and the rule, and writes
// nothing; good inputs give outputs that agree with the library.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "flgrip/cli/stages.hpp"
#include "flgrip/cli/study_file.hpp"
#include "flgrip/core/error.hpp"
#include "flgrip/model/dynamics.hpp"
#include "flgrip/model/parameters.hpp"
#include "flgrip/sim/simulate.hpp"
#include "smoke.hpp"

namespace fs = std::filesystem;
using flgrip::InputError;
using flgrip::cli::load_simulation_study;
using flgrip::cli::po::variables_map;

namespace {

class TempDir {
 public:
  TempDir() {
    path_ = fs::temp_directory_path() / ("flgrip-cli-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter_++));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  fs::path write(const std::string& name, const std::string& text) const {
    std::ofstream(path_ / name) << text;
    return path_ / name;
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
  static inline int counter_ = 0;
};

std::string read(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

variables_map parse_overrides(const std::vector<std::string>& args) {
  namespace po = flgrip::cli::po;
  variables_map vm;
  po::store(po::command_line_parser(args).options(flgrip::cli::simulation_study_options()).run(), vm);
  return vm;
}

std::string load_error(const std::string& file, const std::vector<std::string>& overrides = {}) {
  try {
    load_simulation_study(file, parse_overrides(overrides));
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

struct CommandResult {
  int code;
  std::string out, err;
};

CommandResult run_flgrip(const std::string& args, const fs::path& dir) {
  const fs::path out = dir / "stdout.txt", err = dir / "stderr.txt";
  const std::string cmd = std::string(FLGRIP_EXE) + " " + args + " >" + out.string() + " 2>" + err.string();
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, read(out), read(err)};
}

using nlohmann::json;

// The flags of a summary.json as "stage/check" strings.
std::vector<std::string> flag_ids(const json& summary) {
  std::vector<std::string> ids;
  for (const json& f : summary.at("flags")) ids.push_back(f.at("stage").get<std::string>() + "/" + f.at("check").get<std::string>());
  return ids;
}

bool has(const std::vector<std::string>& ids, const std::string& id) { return std::find(ids.begin(), ids.end(), id) != ids.end(); }

// A catalogue of broken study files: content, the location the message must name, and a piece
// of the rule it must state.
struct BadInput {
  const char* name;
  const char* content;
  const char* location;  // appended to the file name, e.g. ":2"
  const char* key_and_rule;
};

const BadInput kBadInputs[] = {
    {"negative_mass", "[plant]\nm1 = -1\n", ":2", "plant.m1 = -1: must be a finite number > 0"},
    {"zero_length", "[plant]\nl2 = 0\n", ":2", "plant.l2 = 0: must be a finite number > 0"},
    {"nan_mass", "[plant]\nm2 = nan\n", ":2", "plant.m2 = nan: must be a finite number > 0"},
    {"inf_length", "[plant]\nl1 = inf\n", ":2", "plant.l1 = inf: must be a finite number > 0"},
    {"negative_friction", "[plant]\nviscous2 = -1e-3\n", ":2", "plant.viscous2 = -0.001: must be a finite number >= 0"},
    {"negative_payload", "[plant]\n\npayload_mass = -0.1\n", ":3", "plant.payload_mass = -0.1"},
    {"model_negative_mass", "[controller_model]\nm1 = -2\n", ":2", "controller_model.m1 = -2"},
    {"unknown_key", "[plant]\nmass1 = 1\n", ":2", "unknown key plant.mass1"},
    {"unknown_section", "[plnt]\nm1 = 1\n", ":1", "unknown section [plnt]"},
    {"duplicate_key", "[plant]\nm1 = 0.1\nm1 = 0.2\n", ":3", "duplicate key plant.m1"},
    {"text_in_number", "[plant]\nm1 = 0.008kg\n", ":2", "plant.m1 = 0.008kg: must be a number"},
    {"key_outside_section", "m1 = 1\n", ":1", "must be inside a [section]"},
    {"line_without_equals", "[plant]\nm1\n", ":2", "expected key = value"},
    {"ta_too_long", "[trajectory]\nta = 4\n", ":2", "trajectory.ta = 4: must be <= tf / 2"},
    {"tf_zero", "[trajectory]\ntf = 0\n", ":2", "trajectory.tf = 0: must be a finite number > 0"},
    {"ta_negative", "[trajectory]\nta = -1\n", ":2", "trajectory.ta = -1"},
    {"angle_nan", "[trajectory]\nq1_goal_deg = nan\n", ":2", "trajectory.q1_goal_deg = nan: must be a finite number"},
    {"limits_missing", "[trajectory]\nmode = limits\n", "", "trajectory.v1_max_deg_s = inf: must be given when mode = limits"},
    {"limits_key_in_times_mode", "[trajectory]\nv1_max_deg_s = 10\n", ":2", "applies only with trajectory.mode = limits"},
    {"times_key_in_limits_mode",
     "[trajectory]\nmode = limits\nv1_max_deg_s = 10\nv2_max_deg_s = 10\na1_max_deg_s2 = 10\na2_max_deg_s2 = 10\ntf = 5\n", ":7",
     "applies only with trajectory.mode = times"},
    {"bad_mode", "[trajectory]\nmode = fast\n", ":2", "trajectory.mode = fast: must be one of times, limits"},
    {"bad_law", "[controller]\nlaw = pid\n", ":2", "controller.law = pid: must be one of"},
    {"kp_in_damping_form", "[controller]\nkp1 = 10\n", ":2", "applies only with controller.gains = direct"},
    {"negative_gain", "[controller]\ngains = direct\nkd2 = -1\n", ":3", "controller.kd2 = -1: must be a finite number >= 0"},
    {"zero_torque_limit", "[controller]\ntau_max1 = 0\n", ":2", "controller.tau_max1 = 0: must be a number > 0"},
    {"delay_without_sampling", "[controller]\ndelay_samples = 1\n", ":2", "controller.delay_samples = 1: needs sample_period > 0"},
    {"delay_two", "[controller]\nsample_period = 0.001\ndelay_samples = 2\n", ":3", "controller.delay_samples = 2: must be an integer in [0, 1]"},
    {"encoder_without_sampling", "[controller]\nencoder_resolution_deg = 0.1\n", ":2", "controller.encoder_resolution_deg = 0.1: needs sample_period > 0"},
    {"negative_noise", "[controller]\nnoise_std_deg = -1\n", ":2", "controller.noise_std_deg = -1"},
    {"bad_velocity", "[controller]\nvelocity = guess\n", ":2", "controller.velocity = guess: must be one of"},
    {"bad_integrator", "[sim]\nintegrator = euler\n", ":2", "sim.integrator = euler: must be one of dopri5, rkf78, cvodes"},
    {"rtol_too_small", "[sim]\nrtol = 1e-20\n", ":2", "sim.rtol = 1e-20: must be in [1e-14, 1e-2]"},
    {"t_end_negative", "[sim]\nt_end = -8\n", ":2", "sim.t_end = -8"},
    {"max_steps_zero", "[sim]\nmax_steps = 0\n", ":2", "sim.max_steps = 0"},
    {"output_dt_zero", "[sim]\noutput_dt = 0\n", ":2", "sim.output_dt = 0: must be a finite number > 0"},
    {"bad_name", "[study]\nname = a/b\n", ":2", "study.name = a/b: may contain only"},
    {"bad_plots", "[output]\nplots = maybe\n", ":2", "output.plots = maybe: must be one of true, false"},
    {"harmonic_beyond_count", "[trajectory]\nmode = fourier\nharmonics = 2\na1_3 = 0.1\n", ":4",
     "trajectory.a1_3 = 0.1: harmonic 3 exceeds trajectory.harmonics = 2"},
    {"harmonics_in_times_mode", "[trajectory]\nharmonics = 3\n", ":2", "applies only with trajectory.mode = fourier"},
    {"fourier_key_in_times_mode", "[trajectory]\na1_1 = 0.1\n", ":2", "applies only with trajectory.mode = fourier"},
    {"goal_in_fourier_mode", "[trajectory]\nmode = fourier\nq1_goal_deg = 3\n", ":3",
     "applies only with trajectory.mode = times or limits"},
    {"zero_base_frequency", "[trajectory]\nmode = fourier\nbase_frequency = 0\n", ":3",
     "trajectory.base_frequency = 0: must be a finite number > 0"},
    {"experiment_section_in_simulate", "[experiment]\nsample_rate = 100\n", ":1", "unknown section [experiment]"},
    {"empty_file", "", "", "no keys"},
    {"only_comments", "# nothing\n; here\n", "", "no keys"},
};

}  // namespace

TEST(StudyFile, EveryBadInputNamesFileLineKeyValueAndRule) {
  const TempDir dir;
  for (const BadInput& bad : kBadInputs) {
    SCOPED_TRACE(bad.name);
    const fs::path file = dir.write(std::string(bad.name) + ".ini", bad.content);
    const std::string message = load_error(file.string());
    ASSERT_FALSE(message.empty()) << "no error for " << bad.name;
    EXPECT_EQ(message.rfind(file.string() + bad.location + ": ", 0), 0u) << message;
    EXPECT_NE(message.find(bad.key_and_rule), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << "message must be one line: " << message;
  }
}

TEST(StudyFile, MissingFileIsNamed) {
  const std::string message = load_error("no/such/study.ini");
  EXPECT_EQ(message.rfind("no/such/study.ini: cannot open study file", 0), 0u) << message;
}

TEST(StudyFile, CommandLineOverridesFileAndIsNamedInErrors) {
  const TempDir dir;
  const fs::path file = dir.write("s.ini", "[plant]\nm1 = 0.01\n");
  const auto s = load_simulation_study(file.string(), parse_overrides({"--plant.m1", "0.02"}));
  EXPECT_EQ(s.scenario.plant.m1, 0.02);
  const std::string message = load_error(file.string(), {"--plant.l1", "-3"});
  EXPECT_EQ(message.rfind("command line (--plant.l1): plant.l1 = -3: must be", 0), 0u) << message;
}

TEST(StudyFile, ControllerModelDefaultsToPlantKeyByKey) {
  const TempDir dir;
  const fs::path file = dir.write("s.ini", "[plant]\nm1 = 0.01\npayload_mass = 0.001\n[controller_model]\nm2 = 0.006\n");
  const auto s = load_simulation_study(file.string(), {});
  EXPECT_EQ(s.scenario.controller.model.m1, 0.01);
  EXPECT_EQ(s.scenario.controller.model.payload_mass, 0.001);
  EXPECT_EQ(s.scenario.controller.model.m2, 0.006);
  EXPECT_EQ(s.scenario.plant.m2, flgrip::model::Parameters{}.m2);
}

TEST(StudyFile, DegreesBecomeRadiansAndDampingGainsFollowEq29) {
  const TempDir dir;
  const fs::path file = dir.write("s.ini",
                                  "[trajectory]\nq1_start_deg = 90\nq2_goal_deg = -90\n[controller]\nzeta1 = 0.5\n"
                                  "omega0_1 = 4\nsample_period = 0.001\nencoder_resolution_deg = 0.1\n");
  const auto s = load_simulation_study(file.string(), {});
  EXPECT_DOUBLE_EQ(s.scenario.reference.joint(0).q_start(), flgrip::kPi / 2);
  EXPECT_DOUBLE_EQ(s.scenario.reference.joint(1).q_goal(), -flgrip::kPi / 2);
  EXPECT_DOUBLE_EQ(s.scenario.controller.gains.kp[0], 16.0);
  EXPECT_DOUBLE_EQ(s.scenario.controller.gains.kd[0], 4.0);
  EXPECT_DOUBLE_EQ(s.scenario.controller.digital.encoder_resolution, 0.1 * flgrip::kPi / 180);
}

TEST(StudyFile, ResolvedIniRepeatsTheStudyExactly) {
  const TempDir dir;
  for (const char* study : {"paper.ini", "paper-computed-torque.ini", "paper-realistic.ini"}) {
    SCOPED_TRACE(study);
    const auto first = load_simulation_study(std::string(FLGRIP_SOURCE_DIR) + "/studies/" + study, {});
    const std::string text = flgrip::cli::resolved_ini(first);
    const fs::path again_file = dir.write("resolved.ini", text);
    const auto again = load_simulation_study(again_file.string(), {});
    EXPECT_TRUE(again.scenario.plant == first.scenario.plant);
    EXPECT_TRUE(again.scenario.controller.model == first.scenario.controller.model);
    EXPECT_EQ(again.scenario.controller.gains.kp, first.scenario.controller.gains.kp);
    EXPECT_EQ(again.scenario.controller.gains.kd, first.scenario.controller.gains.kd);
    EXPECT_EQ(again.scenario.controller.digital.encoder_resolution, first.scenario.controller.digital.encoder_resolution);
    EXPECT_EQ(again.scenario.reference.Ta(), first.scenario.reference.Ta());
    EXPECT_EQ(again.output_dir, first.output_dir);
    // A fixed point: resolving the resolved file gives the same text (but for its source name).
    std::string text_again = flgrip::cli::resolved_ini(again);
    text_again.replace(text_again.find(again_file.string()), again_file.string().size(), first.file);
    EXPECT_EQ(text_again, text);
    // And the same simulation, bit for bit.
    flgrip::sim::SimOptions o = first.sim;
    const auto a = flgrip::sim::simulate(first.scenario, o), b = flgrip::sim::simulate(again.scenario, again.sim);
    EXPECT_EQ(a.metrics.max_abs_error, b.metrics.max_abs_error);
    EXPECT_EQ(a.metrics.rms_error, b.metrics.rms_error);
  }
}

TEST(StudyFile, FourierStudyResolvesAndRepeatsExactly) {
  const TempDir dir;
  const fs::path file = dir.write("f.ini", "[trajectory]\nmode = fourier\nq1_start_deg = 60\nq2_start_deg = -40\n"
                                           "base_frequency = 0.2\nharmonics = 2\na1_1 = 0.3\nb2_2 = -0.1\n[sim]\nt_end = 5\n");
  const auto first = load_simulation_study(file.string(), {});
  ASSERT_TRUE(first.scenario.reference.is_fourier());
  const auto& f = first.scenario.reference.fourier();
  EXPECT_EQ(f.harmonics(), 2);
  EXPECT_EQ(f.a()[0][0], 0.3);
  EXPECT_EQ(f.b()[1][1], -0.1);
  EXPECT_DOUBLE_EQ(f.q0()[0], flgrip::deg_to_rad(60.0));
  const fs::path again = dir.write("resolved.ini", flgrip::cli::resolved_ini(first));
  const auto second = load_simulation_study(again.string(), {});
  const auto a = flgrip::sim::simulate(first.scenario, first.sim), b = flgrip::sim::simulate(second.scenario, second.sim);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a.metrics.max_abs_error, b.metrics.max_abs_error);
  EXPECT_EQ(read(again).find("a1_3"), std::string::npos);  // unused harmonics are not written
}

TEST(FlgripExecutable, BadInputExitsTwoWithOneLineAndWritesNothing) {
  const TempDir dir;
  const fs::path file = dir.write("bad.ini", "[plant]\nm1 = -1\n");
  const fs::path out = dir.path() / "out";
  const CommandResult r = run_flgrip("simulate " + file.string() + " --out " + out.string(), dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "flgrip simulate: error: " + file.string() + ":2: plant.m1 = -1: must be a finite number > 0\n");
  EXPECT_FALSE(fs::exists(out));
  for (const auto& entry : fs::directory_iterator(dir.path()))
    EXPECT_EQ(entry.path().filename().string().find(".out."), std::string::npos) << "staging left behind";
}

TEST(FlgripExecutable, UnwritableOutputExitsTwo) {
  const TempDir dir;
  const fs::path file = dir.write("ok.ini", "[sim]\nt_end = 1\n");
  const fs::path blocker = dir.write("blocker", "a file, not a directory");
  const CommandResult r = run_flgrip("simulate " + file.string() + " --out " + (blocker / "out").string(), dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("output dir"), std::string::npos) << r.err;
}

TEST(FlgripExecutable, UnknownSubcommandAndOptionExitTwo) {
  const TempDir dir;
  EXPECT_EQ(run_flgrip("frobnicate", dir.path()).code, 2);
  const fs::path file = dir.write("ok.ini", "[sim]\nt_end = 1\n");
  const CommandResult r = run_flgrip("simulate " + file.string() + " --plant.m5 3", dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--plant.m5"), std::string::npos) << r.err;
}

TEST(FlgripExecutable, HelpListsEveryKeyWithUnitsAndDefaults) {
  const TempDir dir;
  const CommandResult r = run_flgrip("simulate --help", dir.path());
  EXPECT_EQ(r.code, 0);
  for (const char* expected : {"--plant.m1", "[kg]", "(default 0.00799)", "--controller.zeta1", "--sim.rtol",
                               "--trajectory.ta", "[s]", "--out"})
    EXPECT_NE(r.out.find(expected), std::string::npos) << expected;
  EXPECT_EQ(run_flgrip("verify --help", dir.path()).code, 0);
  EXPECT_EQ(run_flgrip("--version", dir.path()).code, 0);
}

TEST(FlgripExecutable, SimulateWritesOutputsThatAgreeWithTheLibrary) {
  const TempDir dir;
  const fs::path file = dir.write("short.ini", "[study]\nname = short\n[trajectory]\ntf = 2\nta = 0.5\n[sim]\nt_end = 3\n"
                                               "output_dt = 0.01\n[output]\nplots = false\n");
  const fs::path out = dir.path() / "out";
  const CommandResult r = run_flgrip("simulate " + file.string() + " --out " + out.string(), dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("report: " + (out / "report.md").string()), std::string::npos) << r.out;
  for (const char* f : {"trajectory.csv", "summary.json", "resolved.ini", "report.md", "report.html"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  // The HTML report renders the Markdown (its table becomes an HTML table).
  const std::string html = read(out / "report.html");
  EXPECT_NE(html.find("<table>"), std::string::npos);
  EXPECT_NE(html.find("Simulation report: short"), std::string::npos);

  const auto study = load_simulation_study(file.string(), {});
  const auto summary = flgrip::sim::simulate(study.scenario, study.sim);
  const auto j = nlohmann::json::parse(read(out / "summary.json"));
  EXPECT_EQ(j["status"], "success");
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(j["metrics"]["max_abs_error"][i].get<double>(), summary.metrics.max_abs_error[i]);
    EXPECT_EQ(j["metrics"]["rms_error"][i].get<double>(), summary.metrics.rms_error[i]);
    EXPECT_EQ(j["metrics"]["final_error"][i].get<double>(), summary.metrics.final_error[i]);
    EXPECT_EQ(j["metrics"]["peak_abs_torque"][i].get<double>(), summary.metrics.peak_abs_torque[i]);
  }
  // 0, 0.01, ..., 3: 301 rows after the header, columns as documented.
  std::istringstream csv(read(out / "trajectory.csv"));
  std::string header, line;
  std::getline(csv, header);
  EXPECT_EQ(header, "t,q1,q2,dq1,dq2,ddq1,ddq2,qd1,qd2,dqd1,dqd2,ddqd1,ddqd2,tau1,tau2,e1,e2");
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 301);

  // A second run replaces the directory; resolved.ini repeats it with identical metrics.
  const fs::path out2 = dir.path() / "out2";
  const CommandResult again = run_flgrip("simulate " + (out / "resolved.ini").string() + " --out " + out2.string(), dir.path());
  ASSERT_EQ(again.code, 0) << again.err;
  const auto j2 = nlohmann::json::parse(read(out2 / "summary.json"));
  EXPECT_EQ(j2["metrics"], j["metrics"]);
}

TEST(FlgripExecutable, NumericalFailureIsWrittenWithExitThree) {
  const TempDir dir;
  const fs::path file = dir.write("f.ini", "[sim]\nmax_steps = 5\n[output]\nplots = false\n");
  const fs::path out = dir.path() / "out";
  const CommandResult r = run_flgrip("simulate " + file.string() + " --out " + out.string(), dir.path());
  EXPECT_EQ(r.code, 3);
  const auto j = nlohmann::json::parse(read(out / "summary.json"));
  EXPECT_EQ(j["status"], "max_steps");
  EXPECT_NE(j["message"].get<std::string>().find("max_steps = 5"), std::string::npos);
}

TEST(FlgripExecutable, VerifyPassesOnThePaperStudy) {
  const TempDir dir;
  const CommandResult r = run_flgrip("verify " + std::string(FLGRIP_SOURCE_DIR) + "/studies/paper.ini --states 200", dir.path());
  EXPECT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("8 passed, 0 failed"), std::string::npos) << r.out;
}

// ---- flgrip identify ----------------------------------------------------------------------------

namespace {
const char* kIdentifyStudy =
    "[plant]\nm1 = 0.0083\nl1 = 0.0601\nm2 = 0.0049\nl2 = 0.0445\n"
    "[controller_model]\nm1 = 0.00799\nl1 = 0.05831\nm2 = 0.00521\nl2 = 0.0422\n"
    "[trajectory]\nmode = fourier\nq1_start_deg = 60\nq2_start_deg = -45\nbase_frequency = 0.25\nharmonics = 3\n"
    "[sim]\nt_end = 4\n"
    "[experiment]\nsample_rate = 500\nq1_noise_std_deg = 1e-4\nq2_noise_std_deg = 1e-4\n"
    "tau1_noise_std = 2e-5\ntau2_noise_std = 2e-5\nseed = 3\n"
    "[identification]\ndesign = true\ndesign_evaluations = 300\nfilter_half_window = 20\nrepetitions = 30\n"
    "[output]\nplots = false\n";
}  // namespace

TEST(FlgripIdentify, SimulatedExperimentGivesEstimatesWithinTheirIntervalsAndAllFiles) {
  const TempDir dir;
  const fs::path file = dir.write("id.ini", kIdentifyStudy);
  const fs::path out = dir.path() / "out";
  const CommandResult r = run_flgrip("identify " + file.string() + " --out " + out.string(), dir.path());
  // 30 repetitions may leave the joint 95 % region's Wilson upper end below 95 % by chance
  // (docs/identification.md): that flag, and only it, may be up.
  if (r.code != 0) {
    ASSERT_EQ(r.code, 3) << r.out << r.err;
    const auto flags = nlohmann::json::parse(read(out / "summary.json"))["flags"];
    ASSERT_EQ(flags.size(), 1u) << flags.dump();
    EXPECT_EQ(flags[0]["check"], "validation_failed");
    EXPECT_NE(flags[0]["message"].get<std::string>().find("joint 95 % region"), std::string::npos);
    EXPECT_EQ(flags[0]["message"].get<std::string>().find("intervals of"), std::string::npos);
  }
  for (const char* f : {"estimates.json", "identified.ini", "fit.csv", "measured.csv", "repetitions.csv", "resolved.ini",
                        "report.md"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  const auto j = nlohmann::json::parse(read(out / "estimates.json"));
  EXPECT_EQ(j["status"], "ok");
  for (const char* name : {"m1", "l1", "m2", "l2"}) {
    const auto& p = j["parameters"][name];
    // Within 5 reported stds of the truth (a 1-in-1.7-million miss for an honest std).
    EXPECT_LT(std::abs(p["value"].get<double>() - p["truth"].get<double>()), 5.0 * p["std"].get<double>()) << name;
    EXPECT_GT(p["std"].get<double>(), 0.0);
  }
  EXPECT_EQ(j["repetitions"]["repetitions"], 30);
  EXPECT_EQ(j["repetitions"]["failures"], 0);
  EXPECT_EQ(j["predicted_accuracy"].size(), 3u);
  EXPECT_TRUE(j["excitation_design"]["feasible"].get<bool>());
  // The designed excitation predicts better accuracy than the paper's move.
  EXPECT_LT(j["predicted_accuracy"][2]["max_relative_std"].get<double>(),
            j["predicted_accuracy"][0]["max_relative_std"].get<double>());
}

TEST(FlgripIdentify, MeasuredCsvOfASimulatedRunIdentifiesIdentically) {
  const TempDir dir;
  const fs::path file = dir.write("id.ini", kIdentifyStudy);
  const fs::path out = dir.path() / "sim", out2 = dir.path() / "data";
  ASSERT_EQ(run_flgrip("identify " + file.string() + " --identification.repetitions 0 --out " + out.string(), dir.path()).code, 0);
  const CommandResult r = run_flgrip("identify " + file.string() + " --identification.repetitions 0 --data " +
                                         (out / "measured.csv").string() + " --out " + out2.string(),
                                     dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto a = nlohmann::json::parse(read(out / "estimates.json")), b = nlohmann::json::parse(read(out2 / "estimates.json"));
  for (const char* name : {"m1", "l1", "m2", "l2"}) {
    EXPECT_EQ(a["parameters"][name]["value"], b["parameters"][name]["value"]) << name;
    EXPECT_EQ(a["parameters"][name]["std"], b["parameters"][name]["std"]) << name;
    EXPECT_TRUE(b["parameters"][name]["truth"].is_null());  // unknown for measured data
  }
}

TEST(FlgripIdentify, BadInputsExitTwoNamingTheProblem) {
  const TempDir dir;
  const fs::path study = dir.write("id.ini", kIdentifyStudy);
  const fs::path bad_csv = dir.write("bad.csv", "t,q1,q2,tau1,tau2\n0,1,2,3,4\n0.1,1,abc,3,4\n");
  struct Case {
    std::string args, expected;
  };
  const Case cases[] = {
      {"--data " + bad_csv.string() + " --identification.repetitions 0", bad_csv.string() + ":3: q2"},
      {"--data " + bad_csv.string(), "identification.repetitions = 30: validation by repetition needs a simulated"},
      {"--identification.loss l1", "identification.loss = l1: must be one of none, huber, cauchy"},
      {"--experiment.sample_rate -5", "experiment.sample_rate = -5: must be a finite number > 0"},
      {"--identification.filter_order 1", "identification.filter_order = 1: must be an integer in [2, 10]"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.args);
    const fs::path out = dir.path() / "out";
    const CommandResult r = run_flgrip("identify " + study.string() + " " + c.args + " --out " + out.string(), dir.path());
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.err.find(c.expected), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out));
  }
  const fs::path coeffs = dir.write("c.ini", std::string(kIdentifyStudy) + "[trajectory]\n");  // duplicate section is fine
  (void)coeffs;
}

TEST(StudyFile, IncludedFileProvidesKeysBelowTheIncludingFileAndIsNamedInErrors) {
  const TempDir dir;
  fs::create_directories(dir.path() / "run");
  dir.write("run/identified.ini", "[controller_model]\nm1 = 0.0091\nl1 = 0.061\n");
  const fs::path study = dir.write("s.ini", "[study]\ninclude = run/identified.ini\n[controller_model]\nl1 = 0.07\n");
  const auto s = load_simulation_study(study.string(), {});
  EXPECT_EQ(s.scenario.controller.model.m1, 0.0091);  // from the included file
  EXPECT_EQ(s.scenario.controller.model.l1, 0.07);    // the including file wins
  EXPECT_EQ(s.scenario.controller.model.m2, flgrip::model::Parameters{}.m2);  // default: the plant's
  // resolved.ini is self-contained: loading it gives the same model without the include.
  const fs::path resolved = dir.write("resolved.ini", flgrip::cli::resolved_ini(s));
  EXPECT_TRUE(load_simulation_study(resolved.string(), {}).scenario.controller.model == s.scenario.controller.model);

  dir.write("run/bad.ini", "[controller_model]\n\nm2 = -1\n");
  const fs::path bad = dir.write("b.ini", "[study]\ninclude = run/bad.ini\n");
  const std::string message = load_error(bad.string());
  EXPECT_EQ(message.rfind((dir.path() / "run/bad.ini").string() + ":3: controller_model.m2 = -1", 0), 0u) << message;

  dir.write("run/nested.ini", "[study]\ninclude = identified.ini\n");
  const fs::path nested = dir.write("n.ini", "[study]\ninclude = run/nested.ini\n");
  EXPECT_NE(load_error(nested.string()).find("an included file may not include another"), std::string::npos);
  const fs::path missing = dir.write("m.ini", "[study]\ninclude = run/none.ini\n");
  EXPECT_NE(load_error(missing.string()).find("none.ini: cannot open study file"), std::string::npos);
}

TEST(FlgripIdentify, IdentifiedIniCarriesTheEstimatesIntoASimulation) {
  const TempDir dir;
  const fs::path file = dir.write("id.ini", std::string(kIdentifyStudy) + "");
  const fs::path out = dir.path() / "id";
  ASSERT_EQ(run_flgrip("identify " + file.string() + " --identification.repetitions 0 --out " + out.string(), dir.path()).code, 0);
  const fs::path sim = dir.write("sim.ini", "[study]\ninclude = id/identified.ini\n[sim]\nt_end = 1\n");
  const auto s = load_simulation_study(sim.string(), {});
  const auto j = nlohmann::json::parse(read(out / "estimates.json"));
  EXPECT_EQ(s.scenario.controller.model.m1, j["parameters"]["m1"]["value"].get<double>());
  EXPECT_EQ(s.scenario.controller.model.l2, j["parameters"]["l2"]["value"].get<double>());
}

// ---- flgrip robustness --------------------------------------------------------------------------

namespace {
// A loose final-error spec (1 rad): these tests are about the campaign, not a spec (the default
// 1 mrad is missed by nearly every sample here, a flagged result with exit code 3).
const char* kRobustnessStudy =
    "[uncertainty]\nm1 = uniform 10%\nl2 = normal 5% truncate 0.03 0.05\n"
    "[robustness]\nsamples = 200\ndesign = latin_hypercube\nseed = 9\nfinal_error_limit1 = 1\nfinal_error_limit2 = 1\n"
    "[output]\nplots = false\n";
}  // namespace

TEST(FlgripRobustness, SummaryAgreesWithSamplesAndReplayReproducesARow) {
  const TempDir dir;
  const fs::path file = dir.write("r.ini", kRobustnessStudy);
  const fs::path out = dir.path() / "out";
  const CommandResult r = run_flgrip("robustness " + file.string() + " --out " + out.string(), dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(read(out / "summary.json"));
  EXPECT_EQ(j["samples"], 200);
  EXPECT_EQ(j["failures"], 0);
  EXPECT_TRUE(j["sensitivity"].is_null());  // not asked for
  // Sweeps are on by default: 2 parameters x 11 points, and 2^2 corners whose worst final error
  // is the maximum of corners.csv's column.
  EXPECT_TRUE(fs::exists(out / "oat.csv"));
  EXPECT_EQ(j["worst_corner"]["final_error1"]["corner"].get<int>() >= 0, true);
  int corner_rows = 0;
  {
    std::istringstream corners(read(out / "corners.csv"));
    std::string l;
    std::getline(corners, l);
    while (std::getline(corners, l)) ++corner_rows;
  }
  EXPECT_EQ(corner_rows, 4);
  // Recompute the mean and max of a metric from samples.csv: the summary must agree exactly.
  std::istringstream csv(read(out / "samples.csv"));
  std::string header, line;
  std::getline(csv, header);
  std::vector<std::string> names;
  for (std::istringstream h(header); std::getline(h, line, ',');) names.push_back(line);
  const auto column = std::find(names.begin(), names.end(), "max_abs_error2") - names.begin();
  const auto l2_column = std::find(names.begin(), names.end(), "l2") - names.begin();
  double sum = 0, max = 0;
  int rows = 0;
  std::vector<std::string> row17;
  while (std::getline(csv, line)) {
    std::vector<std::string> fields;
    for (std::istringstream f(line); std::getline(f, header, ',');) fields.push_back(header);
    const double v = std::stod(fields[column]);
    sum += v;
    max = std::max(max, v);
    const double l2 = std::stod(fields[l2_column]);
    EXPECT_GE(l2, 0.03);  // the truncation holds
    EXPECT_LE(l2, 0.05);
    if (rows == 17) row17 = fields;
    ++rows;
  }
  EXPECT_EQ(rows, 200);
  EXPECT_NEAR(j["metrics"]["max_abs_error2"]["mean"].get<double>(), sum / rows, 1e-12 * std::abs(sum / rows));
  EXPECT_EQ(j["metrics"]["max_abs_error2"]["max"].get<double>(), max);
  // --replay 17 simulates sample 17 alone: the same metrics as its row.
  const fs::path replay = dir.path() / "replay";
  ASSERT_EQ(run_flgrip("robustness " + file.string() + " --replay 17 --out " + replay.string(), dir.path()).code, 0);
  const auto s = nlohmann::json::parse(read(replay / "summary.json"));
  EXPECT_EQ(flgrip::format_number(s["metrics"]["max_abs_error"][1].get<double>()), row17[column]);
}

TEST(FlgripRobustness, BadInputsExitTwoNamingTheProblem) {
  const TempDir dir;
  struct Case {
    std::string content, expected;
  };
  const Case cases[] = {
      {"[uncertainty]\nm1 = gaussian 5%\n", ":2: uncertainty.m1: gaussian 5%"},
      {"[uncertainty]\nmass = uniform 5%\n", ":2: unknown key uncertainty.mass"},
      {"[robustness]\nsamples = 0\n", ":2: robustness.samples = 0: must be an integer in [1, 100000000]"},
      {"[robustness]\ndesign = halton\n", ":2: robustness.design = halton: must be one of monte_carlo, latin_hypercube, sobol"},
      {"[identification]\nrepetitions = 3\n", ":1: unknown section [identification]"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.content);
    const fs::path file = dir.write("bad.ini", c.content);
    const fs::path out = dir.path() / "out";
    const CommandResult r = run_flgrip("robustness " + file.string() + " --out " + out.string(), dir.path());
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find(file.string() + c.expected), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out));
  }
  const fs::path missing = dir.write("missing.ini", "[uncertainty]\nfrom_identification = none.json\n");
  CommandResult m = run_flgrip("robustness " + missing.string() + " --out " + (dir.path() / "o").string(), dir.path());
  EXPECT_EQ(m.code, 2);
  EXPECT_NE(m.err.find((dir.path() / "none.json").string() + ": cannot open identification estimates"), std::string::npos)
      << m.err;
  const fs::path ok = dir.write("ok.ini", kRobustnessStudy);
  const CommandResult r = run_flgrip("robustness " + ok.string() + " --replay 200", dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--replay = 200: must be a sample index in [0, 199]"), std::string::npos) << r.err;
}

TEST(FlgripRobustness, SensitivityIsReportedWhenAskedFor) {
  const TempDir dir;
  const fs::path file = dir.write("r.ini", kRobustnessStudy);
  const fs::path out = dir.path() / "out";
  const CommandResult r = run_flgrip("robustness " + file.string() + " --robustness.samples 20 --robustness.sensitivity true "
                                     "--robustness.sensitivity_samples 20 --out " + out.string(), dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(read(out / "summary.json"));
  EXPECT_EQ(j["sensitivity"]["simulations"], 20 * (2 + 2));  // N (k + 2) with k = 2 parameters
  EXPECT_TRUE(j["sensitivity"]["indices"]["final_error1"].contains("m1"));
  EXPECT_TRUE(j["sensitivity"]["indices"]["final_error1"].contains("l2"));
  EXPECT_NE(read(out / "report.md").find("## Sensitivity"), std::string::npos);
}

TEST(FlgripRobustness, MismatchFromAnIdentificationFollowsItsMeanAndCovariance) {
  const TempDir dir;
  const fs::path id = dir.write("id.ini", kIdentifyStudy);
  ASSERT_EQ(run_flgrip("identify " + id.string() + " --identification.repetitions 0 --out " + (dir.path() / "id").string(),
                       dir.path()).code, 0);
  const fs::path study = dir.write("r.ini", "[study]\ninclude = id/identified.ini\n[uncertainty]\n"
                                            "from_identification = id/estimates.json\n[robustness]\nsamples = 3000\n"
                                            "final_error_limit1 = 100\nfinal_error_limit2 = 100\n"  // no spec to miss
                                            "[sim]\nt_end = 1\n[output]\nplots = false\n");
  const fs::path out = dir.path() / "out";
  const CommandResult r = run_flgrip("robustness " + study.string() + " --out " + out.string(), dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  const auto est = nlohmann::json::parse(read(dir.path() / "id" / "estimates.json"));
  // Empirical mean and the m2-l2 correlation of the drawn parameters against the estimates.
  std::istringstream csv(read(out / "samples.csv"));
  std::string header, line, field;
  std::getline(csv, header);
  std::vector<std::string> names;
  for (std::istringstream h(header); std::getline(h, field, ',');) names.push_back(field);
  const auto col = [&](const char* n) { return std::find(names.begin(), names.end(), n) - names.begin(); };
  std::vector<double> m2, l2;
  while (std::getline(csv, line)) {
    std::vector<std::string> f;
    for (std::istringstream s(line); std::getline(s, field, ',');) f.push_back(field);
    m2.push_back(std::stod(f[col("m2")]));
    l2.push_back(std::stod(f[col("l2")]));
  }
  const double n = static_cast<double>(m2.size());
  double mm = 0, ml = 0;
  for (std::size_t i = 0; i < m2.size(); ++i) {
    mm += m2[i] / n;
    ml += l2[i] / n;
  }
  double smm = 0, sll = 0, sml = 0;
  for (std::size_t i = 0; i < m2.size(); ++i) {
    smm += (m2[i] - mm) * (m2[i] - mm) / (n - 1);
    sll += (l2[i] - ml) * (l2[i] - ml) / (n - 1);
    sml += (m2[i] - mm) * (l2[i] - ml) / (n - 1);
  }
  const auto& p = est["parameters"];
  EXPECT_NEAR(mm, p["m2"]["value"].get<double>(), 4.0 * p["m2"]["std"].get<double>() / std::sqrt(n));
  EXPECT_NEAR(ml, p["l2"]["value"].get<double>(), 4.0 * p["l2"]["std"].get<double>() / std::sqrt(n));
  EXPECT_NEAR(std::sqrt(smm), p["m2"]["std"].get<double>(), 0.05 * p["m2"]["std"].get<double>());
  const double rho = sml / std::sqrt(smm * sll), rho_est = est["correlation"][2][3].get<double>();
  EXPECT_NEAR(rho, rho_est, 0.03);
}

TEST(FlgripRobustness, InterruptedCampaignResumesToIdenticalResults) {
  const TempDir dir;
  const fs::path file = dir.write("r.ini", std::string(kRobustnessStudy) + "[sim]\nintegrator = rkf78\n");
  const std::string big = " --robustness.samples 2000";  // chunks of 256 samples
  const fs::path fresh = dir.path() / "fresh", resumed = dir.path() / "resumed";
  ASSERT_EQ(run_flgrip("robustness " + file.string() + big + " --out " + fresh.string(), dir.path()).code, 0);
  const fs::path checkpoint = dir.path() / ".resumed.checkpoint";

  // Killed after 3 chunks: nothing under the output name, a checkpoint beside it.
  const CommandResult killed =
      run_flgrip("robustness " + file.string() + big + " --abort-after-chunks 3 --out " + resumed.string(), dir.path());
  EXPECT_EQ(killed.code, 137);
  EXPECT_FALSE(fs::exists(resumed));
  ASSERT_TRUE(fs::exists(checkpoint));
  // A torn last record (killed mid-write) is ignored.
  fs::resize_file(checkpoint, fs::file_size(checkpoint) - 5);
  const CommandResult again = run_flgrip("robustness " + file.string() + big + " --out " + resumed.string(), dir.path());
  ASSERT_EQ(again.code, 0) << again.err;
  EXPECT_NE(again.err.find("resuming after"), std::string::npos) << again.err;
  EXPECT_EQ(read(resumed / "samples.csv"), read(fresh / "samples.csv"));
  EXPECT_EQ(nlohmann::json::parse(read(resumed / "summary.json"))["metrics"],
            nlohmann::json::parse(read(fresh / "summary.json"))["metrics"]);
  EXPECT_FALSE(fs::exists(checkpoint));  // removed once the results are committed

  // A checkpoint of another configuration is refused (exit 2, naming it), neither used nor overwritten.
  ASSERT_EQ(run_flgrip("robustness " + file.string() + big + " --abort-after-chunks 2 --out " + resumed.string(), dir.path()).code,
            137);
  const fs::path other = dir.path() / "other";
  ASSERT_EQ(run_flgrip("robustness " + file.string() + big + " --robustness.seed 10 --out " + other.string(), dir.path()).code, 0);
  const std::string kept = read(checkpoint);
  const CommandResult changed =
      run_flgrip("robustness " + file.string() + big + " --robustness.seed 10 --out " + resumed.string(), dir.path());
  ASSERT_EQ(changed.code, 2) << changed.err;
  EXPECT_NE(changed.err.find(checkpoint.string() + ": the campaign checkpoint belongs to another configuration"),
            std::string::npos) << changed.err;
  EXPECT_EQ(read(checkpoint), kept);
  // Once the user removes it, the other configuration runs from the start.
  fs::remove(checkpoint);
  const CommandResult fresh_start =
      run_flgrip("robustness " + file.string() + big + " --robustness.seed 10 --out " + resumed.string(), dir.path());
  ASSERT_EQ(fresh_start.code, 0) << fresh_start.err;
  EXPECT_EQ(fresh_start.err.find("resuming"), std::string::npos) << fresh_start.err;
  EXPECT_EQ(read(resumed / "samples.csv"), read(other / "samples.csv"));
}

TEST(FlgripRobustness, TwoMpiRanksWriteTheSameResultsAsThreads) {
  const TempDir dir;
  const fs::path file = dir.write("r.ini", std::string(kRobustnessStudy) + "[sim]\nintegrator = rkf78\n");
  const fs::path threads = dir.path() / "threads", ranks = dir.path() / "ranks";
  // Heavy (tests/CMakeLists.txt): 150 samples at smoke size, still more than one chunk per rank.
  const std::string samples = " --robustness.samples " + std::to_string(flgrip::test::full_or_smoke("samples", 600, 150));
  ASSERT_EQ(run_flgrip("robustness " + file.string() + samples + " --out " + threads.string(), dir.path()).code, 0);
  // mpirun (openmpi-bin, installed by the setup) refuses root without these; threads need no binding.
  const std::string mpirun = "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 mpirun --oversubscribe --bind-to none -np 2 ";
  const std::string cmd = mpirun + FLGRIP_EXE + std::string(" robustness ") + file.string() +
                          samples + " --robustness.threads 1 --out " + ranks.string() + " > " +
                          (dir.path() / "mpi.txt").string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << read(dir.path() / "mpi.txt");
  EXPECT_NE(read(dir.path() / "mpi.txt").find("on 2 rank(s)"), std::string::npos) << read(dir.path() / "mpi.txt");
  EXPECT_EQ(read(ranks / "samples.csv"), read(threads / "samples.csv"));
  EXPECT_EQ(nlohmann::json::parse(read(ranks / "summary.json"))["metrics"],
            nlohmann::json::parse(read(threads / "summary.json"))["metrics"]);
}

TEST(FlgripRobustness, InterruptStopsWithAPartialResultThatResumes) {
  const TempDir dir;
  const fs::path file = dir.write("r.ini", std::string(kRobustnessStudy) + "[sim]\nintegrator = rkf78\n");
  const std::string big = " --robustness.samples 2000";  // chunks of 256 samples
  const fs::path fresh = dir.path() / "fresh", out = dir.path() / "out";
  ASSERT_EQ(run_flgrip("robustness " + file.string() + big + " --out " + fresh.string(), dir.path()).code, 0);
  // SIGINT after 2 chunks (raised by the program itself, through the same handler as Ctrl-C).
  const CommandResult stopped =
      run_flgrip("robustness " + file.string() + big + " --interrupt-after-chunks 2 --out " + out.string(), dir.path());
  EXPECT_EQ(stopped.code, 130);
  const auto partial = nlohmann::json::parse(read(out / "summary.json"));
  EXPECT_TRUE(partial["partial"].get<bool>());
  EXPECT_EQ(partial["samples"], 512);
  EXPECT_EQ(partial["samples_planned"], 2000);
  EXPECT_NE(read(out / "report.md").find("Partial result"), std::string::npos);
  EXPECT_TRUE(fs::exists(dir.path() / ".out.checkpoint"));
  // The same command resumes and ends with the uninterrupted result.
  ASSERT_EQ(run_flgrip("robustness " + file.string() + big + " --out " + out.string(), dir.path()).code, 0);
  EXPECT_FALSE(nlohmann::json::parse(read(out / "summary.json"))["partial"].get<bool>());
  EXPECT_EQ(read(out / "samples.csv"), read(fresh / "samples.csv"));
}

TEST(FlgripExecutable, HtmlReportEmbedsEveryFigure) {
  const TempDir dir;
  const fs::path file = dir.write("p.ini", "[study]\nname = p\n[sim]\nt_end = 2\noutput_dt = 0.01\n");
  const fs::path out = dir.path() / "out";
  ASSERT_EQ(run_flgrip("simulate " + file.string() + " --out " + out.string(), dir.path()).code, 0);
  const std::string md = read(out / "report.md"), html = read(out / "report.html");
  std::size_t figures = 0, embedded = 0;
  for (std::size_t p = md.find("](" ); p != std::string::npos; p = md.find("](", p + 2)) ++figures;
  for (std::size_t p = html.find("src=\"data:image/png;base64,"); p != std::string::npos;
       p = html.find("src=\"data:image/png;base64,", p + 1))
    ++embedded;
  EXPECT_GT(figures, 5u);
  EXPECT_EQ(embedded, figures);  // opens offline: no figure is linked
}

TEST(FlgripTune, TunedIniReproducesTheReportedObjectiveInASimulation) {
  const TempDir dir;
  const fs::path file = dir.write("t.ini",
                                  "[controller]\nsample_period = 0.001\ndelay_samples = 1\nencoder_resolution_deg = 0.087890625\n"
                                  "[tuning]\nomega0_1 = 2 40\nzeta1 = 0.3 2\nta = 0.5 3\ntau_max1 = 0.006\nmax_evaluations = 40\n");
  const fs::path out = dir.path() / "tuned";
  const CommandResult r = run_flgrip("tune " + file.string() + " --out " + out.string(), dir.path());
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  for (const char* f : {"tuned.ini", "history.csv", "summary.json", "resolved.ini", "report.md", "report.html"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  const auto j = nlohmann::json::parse(read(out / "summary.json"));
  EXPECT_TRUE(j["feasible"].get<bool>());
  EXPECT_LE(j["tuned"]["peak_abs_torque"][0].get<double>(), 0.006);
  EXPECT_LT(j["value"].get<double>(), j["study_gains"]["value"].get<double>());  // better than the study's gains
  // Simulating the same digital study with tuned.ini included gives the reported objective exactly.
  const fs::path sim = dir.write("s.ini", "[study]\ninclude = tuned/tuned.ini\n[controller]\nsample_period = 0.001\n"
                                          "delay_samples = 1\nencoder_resolution_deg = 0.087890625\n[output]\nplots = false\n");
  const fs::path sim_out = dir.path() / "sim";
  ASSERT_EQ(run_flgrip("simulate " + sim.string() + " --out " + sim_out.string(), dir.path()).code, 0);
  const auto s = nlohmann::json::parse(read(sim_out / "summary.json"));
  EXPECT_EQ(s["metrics"]["rms_error"][0].get<double>() + s["metrics"]["rms_error"][1].get<double>(), j["value"].get<double>());
  // history.csv has one row per evaluation.
  std::istringstream h(read(out / "history.csv"));
  std::string line;
  int rows = -1;
  while (std::getline(h, line)) ++rows;
  EXPECT_EQ(rows, j["evaluations"].get<int>());
}

TEST(FlgripTune, BadTuningKeysExitTwo) {
  const TempDir dir;
  const fs::path a = dir.write("a.ini", "[tuning]\nomega0_1 = 5\n");
  CommandResult r = run_flgrip("tune " + a.string() + " --out " + (dir.path() / "o").string(), dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("tuning.omega0_1 = 5: must be two numbers, LOWER UPPER"), std::string::npos) << r.err;
  const fs::path b = dir.write("b.ini", "[tuning]\nta = 1 4\n");
  r = run_flgrip("tune " + b.string() + " --out " + (dir.path() / "o").string(), dir.path());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("tuning.ta = 1 4: UPPER must be <= tf / 2 = 3 s"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir.path() / "o"));
}

TEST(FlgripTune, SlsqpWithExactGradientsRecordsItsCountsAndBadAlgorithmsExitTwo) {
  const TempDir dir;
  const fs::path file = dir.write("g.ini", "[tuning]\nalgorithm = slsqp\nomega0_1 = 5 20\nta = 0.8 3\ntau_max1 = 0.0048065\n"
                                           "[output]\nplots = false\n");
  const fs::path out = dir.path() / "out";
  const CommandResult r = run_flgrip("tune " + file.string() + " --out " + out.string(), dir.path());
  // Higher gains track better: omega0_1 ends on its upper bound, a flagged result (exit 3).
  ASSERT_EQ(r.code, 3) << r.out << r.err;
  const auto j = nlohmann::json::parse(read(out / "summary.json"));
  EXPECT_EQ(flag_ids(j), std::vector<std::string>{"tune/gains_at_bounds"}) << j["flags"];
  EXPECT_EQ(j["algorithm"], "LD_SLSQP");
  EXPECT_TRUE(j["feasible"].get<bool>());
  EXPECT_GT(j["gradient_evaluations"].get<int>(), 0);
  EXPECT_GE(j["simulations"].get<int>(), j["gradient_evaluations"].get<int>() + 1);  // + the re-check
  EXPECT_EQ(j["seed"], 1);
  // bobyqa takes no torque limits; gradients need a continuous-time study: exit 2, nothing written.
  const fs::path b = dir.write("b.ini", "[tuning]\nalgorithm = bobyqa\nomega0_1 = 5 20\ntau_max1 = 0.006\n");
  CommandResult e = run_flgrip("tune " + b.string() + " --out " + (dir.path() / "o").string(), dir.path());
  EXPECT_EQ(e.code, 2);
  EXPECT_NE(e.err.find("tuning.algorithm = bobyqa: handles bound constraints only"), std::string::npos) << e.err;
  const fs::path d = dir.write("d.ini", "[controller]\nsample_period = 0.001\n[tuning]\nalgorithm = mma\nomega0_1 = 5 20\n");
  e = run_flgrip("tune " + d.string() + " --out " + (dir.path() / "o").string(), dir.path());
  EXPECT_EQ(e.code, 2);
  EXPECT_NE(e.err.find("tuning.algorithm = mma: needs a continuous-time controller"), std::string::npos) << e.err;
  EXPECT_FALSE(fs::exists(dir.path() / "o"));
}

TEST(FlgripTune, RobustTuningVerifiesOnAFreshEnsemble) {
  const TempDir dir;
  const fs::path file = dir.write("t.ini", "[uncertainty]\nm1 = uniform 10%\nl2 = uniform 10%\n[sim]\nintegrator = rkf78\n"
                                           "[tuning]\nrobust = true\nensemble_samples = 16\nverification_samples = 200\n"
                                           "omega0_1 = 5 20\nomega0_2 = 5 20\nmax_evaluations = 30\n");
  const fs::path out = dir.path() / "out";
  const CommandResult r = run_flgrip("tune " + file.string() + " --out " + out.string(), dir.path());
  // Higher gains track better: both omega0 end on their upper bounds, a flagged result (exit 3).
  ASSERT_EQ(r.code, 3) << r.out << r.err;
  const auto j = nlohmann::json::parse(read(out / "summary.json"));
  EXPECT_EQ(flag_ids(j), std::vector<std::string>{"tune/gains_at_bounds"}) << j["flags"];
  ASSERT_TRUE(j.contains("robust"));
  EXPECT_EQ(j["robust"]["ensemble_samples"], 16);
  EXPECT_EQ(j["robust"]["fresh_ensemble"]["tuned"]["samples"], 200);
  // The robust gains track better than the study's on the fresh ensemble.
  EXPECT_LT(j["robust"]["fresh_ensemble"]["tuned"]["objective_quantile"].get<double>(),
            j["robust"]["fresh_ensemble"]["study_gains"]["objective_quantile"].get<double>());
  EXPECT_NE(read(out / "report.md").find("## Robust tuning"), std::string::npos);
  const fs::path bad = dir.write("b.ini", "[tuning]\nrobust = true\nomega0_1 = 5 20\n");
  const CommandResult b = run_flgrip("tune " + bad.string() + " --out " + (dir.path() / "o").string(), dir.path());
  EXPECT_EQ(b.code, 2);
  EXPECT_NE(b.err.find("needs an [uncertainty] section"), std::string::npos) << b.err;
}

namespace {

// The flagship pipeline on a reduced size: every stage runs, the report's numbers are the stages'
// own, and a stage repeated alone from stages/*.ini reproduces its result exactly.
TEST(FlgripStudy, PipelineRunsEndToEndAndItsStagesRepeatAlone) {
  const TempDir dir;
  const fs::path out = dir.path() / "gripper";
  // Heavy (tests/CMakeLists.txt): at smoke size fewer evaluations and samples, every stage still runs.
  const bool smoke = flgrip::test::smoke();
  const int samples = smoke ? 16 : 64;
  const std::string small =
      std::string(smoke ? " --identification.design_evaluations 20 --tuning.max_evaluations 6 --tuning.verification_samples 20"
                        : " --identification.design_evaluations 60 --tuning.max_evaluations 15 --tuning.verification_samples 60") +
      " --identification.repetitions 0 --tuning.ensemble_samples 8 --tuning.backoff_rounds 1"
      // The reduced design leaves m1 near the poorly-identified line (5 %): go on regardless.
      " --identification.continue_when_flagged true"
      " --robustness.samples " + std::to_string(samples) +
      " --robustness.envelope_samples 0 --robustness.sweeps false --output.plots false";
  const CommandResult r = run_flgrip("study " + std::string(FLGRIP_SOURCE_DIR) + "/studies/gripper.ini --out " +
                                         out.string() + small, dir.path());
  ASSERT_TRUE(r.code == 0 || r.code == 3) << r.out << r.err;
  for (const char* f : {"report.md", "report.html", "summary.json", "resolved.ini", "identify/estimates.json",
                        "tune-nominal/summary.json", "tune-robust/summary.json", "robustness/summary.json",
                        "stages/identify.ini", "stages/tune-nominal.ini", "stages/tune-robust.ini", "stages/robustness.ini"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  const auto j = nlohmann::json::parse(read(out / "summary.json"));
  const auto estimates = nlohmann::json::parse(read(out / "identify" / "estimates.json"));
  for (const char* p : {"m1", "l1", "m2", "l2"})
    EXPECT_EQ(j["identified"][p]["value"], estimates["parameters"][p]["value"]) << p;
  // The chosen gains are the ones the robustness stage ran with.
  const std::string chosen = j["chosen"]["gains"].get<std::string>();
  ASSERT_TRUE(chosen == "robust" || chosen == "nominal");
  const auto tuned = nlohmann::json::parse(read(out / ("tune-" + chosen) / "summary.json"));
  const flgrip::cli::SimulationStudy campaign =
      flgrip::cli::load_study((out / "stages" / "robustness.ini").string(), variables_map{},
                              flgrip::cli::StudyKind::robustness);
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(campaign.scenario.controller.gains.kp[k], tuned["tuned"]["kp"][k].get<double>());
    EXPECT_EQ(campaign.scenario.controller.gains.kd[k], tuned["tuned"]["kd"][k].get<double>());
  }
  EXPECT_EQ(j["tracking"]["samples"], samples);
  // The nominal tuning repeated alone gives the same gains (and the stage file points at the
  // final folder, not the staging one).
  const fs::path again = dir.path() / "again";
  const CommandResult t = run_flgrip("tune " + (out / "stages" / "tune-nominal.ini").string() + " --out " + again.string(),
                                     dir.path());
  ASSERT_TRUE(t.code == 0 || t.code == 3) << t.err;
  const auto repeated = nlohmann::json::parse(read(again / "summary.json"));
  const auto nominal = nlohmann::json::parse(read(out / "tune-nominal" / "summary.json"));
  EXPECT_EQ(repeated["tuned"]["kp"], nominal["tuned"]["kp"]);
  EXPECT_EQ(repeated["value"], nominal["value"]);
  EXPECT_EQ(read(out / "stages" / "robustness.ini").find(".staging"), std::string::npos);
  for (const char* f : {"stages/robustness.ini", "robustness/report.md", "tune-robust/resolved.ini"})
    EXPECT_EQ(read(out / f).find(".gripper.work"), std::string::npos) << f << " names the work folder";
  EXPECT_FALSE(fs::exists(dir.path() / ".gripper.work")) << "a completed study removes its work folder";
  // The first screen answers the three questions.
  const std::string md = read(out / "report.md");
  for (const char* h : {"## What we identified, and how sure we are", "## The gains we chose, and why",
                        "## How well the gripper will track"})
    EXPECT_NE(md.find(h), std::string::npos) << h;
}

TEST(FlgripStudy, BadInputStopsBeforeTheFirstStage) {
  const TempDir dir;
  const fs::path file = dir.write("s.ini", "[tuning]\nomega0_1 = 20 5\n");
  const fs::path out = dir.path() / "out";
  const CommandResult r = run_flgrip("study " + file.string() + " --out " + out.string(), dir.path());
  EXPECT_EQ(r.code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("omega0_1"), std::string::npos) << r.err;
  EXPECT_EQ(r.out.find("== 1/4"), std::string::npos) << "no stage may start";
  EXPECT_FALSE(fs::exists(out));
  const fs::path fourier = dir.write("f.ini", "[trajectory]\nmode = fourier\n");
  const CommandResult f = run_flgrip("study " + fourier.string() + " --out " + out.string(), dir.path());
  EXPECT_EQ(f.code, 2);
  EXPECT_NE(f.err.find("trajectory.mode"), std::string::npos) << f.err;
}

}  // namespace

namespace {

// Oracle for a global search: on a two-variable study with two valleys it does at least as well
// as the best feasible point of the independent grid (the landscape), which a local search from
// the study's gains does not reach.
TEST(FlgripTune, GlobalSearchIsAtLeastAsGoodAsTheBestFeasibleGridPoint) {
  const TempDir dir;
  const fs::path out = dir.path() / "out";
  const CommandResult r = run_flgrip("tune " + std::string(FLGRIP_SOURCE_DIR) + "/studies/tuning-kp-ta.ini --out " +
                                         out.string() + " --tuning.algorithm direct --tuning.global_evaluations 300"
                                         " --tuning.landscape_points 15 --output.plots false",
                                     dir.path());
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  std::ifstream csv(out / "landscape.csv");
  std::string line;
  std::getline(csv, line);  // header
  double best_grid = 1e300;
  int rows = 0;
  while (std::getline(csv, line)) {
    if (line.empty()) continue;
    std::stringstream row(line);
    std::string a, b, objective, feasible;
    std::getline(row, a, ',');
    std::getline(row, b, ',');
    std::getline(row, objective, ',');
    std::getline(row, feasible, ',');
    ++rows;
    if (feasible == "1" && !objective.empty()) best_grid = std::min(best_grid, std::stod(objective));
  }
  EXPECT_EQ(rows, 15 * 15);
  const auto j = nlohmann::json::parse(read(out / "summary.json"));
  EXPECT_TRUE(j["feasible"].get<bool>());
  EXPECT_LE(j["value"].get<double>(), best_grid);
}

}  // namespace

// Every numeric study key of every subcommand refuses NaN, and takes inf exactly when its help
// says "inf = none" (the limits); all others must be finite (docs/study-files.md).
TEST(StudyFile, ANumericKeyTakesInfOnlyWhereItsHelpSaysSoAndNeverNan) {
  namespace po = flgrip::cli::po;
  using flgrip::cli::StudyKind;
  const TempDir dir;
  const std::vector<std::pair<StudyKind, std::string>> kinds = {
      {StudyKind::simulation, "[sim]\nt_end = 1\n"},
      {StudyKind::identification, "[trajectory]\nmode = fourier\nbase_frequency = 0.25\nharmonics = 3\n"},
      {StudyKind::robustness, "[uncertainty]\nm1 = uniform 10%\n"},
      {StudyKind::tuning, "[tuning]\nomega0_1 = 5 15\n"},
      {StudyKind::study, "[tuning]\nomega0_1 = 5 15\n"}};
  int checked = 0;
  for (const auto& [kind, text] : kinds) {
    const fs::path file = dir.write(std::string(flgrip::cli::command_name(kind)) + ".ini", text);
    const po::options_description desc = flgrip::cli::study_options(kind);
    for (const auto& option : desc.options()) {
      if (option->format_parameter().rfind("X", 0) != 0) continue;  // the numeric (double) keys
      const std::string key = option->long_name();
      const bool says_inf = option->description().find("inf = none") != std::string::npos;
      for (const char* value : {"inf", "nan"}) {
        variables_map vm;
        const std::vector<std::string> args = {"--" + key, value};
        po::store(po::command_line_parser(args).options(desc).run(), vm);
        std::string error;
        try {
          flgrip::cli::load_study(file.string(), vm, kind);
        } catch (const InputError& e) {
          error = e.what();
        }
        if (error.find("applies only with") != std::string::npos) continue;  // another mode's key
        SCOPED_TRACE(std::string(flgrip::cli::command_name(kind)) + " --" + key + " " + value + ": " + error);
        ++checked;
        if (std::string(value) == "nan" || !says_inf) {
          EXPECT_NE(error.find(key + " = " + value), std::string::npos);
        } else {
          EXPECT_EQ(error, "");
        }
      }
    }
  }
  std::printf("  %d (key, value) pairs checked\n", checked);
  EXPECT_GT(checked, 200);
}

// ---- flagged results (docs/architecture.md, "Flagged results") -----------------------------------

namespace {

// Measured data of a gripper that never moves: constant angles and the torques that hold it there
// (its gravity torque, without noise). They determine only the two gravity combinations of the
// four parameters.
fs::path write_still_csv(const TempDir& dir) {
  flgrip::model::Parameters p;
  p.m1 = 0.0083;
  p.l1 = 0.0601;
  p.m2 = 0.0049;
  p.l2 = 0.0445;
  const flgrip::Vec2 q(1.0471975511965976, -0.7853981633974483);
  const flgrip::Vec2 tau = flgrip::model::Model(p).gravity_torque(flgrip::model::Trig::of(q));
  std::ostringstream csv;
  csv.precision(17);
  csv << "t,q1,q2,tau1,tau2\n";
  // 1 ms: the flagship's controller rate, at which its rig logs.
  for (int k = 0; k < 4001; ++k) csv << k * 0.001 << "," << q[0] << "," << q[1] << "," << tau[0] << "," << tau[1] << "\n";
  return dir.write("still.csv", csv.str());
}

}  // namespace

TEST(FlgripFlags, IdentifyOnDataThatNeverMovesIsFlaggedNotIdentifiableAndRefusedDownstream) {
  const TempDir dir;
  const fs::path csv = write_still_csv(dir);
  const fs::path study = dir.write("id.ini", "[controller_model]\nm1 = 0.00799\nl1 = 0.05831\nm2 = 0.00521\nl2 = 0.0422\n"
                                             "[identification]\ntau1_std = 2e-5\ntau2_std = 2e-5\n[output]\nplots = false\n");
  const fs::path out = dir.path() / "id";
  const CommandResult r = run_flgrip("identify " + study.string() + " --data " + csv.string() + " --out " + out.string(), dir.path());
  EXPECT_EQ(r.code, 3) << r.out << r.err;
  EXPECT_EQ(r.out.find("identification ok"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("FLAG identify/not_identifiable"), std::string::npos) << r.out;
  const json est = json::parse(read(out / "estimates.json"));
  EXPECT_FALSE(est.at("identifiable").get<bool>());
  EXPECT_LT(est["identifiability"]["rank"].get<int>(), 4);
  EXPECT_NE(est.at("identifiable_reason").get<std::string>().find("not separately identifiable"), std::string::npos);
  // Every parameter is in an undetermined direction: its std is infinite (null), not the
  // pseudo-inverse's ~1e-18.
  for (const char* name : {"m1", "l1", "m2", "l2"}) EXPECT_TRUE(est["parameters"][name]["std"].is_null()) << name << ": " << est["parameters"][name];
  const json summary = json::parse(read(out / "summary.json"));
  EXPECT_TRUE(has(flag_ids(summary), "identify/not_identifiable")) << summary["flags"];
  EXPECT_EQ(flag_ids(est), flag_ids(summary));
  const std::string md = read(out / "report.md");
  ASSERT_NE(md.find("`not_identifiable`"), std::string::npos) << md;
  EXPECT_LT(md.find("`not_identifiable`"), md.find("**Headline.**")) << "the flag comes first";
  EXPECT_NE(read(out / "report.html").find("not_identifiable"), std::string::npos);

  // A campaign over that covariance is refused before any work, naming the file and the rule.
  const fs::path campaign = dir.write("r.ini", "[uncertainty]\nfrom_identification = id/estimates.json\n[robustness]\n"
                                               "samples = 20\n[sim]\nt_end = 1\n[output]\nplots = false\n");
  const CommandResult refused = run_flgrip("robustness " + campaign.string() + " --out " + (dir.path() / "r").string(), dir.path());
  EXPECT_EQ(refused.code, 2) << refused.out << refused.err;
  EXPECT_NE(refused.err.find("estimates.json: identifiable = false"), std::string::npos) << refused.err;
  EXPECT_EQ(std::count(refused.err.begin(), refused.err.end(), '\n'), 1) << refused.err;
  EXPECT_FALSE(fs::exists(dir.path() / "r"));
}

TEST(FlgripFlags, EverySubcommandListsFlagsInSummaryJsonAndExitsZeroWhenThereAreNone) {
  const TempDir dir;
  const fs::path ok = dir.write("s.ini", "[output]\nplots = false\n");
  const CommandResult r = run_flgrip("simulate " + ok.string() + " --out " + (dir.path() / "s").string(), dir.path());
  EXPECT_EQ(r.code, 0) << r.out << r.err;
  const json j = json::parse(read(dir.path() / "s" / "summary.json"));
  ASSERT_TRUE(j.at("flags").is_array());
  EXPECT_TRUE(j["flags"].empty());
  EXPECT_NE(read(dir.path() / "s" / "report.md").find("No flags"), std::string::npos);
  // A failed simulation is a flag, with what to change.
  const fs::path bad = dir.write("f.ini", "[sim]\nmax_steps = 5\n[output]\nplots = false\n");
  const CommandResult f = run_flgrip("simulate " + bad.string() + " --out " + (dir.path() / "f").string(), dir.path());
  EXPECT_EQ(f.code, 3);
  const json jf = json::parse(read(dir.path() / "f" / "summary.json"));
  EXPECT_EQ(flag_ids(jf), std::vector<std::string>{"simulate/simulation_failed"});
  EXPECT_NE(jf["flags"][0]["message"].get<std::string>().find("max_steps"), std::string::npos);
}

TEST(FlgripFlags, ExcitationThatViolatesItsLimitsIsAFlagOfIdentify) {
  const TempDir dir;
  // A heavier gripper, known to be so: holding itself up needs more torque than the design may use.
  const fs::path study = dir.write("id.ini", kIdentifyStudy);
  const fs::path out = dir.path() / "out";
  const CommandResult r = run_flgrip("identify " + study.string() + " --controller_model.m1 0.016 --controller_model.m2 0.0104"
                                     " --plant.m1 0.0166 --plant.m2 0.0098 --identification.repetitions 0 --out " + out.string(),
                                     dir.path());
  EXPECT_EQ(r.code, 3) << r.out << r.err;
  const json est = json::parse(read(out / "estimates.json"));
  ASSERT_FALSE(est["excitation_design"]["feasible"].get<bool>()) << "the test needs an infeasible design";
  const json summary = json::parse(read(out / "summary.json"));
  EXPECT_TRUE(has(flag_ids(summary), "identify/excitation_infeasible")) << summary["flags"];
  EXPECT_EQ(r.out.find("identification ok"), std::string::npos) << r.out;
}

namespace {

// Runs the flagship on a reduced size with `extra` options and checks that every flag of every
// stage's summary.json reaches the study's summary.json (the stage named) and its first screen
// (before the identified parameters), and that the study exits 3. Returns the study's flag ids.
// A gripper twice as heavy as its experiment's limits allow: the identify stage is flagged
// (excitation_infeasible, poorly_identifiable) but its estimate is usable, from the continuous-time
// experiment with exact angles (on the rig's chain its fit does not converge: unusable).
const char* const kHeavyGripper =
    " --controller_model.m1 0.016 --controller_model.m2 0.0104 --plant.m1 0.0166 --plant.m2 0.0098"
    " --excitation.sample_period 0 --identification.filter savitzky-golay --identification.cross_check false";

std::vector<std::string> study_flags_carried(const TempDir& dir, const std::string& name, const std::string& extra) {
  const fs::path out = dir.path() / name;
  const std::string args =
      " --identification.repetitions 0 --identification.design_evaluations 60 --tuning.max_evaluations 15"
      " --identification.continue_when_flagged true"
      " --tuning.ensemble_samples 8 --tuning.verification_samples 60 --tuning.backoff_rounds 1"
      " --robustness.samples 64 --robustness.envelope_samples 0 --robustness.sweeps false --output.plots false" + extra;
  const CommandResult r = run_flgrip("study " + std::string(FLGRIP_SOURCE_DIR) + "/studies/gripper.ini --out " +
                                         out.string() + args, dir.path());
  EXPECT_EQ(r.code, 3) << r.out << r.err;
  const json summary = json::parse(read(out / "summary.json"));
  const std::vector<std::string> ids = flag_ids(summary);
  const std::string md = read(out / "report.md");
  const std::size_t first_section = md.find("## What we identified");
  EXPECT_NE(first_section, std::string::npos);
  std::size_t carried = 0;
  for (const char* stage : {"identify", "tune-nominal", "tune-robust", "robustness"}) {
    const json s = json::parse(read(out / stage / "summary.json"));
    for (const json& f : s.at("flags")) {
      const std::string id = std::string(stage) + "/" + f.at("check").get<std::string>();
      EXPECT_TRUE(has(ids, id)) << id;
      EXPECT_LT(md.find(f.at("message").get<std::string>()), first_section) << id << ": on the first screen";
      EXPECT_NE(r.out.find("FLAG " + id), std::string::npos) << id << " printed";
      ++carried;
    }
  }
  const auto own = std::count_if(ids.begin(), ids.end(), [](const std::string& id) { return id.rfind("study/", 0) == 0; });
  EXPECT_EQ(ids.size(), carried + static_cast<std::size_t>(own)) << "only the stages' flags and the study's own";
  if (has(ids, "identify/poorly_identifiable") || has(ids, "identify/excitation_infeasible")) {
    EXPECT_EQ(r.out.find("identification ok"), std::string::npos) << r.out;
  }
  return ids;
}

}  // namespace

// A heavier gripper, known to be heavier: the excitation design cannot meet its torque limits and
// identifies l2 poorly; the study is flagged with them (it used to print "identification ok" and exit 0).
TEST(FlgripFlags, StudyCarriesTheIdentifyStagesFlagsToItsSummaryAndFirstScreen) {
  const TempDir dir;
  const std::vector<std::string> ids = study_flags_carried(
      dir, "heavy", kHeavyGripper);
  EXPECT_TRUE(has(ids, "identify/excitation_infeasible"));
  EXPECT_TRUE(has(ids, "identify/poorly_identifiable"));
}

// The same flagged (but usable) identification without identification.continue_when_flagged: the
// study stops after it, saying how to go on.
TEST(FlgripFlags, StudyStopsAfterAFlaggedIdentificationUnlessAllowed) {
  const TempDir dir;
  const fs::path out = dir.path() / "heavy";
  const CommandResult r = run_flgrip("study " + std::string(FLGRIP_SOURCE_DIR) + "/studies/gripper.ini --out " +
                                         out.string() + " --identification.repetitions 0 --identification.design_evaluations 60"
                                         " --output.plots false --identification.continue_when_flagged false" +
                                         kHeavyGripper,
                                     dir.path());
  EXPECT_EQ(r.code, 3) << r.out << r.err;
  EXPECT_EQ(r.out.find("== 2/4"), std::string::npos) << "no tuning on a flagged estimate";
  const json summary = json::parse(read(out / "summary.json"));
  const std::vector<std::string> ids = flag_ids(summary);
  EXPECT_TRUE(has(ids, "identify/poorly_identifiable")) << summary["flags"];
  EXPECT_TRUE(has(ids, "study/stopped_after_identification")) << summary["flags"];
  EXPECT_NE(summary["flags"].dump().find("identification.continue_when_flagged = true"), std::string::npos);
  EXPECT_FALSE(fs::exists(out / "tune-nominal"));
}

// Narrow bounds on omega0 (higher gains track better, so the tuned values sit on them).
TEST(FlgripFlags, StudyCarriesTheTuningStagesFlagsToItsSummaryAndFirstScreen) {
  const TempDir dir;
  const std::vector<std::string> ids =
      study_flags_carried(dir, "bounded", " --tuning.omega0_1 '2 3' --tuning.omega0_2 '2 3'");
  EXPECT_TRUE(has(ids, "tune-nominal/gains_at_bounds"));
  EXPECT_TRUE(has(ids, "tune-robust/gains_at_bounds"));
}

// Measured data in which the gripper never moves: the study stops after its identify stage
// (nothing is tuned on a non-identifiable estimate), flagged, with the flags on its first screen.
TEST(FlgripFlags, StudyStopsAfterANonIdentifiableIdentification) {
  const TempDir dir;
  const fs::path csv = write_still_csv(dir);
  const fs::path out = dir.path() / "still";
  const CommandResult r = run_flgrip("study " + std::string(FLGRIP_SOURCE_DIR) + "/studies/gripper.ini --out " + out.string() +
                                         " --identification.data " + csv.string() +
                                         " --identification.repetitions 0 --output.plots false",
                                     dir.path());
  EXPECT_EQ(r.code, 3) << r.out << r.err;
  EXPECT_EQ(r.out.find("== 2/4"), std::string::npos) << "no tuning on a non-identifiable estimate";
  const json summary = json::parse(read(out / "summary.json"));
  const std::vector<std::string> ids = flag_ids(summary);
  EXPECT_TRUE(has(ids, "identify/not_identifiable")) << summary["flags"];
  EXPECT_TRUE(has(ids, "study/stopped_after_identification")) << summary["flags"];
  EXPECT_FALSE(summary.at("completed").get<bool>());
  const std::string md = read(out / "report.md");
  EXPECT_NE(md.find("`not_identifiable`"), std::string::npos) << md;
  EXPECT_NE(md.find("`stopped_after_identification`"), std::string::npos) << md;
  EXPECT_FALSE(fs::exists(out / "tune-nominal"));
}

// Keys in degrees bind to radian fields, converted at the key (deg_to_rad on read). resolved.ini
// and a library rule's message repeat the value as given: 0.041 does not survive deg -> rad -> deg
// (0.041 * (pi / 180) * (180 / pi) != 0.041), and resolved.ini must repeat the run bit for bit.
TEST(StudyFile, DegreeKeysAreConvertedAtTheKeyAndRepeatedAsGiven) {
  ASSERT_NE(flgrip::rad_to_deg(flgrip::deg_to_rad(0.041)), 0.041) << "the case needs a value that does not round-trip";
  const TempDir dir;
  const fs::path study =
      dir.write("s.ini", "[controller]\nsample_period = 0.001\nencoder_resolution_deg = 0.041\nnoise_std_deg = 0.059\n");
  const auto s = load_simulation_study(study.string(), {});
  EXPECT_EQ(s.scenario.controller.digital.encoder_resolution, flgrip::deg_to_rad(0.041));
  EXPECT_EQ(s.scenario.controller.digital.noise_std, flgrip::deg_to_rad(0.059));
  const std::string ini = flgrip::cli::resolved_ini(s);
  EXPECT_NE(ini.find("\nencoder_resolution_deg = 0.041\n"), std::string::npos) << ini;
  EXPECT_NE(ini.find("\nnoise_std_deg = 0.059\n"), std::string::npos) << ini;
  const fs::path resolved = dir.write("resolved.ini", ini);
  EXPECT_EQ(load_simulation_study(resolved.string(), {}).scenario.controller.digital.encoder_resolution,
            s.scenario.controller.digital.encoder_resolution);
  // The library's rule (ControllerOptions::validate, in radians) is reported at the key, in degrees.
  const fs::path unsampled = dir.write("u.ini", "[controller]\nencoder_resolution_deg = 0.041\n");
  EXPECT_EQ(load_error(unsampled.string()),
            unsampled.string() + ":2: controller.encoder_resolution_deg = 0.041: needs sample_period > 0");
}

// `flgrip study` hands each stage's result to the next in memory (cli/stages.hpp): the identify
// stage's estimate and covariance reach the robust tuning and the campaign with its folder gone,
// and what a stage hands over is what its files' readers (report/*_report.hpp) read from them, bit
// for bit, so that a resumed study, which reads a kept stage's folder, continues alike.
TEST(StudyStages, HandOverTheirResultsInMemoryAsTheirFilesReadersReadThem) {
  namespace cli = flgrip::cli;
  namespace report = flgrip::report;
  const TempDir dir;
  cli::SimulationStudy id =
      cli::load_study(dir.write("id.ini", kIdentifyStudy).string(), variables_map(), cli::StudyKind::identification);
  id.identification.repetition.repetitions = 0;
  id.output_dir = dir.path() / "id";
  report::IdentificationOutcome identified;
  ASSERT_EQ(cli::identify_study(id, {}, &identified), 0);
  ASSERT_TRUE(identified.usable);
  const report::IdentificationOutcome read_back = report::read_identification_outcome(dir.path() / "id");
  EXPECT_EQ(identified.estimates.names, read_back.estimates.names);
  EXPECT_EQ(identified.estimates.mean, read_back.estimates.mean);
  EXPECT_EQ(identified.estimates.covariance, read_back.estimates.covariance);
  EXPECT_EQ(identified.document, read_back.document);
  EXPECT_TRUE(read_back.usable);
  identified.estimates.source = "the identify stage";
  fs::remove_all(dir.path() / "id");  // the later stages do not read it

  const std::string mismatch = "[uncertainty]\nfrom_identification = id/estimates.json\n[output]\nplots = false\n";
  cli::SimulationStudy tuning = cli::load_study(
      dir.write("t.ini", mismatch + "[tuning]\nrobust = true\nomega0_1 = 5 15\ntau_max1 = 0.008\nmax_evaluations = 8\n"
                                    "ensemble_samples = 8\nverification_samples = 40\nbackoff_rounds = 1\n")
          .string(),
      variables_map(), cli::StudyKind::tuning);
  tuning.output_dir = dir.path() / "t";
  report::TuningOutcome tuned;
  const int tuned_code = cli::tune_study(tuning, {{}, &identified.estimates}, &tuned);
  ASSERT_TRUE(tuned_code == 0 || tuned_code == 3) << tuned_code;
  const report::TuningOutcome tuned_back = report::read_tuning_outcome(dir.path() / "t" / "summary.json");
  EXPECT_EQ(tuned.names, tuned_back.names);
  EXPECT_EQ(tuned.x, tuned_back.x);
  EXPECT_EQ(tuned.kp, tuned_back.kp);
  EXPECT_EQ(tuned.kd, tuned_back.kd);
  EXPECT_EQ(tuned.ta, tuned_back.ta);
  EXPECT_EQ(tuned.feasible, tuned_back.feasible);
  EXPECT_EQ(tuned.active, tuned_back.active);
  EXPECT_EQ(tuned.backoff_rounds, tuned_back.backoff_rounds);
  ASSERT_TRUE(tuned.fresh && tuned_back.fresh);
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(tuned.fresh->torque_exceedance[k].probability, tuned_back.fresh->torque_exceedance[k].probability);
    EXPECT_EQ(tuned.fresh->torque_exceedance[k].ci95.high, tuned_back.fresh->torque_exceedance[k].ci95.high);
  }
  EXPECT_EQ(tuned.fresh->objective_quantile, tuned_back.fresh->objective_quantile);
  ASSERT_EQ(tuned.flags.size(), tuned_back.flags.size());
  for (std::size_t i = 0; i < tuned.flags.size(); ++i) EXPECT_EQ(tuned.flags[i].check, tuned_back.flags[i].check);

  cli::SimulationStudy campaign = cli::load_study(
      dir.write("r.ini", mismatch + "[robustness]\nsamples = 40\nenvelope_samples = 0\nsweeps = false\n[sim]\nt_end = 1\n")
          .string(),
      variables_map(), cli::StudyKind::robustness);
  campaign.output_dir = dir.path() / "r";
  report::RobustnessOutcome tracked;
  const int tracked_code = cli::robustness_study(campaign, {{}, &identified.estimates}, &tracked);
  ASSERT_TRUE(tracked_code == 0 || tracked_code == 3) << tracked_code;
  EXPECT_EQ(tracked.summary, report::read_robustness_outcome(dir.path() / "r" / "summary.json").summary);
  EXPECT_NE(read(dir.path() / "r" / "report.md").find("covariance of the identify stage"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir.path() / "id"));
}

// ---- identify: the designed excitation as a rig runs it (excitation.csv, excitation.ini) --------

namespace {

// The numbers of a CSV file with a header line after any '#' comment lines: the header and the rows.
struct Csv {
  std::string header;
  std::vector<std::vector<double>> rows;
};
Csv read_csv(const fs::path& p) {
  std::istringstream in(read(p));
  Csv csv;
  while (std::getline(in, csv.header) && csv.header.rfind('#', 0) == 0) {
  }
  for (std::string line; std::getline(in, line);) {
    std::vector<double> row;
    std::istringstream cells(line);
    for (std::string cell; std::getline(cells, cell, ',');) row.push_back(std::strtod(cell.c_str(), nullptr));
    csv.rows.push_back(row);
  }
  return csv;
}

// kIdentifyStudy (designed excitation, 4 s) with a digital controller at 1 kHz, which logs the
// experiment itself (its rate, its own readings: no angle noise of the experiment's).
const char* const kExcitationArgs =
    " --identification.repetitions 0 --controller.sample_period 0.001 --experiment.sample_rate 1000"
    " --experiment.q1_noise_std_deg 0 --experiment.q2_noise_std_deg 0";
constexpr double kExcitationTs = 0.001, kExcitationDuration = 4.0;

}  // namespace

TEST(FlgripIdentify, ExcitationCsvIsTheDesignedReferenceAtTheControllersRate) {
  const TempDir dir;
  const fs::path file = dir.write("id.ini", kIdentifyStudy);
  const fs::path out = dir.path() / "id";
  const CommandResult r = run_flgrip("identify " + file.string() + kExcitationArgs + " --out " + out.string(), dir.path());
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  const Csv csv = read_csv(out / "excitation.csv");
  EXPECT_EQ(csv.header, "t,q1,q2,dq1,dq2,ddq1,ddq2");
  // One row per controller sample t_k = k Ts, t_k <= t_end: 4001 rows, none missing or extra.
  const std::size_t n = static_cast<std::size_t>(std::llround(kExcitationDuration / kExcitationTs)) + 1;
  ASSERT_EQ(csv.rows.size(), n);

  // The trajectory the loader builds from excitation.ini, and the closed form of its coefficients.
  const auto s = load_simulation_study(dir.write("rerun.ini", "[study]\ninclude = id/excitation.ini\n").string(), {});
  ASSERT_TRUE(s.scenario.reference.is_fourier());
  const flgrip::trajectory::FourierTrajectory& f = s.scenario.reference.fourier();
  EXPECT_EQ(f.base_frequency(), 0.25);
  EXPECT_EQ(f.harmonics(), 3);
  EXPECT_EQ(f.q0()[0], flgrip::deg_to_rad(60.0));
  EXPECT_EQ(f.q0()[1], flgrip::deg_to_rad(-45.0));
  const double w = 2.0 * std::acos(-1.0) * f.base_frequency();
  double largest_dq = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const std::vector<double>& row = csv.rows[k];
    ASSERT_EQ(row.size(), 7u) << k;
    const double t = static_cast<double>(k) * kExcitationTs;
    ASSERT_EQ(row[0], t) << k;
    const flgrip::trajectory::Reference ref = f.at(t);
    for (int j = 0; j < 2; ++j) {
      EXPECT_EQ(row[1 + j], ref.q[j]) << k;  // bit for bit: the numbers round-trip
      EXPECT_EQ(row[3 + j], ref.dq[j]) << k;
      EXPECT_EQ(row[5 + j], ref.ddq[j]) << k;
      // q = q0 + sum_l [a_l sin(w l t) - b_l (cos(w l t) - 1)] / (w l), and its derivatives.
      double q = f.q0()[j], dq = 0.0, ddq = 0.0;
      for (int l = 1; l <= f.harmonics(); ++l) {
        const double a = f.a()[l - 1][j], b = f.b()[l - 1][j], x = w * l * t;
        q += (a * std::sin(x) - b * (std::cos(x) - 1.0)) / (w * l);
        dq += a * std::cos(x) + b * std::sin(x);
        ddq += w * l * (b * std::cos(x) - a * std::sin(x));
      }
      EXPECT_NEAR(row[1 + j], q, 1e-12) << k;
      EXPECT_NEAR(row[3 + j], dq, 1e-12) << k;
      EXPECT_NEAR(row[5 + j], ddq, 1e-11) << k;
      largest_dq = std::max(largest_dq, std::abs(dq));
    }
  }
  EXPECT_GT(largest_dq, 0.1);  // a designed excitation that moves, not the all-zero coefficients

  const auto summary = nlohmann::json::parse(read(out / "summary.json"));
  const auto& e = summary.at("excitation");
  EXPECT_EQ(e.at("reference"), "excitation.csv");
  EXPECT_EQ(e.at("coefficients"), "excitation.ini");
  EXPECT_EQ(e.at("base_frequency_hz").get<double>(), 0.25);
  EXPECT_EQ(e.at("harmonics").get<int>(), 3);
  EXPECT_EQ(e.at("period_s").get<double>(), 4.0);
  EXPECT_EQ(e.at("sample_period_s").get<double>(), kExcitationTs);
  EXPECT_EQ(e.at("rows").get<std::size_t>(), n);

  // Without a digital controller the grid is the experiment's sample rate (500 Hz).
  const fs::path continuous = dir.path() / "continuous";
  ASSERT_EQ(run_flgrip("identify " + file.string() + " --identification.repetitions 0 --out " + continuous.string(),
                       dir.path()).code, 0);
  const Csv slow = read_csv(continuous / "excitation.csv");
  ASSERT_EQ(slow.rows.size(), static_cast<std::size_t>(std::llround(kExcitationDuration * 500.0)) + 1);
  EXPECT_EQ(slow.rows[1][0], 1.0 / 500.0);
  EXPECT_EQ(slow.rows.back()[0], static_cast<double>(slow.rows.size() - 1) * (1.0 / 500.0));
}

TEST(FlgripIdentify, ExcitationIniRepeatsTheReferenceInASimulation) {
  const TempDir dir;
  const fs::path file = dir.write("id.ini", kIdentifyStudy);
  const fs::path out = dir.path() / "id";
  // An exact actuator, so that the simulation below is the experiment's closed loop.
  ASSERT_EQ(run_flgrip("identify " + file.string() + kExcitationArgs +
                           " --experiment.tau1_noise_std 0 --experiment.tau2_noise_std 0 --out " + out.string(),
                       dir.path()).code, 0);
  // The identify study's plant, model and controller, its reference from excitation.ini only.
  const fs::path sim = dir.write("sim.ini",
                                 "[study]\nname = rerun\ninclude = id/excitation.ini\n"
                                 "[plant]\nm1 = 0.0083\nl1 = 0.0601\nm2 = 0.0049\nl2 = 0.0445\n"
                                 "[controller_model]\nm1 = 0.00799\nl1 = 0.05831\nm2 = 0.00521\nl2 = 0.0422\n"
                                 "[controller]\nsample_period = 0.001\n"
                                 "[sim]\nt_end = 4\noutput_dt = 0.001\n[output]\nplots = false\n");
  const CommandResult r = run_flgrip("simulate " + sim.string() + " --out " + (dir.path() / "sim").string(), dir.path());
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  // simulate's reference columns (qd, dqd, ddqd) are excitation.csv's q, dq, ddq, row by row.
  const Csv excitation = read_csv(out / "excitation.csv"), trajectory = read_csv(dir.path() / "sim" / "trajectory.csv");
  ASSERT_EQ(trajectory.rows.size(), excitation.rows.size());
  for (std::size_t k = 0; k < excitation.rows.size(); ++k) {
    ASSERT_EQ(trajectory.rows[k][0], excitation.rows[k][0]) << k;
    for (int c = 1; c <= 6; ++c) ASSERT_EQ(trajectory.rows[k][6 + c], excitation.rows[k][c]) << k << " column " << c;
  }
  // And it is the reference the experiment tracked: the same closed loop gives the controller's
  // logged readings (one per sample t_k < t_end; exact angles, no encoder), although the tracking
  // error itself is up to about 0.1 rad.
  const Csv measured = read_csv(out / "measured.csv");
  ASSERT_EQ(measured.rows.size(), trajectory.rows.size() - 1);
  for (std::size_t i = 0; i < measured.rows.size(); ++i) {
    const std::vector<double>& m = measured.rows[i];
    const std::vector<double>& q = trajectory.rows[i];
    ASSERT_EQ(m[0], q[0]) << i;
    ASSERT_NEAR(m[1], q[1], 1e-12) << i;
    ASSERT_NEAR(m[2], q[2], 1e-12) << i;
  }
}

TEST(FlgripIdentify, NoExcitationFilesForMeasuredDataOrATrapezoidMove) {
  const TempDir dir;
  const fs::path file = dir.write("id.ini", kIdentifyStudy);
  const fs::path out = dir.path() / "sim", out2 = dir.path() / "data";
  // kExcitationArgs log at the controller's rate (a 500 Hz log of a 1 kHz controller is refused as
  // measured data).
  const std::string rate;
  ASSERT_EQ(run_flgrip("identify " + file.string() + kExcitationArgs + rate + " --out " + out.string(), dir.path()).code, 0);
  ASSERT_TRUE(fs::exists(out / "excitation.csv"));
  const CommandResult r = run_flgrip("identify " + file.string() + kExcitationArgs + rate + " --data " +
                                         (out / "measured.csv").string() + " --out " + out2.string(),
                                     dir.path());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(out2 / "estimates.json"));
  EXPECT_FALSE(fs::exists(out2 / "excitation.csv"));
  EXPECT_FALSE(fs::exists(out2 / "excitation.ini"));
  EXPECT_FALSE(nlohmann::json::parse(read(out2 / "summary.json")).contains("excitation"));

  // Nor for a simulated experiment on the paper's trapezoid move (no Fourier excitation).
  std::string trapezoid = kIdentifyStudy;
  for (const std::string& cut : {std::string("mode = fourier\nq1_start_deg = 60\nq2_start_deg = -45\nbase_frequency = 0.25\n"
                                             "harmonics = 3\n"),
                                 std::string("design = true\n")}) {
    const std::size_t at = trapezoid.find(cut);
    ASSERT_NE(at, std::string::npos) << cut;
    trapezoid.erase(at, cut.size());
  }
  const fs::path move = dir.path() / "move";
  const int code = run_flgrip("identify " + dir.write("move.ini", trapezoid).string() + kExcitationArgs + " --out " +
                                  move.string(), dir.path()).code;
  ASSERT_TRUE(code == 0 || code == 3) << code;  // the paper's move identifies poorly: flagged
  EXPECT_TRUE(fs::exists(move / "measured.csv"));
  EXPECT_FALSE(fs::exists(move / "excitation.csv"));
  EXPECT_FALSE(fs::exists(move / "excitation.ini"));
  EXPECT_FALSE(nlohmann::json::parse(read(move / "summary.json")).contains("excitation"));
}

// The identify stage of `flgrip study` writes them too, on the grid of its experiment's controller
// ([excitation] sample_period, here 2 ms against the [controller]'s 1 ms and the sensors' 1 kHz).
TEST(StudyStages, IdentifyStageWritesTheExcitationOnItsControllersGrid) {
  namespace cli = flgrip::cli;
  const TempDir dir;
  const fs::path file = dir.write(
      "pipeline.ini",
      "[plant]\nm1 = 0.0083\nl1 = 0.0601\nm2 = 0.0049\nl2 = 0.0445\n"
      "[controller_model]\nm1 = 0.00799\nl1 = 0.05831\nm2 = 0.00521\nl2 = 0.0422\n[controller]\nsample_period = 0.001\n"
      "[excitation]\nbase_frequency = 0.25\nharmonics = 3\nduration = 4\nsample_period = 0.002\n"
      "[experiment]\nsample_rate = 500\nseed = 3\n"
      "[identification]\ndesign_evaluations = 300\nfilter_half_window = 20\nrepetitions = 0\n[output]\nplots = false\n");
  const cli::SimulationStudy pipeline = cli::load_study(file.string(), variables_map(), cli::StudyKind::study);
  cli::SimulationStudy id = cli::stage_study(pipeline, cli::StudyKind::identification);
  id.output_dir = dir.path() / "identify";
  const int code = cli::identify_study(id, {}, nullptr);
  ASSERT_TRUE(code == 0 || code == 3) << code;
  const Csv csv = read_csv(id.output_dir / "excitation.csv");
  ASSERT_EQ(csv.rows.size(), 2001u);  // t_k = k * 2 ms, k = 0 .. 2000
  for (std::size_t k = 0; k < csv.rows.size(); ++k) ASSERT_EQ(csv.rows[k][0], static_cast<double>(k) * 0.002) << k;
  const auto e = nlohmann::json::parse(read(id.output_dir / "summary.json")).at("excitation");
  EXPECT_EQ(e.at("sample_period_s").get<double>(), 0.002);
  EXPECT_EQ(e.at("rows").get<std::size_t>(), 2001u);
  EXPECT_TRUE(fs::exists(id.output_dir / "excitation.ini"));
}

// ---- measured logs (ident/measured_log.hpp): a rig's log identifies, saying how it was read ----
namespace {
const char* kLogStudy =
    "[trajectory]\nmode = fourier\nq1_start_deg = 60\nq2_start_deg = -45\nbase_frequency = 0.25\nharmonics = 3\n"
    "a1_1 = 0.9\na2_1 = 1.0\nb1_2 = 0.8\na2_2 = -0.9\na1_3 = 0.6\nb2_3 = 0.7\n"
    "[sim]\nt_end = 4\n[experiment]\nsample_rate = 1000\nq1_noise_std_deg = 1e-4\nq2_noise_std_deg = 1e-4\n"
    "tau1_noise_std = 2e-5\ntau2_noise_std = 2e-5\n[identification]\nrepetitions = 0\n[output]\nplots = false\n";

// measured.csv of `out` rewritten as a logger would: stamps moved by stamp(k, t), an extra
// column "status" of text.
template <class Stamp>
std::string relogged(const fs::path& measured, Stamp stamp) {
  std::istringstream in(read(measured));
  std::string line, text;
  int k = -1;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (k < 0) {
      text += line + ",status\n";
    } else {
      const std::size_t comma = line.find(',');
      char t[40];
      std::snprintf(t, sizeof t, "%.17g", stamp(k, std::stod(line.substr(0, comma))));
      text += std::string(t) + line.substr(comma) + ",ok\n";
    }
    ++k;
  }
  return text;
}
}  // namespace

TEST(FlgripIdentify, DigitalLogWithJitterAndAnExtraColumnIdentifiesOnTheNominalGrid) {
  const TempDir dir;
  const fs::path study = dir.write("id.ini", kLogStudy);
  const fs::path sim = dir.path() / "sim", plain = dir.path() / "plain", log = dir.path() / "log";
  ASSERT_EQ(run_flgrip("identify " + study.string() + " --out " + sim.string(), dir.path()).code, 0);
  // The same log read as a digital controller's (delay, floor encoder), on its own stamps and on
  // jittered ones.
  const std::string chain = " --controller.sample_period 0.001 --controller.delay_samples 1"
                            " --controller.encoder_resolution_deg 0.087890625 --controller.encoder_rounding floor";
  ASSERT_EQ(run_flgrip("identify " + study.string() + chain + " --data " + (sim / "measured.csv").string() + " --out " +
                           plain.string(), dir.path()).code, 0);
  // Stamps off by up to 5 % of the 1 ms period, within the default tolerance (10 %).
  const fs::path jittered =
      dir.write("jittered.csv", relogged(sim / "measured.csv", [](int k, double t) { return t + 5e-5 * std::sin(k); }));
  const CommandResult r =
      run_flgrip("identify " + study.string() + chain + " --data " + jittered.string() + " --out " + log.string(), dir.path());
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("the nominal grid is used"), std::string::npos) << r.out;
  const json d = json::parse(read(log / "summary.json")).at("data_import");
  EXPECT_EQ(d.at("timestamps"), "nominal");
  EXPECT_EQ(d.at("torque"), "command");  // auto: a digital controller's log holds its command
  EXPECT_EQ(d.at("controller_period_s").get<double>(), 0.001);
  EXPECT_EQ(d.at("delay_samples").get<int>(), 1);
  EXPECT_EQ(d.at("rows_per_controller_sample").get<int>(), 1);
  EXPECT_EQ(d.at("period_s").get<double>(), 0.001);
  EXPECT_NEAR(d.at("encoder_resolution_rad").get<double>(), 0.087890625 * M_PI / 180, 1e-18);
  EXPECT_EQ(d.at("encoder_rounding"), "floor");
  EXPECT_EQ(d.at("ignored_columns"), json::array({"status"}));
  EXPECT_GT(d.at("max_jitter_periods").get<double>(), 0.04);
  EXPECT_LE(d.at("max_jitter_periods").get<double>(), 0.05 + 1e-9);
  EXPECT_NE(read(log / "report.md").find("Data import:"), std::string::npos);
  // On the nominal grid the estimates are those of the unjittered file.
  const json a = json::parse(read(plain / "estimates.json")), b = json::parse(read(log / "estimates.json"));
  for (const char* name : {"m1", "l1", "m2", "l2"}) {
    const double x = a["parameters"][name]["value"], y = b["parameters"][name]["value"];
    EXPECT_NEAR(y, x, 1e-9 * std::abs(x)) << name;
  }
  // The unjittered run's stamps are the nominal grid already.
  const json p = json::parse(read(plain / "summary.json")).at("data_import");
  EXPECT_EQ(p.at("timestamps"), "nominal");
}

TEST(FlgripIdentify, DriftingStampsAreRefusedOrResampledWhenAsked) {
  const TempDir dir;
  const fs::path study = dir.write("id.ini", kLogStudy);
  const fs::path sim = dir.path() / "sim", refused = dir.path() / "refused", resampled = dir.path() / "resampled";
  ASSERT_EQ(run_flgrip("identify " + study.string() + " --out " + sim.string(), dir.path()).code, 0);
  // The logger's clock runs 0.01 % slow: 0.4 periods behind after 4 s.
  const fs::path drifting = dir.write("drifting.csv", relogged(sim / "measured.csv", [](int, double t) { return t * 1.0001; }));
  const std::string args = "identify " + study.string() + " --controller.sample_period 0.001 --data " + drifting.string();
  const CommandResult no = run_flgrip(args + " --out " + refused.string(), dir.path());
  EXPECT_EQ(no.code, 2);
  EXPECT_NE(no.err.find("periods off the nominal grid"), std::string::npos) << no.err;
  EXPECT_FALSE(fs::exists(refused));
  const CommandResult yes = run_flgrip(args + " --identification.data_resample true --out " + resampled.string(), dir.path());
  ASSERT_EQ(yes.code, 0) << yes.out << yes.err;
  const json d = json::parse(read(resampled / "summary.json")).at("data_import");
  EXPECT_EQ(d.at("timestamps"), "resampled");
  EXPECT_EQ(d.at("samples").get<int>(), 4001);  // the grid up to the last stamp, 4.0004 s
  EXPECT_NE(d.at("notes").dump().find("resampled to the nominal period 0.001 s"), std::string::npos) << d.dump();
}

TEST(FlgripIdentify, SimulatesTrajectoryCsvLoadsWithItsExtraColumnsNoted) {
  const TempDir dir;
  const fs::path sim_study = dir.write("sim.ini", "[sim]\nt_end = 1\n[output]\nplots = false\n");
  const fs::path study = dir.write("id.ini", kLogStudy);
  const fs::path sim = dir.path() / "sim", id = dir.path() / "id";
  ASSERT_EQ(run_flgrip("simulate " + sim_study.string() + " --out " + sim.string(), dir.path()).code, 0);
  const CommandResult r =
      run_flgrip("identify " + study.string() + " --data " + (sim / "trajectory.csv").string() + " --out " + id.string(), dir.path());
  // The paper's move may excite the parameters poorly (exit 3, flagged); the file is read either way.
  EXPECT_TRUE(r.code == 0 || r.code == 3) << r.code << r.err;
  const json d = json::parse(read(id / "summary.json")).at("data_import");
  EXPECT_EQ(d.at("ignored_columns"),
            json::array({"qd1", "qd2", "dqd1", "dqd2", "ddqd1", "ddqd2", "e1", "e2"}));
  EXPECT_EQ(d.at("rows_read").get<int>(), 1001);
}

TEST(FlgripIdentify, ParallelFilterHoldsOnTheRigsChainWhereSavitzkyGolayFails) {
  // studies/identification.ini on the rig's chain: the 1 kHz controller with one sample of delay
  // and the 4096-count encoder in the loop and on the logged angles. The Savitzky-Golay path is
  // many stds off (9.7 in this run; docs/identification.md); identification.filter = parallel is
  // within 4.
  const TempDir dir;
  const std::string rig = " --controller.sample_period 0.001 --controller.delay_samples 1"
                          " --controller.encoder_resolution_deg 0.087890625"
                          " --experiment.q1_noise_std_deg 0 --experiment.q2_noise_std_deg 0 --identification.repetitions 0"
                          " --output.plots false";
  for (const char* filter : {"savitzky-golay", "parallel"}) {
    SCOPED_TRACE(filter);
    const fs::path out = dir.path() / filter;
    const CommandResult r = run_flgrip("identify " + std::string(FLGRIP_SOURCE_DIR) + "/studies/identification.ini" +
                                           rig + " --identification.filter " + filter +
                                           " --identification.cross_check false --out " + out.string(),
                                       dir.path());
    ASSERT_TRUE(r.code == 0 || r.code == 3) << r.out << r.err;
    const auto j = nlohmann::json::parse(read(out / "estimates.json"));
    EXPECT_EQ(j["filter"]["kind"], filter);
    double worst = 0.0;
    for (const char* name : {"m1", "l1", "m2", "l2"}) {
      const auto& p = j["parameters"][name];
      worst = std::max(worst, std::abs(p["value"].get<double>() - p["truth"].get<double>()) / p["std"].get<double>());
    }
    if (std::string(filter) == "parallel") {
      EXPECT_EQ(r.code, 0) << r.out;
      EXPECT_LT(worst, 4.0);
      EXPECT_EQ(j["filter"]["decimation"], 113);
    } else {
      EXPECT_GT(worst, 5.0);
    }
  }
}

// studies/identification.ini runs on the rig: its validation by repetition simulates every
// repetition's closed loop, reports the joint region's coverage and names the chain's bound.
TEST(FlgripIdentify, RigStudyReportsTheJointRegionAndTheChainsBound) {
  const TempDir dir;
  const fs::path out = dir.path() / "rig";
  const CommandResult r = run_flgrip("identify " + std::string(FLGRIP_SOURCE_DIR) +
                                         "/studies/identification.ini --identification.repetitions 20 --output.plots false"
                                         " --out " + out.string(),
                                     dir.path());
  ASSERT_TRUE(r.code == 0 || r.code == 3) << r.out << r.err;
  const auto j = nlohmann::json::parse(read(out / "estimates.json"));
  const auto& rep = j["repetitions"];
  EXPECT_EQ(rep["repetitions"], 20);
  EXPECT_EQ(rep["failures"], 0);
  const double joint = rep["joint_coverage95"].get<double>();
  EXPECT_GE(joint, 0.0);
  EXPECT_LE(joint, 1.0);
  EXPECT_LE(rep["joint_coverage95_wilson"][0].get<double>(), joint);
  EXPECT_GE(rep["joint_coverage95_wilson"][1].get<double>(), joint);
  const std::string md = read(out / "report.md");
  EXPECT_NE(md.find("linearized measurement chain"), std::string::npos);
  EXPECT_NE(md.find("joint 95 % region"), std::string::npos);
  EXPECT_EQ(j["filter"]["kind"], "parallel");
  // 20 closed loops, each with its own grid offset and actuator noise: the estimates differ.
  for (const auto& p : rep["parameters"]) EXPECT_GT(p["empirical_std"].get<double>(), 0.0) << p["name"];
}

TEST(FlgripIdentify, CrossCheckGivesBothEstimatesAndTheirDifference) {
  // identification.cross_check on the rig's chain: the IV estimate beside the parallel filter's in
  // summary.json, estimates.json and report.md; on honest data they agree (no estimators_disagree).
  const TempDir dir;
  const fs::path out = dir.path() / "out";
  const CommandResult r = run_flgrip(
      "identify " + std::string(FLGRIP_SOURCE_DIR) + "/studies/identification.ini" +
          " --controller.sample_period 0.001 --controller.delay_samples 1 --controller.encoder_resolution_deg 0.087890625"
          " --experiment.q1_noise_std_deg 0 --experiment.q2_noise_std_deg 0 --identification.repetitions 0"
          " --output.plots false --identification.filter parallel --identification.cross_check true --out " +
          out.string(),
      dir.path());
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  const auto summary = nlohmann::json::parse(read(out / "summary.json"));
  const auto estimates = nlohmann::json::parse(read(out / "estimates.json"));
  for (const auto* j : {&summary, &estimates}) {
    const auto& c = (*j)["cross_check"];
    ASSERT_TRUE(c["ok"].get<bool>()) << c.dump();
    EXPECT_FALSE(c["disagree"].get<bool>());
    double worst = 0.0;
    for (const char* name : {"m1", "l1", "m2", "l2"}) {
      const auto& p = c["parameters"][name];
      EXPECT_DOUBLE_EQ(p["parallel"].get<double>(), estimates["parameters"][name]["value"].get<double>());
      const double z = (p["iv"].get<double>() - p["parallel"].get<double>()) /
                       std::hypot(p["parallel_std"].get<double>(), p["iv_std"].get<double>());
      EXPECT_NEAR(p["z"].get<double>(), z, 1e-12);
      worst = std::max(worst, std::abs(z));
    }
    EXPECT_NEAR(c["max_abs_z"].get<double>(), worst, 1e-12);
  }
  EXPECT_NE(read(out / "report.md").find("**Cross-check**"), std::string::npos);
}

// A study file whose name holds newlines and INI text: the comment line of resolved.ini that names
// it escapes them (\x0a), so no key is injected and resolved.ini repeats the run.
TEST(FlgripSimulate, AFileNameWithNewlinesInjectsNothingIntoResolvedIni) {
  const TempDir dir;
  const fs::path file = dir.write("evil\n[plant]\nm1 = 5.ini", "[sim]\nt_end = 1\n[output]\nplots = false\n");
  const fs::path out = dir.path() / "out", again = dir.path() / "again";
  ASSERT_EQ(run_flgrip("simulate '" + file.string() + "' --out " + out.string(), dir.path()).code, 0);
  const std::string ini = read(out / "resolved.ini");
  std::istringstream lines(ini);
  std::string first, second;
  std::getline(lines, first);
  std::getline(lines, second);
  EXPECT_NE(first.find("evil\\x0a[plant]\\x0am1 = 5.ini"), std::string::npos) << first;
  EXPECT_EQ(second.rfind("# Every key", 0), 0u) << second;
  EXPECT_EQ(ini.find("\nm1 = 5\n"), std::string::npos);
  ASSERT_EQ(run_flgrip("simulate " + (out / "resolved.ini").string() + " --out " + again.string(), dir.path()).code, 0);
  EXPECT_EQ(read(again / "trajectory.csv"), read(out / "trajectory.csv"));
}
