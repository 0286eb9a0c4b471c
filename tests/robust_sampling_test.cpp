// robust/sampling: distributions against their closed forms, the study-file syntax, the three
// sampling designs (Monte Carlo, Latin hypercube, digitally shifted Sobol) and the correlated
// multivariate normal. Every random test uses a fixed seed and says how many draws it makes.
#include "flgrip/robust/sampling.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <boost/random/sobol.hpp>
#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "flgrip/core/error.hpp"
#include "flgrip/core/random.hpp"

namespace {

using flgrip::InputError;
using flgrip::kInf;
using flgrip::robust::Design;
using flgrip::robust::DesignKind;
using flgrip::robust::Distribution;
using flgrip::robust::DistributionKind;
using flgrip::robust::MultivariateNormal;
using flgrip::robust::parse_design;
using flgrip::robust::parse_distribution;

constexpr std::uint64_t kSeed = 20240611;
constexpr std::size_t kSamples = 100000;     // draws per statistical test
constexpr double kSigmas = 5.0;              // statistical tolerance, in standard errors
constexpr double kQuantileTol = 1e-12;       // relative, closed-form quantiles
constexpr double kUnitRounding = 0x1.0p-52;  // the designs map 64-bit fractions to 2^-52 cells

// Independent of Boost: Phi and phi from the C library.
double phi(double z) { return std::exp(-0.5 * z * z) / std::sqrt(2.0 * M_PI); }
double Phi(double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); }

constexpr double kZ975 = 1.959963984540054;  // Phi^-1(0.975), published tables

/// kSamples Monte Carlo draws from d.
std::vector<double> draws(const Distribution& d, std::uint64_t seed) {
  const Design design(DesignKind::monte_carlo, kSamples, 1, seed);
  std::vector<double> x(kSamples);
  double u;
  for (std::size_t i = 0; i < kSamples; ++i) {
    design.point(i, std::span<double>(&u, 1));
    x[i] = d.quantile(u);
  }
  return x;
}

struct Moments {
  double mean = 0, std = 0;
};
Moments moments(const std::vector<double>& x) {
  Moments m;
  for (double v : x) m.mean += v;
  m.mean /= static_cast<double>(x.size());
  for (double v : x) m.std += (v - m.mean) * (v - m.mean);
  m.std = std::sqrt(m.std / static_cast<double>(x.size() - 1));
  return m;
}

/// The empirical p-quantile (order statistic) of x.
double empirical_quantile(std::vector<double> x, double p) {
  const auto k = static_cast<std::size_t>(p * static_cast<double>(x.size()));
  std::nth_element(x.begin(), x.begin() + static_cast<std::ptrdiff_t>(k), x.end());
  return x[k];
}

/// Tolerance on an empirical p-quantile: kSigmas standard errors sqrt(p(1-p)/N)/f(x_p).
double quantile_tolerance(double p, double density) {
  return kSigmas * std::sqrt(p * (1 - p) / static_cast<double>(kSamples)) / density;
}

/// The mean of d by the midpoint rule on its quantile function, E X = int_0^1 F^-1(u) du.
double quadrature_mean(const Distribution& d, int m) {
  double sum = 0;
  for (int k = 0; k < m; ++k) sum += d.quantile((k + 0.5) / m);
  return sum / m;
}

/// Runs fn, which must throw InputError; returns its message ("" otherwise).
template <class F>
std::string input_error_message(F&& fn) {
  try {
    fn();
  } catch (const InputError& e) {
    return e.what();
  } catch (...) {
    return "";
  }
  return "";
}

// ---------------------------------------------------------------------------------------------
// Distributions

