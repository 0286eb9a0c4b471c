#pragma once
// The reference a simulation tracks: the paper's trapezoid or a Fourier excitation. A closed set
// of kinds held by value (no allocation, no virtual call on the simulator's hot path).
#include <array>
#include <variant>

#include "flgrip/trajectory/fourier.hpp"
#include "flgrip/trajectory/trapezoid.hpp"

namespace flgrip::trajectory {

class Trajectory {
 public:
  Trajectory(const TrapezoidTrajectory& trapezoid) : kind_(trapezoid) {}  // NOLINT: implicit by design
  Trajectory(const FourierTrajectory& fourier) : kind_(fourier) {}        // NOLINT

  bool is_trapezoid() const { return std::holds_alternative<TrapezoidTrajectory>(kind_); }
  bool is_fourier() const { return std::holds_alternative<FourierTrajectory>(kind_); }
  /// The trapezoid; requires is_trapezoid().
  const TrapezoidTrajectory& trapezoid() const;
  /// The Fourier excitation; requires is_fourier().
  const FourierTrajectory& fourier() const;

  /// q, dq, ddq at t, with the given phase's formula for a trapezoid (the phase is ignored by a
  /// Fourier series, which is smooth).
  Reference at(double t, Phase phase) const {
    if (const auto* tr = std::get_if<TrapezoidTrajectory>(&kind_)) return tr->at(t, phase);
    return std::get<FourierTrajectory>(kind_).at(t);
  }
  Reference at(double t) const { return at(t, phase_at(t)); }
  /// The trapezoid's phase; a Fourier excitation is one `cruise` phase.
  Phase phase_at(double t) const { return is_trapezoid() ? trapezoid().phase_at(t) : Phase::cruise; }

  /// Times > 0 where the reference acceleration jumps, ascending (the simulator restarts its
  /// integrator there); `count` of them are valid.
  struct Breakpoints {
    std::array<double, 3> times{};
    int count = 0;
  };
  Breakpoints breakpoints() const;

  // Trapezoid accessors (require is_trapezoid()), kept for the many callers of the paper's move.
  const TrapezoidProfile& joint(int i) const { return trapezoid().joint(i); }
  double Tf() const { return trapezoid().Tf(); }
  double Ta() const { return trapezoid().Ta(); }

 private:
  std::variant<TrapezoidTrajectory, FourierTrajectory> kind_;
};

}  // namespace flgrip::trajectory
