#include "flgrip/robust/statistics.hpp"

#include <algorithm>
#include <boost/math/distributions/binomial.hpp>
#include <boost/math/distributions/students_t.hpp>
#include <cmath>
#include <numeric>
#include <string>

#include "flgrip/core/error.hpp"
#include "flgrip/core/random.hpp"

namespace flgrip::robust {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void require_finite(std::span<const double> values, std::string_view where,
                    std::string_view name) {
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      require(false, where, std::string(name) + "[" + std::to_string(i) + "]", values[i],
              "must be finite");
    }
  }
}

void require_probability(double x, std::string_view where, std::string_view field) {
  require(x > 0.0 && x < 1.0, where, field, x, "must lie in the open interval (0, 1)");
}

Interval order_statistic_interval(const std::vector<double>& sorted, double p) {
  const auto ranks = quantile_order_statistics(sorted.size(), p, 0.95);
  if (!ranks) return {};
  return {sorted[ranks->first], sorted[ranks->second]};
}

/// t_{(1 + confidence) / 2, dof}.
double student_quantile(double dof, double confidence) {
  return boost::math::quantile(boost::math::students_t(dof), 0.5 * (1.0 + confidence));
}

/// Mean and sample variance (divisor n - 1) by Welford's update, stable for large offsets.
struct RunningMoments {
  std::size_t n = 0;
  double mean = 0.0, m2 = 0.0;
  void add(double x) {
    ++n;
    const double delta = x - mean;
    mean += delta / static_cast<double>(n);
    m2 += delta * (x - mean);
  }
  double variance() const { return n >= 2 ? m2 / static_cast<double>(n - 1) : kNaN; }
};

/// Sobol estimators on the rows `rows` of the inputs (identity rows when empty).
struct SobolEstimate {
  std::vector<double> first, total;
  double variance = kNaN;
};

SobolEstimate estimate_sobol(std::span<const double> fA, std::span<const double> fB,
                             const std::vector<std::vector<double>>& fAB,
                             const std::vector<std::size_t>& rows) {
  const std::size_t N = rows.empty() ? fA.size() : rows.size();
  auto row = [&](std::size_t j) { return rows.empty() ? j : rows[j]; };
  RunningMoments pooled;
  for (std::size_t j = 0; j < N; ++j) {
    pooled.add(fA[row(j)]);
    pooled.add(fB[row(j)]);
  }
  SobolEstimate out;
  out.variance = pooled.variance();
  const std::size_t k = fAB.size();
  out.first.assign(k, kNaN);
  out.total.assign(k, kNaN);
  if (!(out.variance > 0.0)) return out;
  const double f0 = pooled.mean;
  for (std::size_t i = 0; i < k; ++i) {
    double s = 0.0, t = 0.0;
    for (std::size_t j = 0; j < N; ++j) {
      const std::size_t r = row(j);
      const double d = fAB[i][r] - fA[r];
      s += (fB[r] - f0) * d;  // Saltelli (2010) first order, f_B centred (see header)
      t += d * d;             // Jansen (1999) total effect
    }
    out.first[i] = s / static_cast<double>(N) / out.variance;
    out.total[i] = t / static_cast<double>(N) / (2.0 * out.variance);
  }
  return out;
}

/// Percentile interval [q_0.025, q_0.975] of the finite bootstrap replicates (type-1 quantiles).
Interval percentile_interval(std::vector<double> replicates) {
  std::erase_if(replicates, [](double x) { return !std::isfinite(x); });
  if (replicates.empty()) return {};
  std::sort(replicates.begin(), replicates.end());
  return {sorted_quantile(replicates, 0.025), sorted_quantile(replicates, 0.975)};
}

}  // namespace