TEST(RobustSampling, UniformSamplesMatchClosedFormMeanStdAndQuantiles) {
  const Distribution d{DistributionKind::uniform, 0.007, 0.009};
  d.validate("test");
  const double width = d.b - d.a;
  EXPECT_NEAR(d.quantile(0.3), d.a + 0.3 * width, kQuantileTol * d.b);
  const auto x = draws(d, kSeed);
  const Moments m = moments(x);
  const double std = width / std::sqrt(12.0);
  EXPECT_NEAR(m.mean, 0.5 * (d.a + d.b), kSigmas * std / std::sqrt(double(kSamples)));
  EXPECT_NEAR(m.std, std, 0.01 * std);  // SE of the std is 0.14 % here
  for (double p : {0.05, 0.5, 0.9})
    EXPECT_NEAR(empirical_quantile(x, p), d.a + p * width, quantile_tolerance(p, 1.0 / width));
  for (double v : x) ASSERT_TRUE(v >= d.a && v <= d.b);
}

TEST(RobustSampling, NormalSamplesMatchClosedFormMeanStdAndQuantiles) {
  const Distribution d{DistributionKind::normal, 0.008, 0.0004};
  d.validate("test");
  EXPECT_NEAR(d.quantile(0.975), d.a + kZ975 * d.b, kQuantileTol * d.a);
  EXPECT_NEAR(d.quantile(0.025), d.a - kZ975 * d.b, kQuantileTol * d.a);
  EXPECT_DOUBLE_EQ(d.quantile(0.5), d.a);
  const auto x = draws(d, kSeed);
  const Moments m = moments(x);
  EXPECT_NEAR(m.mean, d.a, kSigmas * d.b / std::sqrt(double(kSamples)));
  EXPECT_NEAR(m.std, d.b, 0.01 * d.b);  // SE of the std is 0.22 % here
  for (double p : {0.05, 0.5, 0.9}) {
    const double xp = d.quantile(p);
    const double z = (xp - d.a) / d.b;
    EXPECT_NEAR(Phi(z), p, 1e-12);  // Boost's quantile against the C library's erfc
    EXPECT_NEAR(empirical_quantile(x, p), xp, quantile_tolerance(p, phi(z) / d.b));
  }
}

TEST(RobustSampling, LognormalSamplesMatchClosedFormMeanStdAndQuantiles) {
  const Distribution d{DistributionKind::lognormal, 0.008, 0.25};
  d.validate("test");
  EXPECT_NEAR(d.quantile(0.5), d.a, kQuantileTol * d.a);  // median
  EXPECT_NEAR(d.quantile(0.975), d.a * std::exp(kZ975 * d.b), kQuantileTol * d.a);
  const double mean = d.a * std::exp(0.5 * d.b * d.b);
  const double std = mean * std::sqrt(std::exp(d.b * d.b) - 1.0);
  const auto x = draws(d, kSeed + 1);
  const Moments m = moments(x);
  EXPECT_NEAR(m.mean, mean, kSigmas * std / std::sqrt(double(kSamples)));
  EXPECT_NEAR(m.std, std, 0.02 * std);  // SE of the std is about 0.3 % here (kurtosis ~ 4.2)
  EXPECT_NEAR(quadrature_mean(d, 1000000), mean, 1e-6 * mean);
  for (double p : {0.05, 0.5, 0.9}) {
    const double xp = d.quantile(p);
    const double z = std::log(xp / d.a) / d.b;
    EXPECT_NEAR(empirical_quantile(x, p), xp, quantile_tolerance(p, phi(z) / (d.b * xp)));
  }
  for (double v : x) ASSERT_GT(v, 0.0);
}

