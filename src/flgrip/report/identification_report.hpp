#pragma once
// Files of a `flgrip identify` run: estimates.json, identified.ini, fit.csv, repetitions.csv,
// excitation.csv, report.md and figures (PNG + SVG).
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "flgrip/ident/dataset.hpp"
#include "flgrip/ident/excitation.hpp"
#include "flgrip/ident/identify.hpp"
#include "flgrip/ident/instrumental.hpp"
#include "flgrip/ident/measured_log.hpp"
#include "flgrip/ident/repetition.hpp"
#include "flgrip/model/parameters.hpp"
#include "flgrip/report/flags.hpp"
#include "flgrip/report/output_dir.hpp"
#include "flgrip/report/simulation_report.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/trajectory/fourier.hpp"

namespace flgrip::report {

/// The Fourier excitation of a simulated experiment as a rig runs it: the reference sampled at
/// t_k = k * sample_period for every t_k <= duration (excitation.csv, excitation.ini).
struct ExcitationSamples {
  const trajectory::FourierTrajectory& excitation;  ///< the reference the experiment tracked
  double sample_period = 0.0;                       ///< [s] the controller's, > 0
  double duration = 0.0;                            ///< [s] the experiment's
  std::size_t rows() const;                         ///< the number of t_k
};

/// excitation.csv: t [s], q1, q2 [rad], dq1, dq2 [rad/s], ddq1, ddq2 [rad/s^2] at each t_k.
std::string excitation_csv(const ExcitationSamples& samples);

/// Everything an identification report shows; references stay owned by the caller.
struct IdentificationRun {
  std::string study_name, study_file;
  std::string data_source;                        ///< the CSV path, or "simulated experiment"
  const ident::Dataset& measured;
  const ident::IdentificationOptions& options;
  const ident::IdentificationResult& result;
  std::optional<model::Parameters> truth;         ///< known for a simulated experiment
  std::optional<Eigen::MatrixXd> crb;             ///< Cramer-Rao bound at the truth (simulated)
  const ident::RepetitionSummary* repetitions = nullptr;  ///< when validated by repetition
  /// Predicted (Cramer-Rao) accuracy of candidate experiments, e.g. the paper's move, a
  /// hand-picked excitation and the one used; shown side by side with the achieved accuracy.
  struct Prediction {
    std::string name;
    ident::PredictedAccuracy accuracy;
  };
  std::vector<Prediction> predictions;
  const ident::ExcitationDesign* design = nullptr;  ///< when the excitation was designed
  /// Frequencies [Hz] at which to show the differentiating filter's bias (the excitation's).
  std::vector<double> signal_frequencies{};
  Vec2 angle_noise_std = Vec2::Constant(std::nan(""));  ///< [rad] when known (simulated sensors)
  /// A Fourier excitation of a simulated experiment (written as excitation.csv and excitation.ini,
  /// named in summary.json); null otherwise.
  const ExcitationSamples* excitation = nullptr;
  /// Measured data: how the log was read (its chain, time stamps, ignored columns and notes; in
  /// summary.json as "data_import" and in the report); null for a simulated experiment.
  const ident::MeasuredLog* data_import = nullptr;
  /// identification.cross_check: the IV estimator and its comparison with the parallel filter (in
  /// report.md after the headline, summary.json and estimates.json as "cross_check"); null otherwise.
  const ident::CrossCheck* cross_check = nullptr;
};

/// ident::identification_findings of the run (identification_failed, not_identifiable,
/// poorly_identifiable, excitation_infeasible, validation_failed), as flags of stage "identify".
Flags identification_flags(const IdentificationRun& run);

/// summary.json of `flgrip identify`: study, status, ok, identifiable, flags (the estimates are in
/// estimates.json).
std::string identification_summary_json(const IdentificationRun& run);

/// True if an identify run's summary.json says its estimate can be used by a later stage: the fit
/// succeeded ("ok") and the parameters are identifiable; false when it is missing or unreadable.
/// A poorly identified (or otherwise flagged) estimate is usable; its flags travel with it.
bool identification_usable(const std::filesystem::path& summary_json);

/// summary.json of an identify run that stopped before the fit (the simulated experiment failed).
std::string identification_failure_summary_json(const std::string& study_name, const std::string& study_file,
                                                const Flags& flags);

/// estimates.json: flags, identifiable (and why not), per parameter value, std, 95 % interval, truth where known; covariance,
/// correlation, identifiability, estimator, termination, cost, iterations, time; linear fit;
/// repetition statistics. Non-finite numbers are null.
std::string estimates_json(const IdentificationRun& run);
/// identified.ini: a [controller_model] section with the estimates, to include in a later study.
std::string identified_ini(const IdentificationRun& run);
/// fit.csv: t, tau1, tau2 (measured), tau1_fit, tau2_fit (Y pi_hat), r1, r2 (residuals) [N m].
std::string fit_csv(const IdentificationRun& run);
/// repetitions.csv: one row of estimates per successful repetition (header: parameter names).
std::string repetitions_csv(const ident::RepetitionSummary& summary);
/// report.md: the flags first, then what was identified and how sure we are, identifiability, repetition validation.
std::string identification_markdown(const IdentificationRun& run, const PlotSet& plots);
/// Writes plots.gp (figures of fit.csv and repetitions.csv) and runs gnuplot; never throws on a
/// missing or failing gnuplot (made = false with the reason).
PlotSet make_identification_plots(const OutputDir& dir, const IdentificationRun& run);

/// Reads the estimates and covariance of an `flgrip identify` run (estimates.json) as correlated
/// parameters. Throws InputError naming the file and the field unless it has names, values and a
/// covariance of matching sizes, finite numbers and names flgrip knows, and refuses (InputError
/// naming the file and the rule) an estimate flagged not identifiable ("identifiable": false, or
/// an identifiability rank below the number of parameters).
robust::CorrelatedParameters read_identification_estimates(const std::string& path);

/// What an identify run hands to later stages (`flgrip study`).
struct IdentificationOutcome {
  bool usable = false;                     ///< converged and identifiable (identification_usable)
  robust::CorrelatedParameters estimates;  ///< names, estimates and covariance; empty unless usable
  nlohmann::json document;                 ///< estimates.json, as parsed (null unless written)
  Flags flags;                             ///< identification_flags (stage "identify")
};
/// The outcome of `run`, in memory: the values estimates.json holds.
IdentificationOutcome identification_outcome(const IdentificationRun& run);
/// The outcome of the identify folder `dir` (summary.json, and estimates.json through
/// read_identification_estimates when usable); throws InputError naming a malformed file.
IdentificationOutcome read_identification_outcome(const std::filesystem::path& dir);

}  // namespace flgrip::report