SummaryStatistics summarize(std::span<const double> values) {
  require_finite(values, "robust::summarize", "values");
  SummaryStatistics s;
  s.n = values.size();
  if (s.n == 0) return s;

  RunningMoments moments;
  for (double x : values) moments.add(x);
  s.mean = moments.mean;
  s.std = std::sqrt(moments.variance());
  if (s.n >= 2) {
    const double half = student_quantile(static_cast<double>(s.n - 1), 0.95) * s.std /
                        std::sqrt(static_cast<double>(s.n));
    s.mean_ci95 = {s.mean - half, s.mean + half};
  }

  const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
  s.argmin = static_cast<std::size_t>(lo - values.begin());
  // minmax_element returns the last maximum; the header promises the first.
  s.argmax = static_cast<std::size_t>(std::max_element(values.begin(), values.end()) -
                                      values.begin());
  s.min = *lo;
  s.max = *hi;

  std::vector<double> sorted(values.begin(), values.end());
  std::sort(sorted.begin(), sorted.end());
  s.p50 = sorted_quantile(sorted, 0.50);
  s.p95 = sorted_quantile(sorted, 0.95);
  s.p99 = sorted_quantile(sorted, 0.99);
  s.p50_ci95 = order_statistic_interval(sorted, 0.50);
  s.p95_ci95 = order_statistic_interval(sorted, 0.95);
  s.p99_ci95 = order_statistic_interval(sorted, 0.99);

  const std::size_t k = quantile_rank(s.n, 0.95);
  double tail = 0.0;
  for (std::size_t j = k - 1; j < s.n; ++j) tail += sorted[j];
  s.cvar95 = tail / static_cast<double>(s.n - k + 1);
  return s;
}

Exceedance exceedance(std::span<const double> values, double threshold) {
  constexpr std::string_view kWhere = "robust::exceedance";
  require_finite(values, kWhere, "values");
  require(!std::isnan(threshold), kWhere, "threshold", threshold, "must not be NaN");
  Exceedance e;
  e.n = values.size();
  e.count = static_cast<std::size_t>(
      std::count_if(values.begin(), values.end(), [&](double x) { return x > threshold; }));
  if (e.n > 0) e.probability = static_cast<double>(e.count) / static_cast<double>(e.n);
  e.ci95 = wilson_interval(e.count, e.n, 0.95);
  return e;
}

std::optional<std::pair<std::size_t, std::size_t>> quantile_order_statistics(
    std::size_t n, double p, double confidence) {
  constexpr std::string_view kWhere = "robust::quantile_order_statistics";
  require_probability(p, kWhere, "p");
  require_probability(confidence, kWhere, "confidence");
  if (n < 2) return std::nullopt;

  // K = #{X_j <= xi_p} ~ binomial(n, p); P(X_(l) <= xi_p < X_(u)) = P(l <= K <= u - 1)
  // = F(u - 1) - F(l - 1) (David & Nagaraja, Order Statistics, sec. 7.1; Conover 1999, sec. 3.2).
  // F is tabulated on a window of +-12 sigma around n p; outside it F is 0 or 1 to ~1e-30.
  const double nn = static_cast<double>(n);
  const double sigma = std::sqrt(nn * p * (1.0 - p));
  const double window_lo = std::floor(nn * p - 12.0 * sigma - 2.0);
  const double window_hi = std::ceil(nn * p + 12.0 * sigma + 2.0);
  const std::size_t j_lo = window_lo <= 0.0 ? 0 : static_cast<std::size_t>(window_lo);
  const std::size_t j_hi = window_hi >= nn ? n : static_cast<std::size_t>(window_hi);
  const boost::math::binomial binomial(nn, p);
  std::vector<double> table(j_hi - j_lo + 1);
  for (std::size_t j = j_lo; j <= j_hi; ++j) {
    table[j - j_lo] = j >= n ? 1.0 : boost::math::cdf(binomial, static_cast<double>(j));
  }
  auto F = [&](std::size_t j) {  // binomial CDF at j (j >= 0)
    if (j < j_lo) return 0.0;
    if (j > j_hi) return 1.0;
    return table[j - j_lo];
  };

  // Equal tails (Conover 1999, sec. 3.2): l the largest rank with P(K < l) <= alpha / 2, u the
  // smallest with P(K >= u) <= alpha / 2, so the coverage is at least 1 - alpha. When one tail
  // cannot be held (n small against p), that end goes to the extreme order statistic and the
  // other end takes the rest of the budget.
  const double half_alpha = 0.5 * (1.0 - confidence);
  std::optional<std::size_t> l_fit, u_fit;  // 1-based ranks
  // F below the window is ~0, so the largest fitting l is inside it.
  for (std::size_t j = j_lo; j < n && F(j) <= half_alpha; ++j) l_fit = j + 1;
  for (std::size_t j = j_hi < n ? j_hi : n - 1;; --j) {  // u - 1 = smallest j with F(j) >= 1 - a/2
    if (1.0 - F(j) <= half_alpha) u_fit = j + 1; else break;
    if (j == 0) break;
  }
  std::size_t l = 1, u = n;
  if (l_fit && u_fit) {
    l = *l_fit;
    u = *u_fit;
  } else if (u_fit) {  // lower tail too heavy even at X_(1): l = 1, u as small as coverage allows
    while (u > l + 1 && F(u - 2) - F(0) >= confidence) --u;
  } else if (l_fit) {  // upper tail too heavy even at X_(n): u = n, l as large as coverage allows
    while (l + 1 < u && F(n - 1) - F(l) >= confidence) ++l;
  }
  if (F(u - 1) - F(l - 1) < confidence) return std::nullopt;
  return std::pair{l - 1, u - 1};
}