TEST(RobustSampling, TruncatedNormalStaysInBoundsAndMatchesAnalyticMean) {
  const Distribution d{DistributionKind::normal, 1.0, 2.0, 0.5, 4.0};
  d.validate("test");
  const double alpha = (d.lower - d.a) / d.b, beta = (d.upper - d.a) / d.b;
  const double mass = Phi(beta) - Phi(alpha);
  const double mean = d.a + d.b * (phi(alpha) - phi(beta)) / mass;
  EXPECT_NEAR(quadrature_mean(d, 1000000), mean, 1e-9);
  // The quantile inverts the truncated CDF: Phi(z) = Phi(alpha) + u (Phi(beta) - Phi(alpha)).
  for (double u : {1e-9, 0.1, 0.5, 0.77, 1.0 - 1e-9}) {
    const double z = (d.quantile(u) - d.a) / d.b;
    EXPECT_NEAR((Phi(z) - Phi(alpha)) / mass, u, 1e-12) << "u = " << u;
  }
  for (double u : {0.0, 1e-300, 0x1.0p-53, 1.0 - 0x1.0p-53, 1.0}) {
    const double x = d.quantile(u);
    EXPECT_TRUE(x >= d.lower && x <= d.upper) << "u = " << u << " x = " << x;
  }
  EXPECT_EQ(d.quantile(0.0), d.lower);
  EXPECT_EQ(d.quantile(1.0), d.upper);
  const auto x = draws(d, kSeed + 2);
  for (double v : x) ASSERT_TRUE(v >= d.lower && v <= d.upper);
  const Moments m = moments(x);
  EXPECT_NEAR(m.mean, mean, kSigmas * m.std / std::sqrt(double(kSamples)));
}

TEST(RobustSampling, FarTailTruncationKeepsPrecisionInBothTails) {
  // N(0, 1) on [10, inf): Phi(10) rounds to 1, so the naive F^-1(F(lower) + u ...) would fail.
  const Distribution upper_tail{DistributionKind::normal, 0.0, 1.0, 10.0, kInf};
  const Distribution lower_tail{DistributionKind::normal, 0.0, 1.0, -kInf, -10.0};
  upper_tail.validate("test");
  lower_tail.validate("test");
  const double q10 = 0.5 * std::erfc(10.0 / std::sqrt(2.0));  // 1 - Phi(10) = 7.6e-24
  const double mean = phi(10.0) / q10;                          // 10.0981...
  EXPECT_NEAR(quadrature_mean(upper_tail, 1000000), mean, 1e-6 * mean);
  EXPECT_NEAR(quadrature_mean(lower_tail, 1000000), -mean, 1e-6 * mean);
  for (double u : {0x1.0p-53, 0.3, 0.5, 0.9, 1.0 - 0x1.0p-53}) {
    const double x = upper_tail.quantile(u);
    EXPECT_GE(x, 10.0);
    EXPECT_NEAR(0.5 * std::erfc(x / std::sqrt(2.0)) / q10, 1.0 - u, 1e-9) << "u = " << u;
    EXPECT_DOUBLE_EQ(lower_tail.quantile(1.0 - u), -x);
  }
}

TEST(RobustSampling, TruncatedUniformAndLognormalUseTheIntersection) {
  const Distribution u{DistributionKind::uniform, 0.0, 10.0, 2.0, 4.0};
  u.validate("test");
  EXPECT_DOUBLE_EQ(u.quantile(0.25), 2.5);
  const Distribution ln{DistributionKind::lognormal, 1.0, 0.5, 0.0, 1.0};  // below the median
  ln.validate("test");
  EXPECT_NEAR(ln.quantile(0.5), std::exp(0.5 * -0.6744897501960817), 1e-12);  // Phi^-1(0.25)
  EXPECT_LE(ln.quantile(1.0 - 0x1.0p-53), 1.0);
}

TEST(RobustSampling, FixedAndZeroSpreadAreTheirValue) {
  const Distribution f{DistributionKind::fixed, 0.008};
  f.validate("test");
  const Distribution n0{DistributionKind::normal, 0.008, 0.0};
  n0.validate("test");
  for (double u : {1e-10, 0.5, 0.999}) {
    EXPECT_EQ(f.quantile(u), 0.008);
    EXPECT_EQ(n0.quantile(u), 0.008);
  }
}

