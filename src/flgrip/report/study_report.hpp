#pragma once
// Files of a `flgrip study` pipeline run: the one report (summary.json, report.md/html) over the
// stage folders identify/, tune-nominal/, tune-robust/ and robustness/ that the stages wrote. It
// formats what the stages handed over (StudyRun); it reads no file and decides nothing.
#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "flgrip/model/parameters.hpp"
#include "flgrip/report/flags.hpp"
#include "flgrip/report/identification_report.hpp"
#include "flgrip/report/output_dir.hpp"
#include "flgrip/report/robustness_report.hpp"
#include "flgrip/report/simulation_report.hpp"
#include "flgrip/report/tuning_report.hpp"
#include "flgrip/robust/statistics.hpp"
#include "flgrip/sim/result.hpp"
#include "flgrip/tune/tuning.hpp"

namespace flgrip::report {

/// Everything the pipeline report shows: what the stages handed over and the study's own checks.
struct StudyRun {
  std::string study_name, study_file, description;
  model::Parameters prior;             ///< what the controller believed before the identification
  std::optional<model::Parameters> truth;  ///< the simulated "true" gripper (none for measured data)
  std::vector<std::string> identified;     ///< the estimated parameters' names
  Eigen::VectorXd estimate;                ///< their values
  TuningOutcome nominal, robust;
  tune::RobustVerification nominal_fresh;  ///< the nominal gains on the robust stage's fresh ensemble
  std::string chosen;                      ///< "robust" or "nominal"
  std::string choice_reason;
  Vec2 tau_max = Vec2::Constant(kInf);
  double alpha = 0.05, quantile = 0.95;
  std::string objective;                   ///< the tuning objective's name
  std::vector<std::string> extra_uncertainty;  ///< [uncertainty] descriptions besides the covariance
  /// The true gripper (truth known) tracking the move: the study's own gains with the prior model,
  /// and the chosen gains with the identified model.
  std::optional<sim::SimSummary> truth_before, truth_after;
  const sim::TrajectoryLog* truth_before_log = nullptr;  ///< for the figure, when the truth is known
  const sim::TrajectoryLog* truth_after_log = nullptr;
  Vec2 final_error_limit = Vec2::Constant(1e-3);
  double time_s = 0.0;
  const IdentificationOutcome* identification = nullptr;  ///< the identify stage's outcome
  const RobustnessOutcome* robustness = nullptr;          ///< the robustness stage's (when it ran)
  Flags stage_flags;  ///< every stage's flags that ran, in order, each with its stage folder named
  Flags own_flags;  ///< the pipeline's own checks (stage "study"), besides the stages' flags
};

/// The stages whose folders a study writes, in order.
inline const std::vector<std::string> kStudyStages = {"identify", "tune-nominal", "tune-robust", "robustness"};

/// Every flag of the study: run.stage_flags, then run.own_flags.
Flags study_flags(const StudyRun& run);

/// summary.json and report.md of a study that stopped after its identify stage (the estimate is
/// unusable): the flags and the stage's report, nothing else.
std::string study_stopped_summary_json(const StudyRun& run);
std::string study_stopped_markdown(const StudyRun& run);

/// The true gripper's tracking errors and torques before and after (true_before.csv,
/// true_after.csv); nothing when the truth is unknown. Never throws for gnuplot's sake.
PlotSet make_study_plots(const OutputDir& dir, const StudyRun& run);

/// summary.json: flags (study_flags), identified, tuning, chosen, tracking, true_gripper.
std::string study_summary_json(const StudyRun& run);
/// report.md: the flags first (every stage's, named); then the first screen answers what was identified and how sure, which gains and why, and
/// how well the gripper will track; then links to each stage's own report.
std::string study_markdown(const StudyRun& run, const PlotSet& plots);

}  // namespace flgrip::report
