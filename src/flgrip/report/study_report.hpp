#pragma once
// Files of a `flgrip study` pipeline run: the one report (summary.json, report.md/html) over the
// stage folders identify/, tune-nominal/, tune-robust/ and robustness/ that the stages wrote.
#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "flgrip/model/parameters.hpp"
#include "flgrip/report/flags.hpp"
#include "flgrip/report/output_dir.hpp"
#include "flgrip/report/simulation_report.hpp"
#include "flgrip/robust/statistics.hpp"
#include "flgrip/sim/result.hpp"
#include "flgrip/tune/tuning.hpp"

namespace flgrip::report {

/// What a tune stage's summary.json says, as far as the pipeline needs it.
struct TuningOutcome {
  std::vector<std::string> names;  ///< decision variables
  std::vector<double> x;           ///< their tuned values
  Vec2 kp = Vec2::Zero(), kd = Vec2::Zero();
  double ta = 0.0;
  bool feasible = false;
  std::vector<std::string> active;
  std::string algorithm, stopping_reason;
  int evaluations = 0;
  double time_s = 0.0;
  double objective = kInf;  ///< on the tuning's own model (robust: the ensemble quantile)
  /// Robust stage: the check on the fresh ensemble, of the tuned gains and of the study's own gains.
  std::optional<tune::RobustVerification> fresh, fresh_study;
  std::size_t backoff_rounds = 0;
};

/// Reads a `flgrip tune` summary.json; throws InputError naming the file and field when it is not one.
TuningOutcome read_tuning_outcome(const std::filesystem::path& summary_json);

/// True if every finite torque limit's exceedance has its Wilson upper end <= alpha.
bool chance_constraint_met(const tune::RobustVerification& v, const Vec2& tau_max, double alpha);

/// Everything the pipeline report shows besides what it reads from the stage folders under `root`.
struct StudyRun {
  std::string study_name, study_file, description;
  std::filesystem::path root;          ///< the folder with identify/, tune-nominal/, ...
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
  Flags own_flags;  ///< the pipeline's own checks (stage "study"), besides the stages' flags
};

/// The stages whose folders a study writes, in order.
inline const std::vector<std::string> kStudyStages = {"identify", "tune-nominal", "tune-robust", "robustness"};

/// Every flag of the study: each stage's that ran (its summary.json under run.root, the stage
/// named), then run.own_flags. Throws InputError naming the file when a stage's summary is malformed.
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