TEST(RobustSampling, ValidateNamesTheFieldAndRule) {
  struct Case {
    Distribution d;
    std::string field;
  };
  const std::vector<Case> cases = {
      {{DistributionKind::uniform, 2.0, 1.0}, "a = 2"},
      {{DistributionKind::normal, 1.0, -0.1}, "b = -0.1"},
      {{DistributionKind::lognormal, 1.0, -0.1}, "b = -0.1"},
      {{DistributionKind::lognormal, -1.0, 0.1}, "a = -1"},
      {{DistributionKind::normal, 1.0, 0.1, 2.0, 1.0}, "lower = 2"},
      {{DistributionKind::normal, 0.0, 1.0, 40.0, 50.0}, "lower = 40"},       // zero probability
      {{DistributionKind::lognormal, 1.0, 0.1, -2.0, 0.0}, "lower = -2"},    // X > 0 always
      {{DistributionKind::uniform, 0.0, 1.0, 2.0, 3.0}, "lower = 2"},        // no overlap
      {{DistributionKind::fixed, 5.0, 0.0, 0.0, 1.0}, "a = 5"},              // outside
      {{DistributionKind::normal, std::nan(""), 1.0}, "a = nan"},
  };
  for (const Case& c : cases) {
    const std::string message = input_error_message([&] { c.d.validate("plant.m1"); });
    EXPECT_EQ(message.rfind("plant.m1: " + c.field + ": ", 0), 0u) << message;
  }
}

// ---------------------------------------------------------------------------------------------
// Study-file syntax

TEST(RobustSampling, ParseDistributionAcceptsEveryDocumentedForm) {
  const double nominal = 0.008;
  struct Case {
    std::string text;
    Distribution expected;
  };
  const std::vector<Case> cases = {
      {"fixed", {DistributionKind::fixed, nominal}},
      {"fixed 0.01", {DistributionKind::fixed, 0.01}},
      {"uniform 10%", {DistributionKind::uniform, nominal * 0.9, nominal * 1.1}},
      {"uniform 0.007 0.009", {DistributionKind::uniform, 0.007, 0.009}},
      {"normal 5%", {DistributionKind::normal, nominal, nominal * 0.05}},
      {"normal 0.008 0.0004", {DistributionKind::normal, 0.008, 0.0004}},
      {"lognormal 5%", {DistributionKind::lognormal, nominal, 0.05}},
      {"lognormal 0.008 0.05", {DistributionKind::lognormal, 0.008, 0.05}},
      {"normal 5% truncate 0 inf", {DistributionKind::normal, nominal, nominal * 0.05, 0.0, kInf}},
      {"  uniform\t0.007   0.009 truncate -inf 0.0085 ",
       {DistributionKind::uniform, 0.007, 0.009, -kInf, 0.0085}},
  };
  for (const Case& c : cases) {
    const Distribution d = parse_distribution(c.text, nominal, "plant.m1");
    EXPECT_EQ(d.kind, c.expected.kind) << c.text;
    EXPECT_NEAR(d.a, c.expected.a, 1e-15) << c.text;
    EXPECT_NEAR(d.b, c.expected.b, 1e-15) << c.text;
    EXPECT_EQ(d.lower, c.expected.lower) << c.text;
    EXPECT_EQ(d.upper, c.expected.upper) << c.text;
  }
  // A relative spread around a negative nominal still gives a < b and a positive std.
  const Distribution neg = parse_distribution("uniform 10%", -2.0, "k");
  EXPECT_DOUBLE_EQ(neg.a, -2.2);
  EXPECT_DOUBLE_EQ(neg.b, -1.8);
  EXPECT_DOUBLE_EQ(parse_distribution("normal 10%", -2.0, "k").b, 0.2);
}

