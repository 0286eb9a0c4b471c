#include "flgrip/robust/campaign.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <mutex>

#include "flgrip/core/error.hpp"
#include "flgrip/core/random.hpp"
#include "flgrip/robust/metrics.hpp"
#include "flgrip/sim/simulate.hpp"

namespace flgrip::robust {

const std::vector<std::string>& uncertain_parameter_names() {
  static const std::vector<std::string> names = sim::quantity_names(sim::kUncertain);
  return names;
}

namespace {
const sim::Quantity& known(std::string_view name) {
  const sim::Quantity* q = sim::find_quantity(name);
  FLGRIP_DEMAND(q != nullptr && "unknown quantity");
  return *q;
}
}  // namespace

double& plant_parameter(model::Parameters& p, std::string_view name) {
  const sim::Quantity& q = known(name);
  FLGRIP_DEMAND(q.parameter != nullptr && "not a plant parameter");
  return q.parameter(p);
}

double scenario_parameter(const sim::Scenario& sc, std::string_view name) { return known(name).get(sc); }

void set_scenario_parameter(sim::Scenario& sc, std::string_view name, double value) { known(name).set(sc, value); }

void CampaignOptions::validate(std::string_view where) const {
  require(samples >= 1 && samples <= 100000000, where, "samples", static_cast<double>(samples),
          "must be an integer in [1, 1e8]");
  require(threads >= 0 && threads <= 1024, where, "threads", threads, "must be an integer in [0, 1024]");
}

std::string_view to_string(NonPhysical policy) { return enum_name(kNonPhysicalNames, policy, "unknown"); }

NonPhysical parse_non_physical(std::string_view text, std::string_view where) {
  return parse_enum(kNonPhysicalNames, text, where, "");
}

PhysicalRange physical_range(std::string_view name) { return known(name).range; }

int design_dimensions(const std::vector<UncertainParameter>& uncertain, const CorrelatedParameters* correlated) {
  return static_cast<int>(uncertain.size() + (correlated != nullptr ? correlated->names.size() : 0));
}

namespace {
// Redraws of the resample policy: stream (parameter d, attempt r) of a generator keyed by the
// design seed and the sample index, apart from the design's own streams.
constexpr std::uint64_t kResampleTag = 0x7e5a3b1e0f1c2d4bULL;
constexpr int kMaxResamples = 1000;

CounterRng resample_rng(const Design& design, std::size_t index, std::size_t d) {
  return CounterRng(mix64(design.seed() ^ kResampleTag) ^ mix64(index), d);
}

// The value truncate puts in place of a non-physical one: the bound itself when it is physical,
// else 1e-3 of the distribution's centre (the nominal value for the relative forms).
double truncation_value(const PhysicalRange& range, double centre) {
  if (!range.strict) return range.lower;
  const double v = range.lower + 1e-3 * std::abs(centre - range.lower);
  return v > range.lower ? v : std::nextafter(range.lower, kInf);
}

double centre(const Distribution& d) {
  return d.kind == DistributionKind::uniform ? 0.5 * (d.a + d.b) : d.a;
}

void note(DrawGuard* guard, std::string_view name, double value, const PhysicalRange& range) {
  if (guard != nullptr && guard->message.empty())
    guard->message = std::string(name) + " = " + format_number(value) + ": " + range.rule();
}
}  // namespace

sim::Scenario sample_scenario(const sim::Scenario& nominal, const std::vector<UncertainParameter>& uncertain,
                              const Design& design, std::size_t index, std::vector<double>* drawn,
                              const CorrelatedParameters* correlated, DrawGuard* guard) {
  sim::Scenario sc = nominal;
  double u[32];
  const std::size_t k = uncertain.size(), dims = static_cast<std::size_t>(design_dimensions(uncertain, correlated));
  FLGRIP_DEMAND(dims <= 32);
  design.point(index, std::span<double>(u, dims));
  DrawGuard local;
  DrawGuard& g = guard != nullptr ? *guard : local;
  g = DrawGuard{};
  for (std::size_t d = 0; d < k; ++d) {
    const UncertainParameter& p = uncertain[d];
    const PhysicalRange range = physical_range(p.name);
    double value = p.distribution.quantile(u[d]);
    if (!range.contains(value)) {
      note(&g, p.name, value, range);
      switch (p.non_physical) {
        case NonPhysical::reject: g.rejected = true; break;
        case NonPhysical::truncate:
          value = truncation_value(range, centre(p.distribution));
          g.truncated = true;
          break;
        case NonPhysical::resample: {
          g.resampled = true;
          const CounterRng rng = resample_rng(design, index, d);
          for (int r = 0; r < kMaxResamples && !range.contains(value); ++r)
            value = p.distribution.quantile(rng.uniform(static_cast<std::uint64_t>(r)));
          if (!range.contains(value)) g.rejected = true;  // no physical draw in kMaxResamples
          break;
        }
      }
    }
    set_scenario_parameter(sc, p.name, value);
    if (drawn != nullptr) (*drawn)[d] = value;
  }
  // Each sample measures with its own noise realisation, keyed by (design seed, index).
  sc.controller.digital.noise_seed = mix64(design.seed() ^ mix64(index + 0x5bd1e995ULL));
  if (correlated != nullptr && !correlated->names.empty()) {
    const MultivariateNormal mvn(correlated->mean, correlated->covariance, "correlated parameters");
    const std::size_t m = correlated->names.size();
    Eigen::VectorXd x = mvn.sample(std::span<const double>(u + k, m));
    // The first component outside its physical range, or -1.
    const auto offending = [&](const Eigen::VectorXd& v) {
      for (std::size_t d = 0; d < m; ++d)
        if (!physical_range(correlated->names[d]).contains(v[static_cast<Eigen::Index>(d)])) return static_cast<int>(d);
      return -1;
    };
    if (const int bad = offending(x); bad >= 0) {
      note(&g, correlated->names[static_cast<std::size_t>(bad)], x[bad], physical_range(correlated->names[static_cast<std::size_t>(bad)]));
      switch (correlated->non_physical) {
        case NonPhysical::reject: g.rejected = true; break;
        case NonPhysical::truncate:
          g.truncated = true;
          for (std::size_t d = 0; d < m; ++d) {
            const PhysicalRange range = physical_range(correlated->names[d]);
            const auto e = static_cast<Eigen::Index>(d);
            if (!range.contains(x[e])) x[e] = truncation_value(range, correlated->mean[e]);
          }
          break;
        case NonPhysical::resample: {
          // The whole vector is redrawn, so the accepted draws follow the joint normal
          // conditioned on the physical region (correlations kept).
          g.resampled = true;
          double z[32];
          for (int r = 0; r < kMaxResamples && offending(x) >= 0; ++r) {
            for (std::size_t d = 0; d < m; ++d)
              z[d] = resample_rng(design, index, k + d).uniform(static_cast<std::uint64_t>(r));
            x = mvn.sample(std::span<const double>(z, m));
          }
          if (offending(x) >= 0) g.rejected = true;
          break;
        }
      }
    }
    for (std::size_t d = 0; d < m; ++d) {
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
                           const CorrelatedParameters* correlated, DrawGuard& guard) {
  const sim::Scenario sc = sample_scenario(nominal, uncertain, design, i, &row.parameters, correlated, &guard);
  // A drawn parameter set outside the physical ranges, or one the model or controller rejects,
  // is a failed sample and is not simulated.
  sim::SimSummary summary;
  if (guard.rejected) {
    summary.status = sim::Status::non_physical;
    summary.message = "non-physical parameter: " + guard.message;
  } else {
    try {
      sc.plant.validate("plant");
      sc.controller.validate("controller");
      summary = simulator.run(sc);
    } catch (const InputError& e) {
      summary.status = sim::Status::non_physical;
      summary.message = std::string("non-physical parameter: ") + e.what();
    }
  }
  row.status = summary.status;
  row.metrics = summary.metrics;
  return summary;
}

void count_guard(NonPhysicalCounts& counts, const DrawGuard& guard) {
  counts.rejected += guard.rejected ? 1 : 0;
  counts.resampled += guard.resampled && !guard.rejected ? 1 : 0;
  counts.truncated += guard.truncated && !guard.rejected ? 1 : 0;
}

NonPhysical policy_of(const std::vector<UncertainParameter>& uncertain, const CorrelatedParameters* correlated) {
  if (!uncertain.empty()) return uncertain.front().non_physical;
  return correlated != nullptr ? correlated->non_physical : NonPhysical::reject;
}
}  // namespace

void run_campaign_range(Campaign& c, std::size_t first, std::size_t count, const sim::Scenario& nominal,
                        const sim::SimOptions& sim_options, const std::vector<UncertainParameter>& uncertain,
                        const CampaignOptions& options, void (*progress)(std::size_t, std::size_t),
                        const CorrelatedParameters* correlated, const volatile std::sig_atomic_t* stop) {
  const std::size_t n = options.samples;
  FLGRIP_DEMAND(c.samples.size() == n && first + count <= n);
  if (correlated != nullptr)  // validates the covariance once, before any thread starts
    MultivariateNormal(correlated->mean, correlated->covariance, correlated->source);
  const int dims = design_dimensions(uncertain, correlated);
  const Design design(options.design, n, dims, options.seed);
  c.non_physical.policy = policy_of(uncertain, correlated);
  for (std::size_t i = first; i < first + count; ++i) c.samples[i].parameters.resize(static_cast<std::size_t>(dims));
  std::atomic<std::size_t> done{first};
  std::mutex failures_mutex;
  c.threads_used = parallel_for(count, options.threads, sim_options, [&](std::size_t j, sim::Simulator& simulator) {
    const std::size_t i = first + j;
    DrawGuard guard;
    const sim::SimSummary summary = run_sample(c.samples[i], i, simulator, nominal, uncertain, design, correlated, guard);
    if (guard.rejected || guard.resampled || guard.truncated) {
      const std::lock_guard<std::mutex> lock(failures_mutex);
      count_guard(c.non_physical, guard);
    }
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
  }, stop);
}

void recount_failures(Campaign& c, const sim::Scenario& nominal, const sim::SimOptions& sim_options,
                      const std::vector<UncertainParameter>& uncertain, const CampaignOptions& options,
                      const CorrelatedParameters* correlated) {
  c.failures = 0;
  c.failure_reasons.clear();
  c.first_failure_index.clear();
  c.first_failure_message.clear();
  c.non_physical = NonPhysicalCounts{};
  c.non_physical.policy = policy_of(uncertain, correlated);
  for (std::size_t i = 0; i < c.samples.size(); ++i) {
    if (c.samples[i].status == sim::Status::success) continue;
    const std::string key(sim::to_string(c.samples[i].status));
    ++c.failures;
    if (c.failure_reasons[key]++ == 0) c.first_failure_index[key] = i;
  }
  const Design design(options.design, options.samples, design_dimensions(uncertain, correlated), options.seed);
  // What the non-physical policy did, from the draws alone (cheap: no simulation).
  std::vector<double> drawn(static_cast<std::size_t>(design_dimensions(uncertain, correlated)));
  for (std::size_t i = 0; i < c.samples.size(); ++i) {
    DrawGuard guard;
    sample_scenario(nominal, uncertain, design, i, &drawn, correlated, &guard);
    count_guard(c.non_physical, guard);
  }
  sim::Simulator simulator(sim_options);
  for (const auto& [key, index] : c.first_failure_index) {
    SampleResult again = c.samples[index];
    DrawGuard guard;
    c.first_failure_message[key] = run_sample(again, index, simulator, nominal, uncertain, design, correlated, guard).message;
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
