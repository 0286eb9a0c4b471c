#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>

#include "flgrip/cli/stages.hpp"
#include "flgrip/cli/command_line.hpp"
#include "flgrip/cli/commands.hpp"
#include "flgrip/cli/stages.hpp"
#include "flgrip/cli/study_file.hpp"
#include "flgrip/core/error.hpp"
#include "flgrip/core/version.hpp"
#include "flgrip/report/flags.hpp"
#include "flgrip/report/html.hpp"
#include "flgrip/report/checkpoint.hpp"
#include "flgrip/report/output_dir.hpp"
#include "flgrip/report/tuning_checkpoint.hpp"
#include "flgrip/report/tuning_report.hpp"
#include "flgrip/robust/sampling.hpp"
#include "flgrip/sim/quantities.hpp"
#include "flgrip/sim/simulate.hpp"
#include "flgrip/tune/tuning.hpp"

namespace flgrip::cli {
namespace {

// Progress on stderr for a terminal: evaluations of the running optimization and elapsed time.
std::chrono::steady_clock::time_point g_start;
void print_progress(std::size_t evaluations, int max_evaluations) {
  static std::chrono::steady_clock::time_point last;
  const auto now = std::chrono::steady_clock::now();
  if (now - last < std::chrono::milliseconds(250)) return;
  last = now;
  std::fprintf(stderr, "\r  evaluation %zu (at most %d per optimization), %.0f s   ", evaluations, max_evaluations,
               std::chrono::duration<double>(now - g_start).count());
}

// The hidden fault option --abort-after-evaluations: the journal exits abruptly (as if killed)
// once it has appended that many live evaluations.
class AbortingJournal final : public tune::EvaluationJournal {
 public:
  AbortingJournal(tune::EvaluationJournal& inner, int abort_after) : inner_(inner), abort_after_(abort_after) {}
  const std::vector<double>* replay(Kind kind, const std::vector<double>& x) override { return inner_.replay(kind, x); }
  void record(Kind kind, const std::vector<double>& x, const std::vector<double>& values) override {
    inner_.record(kind, x, values);
    if (++recorded_ == abort_after_) std::_Exit(137);
  }