TEST(RobustSampling, ParseDistributionRejectsBadTextNamingTheRule) {
  struct Case {
    std::string text;
    double nominal;
    std::string rule;  // a fragment of the message after "<where>: <text>: "
  };
  const std::vector<Case> cases = {
      {"", 1.0, "empty distribution"},
      {"gauss 5%", 1.0, "unknown distribution 'gauss'"},
      {"uniform", 1.0, "expected 'uniform P%' or 'uniform LOW HIGH'"},
      {"uniform 10", 1.0, "expected 'uniform P%' or 'uniform LOW HIGH'"},
      {"uniform 1 2 3", 1.0, "expected 'uniform P%' or 'uniform LOW HIGH'"},
      {"normal 5", 1.0, "expected 'normal P%' or 'normal MEAN STD'"},
      {"fixed 1 2", 1.0, "expected 'fixed' or 'fixed VALUE'"},
      {"normal x 1", 1.0, "'x' is not a number"},
      {"normal 1 nan", 1.0, "'nan' is not a number"},
      {"normal 1 inf", 1.0, "'inf' must be finite"},
      {"normal -5%", 1.0, "a relative spread must be >= 0 %"},
      {"normal abc%", 1.0, "'abc' is not a number"},
      {"uniform 10%", 0.0, "needs a finite nonzero nominal"},
      {"uniform 0.009 0.007", 1.0, "a = 0.009: must be < b = 0.007"},
      {"normal 1 -0.1", 1.0, "b = -0.1: must be >= 0"},
      {"lognormal -1 0.1", 1.0, "a = -1: the median must be > 0"},
      {"lognormal 5%", -1.0, "a = -1: the median must be > 0"},
      {"normal 1 0.1 truncate 5", 1.0, "expected 'truncate LOW HIGH'"},
      {"normal 1 0.1 truncate 1 2 3", 1.0, "expected 'truncate LOW HIGH'"},
      {"normal 1 0.1 truncate 2 1", 1.0, "lower = 2: must be < upper = 1"},
      {"normal 0 1 truncate 40 50", 1.0, "lower = 40: the truncation interval [40, 50] must have positive probability"},
  };
  for (const Case& c : cases) {
    const std::string message =
        input_error_message([&] { parse_distribution(c.text, c.nominal, "study.ini: plant.m1"); });
    const std::string head = "study.ini: plant.m1: " + c.text + ": ";
    EXPECT_EQ(message.rfind(head, 0), 0u) << message;
    EXPECT_NE(message.find(c.rule), std::string::npos) << "text '" << c.text << "': " << message;
  }
}

TEST(RobustSampling, ToStringRoundTripsThroughParse) {
  const std::vector<Distribution> cases = {
      {DistributionKind::fixed, 0.1 + 0.2},
      {DistributionKind::uniform, 0.007, 0.009},
      {DistributionKind::normal, 0.008, 0.0004 / 3.0},
      {DistributionKind::normal, 0.008, 0.0004, 0.0, kInf},
      {DistributionKind::lognormal, 1.0 / 3.0, 0.05, 0.1, 0.9},
      {DistributionKind::uniform, -1e-300, 1e300, -kInf, 5.0},
  };
  for (const Distribution& d : cases) {
    const std::string text = flgrip::robust::to_string(d);
    const Distribution back = parse_distribution(text, 12345.0, "k");
    EXPECT_EQ(back.kind, d.kind) << text;
    EXPECT_EQ(back.a, d.a) << text;
    EXPECT_EQ(back.b, d.kind == DistributionKind::fixed ? 0.0 : d.b) << text;
    EXPECT_EQ(back.lower, d.lower) << text;
    EXPECT_EQ(back.upper, d.upper) << text;
  }
  EXPECT_EQ(flgrip::robust::to_string(Distribution{DistributionKind::normal, 0.008, 0.0004, 0.0, kInf}),
            "normal 0.008 4e-04 truncate 0 inf");  // format_number: shortest round-trip form
}

