#include "flgrip/trajectory/fourier.hpp"

#include <cmath>
#include <string>

#include "flgrip/core/error.hpp"

namespace flgrip::trajectory {

FourierTrajectory FourierTrajectory::make(const Vec2& q0, double base_frequency, int harmonics,
                                          const Coefficients& a, const Coefficients& b,
                                          std::string_view where) {
  require(std::isfinite(base_frequency) && base_frequency > 0.0, where, "base_frequency", base_frequency,
          "must be a finite number > 0 Hz");
  require(harmonics >= 1 && harmonics <= kMaxHarmonics, where, "harmonics", harmonics,
          "must be an integer in [1, " + std::to_string(kMaxHarmonics) + "]");
  for (int j = 0; j < 2; ++j) {
    const std::string n = std::to_string(j + 1);
    require(std::isfinite(q0[j]), where, "q" + n + "_start", q0[j], "must be finite");
    for (int l = 0; l < harmonics; ++l) {
      const std::string suffix = n + "_" + std::to_string(l + 1);
      require(std::isfinite(a[l][j]), where, "a" + suffix, a[l][j], "must be finite");
      require(std::isfinite(b[l][j]), where, "b" + suffix, b[l][j], "must be finite");
    }
  }
  FourierTrajectory f;
  f.q0_ = q0;
  f.frequency_ = base_frequency;
  f.harmonics_ = harmonics;
  for (int l = 0; l < harmonics; ++l) {  // unused harmonics stay zero
    f.a_[l] = a[l];
    f.b_[l] = b[l];
  }
  return f;
}

Reference FourierTrajectory::at(double t) const {
  const double w = 2.0 * kPi * frequency_;
  Reference r{q0_, Vec2::Zero(), Vec2::Zero()};
  for (int l = 1; l <= harmonics_; ++l) {
    const double wl = w * l, s = std::sin(wl * t), c = std::cos(wl * t);
    const Vec2& al = a_[l - 1];
    const Vec2& bl = b_[l - 1];
    r.q += (al * s - bl * (c - 1.0)) / wl;
    r.dq += al * c + bl * s;
    r.ddq += wl * (bl * c - al * s);
  }
  return r;
}

}  // namespace flgrip::trajectory
