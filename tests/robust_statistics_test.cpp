// Tests of src/flgrip/robust/statistics: Wilson intervals against Newcombe (1998), order-statistic
// intervals against the binomial computation done independently here and Conover's table,
// coverage meta-tests over seeded replications, tail expectations against closed forms, Sobol
// indices against the analytic Ishigami values and an additive model, and the 1/sqrt(n) law of
// the running-mean half-width.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <vector>

#include "flgrip/robust/statistics.hpp"
#include "test_support.hpp"

namespace flgrip {
namespace {

using robust::Interval;

constexpr double kTolPublished4dp = 5e-5;  // published values rounded to 4 decimals
constexpr double kTolRoundoff = 1e-12;     // equal quantities computed two ways in double
constexpr double kSobolTol = 0.02;         // brief: estimates within 0.02 at N = 20000
constexpr double kMcSigmas = 3.0;          // coverage meta-tests: allowed Monte-Carlo sigmas

/// n uniform(0, 1) draws from stream `stream` of `seed`.
std::vector<double> uniforms(std::uint64_t seed, std::uint64_t stream, std::size_t n) {
  const CounterRng rng(seed, stream);
  std::vector<double> v(n);
  for (std::size_t j = 0; j < n; ++j) v[j] = rng.uniform(j);
  return v;
}

/// Binomial(n, p) pmf by lgamma, independent of Boost.Math, which the library uses.
double binomial_pmf(std::size_t n, std::size_t k, double p) {
  const double nn = static_cast<double>(n), kk = static_cast<double>(k);
  return std::exp(std::lgamma(nn + 1) - std::lgamma(kk + 1) - std::lgamma(nn - kk + 1) +
                  kk * std::log(p) + (nn - kk) * std::log1p(-p));
}

/// P(X_(l) <= xi_p < X_(u)) = P(l <= K <= u - 1), K ~ binomial(n, p); l, u 1-based.
double order_statistic_coverage(std::size_t n, double p, std::size_t l, std::size_t u) {
  double sum = 0.0;
  for (std::size_t k = l; k + 1 <= u; ++k) sum += binomial_pmf(n, k, p);
  return sum;
}

// ---- Wilson interval -----------------------------------------------------------------------

TEST(RobustStatistics, WilsonIntervalMatchesNewcombe1998Examples) {
  // Newcombe (1998), Stat. Med. 17:857, Table I, method 3 (score interval without correction).
  struct Case { std::size_t x, n; double low, high; };
  const Case cases[] = {{81, 263, 0.2553, 0.3662},
                        {15, 148, 0.0624, 0.1605},
                        {0, 20, 0.0, 0.1611},
                        {1, 29, 0.0061, 0.1718}};
  for (const Case& c : cases) {
    const Interval ci = robust::wilson_interval(c.x, c.n);
    EXPECT_NEAR(ci.low, c.low, kTolPublished4dp) << c.x << "/" << c.n;
    EXPECT_NEAR(ci.high, c.high, kTolPublished4dp) << c.x << "/" << c.n;
  }
}

TEST(RobustStatistics, WilsonIntervalIsExactAtZeroAndAllSuccessesAndSymmetric) {
  EXPECT_EQ(robust::wilson_interval(0, 20).low, 0.0);
  EXPECT_EQ(robust::wilson_interval(20, 20).high, 1.0);
  // Swapping successes and failures mirrors the interval about 1/2.
  for (std::size_t x = 0; x <= 20; ++x) {
    const Interval a = robust::wilson_interval(x, 20), b = robust::wilson_interval(20 - x, 20);
    EXPECT_NEAR(a.low, 1.0 - b.high, kTolRoundoff) << x;
    EXPECT_NEAR(a.high, 1.0 - b.low, kTolRoundoff) << x;
    EXPECT_TRUE(a.contains(static_cast<double>(x) / 20.0)) << x;
  }
  // A higher confidence gives a strictly wider interval.
  const Interval i95 = robust::wilson_interval(81, 263);
  const Interval i99 = robust::wilson_interval(81, 263, 0.99);
  EXPECT_LT(i99.low, i95.low);
  EXPECT_GT(i99.high, i95.high);
  const Interval empty = robust::wilson_interval(0, 0);
  EXPECT_TRUE(std::isnan(empty.low) && std::isnan(empty.high));
}

TEST(RobustStatistics, WilsonIntervalRejectsMoreSuccessesThanTrialsAndBadConfidence) {
  test::expect_input_error([] { robust::wilson_interval(5, 4); }, "successes",
                           "robust::wilson_interval");
  test::expect_input_error([] { robust::wilson_interval(1, 4, 1.0); }, "confidence");
  test::expect_input_error([] { robust::wilson_interval(1, 4, 0.0); }, "confidence");
}

TEST(RobustStatistics, WilsonIntervalCoversAKnownProportionNinetyFivePercentOfTheTime) {
  // 2000 replications of 100 Bernoulli(0.3) trials. Oracle 1: the exact coverage, summed over the
  // binomial pmf, is 95 +- 2 %. Oracle 2: the empirical coverage is within 3 sigma of the exact.
  constexpr double kP = 0.3;
  constexpr std::size_t kTrials = 100, kReplications = 2000;
  double exact = 0.0;
  for (std::size_t x = 0; x <= kTrials; ++x) {
    if (robust::wilson_interval(x, kTrials).contains(kP)) exact += binomial_pmf(kTrials, x, kP);
  }
  EXPECT_NEAR(exact, 0.95, 0.02);
  std::size_t covered = 0;
  for (std::size_t r = 0; r < kReplications; ++r) {
    const std::vector<double> u = uniforms(11, r, kTrials);
    const auto x = static_cast<std::size_t>(
        std::count_if(u.begin(), u.end(), [](double v) { return v < kP; }));
    covered += robust::wilson_interval(x, kTrials).contains(kP);
  }
  const double empirical = static_cast<double>(covered) / kReplications;
  const double sigma = std::sqrt(exact * (1 - exact) / kReplications);
  EXPECT_NEAR(empirical, exact, kMcSigmas * sigma);
  EXPECT_NEAR(empirical, 0.95, 0.02);
}

TEST(RobustStatistics, ExceedanceCountsValuesStrictlyAboveTheThreshold) {
  const std::vector<double> v = {0.1, 0.5, 0.5, 0.9, 2.0};
  const robust::Exceedance e = robust::exceedance(v, 0.5);
  EXPECT_EQ(e.count, 2u);
  EXPECT_EQ(e.n, 5u);
  EXPECT_DOUBLE_EQ(e.probability, 0.4);
  const Interval w = robust::wilson_interval(2, 5);
  EXPECT_EQ(e.ci95.low, w.low);
  EXPECT_EQ(e.ci95.high, w.high);
  const robust::Exceedance none = robust::exceedance({}, 0.0);
  EXPECT_EQ(none.n, 0u);
  EXPECT_TRUE(std::isnan(none.probability));
  test::expect_input_error([&] { robust::exceedance(v, test::kNaN); }, "threshold");
}

// ---- order-statistic intervals -------------------------------------------------------------

TEST(RobustStatistics, MedianIntervalMatchesConoverTable) {
  // Conover (1999), Practical Nonparametric Statistics, Table A3 / example 3.2: the 95 % median
  // interval is (X_(40), X_(61)) for n = 100, (X_(6), X_(15)) for n = 20, (X_(2), X_(9)) for
  // n = 10 (1-based); the API returns 0-based indices.
  using Pair = std::pair<std::size_t, std::size_t>;
  EXPECT_EQ(robust::quantile_order_statistics(100, 0.5), (Pair{39, 60}));
  EXPECT_EQ(robust::quantile_order_statistics(20, 0.5), (Pair{5, 14}));
  EXPECT_EQ(robust::quantile_order_statistics(10, 0.5), (Pair{1, 8}));
  EXPECT_NEAR(order_statistic_coverage(100, 0.5, 40, 61), 0.9648, kTolPublished4dp);
}

TEST(RobustStatistics, OrderStatisticIntervalsAreEqualTailOrTightAtTheExtreme) {
  // For each (n, p), with an lgamma binomial sum independent of the library's Boost.Math:
  // nullopt exactly when the widest pair (1, n) misses 95 %; otherwise the pair reaches 95 % and
  // is either the equal-tail pair (each tail <= 2.5 %, neither end can move inward without a tail
  // exceeding 2.5 %) or, when a tail cannot be held, has that end at the extreme and the other
  // end as tight as 95 % allows.
  const double ps[] = {0.5, 0.9, 0.95, 0.99, 0.05, 0.01};
  const std::size_t ns[] = {2, 5, 6, 10, 30, 58, 59, 100, 200, 298, 299, 1000};
  constexpr double kHalfAlpha = 0.025;
  int equal_tail = 0, one_sided = 0;
  for (double p : ps) {
    for (std::size_t n : ns) {
      const auto pair = robust::quantile_order_statistics(n, p);
      const double widest = order_statistic_coverage(n, p, 1, n);
      if (widest < 0.95) {
        EXPECT_FALSE(pair.has_value()) << "n=" << n << " p=" << p;
        continue;
      }
      ASSERT_TRUE(pair.has_value()) << "n=" << n << " p=" << p << " widest=" << widest;
      const std::size_t l = pair->first + 1, u = pair->second + 1;
      ASSERT_LT(l, u);
      ASSERT_LE(u, n);
      EXPECT_GE(order_statistic_coverage(n, p, l, u), 0.95 - 1e-12) << "n=" << n << " p=" << p;
      auto lower = [&](std::size_t rank) { return order_statistic_coverage(n, p, 0, rank); };
      auto upper = [&](std::size_t rank) { return order_statistic_coverage(n, p, rank, n + 1); };
      const bool lower_fits = lower(1) <= kHalfAlpha, upper_fits = upper(n) <= kHalfAlpha;
      if (lower_fits && upper_fits) {
        EXPECT_LE(lower(l), kHalfAlpha) << "n=" << n << " p=" << p;
        EXPECT_LE(upper(u), kHalfAlpha) << "n=" << n << " p=" << p;
        EXPECT_GT(lower(l + 1), kHalfAlpha) << "n=" << n << " p=" << p;
        EXPECT_GT(upper(u - 1), kHalfAlpha) << "n=" << n << " p=" << p;
        ++equal_tail;
      } else if (!upper_fits) {
        EXPECT_EQ(u, n);
        EXPECT_LT(order_statistic_coverage(n, p, l + 1, u), 0.95) << "n=" << n << " p=" << p;
        ++one_sided;
      } else {
        EXPECT_EQ(l, 1u);
        EXPECT_LT(order_statistic_coverage(n, p, l, u - 1), 0.95) << "n=" << n << " p=" << p;
        ++one_sided;
      }
    }
  }
  EXPECT_GE(equal_tail, 25);  // guards that both branches ran (29 and 5 cases today)
  EXPECT_GE(one_sided, 4);
  // The published feasibility limits: 6 values for the median, 59 for p95, 299 for p99.
  EXPECT_FALSE(robust::quantile_order_statistics(5, 0.5));
  EXPECT_TRUE(robust::quantile_order_statistics(6, 0.5));
  EXPECT_FALSE(robust::quantile_order_statistics(58, 0.95));
  EXPECT_TRUE(robust::quantile_order_statistics(59, 0.95));
  EXPECT_FALSE(robust::quantile_order_statistics(298, 0.99));
  EXPECT_TRUE(robust::quantile_order_statistics(299, 0.99));
}

TEST(RobustStatistics, OrderStatisticIntervalsHaveEqualTailsWhenBothFit) {
  // n = 1000, p = 0.95: both tails can be held below 2.5 %, so the pair is the equal-tail one.
  constexpr std::size_t kN = 1000;
  constexpr double kP = 0.95;
  const auto pair = robust::quantile_order_statistics(kN, kP);
  ASSERT_TRUE(pair);
  const std::size_t l = pair->first + 1, u = pair->second + 1;
  EXPECT_LE(order_statistic_coverage(kN, kP, 0, l), 0.025);       // P(K < l)
  EXPECT_LE(order_statistic_coverage(kN, kP, u, kN + 1), 0.025);  // P(K >= u)
  test::expect_input_error([] { robust::quantile_order_statistics(10, 1.0); }, "p");
  test::expect_input_error([] { robust::quantile_order_statistics(10, 0.5, 1.5); }, "confidence");
}

TEST(RobustStatistics, QuantileIntervalsCoverTheTrueQuantileInRepeatedUniformSamples) {
  // 2000 replications of n = 200 uniforms; the true p-quantile of uniform(0, 1) is p. Coverage
  // of the distribution-free intervals must be >= 95 % - 3 sigma for p50 and p95.
  constexpr std::size_t kN = 200, kReplications = 2000;
  std::size_t covered50 = 0, covered95 = 0, covered_mean = 0;
  for (std::size_t r = 0; r < kReplications; ++r) {
    const robust::SummaryStatistics s = robust::summarize(uniforms(23, r, kN));
    covered50 += s.p50_ci95.contains(0.5);
    covered95 += s.p95_ci95.contains(0.95);
    covered_mean += s.mean_ci95.contains(0.5);
  }
  const double sigma = std::sqrt(0.95 * 0.05 / kReplications);
  EXPECT_GE(static_cast<double>(covered50) / kReplications, 0.95 - kMcSigmas * sigma);
  EXPECT_GE(static_cast<double>(covered95) / kReplications, 0.95 - kMcSigmas * sigma);
  // The t interval is exact only for normal data; for uniform(0, 1) at n = 200 it is within
  // Monte-Carlo error of 95 %.
  EXPECT_NEAR(static_cast<double>(covered_mean) / kReplications, 0.95, kMcSigmas * sigma);
}

// ---- summarize -----------------------------------------------------------------------------

TEST(RobustStatistics, SummarizeSmallSampleMatchesHandComputation) {
  // Sorted: 1 1 2 3 3 4 5 5 6 9; sum of squared deviations from 3.9 is 54.9.
  const std::vector<double> v = {3, 1, 4, 1, 5, 9, 2, 6, 5, 3};
  const robust::SummaryStatistics s = robust::summarize(v);
  EXPECT_EQ(s.n, 10u);
  EXPECT_NEAR(s.mean, 3.9, kTolRoundoff);
  EXPECT_NEAR(s.std, std::sqrt(54.9 / 9.0), kTolRoundoff);
  // t_{0.975, 9} = 2.2622 (any t table).
  const double half = 2.2622 * std::sqrt(54.9 / 9.0) / std::sqrt(10.0);
  EXPECT_NEAR(s.mean_ci95.low, 3.9 - half, 1e-4);
  EXPECT_NEAR(s.mean_ci95.high, 3.9 + half, 1e-4);
  EXPECT_EQ(s.min, 1.0);
  EXPECT_EQ(s.argmin, 1u);  // first of the two 1s
  EXPECT_EQ(s.max, 9.0);
  EXPECT_EQ(s.argmax, 5u);
  EXPECT_EQ(s.p50, 3.0);    // X_(5)
  EXPECT_EQ(s.p95, 9.0);    // X_(10)
  EXPECT_EQ(s.p99, 9.0);    // X_(10)
  EXPECT_EQ(s.cvar95, 9.0); // mean of X_(10)
  EXPECT_EQ(s.p50_ci95.low, 1.0);   // X_(2), Conover n = 10
  EXPECT_EQ(s.p50_ci95.high, 6.0);  // X_(9)
  EXPECT_TRUE(std::isnan(s.p95_ci95.low) && std::isnan(s.p95_ci95.high));  // n < 59
  EXPECT_TRUE(std::isnan(s.p99_ci95.low) && std::isnan(s.p99_ci95.high));  // n < 299
}

TEST(RobustStatistics, SummarizeUsesCeilingRankAndFirstOccurrenceOfTies) {
  // 1..100 shuffled by reversal: X_(ceil(100 p)) is exactly 100 p for p = 0.5, 0.95, 0.99.
  std::vector<double> v(100);
  for (std::size_t j = 0; j < 100; ++j) v[j] = static_cast<double>(100 - j);
  const robust::SummaryStatistics s = robust::summarize(v);
  EXPECT_EQ(s.p50, 50.0);
  EXPECT_EQ(s.p95, 95.0);
  EXPECT_EQ(s.p99, 99.0);
  EXPECT_DOUBLE_EQ(s.cvar95, (95.0 + 96 + 97 + 98 + 99 + 100) / 6.0);
  EXPECT_EQ(s.argmax, 0u);
  EXPECT_EQ(s.argmin, 99u);
  EXPECT_EQ(s.p50_ci95.low, 40.0);  // X_(40), Conover n = 100
  EXPECT_EQ(s.p50_ci95.high, 61.0);
  const robust::SummaryStatistics ties = robust::summarize(std::vector<double>{5, 1, 5, 1});
  EXPECT_EQ(ties.argmax, 0u);
  EXPECT_EQ(ties.argmin, 1u);
}

TEST(RobustStatistics, SummarizeOfEmptyAndSingleSamplesGivesNaNsNotErrors) {
  const robust::SummaryStatistics empty = robust::summarize({});
  EXPECT_EQ(empty.n, 0u);
  for (double x : {empty.mean, empty.std, empty.min, empty.max, empty.p50, empty.p95, empty.p99,
                   empty.cvar95, empty.mean_ci95.low, empty.p50_ci95.high}) {
    EXPECT_TRUE(std::isnan(x));
  }
  const robust::SummaryStatistics one = robust::summarize(std::vector<double>{2.5});
  EXPECT_EQ(one.mean, 2.5);
  EXPECT_EQ(one.p50, 2.5);
  EXPECT_EQ(one.cvar95, 2.5);
  EXPECT_TRUE(std::isnan(one.std));
  EXPECT_TRUE(std::isnan(one.mean_ci95.low));
}

TEST(RobustStatistics, SummarizeRejectsNonFiniteValuesNamingTheIndex) {
  const std::vector<double> v = {1.0, 2.0, test::kNaN};
  test::expect_input_error([&] { robust::summarize(v); }, "values[2]", "robust::summarize");
  const std::vector<double> w = {kInf};
  test::expect_input_error([&] { robust::convergence(w); }, "values[0]");
}

TEST(RobustStatistics, SummarizeOfLargeUniformSampleRecoversQuantilesAndTailMean) {
  // 100000 uniforms: quantile p has standard error sqrt(p (1 - p) / n); CVaR95 = 0.975 with
  // standard error ~ sqrt((1/12 (0.05)^2 + 0.95 * 0.025^2) / 5000) ~ 3e-4.
  constexpr std::size_t kN = 100000;
  const robust::SummaryStatistics s = robust::summarize(uniforms(5, 0, kN));
  for (auto [estimate, p] :
       {std::pair{s.p50, 0.5}, std::pair{s.p95, 0.95}, std::pair{s.p99, 0.99}}) {
    EXPECT_NEAR(estimate, p, 4.0 * std::sqrt(p * (1 - p) / kN)) << p;
  }
  EXPECT_NEAR(s.mean, 0.5, 4.0 * std::sqrt(1.0 / 12.0 / kN));
  EXPECT_NEAR(s.std, std::sqrt(1.0 / 12.0), 0.002);
  EXPECT_NEAR(s.cvar95, 0.975, 0.002);
  EXPECT_LE(s.p95_ci95.low, s.p95);
  EXPECT_GE(s.p95_ci95.high, s.p95);
}

TEST(RobustStatistics, CvarOfExponentialSampleIsOnePlusLogTwenty) {
  // Exponential(1): the 95 % quantile is ln 20 and, by memorylessness, E[X | X > ln 20] =
  // 1 + ln 20 = 3.9957. Asymptotic s.e. of the estimate: sqrt((1 + 0.95 * 1^2) / (0.05 n)) ~ 0.02.
  constexpr std::size_t kN = 100000;
  std::vector<double> v = uniforms(7, 0, kN);
  for (double& x : v) x = -std::log(x);
  const robust::SummaryStatistics s = robust::summarize(v);
  EXPECT_NEAR(1.0 + std::log(20.0), 3.9957, kTolPublished4dp);
  EXPECT_NEAR(s.cvar95, 1.0 + std::log(20.0), 0.08);
  EXPECT_NEAR(s.p95, std::log(20.0), 0.06);  // s.e. sqrt(0.95 * 0.05 / n) / 0.05 = 0.014
}

// ---- Sobol indices -------------------------------------------------------------------------

struct SobolDesign {
  std::vector<double> fA, fB;
  std::vector<std::vector<double>> fAB;
};

/// Saltelli design with N rows: A, B uniform on [-pi, pi]^3 from streams 0 and 1 of `seed`.
template <class F>
SobolDesign saltelli_design(F f, std::size_t N, std::uint64_t seed) {
  constexpr int kDim = 3;
  const CounterRng a(seed, 0), b(seed, 1);
  SobolDesign d;
  d.fAB.assign(kDim, std::vector<double>(N));
  for (std::size_t j = 0; j < N; ++j) {
    std::array<double, kDim> xa, xb;
    for (int i = 0; i < kDim; ++i) {
      xa[i] = -kPi + 2 * kPi * a.uniform(kDim * j + i);
      xb[i] = -kPi + 2 * kPi * b.uniform(kDim * j + i);
    }
    d.fA.push_back(f(xa));
    d.fB.push_back(f(xb));
    for (int i = 0; i < kDim; ++i) {
      std::array<double, kDim> x = xa;
      x[i] = xb[i];
      d.fAB[i][j] = f(x);
    }
  }
  return d;
}

TEST(RobustStatistics, SobolIndicesOfIshigamiMatchAnalyticValues) {
  // Ishigami & Homma (1990), a = 7, b = 0.1; analytic values e.g. Saltelli et al. (2008) sec. 2.9.
  constexpr double a = 7.0, b = 0.1;
  constexpr std::size_t kN = 20000;
  const double pi4 = std::pow(kPi, 4), pi8 = std::pow(kPi, 8);
  const double V1 = 0.5 * std::pow(1 + b * pi4 / 5, 2), V2 = a * a / 8;
  const double V13 = b * b * pi8 * (1.0 / 18 - 1.0 / 50);
  const double V = V1 + V2 + V13;
  const double S[3] = {V1 / V, V2 / V, 0.0};
  const double T[3] = {(V1 + V13) / V, V2 / V, V13 / V};
  // The closed forms agree with the published 4-decimal values.
  EXPECT_NEAR(V, 13.8446, kTolPublished4dp);
  const double published_S[3] = {0.3139, 0.4424, 0.0}, published_T[3] = {0.5576, 0.4424, 0.2437};
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(S[i], published_S[i], kTolPublished4dp);
    EXPECT_NEAR(T[i], published_T[i], kTolPublished4dp);
  }

