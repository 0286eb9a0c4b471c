#pragma once
// Monte-Carlo campaigns over plant-parameter mismatch: sample i draws the uncertain plant
// parameters from the design's point i (counter-based, so any sample replays alone and results do
// not depend on the thread count), simulates the scenario with the controller keeping its nominal
// model, and records the metrics or the failure. Memory: one fixed-size row per sample.
#include <csignal>
#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "flgrip/robust/sampling.hpp"
#include "flgrip/sim/quantities.hpp"
#include "flgrip/sim/result.hpp"
#include "flgrip/sim/scenario.hpp"

namespace flgrip::robust {

/// Names of the parameters that can be uncertain, in a fixed order: the quantities of
/// sim/quantities.hpp marked kUncertain (the plant's m1, l1, m2, l2, g, payload_mass, viscous1/2,
/// coulomb1/2 and the digital controller's sample_period [s], noise_std_deg [deg] (each sample
/// draws its own noise seed) and delay_samples (a draw >= 0.5 means a one-sample delay)).
const std::vector<std::string>& uncertain_parameter_names();
/// The field of plant parameter `name` (a quantity with a model::Parameters field); FLGRIP_DEMAND
/// otherwise (names from users are checked against sim::quantity() first).
double& plant_parameter(model::Parameters& p, std::string_view name);
/// The value of quantity `name` in `sc`, in study units (noise_std_deg in degrees); FLGRIP_DEMAND
/// for an unknown name.
double scenario_parameter(const sim::Scenario& sc, std::string_view name);
/// Sets quantity `name` of `sc` from a value in study units; FLGRIP_DEMAND for an unknown name.
void set_scenario_parameter(sim::Scenario& sc, std::string_view name, double value);

/// What a campaign does with a draw that puts a parameter outside its physical range (study key
/// [uncertainty] non_physical): reject = the sample is a failure with status non_physical and is
/// not simulated; resample = the offending draw is redrawn from a counter-based stream keyed by
/// (design seed, sample index, parameter), so results stay independent of threads and ranks;
/// truncate = the value is clipped to the physical bound (0, or 1e-3 |centre| where 0 itself is
/// not physical). Every case is counted (Campaign::non_physical).
enum class NonPhysical { reject, resample, truncate };
inline constexpr EnumNames<NonPhysical, 3> kNonPhysicalNames{{{NonPhysical::reject, "reject"}, {NonPhysical::resample, "resample"}, {NonPhysical::truncate, "truncate"}}};
std::string_view to_string(NonPhysical policy);
/// Parses "reject", "resample" or "truncate"; throws InputError("<where>: <text>: <rule>") otherwise.
NonPhysical parse_non_physical(std::string_view text, std::string_view where);

/// The physical range of quantity `name` (sim/quantities.hpp): value > lower (strict) or value >= lower.
/// m1, l1, m2, l2 and sample_period: > 0; g, payload_mass, friction, noise_std_deg: >= 0;
/// delay_samples: any value (a draw is rounded to 0 or 1). FLGRIP_DEMAND for an unknown name.
using PhysicalRange = sim::QuantityRange;
PhysicalRange physical_range(std::string_view name);

/// One uncertain plant parameter and its distribution (absolute values, SI units).
struct UncertainParameter {
  std::string name;
  Distribution distribution;
  std::string description{};  ///< as the user wrote it (e.g. "uniform 10%"); empty = to_string(distribution)
  NonPhysical non_physical = NonPhysical::reject;  ///< what a draw outside physical_range(name) does
};

/// Parameters drawn jointly from a multivariate normal, e.g. an identification's estimates and
/// their covariance (SI units; names from uncertain_parameter_names()).
struct CorrelatedParameters {
  std::vector<std::string> names;
  Eigen::VectorXd mean;
  Eigen::MatrixXd covariance;
  std::string source;  ///< where they came from, for reports
  NonPhysical non_physical = NonPhysical::reject;  ///< resample redraws the whole vector (keeps the correlation)
};

/// How the draws of a sample met the physical ranges (see NonPhysical).
struct DrawGuard {
  bool rejected = false;   ///< a value stayed non-physical (reject, or resample gave up)
  bool resampled = false;  ///< at least one redraw was needed
  bool truncated = false;  ///< at least one value was clipped
  std::string message;     ///< the first non-physical value, e.g. "m1 = -0.001: must be > 0"
};

/// Samples of a campaign whose draws were non-physical, by what was done with them.
struct NonPhysicalCounts {
  NonPhysical policy = NonPhysical::reject;
  std::size_t rejected = 0, resampled = 0, truncated = 0;
};

struct CampaignOptions {
  std::size_t samples = 1000;
  DesignKind design = DesignKind::monte_carlo;
  std::uint64_t seed = 1;
  int threads = 0;  ///< 0 = std::thread::hardware_concurrency()
  void validate(std::string_view where) const;
};

/// The outcome of one sample.
struct SampleResult {
  sim::Status status = sim::Status::success;
  sim::Metrics metrics;
  std::vector<double> parameters;  ///< the drawn values, in the order of the uncertain parameters
};

struct Campaign {
  std::vector<SampleResult> samples;  ///< index i = sample i
  std::size_t failures = 0;
  std::map<std::string, std::size_t> failure_reasons;  ///< status -> count
  std::map<std::string, std::string> first_failure_message;  ///< status -> message of its first sample
  std::map<std::string, std::size_t> first_failure_index;    ///< status -> index of its first sample
  double time_s = 0.0;
  int threads_used = 1;  ///< per rank
  int ranks = 1;         ///< MPI ranks that ran it
  NonPhysicalCounts non_physical;  ///< rejected samples are also failures (status non_physical)
};

/// Doubles in the flat record of one sample with `dimensions` parameters (status, the metrics, the
/// parameters): the format of checkpoints and of messages between MPI ranks.
std::size_t sample_record_doubles(int dimensions);
void pack_sample(const SampleResult& sample, int dimensions, double* record);
void unpack_sample(const double* record, int dimensions, SampleResult& sample);

/// The scenario of sample `index`: `nominal` with the uncertain plant parameters drawn from the
/// design's point `index` (the controller's model is left as it is).
/// With `correlated`, the design's coordinates after the independent ones drive the joint normal;
/// `drawn` receives the independent values, then the correlated ones (after the non-physical
/// policy: a rejected sample keeps its non-physical draw). `guard` (may be null) says what the
/// policy did; a rejected sample must not be simulated.
sim::Scenario sample_scenario(const sim::Scenario& nominal, const std::vector<UncertainParameter>& uncertain,
                              const Design& design, std::size_t index, std::vector<double>* drawn = nullptr,
                              const CorrelatedParameters* correlated = nullptr, DrawGuard* guard = nullptr);
/// The design's dimension for these parameters.
int design_dimensions(const std::vector<UncertainParameter>& uncertain, const CorrelatedParameters* correlated);

/// Runs options.samples samples over threads (one Simulator each). Never throws for a failing
/// sample: it is counted with its status and the campaign goes on. `progress` (may be null) is
/// called from worker threads with the number of samples done; it must be thread-safe.
/// Runs samples [first, first + count) of a campaign of options.samples into `campaign` (whose
/// samples must already be sized options.samples): the building block of checkpointed runs.
/// Failures of the range are added to the campaign's counts. Once `stop` is non-zero no further
/// sample starts: the range is then incomplete and must be discarded.
void run_campaign_range(Campaign& campaign, std::size_t first, std::size_t count, const sim::Scenario& nominal,
                        const sim::SimOptions& sim_options, const std::vector<UncertainParameter>& uncertain,
                        const CampaignOptions& options, void (*progress)(std::size_t done, std::size_t total) = nullptr,
                        const CorrelatedParameters* correlated = nullptr,
                        const volatile std::sig_atomic_t* stop = nullptr);

/// Recounts failures from the samples' statuses and fills the first failing sample's message of
/// each status by simulating it again (samples are deterministic), e.g. after a resumed run.
void recount_failures(Campaign& campaign, const sim::Scenario& nominal, const sim::SimOptions& sim_options,
                      const std::vector<UncertainParameter>& uncertain, const CampaignOptions& options,
                      const CorrelatedParameters* correlated = nullptr);

Campaign run_campaign(const sim::Scenario& nominal, const sim::SimOptions& sim_options,
                      const std::vector<UncertainParameter>& uncertain, const CampaignOptions& options,
                      void (*progress)(std::size_t done, std::size_t total) = nullptr,
                      const CorrelatedParameters* correlated = nullptr);

}  // namespace flgrip::robust
