#include "flgrip/robust/sampling.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <boost/random/sobol.hpp>
#include <charconv>
#include <cmath>
#include <string>

#include "flgrip/core/error.hpp"
#include "flgrip/core/random.hpp"

namespace flgrip::robust {

namespace {

const boost::math::normal_distribution<double> kStandardNormal(0.0, 1.0);

/// Phi(z), exact 0 / 1 at -inf / inf.
double normal_cdf(double z) {
  if (std::isinf(z)) return z < 0 ? 0.0 : 1.0;
  return boost::math::cdf(kStandardNormal, z);
}

/// 1 - Phi(z) = Phi(-z), accurate in the upper tail.
double normal_sf(double z) { return normal_cdf(-z); }

/// A 64-bit fraction v / 2^64 mapped to the midpoint of its 2^-52 cell: (2 (v >> 12) + 1) 2^-53.
/// The integer is exact in a double, so the result lies in [2^-53, 1 - 2^-53], never 0 or 1.
double open_unit(std::uint64_t v) {
  return static_cast<double>(((v >> 12) << 1) | 1u) * 0x1.0p-53;
}

/// Quantile of the standard normal truncated to [zl, zu] at u. Works with whichever of
/// Phi and 1 - Phi is small at the answer, so far-tail truncations keep full precision:
/// p = Phi(zl) + u m and q = (1 - Phi(zu)) + (1 - u) m, with m the interval's mass.
double truncated_standard_quantile(double zl, double zu, double u) {
  const double cl = normal_cdf(zl), cu = normal_cdf(zu);
  const double sl = normal_sf(zl), su = normal_sf(zu);
  const double mass = zl >= 0 ? sl - su : (zu <= 0 ? cu - cl : 1.0 - cl - su);
  const double p = cl + u * mass;
  const double q = su + (1.0 - u) * mass;
  double z;
  if (p <= 0.5) {
    z = p <= 0 ? -kInf : boost::math::quantile(kStandardNormal, p);
  } else {
    z = q <= 0 ? kInf : -boost::math::quantile(kStandardNormal, q);
  }
  return std::clamp(z, zl, zu);
}

/// The probability mass of [zl, zu] under the standard normal, accurate in the tails.
double standard_mass(double zl, double zu) {
  if (zl >= 0) return normal_sf(zl) - normal_sf(zu);
  if (zu <= 0) return normal_cdf(zu) - normal_cdf(zl);
  return 1.0 - normal_cdf(zl) - normal_sf(zu);
}

/// The standardized truncation bounds of a normal (b > 0) or lognormal (b > 0) distribution.
void standardized_bounds(const Distribution& d, double& zl, double& zu) {
  if (d.kind == DistributionKind::normal) {
    zl = (d.lower - d.a) / d.b;
    zu = (d.upper - d.a) / d.b;
  } else {  // lognormal: log X ~ N(log a, b^2); X <= 0 has zero probability
    const double log_a = std::log(d.a);
    zl = d.lower <= 0 ? -kInf : (std::log(d.lower) - log_a) / d.b;
    zu = d.upper <= 0 ? -kInf : (std::log(d.upper) - log_a) / d.b;
  }
}

std::string_view trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t\r\n");
  return s.substr(first, last - first + 1);
}

std::vector<std::string_view> split_blanks(std::string_view s) {
  std::vector<std::string_view> tokens;
  std::size_t pos = 0;
  while (pos < s.size()) {
    pos = s.find_first_not_of(" \t\r\n", pos);
    if (pos == std::string_view::npos) break;
    auto end = s.find_first_of(" \t\r\n", pos);
    if (end == std::string_view::npos) end = s.size();
    tokens.push_back(s.substr(pos, end - pos));
    pos = end;
  }
  return tokens;
}

[[noreturn]] void parse_error(std::string_view where, std::string_view text, std::string_view rule) {
  std::string message;
  if (!where.empty()) message.append(where).append(": ");
  message.append(trim(text)).append(": ").append(rule);
  throw InputError(message);
}

/// Parses a whole token as a number (inf / -inf allowed, NaN rejected).
bool parse_number(std::string_view token, double& value) {
  const char* end = token.data() + token.size();
  const auto result = std::from_chars(token.data(), end, value);
  return result.ec == std::errc() && result.ptr == end && !std::isnan(value);
}

constexpr int kFeistelRounds = 6;
// Stream tags keep the designs' key material apart from the per-dimension draw streams d.
constexpr std::uint64_t kPermutationStreamTag = std::uint64_t{1} << 62;
constexpr std::uint64_t kShiftStreamTag = std::uint64_t{2} << 62;

}  // namespace

