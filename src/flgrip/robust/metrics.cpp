#include "flgrip/robust/metrics.hpp"

#include <memory>

#include "flgrip/core/parallel.hpp"
#include "flgrip/robust/campaign.hpp"

namespace flgrip::robust {

const std::vector<MetricColumn>& metric_columns() {
  static const std::vector<MetricColumn> columns = [] {
    std::vector<MetricColumn> c;
    for (int j = 0; j < 2; ++j) {
      const std::string n = std::to_string(j + 1);
      c.push_back({"max_abs_error" + n, [j](const sim::Metrics& m) { return m.max_abs_error[j]; }, 1e3, "mrad"});
      c.push_back({"rms_error" + n, [j](const sim::Metrics& m) { return m.rms_error[j]; }, 1e3, "mrad"});
      c.push_back({"final_error" + n, [j](const sim::Metrics& m) { return m.final_error[j]; }, 1e3, "mrad"});
      c.push_back({"peak_abs_torque" + n, [j](const sim::Metrics& m) { return m.peak_abs_torque[j]; }, 1e3, "mN m"});
      c.push_back({"saturated_fraction" + n, [j](const sim::Metrics& m) { return m.saturated_fraction[j]; }, 100.0, "%"});
    }
    return c;
  }();
  return columns;
}

std::vector<double> successful_values(const Campaign& c, const MetricColumn& column) {
  std::vector<double> v;
  v.reserve(c.samples.size());
  for (const SampleResult& s : c.samples)
    if (s.status == sim::Status::success) v.push_back(column.get(s.metrics));
  return v;
}

int parallel_for(std::size_t n, int threads, const sim::SimOptions& options,
                 const std::function<void(std::size_t, sim::Simulator&)>& body,
                 const volatile std::sig_atomic_t* stop) {
  // One Simulator per worker, built on first use by the worker's own thread.
  std::vector<std::unique_ptr<sim::Simulator>> simulators(static_cast<std::size_t>(worker_count(n, threads)));
  return flgrip::parallel_for(n, threads, [&](std::size_t i, int worker) {
    std::unique_ptr<sim::Simulator>& simulator = simulators[static_cast<std::size_t>(worker)];
    if (!simulator) simulator = std::make_unique<sim::Simulator>(options);
    body(i, *simulator);
  }, stop);
}

}  // namespace flgrip::robust
