#pragma once
// Rigid-body dynamics of the gripper, M(q) ddq + C(q, dq) dq + G(q) + F(dq) = tau, derived in
// docs/model.md from the paper's Lagrangian (eq. 1-6). The paper's printed C21 has the wrong sign
// (docs/model.md, "Errata"); this code follows the derivation. Angles: q1 = phi from the x axis,
// q2 = theta relative to link 1; gravity along -y.
//
// Written once on any number type S, as Pinocchio's ModelTpl<Scalar>: `Model` is ModelTpl<double>
// (simulation), ModelTpl<sim::Dual> gives the CVODES sensitivities, ModelTpl<ceres::Jet> the
// identification's derivatives. A Scalar S must provide: construction from double; + - * / with
// S and with double (a Dual or Jet converts the double); unary -; sin, cos and tanh found by
// argument-dependent lookup (or std:: for double); the comparisons < > != returning something
// select() of core/scalar.hpp accepts; and Eigen::NumTraits<S>. The code takes no branch on an S
// value, so that a SIMD batch of doubles can be S; the only branch is on the structural flag
// `has_friction()`, fixed when the model is made.
#include <cmath>

#include "flgrip/core/scalar.hpp"
#include "flgrip/core/types.hpp"
#include "flgrip/model/parameters.hpp"

namespace flgrip::model {

/// Sines and cosines of q1, q2 and q1 + q2, computed once per state and shared by the plant and
/// the controller's model.
template <class S>
struct TrigTpl {
  S s1, c1, s2, c2, s12, c12;
  static TrigTpl of(const Vec2T<S>& q);
};
using Trig = TrigTpl<double>;

/// Parameters pre-combined into the coefficients the equations use; cheap to copy, immutable.
/// Construct once per parameter set, then evaluate at any state (Pinocchio-style model/data split).
template <class S>
class ModelTpl {
 public:
  using Scalar = S;
  using Vec2 = Vec2T<S>;
  using Mat2 = Mat2T<S>;
  using Trig = TrigTpl<S>;

  /// All coefficients zero, no friction (a placeholder to assign to).
  ModelTpl() = default;
  /// From validated physical parameters; the coefficients are computed in double, then converted.
  explicit ModelTpl(const Parameters& parameters);
  /// From physical parameters on S (Ceres differentiates through this): pi = lumped_parameters
  /// of (m1, l1, m2, l2, payload_mass, viscous, coulomb); `friction` is the structural flag that
  /// the friction terms are evaluated.
  static ModelTpl from_physical(const S& m1, const S& l1, const S& m2, const S& l2, const S& payload_mass,
                                const Vec2& viscous, const Vec2& coulomb, const S& g,
                                const S& coulomb_velocity, bool friction);
  /// The same model on another scalar T (constructible from S), as Pinocchio's model.cast<T>().
  template <class T>
  ModelTpl<T> cast() const;

  /// p1..p5, viscous1, viscous2, coulomb1, coulomb2 (docs/model.md, "Lumped parameters").
  LumpedVectorTpl<S> lumped() const;
  bool has_friction() const { return friction_; }

  Mat2 mass_matrix(const Trig& t) const;                          ///< M(q) [kg m^2]
  Mat2 coriolis_matrix(const Trig& t, const Vec2& dq) const;      ///< C(q, dq), Christoffel form
  Vec2 coriolis_torque(const Trig& t, const Vec2& dq) const;      ///< C(q, dq) dq [N m]
  Vec2 gravity_torque(const Trig& t) const;                       ///< G(q) = dV/dq [N m]
  Vec2 friction_torque(const Vec2& dq) const;                     ///< F(dq), smooth [N m]
  /// tau = M ddq + C dq + G + F.
  Vec2 inverse_dynamics(const Trig& t, const Vec2& dq, const Vec2& ddq) const;
  /// ddq = M^-1 (tau - C dq - G - F); M is 2x2 SPD so this is an explicit inverse.
  Vec2 forward_dynamics(const Trig& t, const Vec2& dq, const Vec2& tau) const;
  /// The bias torque C dq + G + F, summed as the inverse dynamics at ddq = 0 ((C + G) + F).
  Vec2 bias_torque(const Trig& t, const Vec2& dq) const;
  /// M^-1 r with forward_dynamics' explicit inverse: forward dynamics as M^-1 (tau - bias_torque).
  Vec2 solve_mass(const Trig& t, const Vec2& r) const;

  S kinetic_energy(const Trig& t, const Vec2& dq) const;     ///< [J]
  S potential_energy(const Trig& t) const;                   ///< [J], zero at y = 0
  Vec2 tip_position(const Trig& t) const;                    ///< (x, y) of the tip [m]

  // Convenience overloads taking q.
  Mat2 mass_matrix(const Vec2& q) const { return mass_matrix(Trig::of(q)); }
  Vec2 inverse_dynamics(const Vec2& q, const Vec2& dq, const Vec2& ddq) const {
    return inverse_dynamics(Trig::of(q), dq, ddq);
  }
  Vec2 forward_dynamics(const Vec2& q, const Vec2& dq, const Vec2& tau) const {
    return forward_dynamics(Trig::of(q), dq, tau);
  }
  S total_energy(const Vec2& q, const Vec2& dq) const {
    const Trig t = Trig::of(q);
    return kinetic_energy(t, dq) + potential_energy(t);
  }
  Vec2 tip_position(const Vec2& q) const { return tip_position(Trig::of(q)); }

