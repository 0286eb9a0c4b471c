#pragma once
// Files of a `flgrip tune` run: tuned.ini, history.csv, summary.json, report.md.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "flgrip/report/flags.hpp"
#include "flgrip/report/output_dir.hpp"
#include "flgrip/report/simulation_report.hpp"
#include "flgrip/sim/result.hpp"
#include "flgrip/sim/scenario.hpp"
#include "flgrip/tune/tuning.hpp"

namespace flgrip::report {

struct TuningRun {
  std::string study_name;
  const tune::TuningOptions& options;
  const tune::TuningResult& result;
  const sim::Scenario& tuned;            ///< the study with the tuned variables applied
  const sim::SimSummary& study_gains;    ///< the study run with its own gains, for comparison
  const tune::RobustTuning* robust = nullptr;                 ///< robust tuning, if so
  const tune::RobustVerification* verified = nullptr;         ///< the tuned gains on a fresh ensemble
  const tune::RobustVerification* verified_study = nullptr;   ///< the study's gains on the same ensemble
  const sim::TrajectoryLog* study_log = nullptr;  ///< the study's gains, for the before/after figures
  const sim::TrajectoryLog* tuned_log = nullptr;  ///< the tuned gains
  const tune::Landscape* landscape = nullptr;     ///< two-variable nominal studies
};

/// tune::tuning_findings of the run (infeasible, gains_at_bounds, and for a robust tuning
/// chance_constraint_not_demonstrated and verification_failures), as flags of stage "tune".
Flags tuning_flags(const TuningRun& run);

std::string tuned_ini(const TuningRun& run);
std::string tuning_history_csv(const TuningRun& run);
/// summary.json: flags (tuning_flags), objective, value, variables, feasible, tuned gains, robust checks.
std::string tuning_summary_json(const TuningRun& run);
/// history.csv has, per evaluation, feasible (0/1) and best_feasible (the best feasible objective so far).
std::string tuning_markdown(const TuningRun& run, const PlotSet& plots);
/// landscape.csv: the two variables, objective [rad] (empty when the run failed) and feasible.
std::string landscape_csv(const TuningRun& run);
/// Convergence, before/after tracking errors and torques with the limits (from study.csv and
/// tuned.csv, which it writes), and the landscape when there is one. Never throws for gnuplot's sake.
PlotSet make_tuning_plots(const OutputDir& dir, const TuningRun& run);

/// What a tune run hands to a later stage (`flgrip study`): what its summary.json says of the
/// tuned point, as far as the pipeline needs it.
struct TuningOutcome {
  std::vector<std::string> names;  ///< decision variables, by name (as summary.json lists them)
  std::vector<double> x;           ///< their tuned values, in the order of `names`
  Vec2 kp = Vec2::Zero(), kd = Vec2::Zero();
  double ta = 0.0;
  /// The tuned point's control-law parameters (summary.json `tuned`, by quantity name: the
  /// tunable quantities sim::law_parameter_quantities(), none today).
  control::LawParameters law_parameters;
  bool feasible = false;
  std::vector<std::string> active;
  std::string algorithm, stopping_reason;
  int evaluations = 0;
  double time_s = 0.0;
  double objective = kInf;  ///< on the tuning's own model (robust: the ensemble quantile)
  /// Robust stage: the check on the fresh ensemble, of the tuned gains and of the study's own gains.
  std::optional<tune::RobustVerification> fresh, fresh_study;
  std::size_t backoff_rounds = 0;
  Flags flags;  ///< tuning_flags (stage "tune")
};

/// The outcome of `run`, in memory: the same values read_tuning_outcome reads from its summary.json.
TuningOutcome tuning_outcome(const TuningRun& run);
/// Reads a `flgrip tune` summary.json (tuning_summary_json); throws InputError naming the file and
/// field when it is not one.
TuningOutcome read_tuning_outcome(const std::filesystem::path& summary_json);

}  // namespace flgrip::report
