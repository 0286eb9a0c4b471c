#pragma once
// Sampling for robustness studies: uncertain scalars (Distribution), counter-based sampling
// designs over the unit cube (Design) and correlated normals (MultivariateNormal). Every draw is
// a pure function of (seed, index), so any sample can be replayed alone and results do not
// depend on how samples are split across threads or MPI ranks.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "flgrip/core/enum_names.hpp"
#include "flgrip/core/types.hpp"

namespace flgrip::robust {

/// The family of an uncertain scalar; config files use the to_string names.
enum class DistributionKind { fixed, uniform, normal, lognormal };
inline constexpr EnumNames<DistributionKind, 4> kDistributionKindNames{{{DistributionKind::fixed, "fixed"}, {DistributionKind::uniform, "uniform"}, {DistributionKind::normal, "normal"}, {DistributionKind::lognormal, "lognormal"}}};

/// The config-file name of a distribution kind: "fixed", "uniform", "normal", "lognormal".
std::string_view to_string(DistributionKind kind);

/// One uncertain scalar, in the parameter's own SI unit. uniform: on [a, b]; normal: mean a,
/// standard deviation b; lognormal: median a, log-standard deviation b (log X ~ N(log a, b^2));
/// fixed: the value a. An optional truncation to [lower, upper] (default (-inf, inf): a positive
/// physical parameter should set lower = 0 itself) is applied exactly by inverse-CDF mapping
/// u -> F^-1(F(lower) + u (F(upper) - F(lower))), so no draw is ever rejected.
struct Distribution {
  DistributionKind kind = DistributionKind::fixed;
  double a = 0.0;
  double b = 0.0;
  double lower = -kInf;
  double upper = kInf;

  /// x = F^-1(u), the quantile of the (truncated) distribution at u in (0, 1); always within
  /// [lower, upper]. u <= 0 and u >= 1 map to the ends of the support. Requires validate().
  double quantile(double u) const;

  /// Throws InputError("<where>: <field> = <value>: <rule>") unless: a, b finite; b >= 0 for
  /// normal and lognormal; a < b for uniform; a > 0 for lognormal; lower < upper (neither NaN);
  /// and the truncation interval has positive probability (for fixed: lower <= a <= upper).
  void validate(std::string_view where) const;
};

/// Parses the study-file syntax relative to `nominal` (the parameter's nominal value):
///   "fixed"                     the nominal value ("fixed 0.008": that value);
///   "uniform 10%"               nominal +- 10 % of |nominal|;   "uniform 0.007 0.009": bounds;
///   "normal 5%"                 mean nominal, std 5 % of |nominal|; "normal 0.008 0.0004";
///   "lognormal 5%"              median nominal, log-std 0.05;     "lognormal 0.008 0.05";
/// each optionally followed by "truncate LOW HIGH" (either may be inf / -inf). Tokens are
/// separated by blanks. The result is validated. Throws InputError("<where>: <text>: <rule>").
Distribution parse_distribution(std::string_view text, double nominal, std::string_view where);

/// The absolute form of `d` ("normal 0.008 0.0004 truncate 0 inf"), with round-trip number
/// formatting, so parse_distribution(to_string(d), any, where) == d.
std::string to_string(const Distribution& d);

/// How a Design spreads its points over the unit cube.
enum class DesignKind { monte_carlo, latin_hypercube, sobol };
inline constexpr EnumNames<DesignKind, 3> kDesignKindNames{{{DesignKind::monte_carlo, "monte_carlo"}, {DesignKind::latin_hypercube, "latin_hypercube"}, {DesignKind::sobol, "sobol"}}};

/// The config-file name of a design kind: "monte_carlo", "latin_hypercube", "sobol".
std::string_view to_string(DesignKind kind);

/// Parses a design name; throws InputError("<where>: <text>: <rule>") for an unknown one.
DesignKind parse_design(std::string_view text, std::string_view where);

/// A sampling design of n points over `dimensions` uniforms in the open interval (0, 1).
/// Counter-based: point(i) depends only on (kind, seed, n, i), so any sample can be replayed
/// alone and results do not depend on how samples are split across threads or ranks.
///  - monte_carlo: u_d = CounterRng(seed, d).uniform(i).
///  - latin_hypercube: u_d = (pi_d(i) + j) / n, with pi_d a keyed pseudo-random permutation of
///    [0, n) (a 6-round balanced Feistel network on the smallest even bit width covering n,
///    with cycle-walking, keyed by (seed, d)) and j a counter-based jitter in (0, 1), so each
///    dimension hits each of the n strata exactly once.
///  - sobol: point i of Boost's Sobol sequence (Joe-Kuo direction numbers; Boost skips the
///    origin, so point 0 is (0.5, ..., 0.5)), reached by seeking, with a random digital shift:
///    the 64-bit fraction of each coordinate is XORed with a per-dimension counter-based key.
///    This is a digital-shift randomization, not Owen's nested scrambling: it keeps the net
///    structure and makes the estimate unbiased, but does not improve the convergence rate.
/// Immutable after construction; point() is const and thread-safe.
class Design {
 public:
  /// Throws InputError naming the argument unless n >= 1 and 0 <= dimensions (<= 3667 for
  /// sobol, Boost's table size; 0 dimensions, a study with nothing uncertain, gives empty points). `digital_shift` = false (sobol only) gives Boost's raw,
  /// unrandomized sequence, for tests and comparisons.
  Design(DesignKind kind, std::size_t n, int dimensions, std::uint64_t seed,
         bool digital_shift = true);

