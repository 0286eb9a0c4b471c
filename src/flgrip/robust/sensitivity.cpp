#include "flgrip/robust/sensitivity.hpp"

#include <chrono>

#include "flgrip/core/error.hpp"
#include "flgrip/robust/metrics.hpp"

namespace flgrip::robust {

void SensitivityOptions::validate(std::string_view where) const {
  require(base_samples >= 10 && base_samples <= 10000000, where, "sensitivity_samples",
          static_cast<double>(base_samples), "must be an integer in [10, 1e7]");
  require(bootstrap >= 0 && bootstrap <= 100000, where, "bootstrap", bootstrap, "must be in [0, 1e5]");
}

SensitivityResult sobol_sensitivity(const sim::Scenario& nominal, const sim::SimOptions& sim_options,
                                    const std::vector<UncertainParameter>& uncertain,
                                    const SensitivityOptions& options) {
  options.validate("robustness");
  const auto start = std::chrono::steady_clock::now();
  const std::size_t k = uncertain.size(), n = options.base_samples, variants = k + 2;
  FLGRIP_DEMAND(k >= 1 && k <= 8);
  const Design design(options.design, n, static_cast<int>(2 * k), options.seed);
  SensitivityResult r;
  for (const UncertainParameter& p : uncertain) r.parameters.push_back(p.name);
  r.base_samples = n;
  r.simulations = n * variants;
  // Job j = row i, variant v: v = 0 is A, v = 1 is B, v = 2 + c is A with column c from B.
  std::vector<sim::Metrics> metrics(r.simulations);
  std::vector<char> ok(r.simulations, 0);
  r.threads_used = parallel_for(r.simulations, options.threads, sim_options, [&](std::size_t job, sim::Simulator& simulator) {
    const std::size_t i = job / variants, v = job % variants;
    double u[16];
    design.point(i, std::span<double>(u, 2 * k));
    sim::Scenario sc = nominal;
    for (std::size_t c = 0; c < k; ++c) {
      const bool from_b = v == 1 || v == 2 + c;
      set_scenario_parameter(sc, uncertain[c].name, uncertain[c].distribution.quantile(u[from_b ? k + c : c]));
    }
    try {
      sc.plant.validate("plant");
      sc.controller.validate("controller");
      const sim::SimSummary s = simulator.run(sc);
      metrics[job] = s.metrics;
      ok[job] = s.ok();
    } catch (const InputError&) {
      ok[job] = 0;
    }
  }, options.stop);
  if (options.stop != nullptr && *options.stop != 0) return r;  // interrupted: no indices (the caller discards r)
  std::vector<std::size_t> rows;
  for (std::size_t i = 0; i < n; ++i) {
    bool all = true;
    for (std::size_t v = 0; v < variants; ++v) all = all && ok[i * variants + v];
    if (all) rows.push_back(i);
  }
  r.rows_used = rows.size();
  r.failed_rows = n - rows.size();
  for (const MetricColumn& m : metric_columns()) {
    std::vector<double> fA, fB;
    std::vector<std::vector<double>> fAB(k);
    for (std::size_t i : rows) {
      fA.push_back(m.get(metrics[i * variants]));
      fB.push_back(m.get(metrics[i * variants + 1]));
      for (std::size_t c = 0; c < k; ++c) fAB[c].push_back(m.get(metrics[i * variants + 2 + c]));
    }
    r.metrics.emplace_back(m.name, sobol_indices(fA, fB, fAB, options.seed, options.bootstrap));
  }
  r.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

}  // namespace flgrip::robust
