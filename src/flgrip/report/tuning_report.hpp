#pragma once
// Files of a `flgrip tune` run: tuned.ini, history.csv, summary.json, report.md.
#include <string>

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

/// The checks a tuning fails (stage "tune"): infeasible, gains_at_bounds, and for a robust tuning
/// chance_constraint_not_demonstrated and verification_failures (docs/architecture.md).
Flags tuning_flags(const TuningRun& run);

/// The objective's value for a simulation's metrics (the same definition as the tuning's).
double objective_value(tune::Objective objective, const sim::Metrics& m);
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

}  // namespace flgrip::report
