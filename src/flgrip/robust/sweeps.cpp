#include "flgrip/robust/sweeps.hpp"

#include "flgrip/core/error.hpp"
#include "flgrip/robust/metrics.hpp"

namespace flgrip::robust {
namespace {

constexpr double kLow = 0.005, kHigh = 0.995;

void simulate_points(std::vector<SweepPoint>& points, const sim::Scenario& nominal, const sim::SimOptions& sim_options,
                     const std::vector<UncertainParameter>& uncertain, int threads,
                     const volatile std::sig_atomic_t* stop) {
  parallel_for(points.size(), threads, sim_options, [&](std::size_t i, sim::Simulator& simulator) {
    SweepPoint& p = points[i];
    sim::Scenario sc = nominal;
    for (std::size_t d = 0; d < uncertain.size(); ++d) set_scenario_parameter(sc, uncertain[d].name, p.values[d]);
    try {
      sc.plant.validate("plant");
      sc.controller.validate("controller");
      const sim::SimSummary s = simulator.run(sc);
      p.status = s.status;
      p.metrics = s.metrics;
    } catch (const InputError&) {
      p.status = sim::Status::integrator_failure;
    }
  }, stop);
}

}  // namespace

std::vector<SweepPoint> one_at_a_time(const sim::Scenario& nominal, const sim::SimOptions& sim_options,
                                      const std::vector<UncertainParameter>& uncertain, int points, int threads,
                                      const volatile std::sig_atomic_t* stop) {
  FLGRIP_DEMAND(points >= 2);
  std::vector<double> base;
  for (const UncertainParameter& p : uncertain) base.push_back(scenario_parameter(nominal, p.name));
  std::vector<SweepPoint> out;
  for (std::size_t d = 0; d < uncertain.size(); ++d)
    for (int k = 0; k < points; ++k) {
      SweepPoint p;
      p.parameter = d;
      p.u = kLow + (kHigh - kLow) * k / (points - 1);
      p.values = base;
      p.values[d] = uncertain[d].distribution.quantile(p.u);
      out.push_back(std::move(p));
    }
  simulate_points(out, nominal, sim_options, uncertain, threads, stop);
  return out;
}

std::vector<SweepPoint> corners(const sim::Scenario& nominal, const sim::SimOptions& sim_options,
                                const std::vector<UncertainParameter>& uncertain, int threads,
                                const volatile std::sig_atomic_t* stop) {
  FLGRIP_DEMAND(uncertain.size() <= 12);
  const std::size_t count = std::size_t{1} << uncertain.size();
  std::vector<SweepPoint> out(count);
  for (std::size_t c = 0; c < count; ++c) {
    out[c].values.resize(uncertain.size());
    for (std::size_t d = 0; d < uncertain.size(); ++d)
      out[c].values[d] = uncertain[d].distribution.quantile((c >> d) & 1U ? kHigh : kLow);
  }
  simulate_points(out, nominal, sim_options, uncertain, threads, stop);
  return out;
}

}  // namespace flgrip::robust
