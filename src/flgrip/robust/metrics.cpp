#include "flgrip/robust/metrics.hpp"

#include <algorithm>
#include <atomic>
#include <thread>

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

int parallel_for(std::size_t n, int threads, const sim::SimOptions& options,
                 const std::function<void(std::size_t, sim::Simulator&)>& body,
                 const volatile std::sig_atomic_t* stop) {
  int count = threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency());
  count = std::max(1, std::min<int>(count, static_cast<int>(std::max<std::size_t>(n, 1))));
  std::atomic<std::size_t> next{0};
  const auto worker = [&] {
    sim::Simulator simulator(options);
    while (stop == nullptr || *stop == 0) {
      const std::size_t i = next.fetch_add(1);
      if (i >= n) break;
      body(i, simulator);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < count; ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  return count;
}

}  // namespace flgrip::robust