  /// Writes point i (0 <= i < n) into u (u.size() == dimensions); each entry is in (0, 1).
  void point(std::size_t i, std::span<double> u) const;
  /// Point i as a new vector.
  std::vector<double> point(std::size_t i) const;

  DesignKind kind() const { return kind_; }
  std::size_t size() const { return n_; }
  int dimensions() const { return dimensions_; }
  std::uint64_t seed() const { return seed_; }

 private:
  struct SobolState;  // hides Boost from includers; shared and never modified after construction

  std::uint64_t permute(int d, std::uint64_t i) const;

  DesignKind kind_;
  std::size_t n_;
  int dimensions_;
  std::uint64_t seed_;
  unsigned half_bits_ = 0;             // latin_hypercube: Feistel half width
  std::vector<std::uint64_t> keys_;    // lhs: kRounds round keys per dimension; sobol: shifts
  std::shared_ptr<const SobolState> sobol_;
};

/// A multivariate normal N(mean, covariance), e.g. an identification's estimates and their
/// covariance, sampled as x = mean + L z with L the lower Cholesky factor of the covariance and
/// z_k = Phi^-1(u_k) from a Design point.
class MultivariateNormal {
 public:
  /// Throws InputError naming `where` unless the sizes agree, all entries are finite and the
  /// covariance is symmetric (to 1e-10 of its largest entry) and positive definite.
  MultivariateNormal(Eigen::VectorXd mean, const Eigen::MatrixXd& covariance,
                     std::string_view where);

  /// The sample for uniforms u (u.size() == dimension(), each in (0, 1)).
  Eigen::VectorXd sample(std::span<const double> u) const;
  /// The number of components.
  int dimension() const { return static_cast<int>(mean_.size()); }
  const Eigen::VectorXd& mean() const { return mean_; }
  /// The lower Cholesky factor L with L L^T = covariance.
  const Eigen::MatrixXd& cholesky_factor() const { return L_; }

 private:
  Eigen::VectorXd mean_;
  Eigen::MatrixXd L_;
};

/// Phi^-1(u), the standard normal quantile, accurate in both tails; -inf / inf at u <= 0 / u >= 1.
double standard_normal_quantile(double u);

}  // namespace flgrip::robust
