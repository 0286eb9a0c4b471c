#include "flgrip/sim/linear_error.hpp"

#include <cmath>

#include "flgrip/core/error.hpp"

namespace flgrip::sim {

double StepResponse::value(double t) const {
  FLGRIP_DEMAND(kp > 0.0 && kd >= 0.0);
  if (t <= 0.0) return 0.0;
  const double sigma = 0.5 * kd, disc = kd * kd - 4.0 * kp;
  if (std::abs(disc) <= 1e-12 * 4.0 * kp) {  // critically damped
    return (1.0 - std::exp(-sigma * t) * (1.0 + sigma * t)) / kp;
  }
  if (disc < 0.0) {  // underdamped
    const double wd = std::sqrt(kp - sigma * sigma);
    return (1.0 - std::exp(-sigma * t) * (std::cos(wd * t) + sigma / wd * std::sin(wd * t))) / kp;
  }
  const double sq = std::sqrt(disc), r1 = -sigma + 0.5 * sq, r2 = -sigma - 0.5 * sq;
  return 1.0 / kp + std::exp(r1 * t) / (r1 * (r1 - r2)) + std::exp(r2 * t) / (r2 * (r2 - r1));
}

double StepResponse::rate(double t) const {
  FLGRIP_DEMAND(kp > 0.0 && kd >= 0.0);
  if (t <= 0.0) return 0.0;
  const double sigma = 0.5 * kd, disc = kd * kd - 4.0 * kp;
  if (std::abs(disc) <= 1e-12 * 4.0 * kp) return t * std::exp(-sigma * t);
  if (disc < 0.0) {
    const double wd = std::sqrt(kp - sigma * sigma);
    return std::exp(-sigma * t) * std::sin(wd * t) / wd;
  }
  const double sq = std::sqrt(disc), r1 = -sigma + 0.5 * sq, r2 = -sigma - 0.5 * sq;
  return (std::exp(r1 * t) - std::exp(r2 * t)) / (r1 - r2);
}

namespace {
template <class F>
double superpose(const trajectory::TrapezoidProfile& p, F&& f, double t) {
  const double a = p.qdd_max(), Ta = p.Ta(), Tf = p.Tf();
  return a * (f(t) - f(t - Ta) - f(t - (Tf - Ta)) + f(t - Tf));
}
}  // namespace

double linear_error(const trajectory::TrapezoidProfile& p, double kp, double kd, double t) {
  const StepResponse s{kp, kd};
  return superpose(p, [&](double tt) { return s.value(tt); }, t);
}

double linear_error_rate(const trajectory::TrapezoidProfile& p, double kp, double kd, double t) {
  const StepResponse s{kp, kd};
  return superpose(p, [&](double tt) { return s.rate(tt); }, t);
}

}  // namespace flgrip::sim