  auto ishigami = [&](const std::array<double, 3>& x) {
    return std::sin(x[0]) + a * std::pow(std::sin(x[1]), 2) +
           b * std::pow(x[2], 4) * std::sin(x[0]);
  };
  const SobolDesign d = saltelli_design(ishigami, kN, 2024);
  const robust::SobolIndices r = robust::sobol_indices(d.fA, d.fB, d.fAB, 99, 300);
  ASSERT_EQ(r.first.size(), 3u);
  EXPECT_NEAR(r.variance, V, 0.4);  // s.e. of the pooled variance ~ 0.1
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r.first[i], S[i], kSobolTol) << "S" << i + 1;
    EXPECT_NEAR(r.total[i], T[i], kSobolTol) << "T" << i + 1;
    EXPECT_TRUE(r.first_ci95[i].contains(S[i]))
        << "S" << i + 1 << " [" << r.first_ci95[i].low << ", " << r.first_ci95[i].high << "]";
    EXPECT_TRUE(r.total_ci95[i].contains(T[i]))
        << "T" << i + 1 << " [" << r.total_ci95[i].low << ", " << r.total_ci95[i].high << "]";
    EXPECT_TRUE(r.first_ci95[i].contains(r.first[i]));
    EXPECT_TRUE(r.total_ci95[i].contains(r.total[i]));
  }
}