std::string_view to_string(DistributionKind kind) { return enum_name(kDistributionKindNames, kind, "unknown"); }

double Distribution::quantile(double u) const {
  double x = a;
  switch (kind) {
    case DistributionKind::fixed:
      break;
    case DistributionKind::uniform: {
      const double lo = std::max(lower, a), hi = std::min(upper, b);
      x = u <= 0 ? lo : (u >= 1 ? hi : lo + u * (hi - lo));
      break;
    }
    case DistributionKind::normal:
    case DistributionKind::lognormal: {
      if (b == 0) break;  // degenerate: a point mass at a
      // The ends of the support exactly (a round trip through Phi^-1 would be off by an ulp).
      if (u <= 0) return kind == DistributionKind::lognormal ? std::max(lower, 0.0) : lower;
      if (u >= 1) return upper;
      double zl, zu;
      standardized_bounds(*this, zl, zu);
      const double z = truncated_standard_quantile(zl, zu, u);
      x = kind == DistributionKind::normal ? a + b * z : a * std::exp(b * z);
      break;
    }
  }
  return std::clamp(x, lower, upper);
}

void Distribution::validate(std::string_view where) const {
  const std::string_view name = to_string(kind);
  require(std::isfinite(a), where, "a", a, "must be finite");
  require(std::isfinite(b), where, "b", b, "must be finite");
  require(!std::isnan(lower), where, "lower", lower, "must be a number");
  require(!std::isnan(upper), where, "upper", upper, "must be a number");
  require(lower < upper, where, "lower", lower,
          "must be < upper = " + format_number(upper));
  switch (kind) {
    case DistributionKind::fixed:
      require(lower <= a && a <= upper, where, "a", a,
              "a fixed value must lie in the truncation interval [" + format_number(lower) + ", " +
                  format_number(upper) + "]");
      break;
    case DistributionKind::uniform:
      require(a < b, where, "a", a, "must be < b = " + format_number(b) + " for uniform");
      require(std::max(lower, a) < std::min(upper, b), where, "lower", lower,
              "the truncation interval [" + format_number(lower) + ", " + format_number(upper) +
                  "] must overlap uniform [" + format_number(a) + ", " + format_number(b) +
                  "] with positive probability");
      break;
    case DistributionKind::normal:
    case DistributionKind::lognormal: {
      require(b >= 0, where, "b", b, "must be >= 0 for " + std::string(name));
      if (kind == DistributionKind::lognormal)
        require(a > 0, where, "a", a, "the median must be > 0 for lognormal");
      bool positive;
      if (b == 0) {
        positive = lower <= a && a <= upper;
      } else {
        double zl, zu;
        standardized_bounds(*this, zl, zu);
        positive = zl < zu && standard_mass(zl, zu) > 0;
      }
      require(positive, where, "lower", lower,
              "the truncation interval [" + format_number(lower) + ", " + format_number(upper) +
                  "] must have positive probability under " + std::string(name) + " (" +
                  format_number(a) + ", " + format_number(b) + ")");
      break;
    }
  }
}

