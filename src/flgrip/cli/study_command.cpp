// `flgrip study`: identify -> tune (nominal and robust) -> robustness on one gripper, each stage run
// by its subcommand's work (cli/stages.hpp) on a stage study derived from the pipeline's, into one
// output folder. Each stage hands its result to the next in memory; the stage study files
// (stages/NAME.ini) are written to repeat one stage alone, never read back. A stage that an earlier
// run finished is kept, and its result read from its folder with the readers a user's files go
// through (report/*_report.hpp).
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <utility>
#include <vector>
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
#include "flgrip/report/output_dir.hpp"
#include "flgrip/report/study_report.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/robust/sampling.hpp"
#include "flgrip/sim/quantities.hpp"
#include "flgrip/sim/simulate.hpp"

namespace flgrip::cli {
namespace {

namespace fs = std::filesystem;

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

// A tuning's result: direct gains, the acceleration time and the control law's own parameters, in
// the study's keys and its scenario alike.
void use_tuned(SimulationStudy& s, const report::TuningOutcome& tuned) {
  const double ta = tuned.ta;
  s.gain_form = GainForm::direct;
  s.scenario.controller.gains.kp = tuned.kp;
  s.scenario.controller.gains.kd = tuned.kd;
  s.scenario.controller.law_parameters = tuned.law_parameters;
  const trajectory::TrapezoidTrajectory& tr = s.scenario.reference.trapezoid();
  const Vec2 q0(tr.joint(0).q_start(), tr.joint(1).q_start()), qf(tr.joint(0).q_goal(), tr.joint(1).q_goal());
  s.trajectory.mode = TrajectoryMode::times;
  s.trajectory.tf = tr.Tf();
  s.trajectory.ta = ta;
  s.scenario.reference = trajectory::TrapezoidTrajectory::from_times(q0, qf, tr.Tf(), ta);
}

// One run of the pipeline: the study, its work folder and what the stages handed over so far.
struct Pipeline {
  SimulationStudy study;
  std::string abort_after;
  std::chrono::steady_clock::time_point start;
  std::optional<report::OutputDir> out;
  std::optional<StudyWork> work;
  fs::path root, final_root;
  report::StudyRun run;
  report::IdentificationOutcome identification;
  report::RobustnessOutcome robustness;
  tune::TuningOptions options;
  tune::RobustTuning ensemble;  // the robust stage's fresh ensemble, for the nominal gains
  SimulationStudy campaign;     // the robustness stage's study: the chosen gains, the identified model
};

// Writes the stage's study file (naming the final folders) and runs the stage into `work`/`name`,
// unless an earlier run of the same study finished it (marked done: its folder is kept and `keep`
// reads its result from it); returns its exit code. A stage that ran to its end is marked done,
// an interrupted one (or one refused as bad input) is not. The stage's flags join the study's.
template <class Run, class Keep>
int run_stage(Pipeline& p, const char* title, SimulationStudy stage, const std::string& name, Run run, Keep keep) {
  StudyWork& work = *p.work;
  stage.file = (p.final_root / "stages" / (name + ".ini")).string();
  stage.name = name;
  stage.output_dir = p.final_root / name;  // what stages/NAME.ini repeats
  report::write_file_nofollow(p.root / "stages" / (name + ".ini"), resolved_ini(stage));  // in the work folder
  std::printf("\n== %s (flgrip %s %s)\n", title, command_name(stage.kind), stage.file.c_str());
  std::fflush(stdout);
  report::Flags flags;
  int code = kExitBadInput;
  if (const std::optional<int> done = work.done(name)) {
    std::printf("  (finished by an earlier run of this study with exit %d: kept)\n", *done);
    flags = keep(p.root / name);
    code = *done;
  } else {
    try {
      // The identify stage's estimate in memory, where the stage file names its estimates.json.
      const robust::CorrelatedParameters* identified =
          stage.uncertainty_from_identification.empty() ? nullptr : &p.identification.estimates;
      code = run(stage, StageContext{p.root / name, identified}, &flags);
    } catch (const InputError&) {
      work.discard();
      throw;
    }
    if (code == kExitBadInput) work.discard();
    if (code != kExitInterrupted && code != kExitBadInput) work.mark_done(name, code);
    if (name == p.abort_after) std::_Exit(137);  // the hidden fault option: killed between stages
    std::printf("  (staged: the folder becomes %s when the study completes)\n", (p.final_root / name).string().c_str());
    if (code == kExitInterrupted || code == kExitBadInput) return code;
  }
  for (report::Flag& f : flags) f.stage = name;
  p.run.stage_flags.insert(p.run.stage_flags.end(), flags.begin(), flags.end());
  return code;
}

// Loads the study and refuses bad input anywhere before the first stage (what the later stages will
// check too); opens the output, the work folder and the Ctrl-C handler.
void prepare(Pipeline& p, const StudyCommandLine& cl) {
  p.study = load_study(cl.study_file, cl.overrides, StudyKind::study);
  SimulationStudy& study = p.study;
  if (cl.out_dir) study.output_dir = *cl.out_dir;
  (void)tuning_options(stage_study(study, StudyKind::tuning));
  if (!study.uncertainty_from_identification.empty())
    throw InputError(study.file + ": uncertainty.from_identification = " + study.uncertainty_from_identification +
                     ": not a key of a study (the identify stage provides the covariance)");
  // The robustness stage keeps its samples in memory (its dimension: at most every plant parameter).
  check_campaign_memory(study, kNumUncertain, 0);
  study.tuning.robust = false;
  p.abort_after = cl.overrides.count("abort-after-stage") ? cl.overrides["abort-after-stage"].as<std::string>() : "";
  p.out.emplace(study.output_dir, output_owner(study));
  // The stages run in a work folder that survives a kill; the commit places its results in `out`.
  p.work.emplace(p.out->final_dir(), study_key(study));
  p.root = p.work->path();
  p.final_root = p.out->final_dir();
  fs::create_directories(p.root / "stages");
  if (p.work->resumed())
    std::fprintf(stderr, "flgrip study: resuming in %s: the stages an earlier run finished are kept\n", p.root.string().c_str());
  const int kept = std::snprintf(g_interrupt_message, sizeof g_interrupt_message,
                                 "\nflgrip study: interrupted; the finished stages and the checkpoints are kept in %s: "
                                 "the same command resumes\n", p.root.string().c_str());
  g_interrupt_length = std::min(sizeof g_interrupt_message - 1, static_cast<std::size_t>(std::max(kept, 0)));
  std::signal(SIGINT, on_study_interrupt);
  p.run.study_name = study.name;
  p.run.study_file = study.file;
}

// Into place: the work folder's results join what the study wrote into `out`, then it goes (a
// failed commit leaves it: the same command commits again).
void commit(Pipeline& p) {
  p.work->export_to(p.out->staging());
  p.out->commit();
  p.work->remove();
}

// 1. Identification of the true gripper from the designed experiment.
int identify_stage(Pipeline& p) {
  const int rc = run_stage(
      p, "1/4 identification", stage_study(p.study, StudyKind::identification), "identify",
      [&](SimulationStudy s, const StageContext& c, report::Flags* flags) {
        const int code = identify_study(std::move(s), c, &p.identification);
        *flags = p.identification.flags;
        return code;
      },
      [&](const fs::path& dir) {
        p.identification = report::read_identification_outcome(dir);
        return p.identification.flags;
      });
  p.run.identification = &p.identification;
  if (p.identification.usable) {
    // The covariance is named by the final folder's file, as stages/*.ini name it.
    robust::CorrelatedParameters& e = p.identification.estimates;
    e.source = (p.final_root / "stages" / ".." / "identify" / "estimates.json").lexically_normal().string();
    robust::MultivariateNormal(e.mean, e.covariance, e.source);  // what its reader checks: "<file>: covariance: <rule>"
  }
  return rc;
}

// A flagged identification stops the pipeline after it, with its flags: unless its estimate is
// usable (converged, identifiable) and the study says identification.continue_when_flagged, when
// the flags reach the study's first screen and the tuning goes on.
int stop_after_identification(Pipeline& p, int rc) {
  const bool usable = p.identification.usable;
  std::fprintf(stderr, "flgrip study: the identification stage %s (exit %d); stopping\n",
               usable ? "is flagged" : "gave no usable estimate", rc);
  p.run.own_flags.push_back(
      {"study", "stopped_after_identification",
       usable ? "The pipeline stopped after the identify stage: it is flagged (see that stage's flags), so no gains were "
                "tuned on its estimate. Change the experiment ([excitation], [identification]) until identify/ is not "
                "flagged, or set identification.continue_when_flagged = true to tune with it anyway (its flags stay on "
                "this screen)."
              : "The pipeline stopped after the identify stage: its estimate is unusable (see that stage's flags), so no "
                "gains were tuned. Change the experiment ([excitation], [identification]) until identify/ is not flagged "
                "identification_failed or not_identifiable."});
  p.run.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - p.start).count();
  const report::Flags flags = report::study_flags(p.run);
  p.out->write("summary.json", report::study_stopped_summary_json(p.run));
  p.out->write("resolved.ini", resolved_ini(p.study));
  report::write_reports(*p.out, report::study_stopped_markdown(p.run), "flgrip study: " + p.study.name);
  commit(p);
  std::printf("\nstudy %s: stopped after the identification stage\n%s", p.study.name.c_str(), report::flags_text(flags).c_str());
  std::printf("report: %s\n", (p.final_root / "report.md").string().c_str());
  return rc == kExitOk ? kExitNumerical : rc;
}

// The tuned values of `options.variables`, in their order, from a tune stage's outcome (by name).
std::vector<double> tuned_values(const tune::TuningOptions& options, const report::TuningOutcome& t, const fs::path& dir) {
  std::vector<double> x;
  for (const tune::Variable& v : options.variables) {
    const auto at = std::find(t.names.begin(), t.names.end(), v.name);
    if (at == t.names.end())
      throw InputError((dir / "summary.json").string() + ": variables: " + v.name + ": missing (a summary of another tuning)");
    x.push_back(t.x[static_cast<std::size_t>(at - t.names.begin())]);
  }
  return x;
}

// 2. and 3. Nominal tuning on the identified model; robust tuning over the identified covariance
// (and [uncertainty]). Returns both exit codes.
std::pair<int, int> tune_stages(Pipeline& p) {
  SimulationStudy nominal = stage_study(p.study, StudyKind::tuning);
  use_identified(nominal, p.identification.estimates);
  const auto tune_into = [](report::TuningOutcome& outcome) {
    return [&outcome](SimulationStudy s, const StageContext& c, report::Flags* flags) {
      const int code = tune_study(std::move(s), c, &outcome);
      *flags = outcome.flags;
      return code;
    };
  };
  const auto keep_into = [](report::TuningOutcome& outcome) {
    return [&outcome](const fs::path& dir) {
      outcome = report::read_tuning_outcome(dir / "summary.json");
      return outcome.flags;
    };
  };
  const int rc_nominal = run_stage(p, "2/4 nominal tuning", nominal, "tune-nominal", tune_into(p.run.nominal), keep_into(p.run.nominal));
  SimulationStudy robust_stage = nominal;
  robust_stage.tuning.robust = true;
  robust_stage.uncertainty_from_identification = "../identify/estimates.json";
  const int rc_robust = run_stage(p, "3/4 robust tuning", robust_stage, "tune-robust", tune_into(p.run.robust), keep_into(p.run.robust));
  if (rc_nominal == kExitBadInput || rc_robust == kExitBadInput) return {rc_nominal, rc_robust};
  p.options = tuning_options(nominal);
  p.ensemble.uncertain = uncertain_parameters(nominal);
  p.ensemble.correlated = p.identification.estimates;
  p.ensemble.seed = p.study.robustness.seed;
  p.ensemble.quantile = p.study.tuning.robust_options.quantile;
  p.ensemble.verification_samples = p.study.tuning.robust_options.verification_samples;
  p.run.nominal_fresh = tune::verify_robust(nominal.scenario, nominal.sim, p.options, p.ensemble,
                                            tuned_values(p.options, p.run.nominal, p.root / "tune-nominal"));
  return {rc_nominal, rc_robust};
}

// The gains the study goes on with: the robust ones if tune's chance-constraint rule says the fresh
// ensemble demonstrates them, else the nominal ones if it demonstrates those, else the robust ones.
void choose_gains(Pipeline& p) {
  report::StudyRun& run = p.run;
  const double alpha = p.study.tuning.robust_options.alpha;
  const bool robust_met = run.robust.fresh && tune::chance_constraint_demonstrated(*run.robust.fresh, p.options.tau_max, alpha);
  const bool nominal_met = tune::chance_constraint_demonstrated(run.nominal_fresh, p.options.tau_max, alpha);
  const std::string alpha_text = format_number(100.0 * alpha) + " %";
  if (robust_met || !nominal_met) {
    run.chosen = "robust";
    run.choice_reason =
        robust_met ? "They minimize the P" + format_number(100.0 * p.study.tuning.robust_options.quantile) + " of " + std::string(tune::to_string(p.study.tuning.options.objective)) +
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
}

// 4. Robustness of the chosen gains under the identified covariance.
int robustness_stage(Pipeline& p) {
  const report::TuningOutcome& chosen = p.run.chosen == "robust" ? p.run.robust : p.run.nominal;
  SimulationStudy& campaign = p.campaign;
  campaign = stage_study(p.study, StudyKind::robustness);
  use_identified(campaign, p.identification.estimates);
  use_tuned(campaign, chosen);
  campaign.uncertainty_from_identification = "../identify/estimates.json";
  const int rc = run_stage(
      p, "4/4 robustness", campaign, "robustness",
      [&](SimulationStudy s, const StageContext& c, report::Flags* flags) {
        const int code = robustness_study(std::move(s), c, &p.robustness);
        *flags = p.robustness.flags;
        return code;
      },
      [&](const fs::path& dir) {
        p.robustness = report::read_robustness_outcome(dir / "summary.json");
        return p.robustness.flags;
      });
  p.run.robustness = &p.robustness;
  if (rc == kExitInterrupted)  // the campaign's partial result and checkpoint stay in the work folder
    std::fprintf(stderr, "flgrip study: interrupted in the robustness stage; the finished stages and the campaign's "
                 "checkpoint are kept in %s: the same command resumes\n", p.root.string().c_str());
  return rc;
}

// The true gripper (known in a simulated study): before, and with the chosen gains and model.
void true_gripper(Pipeline& p, sim::TrajectoryLog& before_log, sim::TrajectoryLog& after_log) {
  const SimulationStudy& study = p.study;
  report::StudyRun& run = p.run;
  if (!study.identification.data.empty()) return;
  run.truth = study.scenario.plant;
  run.truth_before = sim::simulate(study.scenario, study.sim, &before_log);
  sim::Scenario after = p.campaign.scenario;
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

// The study's own files (summary.json, resolved.ini, figures, report), the commit and the last lines.
report::Flags finish(Pipeline& p) {
  const SimulationStudy& study = p.study;
  report::StudyRun& run = p.run;
  run.description = study.description;
  run.prior = study.scenario.controller.model;
  run.identified = p.identification.estimates.names;
  run.estimate = p.identification.estimates.mean;
  run.tau_max = p.options.tau_max;
  run.alpha = study.tuning.robust_options.alpha;
  run.quantile = study.tuning.robust_options.quantile;
  run.objective = tune::to_string(study.tuning.options.objective);
  for (const robust::UncertainParameter& u : p.ensemble.uncertain) run.extra_uncertainty.push_back(u.name + " = " + u.description);
  run.final_error_limit = study.robustness.final_error_limit;
  run.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - p.start).count();
  const report::Flags flags = report::study_flags(run);
  p.out->write("summary.json", report::study_summary_json(run));
  p.out->write("resolved.ini", resolved_ini(study));
  report::PlotSet plots;
  if (study.plots) plots = report::make_study_plots(*p.out, run);
  report::write_reports(*p.out, report::study_markdown(run, plots), "flgrip study: " + study.name);
  commit(p);
  const report::TuningOutcome& chosen = run.chosen == "robust" ? run.robust : run.nominal;
  std::printf("\nstudy %s: identified", study.name.c_str());
  for (std::size_t d = 0; d < run.identified.size(); ++d)
    std::printf(" %s %.5g", run.identified[d].c_str(), run.estimate[static_cast<Eigen::Index>(d)]);
  std::string law;  // the control law's own tuned parameters, by name
  sim::TuningPoint point;
  point.law = chosen.law_parameters;
  for (const sim::Quantity* q : sim::law_parameter_quantities())
    law += ", " + std::string(q->name) + " " + format_number(q->coordinate(point));
  std::printf("; %s gains chosen (Kp %.4g %.4g, Kd %.4g %.4g, Ta %.4g s%s); %.3g s\n", run.chosen.c_str(), chosen.kp[0],
              chosen.kp[1], chosen.kd[0], chosen.kd[1], chosen.ta, law.c_str(), run.time_s);
  if (flags.empty()) std::printf("  no flags: every stage's checks passed\n");
  else std::printf("  %zu flag(s):\n%s", flags.size(), report::flags_text(flags).c_str());
  std::printf("report: %s\n", (p.final_root / "report.md").string().c_str());
  return flags;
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
        "check (the result is written; a flagged identification stops the pipeline after its stage unless\n"
        "identification.continue_when_flagged = true), 1 I/O failure, 130 interrupted.",
        keys, po::options_description(""));
    return kExitOk;
  }
  Pipeline p;
  p.start = std::chrono::steady_clock::now();
  prepare(p, cl);
  struct RestoreSigint {
    ~RestoreSigint() { std::signal(SIGINT, SIG_DFL); }
  } restore_sigint;
  const int rc_identify = identify_stage(p);
  if (rc_identify != kExitOk && (!p.identification.usable || !p.study.identification.continue_when_flagged))
    return stop_after_identification(p, rc_identify);
  const auto [rc_nominal, rc_robust] = tune_stages(p);
  if (rc_nominal == kExitBadInput || rc_robust == kExitBadInput) return kExitBadInput;
  choose_gains(p);
  const int rc = robustness_stage(p);
  if (rc == kExitInterrupted || rc == kExitBadInput) return rc;
  sim::TrajectoryLog before_log, after_log;
  true_gripper(p, before_log, after_log);
  const report::Flags flags = finish(p);
  const bool failed = rc != kExitOk || rc_nominal != kExitOk || rc_robust != kExitOk;  // a stage flagged or failed
  return flags.empty() && !failed ? kExitOk : kExitNumerical;
}

}  // namespace flgrip::cli
