#pragma once
// Files of a `flgrip robustness` run: samples.csv, summary.json, report.md and figures.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "flgrip/report/flags.hpp"
#include "flgrip/report/output_dir.hpp"
#include "flgrip/report/simulation_report.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/robust/envelopes.hpp"
#include "flgrip/robust/sensitivity.hpp"
#include "flgrip/robust/sweeps.hpp"

namespace flgrip::report {

/// What a campaign took from its checkpoint: samples resumed, and records among them whose checksum
/// failed and that were recomputed.
struct CheckpointCounts {
  std::size_t resumed_samples = 0, corrupt_records_recomputed = 0;
};

/// Everything a robustness report shows; references stay owned by the caller.
struct RobustnessRun {
  std::string study_name, study_file;
  const std::vector<robust::UncertainParameter>& uncertain;
  const robust::CampaignOptions& options;
  const robust::Campaign& campaign;
  const sim::SimSummary& nominal;  ///< the nominal (no mismatch) run
  std::vector<double> nominal_values;  ///< nominal value of each uncertain parameter (study units)
  Vec2 final_error_limit;          ///< [rad]
  Vec2 torque_limit;               ///< [N m], inf = no spec
  const robust::SensitivityResult* sensitivity = nullptr;  ///< when Sobol indices were computed
  const robust::CorrelatedParameters* correlated = nullptr;  ///< jointly normal parameters, if any
  const std::vector<robust::SweepPoint>* sweep = nullptr;      ///< one-at-a-time sweeps, if run
  const std::vector<robust::SweepPoint>* corners = nullptr;    ///< worst-case corners, if run
  const robust::Envelopes* envelopes = nullptr;                ///< e(t) bands, if computed
  std::size_t planned_samples = 0;  ///< > 0: interrupted, campaign holds only the completed samples
  CheckpointCounts checkpoint{};    ///< summary.json "checkpoint"
  const char* interrupted_in = nullptr;  ///< the phase after the campaign that Ctrl-C stopped, if any
};

/// robust::campaign_findings of the run (nominal_failed, failed_samples, non_physical_draws,
/// spec_exceeded), as flags of stage "robustness".
Flags robustness_flags(const RobustnessRun& run);

/// envelopes.csv: t, then P5, P50, P95 of e1 and of e2 [rad].
std::string envelopes_csv(const robust::Envelopes& envelopes);

/// oat.csv / corners.csv: parameter, quantile level, every parameter's value, status, metrics.
std::string sweep_csv(const RobustnessRun& run, const std::vector<robust::SweepPoint>& points, bool corners);

/// The header line of samples.csv (no newline): the one place its columns are named.
std::string samples_csv_header(const RobustnessRun& run);
/// The header line of envelopes.csv (no newline).
const char* envelopes_csv_header();
/// samples.csv: index, status, the drawn parameters, then every metric per joint (SI units).
std::string samples_csv(const RobustnessRun& run);
/// summary.json: per metric the statistics with their intervals, exceedance of the specs with
/// Wilson intervals, design, seed, N, failures with reasons.
std::string robustness_summary_json(const RobustnessRun& run);
/// report.md: a headline a manager can read, the statistics, failures, figures.
std::string robustness_markdown(const RobustnessRun& run, const PlotSet& plots);
/// Histograms and ECDFs of the error metrics, from samples.csv; never throws for gnuplot's sake.
PlotSet make_robustness_plots(const OutputDir& dir, const RobustnessRun& run);

/// What a robustness run hands to `flgrip study`: its summary.json document and its flags.
struct RobustnessOutcome {
  nlohmann::json summary;  ///< robustness_summary_json, as parsed
  Flags flags;             ///< robustness_flags (stage "robustness")
};
/// The outcome of `run`, in memory.
RobustnessOutcome robustness_outcome(const RobustnessRun& run);
/// Reads a `flgrip robustness` summary.json; throws InputError naming the file unless it is JSON
/// with well-formed flags.
RobustnessOutcome read_robustness_outcome(const std::filesystem::path& summary_json);

}  // namespace flgrip::report