Distribution parse_distribution(std::string_view text, double nominal, std::string_view where) {
  const std::vector<std::string_view> tokens = split_blanks(text);
  if (tokens.empty())
    parse_error(where, text, "empty distribution (expected " + enum_names_text(kDistributionKindNames, ", ", " or ") + ")");

  Distribution d;
  const std::string_view kind = tokens[0];
  if (const std::optional<DistributionKind> k = find_enum(kDistributionKindNames, kind)) d.kind = *k;
  else parse_error(where, text, "unknown distribution '" + std::string(kind) + "' (expected " +
                                    enum_names_text(kDistributionKindNames, ", ", " or ") + ")");

  // Parameter tokens: everything up to "truncate".
  std::size_t end = 1;
  while (end < tokens.size() && tokens[end] != "truncate") ++end;
  const std::size_t n_params = end - 1;
  const std::string form = d.kind == DistributionKind::fixed
                               ? "expected 'fixed' or 'fixed VALUE'"
                               : "expected '" + std::string(kind) + " P%' or '" + std::string(kind) +
                                     (d.kind == DistributionKind::uniform ? " LOW HIGH'"
                                      : d.kind == DistributionKind::normal ? " MEAN STD'"
                                                                           : " MEDIAN LOGSTD'");
  auto number = [&](std::string_view token) {
    double v;
    if (!parse_number(token, v)) parse_error(where, text, "'" + std::string(token) + "' is not a number");
    return v;
  };
  auto require_finite = [&](double v, std::string_view token) {
    if (!std::isfinite(v)) parse_error(where, text, "'" + std::string(token) + "' must be finite");
    return v;
  };

  if (d.kind == DistributionKind::fixed) {
    if (n_params > 1) parse_error(where, text, form);
    d.a = n_params == 1 ? require_finite(number(tokens[1]), tokens[1]) : nominal;
  } else if (n_params == 1 && tokens[1].size() > 1 && tokens[1].back() == '%') {
    const std::string_view pct_token = tokens[1].substr(0, tokens[1].size() - 1);
    const double pct = require_finite(number(pct_token), tokens[1]);
    if (pct < 0) parse_error(where, text, "a relative spread must be >= 0 %");
    const double r = pct / 100.0;
    if (d.kind == DistributionKind::uniform || d.kind == DistributionKind::normal) {
      if (nominal == 0 || !std::isfinite(nominal))
        parse_error(where, text, "a relative spread needs a finite nonzero nominal value, got " +
                                     format_number(nominal));
    }
    switch (d.kind) {
      case DistributionKind::uniform:
        d.a = nominal - std::abs(nominal) * r;
        d.b = nominal + std::abs(nominal) * r;
        break;
      case DistributionKind::normal:
        d.a = nominal;
        d.b = std::abs(nominal) * r;
        break;
      default:  // lognormal: median nominal, log-std r
        d.a = nominal;
        d.b = r;
        break;
    }
  } else if (n_params == 2) {
    d.a = require_finite(number(tokens[1]), tokens[1]);
    d.b = require_finite(number(tokens[2]), tokens[2]);
  } else {
    parse_error(where, text, form);
  }

  if (end < tokens.size()) {  // "truncate LOW HIGH"
    if (tokens.size() - end != 3) parse_error(where, text, "expected 'truncate LOW HIGH' at the end");
    d.lower = number(tokens[end + 1]);
    d.upper = number(tokens[end + 2]);
  }

  d.validate(std::string(where.empty() ? "" : std::string(where) + ": ") + std::string(trim(text)));
  return d;
}

std::string to_string(const Distribution& d) {
  std::string s(to_string(d.kind));
  s.append(" ").append(format_number(d.a));
  if (d.kind != DistributionKind::fixed) s.append(" ").append(format_number(d.b));
  if (d.lower != -kInf || d.upper != kInf)
    s.append(" truncate ").append(format_number(d.lower)).append(" ").append(format_number(d.upper));
  return s;
}

std::string_view to_string(DesignKind kind) { return enum_name(kDesignKindNames, kind, "unknown"); }

DesignKind parse_design(std::string_view text, std::string_view where) {
  if (const std::optional<DesignKind> kind = find_enum(kDesignKindNames, trim(text))) return *kind;
  parse_error(where, text, "unknown design (expected " + enum_names_text(kDesignKindNames, ", ", " or ") + ")");
}

struct Design::SobolState {
  explicit SobolState(int dimensions) : engine(static_cast<std::size_t>(dimensions)) {}
  boost::random::sobol engine;  // fresh, at point 0; copied by point() and never modified
};

Design::Design(DesignKind kind, std::size_t n, int dimensions, std::uint64_t seed,
               bool digital_shift)
    : kind_(kind), n_(n), dimensions_(dimensions), seed_(seed) {
  require(n >= 1, "design", "n", static_cast<double>(n), "must be >= 1");
  require(dimensions >= 0, "design", "dimensions", dimensions, "must be >= 0");
  if (kind == DesignKind::latin_hypercube) {
    // Smallest even width 2h with 2^(2h) >= n: the cycle walk then needs < 4 steps on average.
    half_bits_ = 1;
    while (half_bits_ < 32 && (std::uint64_t{1} << (2 * half_bits_)) < n) ++half_bits_;
    keys_.resize(static_cast<std::size_t>(dimensions) * kFeistelRounds);
    for (int d = 0; d < dimensions; ++d) {
      const CounterRng rng(seed, kPermutationStreamTag | static_cast<std::uint64_t>(d));
      for (int r = 0; r < kFeistelRounds; ++r)
        keys_[static_cast<std::size_t>(d) * kFeistelRounds + r] = rng.bits(r);
    }
  } else if (kind == DesignKind::sobol) {
    constexpr int kMax = static_cast<int>(boost::random::default_sobol_table::max_dimension);
    require(dimensions <= kMax, "design", "dimensions", dimensions,
            "must be <= " + std::to_string(kMax) + " for sobol (Boost's direction-number table)");
    if (dimensions > 0) sobol_ = std::make_shared<const SobolState>(dimensions);
    keys_.assign(static_cast<std::size_t>(dimensions), 0);
    if (digital_shift) {
      for (int d = 0; d < dimensions; ++d)
        keys_[d] = CounterRng(seed, kShiftStreamTag | static_cast<std::uint64_t>(d)).bits(0);
    }
  }
}

