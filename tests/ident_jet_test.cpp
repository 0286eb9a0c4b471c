// Tests of the robot instantiated on ceres::Jet (the identification's instantiation, in
// src/flgrip/ident/nonlinear_ls.cpp): a model made from Jet physical parameters gives the double
// model's values bit for bit, and Jet derivatives wrt the physical parameters equal central
// finite differences of the double model.
#include <gtest/gtest.h>

#include <ceres/jet.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "flgrip/model/dynamics.hpp"
#include "test_support.hpp"

namespace flgrip {
namespace {

constexpr int kParams = 9;  // m1, l1, m2, l2, payload_mass, viscous1, viscous2, coulomb1, coulomb2
using Jet = ceres::Jet<double, kParams>;
using JVec2 = Vec2T<Jet>;

constexpr std::uint64_t kSeed = 20261218;
constexpr int kRandomStates = 200;
constexpr double kRelStep = 1e-6;        // relative central-difference step of a parameter
constexpr double kTolFiniteDiff = 1e-6;  // relative to the scale of the output

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
#define EXPECT_SAME_BITS(a, b) EXPECT_TRUE(same_bits((a), (b))) << (a) << " vs " << (b)

double& field(model::Parameters& p, int i) {
  double* f[kParams] = {&p.m1, &p.l1, &p.m2, &p.l2, &p.payload_mass, &p.viscous[0], &p.viscous[1],
                        &p.coulomb[0], &p.coulomb[1]};
  return *f[i];
}

model::ModelTpl<Jet> jet_model(model::Parameters p) {
  Jet th[kParams];
  for (int i = 0; i < kParams; ++i) th[i] = Jet(field(p, i), i);
  return model::ModelTpl<Jet>::from_physical(th[0], th[1], th[2], th[3], th[4], JVec2(th[5], th[6]),
                                             JVec2(th[7], th[8]), Jet(p.g), Jet(p.coulomb_velocity),
                                             p.has_friction());
}

JVec2 constant(const Vec2& v) { return JVec2(Jet(v[0]), Jet(v[1])); }

TEST(ModelOnJet, ValuesEqualDoubleBitForBitAndParameterDerivativesEqualFiniteDifferences) {
  const model::Parameters p = test::loaded_parameters();
  const model::Model m(p);
  const model::ModelTpl<Jet> mj = jet_model(p);
  const model::LumpedVector pi = m.lumped();
  const model::LumpedVectorTpl<Jet> pij = mj.lumped();
  for (int i = 0; i < model::kNumLumped; ++i) EXPECT_SAME_BITS(pij[i].a, pi[i]);
  test::Draws draws(kSeed);
  for (int n = 0; n < kRandomStates; ++n) {
    const Vec2 q = draws.angles(), dq = draws.uniform2(-3.0, 3.0), ddq = draws.uniform2(-10.0, 10.0);
    const Vec2 tau = draws.uniform2(-0.01, 0.01);
    const model::Trig t = model::Trig::of(q);
    const model::TrigTpl<Jet> tj = model::TrigTpl<Jet>::of(constant(q));
    const Vec2 id = m.inverse_dynamics(t, dq, ddq), fd = m.forward_dynamics(t, dq, tau);
    const JVec2 idj = mj.inverse_dynamics(tj, constant(dq), constant(ddq));
    const JVec2 fdj = mj.forward_dynamics(tj, constant(dq), constant(tau));
    const Jet ej = mj.kinetic_energy(tj, constant(dq)) + mj.potential_energy(tj);
    const double e = m.kinetic_energy(t, dq) + m.potential_energy(t);
    for (int j = 0; j < 2; ++j) {
      EXPECT_SAME_BITS(idj[j].a, id[j]);
      EXPECT_SAME_BITS(fdj[j].a, fd[j]);
      EXPECT_SAME_BITS(mj.tip_position(tj)[j].a, m.tip_position(t)[j]);
    }
    EXPECT_SAME_BITS(ej.a, e);
    for (int i = 0; i < kParams; ++i) {
      model::Parameters pp = p, pm = p;
      const double h = kRelStep * std::max(field(pp, i), 1e-6);
      field(pp, i) += h;
      field(pm, i) -= h;
      const model::Model mp(pp), mm(pm);
      const Vec2 did = (mp.inverse_dynamics(t, dq, ddq) - mm.inverse_dynamics(t, dq, ddq)) / (2 * h);
      const Vec2 dfd = (mp.forward_dynamics(t, dq, tau) - mm.forward_dynamics(t, dq, tau)) / (2 * h);
      const double de = (mp.kinetic_energy(t, dq) + mp.potential_energy(t) - mm.kinetic_energy(t, dq) -
                         mm.potential_energy(t)) / (2 * h);
      const double id_scale = std::max(1e-3, id.cwiseAbs().maxCoeff()) / std::max(field(pp, i), 1e-6);
      const double fd_scale = std::max(1.0, fd.cwiseAbs().maxCoeff()) / std::max(field(pp, i), 1e-6);
      for (int j = 0; j < 2; ++j) {
        EXPECT_NEAR(idj[j].v[i], did[j], kTolFiniteDiff * id_scale) << "state " << n << " parameter " << i;
        EXPECT_NEAR(fdj[j].v[i], dfd[j], kTolFiniteDiff * fd_scale) << "state " << n << " parameter " << i;
      }
      EXPECT_NEAR(ej.v[i], de, kTolFiniteDiff * std::max(1e-4, std::abs(e)) / std::max(field(pp, i), 1e-6));
    }
  }
}

}  // namespace
}  // namespace flgrip
