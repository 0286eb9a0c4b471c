#pragma once
// Excitation trajectories for identification: a finite Fourier series per joint (Swevers et al.,
// 1997), periodic with base angular frequency w = 2 pi f:
//   q_i(t) = q0_i + sum_{l=1..L} [ a_il / (w l) sin(w l t) - b_il / (w l) (cos(w l t) - 1) ],
// so that q_i(0) = q0_i, dq_i(0) = sum_l a_il and ddq_i(0) = w sum_l l b_il. The coefficients
// a, b are velocity amplitudes [rad/s]. Fixed capacity: copying never allocates.
#include <array>
#include <string_view>

#include "flgrip/core/types.hpp"
#include "flgrip/trajectory/trapezoid.hpp"

namespace flgrip::trajectory {

inline constexpr int kMaxHarmonics = 12;

class FourierTrajectory {
 public:
  using Coefficients = std::array<Vec2, kMaxHarmonics>;  ///< [l][joint], rad/s
  /// All-zero coefficients (Eigen vectors are not zeroed by value-initialization).
  static Coefficients zero_coefficients() {
    Coefficients c;
    c.fill(Vec2::Zero());
    return c;
  }

  /// Throws InputError naming `where` and the field unless q0 and the coefficients are finite,
  /// 1 <= harmonics <= kMaxHarmonics and base_frequency > 0 [Hz].
  static FourierTrajectory make(const Vec2& q0, double base_frequency, int harmonics,
                                const Coefficients& a, const Coefficients& b,
                                std::string_view where = "excitation");

  Reference at(double t) const;
  double base_frequency() const { return frequency_; }  ///< [Hz]
  double period() const { return 1.0 / frequency_; }    ///< [s]
  int harmonics() const { return harmonics_; }
  const Vec2& q0() const { return q0_; }
  const Coefficients& a() const { return a_; }
  const Coefficients& b() const { return b_; }

 private:
  Vec2 q0_ = Vec2::Zero();
  double frequency_ = 0.1;
  int harmonics_ = 1;
  Coefficients a_ = zero_coefficients(), b_ = zero_coefficients();
};

}  // namespace flgrip::trajectory
