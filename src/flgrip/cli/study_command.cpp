// `flgrip study`: identify -> tune (nominal and robust) -> robustness on one gripper, each stage run
// by its own subcommand on a stage study file derived from the pipeline's, into one output folder.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <optional>
#include <sstream>

#include "flgrip/cli/command_line.hpp"
#include "flgrip/cli/commands.hpp"
#include "flgrip/cli/stages.hpp"
#include "flgrip/cli/study_file.hpp"
#include "flgrip/cli/study_work.hpp"
#include "flgrip/core/error.hpp"
#include "flgrip/core/version.hpp"
#include "flgrip/report/checkpoint.hpp"
#include "flgrip/report/flags.hpp"
#include "flgrip/report/html.hpp"
#include "flgrip/report/identification_report.hpp"
#include "flgrip/report/output_dir.hpp"
#include "flgrip/report/robustness_report.hpp"
#include "flgrip/report/study_report.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/sim/simulate.hpp"

namespace flgrip::cli {
namespace {

namespace fs = std::filesystem;

// Writes the stage's study file and runs its subcommand into `work`/`name`, unless an earlier run of
// the same study finished it (marked done: its folder is kept); returns its exit code. A stage that
// ran to its end is marked done, an interrupted one (or one refused as bad input) is not.
int run_stage(const char* title, int (*command)(const std::vector<std::string>&), SimulationStudy stage,
              StudyWork& work, const fs::path& final_root, const std::string& name, const std::string& abort_after) {
  const fs::path& root = work.path();
  stage.file = (root / "stages" / (name + ".ini")).string();
  stage.name = name;
  stage.output_dir = final_root / name;  // what stages/NAME.ini repeats
  report::write_file_nofollow(stage.file, resolved_ini(stage));  // inside the study's own staging folder
  std::printf("\n== %s (flgrip %s %s)\n", title, command_name(stage.kind), (final_root / "stages" / (name + ".ini")).string().c_str());
  std::fflush(stdout);
  if (const std::optional<int> done = work.done(name)) {
    std::printf("  (finished by an earlier run of this study with exit %d: kept)\n", *done);
    return *done;
  }
  int code = kExitBadInput;
  try {
    code = command({stage.file, "--out", (root / name).string()});
  } catch (const InputError&) {
    work.discard();
    throw;
  }
  if (code == kExitBadInput) work.discard();
  if (code != kExitInterrupted && code != kExitBadInput) work.mark_done(name, code);
  if (name == abort_after) std::_Exit(137);  // the hidden fault option: killed between stages
  std::printf("  (staged: the folder becomes %s when the study completes)\n", (final_root / name).string().c_str());
  return code;
}

// Ctrl-C outside the robustness campaign (which stops after its running chunk by itself): say what
// is kept and exit; the work folder and the stages' checkpoints stay for the same command.
char g_interrupt_message[4096];
std::size_t g_interrupt_length = 0;
extern "C" void on_study_interrupt(int) {
  [[maybe_unused]] const ssize_t n = ::write(STDERR_FILENO, g_interrupt_message, g_interrupt_length);
  std::_Exit(kExitInterrupted);
}

// The study's identity for its work folder: the flgrip version, the resolved study and the bytes of
// measured data it names.
std::uint64_t study_key(const SimulationStudy& study) {
  std::string identity = std::string("flgrip ") + std::string(version()) + "\n" + resolved_ini(study);
  if (!study.identification.data.empty()) {
    std::ifstream in(study.identification.data, std::ios::binary);
    std::stringstream bytes;
    bytes << in.rdbuf();
    identity += "\n[data]\n" + bytes.str();
  }
  return report::hash_text(identity);
}

// The stage's model of the gripper: the identified parameters, for the plant and the controller.
void use_identified(SimulationStudy& s, const robust::CorrelatedParameters& identified) {
  for (std::size_t d = 0; d < identified.names.size(); ++d) {
    const double value = identified.mean[static_cast<Eigen::Index>(d)];
    robust::plant_parameter(s.scenario.plant, identified.names[d]) = value;
    robust::plant_parameter(s.scenario.controller.model, identified.names[d]) = value;
  }
}

// The move with direct gains and acceleration time, in the study's keys and its scenario alike.
void use_gains(SimulationStudy& s, const Vec2& kp, const Vec2& kd, double ta) {
  s.gains.form = "direct";
  s.gains.kp = kp;
  s.gains.kd = kd;
  s.scenario.controller.gains.kp = kp;
  s.scenario.controller.gains.kd = kd;
  const trajectory::TrapezoidTrajectory& tr = s.scenario.reference.trapezoid();
  const Vec2 q0(tr.joint(0).q_start(), tr.joint(1).q_start()), qf(tr.joint(0).q_goal(), tr.joint(1).q_goal());
  s.trajectory.mode = "times";
  s.trajectory.tf = tr.Tf();
  s.trajectory.ta = ta;
  s.scenario.reference = trajectory::TrapezoidTrajectory::from_times(q0, qf, tr.Tf(), ta);
}

}  // namespace

int study_command(const std::vector<std::string>& args) {
  const po::options_description keys = study_options(StudyKind::study);
  // Hidden, for fault tests: exit abruptly (as if killed) right after this stage is marked done.
  po::options_description hidden("");
  hidden.add_options()("abort-after-stage", po::value<std::string>(), "");
  const StudyCommandLine cl = parse_study_command_line(args, keys, hidden);
  if (cl.help) {
    print_study_help(
        "flgrip study STUDY.ini [--out DIR] [--section.key value ...]",
        "The whole loop on one gripper whose true parameters ([plant]) the controller does not know: (1) identify\n"
        "them from a designed [excitation] experiment (or [identification] data), (2) tune the gains and Ta\n"
        "nominally on the identified model and (3) robustly over the identified covariance (plus any\n"
        "[uncertainty]), with the chance constraint on torque verified on a fresh ensemble, then (4) run the\n"
        "[robustness] Monte-Carlo of the chosen gains with the identified covariance as the mismatch. Each stage is\n"
        "run by its own subcommand into a folder of the output (identify/, tune-nominal/, tune-robust/,\n"
        "robustness/; stages/*.ini repeat one alone); report.md/html and summary.json answer what was identified\n"
        "and how sure, which gains and why, and how well the gripper will track. Written atomically.\n"
        "Every stage's flags (failed checks) are carried to summary.json and the report's first screen, the stage\n"
        "named. Killed or interrupted (130), the same command resumes: finished stages are kept in .NAME.work next\n"
        "to the output. Exit codes: 0 ok, 2 bad input (nothing written), 3 flagged: a stage or the study failed a\n"
        "check (the result is written; an unusable identification stops the pipeline after its stage), 1 I/O\n"
        "failure, 130 interrupted.",
        keys, po::options_description(""));
    return kExitOk;
  }
  const auto start = std::chrono::steady_clock::now();
  SimulationStudy study = load_study(cl.study_file, cl.overrides, StudyKind::study);
  if (cl.out_dir) study.output_dir = *cl.out_dir;
  // Bad input must stop the run before the first stage: check what the later stages will check.
  (void)tuning_options(stage_study(study, StudyKind::tuning));
  if (!study.uncertainty_from_identification.empty())
    throw InputError(study.file + ": uncertainty.from_identification = " + study.uncertainty_from_identification +
                     ": not a key of a study (the identify stage provides the covariance)");
  // The robustness stage keeps its samples in memory (its dimension: at most every plant parameter).
  check_campaign_memory(study, kNumUncertain, 0);
  study.tuning.robust = false;
  const std::string abort_after = cl.overrides.count("abort-after-stage") ? cl.overrides["abort-after-stage"].as<std::string>() : "";
  report::OutputDir out(study.output_dir, output_owner(study));
  // The stages run in a work folder that survives a kill; the commit places its results in `out`.
  StudyWork work(out.final_dir(), study_key(study));
  const fs::path root = work.path(), final_root = out.final_dir();
  fs::create_directories(root / "stages");
  if (work.resumed())
    std::fprintf(stderr, "flgrip study: resuming in %s: the stages an earlier run finished are kept\n", root.string().c_str());
  const int kept = std::snprintf(g_interrupt_message, sizeof g_interrupt_message,
                                 "\nflgrip study: interrupted; the finished stages and the checkpoints are kept in %s: "
                                 "the same command resumes\n", root.string().c_str());
  g_interrupt_length = std::min(sizeof g_interrupt_message - 1, static_cast<std::size_t>(std::max(kept, 0)));
  std::signal(SIGINT, on_study_interrupt);
  struct RestoreSigint {
    ~RestoreSigint() { std::signal(SIGINT, SIG_DFL); }
  } restore_sigint;
  // Into place: the work folder's results join what the study wrote into `out`, then it goes (a
  // failed commit leaves it: the same command commits again).
  const auto commit = [&] {
    work.export_to(out.staging(), root.string(), final_root.string());
    out.commit();
    work.remove();
  };

  // 1. Identification of the true gripper from the designed experiment.
  int rc = run_stage("1/4 identification", identify_command, stage_study(study, StudyKind::identification), work,
                     final_root, "identify", abort_after);
  report::StudyRun run;
  run.study_name = study.name;
  run.study_file = study.file;
  run.root = root;
  // A flagged identification goes on while its estimate is usable (converged, identifiable): its
  // flags reach the study's first screen. Otherwise the pipeline stops here, with its flags.
  if (rc != kExitOk && !report::identification_usable(root / "identify" / "summary.json")) {
    std::fprintf(stderr, "flgrip study: the identification stage gave no usable estimate (exit %d); stopping\n", rc);
    run.own_flags.push_back({"study", "stopped_after_identification",
                             "The pipeline stopped after the identify stage: its estimate is unusable (see that stage's "
                             "flags), so no gains were tuned. Change the experiment ([excitation], [identification]) "
                             "until identify/ is not flagged identification_failed or not_identifiable."});
    run.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const report::Flags flags = report::study_flags(run);  // read from the staging folder, before the commit
    out.write("summary.json", report::study_stopped_summary_json(run));
    out.write("resolved.ini", resolved_ini(study));
    report::write_reports(out, report::study_stopped_markdown(run), "flgrip study: " + study.name);
    commit();
    std::printf("\nstudy %s: stopped after the identification stage\n%s", study.name.c_str(),
                report::flags_text(flags).c_str());
    std::printf("report: %s\n", (final_root / "report.md").string().c_str());
    return rc == kExitOk ? kExitNumerical : rc;
  }
  const robust::CorrelatedParameters identified = report::read_identification_estimates((root / "identify" / "estimates.json").string());

  // 2. Nominal tuning on the identified model.
  SimulationStudy nominal = stage_study(study, StudyKind::tuning);
  use_identified(nominal, identified);
  const int rc_nominal = run_stage("2/4 nominal tuning", tune_command, nominal, work, final_root, "tune-nominal",
                                   abort_after);

  // 3. Robust tuning over the identified covariance (and [uncertainty]).
  SimulationStudy robust_stage = nominal;
  robust_stage.tuning.robust = true;
  robust_stage.uncertainty_from_identification = "../identify/estimates.json";
  const int rc_robust = run_stage("3/4 robust tuning", tune_command, robust_stage, work, final_root, "tune-robust",
                                  abort_after);
  if (rc_nominal == kExitBadInput || rc_robust == kExitBadInput) return kExitBadInput;

  run.nominal = report::read_tuning_outcome(root / "tune-nominal" / "summary.json");
  run.robust = report::read_tuning_outcome(root / "tune-robust" / "summary.json");
  const tune::TuningOptions options = tuning_options(nominal);
  tune::RobustTuning ensemble;  // the robust stage's fresh ensemble, for the nominal gains
  ensemble.uncertain = uncertain_parameters(nominal);
  ensemble.correlated = identified;
  ensemble.seed = study.robustness.seed;
  ensemble.quantile = study.tuning.quantile;
  ensemble.verification_samples = static_cast<std::size_t>(study.tuning.verification_samples);
  run.nominal_fresh = tune::verify_robust(nominal.scenario, nominal.sim, options, ensemble, run.nominal.x);
  const bool robust_met = run.robust.fresh && report::chance_constraint_met(*run.robust.fresh, options.tau_max, study.tuning.alpha);
  const bool nominal_met = report::chance_constraint_met(run.nominal_fresh, options.tau_max, study.tuning.alpha);
  const std::string alpha_text = format_number(100.0 * study.tuning.alpha) + " %";
  if (robust_met || !nominal_met) {
    run.chosen = "robust";
    run.choice_reason =
        robust_met ? "They minimize the P" + format_number(100.0 * study.tuning.quantile) + " of " + study.tuning.objective +
                         " over the identified uncertainty, and on a fresh ensemble each torque limit is exceeded with a "
                         "probability whose Wilson 95 % upper end is below alpha = " + alpha_text + "."
                   : "**Neither tuning demonstrated the torque chance constraint (alpha = " + alpha_text +
                         ") on the fresh ensemble**; the robust gains are reported as the better-informed choice.";
    if (!robust_met)
      run.own_flags.push_back({"study", "chance_constraint_not_demonstrated",
                               "Neither the robust nor the nominal gains demonstrated the torque chance constraint (alpha = " +
                                   alpha_text + ") on the fresh ensemble; the robust gains are reported. Give "
                                   "tuning.backoff_rounds or tuning.ensemble_samples more, or relax tuning.alpha or tau_max."});
  } else {
    run.chosen = "nominal";
    run.choice_reason = "The robust tuning did not demonstrate the torque chance constraint (alpha = " + alpha_text +
                        ") on the fresh ensemble, the nominal gains did.";
  }
  const report::TuningOutcome& chosen = run.chosen == "robust" ? run.robust : run.nominal;

  // 4. Robustness of the chosen gains under the identified covariance.
  SimulationStudy campaign = stage_study(study, StudyKind::robustness);
  use_identified(campaign, identified);
  use_gains(campaign, chosen.kp, chosen.kd, chosen.ta);
  campaign.uncertainty_from_identification = "../identify/estimates.json";
  rc = run_stage("4/4 robustness", robustness_command, campaign, work, final_root, "robustness", abort_after);
  if (rc == kExitInterrupted) {  // the campaign's partial result and checkpoint stay in the work folder
    std::fprintf(stderr, "flgrip study: interrupted in the robustness stage; the finished stages and the campaign's "
                 "checkpoint are kept in %s: the same command resumes\n", root.string().c_str());
    return rc;
  }
  if (rc == kExitBadInput) return rc;

  // The true gripper (known in a simulated study): before, and with the chosen gains and model.
  sim::TrajectoryLog before_log, after_log;
  if (study.identification.data.empty()) {
    run.truth = study.scenario.plant;
    run.truth_before = sim::simulate(study.scenario, study.sim, &before_log);
    sim::Scenario after = campaign.scenario;
    after.plant = study.scenario.plant;
    run.truth_after = sim::simulate(after, study.sim, &after_log);
    if (!run.truth_after->ok())
      run.own_flags.push_back({"study", "true_gripper_failed",
                               "The true gripper with the chosen gains and the identified model fails to simulate (" +
                                   std::string(sim::to_string(run.truth_after->status)) + ": " + run.truth_after->message +
                                   "): the chosen gains do not control it. Check the identified model and the gains' bounds."});
    run.truth_before_log = &before_log;
    run.truth_after_log = &after_log;
  }
  run.description = study.description;
  run.prior = study.scenario.controller.model;
  run.identified = identified.names;
  run.estimate = identified.mean;
  run.tau_max = options.tau_max;
  run.alpha = study.tuning.alpha;
  run.quantile = study.tuning.quantile;
  run.objective = study.tuning.objective;
  for (const robust::UncertainParameter& u : ensemble.uncertain) run.extra_uncertainty.push_back(u.name + " = " + u.description);
  run.final_error_limit = study.robustness.final_error_limit;
  run.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const report::Flags flags = report::study_flags(run);  // read from the staging folder, before the commit
  out.write("summary.json", report::study_summary_json(run));
  out.write("resolved.ini", resolved_ini(study));
  report::PlotSet plots;
  if (study.plots) plots = report::make_study_plots(out, run);
  report::write_reports(out, report::study_markdown(run, plots), "flgrip study: " + study.name);
  commit();

  std::printf("\nstudy %s: identified", study.name.c_str());
  for (std::size_t d = 0; d < identified.names.size(); ++d)
    std::printf(" %s %.5g", identified.names[d].c_str(), identified.mean[static_cast<Eigen::Index>(d)]);
  std::printf("; %s gains chosen (Kp %.4g %.4g, Kd %.4g %.4g, Ta %.4g s); %.3g s\n", run.chosen.c_str(), chosen.kp[0],
              chosen.kp[1], chosen.kd[0], chosen.kd[1], chosen.ta, run.time_s);
  if (flags.empty()) std::printf("  no flags: every stage's checks passed\n");
  else std::printf("  %zu flag(s):\n%s", flags.size(), report::flags_text(flags).c_str());
  std::printf("report: %s\n", (final_root / "report.md").string().c_str());
  const bool failed = rc != kExitOk || rc_nominal != kExitOk || rc_robust != kExitOk;  // a stage flagged or failed
  return flags.empty() && !failed ? kExitOk : kExitNumerical;
}

}  // namespace flgrip::cli