 private:
  template <class>
  friend class ModelTpl;

  S p1_{0.0}, p2_{0.0}, p3_{0.0}, p4_{0.0}, p5_{0.0};  // lumped inertial coefficients
  S g_{0.0}, l1_{0.0}, l2_{0.0};
  S viscous_[2] = {S(0.0), S(0.0)}, coulomb_[2] = {S(0.0), S(0.0)};
  S coulomb_velocity_{1.0};
  bool friction_ = false;
};

using Model = ModelTpl<double>;

template <class S>
using RegressorMatrixTpl = Eigen::Matrix<S, 2, kNumLumped>;
using RegressorMatrix = RegressorMatrixTpl<double>;

/// Y(q, dq, ddq) with tau = Y pi for pi = lumped_parameters(p); depends on g and coulomb_velocity,
/// which are taken as known.
template <class S>
RegressorMatrixTpl<S> regressor(const S& g, const S& coulomb_velocity, const Vec2T<S>& q,
                                const Vec2T<S>& dq, const Vec2T<S>& ddq);
RegressorMatrix regressor(double g, double coulomb_velocity, const Vec2& q, const Vec2& dq,
                          const Vec2& ddq);

// ---- inline definitions (hot path of every simulation) ----

template <class S>
inline TrigTpl<S> TrigTpl<S>::of(const Vec2T<S>& q) {
  using std::cos;
  using std::sin;
  TrigTpl t;
  t.s1 = sin(q[0]);
  t.c1 = cos(q[0]);
  t.s2 = sin(q[1]);
  t.c2 = cos(q[1]);
  t.s12 = t.s1 * t.c2 + t.c1 * t.s2;
  t.c12 = t.c1 * t.c2 - t.s1 * t.s2;
  return t;
}

template <class S>
inline ModelTpl<S>::ModelTpl(const Parameters& p) {
  const LumpedVector pi = lumped_parameters(p);
  p1_ = S(pi[0]);
  p2_ = S(pi[1]);
  p3_ = S(pi[2]);
  p4_ = S(pi[3]);
  p5_ = S(pi[4]);
  g_ = S(p.g);
  l1_ = S(p.l1);
  l2_ = S(p.l2);
  for (int j = 0; j < 2; ++j) {
    viscous_[j] = S(p.viscous[j]);
    coulomb_[j] = S(p.coulomb[j]);
  }
  coulomb_velocity_ = S(p.coulomb_velocity);
  friction_ = p.has_friction();
}

template <class S>
inline ModelTpl<S> ModelTpl<S>::from_physical(const S& m1, const S& l1, const S& m2, const S& l2,
                                              const S& payload_mass, const Vec2& viscous,
                                              const Vec2& coulomb, const S& g,
                                              const S& coulomb_velocity, bool friction) {
  const LumpedVectorTpl<S> pi =
      lumped_parameters(m1, l1, m2, l2, payload_mass, viscous[0], viscous[1], coulomb[0], coulomb[1]);
  ModelTpl m;
  m.p1_ = pi[0];
  m.p2_ = pi[1];
  m.p3_ = pi[2];
  m.p4_ = pi[3];
  m.p5_ = pi[4];
  m.g_ = g;
  m.l1_ = l1;
  m.l2_ = l2;
  for (int j = 0; j < 2; ++j) {
    m.viscous_[j] = pi[5 + j];
    m.coulomb_[j] = pi[7 + j];
  }
  m.coulomb_velocity_ = coulomb_velocity;
  m.friction_ = friction;
  return m;
}

template <class S>
template <class T>
inline ModelTpl<T> ModelTpl<S>::cast() const {
  ModelTpl<T> m;
  m.p1_ = T(p1_);
  m.p2_ = T(p2_);
  m.p3_ = T(p3_);
  m.p4_ = T(p4_);
  m.p5_ = T(p5_);
  m.g_ = T(g_);
  m.l1_ = T(l1_);
  m.l2_ = T(l2_);
  for (int j = 0; j < 2; ++j) {
    m.viscous_[j] = T(viscous_[j]);
    m.coulomb_[j] = T(coulomb_[j]);
  }
  m.coulomb_velocity_ = T(coulomb_velocity_);
  m.friction_ = friction_;
  return m;
}

template <class S>
inline LumpedVectorTpl<S> ModelTpl<S>::lumped() const {
  LumpedVectorTpl<S> pi;
  pi << p1_, p2_, p3_, p4_, p5_, viscous_[0], viscous_[1], coulomb_[0], coulomb_[1];
  return pi;
}

// docs/model.md eq. (M): M11 = p1 + p2 + 2 p3 c2, M12 = p2 + p3 c2, M22 = p2.
template <class S>
inline Mat2T<S> ModelTpl<S>::mass_matrix(const Trig& t) const {
  const S m12 = p2_ + p3_ * t.c2;
  Mat2 M;
  M << p1_ + p2_ + 2.0 * p3_ * t.c2, m12, m12, p2_;
  return M;
}

// docs/model.md eq. (C): h = p3 s2; C = [-h dq2, -h (dq1 + dq2); h dq1, 0].
template <class S>
inline Mat2T<S> ModelTpl<S>::coriolis_matrix(const Trig& t, const Vec2& dq) const {
  const S h = p3_ * t.s2;
  Mat2 C;
  C << -h * dq[1], -h * (dq[0] + dq[1]), h * dq[0], S(0.0);
  return C;
}

template <class S>
inline Vec2T<S> ModelTpl<S>::coriolis_torque(const Trig& t, const Vec2& dq) const {
  const S h = p3_ * t.s2;
  return Vec2(-h * dq[1] * (2.0 * dq[0] + dq[1]), h * dq[0] * dq[0]);
}

template <class S>
inline Vec2T<S> ModelTpl<S>::gravity_torque(const Trig& t) const {
  return Vec2(g_ * (p4_ * t.c1 + p5_ * t.c12), g_ * p5_ * t.c12);
}

template <class S>
inline Vec2T<S> ModelTpl<S>::friction_torque(const Vec2& dq) const {
  using std::tanh;
  if (!friction_) return Vec2::Zero();
  const S& v = coulomb_velocity_;
  return Vec2(viscous_[0] * dq[0] + coulomb_[0] * tanh(dq[0] / v),
              viscous_[1] * dq[1] + coulomb_[1] * tanh(dq[1] / v));
}

template <class S>
inline Vec2T<S> ModelTpl<S>::inverse_dynamics(const Trig& t, const Vec2& dq, const Vec2& ddq) const {
  return mass_matrix(t) * ddq + coriolis_torque(t, dq) + gravity_torque(t) + friction_torque(dq);
}

template <class S>
inline Vec2T<S> ModelTpl<S>::bias_torque(const Trig& t, const Vec2& dq) const {
  return coriolis_torque(t, dq) + gravity_torque(t) + friction_torque(dq);
}

template <class S>
inline Vec2T<S> ModelTpl<S>::solve_mass(const Trig& t, const Vec2& r) const {
  const S m11 = p1_ + p2_ + 2.0 * p3_ * t.c2, m12 = p2_ + p3_ * t.c2, m22 = p2_;
  const S inv_det = 1.0 / (m11 * m22 - m12 * m12);
  return Vec2((m22 * r[0] - m12 * r[1]) * inv_det, (m11 * r[1] - m12 * r[0]) * inv_det);
}

template <class S>
inline Vec2T<S> ModelTpl<S>::forward_dynamics(const Trig& t, const Vec2& dq, const Vec2& tau) const {
  const Vec2 rhs = tau - coriolis_torque(t, dq) - gravity_torque(t) - friction_torque(dq);
  return solve_mass(t, rhs);
}

template <class S>
inline S ModelTpl<S>::kinetic_energy(const Trig& t, const Vec2& dq) const {
  return 0.5 * dq.dot(mass_matrix(t) * dq);
}

template <class S>
inline S ModelTpl<S>::potential_energy(const Trig& t) const {
  return g_ * (p4_ * t.s1 + p5_ * t.s12);
}

template <class S>
inline Vec2T<S> ModelTpl<S>::tip_position(const Trig& t) const {
  return Vec2(l1_ * t.c1 + l2_ * t.c12, l1_ * t.s1 + l2_ * t.s12);
}

template <class S>
inline RegressorMatrixTpl<S> regressor(const S& g, const S& coulomb_velocity, const Vec2T<S>& q,
                                       const Vec2T<S>& dq, const Vec2T<S>& ddq) {
  using std::tanh;
  const TrigTpl<S> t = TrigTpl<S>::of(q);
  RegressorMatrixTpl<S> Y = RegressorMatrixTpl<S>::Zero();
  // p1: M11 contribution.
  Y(0, 0) = ddq[0];
  // p2: appears in M11, M12, M22.
  Y(0, 1) = ddq[0] + ddq[1];
  Y(1, 1) = ddq[0] + ddq[1];
  // p3: 2 c2 in M11, c2 in M12, and the Coriolis/centrifugal terms.
  Y(0, 2) = t.c2 * (2.0 * ddq[0] + ddq[1]) - t.s2 * dq[1] * (2.0 * dq[0] + dq[1]);
  Y(1, 2) = t.c2 * ddq[0] + t.s2 * dq[0] * dq[0];
  // p4, p5: gravity.
  Y(0, 3) = g * t.c1;
  Y(0, 4) = g * t.c12;
  Y(1, 4) = g * t.c12;
  // Friction: viscous then Coulomb, per joint.
  Y(0, 5) = dq[0];
  Y(1, 6) = dq[1];
  Y(0, 7) = tanh(dq[0] / coulomb_velocity);
  Y(1, 8) = tanh(dq[1] / coulomb_velocity);
  return Y;
}

}  // namespace flgrip::model
