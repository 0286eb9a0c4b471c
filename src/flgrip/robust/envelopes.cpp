#include "flgrip/robust/envelopes.hpp"

#include <algorithm>

#include "flgrip/core/error.hpp"
#include "flgrip/core/statistics.hpp"
#include "flgrip/robust/metrics.hpp"

namespace flgrip::robust {

Envelopes time_envelopes(const sim::Scenario& nominal, const sim::SimOptions& sim_options,
                         const std::vector<UncertainParameter>& uncertain, const CampaignOptions& options,
                         std::size_t samples, int grid_points, const CorrelatedParameters* correlated,
                         const volatile std::sig_atomic_t* stop) {
  FLGRIP_DEMAND(grid_points >= 2 && samples <= options.samples);
  sim::SimOptions logged = sim_options;
  logged.output_dt = sim_options.t_end / (grid_points - 1);
  const Design design(options.design, options.samples, design_dimensions(uncertain, correlated), options.seed);
  // e[sample][point], joint by joint; NaN rows for failed samples.
  std::vector<std::vector<Vec2>> e(samples);
  parallel_for(samples, options.threads, logged, [&](std::size_t i, sim::Simulator& simulator) {
    DrawGuard guard;
    const sim::Scenario sc = sample_scenario(nominal, uncertain, design, i, nullptr, correlated, &guard);
    if (guard.rejected) return;  // a non-physical draw is not simulated
    sim::TrajectoryLog log;
    sim::SimSummary s;
    try {
      sc.plant.validate("plant");
      sc.controller.validate("controller");
      s = simulator.run(sc, &log);
    } catch (const InputError&) {
      s.status = sim::Status::integrator_failure;
    }
    if (!s.ok() || log.rows.size() < static_cast<std::size_t>(grid_points)) return;
    e[i].resize(static_cast<std::size_t>(grid_points));
    for (int k = 0; k < grid_points; ++k) e[i][static_cast<std::size_t>(k)] = log.rows[static_cast<std::size_t>(k)].e;
  }, stop);
  Envelopes out;
  for (const auto& row : e) out.samples_used += row.empty() ? 0 : 1;
  std::vector<double> column;
  for (int k = 0; k < grid_points; ++k) {
    out.t.push_back(logged.output_dt * k);
    Vec2 q05, q50, q95;
    for (int j = 0; j < 2; ++j) {
      column.clear();
      for (const auto& row : e)
        if (!row.empty()) column.push_back(row[static_cast<std::size_t>(k)][j]);
      if (column.empty()) {
        q05[j] = q50[j] = q95[j] = std::nan("");
        continue;
      }
      std::sort(column.begin(), column.end());
      q05[j] = sorted_quantile(column, 0.05);  // the empirical quantile rule (core/statistics.hpp)
      q50[j] = sorted_quantile(column, 0.5);
      q95[j] = sorted_quantile(column, 0.95);
    }
    out.p05.push_back(q05);
    out.p50.push_back(q50);
    out.p95.push_back(q95);
  }
  return out;
}

}  // namespace flgrip::robust
