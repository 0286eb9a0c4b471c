#pragma once
// Summaries of Monte-Carlo samples: moments, empirical quantiles with distribution-free confidence
// intervals, tail expectation, binomial proportions, Sobol sensitivity indices and running-mean
// convergence. Pure numerics: no I/O, no global state; random resampling is keyed by a seed
// (CounterRng), so every result is reproducible.
//
// Conventions used throughout:
//   * order statistics X_(1) <= ... <= X_(n) are 1-based in formulas and comments, but every index
//     returned by this API is 0-based (X_(k) is sorted[k - 1]);
//   * the empirical p-quantile is flgrip's one rule (core/statistics.hpp): the order statistic
//     X_(k) with k = max(1, ceil(n p)), i.e. the left-continuous inverse of the empirical CDF
//     (Hyndman & Fan 1996, type 1); n p within 1e-9 (relative) of an integer counts as that
//     integer, so p = 0.95, n = 100 gives X_(95);
//   * bad arguments (non-finite values, p or confidence outside (0, 1), mismatched sizes) throw
//     InputError naming the function, the field and the rule; statistics that a sample is too
//     small to support are NaN, never an exception.
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "flgrip/core/statistics.hpp"

namespace flgrip::robust {

/// A closed interval [low, high]; NaN ends mean "not available" (core/statistics.hpp).
using flgrip::Interval;

/// Distribution-free and parametric summaries of a sample (the successful Monte-Carlo samples of
/// one metric), all in the units of the metric. With n = 0 every number is NaN and argmin =
/// argmax = 0; with n = 1, std and mean_ci95 are NaN.
struct SummaryStatistics {
  std::size_t n = 0;  ///< sample size
  double mean = std::numeric_limits<double>::quiet_NaN();  ///< arithmetic mean
  double std = std::numeric_limits<double>::quiet_NaN();   ///< standard deviation, divisor n - 1
  Interval mean_ci95;  ///< mean -+ t_{0.975, n-1} std / sqrt(n) (Student t, needs n >= 2)
  double min = std::numeric_limits<double>::quiet_NaN();  ///< smallest value
  double max = std::numeric_limits<double>::quiet_NaN();  ///< largest value
  std::size_t argmin = 0;  ///< index into the input of the first occurrence of min
  std::size_t argmax = 0;  ///< index into the input of the first occurrence of max
  double p50 = std::numeric_limits<double>::quiet_NaN();  ///< empirical median, X_(ceil(0.5 n))
  double p95 = std::numeric_limits<double>::quiet_NaN();  ///< X_(ceil(0.95 n))
  double p99 = std::numeric_limits<double>::quiet_NaN();  ///< X_(ceil(0.99 n))
  /// Distribution-free >= 95 % intervals [X_(l), X_(u)] for the true quantiles, from
  /// quantile_order_statistics(n, p); NaN ends when n is too small for 95 % coverage
  /// (n < 6 for p50, n < 59 for p95, n < 299 for p99).
  Interval p50_ci95, p95_ci95, p99_ci95;
  /// Expected shortfall of the upper tail: the mean of the order statistics X_(k) ... X_(n),
  /// k = ceil(0.95 n), i.e. of the values >= p95 (ties at p95 below rank k are not included).
  double cvar95 = std::numeric_limits<double>::quiet_NaN();
};

/// Summarizes `values` (any order, any size); throws InputError naming "values[i]" unless every
/// value is finite. O(n log n).
SummaryStatistics summarize(std::span<const double> values);

/// Wilson score interval for a binomial proportion: flgrip::wilson_interval (core/statistics.hpp),
/// its InputError naming "robust::wilson_interval".
inline Interval wilson_interval(std::size_t successes, std::size_t n, double confidence = 0.95) {
  return flgrip::wilson_interval(successes, n, confidence, "robust::wilson_interval");
}

/// The fraction of a sample above a threshold, with its 95 % Wilson interval.
struct Exceedance {
  std::size_t count = 0;  ///< number of values strictly greater than the threshold
  std::size_t n = 0;      ///< sample size
  double probability = std::numeric_limits<double>::quiet_NaN();  ///< count / n (NaN if n = 0)
  Interval ci95;  ///< wilson_interval(count, n, 0.95)
};

/// P(value > threshold) with its Wilson interval. Throws InputError unless every value is finite
/// and the threshold is not NaN (+-infinity is allowed).
Exceedance exceedance(std::span<const double> values, double threshold);

/// Indices (0-based, into the sorted sample) of the order statistics [X_(l), X_(u)] that bracket
/// the p-quantile with at least `confidence` coverage for any continuous distribution:
/// P(X_(l) <= xi_p < X_(u)) = F(u - 1) - F(l - 1) with F the binomial(n, p) CDF (l, u 1-based).
/// The pair is the classical equal-tail one (Conover 1999, sec. 3.2): l the largest rank with
/// P(K < l) <= alpha / 2 and u the smallest with P(K >= u) <= alpha / 2, alpha = 1 - confidence,
/// K ~ binomial(n, p); e.g. (X_(40), X_(61)) for the median of n = 100. When one tail cannot be
/// held below alpha / 2 even by X_(1) or X_(n) (n small against p), that end is the extreme order
/// statistic and the other end is the tightest reaching `confidence`. Returns nullopt if no pair
/// exists, i.e. if 1 - p^n - (1 - p)^n < confidence. Throws InputError unless 0 < p < 1 and
/// 0 < confidence < 1.
/// Tail probabilities below ~1e-30 are treated as zero (cost O(sqrt(n)) CDF evaluations).
std::optional<std::pair<std::size_t, std::size_t>> quantile_order_statistics(
    std::size_t n, double p, double confidence = 0.95);

/// Sobol sensitivity indices of one model output, one entry per input, with bootstrap intervals.
struct SobolIndices {
  std::vector<double> first;          ///< first-order indices S_i (dimensionless)
  std::vector<double> total;          ///< total-effect indices T_i (dimensionless)
  std::vector<Interval> first_ci95;   ///< bootstrap percentile 95 % intervals of S_i
  std::vector<Interval> total_ci95;   ///< bootstrap percentile 95 % intervals of T_i
  double variance = std::numeric_limits<double>::quiet_NaN();  ///< V, output units squared
};

/// First-order and total Sobol indices from Saltelli's scheme: f_A, f_B (N values each, the model
/// at the rows of two independent sample matrices A and B) and f_AB[i] (N values, the model at
/// matrix A with column i taken from B). First order by Saltelli (2010, Table 2 (b)),
/// S_i = mean((f_B - f0) (f_AB_i - f_A)) / V, total by Jansen (1999),
/// T_i = mean((f_A - f_AB_i)^2) / (2 V), with f0 and V the mean and variance (divisor 2N - 1) of
/// f_A and f_B pooled. Centring f_B by f0 does not change the expectation (E[f_AB_i - f_A] = 0) but
/// removes the f0^2 term from the estimator's variance, which matters for metrics whose mean is
/// large against their spread. 95 % intervals are bootstrap percentile intervals over the N rows
/// with `bootstrap` resamples; resample b draws its rows from CounterRng(seed, b), so results are
/// reproducible and independent of threads. V = 0 gives NaN indices; bootstrap = 0 gives NaN
/// intervals. Throws InputError unless N >= 2, all sizes match, all values are finite and
/// bootstrap >= 0.
SobolIndices sobol_indices(std::span<const double> fA, std::span<const double> fB,
                           const std::vector<std::vector<double>>& fAB, std::uint64_t seed = 1,
                           int bootstrap = 300);

/// The running mean of the first n values and its 95 % half-width t_{0.975, n-1} s / sqrt(n).
struct ConvergencePoint {
  std::size_t n = 0;  ///< number of leading values used
  double mean = std::numeric_limits<double>::quiet_NaN();  ///< their mean
  double half_width95 = std::numeric_limits<double>::quiet_NaN();  ///< NaN for n = 1
};

/// Running mean with its 95 % half-width at n = 10, 20, 50, 100, 200, 500, ... (1-2-5 steps) up to
/// the sample size, plus the full sample as a last point if its size is not on that grid (so a
/// sample of 1 to 9 values gives one point). Values are taken in input order, for convergence
/// plots. Throws InputError naming "values[i]" unless every value is finite. O(n).
std::vector<ConvergencePoint> convergence(std::span<const double> values);

}  // namespace flgrip::robust