TEST(RobustSampling, DesignNamesRoundTripAndUnknownIsRejected) {
  for (DesignKind k : {DesignKind::monte_carlo, DesignKind::latin_hypercube, DesignKind::sobol})
    EXPECT_EQ(parse_design(flgrip::robust::to_string(k), "w"), k);
  const std::string message = input_error_message([] { parse_design("halton", "study.ini: design"); });
  EXPECT_EQ(message, "study.ini: design: halton: unknown design (expected monte_carlo, latin_hypercube or sobol)");
  EXPECT_NE(input_error_message([] { Design(DesignKind::sobol, 0, 2, 1); }).find("n = 0"), std::string::npos);
  EXPECT_NE(input_error_message([] { Design(DesignKind::sobol, 8, -1, 1); }).find("dimensions = -1"),
            std::string::npos);
  for (DesignKind k : {DesignKind::monte_carlo, DesignKind::latin_hypercube, DesignKind::sobol})
    EXPECT_TRUE(Design(k, 8, 0, 1).point(7).empty());  // nothing uncertain: empty points
  EXPECT_NE(input_error_message([] { Design(DesignKind::sobol, 8, 4000, 1); }).find("dimensions = 4000"),
            std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// Designs

TEST(RobustSampling, MonteCarloPointEqualsCounterRngDraws) {
  const int dims = 4;
  const Design design(DesignKind::monte_carlo, 1000, dims, kSeed);
  for (std::size_t i : {0u, 1u, 17u, 999u}) {
    const auto u = design.point(i);
    for (int d = 0; d < dims; ++d) EXPECT_EQ(u[d], flgrip::CounterRng(kSeed, d).uniform(i));
  }
}

TEST(RobustSampling, LatinHypercubeHitsEveryStratumOnceInEveryDimension) {
  for (std::size_t n : {std::size_t{1}, std::size_t{7}, std::size_t{1000}}) {
    const int dims = 3;
    const Design design(DesignKind::latin_hypercube, n, dims, kSeed);
    std::vector<std::vector<int>> hits(dims, std::vector<int>(n, 0));
    std::vector<std::vector<double>> loop(n);
    for (std::size_t i = 0; i < n; ++i) {
      loop[i] = design.point(i);
      for (int d = 0; d < dims; ++d) {
        const double u = loop[i][d];
        ASSERT_TRUE(u > 0.0 && u < 1.0);
        ++hits[d][static_cast<std::size_t>(u * static_cast<double>(n))];
      }
    }
    for (int d = 0; d < dims; ++d)
      for (std::size_t s = 0; s < n; ++s) ASSERT_EQ(hits[d][s], 1) << "n " << n << " d " << d << " s " << s;
    // Replay: a fresh design computing single points in reverse order gives the same numbers.
    const Design again(DesignKind::latin_hypercube, n, dims, kSeed);
    for (std::size_t i = n; i-- > 0;) EXPECT_EQ(again.point(i), loop[i]);
  }
}

TEST(RobustSampling, LatinHypercubePermutationsDifferBetweenDimensionsAndSeeds) {
  const std::size_t n = 1000;
  const Design a(DesignKind::latin_hypercube, n, 2, kSeed), b(DesignKind::latin_hypercube, n, 2, kSeed + 1);
  int same_dims = 0, same_seeds = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const auto pa = a.point(i), pb = b.point(i);
    same_dims += int(pa[0] * n) == int(pa[1] * n);
    same_seeds += int(pa[0] * n) == int(pb[0] * n);
  }
  // Independent random permutations agree in about one place (Poisson(1)); identity-like
  // structure would agree in hundreds.
  EXPECT_LT(same_dims, 10);
  EXPECT_LT(same_seeds, 10);
}

TEST(RobustSampling, UnshiftedSobolStartsWithTheKnownSequence) {
  const Design design(DesignKind::sobol, 7, 2, kSeed, /*digital_shift=*/false);
  const std::vector<std::pair<double, double>> first = {{0.5, 0.5}, {0.75, 0.25}, {0.25, 0.75}};
  for (std::size_t i = 0; i < first.size(); ++i) {
    const auto u = design.point(i);
    EXPECT_NEAR(u[0], first[i].first, kUnitRounding) << i;
    EXPECT_NEAR(u[1], first[i].second, kUnitRounding) << i;
  }
  // Points 0..6 are the 2-D Sobol points 1..7 (Bratley-Fox / Joe-Kuo), in Boost's Gray-code order.
  std::set<std::pair<double, double>> known = {{0.5, 0.5},     {0.75, 0.25},   {0.25, 0.75},
                                               {0.375, 0.375}, {0.875, 0.875}, {0.625, 0.125},
                                               {0.125, 0.625}};
  for (std::size_t i = 0; i < 7; ++i) {
    const auto u = design.point(i);
    const std::pair<double, double> rounded{std::round(u[0] * 8) / 8, std::round(u[1] * 8) / 8};
    EXPECT_NEAR(u[0], rounded.first, kUnitRounding);
    EXPECT_NEAR(u[1], rounded.second, kUnitRounding);
    EXPECT_EQ(known.erase(rounded), 1u) << "point " << i << " = (" << u[0] << ", " << u[1] << ")";
  }
}

TEST(RobustSampling, SobolSeekingEqualsStreamingBoostsEngine) {
  const int dims = 5;
  const std::size_t n = 3000;
  const Design design(DesignKind::sobol, n, dims, kSeed, /*digital_shift=*/false);
  boost::random::sobol engine(dims);
  for (std::size_t i = 0; i < n; ++i) {
    const auto u = design.point(i);
    for (int d = 0; d < dims; ++d) {
      const double v = static_cast<double>(engine()) * 0x1.0p-64;
      ASSERT_NEAR(u[d], v, kUnitRounding) << "i " << i << " d " << d;
    }
  }
}

TEST(RobustSampling, ShiftedSobolIsReplayableAndDependsOnTheSeed) {
  const Design a(DesignKind::sobol, 100, 3, kSeed), b(DesignKind::sobol, 100, 3, kSeed + 1);
  const Design raw(DesignKind::sobol, 100, 3, kSeed, false);
  std::vector<std::vector<double>> loop;
  for (std::size_t i = 0; i < 100; ++i) loop.push_back(a.point(i));
  for (std::size_t i = 100; i-- > 0;) {
    EXPECT_EQ(Design(DesignKind::sobol, 100, 3, kSeed).point(i), loop[i]);
    for (double u : loop[i]) ASSERT_TRUE(u > 0.0 && u < 1.0);
  }
  EXPECT_NE(a.point(5), b.point(5));
  EXPECT_NE(a.point(5), raw.point(5));
}

TEST(RobustSampling, ShiftedSobolIntegratesASmoothFunctionFarBetterThanMonteCarlo) {
  // int_[0,1]^5 prod_d (1 + (u_d - 0.5)) du = 1; Var of the integrand = (13/12)^5 - 1.
  const int dims = 5;
  const std::size_t n = 4096;
  auto estimate = [&](const Design& design) {
    double sum = 0;
    std::vector<double> u(dims);
    for (std::size_t i = 0; i < n; ++i) {
      design.point(i, u);
      double f = 1;
      for (double x : u) f *= 1 + (x - 0.5);
      sum += f;
    }
    return sum / static_cast<double>(n);
  };
  const double mc_standard_error = std::sqrt((std::pow(13.0 / 12.0, 5) - 1.0) / static_cast<double>(n));
  const double mc_error = std::abs(estimate(Design(DesignKind::monte_carlo, n, dims, kSeed)) - 1.0);
  const double lhs_error = std::abs(estimate(Design(DesignKind::latin_hypercube, n, dims, kSeed)) - 1.0);
  EXPECT_LT(mc_error, kSigmas * mc_standard_error);  // MC behaves like MC
  for (std::uint64_t seed : {kSeed, kSeed + 1, kSeed + 2}) {
    const double sobol_error = std::abs(estimate(Design(DesignKind::sobol, n, dims, seed)) - 1.0);
    // Over 50 shifts the largest Sobol error seen was 0.058 MC standard errors (rms 0.027).
    EXPECT_LT(sobol_error, 0.1 * mc_standard_error) << "seed " << seed;
  }
  // The integrand is additive to first order, which LHS removes: far better than MC too.
  EXPECT_LT(lhs_error, 0.2 * mc_standard_error);
}

// ---------------------------------------------------------------------------------------------
// Multivariate normal

TEST(RobustSampling, StandardNormalQuantileMatchesTablesInBothTails) {
  using flgrip::robust::standard_normal_quantile;
  EXPECT_NEAR(standard_normal_quantile(0.975), kZ975, 1e-14);
  EXPECT_NEAR(standard_normal_quantile(0.025), -kZ975, 1e-14);
  EXPECT_EQ(standard_normal_quantile(0.5), 0.0);
  EXPECT_NEAR(standard_normal_quantile(1e-20), -9.262340089798408, 1e-12);
  EXPECT_DOUBLE_EQ(standard_normal_quantile(1.0 - 0x1.0p-53), -standard_normal_quantile(0x1.0p-53));
}

TEST(RobustSampling, MultivariateNormalReproducesTheCovariance) {
  Eigen::Vector3d mean(0.008, 2e-5, 1.0);
  const Eigen::Vector3d sd(4e-4, 1e-6, 0.1);
  Eigen::Matrix3d corr;
  corr << 1.0, 0.6, -0.3,  //
      0.6, 1.0, 0.2,       //
      -0.3, 0.2, 1.0;
  const Eigen::Matrix3d cov = sd.asDiagonal() * corr * sd.asDiagonal();
  const MultivariateNormal mvn(mean, cov, "ident.covariance");
  ASSERT_EQ(mvn.dimension(), 3);
  EXPECT_LT((mvn.cholesky_factor() * mvn.cholesky_factor().transpose() - cov).norm(), 1e-12 * cov.norm());

  const Design design(DesignKind::monte_carlo, kSamples, 3, kSeed);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sum2 = Eigen::Matrix3d::Zero();
  std::vector<double> u(3);
  for (std::size_t i = 0; i < kSamples; ++i) {
    design.point(i, u);
    const Eigen::Vector3d x = mvn.sample(u);
    sum += x;
    sum2 += x * x.transpose();
  }
  const double n = static_cast<double>(kSamples);
  const Eigen::Vector3d m = sum / n;
  const Eigen::Matrix3d s = (sum2 - n * m * m.transpose()) / (n - 1);
  constexpr double kCovarianceTol = 0.02;  // of sqrt(C_ii C_jj); the standard error is ~0.45 %
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(m[i], mean[i], kSigmas * sd[i] / std::sqrt(n)) << i;
    for (int j = 0; j < 3; ++j)
      EXPECT_NEAR(s(i, j), cov(i, j), kCovarianceTol * sd[i] * sd[j]) << i << ", " << j;
  }
}