TEST(RobustStatistics, SobolIndicesOfAdditiveModelEqualNormalizedSquaredWeights) {
  // f = 1000 + sum c_i x_i with independent x_i: S_i = T_i = c_i^2 / sum c_j^2 (no interactions).
  // The large offset checks that the estimator is not spoiled by the mean.
  const double c[3] = {1.0, 2.0, 0.5};
  const double total = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
  auto f = [&](const std::array<double, 3>& x) {
    return 1000 + c[0] * x[0] + c[1] * x[1] + c[2] * x[2];
  };
  const SobolDesign d = saltelli_design(f, 20000, 7);
  const robust::SobolIndices r = robust::sobol_indices(d.fA, d.fB, d.fAB, 3, 100);
  EXPECT_NEAR(r.variance, total * kPi * kPi / 3, 0.03 * total * kPi * kPi / 3);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r.first[i], c[i] * c[i] / total, kSobolTol) << i;
    EXPECT_NEAR(r.total[i], c[i] * c[i] / total, kSobolTol) << i;
  }
}

TEST(RobustStatistics, SobolBootstrapIsReproducibleFromItsSeed) {
  auto f = [](const std::array<double, 3>& x) { return x[0] + x[1] * x[2]; };
  const SobolDesign d = saltelli_design(f, 500, 1);
  const robust::SobolIndices r1 = robust::sobol_indices(d.fA, d.fB, d.fAB, 5, 50);
  const robust::SobolIndices r2 = robust::sobol_indices(d.fA, d.fB, d.fAB, 5, 50);
  const robust::SobolIndices r3 = robust::sobol_indices(d.fA, d.fB, d.fAB, 6, 50);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(r1.first_ci95[i].low, r2.first_ci95[i].low);
    EXPECT_EQ(r1.total_ci95[i].high, r2.total_ci95[i].high);
    EXPECT_EQ(r1.first[i], r3.first[i]);  // point estimates do not depend on the seed
  }
  EXPECT_NE(r1.first_ci95[0].low, r3.first_ci95[0].low);
  const robust::SobolIndices none = robust::sobol_indices(d.fA, d.fB, d.fAB, 5, 0);
  EXPECT_TRUE(std::isnan(none.first_ci95[0].low));
  EXPECT_EQ(none.first[0], r1.first[0]);
}

