#pragma once
// The reference a simulation tracks: the paper's trapezoid or a Fourier excitation. A closed set
// of kinds held by value (no allocation, no virtual call on the simulator's hot path).
#include <array>
#include <string_view>
#include <variant>

#include "flgrip/core/enum_names.hpp"
#include "flgrip/core/types.hpp"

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

/// Which reference a TrajectoryOptions describes: the trapezoid from times (Tf, Ta) or from
/// limits (v_max, a_max), or a Fourier series.
enum class Mode { times, limits, fourier };
inline constexpr EnumNames<Mode, 3> kModeNames{{{Mode::times, "times"}, {Mode::limits, "limits"}, {Mode::fourier, "fourier"}}};

/// A reference as a study describes it, angles in radians: the trapezoid's end points with its
/// times or its limits, or the Fourier series' centre q_start, base frequency, harmonics and
/// coefficients.
struct TrajectoryOptions {
  Mode mode = Mode::times;
  Vec2 q_start = Vec2(deg_to_rad(80.0), deg_to_rad(-30.0));  ///< [rad]; Fourier: the centre q0
  Vec2 q_goal = Vec2(deg_to_rad(45.0), deg_to_rad(-45.0));   ///< [rad]
  double tf = 6.0, ta = 2.0;                                  ///< times [s]
  Vec2 v_max = Vec2::Constant(kInf), a_max = Vec2::Constant(kInf);  ///< limits [rad/s], [rad/s^2]
  double base_frequency = 0.1;  ///< Fourier [Hz]
  int harmonics = 5;            ///< Fourier
  FourierTrajectory::Coefficients a = FourierTrajectory::zero_coefficients(),
                                  b = FourierTrajectory::zero_coefficients();  ///< Fourier [rad/s]

  /// The reference; throws InputError naming `where` for invalid values.
  Trajectory make(std::string_view where) const;
};

}  // namespace flgrip::trajectory