SobolIndices sobol_indices(std::span<const double> fA, std::span<const double> fB,
                           const std::vector<std::vector<double>>& fAB, std::uint64_t seed,
                           int bootstrap) {
  constexpr std::string_view kWhere = "robust::sobol_indices";
  const std::size_t N = fA.size();
  require(N >= 2, kWhere, "fA.size()", static_cast<double>(N), "must be at least 2");
  require(fB.size() == N, kWhere, "fB.size()", static_cast<double>(fB.size()),
          "must equal fA.size() = " + format_number(static_cast<double>(N)));
  require(bootstrap >= 0, kWhere, "bootstrap", bootstrap, "must be non-negative");
  require_finite(fA, kWhere, "fA");
  require_finite(fB, kWhere, "fB");
  for (std::size_t i = 0; i < fAB.size(); ++i) {
    const std::string name = "fAB[" + std::to_string(i) + "]";
    require(fAB[i].size() == N, kWhere, name + ".size()", static_cast<double>(fAB[i].size()),
            "must equal fA.size() = " + format_number(static_cast<double>(N)));
    require_finite(fAB[i], kWhere, name);
  }

  const SobolEstimate point = estimate_sobol(fA, fB, fAB, {});
  SobolIndices out;
  out.first = point.first;
  out.total = point.total;
  out.variance = point.variance;
  const std::size_t k = fAB.size();
  out.first_ci95.assign(k, Interval{});
  out.total_ci95.assign(k, Interval{});
  if (bootstrap == 0) return out;

  std::vector<std::vector<double>> first(k), total(k);
  std::vector<std::size_t> rows(N);
  for (int b = 0; b < bootstrap; ++b) {
    const CounterRng rng(seed, static_cast<std::uint64_t>(b));
    for (std::size_t j = 0; j < N; ++j) {
      // floor(u N) with u in (0, 1): uniform rows, bias ~ N / 2^53.
      rows[j] = std::min(N - 1, static_cast<std::size_t>(rng.uniform(j) * static_cast<double>(N)));
    }
    const SobolEstimate e = estimate_sobol(fA, fB, fAB, rows);
    for (std::size_t i = 0; i < k; ++i) {
      first[i].push_back(e.first[i]);
      total[i].push_back(e.total[i]);
    }
  }
  for (std::size_t i = 0; i < k; ++i) {
    out.first_ci95[i] = percentile_interval(std::move(first[i]));
    out.total_ci95[i] = percentile_interval(std::move(total[i]));
  }
  return out;
}

std::vector<ConvergencePoint> convergence(std::span<const double> values) {
  require_finite(values, "robust::convergence", "values");
  std::vector<ConvergencePoint> points;
  const std::size_t n = values.size();
  RunningMoments moments;
  auto record = [&] {
    ConvergencePoint c;
    c.n = moments.n;
    c.mean = moments.mean;
    if (moments.n >= 2) {
      c.half_width95 = student_quantile(static_cast<double>(moments.n - 1), 0.95) *
                       std::sqrt(moments.variance() / static_cast<double>(moments.n));
    }
    points.push_back(c);
  };
  constexpr std::size_t kSteps[] = {1, 2, 5};
  std::size_t decade = 10, step = 0;
  std::size_t next = decade * kSteps[step];  // 10, 20, 50, 100, ...
  for (std::size_t j = 0; j < n; ++j) {
    moments.add(values[j]);
    if (moments.n == next) {
      record();
      if (++step == 3) {
        step = 0;
        decade *= 10;
      }
      next = decade * kSteps[step];
    }
  }
  if (n > 0 && (points.empty() || points.back().n != n)) record();
  return points;
}

}  // namespace flgrip::robust
