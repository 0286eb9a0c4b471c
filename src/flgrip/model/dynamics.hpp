#pragma once
// Rigid-body dynamics of the gripper, M(q) ddq + C(q, dq) dq + G(q) + F(dq) = tau, derived in
// docs/model.md from the paper's Lagrangian (eq. 1-6). The paper's printed C21 has the wrong sign
// (docs/model.md, "Errata"); this code follows the derivation. Angles: q1 = phi from the x axis,
// q2 = theta relative to link 1; gravity along -y.
#include <cmath>

#include "flgrip/core/types.hpp"
#include "flgrip/model/parameters.hpp"

namespace flgrip::model {

/// Sines and cosines of q1, q2 and q1 + q2, computed once per state and shared by the plant and
/// the controller's model.
struct Trig {
  double s1, c1, s2, c2, s12, c12;
  static Trig of(const Vec2& q);
};

/// Parameters pre-combined into the coefficients the equations use; cheap to copy, immutable.
/// Construct once per parameter set, then evaluate at any state (Pinocchio-style model/data split).
class Model {
 public:
  explicit Model(const Parameters& parameters);

  const Parameters& parameters() const { return parameters_; }

  Mat2 mass_matrix(const Trig& t) const;                          ///< M(q) [kg m^2]
  Mat2 coriolis_matrix(const Trig& t, const Vec2& dq) const;      ///< C(q, dq), Christoffel form
  Vec2 coriolis_torque(const Trig& t, const Vec2& dq) const;      ///< C(q, dq) dq [N m]
  Vec2 gravity_torque(const Trig& t) const;                       ///< G(q) = dV/dq [N m]
  Vec2 friction_torque(const Vec2& dq) const;                     ///< F(dq), smooth [N m]
  /// tau = M ddq + C dq + G + F.
  Vec2 inverse_dynamics(const Trig& t, const Vec2& dq, const Vec2& ddq) const;
  /// ddq = M^-1 (tau - C dq - G - F); M is 2x2 SPD so this is an explicit inverse.
  Vec2 forward_dynamics(const Trig& t, const Vec2& dq, const Vec2& tau) const;

  double kinetic_energy(const Trig& t, const Vec2& dq) const;     ///< [J]
  double potential_energy(const Trig& t) const;                   ///< [J], zero at y = 0
  Vec2 tip_position(const Trig& t) const;                         ///< (x, y) of the tip [m]

  // Convenience overloads taking q.
  Mat2 mass_matrix(const Vec2& q) const { return mass_matrix(Trig::of(q)); }
  Vec2 inverse_dynamics(const Vec2& q, const Vec2& dq, const Vec2& ddq) const {
    return inverse_dynamics(Trig::of(q), dq, ddq);
  }
  Vec2 forward_dynamics(const Vec2& q, const Vec2& dq, const Vec2& tau) const {
    return forward_dynamics(Trig::of(q), dq, tau);
  }
  double total_energy(const Vec2& q, const Vec2& dq) const {
    const Trig t = Trig::of(q);
    return kinetic_energy(t, dq) + potential_energy(t);
  }
  Vec2 tip_position(const Vec2& q) const { return tip_position(Trig::of(q)); }

 private:
  Parameters parameters_;
  double p1_, p2_, p3_, p4_, p5_;  // lumped inertial coefficients, see lumped_parameters()
};

using RegressorMatrix = Eigen::Matrix<double, 2, kNumLumped>;

/// Y(q, dq, ddq) with tau = Y pi for pi = lumped_parameters(p); depends on g and coulomb_velocity,
/// which are taken as known.
RegressorMatrix regressor(double g, double coulomb_velocity, const Vec2& q, const Vec2& dq,
                          const Vec2& ddq);

// ---- inline definitions (hot path of every simulation) ----

inline Trig Trig::of(const Vec2& q) {
  Trig t;
  t.s1 = std::sin(q[0]);
  t.c1 = std::cos(q[0]);
  t.s2 = std::sin(q[1]);
  t.c2 = std::cos(q[1]);
  t.s12 = t.s1 * t.c2 + t.c1 * t.s2;
  t.c12 = t.c1 * t.c2 - t.s1 * t.s2;
  return t;
}

// docs/model.md eq. (M): M11 = p1 + p2 + 2 p3 c2, M12 = p2 + p3 c2, M22 = p2.
inline Mat2 Model::mass_matrix(const Trig& t) const {
  const double m12 = p2_ + p3_ * t.c2;
  Mat2 M;
  M << p1_ + p2_ + 2.0 * p3_ * t.c2, m12, m12, p2_;
  return M;
}

// docs/model.md eq. (C): h = p3 s2; C = [-h dq2, -h (dq1 + dq2); h dq1, 0].
inline Mat2 Model::coriolis_matrix(const Trig& t, const Vec2& dq) const {
  const double h = p3_ * t.s2;
  Mat2 C;
  C << -h * dq[1], -h * (dq[0] + dq[1]), h * dq[0], 0.0;
  return C;
}

inline Vec2 Model::coriolis_torque(const Trig& t, const Vec2& dq) const {
  const double h = p3_ * t.s2;
  return Vec2(-h * dq[1] * (2.0 * dq[0] + dq[1]), h * dq[0] * dq[0]);
}

inline Vec2 Model::gravity_torque(const Trig& t) const {
  const double g = parameters_.g;
  return Vec2(g * (p4_ * t.c1 + p5_ * t.c12), g * p5_ * t.c12);
}

inline Vec2 Model::friction_torque(const Vec2& dq) const {
  const Parameters& p = parameters_;
  if (!p.has_friction()) return Vec2::Zero();
  const double v = p.coulomb_velocity;
  return Vec2(p.viscous[0] * dq[0] + p.coulomb[0] * std::tanh(dq[0] / v),
              p.viscous[1] * dq[1] + p.coulomb[1] * std::tanh(dq[1] / v));
}

inline Vec2 Model::inverse_dynamics(const Trig& t, const Vec2& dq, const Vec2& ddq) const {
  return mass_matrix(t) * ddq + coriolis_torque(t, dq) + gravity_torque(t) + friction_torque(dq);
}

inline Vec2 Model::forward_dynamics(const Trig& t, const Vec2& dq, const Vec2& tau) const {
  const Vec2 rhs = tau - coriolis_torque(t, dq) - gravity_torque(t) - friction_torque(dq);
  const double m11 = p1_ + p2_ + 2.0 * p3_ * t.c2, m12 = p2_ + p3_ * t.c2, m22 = p2_;
  const double inv_det = 1.0 / (m11 * m22 - m12 * m12);
  return Vec2((m22 * rhs[0] - m12 * rhs[1]) * inv_det, (m11 * rhs[1] - m12 * rhs[0]) * inv_det);
}

}  // namespace flgrip::model
