#pragma once
// The two statistical rules every module shares: the empirical quantile and the Wilson interval.
//
// Empirical quantile: the p-quantile of a sample of n values is the order statistic X_(k) with
//   k = max(1, ceil(n p)),
// the left-continuous inverse of the empirical CDF (Hyndman & Fan 1996, definition 1). It is
// always one of the observed values (a torque peak that happened, not an interpolation between
// two), and it is the rank that the distribution-free order-statistic intervals of
// robust::quantile_order_statistics bracket. n p within a relative 1e-9 of an integer counts as
// that integer, so that the binary round-off of p does not move the rank: p = 0.07, n = 100 gives
// X_(7) although 0.07 * 100 evaluates to 7.000000000000001 in double. docs/robustness.md
// ("Empirical quantiles") lists the callers and the numbers this choice changed.
#include <cstddef>
#include <limits>
#include <span>
#include <string_view>
#include <vector>

namespace flgrip {

/// A closed interval [low, high] in the units of the statistic it brackets; NaN ends mean
/// "not available" (sample too small, no data).
struct Interval {
  double low = std::numeric_limits<double>::quiet_NaN();
  double high = std::numeric_limits<double>::quiet_NaN();
  /// True if both ends are numbers and low <= x <= high.
  bool contains(double x) const { return low <= x && x <= high; }
};

/// 1-based rank k = max(1, ceil(n p)) of the empirical p-quantile of n >= 1 values, clamped to
/// [1, n] (header comment: n p within a relative 1e-9 of an integer is that integer). Requires
/// n >= 1 and 0 <= p <= 1 (broken invariant otherwise).
std::size_t quantile_rank(std::size_t n, double p);

/// The empirical p-quantile X_(quantile_rank(n, p)) of an ascending, non-empty sample.
double sorted_quantile(std::span<const double> sorted, double p);

/// The empirical p-quantile of `values` (any order, non-empty): sorts the copy it takes.
double empirical_quantile(std::vector<double> values, double p);

/// Wilson score interval for a binomial proportion (Wilson 1927; Newcombe 1998 method 3) at the
/// two-sided `confidence` level, without continuity correction; the ends lie in [0, 1] and are
/// exactly 0 for 0 successes and exactly 1 for n successes. n = 0 gives NaN ends. Throws
/// InputError "<where>: successes = ...: ..." unless successes <= n, and "<where>: confidence =
/// ..." unless 0 < confidence < 1.
Interval wilson_interval(std::size_t successes, std::size_t n, double confidence = 0.95,
                         std::string_view where = "wilson_interval");

}  // namespace flgrip