std::uint64_t Design::permute(int d, std::uint64_t i) const {
  const unsigned h = half_bits_;
  const std::uint64_t mask = (std::uint64_t{1} << h) - 1;
  const std::uint64_t* key = keys_.data() + static_cast<std::size_t>(d) * kFeistelRounds;
  std::uint64_t x = i;
  do {  // cycle-walking: re-encrypt until back inside [0, n); terminates since it is a bijection
    std::uint64_t left = x >> h, right = x & mask;
    for (int r = 0; r < kFeistelRounds; ++r) {
      const std::uint64_t next = left ^ (mix64(right ^ key[r]) & mask);
      left = right;
      right = next;
    }
    x = (left << h) | right;
  } while (x >= n_);
  return x;
}

void Design::point(std::size_t i, std::span<double> u) const {
  FLGRIP_DEMAND(i < n_);
  FLGRIP_DEMAND(u.size() == static_cast<std::size_t>(dimensions_));
  switch (kind_) {
    case DesignKind::monte_carlo:
      for (int d = 0; d < dimensions_; ++d) u[d] = CounterRng(seed_, d).uniform(i);
      break;
    case DesignKind::latin_hypercube: {
      const double n = static_cast<double>(n_);
      for (int d = 0; d < dimensions_; ++d) {
        const double stratum = static_cast<double>(permute(d, i));
        const double jitter = open_unit(CounterRng(seed_, d).bits(i));
        u[d] = std::clamp((stratum + jitter) / n, 0x1.0p-53, 1.0 - 0x1.0p-53);
      }
      break;
    }
    case DesignKind::sobol: {
      if (dimensions_ == 0) break;
      boost::random::sobol engine = sobol_->engine;  // a private copy: point() stays const
      engine.seed(static_cast<boost::random::sobol::result_type>(i));  // seek to point i
      for (int d = 0; d < dimensions_; ++d) u[d] = open_unit(engine() ^ keys_[d]);
      break;
    }
  }
}

std::vector<double> Design::point(std::size_t i) const {
  std::vector<double> u(static_cast<std::size_t>(dimensions_));
  point(i, u);
  return u;
}

double standard_normal_quantile(double u) {
  if (u <= 0) return -kInf;
  if (u >= 1) return kInf;
  // 1 - u is exact for u >= 0.5, so the upper tail keeps full relative precision.
  return u < 0.5 ? boost::math::quantile(kStandardNormal, u)
                 : -boost::math::quantile(kStandardNormal, 1.0 - u);
}

MultivariateNormal::MultivariateNormal(Eigen::VectorXd mean, const Eigen::MatrixXd& covariance,
                                       std::string_view where)
    : mean_(std::move(mean)) {
  const std::string prefix = where.empty() ? std::string() : std::string(where) + ": ";
  const auto n = mean_.size();
  if (covariance.rows() != n || covariance.cols() != n)
    throw InputError(prefix + "covariance is " + std::to_string(covariance.rows()) + "x" +
                     std::to_string(covariance.cols()) + " but the mean has " +
                     std::to_string(n) + " entries");
  if (n == 0) throw InputError(prefix + "mean: must have at least one entry");
  if (!mean_.allFinite()) throw InputError(prefix + "mean: every entry must be finite");
  if (!covariance.allFinite()) throw InputError(prefix + "covariance: every entry must be finite");
  const double scale = covariance.cwiseAbs().maxCoeff();
  const double asymmetry = (covariance - covariance.transpose()).cwiseAbs().maxCoeff();
  if (asymmetry > 1e-10 * scale)
    throw InputError(prefix + "covariance: max |C - C^T| = " + format_number(asymmetry) +
                     ": must be symmetric (to 1e-10 of its largest entry)");
  const Eigen::LLT<Eigen::MatrixXd> llt(0.5 * (covariance + covariance.transpose()));
  if (llt.info() != Eigen::Success)
    throw InputError(prefix + "covariance: must be positive definite (Cholesky failed)");
  L_ = llt.matrixL();
}

Eigen::VectorXd MultivariateNormal::sample(std::span<const double> u) const {
  FLGRIP_DEMAND(u.size() == static_cast<std::size_t>(mean_.size()));
  Eigen::VectorXd z(mean_.size());
  for (Eigen::Index k = 0; k < z.size(); ++k) z[k] = standard_normal_quantile(u[k]);
  return mean_ + L_.triangularView<Eigen::Lower>() * z;
}

}  // namespace flgrip::robust