TEST(RobustStatistics, SobolIndicesRejectMismatchedSizesAndGiveNaNForConstantOutput) {
  const std::vector<double> fA(10, 1.0), fB(10, 1.0);
  const std::vector<std::vector<double>> bad = {std::vector<double>(10, 1.0),
                                                std::vector<double>(9, 1.0)};
  test::expect_input_error([&] { robust::sobol_indices(fA, fB, bad); }, "fAB[1].size()",
                           "robust::sobol_indices");
  test::expect_input_error([&] { robust::sobol_indices(fA, std::vector<double>(3), {}); },
                           "fB.size()");
  const robust::SobolIndices flat = robust::sobol_indices(fA, fB, {std::vector<double>(10, 1.0)});
  EXPECT_EQ(flat.variance, 0.0);
  EXPECT_TRUE(std::isnan(flat.first[0]));
  EXPECT_TRUE(std::isnan(flat.total_ci95[0].low));
}

// ---- convergence ---------------------------------------------------------------------------

TEST(RobustStatistics, ConvergenceReportsRunningMeansOnTheOneTwoFiveGrid) {
  const std::vector<double> v = uniforms(3, 0, 1234);
  const std::vector<robust::ConvergencePoint> c = robust::convergence(v);
  const std::size_t grid[] = {10, 20, 50, 100, 200, 500, 1000, 1234};
  ASSERT_EQ(c.size(), std::size(grid));
  for (std::size_t k = 0; k < c.size(); ++k) {
    EXPECT_EQ(c[k].n, grid[k]);
    const double prefix = std::accumulate(v.begin(), v.begin() + grid[k], 0.0) / grid[k];
    EXPECT_NEAR(c[k].mean, prefix, kTolRoundoff);
  }
  EXPECT_EQ(robust::convergence(std::vector<double>(5, 1.0)).size(), 1u);
  EXPECT_TRUE(robust::convergence({}).empty());
  EXPECT_TRUE(std::isnan(robust::convergence(std::vector<double>{1.0})[0].half_width95));
}

TEST(RobustStatistics, ConvergenceHalfWidthShrinksLikeOneOverSqrtN) {
  // Uniform(0, 1): half-width -> 1.96 sqrt(1/12) / sqrt(n); the relative error of s is
  // ~ sqrt(0.8 / (4 n)) (kurtosis 1.8), below 1.5 % for n >= 1000.
  const std::vector<double> v = uniforms(4, 0, 100000);
  const std::vector<robust::ConvergencePoint> c = robust::convergence(v);
  ASSERT_EQ(c.back().n, 100000u);
  for (const robust::ConvergencePoint& p : c) {
    if (p.n < 1000) continue;
    EXPECT_NEAR(p.half_width95 * std::sqrt(static_cast<double>(p.n)), 1.96 * std::sqrt(1.0 / 12.0),
                0.05 * 1.96 * std::sqrt(1.0 / 12.0)) << p.n;
  }
  // From n = 100 to n = 10000 the half-width drops by about sqrt(100) = 10.
  const auto at = [&](std::size_t n) {
    return std::find_if(c.begin(), c.end(), [&](const auto& p) { return p.n == n; })->half_width95;
  };
  EXPECT_NEAR(at(100) / at(10000), 10.0, 1.5);
}

}  // namespace
}  // namespace flgrip
