#include "robust/campaign.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <mutex>

#include "core/error.hpp"
#include "core/random.hpp"
#include "robust/metrics.hpp"
#include "sim/simulate.hpp"

namespace flgrip::robust {

const std::vector<std::string>& uncertain_parameter_names() {
  static const std::vector<std::string> names = {"m1", "l1", "m2", "l2", "g", "payload_mass", "viscous1",
                                                 "viscous2", "coulomb1", "coulomb2", "sample_period", "noise_std_deg",
                                                 "delay_samples"};
  return names;
}

double& plant_parameter(model::Parameters& p, std::string_view name) {
  if (name == "m1") return p.m1;
  if (name == "l1") return p.l1;
  if (name == "m2") return p.m2;
  if (name == "l2") return p.l2;
  if (name == "g") return p.g;
  if (name == "payload_mass") return p.payload_mass;
  if (name == "viscous1") return p.viscous[0];
  if (name == "viscous2") return p.viscous[1];
  if (name == "coulomb1") return p.coulomb[0];
  if (name == "coulomb2") return p.coulomb[1];
  FLGRIP_DEMAND(false && "unknown uncertain parameter");
  return p.m1;
}

double scenario_parameter(const sim::Scenario& sc, std::string_view name) {
  if (name == "sample_period") return sc.controller.digital.sample_period;
  if (name == "noise_std_deg") return rad_to_deg(sc.controller.digital.noise_std);
  if (name == "delay_samples") return sc.controller.digital.delay_samples;
  model::Parameters p = sc.plant;
  return plant_parameter(p, name);
}

void set_scenario_parameter(sim::Scenario& sc, std::string_view name, double value) {
  if (name == "sample_period") sc.controller.digital.sample_period = value;
  else if (name == "noise_std_deg") sc.controller.digital.noise_std = deg_to_rad(value);
  else if (name == "delay_samples") sc.controller.digital.delay_samples = value >= 0.5 ? 1 : 0;  // a draw >= 0.5: one sample
  else plant_parameter(sc.plant, name) = value;
}

void CampaignOptions::validate(std::string_view where) const {
  require(samples >= 1 && samples <= 100000000, where, "samples", static_cast<double>(samples),
          "must be an integer in [1, 1e8]");
  require(threads >= 0 && threads <= 1024, where, "threads", threads, "must be an integer in [0, 1024]");
}

int design_dimensions(const std::vector<UncertainParameter>& uncertain, const CorrelatedParameters* correlated) {
  return static_cast<int>(uncertain.size() + (correlated != nullptr ? correlated->names.size() : 0));
}

sim::Scenario sample_scenario(const sim::Scenario& nominal, const std::vector<UncertainParameter>& uncertain,
                              const Design& design, std::size_t index, std::vector<double>* drawn,
                              const CorrelatedParameters* correlated) {
  sim::Scenario sc = nominal;
  double u[32];
  const std::size_t k = uncertain.size(), dims = static_cast<std::size_t>(design_dimensions(uncertain, correlated));
  FLGRIP_DEMAND(dims <= 32);
  design.point(index, std::span<double>(u, dims));
  for (std::size_t d = 0; d < k; ++d) {
    const double value = uncertain[d].distribution.quantile(u[d]);
    set_scenario_parameter(sc, uncertain[d].name, value);
    if (drawn != nullptr) (*drawn)[d] = value;
  }
  // Each sample measures with its own noise realisation, keyed by (design seed, index).
  sc.controller.digital.noise_seed = mix64(design.seed() ^ mix64(index + 0x5bd1e995ULL));
  if (correlated != nullptr && !correlated->names.empty()) {
    const MultivariateNormal mvn(correlated->mean, correlated->covariance, "correlated parameters");
    const Eigen::VectorXd x = mvn.sample(std::span<const double>(u + k, correlated->names.size()));
    for (std::size_t d = 0; d < correlated->names.size(); ++d) {
      plant_parameter(sc.plant, correlated->names[d]) = x[static_cast<Eigen::Index>(d)];
      if (drawn != nullptr) (*drawn)[k + d] = x[static_cast<Eigen::Index>(d)];
    }
  }
  return sc;
}

namespace {
constexpr int kMetricDoubles = 2 * (4 + trajectory::kNumPhases + 2);

// The metrics' fields in record order (explicit, so records do not depend on struct layout).
template <class M>
auto metric_fields(M& m) {
  return std::array{&m.max_abs_error, &m.rms_error, &m.error_at_tf, &m.final_error,
                    &m.max_abs_error_phase[0], &m.max_abs_error_phase[1], &m.max_abs_error_phase[2],
                    &m.max_abs_error_phase[3], &m.peak_abs_torque, &m.saturated_fraction};
}
}  // namespace

std::size_t sample_record_doubles(int dimensions) {
  return 1 + kMetricDoubles + static_cast<std::size_t>(dimensions);
}

void pack_sample(const SampleResult& s, int dimensions, double* out) {
  FLGRIP_DEMAND(static_cast<int>(s.parameters.size()) == dimensions);
  *out++ = static_cast<double>(static_cast<int>(s.status));
  for (const Vec2* f : metric_fields(s.metrics)) {
    *out++ = (*f)[0];
    *out++ = (*f)[1];
  }
  std::copy(s.parameters.begin(), s.parameters.end(), out);
}

void unpack_sample(const double* in, int dimensions, SampleResult& s) {
  s.status = static_cast<sim::Status>(static_cast<int>(*in++));
  for (Vec2* f : metric_fields(s.metrics)) {
    (*f)[0] = *in++;
    (*f)[1] = *in++;
  }
  s.parameters.assign(in, in + dimensions);
}

namespace {
// One sample, its failure (if any) recorded under the lock.
sim::SimSummary run_sample(SampleResult& row, std::size_t i, sim::Simulator& simulator, const sim::Scenario& nominal,
                           const std::vector<UncertainParameter>& uncertain, const Design& design,
                           const CorrelatedParameters* correlated) {
  const sim::Scenario sc = sample_scenario(nominal, uncertain, design, i, &row.parameters, correlated);
  // A drawn parameter set the model rejects (e.g. a non-positive mass) is a failed sample.
  sim::SimSummary summary;
  try {
    sc.plant.validate("plant");
    summary = simulator.run(sc);
  } catch (const InputError& e) {
    summary.status = sim::Status::integrator_failure;
    summary.message = std::string("invalid sample: ") + e.what();
  }
  row.status = summary.status;
  row.metrics = summary.metrics;
  return summary;
}
}  // namespace

void run_campaign_range(Campaign& c, std::size_t first, std::size_t count, const sim::Scenario& nominal,
                        const sim::SimOptions& sim_options, const std::vector<UncertainParameter>& uncertain,
                        const CampaignOptions& options, void (*progress)(std::size_t, std::size_t),
                        const CorrelatedParameters* correlated) {
  const std::size_t n = options.samples;
  FLGRIP_DEMAND(c.samples.size() == n && first + count <= n);
  if (correlated != nullptr)  // validates the covariance once, before any thread starts
    MultivariateNormal(correlated->mean, correlated->covariance, correlated->source);
  const int dims = design_dimensions(uncertain, correlated);
  const Design design(options.design, n, dims, options.seed);
  for (std::size_t i = first; i < first + count; ++i) c.samples[i].parameters.resize(static_cast<std::size_t>(dims));
  std::atomic<std::size_t> done{first};
  std::mutex failures_mutex;
  c.threads_used = parallel_for(count, options.threads, sim_options, [&](std::size_t j, sim::Simulator& simulator) {
    const std::size_t i = first + j;
    const sim::SimSummary summary = run_sample(c.samples[i], i, simulator, nominal, uncertain, design, correlated);
    if (!summary.ok()) {
      const std::lock_guard<std::mutex> lock(failures_mutex);
      const std::string key(sim::to_string(summary.status));
      ++c.failure_reasons[key];
      ++c.failures;
      // The lowest index per status, whichever thread gets there first.
      if (!c.first_failure_index.count(key) || i < c.first_failure_index[key]) {
        c.first_failure_index[key] = i;
        c.first_failure_message[key] = summary.message;
      }
    }
    const std::size_t d = done.fetch_add(1) + 1;
    if (progress != nullptr) progress(d, n);
  });
}

void recount_failures(Campaign& c, const sim::Scenario& nominal, const sim::SimOptions& sim_options,
                      const std::vector<UncertainParameter>& uncertain, const CampaignOptions& options,
                      const CorrelatedParameters* correlated) {
  c.failures = 0;
  c.failure_reasons.clear();
  c.first_failure_index.clear();
  c.first_failure_message.clear();
  for (std::size_t i = 0; i < c.samples.size(); ++i) {
    if (c.samples[i].status == sim::Status::success) continue;
    const std::string key(sim::to_string(c.samples[i].status));
    ++c.failures;
    if (c.failure_reasons[key]++ == 0) c.first_failure_index[key] = i;
  }
  const Design design(options.design, options.samples, design_dimensions(uncertain, correlated), options.seed);
  sim::Simulator simulator(sim_options);
  for (const auto& [key, index] : c.first_failure_index) {
    SampleResult again = c.samples[index];
    c.first_failure_message[key] = run_sample(again, index, simulator, nominal, uncertain, design, correlated).message;
  }
}

Campaign run_campaign(const sim::Scenario& nominal, const sim::SimOptions& sim_options,
                      const std::vector<UncertainParameter>& uncertain, const CampaignOptions& options,
                      void (*progress)(std::size_t, std::size_t), const CorrelatedParameters* correlated) {
  options.validate("robustness");
  const auto start = std::chrono::steady_clock::now();
  Campaign c;
  c.samples.resize(options.samples);
  run_campaign_range(c, 0, options.samples, nominal, sim_options, uncertain, options, progress, correlated);
  c.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return c;
}

}  // namespace flgrip::robust
