#pragma once
// Closed-form tracking error of the exactly linearized loop (docs/model.md, "Closed-form error").
// With plant == controller model and the paper's PD (no acceleration feedforward), each joint's
// error e = q_d - q obeys e'' + Kd e' + Kp e = ddq_d(t), e(0) = e'(0) = 0; for the trapezoid,
// ddq_d is a sum of steps at 0, Ta, Tf - Ta, Tf, so e is the matching sum of shifted step responses.
#include "flgrip/trajectory/trapezoid.hpp"

namespace flgrip::sim {

/// Step response s(t) of 1 / (s^2 + kd s + kp) and its derivative, s = s' = 0 for t < 0.
/// Requires kp > 0, kd >= 0; handles under-, critically and over-damped cases.
struct StepResponse {
  double kp, kd;
  double value(double t) const;
  double rate(double t) const;
};

/// e(t) and e'(t) of joint `joint` for the trapezoid `profile` under gains (kp, kd).
double linear_error(const trajectory::TrapezoidProfile& profile, double kp, double kd, double t);
double linear_error_rate(const trajectory::TrapezoidProfile& profile, double kp, double kd, double t);

}  // namespace flgrip::sim
