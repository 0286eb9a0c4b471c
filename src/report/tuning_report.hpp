#pragma once
// Files of a `flgrip tune` run: tuned.ini, history.csv, summary.json, report.md.
#include <string>

#include "sim/result.hpp"
#include "sim/scenario.hpp"
#include "tune/tuning.hpp"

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
};

/// The objective's value for a simulation's metrics (the same definition as the tuning's).
double objective_value(tune::Objective objective, const sim::Metrics& m);
std::string tuned_ini(const TuningRun& run);
std::string tuning_history_csv(const TuningRun& run);
std::string tuning_summary_json(const TuningRun& run);
std::string tuning_markdown(const TuningRun& run);

}  // namespace flgrip::report
