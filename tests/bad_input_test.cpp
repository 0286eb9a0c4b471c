// The bad-input catalogue: broken study files, command lines, measured CSVs, identification
// estimates and output directories for every subcommand, run through the real flgrip executable.
// Each case must give exit code 2, exactly one line on stderr that names the file (and line, or
// the key / option) and states the rule, and leave nothing behind: no output directory, no staging
// directory, no checkpoint (the case's directory holds only the files the case wrote).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace fs = std::filesystem;

namespace {

std::string read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Replaces every "{dir}" in `text` by `dir` (the case's directory).
std::string expand(std::string text, const fs::path& dir) {
  for (std::size_t p = text.find("{dir}"); p != std::string::npos; p = text.find("{dir}", p))
    text.replace(p, 5, dir.string());
  return text;
}

// Valid bases the cases break one thing of.
const std::string kSim = "[sim]\nt_end = 1\n[output]\nplots = false\n";
const std::string kRobust =
    "[uncertainty]\nm1 = uniform 10%\n[robustness]\nsamples = 20\n[sim]\nt_end = 1\n[output]\nplots = false\n";
const std::string kTune = "[tuning]\nomega0_1 = 5 15\nmax_evaluations = 5\n[sim]\nt_end = 1\n[output]\nplots = false\n";
// Identification from a measured CSV (data.csv in the case's directory, given by --data or the key).
const std::string kIdent =
    "[trajectory]\nmode = fourier\nq1_start_deg = 60\nq2_start_deg = -45\nbase_frequency = 0.25\nharmonics = 3\n"
    "[sim]\nt_end = 4\n[identification]\nrepetitions = 0\n[output]\nplots = false\n";
const std::string kIdentDesign =
    "[trajectory]\nmode = fourier\nbase_frequency = 0.25\nharmonics = 3\n[sim]\nt_end = 4\n"
    "[identification]\ndesign = true\ndesign_evaluations = 10\nrepetitions = 0\n[output]\nplots = false\n";

// A CSV header and `rows` rows of plausible data, strictly increasing in t.
std::string csv_rows(int rows, const std::string& header = "t,q1,q2,tau1,tau2") {
  std::string s = header + "\n";
  for (int i = 0; i < rows; ++i) {
    const double t = 0.01 * i;
    s += std::to_string(t) + "," + std::to_string(1.0 + 0.1 * t) + "," + std::to_string(-0.5 + 0.2 * t) + ",0.001,0.0002\n";
  }
  return s;
}

// estimates.json as an identify run writes it (names, parameters.<name>.value, covariance).
std::string estimates(const std::string& covariance, const std::string& names = R"(["m1", "m2"])") {
  return R"({"names": )" + names +
         R"(, "parameters": {"m1": {"value": 0.008, "std": 1e-4}, "m2": {"value": 0.005, "std": 1e-4}}, "covariance": )" +
         covariance + "}\n";
}
const std::string kFromId = "[uncertainty]\nfrom_identification = est.json\n[robustness]\nsamples = 20\n"
                            "[sim]\nt_end = 1\n[output]\nplots = false\n";

struct Case {
  std::string name;
  std::string command;  // simulate, verify, identify, robustness, tune, study
  std::string study;    // content of {dir}/study.ini; "<none>" = no study file is written
  std::string args;     // after the study file; {dir} expands; --out {dir}/out is appended unless given
  std::vector<std::pair<std::string, std::string>> files;  // more files in {dir}
  std::string where;    // the message must contain it (after {dir} expansion): file and line, or the option
  std::vector<std::string> says;  // and each of these: the key or option, a word of the rule
};

const std::string kStudy = "{dir}/study.ini";
// A valid `flgrip study` file but for what a case adds (its [tuning] decision variable).
const std::string kPipeline = "[tuning]\nomega0_1 = 5 15\nmax_evaluations = 5\n";

// A measured log of `rows` rows at period h (t_k = k h, or `stamp(k)`), angles q1 = 1 + 0.1 t,
// q2 = -0.5 + 0.2 t [rad] (or `q1(k)`), torques held over `hold` rows (changing at row 0 mod hold).
template <class Stamp, class Q1>
std::string log_rows(int rows, double h, int hold, Stamp stamp, Q1 q1) {
  std::string s = "t,q1,q2,tau1,tau2\n";
  char line[200];
  for (int k = 0; k < rows; ++k) {
    const double t = stamp(k, k * h);
    std::snprintf(line, sizeof line, "%.17g,%.17g,%.17g,%.17g,%.17g\n", t, q1(k, 1.0 + 0.1 * t), -0.5 + 0.2 * t,
                  1e-3 * (1 + k / hold), 2e-4 * (1 + k / hold));
    s += line;
  }
  return s;
}
std::string log_rows(int rows, double h, int hold = 1) {
  return log_rows(rows, h, hold, [](int, double t) { return t; }, [](int, double q) { return q; });
}

// Measured logs against the chain the study states ([controller] and identification.data_*).
std::vector<Case> measured_log_cases() {
  const std::string digital = kIdent + "[controller]\nsample_period = 0.001\ndelay_samples = 1\n";
  const std::string data = "--data {dir}/data.csv";
  const auto same_t = [](int, double t) { return t; };
  const auto same_q = [](int, double q) { return q; };
  return {
      {"log_angles_in_degrees", "identify", kIdent, data,
       {{"data.csv", log_rows(50, 0.01, 1, same_t, [](int k, double q) { return k == 7 ? 57.3 : q; })}},
       "{dir}/data.csv:9", {"q1 = 57.3", "beyond 2 pi", "did you give degrees?"}},
      {"log_wrong_period", "identify", digital, data, {{"data.csv", log_rows(50, 0.002)}}, "{dir}/data.csv",
       {"median time step = 0.002 s", "must be the log period 0.001 s (controller.sample_period)"}},
      {"log_period_in_whole_ms", "identify", kIdent + "[controller]\nsample_period = 1\n", data,
       {{"data.csv", log_rows(50, 0.001)}}, "{dir}/data.csv", {"must be the log period 1 s", "whole milliseconds"}},
      {"log_stamps_in_ms", "identify", digital, data, {{"data.csv", log_rows(30, 1.0)}}, "{dir}/data.csv",
       {"median time step = 1 s", "milliseconds"}},
      {"log_faster_than_stated", "identify", digital, data, {{"data.csv", log_rows(50, 1e-4)}}, "{dir}/data.csv",
       {"must be the log period 0.001 s", "10 times faster", "identification.data_period"}},
      {"log_rate_not_a_multiple", "identify", digital + "[identification]\ndata_period = 0.0003\n", data,
       {{"data.csv", log_rows(50, 0.0003)}}, kStudy + ":17", {"identification.data_period", "integer multiple"}},
      {"log_missing_period", "identify", kIdent + "[identification]\ndata_torque = command\n", data,
       {{"data.csv", log_rows(50, 0.001)}}, kStudy + ":14", {"identification.data_torque = command", "sample_period > 0"}},
      {"log_resample_without_period", "identify", kIdent + "[identification]\ndata_resample = true\n", data,
       {{"data.csv", log_rows(50, 0.001)}}, kStudy + ":14", {"identification.data_resample = true", "a period"}},
      {"log_jitter_key_half_a_period", "identify", digital + "[identification]\ndata_jitter = 0.5\n", data,
       {{"data.csv", log_rows(50, 0.001)}}, kStudy + ":17", {"identification.data_jitter = 0.5", "< 0.5"}},
      {"log_jitter_beyond_tolerance", "identify", digital, data,
       {{"data.csv", log_rows(50, 0.001, 1, [](int k, double t) { return k == 20 ? t + 0.0002 : t; }, same_q)}},
       "{dir}/data.csv:22", {"0.2 periods off the nominal grid", "identification.data_jitter", "data_resample"}},
      {"log_missing_row", "identify", digital, data,
       {{"data.csv", log_rows(50, 0.001, 1, [](int k, double t) { return k >= 30 ? t + 0.001 : t; }, same_q)}},
       "{dir}/data.csv:32", {"periods off the nominal grid", "missing rows?"}},
      {"log_resample_across_a_gap", "identify", digital + "[identification]\ndata_resample = true\n", data,
       {{"data.csv", log_rows(50, 0.001, 1, [](int k, double t) { return k >= 30 ? t + 0.005 : t; }, same_q)}},
       "{dir}/data.csv:32", {"a step of 6 periods", "resampling interpolates only across steps up to 2 periods"}},
      {"log_stamps_not_monotonic", "identify", digital, data,
       {{"data.csv", log_rows(50, 0.001, 1, [](int k, double t) { return k == 25 ? t - 0.003 : t; }, same_q)}},
       "{dir}/data.csv:27", {"must be strictly increasing"}},
      {"log_stamps_duplicated", "identify", digital, data,
       {{"data.csv", log_rows(50, 0.001, 1, [](int k, double t) { return k == 25 ? 0.024 : t; }, same_q)}},
       "{dir}/data.csv:27", {"t = 0.024", "must be strictly increasing"}},
      {"log_held_command_not_constant", "identify", digital + "[identification]\ndata_period = 0.0001\n", data,
       {{"data.csv", log_rows(200, 0.0001, 7)}}, "{dir}/data.csv:9",
       {"tau1 = ", "a held command", "constant over each controller period", "every 10 rows"}},
  };
}

std::vector<Case> catalogue() {
  const std::string none = "<none>";
  std::vector<Case> c = {
      // ---- study-file syntax (simulate) -----------------------------------------------------------
      {"missing_file", "simulate", none, "", {}, kStudy, {"cannot open study file"}},
      {"empty_file", "simulate", "", "", {}, kStudy, {"no keys"}},
      {"only_comments", "simulate", "# nothing\n; here\n", "", {}, kStudy, {"no keys"}},
      {"unknown_section", "simulate", "[plnt]\nm1 = 1\n", "", {}, kStudy + ":1", {"unknown section [plnt]", "must be one of"}},
      {"unknown_key", "simulate", "[plant]\nmass1 = 1\n", "", {}, kStudy + ":2", {"plant.mass1", "not a study key"}},
      {"duplicate_key", "simulate", "[plant]\nm1 = 0.1\nm1 = 0.2\n", "", {}, kStudy + ":3", {"duplicate key plant.m1", "once"}},
      {"key_outside_section", "simulate", "m1 = 1\n", "", {}, kStudy + ":1", {"m1", "inside a [section]"}},
      {"line_without_equals", "simulate", "[plant]\nm1\n", "", {}, kStudy + ":2", {"m1", "expected key = value"}},
      {"unclosed_section", "simulate", "[plant\nm1 = 1\n", "", {}, kStudy + ":1", {"[plant", "must be [name]"}},
      {"section_of_another_command", "simulate", "[uncertainty]\nm1 = normal 5%\n", "", {}, kStudy + ":1",
       {"unknown section [uncertainty]"}},
      // ---- types, NaN / inf ---------------------------------------------------------------------------
      {"text_in_number", "simulate", "[plant]\nm1 = 0.008kg\n", "", {}, kStudy + ":2", {"plant.m1 = 0.008kg", "must be a number"}},
      {"number_is_word", "simulate", "[sim]\nt_end = long\n", "", {}, kStudy + ":2", {"sim.t_end = long", "must be a number"}},
      {"fraction_for_integer", "simulate", "[sim]\nmax_steps = 1.5\n", "", {}, kStudy + ":2", {"sim.max_steps", "an integer"}},
      {"nan_mass", "simulate", "[plant]\nm2 = nan\n", "", {}, kStudy + ":2", {"plant.m2 = nan", "finite"}},
      {"inf_length", "simulate", "[plant]\nl1 = inf\n", "", {}, kStudy + ":2", {"plant.l1 = inf", "finite"}},
      {"nan_angle", "simulate", "[trajectory]\nq1_goal_deg = nan\n", "", {}, kStudy + ":2", {"trajectory.q1_goal_deg", "finite"}},
      {"inf_gain", "simulate", "[controller]\nomega0_1 = inf\n", "", {}, kStudy + ":2", {"controller.omega0_1", "finite"}},
      {"bad_bool", "simulate", "[output]\nplots = maybe\n", "", {}, kStudy + ":2", {"output.plots = maybe", "true, false"}},
      {"bad_choice", "simulate", "[controller]\nlaw = pid\n", "", {}, kStudy + ":2", {"controller.law = pid", "must be one of"}},
      {"bad_name", "simulate", "[study]\nname = a/b\n", "", {}, kStudy + ":2", {"study.name = a/b", "may contain only"}},
      // ---- physical rules -----------------------------------------------------------------------------
      {"negative_mass", "simulate", "[plant]\nm1 = -1\n", "", {}, kStudy + ":2", {"plant.m1 = -1", "> 0"}},
      {"zero_length", "simulate", "[plant]\nl2 = 0\n", "", {}, kStudy + ":2", {"plant.l2 = 0", "> 0"}},
      {"zero_model_mass", "simulate", "[controller_model]\nm2 = 0\n", "", {}, kStudy + ":2", {"controller_model.m2 = 0", "> 0"}},
      {"negative_gravity", "simulate", "[plant]\ng = -9.81\n", "", {}, kStudy + ":2", {"plant.g = -9.81", ">= 0"}},
      {"negative_payload", "simulate", "[plant]\npayload_mass = -0.1\n", "", {}, kStudy + ":2", {"plant.payload_mass", ">= 0"}},
      {"negative_friction", "simulate", "[plant]\nviscous1 = -1e-3\n", "", {}, kStudy + ":2", {"plant.viscous1", ">= 0"}},
      {"zero_coulomb_velocity", "simulate", "[plant]\ncoulomb_velocity = 0\n", "", {}, kStudy + ":2",
       {"plant.coulomb_velocity = 0", "> 0"}},
      {"negative_noise", "simulate", "[controller]\nnoise_std_deg = -1\n", "", {}, kStudy + ":2", {"controller.noise_std_deg", ">= 0"}},
      {"zero_torque_limit", "simulate", "[controller]\ntau_max1 = 0\n", "", {}, kStudy + ":2", {"controller.tau_max1 = 0", "> 0"}},
      {"delay_without_sampling", "simulate", "[controller]\ndelay_samples = 1\n", "", {}, kStudy + ":2",
       {"controller.delay_samples", "sample_period > 0"}},
      {"delay_two", "simulate", "[controller]\nsample_period = 0.001\ndelay_samples = 2\n", "", {}, kStudy + ":3",
       {"controller.delay_samples = 2", "[0, 1]"}},
      // ---- trajectory: Ta > Tf/2, impossible limits, sizes ------------------------------------------
      {"ta_above_half_tf", "simulate", "[trajectory]\ntf = 4\nta = 2.5\n", "", {}, kStudy + ":3", {"trajectory.ta = 2.5", "tf / 2"}},
      {"ta_above_half_tf_cli", "simulate", kSim, "--trajectory.ta 3.5", {}, "command line (--trajectory.ta)",
       {"trajectory.ta = 3.5", "tf / 2"}},
      {"zero_tf", "simulate", "[trajectory]\ntf = 0\n", "", {}, kStudy + ":2", {"trajectory.tf = 0", "> 0"}},
      {"limits_not_given", "simulate", "[trajectory]\nmode = limits\n", "", {}, kStudy, {"v1_max_deg_s", "must be given"}},
      {"zero_velocity_limit", "simulate",
       "[trajectory]\nmode = limits\nv1_max_deg_s = 0\nv2_max_deg_s = 10\na1_max_deg_s2 = 10\na2_max_deg_s2 = 10\n", "", {},
       kStudy + ":3", {"trajectory.v1_max_deg_s = 0", "> 0"}},
      {"limit_in_times_mode", "simulate", "[trajectory]\nv1_max_deg_s = 10\n", "", {}, kStudy + ":2",
       {"trajectory.v1_max_deg_s", "applies only with trajectory.mode = limits"}},
      {"tf_in_limits_mode", "simulate",
       "[trajectory]\nmode = limits\nv1_max_deg_s = 10\nv2_max_deg_s = 10\na1_max_deg_s2 = 10\na2_max_deg_s2 = 10\ntf = 5\n", "",
       {}, kStudy + ":7", {"trajectory.tf", "applies only with trajectory.mode = times"}},
      {"harmonic_beyond_count", "simulate", "[trajectory]\nmode = fourier\nharmonics = 2\na1_3 = 0.1\n", "", {}, kStudy + ":4",
       {"trajectory.a1_3", "exceeds trajectory.harmonics = 2"}},
      {"zero_harmonics", "simulate", "[trajectory]\nmode = fourier\nharmonics = 0\n", "", {}, kStudy + ":3",
       {"trajectory.harmonics = 0", "an integer in"}},
      {"fourier_key_in_times_mode", "simulate", "[trajectory]\na1_1 = 0.1\n", "", {}, kStudy + ":2",
       {"trajectory.a1_1", "applies only with trajectory.mode = fourier"}},
      {"kp_in_damping_form", "simulate", "[controller]\nkp1 = 10\n", "", {}, kStudy + ":2",
       {"controller.kp1", "applies only with controller.gains = direct"}},
      // ---- [sim] ----------------------------------------------------------------------------------------
      {"rtol_too_small", "simulate", "[sim]\nrtol = 1e-20\n", "", {}, kStudy + ":2", {"sim.rtol = 1e-20", "must be in"}},
      {"negative_t_end", "simulate", "[sim]\nt_end = -8\n", "", {}, kStudy + ":2", {"sim.t_end = -8", "> 0"}},
      {"zero_max_steps", "simulate", "[sim]\nmax_steps = 0\n", "", {}, kStudy + ":2", {"sim.max_steps = 0", "an integer in"}},
      {"bad_integrator", "simulate", "[sim]\nintegrator = euler\n", "", {}, kStudy + ":2", {"sim.integrator = euler", "must be one of"}},
      // ---- command line ---------------------------------------------------------------------------------
      {"cli_negative_mass", "simulate", kSim, "--plant.m1 -1", {}, "command line (--plant.m1)", {"plant.m1 = -1", "> 0"}},
      {"cli_unknown_option", "simulate", kSim, "--plant.m5 3", {}, "command line", {"--plant.m5"}},
      {"cli_text_for_number", "simulate", kSim, "--sim.t_end abc", {}, "command line", {"sim.t_end", "abc"}},
      {"cli_missing_study", "simulate", none, "--sim.t_end 1", {}, "command line", {"missing STUDY.ini"}},
      // ---- include --------------------------------------------------------------------------------------
      {"include_missing", "simulate", "[study]\ninclude = nope.ini\n", "", {}, "{dir}/nope.ini", {"cannot open study file"}},
      {"include_cycle", "simulate", "[study]\ninclude = b.ini\n", "", {{"b.ini", "[study]\ninclude = study.ini\n"}},
       "{dir}/b.ini:2", {"study.include", "may not include another"}},
      {"include_self", "simulate", "[study]\ninclude = study.ini\n[sim]\nt_end = 1\n", "", {}, kStudy + ":2",
       {"study.include", "may not include another"}},
      {"included_bad_value", "simulate", "[study]\ninclude = b.ini\n", "", {{"b.ini", "[plant]\n\nm2 = -3\n"}}, "{dir}/b.ini:3",
       {"plant.m2 = -3", "> 0"}},
      // ---- output directory -----------------------------------------------------------------------------
      {"out_under_a_file", "simulate", kSim, "--out {dir}/blocker/out", {{"blocker", "a file"}}, "{dir}/blocker/out",
       {"output dir", "cannot create"}},
      {"out_is_a_file", "simulate", kSim, "--out {dir}/blocker", {{"blocker", "a file"}}, "{dir}/blocker",
       {"output dir", "not a directory"}},
      {"output_dir_key_under_a_file", "simulate", kSim + "[output]\n", "--output.dir {dir}/blocker/x", {{"blocker", "a file"}},
       "{dir}/blocker/x", {"output dir"}},
      // ---- verify ---------------------------------------------------------------------------------------
      {"verify_missing_file", "verify", none, "", {}, kStudy, {"cannot open study file"}},
      {"verify_negative_mass", "verify", "[plant]\nm2 = -0.005\n", "", {}, kStudy + ":2", {"plant.m2 = -0.005", "> 0"}},
      {"verify_zero_states", "verify", kSim, "--states 0", {}, "--states", {"--states = 0", ">= 1"}},
      {"verify_text_seed", "verify", kSim, "--seed abc", {}, "command line", {"--seed", "abc"}},
      {"verify_ta_above_half_tf", "verify", "[trajectory]\ntf = 2\nta = 1.5\n", "", {}, kStudy + ":3", {"trajectory.ta = 1.5", "tf / 2"}},
      // ---- identify: the measured CSV -------------------------------------------------------------------
      {"csv_missing", "identify", kIdent, "--data {dir}/nope.csv", {}, "{dir}/nope.csv", {"cannot open"}},
      {"csv_empty", "identify", kIdent, "--data {dir}/data.csv", {{"data.csv", ""}}, "{dir}/data.csv", {"empty file"}},
      {"csv_missing_column", "identify", kIdent, "--data {dir}/data.csv", {{"data.csv", csv_rows(50, "t,q1,q2,tau1")}},
       "{dir}/data.csv:1", {"missing required column tau2"}},
      {"csv_unknown_column", "identify", kIdent, "--data {dir}/data.csv", {{"data.csv", csv_rows(50, "t,q1,q2,tau1,torque2")}},
       "{dir}/data.csv:1", {"missing required column tau2", "ignored: torque2"}},
      {"csv_duplicate_column", "identify", kIdent, "--data {dir}/data.csv",
       {{"data.csv", "t,q1,q2,tau1,tau2,q1\n0,1,1,1,1,1\n"}}, "{dir}/data.csv:1", {"duplicate column q1"}},
      {"csv_half_pair", "identify", kIdent, "--data {dir}/data.csv", {{"data.csv", "t,q1,q2,tau1,tau2,dq1\n0,1,1,1,1,1\n"}},
       "{dir}/data.csv:1", {"dq1 without dq2", "both present"}},
      {"csv_time_not_monotonic", "identify", kIdent, "--data {dir}/data.csv",
       {{"data.csv", "t,q1,q2,tau1,tau2\n0,1,1,1,1\n0.2,1,1,1,1\n0.1,1,1,1,1\n"}}, "{dir}/data.csv:4",
       {"t = 0.1", "strictly increasing"}},
      {"csv_repeated_time", "identify", kIdent, "--data {dir}/data.csv",
       {{"data.csv", "t,q1,q2,tau1,tau2\n0,1,1,1,1\n0,1,1,1,1\n"}}, "{dir}/data.csv:3", {"strictly increasing"}},
      {"csv_too_few_rows", "identify", kIdent, "--data {dir}/data.csv", {{"data.csv", csv_rows(3)}}, "{dir}/data.csv",
       {"needs at least", "found 3"}},
      {"csv_text_in_number", "identify", kIdent, "--data {dir}/data.csv",
       {{"data.csv", "t,q1,q2,tau1,tau2\n0,1,2,3,4\n0.1,1,abc,3,4\n"}}, "{dir}/data.csv:3", {"q2 = \"abc\"", "must be a number"}},
      {"csv_nan", "identify", kIdent, "--data {dir}/data.csv", {{"data.csv", "t,q1,q2,tau1,tau2\n0,1,2,nan,4\n"}},
       "{dir}/data.csv:2", {"tau1 = \"nan\"", "finite"}},
      {"csv_short_row", "identify", kIdent, "--data {dir}/data.csv", {{"data.csv", "t,q1,q2,tau1,tau2\n0,1,2,3\n"}},
       "{dir}/data.csv:2", {"row has 4 fields", "expected 5"}},
      {"csv_blank_line_inside", "identify", kIdent, "--data {dir}/data.csv",
       {{"data.csv", "t,q1,q2,tau1,tau2\n0,1,2,3,4\n\n0.1,1,2,3,4\n"}}, "{dir}/data.csv:3", {"empty line inside the data"}},
      {"csv_from_key_missing", "identify", kIdent + "[identification]\n", "--identification.data {dir}/none.csv", {},
       "{dir}/none.csv", {"cannot open"}},
      {"csv_with_repetitions", "identify", kIdent, "--data {dir}/data.csv --identification.repetitions 5",
       {{"data.csv", csv_rows(50)}}, "identification.repetitions", {"identification.repetitions = 5", "simulated experiment"}},
      // ---- identify: keys -------------------------------------------------------------------------------
      {"identify_bad_loss", "identify", kIdent + "[identification]\n", "--identification.loss l1", {},
       "command line (--identification.loss)", {"identification.loss = l1", "must be one of"}},
      {"identify_negative_sample_rate", "identify", "[experiment]\nsample_rate = -5\n", "", {}, kStudy + ":2",
       {"experiment.sample_rate = -5", "> 0"}},
      {"identify_filter_order_one", "identify", "[identification]\nfilter_order = 1\n", "", {}, kStudy + ":2",
       {"identification.filter_order = 1", "[2, 10]"}},
      {"identify_unknown_filter", "identify", kIdent + "[identification]\n", "--identification.filter butterworth", {},
       "command line (--identification.filter)", {"identification.filter = butterworth", "must be one of"}},
      {"identify_parallel_cutoff_above_rate", "identify", "[identification]\nfilter = parallel\nfilter_cutoff_hz = 100\n",
       "", {}, kStudy, {"identification.filter_cutoff_hz = 100", "experiment.sample_rate / 20 = 50"}},
      {"identify_parallel_auto_cutoff_needs_fourier", "identify",
       "[identification]\nfilter = parallel\nfilter_cutoff_hz = 0\n", "", {}, kStudy,
       {"identification.filter_cutoff_hz = 0", "needs trajectory.mode = fourier"}},
      {"identify_cross_check_needs_parallel", "identify", "[identification]\ncross_check = true\n", "", {}, kStudy + ":2",
       {"identification.cross_check = true", "needs identification.filter = parallel"}},
      {"identify_outlier_fraction", "identify", "[experiment]\noutlier_fraction = 0.7\n", "", {}, kStudy + ":2",
       {"experiment.outlier_fraction = 0.7"}},
      {"identify_design_needs_fourier", "identify", "[identification]\ndesign = true\n", "", {}, kStudy + ":2",
       {"identification.design", "needs trajectory.mode = fourier"}},
      {"identify_design_with_coefficient", "identify", kIdentDesign + "[trajectory]\n", "--trajectory.a1_1 0.1", {},
       "command line (--trajectory.a1_1)", {"trajectory.a1_1", "not allowed with identification.design"}},
      {"identify_impossible_position_limits", "identify", kIdentDesign + "[identification]\n",
       "--identification.q1_min_deg 50 --identification.q1_max_deg 40", {}, "command line (--identification.q1_max_deg)",
       {"identification.q1_max_deg = 40", "must be > identification.q1_min_deg = 50"}},
      {"identify_impossible_position_limit_in_file", "identify", kIdent + "[identification]\nq2_min_deg = 10\n", "", {},
       kStudy + ":14", {"identification.q2_min_deg = 10", "must be < identification.q2_max_deg = 0"}},
      {"identify_zero_velocity_limit", "identify", kIdentDesign + "[identification]\n", "--identification.dq1_max 0", {},
       "command line (--identification.dq1_max)", {"identification.dq1_max = 0", "> 0"}},
      {"identify_robustness_section", "identify", "[robustness]\nsamples = 3\n", "", {}, kStudy + ":1",
       {"unknown section [robustness]"}},
      {"identify_out_under_a_file", "identify", kIdent, "--data {dir}/data.csv --out {dir}/blocker/out",
       {{"data.csv", csv_rows(50)}, {"blocker", "a file"}}, "{dir}/blocker/out", {"output dir"}},
      // ---- robustness: distributions ----------------------------------------------------------------------
      {"unknown_distribution", "robustness", "[uncertainty]\nm1 = gaussian 5%\n", "", {}, kStudy + ":2",
       {"uncertainty.m1", "gaussian 5%"}},
      {"distribution_without_numbers", "robustness", "[uncertainty]\nm1 = normal\n", "", {}, kStudy + ":2",
       {"uncertainty.m1", "normal"}},
      {"distribution_three_numbers", "robustness", "[uncertainty]\nm1 = uniform 0.007 0.008 0.009\n", "", {}, kStudy + ":2",
       {"uncertainty.m1", "uniform 0.007 0.008 0.009"}},
      {"uniform_reversed", "robustness", "[uncertainty]\nl1 = uniform 0.07 0.05\n", "", {}, kStudy + ":2",
       {"uncertainty.l1", "must be < b"}},
      {"normal_negative_std", "robustness", "[uncertainty]\nm2 = normal 0.005 -0.001\n", "", {}, kStudy + ":2",
       {"uncertainty.m2", ">= 0"}},
      {"normal_nan_mean", "robustness", "[uncertainty]\nm2 = normal nan 0.001\n", "", {}, kStudy + ":2", {"uncertainty.m2", "nan"}},
      {"lognormal_negative_median", "robustness", "[uncertainty]\nl2 = lognormal -0.04 0.1\n", "", {}, kStudy + ":2",
       {"uncertainty.l2", "median must be > 0"}},
      {"truncation_reversed", "robustness", "[uncertainty]\nl2 = normal 5% truncate 0.05 0.03\n", "", {}, kStudy + ":2",
       {"uncertainty.l2", "must be < upper"}},
      {"truncation_one_bound", "robustness", "[uncertainty]\nl2 = normal 5% truncate 0.03\n", "", {}, kStudy + ":2",
       {"uncertainty.l2", "truncate"}},
      {"unknown_uncertain_parameter", "robustness", "[uncertainty]\nmass = uniform 5%\n", "", {}, kStudy + ":2",
       {"uncertainty.mass", "not a study key"}},
      {"no_physical_draw", "robustness", "[uncertainty]\nm1 = uniform -0.002 -0.001\n", "", {}, kStudy + ":2",
       {"uncertainty.m1", "no draw is physical", "m1 must be > 0"}},
      {"fixed_non_physical_value", "robustness", "[uncertainty]\nnoise_std_deg = fixed -0.1\n", "", {}, kStudy + ":2",
       {"uncertainty.noise_std_deg", "no draw is physical"}},
      {"bad_non_physical_policy", "robustness", kRobust + "[uncertainty]\n", "--uncertainty.non_physical ignore", {},
       "command line (--uncertainty.non_physical)", {"uncertainty.non_physical = ignore", "must be one of"}},
      // ---- robustness: keys -------------------------------------------------------------------------------
      {"zero_samples", "robustness", "[robustness]\nsamples = 0\n", "", {}, kStudy + ":2", {"robustness.samples = 0", "an integer in"}},
      {"bad_design", "robustness", "[robustness]\ndesign = halton\n", "", {}, kStudy + ":2",
       {"robustness.design = halton", "must be one of"}},
      {"zero_error_limit", "robustness", "[robustness]\nfinal_error_limit2 = 0\n", "", {}, kStudy + ":2",
       {"robustness.final_error_limit2 = 0", "> 0"}},
      {"too_many_threads", "robustness", "[robustness]\nthreads = 5000\n", "", {}, kStudy + ":2",
       {"robustness.threads = 5000", "an integer in"}},
      {"replay_out_of_range", "robustness", kRobust, "--replay 20", {}, "command line", {"--replay = 20", "[0, 19]"}},
      {"replay_text", "robustness", kRobust, "--replay first", {}, "command line", {"--replay", "first"}},
      {"robustness_out_under_a_file", "robustness", kRobust, "--out {dir}/blocker/out", {{"blocker", "a file"}},
       "{dir}/blocker/out", {"output dir"}},
      // ---- robustness: estimates.json of [uncertainty] from_identification ------------------------------
      {"estimates_missing", "robustness", kFromId, "", {}, "{dir}/est.json", {"cannot open identification estimates"}},
      {"estimates_not_json", "robustness", kFromId, "", {{"est.json", "{ names: oops"}}, "{dir}/est.json", {"not valid JSON"}},
      {"covariance_not_positive_definite", "robustness", kFromId, "",
       {{"est.json", estimates("[[1e-8, 2e-8], [2e-8, 1e-8]]")}}, "{dir}/est.json: covariance:", {"positive definite"}},
      {"covariance_asymmetric", "robustness", kFromId, "", {{"est.json", estimates("[[1e-8, 5e-9], [0, 1e-8]]")}},
       "{dir}/est.json: covariance:", {"symmetric"}},
      {"covariance_negative_variance", "robustness", kFromId, "", {{"est.json", estimates("[[-1e-8, 0], [0, 1e-8]]")}},
       "{dir}/est.json: covariance:", {"positive definite"}},
      {"covariance_nan", "robustness", kFromId, "", {{"est.json", estimates(R"([[1e-8, 0], [0, "NaN"]])")}}, "{dir}/est.json",
       {"covariance[1][1]", "must be a number"}},
      {"covariance_overflow", "robustness", kFromId, "", {{"est.json", estimates("[[1e-8, 0], [0, 1e999]]")}}, "{dir}/est.json",
       {"covariance"}},
      {"covariance_wrong_size", "robustness", kFromId, "", {{"est.json", estimates("[[1e-8, 0], [0, 1e-8], [0, 0]]")}},
       "{dir}/est.json", {"covariance", "2 x 2"}},
      {"covariance_short_row", "robustness", kFromId, "", {{"est.json", estimates("[[1e-8, 0], [1e-8]]")}}, "{dir}/est.json",
       {"covariance[1]", "2 entries"}},
      {"estimates_unknown_name", "robustness", kFromId, "", {{"est.json", estimates("[[1e-8, 0], [0, 1e-8]]", R"(["m1", "mass"])")}},
       "{dir}/est.json", {"names[1] = \"mass\"", "not a plant parameter"}},
      // A name an [uncertainty] key accepts but the plant does not have: an error, not an abort.
      {"estimates_digital_controller_name", "robustness", kFromId, "",
       {{"est.json", R"({"names": ["m1", "sample_period"], "parameters": {"m1": {"value": 0.008, "std": 1e-4}, )"
                     R"("sample_period": {"value": 0.001, "std": 1e-5}}, "covariance": [[1e-8, 0], [0, 1e-12]]})"}},
       "{dir}/est.json", {"names[1] = \"sample_period\"", "must be one of m1, l1, m2, l2, g, payload_mass"}},
      {"estimates_no_value", "robustness", kFromId, "", {{"est.json", estimates("[[1e-8, 0], [0, 1e-8]]", R"(["m1", "l1"])")}},
       "{dir}/est.json", {"l1"}},
      {"estimates_and_own_distribution", "robustness", kFromId + "[uncertainty]\n", "--uncertainty.m2 'normal 5%'",
       {{"est.json", estimates("[[1e-8, 0], [0, 1e-8]]")}}, "uncertainty.m2", {"m2", "already varies"}},
      {"estimates_with_sensitivity", "robustness", kFromId + "[robustness]\n", "--robustness.sensitivity true",
       {{"est.json", estimates("[[1e-8, 0], [0, 1e-8]]")}}, "robustness.sensitivity", {"robustness.sensitivity", "independent"}},
      // ---- tune -----------------------------------------------------------------------------------------
      {"bounds_one_number", "tune", "[tuning]\nomega0_1 = 5\n", "", {}, "tuning.omega0_1", {"tuning.omega0_1 = 5", "LOWER UPPER"}},
      {"bounds_three_numbers", "tune", "[tuning]\nomega0_1 = 5 10 15\n", "", {}, "tuning.omega0_1", {"LOWER UPPER"}},
      {"bounds_text", "tune", "[tuning]\nzeta1 = low high\n", "", {}, "tuning.zeta1", {"LOWER UPPER"}},
      {"bounds_reversed", "tune", "[tuning]\nomega0_2 = 15 5\n", "", {}, "tuning.omega0_2 = 15 5", {"0 < LOWER < UPPER"}},
      {"bounds_equal", "tune", "[tuning]\nzeta2 = 0.8 0.8\n", "", {}, "tuning.zeta2 = 0.8 0.8", {"0 < LOWER < UPPER"}},
      {"bounds_nan", "tune", "[tuning]\nzeta2 = nan 1\n", "", {}, "tuning.zeta2", {"LOWER UPPER"}},
      {"bounds_not_positive", "tune", "[tuning]\nzeta1 = 0 1\n", "", {}, "tuning.zeta1 = 0 1", {"0 < LOWER < UPPER"}},
      {"ta_bound_above_half_tf", "tune", "[tuning]\nta = 1 4\n", "", {}, "tuning.ta = 1 4", {"UPPER must be <= tf / 2 = 3 s"}},
      {"ta_bound_above_half_short_tf", "tune", kTune + "[trajectory]\ntf = 2\nta = 0.5\n[tuning]\nta = 0.2 1.5\n", "", {},
       "tuning.ta = 0.2 1.5", {"UPPER must be <= tf / 2 = 1 s"}},
      {"no_variable", "tune", kSim, "", {}, "[tuning]", {"no decision variable", "tuning.omega0_1"}},
      {"tune_fourier_move", "tune", "[trajectory]\nmode = fourier\n[tuning]\nzeta1 = 0.5 1\n", "", {}, "trajectory.mode",
       {"trajectory.mode = fourier", "trapezoidal"}},
      {"bad_objective", "tune", "[tuning]\nobjective = fastest\n", "", {}, kStudy + ":2", {"tuning.objective = fastest", "must be one of"}},
      {"zero_tuning_torque_limit", "tune", "[tuning]\ntau_max1 = 0\n", "", {}, kStudy + ":2", {"tuning.tau_max1 = 0", "> 0"}},
      {"quantile_above_one", "tune", kTune + "[tuning]\n", "--tuning.robust true --tuning.quantile 1.5 --uncertainty.m1 'normal 5%'",
       {}, "tuning.quantile", {"tuning.quantile = 1.5", "(0, 1)"}},
      {"robust_without_uncertainty", "tune", kTune + "[tuning]\n", "--tuning.robust true", {}, "tuning.robust",
       {"tuning.robust = true", "[uncertainty]"}},
      {"too_few_ensemble_samples", "tune", "[tuning]\nensemble_samples = 2\n", "", {}, kStudy + ":2",
       {"tuning.ensemble_samples = 2", "an integer in"}},
      {"tune_bad_distribution", "tune", kTune + "[uncertainty]\nm2 = uniform 10\n", "", {}, "uncertainty.m2", {"uncertainty.m2"}},
      {"tune_no_physical_draw", "tune", kTune + "[uncertainty]\nl1 = normal -0.06 0.001\n", "", {}, "uncertainty.l1",
       {"no draw is physical"}},
      {"tune_out_under_a_file", "tune", kTune, "--out {dir}/blocker/out", {{"blocker", "a file"}}, "{dir}/blocker/out",
       {"output dir"}},
      // flgrip study: bad input anywhere, also in keys only a later stage reads, stops it before the first stage.
      {"study_missing_file", "study", none, "", {}, kStudy, {"cannot open study file"}},
      {"study_fourier_move", "study", kPipeline + "[trajectory]\nmode = fourier\n", "", {}, "trajectory.mode",
       {"trajectory.mode = fourier", "must be times or limits"}},
      {"study_design_key", "study", kPipeline + "[identification]\ndesign = true\n", "", {}, "identification.design",
       {"always designed"}},
      {"study_from_identification", "study", kPipeline + "[uncertainty]\nfrom_identification = e.json\n", "", {},
       "uncertainty.from_identification", {"not a key of a study"}},
      {"study_zero_harmonics", "study", "[excitation]\nharmonics = 0\n" + kPipeline, "", {}, kStudy + ":2",
       {"excitation.harmonics = 0", "an integer in"}},
      {"study_negative_excitation_period", "study", kPipeline, "--excitation.sample_period -0.5", {},
       "excitation.sample_period", {"excitation.sample_period = -0.5", ">= 0"}},
      {"study_zero_excitation_frequency", "study", "[excitation]\nbase_frequency = 0\n" + kPipeline, "", {}, kStudy + ":2",
       {"excitation.base_frequency = 0", "> 0"}},
      {"study_unknown_section", "study", "[excitations]\nharmonics = 3\n" + kPipeline, "", {}, kStudy + ":1",
       {"unknown section [excitations]"}},
      {"study_negative_mass", "study", "[plant]\nm1 = -1\n" + kPipeline, "", {}, kStudy + ":2", {"plant.m1 = -1", "> 0"}},
      {"study_bounds_reversed", "study", "[trajectory]\ntf = 6\n[tuning]\nomega0_1 = 20 5\n", "", {},
       "tuning.omega0_1 = 20 5", {"0 < LOWER < UPPER"}},
      {"study_ta_bound", "study", "[tuning]\nta = 1 4\n", "", {}, "tuning.ta = 1 4", {"UPPER must be <= tf / 2"}},
      {"study_no_variable", "study", "[plant]\nm1 = 0.008\n", "", {}, "[tuning]", {"no decision variable"}},
      {"study_bad_objective", "study", kPipeline + "[tuning]\nobjective = fastest\n", "", {}, "tuning.objective",
       {"tuning.objective = fastest", "must be one of"}},
      {"study_bad_distribution", "study", kPipeline + "[uncertainty]\npayload_mass = uniform 1\n", "", {},
       "uncertainty.payload_mass", {"uncertainty.payload_mass"}},
      {"study_out_under_a_file", "study", kPipeline, "--out {dir}/blocker/out", {{"blocker", "a file"}},
       "{dir}/blocker/out", {"output dir"}},
      // ---- output folders: only a folder flgrip made is replaced (issue 10) ------------------------
      {"out_users_folder", "simulate", kSim, "", {{"out/notes.txt", "my notes\n"}}, "output dir {dir}/out",
       {"holds no .flgrip-result marker", "another --out"}},
      {"out_is_the_study_folder", "simulate", kSim, "--out {dir}", {}, "output dir {dir}:", {"holds no .flgrip-result marker"}},
      {"output_dir_key_users_folder", "simulate", kSim + "[output]\ndir = mine\n", "--output.plots false",
       {{"mine/data.csv", "1,2\n"}}, "output dir mine", {"holds no .flgrip-result marker"}},
      {"output_dir_override_users_folder", "robustness", kRobust, "--output.dir {dir}/mine", {{"mine/a", "x"}},
       "output dir {dir}/mine", {"holds no .flgrip-result marker"}},
      {"out_another_studys_result", "simulate", kSim, "",
       {{"out/.flgrip-result", R"({"command": "simulate", "study": "other", "configuration_hash": "0", "study_file_hash": "0"})"},
        {"out/trajectory.csv", "t\n"}},
       "output dir {dir}/out", {"holds the result of study \"other\"", "another study file", "another --out"}},
      {"out_unreadable_marker", "tune", kTune, "", {{"out/.flgrip-result", "<dir>"}, {"out/x", "y"}}, "output dir {dir}/out",
       {"unreadable .flgrip-result marker"}},
      {"out_symlink", "simulate", kSim, "--out {dir}/link", {{"real", "<dir>"}, {"link", "<symlink:real>"}},
       "output dir {dir}/link", {"is a symbolic link"}},
      {"out_dangling_symlink", "identify", kIdent, "--data {dir}/data.csv --out {dir}/link",
       {{"data.csv", csv_rows(50)}, {"link", "<symlink:nowhere>"}}, "output dir {dir}/link", {"is a symbolic link"}},
      {"out_empty", "simulate", kSim, "--out ''", {}, "output dir ''", {"must name a folder"}},
      {"out_dot", "robustness", kRobust, "--out .", {}, "output dir .", {"ends in '.'"}},
      {"out_dotdot", "study", kPipeline, "--out ..", {}, "output dir ..", {"ends in '..'"}},
      {"out_ends_in_dotdot", "tune", kTune, "--out {dir}/sub/..", {}, "output dir {dir}/sub/..", {"ends in '..'"}},
      {"out_ends_in_dot_slash", "simulate", kSim, "--out {dir}/sub/./", {}, "output dir {dir}/sub/./", {"ends in '.'"}},
      {"name_dotdot", "simulate", kSim + "[study]\nname = ..\n", "", {}, kStudy + ":6", {"study.name = ..", "not empty, '.' or '..'"}},
      {"name_dot", "robustness", kRobust + "[study]\nname = .\n", "", {}, kStudy + ":10", {"study.name = .", "'.'"}},
      {"name_empty", "simulate", "[study]\nname =\n" + kSim, "", {}, kStudy + ":2", {"study.name = ''", "not empty"}},
      {"name_control_character", "simulate", "[study]\nname = a\x01" "b\n" + kSim, "", {}, kStudy + ":2",
       {"study.name", "may contain only"}},
      // ---- odd files: refused before they are read --------------------------------------------------
      {"study_is_a_fifo", "simulate", "<fifo>", "", {}, kStudy, {"study file is a FIFO", "regular files"}},
      {"study_is_a_directory", "robustness", "<dir>", "", {}, kStudy, {"study file is a directory"}},
      {"include_dev_zero", "simulate", "[study]\ninclude = /dev/zero\n" + kSim, "", {}, "/dev/zero",
       {"character device", "regular files"}},
      {"include_fifo", "tune", "[study]\ninclude = part.ini\n" + kTune, "", {{"part.ini", "<fifo>"}}, "{dir}/part.ini",
       {"is a FIFO"}},
      {"study_too_big", "simulate", kSim + std::string(1100000, '#') + "\n", "", {}, kStudy, {"at most 1 MiB"}},
      {"include_too_big", "study", "[study]\ninclude = big.ini\n" + kPipeline,
       "", {{"big.ini", "[sim]\nt_end = 1\n" + std::string(2 << 20, ';')}}, "{dir}/big.ini", {"at most 1 MiB"}},
      {"csv_is_a_fifo", "identify", kIdent, "--data {dir}/data.csv", {{"data.csv", "<fifo>"}}, "{dir}/data.csv", {"is a FIFO"}},
      {"csv_is_a_directory", "identify", kIdent + "[identification]\n", "--identification.data {dir}/d", {{"d", "<dir>"}},
       "{dir}/d", {"is a directory"}},
      {"estimates_dev_zero", "robustness", "[uncertainty]\nfrom_identification = /dev/zero\n[robustness]\nsamples = 20\n",
       "", {}, "/dev/zero", {"identification estimates is a character device"}},
      {"estimates_fifo", "robustness", kFromId, "", {{"est.json", "<fifo>"}}, "{dir}/est.json", {"is a FIFO"}},
      // ---- bytes that are not UTF-8 -------------------------------------------------------------------
      {"study_latin1_byte", "simulate", kSim + "[study]\ndescription = caf\xe9 au lait\n", "", {}, kStudy + ":6",
       {"byte 0xE9 at offset", "not UTF-8"}},
      {"study_overlong_utf8", "robustness", "[study]\ndescription = \xc0\xaf\n" + kRobust, "", {}, kStudy + ":2",
       {"byte 0xC0", "not UTF-8"}},
      {"include_latin1_byte", "tune", "[study]\ninclude = part.ini\n" + kTune, "", {{"part.ini", "[study]\ndescription = \xff\n"}},
       "{dir}/part.ini:2", {"byte 0xFF", "not UTF-8"}},
      {"override_latin1_byte", "simulate", kSim, "--study.description \"$(printf 'caf\\351')\"", {}, "command line",
       {"--study.description", "byte 0xE9", "not UTF-8"}},
      {"out_latin1_byte", "robustness", kRobust, "--out \"{dir}/$(printf 'r\\351sultats')\"", {}, "command line",
       {"--out", "byte 0xE9"}},
      {"data_path_latin1_byte", "identify", kIdent, "--data \"{dir}/$(printf '\\351').csv\"", {}, "--data", {"byte 0xE9"}},
      // ---- campaign checkpoints -----------------------------------------------------------------------
      {"checkpoint_symlink", "robustness", kRobust, "", {{"victim", "precious\n"}, {".out.checkpoint", "<symlink:victim>"}},
       "{dir}/.out.checkpoint", {"checkpoint is a symbolic link"}},
      {"checkpoint_dangling_symlink", "robustness", kRobust, "", {{".out.checkpoint", "<symlink:created-through-the-link>"}},
       "{dir}/.out.checkpoint", {"checkpoint is a symbolic link"}},
      {"checkpoint_of_another_configuration", "robustness", kRobust, "",
       {{".out.checkpoint", std::string("FLGCKPT2") + std::string(24, '\x01')}}, "{dir}/.out.checkpoint",
       {"belongs to another configuration", "another --out"}},
      {"checkpoint_not_a_checkpoint", "robustness", kRobust, "", {{".out.checkpoint", "notes of mine, not a checkpoint\n"}},
       "{dir}/.out.checkpoint", {"not a campaign checkpoint"}},
      {"checkpoint_is_a_directory", "robustness", kRobust, "", {{".out.checkpoint", "<dir>"}}, "{dir}/.out.checkpoint",
       {"not a regular file"}},
      // ---- inf only for the limits whose help says "inf = none"; NaN never ------------------------
      {"tune_nan_torque_limit", "tune", "[tuning]\ntau_max1 = nan\n" + kTune, "", {}, kStudy + ":2",
       {"tuning.tau_max1 = nan", "inf for none"}},
      {"tune_negative_inf_torque_limit", "tune", "[tuning]\ntau_max2 = -inf\n" + kTune, "", {}, kStudy + ":2",
       {"tuning.tau_max2 = -inf", "> 0"}},
      {"tune_inf_integral_gain", "tune", "[controller]\nki1 = inf\n" + kTune, "", {}, kStudy + ":2",
       {"controller.ki1 = inf", "finite"}},
      {"tune_nan_velocity_limit", "tune", "[tuning]\ndq_max1 = nan\n" + kTune, "", {}, kStudy + ":2",
       {"tuning.dq_max1 = nan", "inf for none"}},
      {"robustness_inf_final_error_spec", "robustness", "[robustness]\nfinal_error_limit1 = inf\n" + kRobust, "", {},
       kStudy + ":2", {"robustness.final_error_limit1 = inf", "finite"}},
      {"identify_nan_excitation_torque_limit", "identify", "[identification]\ntau1_max = nan\n" + kIdentDesign, "", {},
       kStudy + ":2", {"identification.tau1_max = nan", "inf for none"}},
  };
  for (Case& m : measured_log_cases()) c.push_back(std::move(m));
  return c;
}

struct Outcome {
  int code = -1;
  std::string err;
};

// Runs `flgrip COMMAND ARGS` with `cwd` as working directory (so a default output directory, if a
// case wrongly wrote one, would land where the test looks); stdout and stderr go to `capture`.
Outcome run(const std::string& args, const fs::path& cwd, const fs::path& capture) {
  const std::string cmd = "cd '" + cwd.string() + "' && " + FLGRIP_EXE + std::string(" ") + args + " >'" +
                          (capture / "stdout").string() + "' 2>'" + (capture / "stderr").string() + "'";
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, read(capture / "stderr")};
}

std::set<std::string> listing(const fs::path& dir) {
  std::set<std::string> names;
  for (const fs::directory_entry& e : fs::recursive_directory_iterator(dir))
    names.insert(fs::relative(e.path(), dir).string());
  return names;
}

// Writes a case's file (creating its folders): "<fifo>", "<dir>" and "<symlink:TARGET>" make a
// FIFO, a folder or a symbolic link instead.
void make_file(const fs::path& p, const std::string& content) {
  fs::create_directories(p.parent_path());
  if (content == "<fifo>") ASSERT_EQ(::mkfifo(p.c_str(), 0644), 0);
  else if (content == "<dir>") fs::create_directories(p);
  else if (content.rfind("<symlink:", 0) == 0) fs::create_symlink(content.substr(9, content.size() - 10), p);
  else std::ofstream(p, std::ios::binary) << content;
}

class TempRoot {
 public:
  TempRoot() : path_(fs::temp_directory_path() / ("flgrip-bad-input-" + std::to_string(::getpid()))) {
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempRoot() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

}  // namespace

TEST(BadInputCatalogue, HasAtLeastSeventyCasesOverEverySubcommand) {
  const std::vector<Case> cases = catalogue();
  EXPECT_GE(cases.size(), 70u);
  std::set<std::string> names, commands;
  for (const Case& c : cases) {
    EXPECT_TRUE(names.insert(c.name).second) << "duplicate case name " << c.name;
    commands.insert(c.command);
  }
  EXPECT_EQ(commands, (std::set<std::string>{"simulate", "verify", "identify", "robustness", "tune", "study"}));
  std::map<std::string, int> per_command;
  for (const Case& c : cases) ++per_command[c.command];
  std::printf("  %zu cases:", cases.size());
  for (const auto& [command, n] : per_command) std::printf(" %s %d", command.c_str(), n);
  std::printf("\n");
}

TEST(BadInputCatalogue, EveryCaseExitsTwoWithOneLineNamingWhereAndTheRuleAndLeavesNothing) {
  const TempRoot root;
  int checked = 0;
  for (const Case& c : catalogue()) {
    SCOPED_TRACE(c.name);
    const fs::path dir = root.path() / c.name, capture = root.path() / (c.name + ".capture");
    fs::create_directories(dir);
    fs::create_directories(capture);
    if (c.study != "<none>") make_file(dir / "study.ini", c.study);
    for (const auto& [name, content] : c.files) make_file(dir / name, content);
    const std::set<std::string> before = listing(dir);

    std::string args = c.command + " ";
    if (c.name != "cli_missing_study") args += (dir / "study.ini").string() + " ";
    args += expand(c.args, dir);
    if (c.args.find("--out") == std::string::npos) args += " --out " + (dir / "out").string();
    const Outcome r = run(args, dir, capture);

    EXPECT_EQ(r.code, 2) << args << "\nstderr: " << r.err;
    if (r.err.empty()) {
      ADD_FAILURE() << "no message: " << args;
      continue;
    }
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << "not one line: " << r.err;
    EXPECT_EQ(r.err.back(), '\n') << r.err;
    EXPECT_EQ(r.err.rfind("flgrip ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(": error: "), std::string::npos) << r.err;
    const std::string where = expand(c.where, dir);
    EXPECT_NE(r.err.find(where), std::string::npos) << "must name " << where << ": " << r.err;
    for (const std::string& s : c.says) EXPECT_NE(r.err.find(s), std::string::npos) << "must say " << s << ": " << r.err;
    EXPECT_EQ(listing(dir), before) << "files were left behind";
    ++checked;
  }
  EXPECT_GE(checked, 70);
}
