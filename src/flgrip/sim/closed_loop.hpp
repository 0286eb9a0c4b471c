#pragma once
// The closed-loop right-hand side in error coordinates (internal to sim). State
//   x = [e1, e2, de1, de2, xi1, xi2, E1, E2],  e = q_d - q, xi = int e dt, E = int e^2 dt,
// so that tolerances act on the tracking error itself and RMS error is an exact quadrature.
#include <algorithm>
#include <array>
#include <limits>

#include "flgrip/control/controller.hpp"
#include "flgrip/model/dynamics.hpp"
#include "flgrip/trajectory/trajectory.hpp"

namespace flgrip::sim {

inline constexpr int kStateSize = 8;
using State = std::array<double, kStateSize>;

/// Everything known at one instant of the closed loop.
struct Signals {
  trajectory::Reference ref;
  Vec2 q, dq, e, de, ddq;
  control::Command command;
};

class ClosedLoop {
 public:
  ClosedLoop(const model::Model& plant, const control::Controller& controller,
             const trajectory::Trajectory& reference)
      : plant_(plant), controller_(controller), reference_(reference) {}

  /// Sets the segment being integrated: its trajectory phase and, for a digital controller,
  /// the torque held over it.
  void begin_segment(trajectory::Phase phase, const control::Command* held) {
    phase_ = phase;
    cache_t_ = std::numeric_limits<double>::quiet_NaN();
    held_ = held != nullptr;
    if (held_) held_command_ = *held;
  }

  /// dx/dt at (x, t) (odeint system signature).
  void operator()(const State& x, State& dx, double t) const {
    const trajectory::Reference ref = reference_.at(t, phase_);
    const Vec2 e(x[0], x[1]), de(x[2], x[3]);
    const Vec2 q = ref.q - e, dq = ref.dq - de;
    const model::Trig trig = model::Trig::of(q);
    const control::Command cmd = command(trig, dq, e, de, Vec2(x[4], x[5]), ref);
    const Vec2 ddq = plant_.forward_dynamics(trig, dq, cmd.tau);
    cache_t_ = t;  // an explicit RK step ends with an evaluation at the accepted point
    std::copy(x.begin(), x.begin() + 6, cache_x_.begin());
    cache_command_ = cmd;
    dx[0] = de[0];
    dx[1] = de[1];
    dx[2] = ref.ddq[0] - ddq[0];
    dx[3] = ref.ddq[1] - ddq[1];
    if (!held_ && controller_.has_integral()) {
      const Vec2 r = controller_.integral_rate(e, cmd);
      dx[4] = r[0];
      dx[5] = r[1];
    } else {
      dx[4] = dx[5] = 0.0;  // the digital controller keeps its integral in DigitalState
    }
    dx[6] = e[0] * e[0];
    dx[7] = e[1] * e[1];
  }

  /// All signals at (x, t).
  Signals signals(const State& x, double t) const {
    Signals s;
    s.ref = reference_.at(t, phase_);
    s.e = Vec2(x[0], x[1]);
    s.de = Vec2(x[2], x[3]);
    s.q = s.ref.q - s.e;
    s.dq = s.ref.dq - s.de;
    const model::Trig trig = model::Trig::of(s.q);
    s.command = command(trig, s.dq, s.e, s.de, Vec2(x[4], x[5]), s.ref);
    s.ddq = plant_.forward_dynamics(trig, s.dq, s.command.tau);
    return s;
  }

  /// The applied torque at (x, t) without the plant's acceleration (cheaper than signals()).
  control::Command command_at(const State& x, double t) const {
    if (t == cache_t_ && std::equal(cache_x_.begin(), cache_x_.end(), x.begin())) return cache_command_;
    const trajectory::Reference ref = reference_.at(t, phase_);
    const Vec2 e(x[0], x[1]), de(x[2], x[3]);
    const Vec2 q = ref.q - e;
    return command(model::Trig::of(q), ref.dq - de, e, de, Vec2(x[4], x[5]), ref);
  }

 private:
  control::Command command(const model::Trig& trig, const Vec2& dq, const Vec2& e, const Vec2& de,
                           const Vec2& xi, const trajectory::Reference& ref) const {
    if (held_) return held_command_;
    return controller_.evaluate(trig, dq, e, de, xi, ref.ddq);
  }

  const model::Model& plant_;
  const control::Controller& controller_;
  const trajectory::Trajectory& reference_;
  trajectory::Phase phase_ = trajectory::Phase::accelerate;
  bool held_ = false;
  control::Command held_command_;
  // The command of the latest RHS evaluation, reused by command_at() at the same point.
  mutable double cache_t_ = std::numeric_limits<double>::quiet_NaN();
  mutable std::array<double, 6> cache_x_{};
  mutable control::Command cache_command_;
};

}  // namespace flgrip::sim