 private:
  tune::EvaluationJournal& inner_;
  int abort_after_, recorded_ = 0;
};

}  // namespace

tune::TuningOptions tuning_options(const SimulationStudy& study) {
  tune::TuningOptions options = study.tuning.options;  // objective, limits and optimizer, bound to the [tuning] keys
  // The decision variables in table order (bounds read at the tuning.<name> keys), each starting
  // from the study's own value, clamped into its bounds.
  std::size_t i = 0;
  std::string ta_bounds;
  for (const sim::Quantity& q : sim::quantities()) {
    if (!q.is(sim::kTunable)) continue;
    const std::optional<std::pair<double, double>>& bounds = study.tuning.bounds[i++];
    if (!bounds) continue;
    const auto [lower, upper] = *bounds;
    options.variables.push_back({std::string(q.name), lower, upper, std::clamp(q.get(study.scenario), lower, upper)});
    if (q.name == "ta") ta_bounds = bounds_text(bounds);
  }
  if (!study.scenario.reference.is_trapezoid())
    throw InputError(study.file + ": trajectory.mode = " + std::string(enum_name(kTrajectoryModeNames, study.trajectory.mode)) + ": tuning needs a trapezoidal move");
  if (options.variables.empty())
    throw InputError(study.file + ": [tuning]: no decision variable: give at least one of tuning." +
                     sim::quantity_names_text(sim::kTunable) + " as LOWER UPPER");
  const double half_tf = 0.5 * study.scenario.reference.Tf();
  for (const tune::Variable& v : options.variables)
    if (v.name == "ta" && v.upper > half_tf)
      throw InputError(study.file + ": tuning.ta = " + ta_bounds + ": UPPER must be <= tf / 2 = " +
                       format_number(half_tf) + " s (paper eq. 19)");
  options.validate(study.file + ": tuning", study.scenario);
  return options;
}

namespace {

const char* const kUsage = "flgrip tune STUDY.ini [--out DIR] [--section.key value ...]";
const char* const kAbout =
    "Tunes the FL-PD gains (omega0, zeta per joint; Kp = omega0^2, Kd = 2 zeta omega0) and the\n"
    "acceleration time Ta of the study's move with NLopt ([tuning] algorithm: COBYLA by default; SLSQP\n"
    "and MMA with exact gradients from CVODES forward sensitivities; global MLSL, ISRES, DIRECT-L) so as\n"
    "to minimize [tuning] objective under the torque limits; every evaluation is one simulation of the\n"
    "study, and the result is re-checked by an independent one. Writes tuned.ini\n"
    "(a [controller] and [trajectory] section to include), summary.json, history.csv, resolved.ini and\n"
    "report.md/html atomically; killed, the same command resumes from the checkpoint of its\n"
    "evaluations. Exit codes: 0 ok, 2 bad input (nothing written), 3 flagged: no feasible\n"
    "point, tuned values on the search bounds, or (robust) the chance constraint not demonstrated on the\n"
    "fresh ensemble (result written, flags in summary.json and on the report's first screen), 1 I/O failure.";

// Robust tuning (tuning.robust): the [uncertainty] ensemble, common random numbers for every candidate.
std::optional<tune::RobustTuning> robust_tuning(SimulationStudy& study, const tune::TuningOptions& options,
                                               const StageContext& context) {
  if (!study.tuning.robust) return std::nullopt;
  std::optional<tune::RobustTuning> robust = study.tuning.robust_options;  // bound to the [tuning] keys
  robust->uncertain = uncertain_parameters(study);
  robust->correlated = context.identified != nullptr ? use_identified_uncertainty(study, *context.identified)
                                                     : identified_uncertainty(study);
  if (robust->uncertain.empty() && !robust->correlated)
    throw InputError(study.file + ": tuning.robust = true: needs an [uncertainty] section with at least one distribution "
                     "or from_identification");
  robust->seed = study.robustness.seed;
  require(robust->quantile < 1.0, study.file, "tuning.quantile", robust->quantile, "must be in (0, 1)");
  require(robust->alpha < 1.0, study.file, "tuning.alpha", robust->alpha, "must be in (0, 1)");
  if (options.uses_smooth_evaluator(study.scenario))
    throw InputError(study.file + ": tuning.algorithm = " + std::string(tune::to_string(options.algorithm)) +
                     ": robust tuning is derivative-free (cobyla, bobyqa, or a global search with local_algorithm = "
                     "cobyla) and has no effort_weight");
  return robust;
}

// The checkpoint's key: the flgrip version, the resolved configuration and a covariance read from a file.
std::string tuning_identity(const SimulationStudy& study, const std::optional<tune::RobustTuning>& robust) {
  std::string identity = std::string("flgrip ") + std::string(version()) + "\n" + resolved_ini(study);
  if (robust && robust->correlated) {
    std::ostringstream extra_identity;
    extra_identity.precision(17);
    extra_identity << robust->correlated->mean.transpose() << "\n" << robust->correlated->covariance << "\n";
    identity += extra_identity.str();
  }
  return identity;
}

// After the optimization: the independent checks, the results written, the summary printed; the exit code.
int write_results(report::OutputDir& out, report::TuningCheckpoint& checkpoint, const SimulationStudy& study,
                  const tune::TuningOptions& options, const std::optional<tune::RobustTuning>& robust,
                  const tune::TuningResult& r, report::TuningOutcome* outcome) {
  sim::TrajectoryLog study_log, tuned_log;
  const sim::SimSummary study_gains = sim::simulate(study.scenario, study.sim, study.plots ? &study_log : nullptr);
  const sim::Scenario tuned = tune::apply(study.scenario, options.variables, r.x);
  if (study.plots) (void)sim::simulate(tuned, study.sim, &tuned_log);
  std::optional<tune::Landscape> landscape;
  if (options.variables.size() == 2 && !robust && study.tuning.landscape_points >= 2)
    landscape = tune::objective_landscape(study.scenario, study.sim, options, study.tuning.landscape_points);
  std::optional<tune::RobustVerification> verified, verified_study;
  if (robust) {
    verified = tune::verify_robust(study.scenario, study.sim, options, *robust, r.x);
    std::vector<double> study_x;  // the study's own values of the variables
    for (const tune::Variable& v : options.variables) study_x.push_back(v.start);
    verified_study = tune::verify_robust(study.scenario, study.sim, options, *robust, study_x);
  }
  const report::TuningRun run{study.name,
                              options,
                              r,
                              tuned,
                              study_gains,
                              robust ? &*robust : nullptr,
                              verified ? &*verified : nullptr,
                              verified_study ? &*verified_study : nullptr,
                              study.plots ? &study_log : nullptr,
                              study.plots ? &tuned_log : nullptr,
                              landscape ? &*landscape : nullptr};
  out.write("tuned.ini", report::tuned_ini(run));
  out.write("history.csv", report::tuning_history_csv(run));
  out.write("summary.json", report::tuning_summary_json(run));
  out.write("resolved.ini", resolved_ini(study));
  if (landscape && !study.plots) out.write("landscape.csv", report::landscape_csv(run));
  report::PlotSet plots;
  if (study.plots) plots = report::make_tuning_plots(out, run);
  else plots.message = "output.plots = false";
  report::write_reports(out, report::tuning_markdown(run, plots), "flgrip tuning: " + study.name);
  out.commit();
  checkpoint.remove();
  if (outcome != nullptr) *outcome = report::tuning_outcome(run);
  const report::Flags flags = report::tuning_flags(run);
  std::printf("study %s: %s %.6g rad (study's gains %.6g), %s, %d evaluations, %.3g s\n%sreport: %s\n", study.name.c_str(),
              std::string(tune::to_string(options.objective)).c_str(), r.objective,
              tune::objective_value(options.objective, study_gains.metrics),
              r.feasible ? "feasible" : "INFEASIBLE", r.evaluations, r.time_s, report::flags_text(flags).c_str(),
              (out.final_dir() / "report.md").string().c_str());
  return flags.empty() ? kExitOk : kExitNumerical;
}

}  // namespace

int tune_command(const std::vector<std::string>& args) {
  const po::options_description keys = study_options(StudyKind::tuning);
  const po::options_description extra("");
  // Hidden, for fault tests: exit abruptly (as if killed) after this many checkpointed evaluations.
  po::options_description hidden("");
  hidden.add_options()("abort-after-evaluations", po::value<int>(), "");
  const StudyCommandLine cl = parse_study_command_line(args, keys, hidden);
  if (cl.help) {
    print_study_help(kUsage, kAbout, keys, extra);
    return kExitOk;
  }
  SimulationStudy study = load_study(cl.study_file, cl.overrides, StudyKind::tuning);
  if (cl.out_dir) study.output_dir = *cl.out_dir;
  return tune_study(std::move(study), {}, nullptr,
                    cl.overrides.count("abort-after-evaluations") ? cl.overrides["abort-after-evaluations"].as<int>() : -1);
}

int tune_study(SimulationStudy study, const StageContext& context, report::TuningOutcome* outcome,
               int abort_after_evaluations) {
  tune::TuningOptions options = tuning_options(study);
  const bool terminal = ::isatty(STDERR_FILENO) != 0;
  if (terminal) options.progress = print_progress;
  g_start = std::chrono::steady_clock::now();
  report::OutputDir out(context.write_dir.empty() ? study.output_dir : context.write_dir, output_owner(study));
  const std::optional<tune::RobustTuning> robust = robust_tuning(study, options, context);

  // Every evaluation is appended to a checkpoint next to the output folder; a restart of the same
  // configuration replays the optimizer's path from it (docs/tuning.md, "Resuming").
  report::TuningCheckpoint checkpoint(
      out.final_dir().parent_path() / ("." + out.final_dir().filename().string() + ".tune-checkpoint"),
      report::hash_text(tuning_identity(study, robust)));
  if (checkpoint.loaded() > 0)
    std::fprintf(stderr, "flgrip tune: resuming: %zu checkpointed evaluations replay without simulating\n",
                 checkpoint.loaded());
  if (checkpoint.dropped_corrupt())
    std::fprintf(stderr, "flgrip tune: checkpoint %s: a corrupt record (bad checksum) and all after it were dropped; "
                 "they are recomputed\n", checkpoint.path().string().c_str());
  std::optional<AbortingJournal> aborting;
  if (abort_after_evaluations >= 0) aborting.emplace(checkpoint, abort_after_evaluations);
  options.journal = aborting ? static_cast<tune::EvaluationJournal*>(&*aborting) : &checkpoint;
  tune::TuningResult r;
  try {
    r = robust ? tune::tune_robust(study.scenario, study.sim, options, *robust) : tune::tune(study.scenario, study.sim, options);
  } catch (const InputError&) {
    if (checkpoint.loaded() == 0 && checkpoint.recorded() == 0) checkpoint.remove();  // bad input: nothing written
    throw;
  }
  options.journal = nullptr;
  if (checkpoint.loaded() > 0)
    std::fprintf(stderr, "flgrip tune: %zu evaluations replayed from the checkpoint, %zu evaluated live\n",
                 checkpoint.replayed(), checkpoint.recorded());
  if (terminal) std::fprintf(stderr, "\r  %d evaluations in %.3g s; checking the result...%20s\n", r.evaluations, r.time_s, "");
  return write_results(out, checkpoint, study, options, robust, r, outcome);
}

}  // namespace flgrip::cli