TEST(RobustSampling, MultivariateNormalRejectsANonSpdCovarianceNamingWhere) {
  Eigen::Matrix2d indefinite;
  indefinite << 1.0, 2.0, 2.0, 1.0;
  Eigen::Matrix2d asymmetric;
  asymmetric << 1.0, 0.5, 0.4, 1.0;
  const Eigen::Vector2d mean(0, 0);
  std::string m = input_error_message([&] { MultivariateNormal(mean, indefinite, "ident.covariance"); });
  EXPECT_EQ(m, "ident.covariance: covariance: must be positive definite (Cholesky failed)");
  m = input_error_message([&] { MultivariateNormal(mean, asymmetric, "ident.covariance"); });
  EXPECT_EQ(m.rfind("ident.covariance: covariance: max |C - C^T| = ", 0), 0u) << m;
  m = input_error_message([&] { MultivariateNormal(Eigen::Vector3d::Zero(), indefinite, "ident.covariance"); });
  EXPECT_EQ(m.rfind("ident.covariance: covariance is 2x2 but the mean has 3 entries", 0), 0u) << m;
  m = input_error_message([&] { MultivariateNormal(mean, Eigen::Matrix2d::Zero(), "ident.covariance"); });
  EXPECT_NE(m.find("positive definite"), std::string::npos) << m;
}

}  // namespace
