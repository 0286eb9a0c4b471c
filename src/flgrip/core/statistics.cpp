#include "flgrip/core/statistics.hpp"

#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <cmath>
#include <string>

#include "flgrip/core/error.hpp"

namespace flgrip {

std::size_t quantile_rank(std::size_t n, double p) {
  FLGRIP_DEMAND(n >= 1 && p >= 0.0 && p <= 1.0);
  const double x = static_cast<double>(n) * p;
  const double r = std::round(x);
  const double k = std::abs(x - r) <= 1e-9 * std::max(1.0, x) ? r : std::ceil(x);
  return std::clamp<std::size_t>(static_cast<std::size_t>(k), 1, n);
}

double sorted_quantile(std::span<const double> sorted, double p) {
  return sorted[quantile_rank(sorted.size(), p) - 1];
}

double empirical_quantile(std::vector<double> values, double p) {
  std::sort(values.begin(), values.end());
  return sorted_quantile(values, p);
}

Interval wilson_interval(std::size_t successes, std::size_t n, double confidence, std::string_view where) {
  require(successes <= n, where, "successes", static_cast<double>(successes),
          "must not exceed n = " + format_number(static_cast<double>(n)));
  require(confidence > 0.0 && confidence < 1.0, where, "confidence", confidence,
          "must lie in the open interval (0, 1)");
  if (n == 0) return {};
  const double z = boost::math::quantile(boost::math::normal(), 0.5 * (1.0 + confidence));
  const double nn = static_cast<double>(n);
  const double phat = static_cast<double>(successes) / nn;
  const double z2n = z * z / nn;
  const double centre = (phat + 0.5 * z2n) / (1.0 + z2n);
  const double half = z / (1.0 + z2n) * std::sqrt(phat * (1.0 - phat) / nn + 0.25 * z2n / nn);
  Interval out{std::max(0.0, centre - half), std::min(1.0, centre + half)};
  // Algebraically exact, but round-off would leave ~1e-17 instead.
  if (successes == 0) out.low = 0.0;
  if (successes == n) out.high = 1.0;
  return out;
}

}  // namespace flgrip
