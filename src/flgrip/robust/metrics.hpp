#pragma once
// The per-sample metrics a robustness study reports, one column per metric and joint, and a
// parallel loop over samples with one Simulator per thread.
#include <cstddef>
#include <csignal>
#include <functional>
#include <string>
#include <vector>

#include "flgrip/sim/result.hpp"
#include "flgrip/sim/simulate.hpp"

namespace flgrip::robust {

/// One reported metric of one joint, e.g. "max_abs_error1" [SI], with the unit people read it in.
struct MetricColumn {
  std::string name;
  std::function<double(const sim::Metrics&)> get;
  double display_scale;      ///< SI value times this is shown in display_unit
  const char* display_unit;
};

/// max_abs_error, rms_error, final_error, peak_abs_torque, saturated_fraction for joints 1, 2.
const std::vector<MetricColumn>& metric_columns();

struct Campaign;
/// The values of `column` over the successful samples of `c`, in sample order (what every
/// statistic and spec of a campaign is computed on).
std::vector<double> successful_values(const Campaign& c, const MetricColumn& column);

/// Calls body(i, simulator) for i in [0, n) on `threads` threads (0 = all cores) by
/// flgrip::parallel_for (core/parallel.hpp: a static partition of the indices, the lowest failed
/// index's exception rethrown), each worker with its own Simulator built from `options`; `body`
/// must write its result at index i. Returns the number of threads used. When `stop` is given and
/// becomes non-zero (a signal handler's flag), no further index is started: the caller must then
/// treat the results as incomplete.
int parallel_for(std::size_t n, int threads, const sim::SimOptions& options,
                 const std::function<void(std::size_t, sim::Simulator&)>& body,
                 const volatile std::sig_atomic_t* stop = nullptr);

}  // namespace flgrip::robust
