#include "flgrip/model/dynamics.hpp"

#include <cmath>

namespace flgrip::model {


Model::Model(const Parameters& parameters) : parameters_(parameters) {
  const LumpedVector pi = lumped_parameters(parameters);
  p1_ = pi[0];
  p2_ = pi[1];
  p3_ = pi[2];
  p4_ = pi[3];
  p5_ = pi[4];
}








double Model::kinetic_energy(const Trig& t, const Vec2& dq) const {
  return 0.5 * dq.dot(mass_matrix(t) * dq);
}

double Model::potential_energy(const Trig& t) const {
  return parameters_.g * (p4_ * t.s1 + p5_ * t.s12);
}

Vec2 Model::tip_position(const Trig& t) const {
  const Parameters& p = parameters_;
  return Vec2(p.l1 * t.c1 + p.l2 * t.c12, p.l1 * t.s1 + p.l2 * t.s12);
}

RegressorMatrix regressor(double g, double coulomb_velocity, const Vec2& q, const Vec2& dq,
                          const Vec2& ddq) {
  const Trig t = Trig::of(q);
  RegressorMatrix Y = RegressorMatrix::Zero();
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
  Y(0, 7) = std::tanh(dq[0] / coulomb_velocity);
  Y(1, 8) = std::tanh(dq[1] / coulomb_velocity);
  return Y;
}

}  // namespace flgrip::model
