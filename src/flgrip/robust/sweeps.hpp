#pragma once
// Deterministic explorations of the uncertainty box: one-at-a-time sweeps (each parameter over
// its distribution's quantiles, the others at nominal) and the worst-case corner search (all 2^k
// combinations of each parameter's low and high end).
#include <csignal>
#include <vector>

#include "flgrip/robust/campaign.hpp"

namespace flgrip::robust {

struct SweepPoint {
  std::size_t parameter = 0;  ///< index into the uncertain parameters (corners: unused)
  double u = 0.0;             ///< quantile level of the swept parameter
  std::vector<double> values; ///< every uncertain parameter's value at this point
  sim::Status status = sim::Status::success;
  sim::Metrics metrics;
};

/// Each parameter at `points` quantile levels evenly spaced in [0.005, 0.995] (the others at the
/// plant's nominal value), in parameter-major order.
std::vector<SweepPoint> one_at_a_time(const sim::Scenario& nominal, const sim::SimOptions& sim_options,
                                      const std::vector<UncertainParameter>& uncertain, int points, int threads,
                                      const volatile std::sig_atomic_t* stop = nullptr);

/// The 2^k corners of the box [F^-1(0.005), F^-1(0.995)]^k (the ends of a uniform or truncated
/// range, or 99 % of a normal's mass); corner c has parameter i high when bit i of c is set.
/// Requires k <= 12. Both stop early (points left unsimulated) once `stop` is non-zero.
std::vector<SweepPoint> corners(const sim::Scenario& nominal, const sim::SimOptions& sim_options,
                                const std::vector<UncertainParameter>& uncertain, int threads,
                                const volatile std::sig_atomic_t* stop = nullptr);

}  // namespace flgrip::robust
