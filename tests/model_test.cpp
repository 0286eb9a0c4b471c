// Tests of src/model: the gripper's rigid-body dynamics against the paper's equations, against an
// independent Lagrangian built here from the link geometry (paper eq. 1-6), and against the
// structural identities of manipulator dynamics.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "flgrip/model/dynamics.hpp"
#include "flgrip/model/parameters.hpp"
#include "test_support.hpp"

namespace flgrip {
namespace {

using model::Model;
using model::Parameters;
using model::Trig;
using test::Draws;

constexpr std::uint64_t kSeed = 20240611;
constexpr int kRandomStates = 1000;

// Tolerances, each relative to the scale named next to its use.
constexpr double kTolRoundoff = 1e-12;     // two algebraically equal double computations
constexpr double kTolFiniteDiff = 1e-7;    // central differences of smooth functions, h ~ 1e-5
constexpr double kTolNestedDiff = 1e-6;    // second derivatives by nested central differences
constexpr double kTolPaperRounding = 5e-5; // the paper prints tip coordinates to 1e-4 m

Parameters paper_parameters() { return Parameters{}; }

// ---- an independent Lagrangian, written from the paper's geometry (eq. 1) ------------------
// Uniform rods: centre of mass at mid-length, inertia m l^2 / 12 about it; a point payload at the
// tip. Nothing here uses the lumped coefficients of src/model.

struct Geometry {
  Vec2 cm1, cm2, tip;           // positions [m]
  Vec2 v_cm1, v_cm2, v_tip;     // velocities [m/s]
};

Geometry geometry(const Parameters& p, const Vec2& q, const Vec2& dq) {
  const double a = q[0], b = q[0] + q[1], wa = dq[0], wb = dq[0] + dq[1];
  const Vec2 u1(std::cos(a), std::sin(a)), u12(std::cos(b), std::sin(b));
  const Vec2 n1(-std::sin(a), std::cos(a)), n12(-std::sin(b), std::cos(b));
  Geometry g;
  g.cm1 = 0.5 * p.l1 * u1;
  g.cm2 = p.l1 * u1 + 0.5 * p.l2 * u12;
  g.tip = p.l1 * u1 + p.l2 * u12;
  g.v_cm1 = 0.5 * p.l1 * wa * n1;
  g.v_cm2 = p.l1 * wa * n1 + 0.5 * p.l2 * wb * n12;
  g.v_tip = p.l1 * wa * n1 + p.l2 * wb * n12;
  return g;
}

double kinetic_energy_rods(const Parameters& p, const Vec2& q, const Vec2& dq) {
  const Geometry g = geometry(p, q, dq);
  const double w1 = dq[0], w2 = dq[0] + dq[1];
  return 0.5 * p.m1 * g.v_cm1.squaredNorm() + 0.5 * (p.m1 * p.l1 * p.l1 / 12.0) * w1 * w1 +
         0.5 * p.m2 * g.v_cm2.squaredNorm() + 0.5 * (p.m2 * p.l2 * p.l2 / 12.0) * w2 * w2 +
         0.5 * p.payload_mass * g.v_tip.squaredNorm();
}

double potential_energy_rods(const Parameters& p, const Vec2& q) {
  const Geometry g = geometry(p, q, Vec2::Zero());
  return p.g * (p.m1 * g.cm1[1] + p.m2 * g.cm2[1] + p.payload_mass * g.tip[1]);
}

// Paper eq. (8), (10), (11) as printed (no payload, no friction).
Mat2 paper_mass_matrix(const Parameters& p, const Vec2& q) {
  const double c2 = std::cos(q[1]);
  const double m12 = p.m2 * p.l2 * p.l2 / 3.0 + 0.5 * p.m2 * p.l1 * p.l2 * c2;
  Mat2 M;
  M << p.m1 * p.l1 * p.l1 / 3.0 + p.m2 * p.l2 * p.l2 / 3.0 + p.m2 * p.l1 * p.l1 +
           p.m2 * p.l1 * p.l2 * c2,
      m12, m12, p.m2 * p.l2 * p.l2 / 3.0;
  return M;
}

Mat2 paper_coriolis_matrix_as_printed(const Parameters& p, const Vec2& q, const Vec2& dq) {
  const double h = 0.5 * p.m2 * p.l1 * p.l2 * std::sin(q[1]);
  Mat2 C;
  C << -h * dq[1], -h * (dq[0] + dq[1]), -h * dq[0], 0.0;  // C21 with the paper's sign
  return C;
}

Vec2 paper_gravity(const Parameters& p, const Vec2& q) {
  const double c1 = std::cos(q[0]), c12 = std::cos(q[0] + q[1]);
  return Vec2((0.5 * p.m1 * p.l1 + p.m2 * p.l1) * p.g * c1 + 0.5 * p.m2 * p.l2 * p.g * c12,
              0.5 * p.m2 * p.l2 * p.g * c12);
}

// dM/dt along dq by central differences of M(q + s dq) in s.
Mat2 mass_matrix_rate(const Model& m, const Vec2& q, const Vec2& dq) {
  const double h = 1e-5;
  return (m.mass_matrix(Vec2(q + h * dq)) - m.mass_matrix(Vec2(q - h * dq))) / (2.0 * h);
}

double lumped_p3(const Parameters& p) { return model::lumped_parameters(p)[2]; }

// Scale of gravity torques: the largest |G1| (arm horizontal, stretched).
double gravity_scale(const Parameters& p) {
  const model::LumpedVector pi = model::lumped_parameters(p);
  return p.g * (pi[3] + pi[4]);
}

class ModelOnParameterSets : public ::testing::TestWithParam<bool> {
 protected:
  Parameters params() const { return GetParam() ? test::loaded_parameters() : paper_parameters(); }
};

INSTANTIATE_TEST_SUITE_P(Model, ModelOnParameterSets, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& p) {  // not `info`: the macro's own
                           return p.param ? std::string("PayloadAndFriction")
                                          : std::string("PaperTable1");
                         });

// ---- structure ------------------------------------------------------------------------------

// 1000 random q per parameter set.
TEST_P(ModelOnParameterSets, MassMatrixIsSymmetricPositiveDefinite) {
  const Model m(params());
  Draws draws(kSeed);
  for (int n = 0; n < kRandomStates; ++n) {
    const Vec2 q = draws.angles();
    const Mat2 M = m.mass_matrix(q);
    EXPECT_EQ(M(0, 1), M(1, 0)) << "q = " << q.transpose();
    const Eigen::SelfAdjointEigenSolver<Mat2> eig(M);
    EXPECT_GT(eig.eigenvalues()[0], 0.0) << "q = " << q.transpose();
  }
}

// 1000 random (q, dq) per parameter set; N = dM/dt - 2 C must satisfy N + N^T = 0.
TEST_P(ModelOnParameterSets, MassRateMinusTwiceCoriolisIsSkewSymmetric) {
  const Parameters p = params();
  const Model m(p);
  const double p3 = lumped_p3(p);
  Draws draws(kSeed, 1);
  for (int n = 0; n < kRandomStates; ++n) {
    const Vec2 q = draws.angles(), dq = draws.uniform2(-5.0, 5.0);
    const Mat2 N = mass_matrix_rate(m, q, dq) - 2.0 * m.coriolis_matrix(Trig::of(q), dq);
    EXPECT_LE((N + N.transpose()).norm(), kTolFiniteDiff * p3 * dq.norm())
        << "q = " << q.transpose() << ", dq = " << dq.transpose();
  }
}

// 1000 random (q, dq) per parameter set.
TEST_P(ModelOnParameterSets, CoriolisTorqueIsCoriolisMatrixTimesVelocity) {
  const Parameters p = params();
  const Model m(p);
  Draws draws(kSeed, 2);
  for (int n = 0; n < kRandomStates; ++n) {
    const Vec2 q = draws.angles(), dq = draws.uniform2(-5.0, 5.0);
    const Trig t = Trig::of(q);
    const Vec2 expected = m.coriolis_matrix(t, dq) * dq;
    EXPECT_LE((m.coriolis_torque(t, dq) - expected).norm(),
              kTolRoundoff * lumped_p3(p) * dq.squaredNorm());
  }
}

// 1000 random (q, dq, tau) and (q, dq, ddq) per parameter set.
TEST_P(ModelOnParameterSets, ForwardAndInverseDynamicsAreInverses) {
  const Parameters p = params();
  const Model m(p);
  Draws draws(kSeed, 3);
  for (int n = 0; n < kRandomStates; ++n) {
    const Vec2 q = draws.angles(), dq = draws.uniform2(-5.0, 5.0);
    const Vec2 tau = draws.uniform2(-0.01, 0.01), ddq = draws.uniform2(-20.0, 20.0);
    const Trig t = Trig::of(q);
    // Rounding scale: the torques that cancel inside the computation.
    const Vec2 bias = m.coriolis_torque(t, dq) + m.gravity_torque(t) + m.friction_torque(dq);
    const Vec2 tau_back = m.inverse_dynamics(t, dq, m.forward_dynamics(t, dq, tau));
    EXPECT_LE((tau_back - tau).norm(), kTolRoundoff * (tau.norm() + bias.norm()));
    const Vec2 tau_of_ddq = m.inverse_dynamics(t, dq, ddq);
    const Vec2 ddq_back = m.forward_dynamics(t, dq, tau_of_ddq);
    const Vec2 ddq_scale = m.mass_matrix(t).inverse() * Vec2(tau_of_ddq.cwiseAbs() + bias.cwiseAbs());
    EXPECT_LE((ddq_back - ddq).norm(), kTolRoundoff * (ddq.norm() + ddq_scale.norm()));
  }
}

// 1000 random (q, dq, ddq) per parameter set: tau = Y(q, dq, ddq) pi.
TEST_P(ModelOnParameterSets, RegressorTimesLumpedParametersIsInverseDynamics) {
  const Parameters p = params();
  const Model m(p);
  const model::LumpedVector pi = model::lumped_parameters(p);
  Draws draws(kSeed, 4);
  for (int n = 0; n < kRandomStates; ++n) {
    const Vec2 q = draws.angles(), dq = draws.uniform2(-5.0, 5.0), ddq = draws.uniform2(-20.0, 20.0);
    const Vec2 tau = m.inverse_dynamics(q, dq, ddq);
    const Vec2 tau_y = model::regressor(p.g, p.coulomb_velocity, q, dq, ddq) * pi;
    const double scale = tau.norm() + gravity_scale(p) + lumped_p3(p) * (dq.squaredNorm() + ddq.norm());
    EXPECT_LE((tau_y - tau).norm(), kTolRoundoff * scale)
        << "q = " << q.transpose() << ", dq = " << dq.transpose();
  }
}

// ---- an independent Lagrangian ----------------------------------------------------------------

// 1000 random (q, dq) per parameter set: the energies equal those of two uniform rods (+ payload).
TEST_P(ModelOnParameterSets, EnergiesEqualThoseOfTwoUniformRodsAndATipMass) {
  const Parameters p = params();
  const Model m(p);
  Draws draws(kSeed, 5);
  for (int n = 0; n < kRandomStates; ++n) {
    const Vec2 q = draws.angles(), dq = draws.uniform2(-5.0, 5.0);
    const Trig t = Trig::of(q);
    const double T = kinetic_energy_rods(p, q, dq);
    EXPECT_NEAR(m.kinetic_energy(t, dq), T, kTolRoundoff * (T + lumped_p3(p) * dq.squaredNorm()));
    EXPECT_NEAR(m.potential_energy(t), potential_energy_rods(p, q), kTolRoundoff * gravity_scale(p));
  }
}

// 200 random q per parameter set: M_ij = d^2 T / d dq_i d dq_j, for Model::kinetic_energy and for
// the rods. T is quadratic in dq, so the four-point central difference with step 1 is exact up
// to rounding.
TEST_P(ModelOnParameterSets, MassMatrixIsHessianOfKineticEnergy) {
  const Parameters p = params();
  const Model m(p);
  Draws draws(kSeed, 6);
  for (int n = 0; n < 200; ++n) {
    const Vec2 q = draws.angles();
    const Trig t = Trig::of(q);
    const auto hessian = [&](auto&& T) {
      Mat2 H;
      for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j) {
          const Vec2 ei = Vec2::Unit(i), ej = Vec2::Unit(j);
          H(i, j) = (T(Vec2(ei + ej)) - T(Vec2(ei - ej)) - T(Vec2(-ei + ej)) + T(Vec2(-ei - ej))) / 4.0;
        }
      return H;
    };
    const Mat2 M = m.mass_matrix(t);
    const Mat2 H_model = hessian([&](const Vec2& v) { return m.kinetic_energy(t, v); });
    const Mat2 H_rods = hessian([&](const Vec2& v) { return kinetic_energy_rods(p, q, v); });
    EXPECT_LE((H_model - M).norm(), kTolRoundoff * M.norm());
    EXPECT_LE((H_rods - M).norm(), kTolRoundoff * M.norm()) << "q = " << q.transpose();
  }
}

// 1000 random q per parameter set: G = dV/dq by central differences of potential_energy and of
// the rods' potential energy.
TEST_P(ModelOnParameterSets, GravityTorqueIsGradientOfPotentialEnergy) {
  const Parameters p = params();
  const Model m(p);
  const double h = 1e-5;
  Draws draws(kSeed, 7);
  for (int n = 0; n < kRandomStates; ++n) {
    const Vec2 q = draws.angles();
    Vec2 grad_model, grad_rods;
    for (int i = 0; i < 2; ++i) {
      const Vec2 qp = q + h * Vec2::Unit(i), qm = q - h * Vec2::Unit(i);
      grad_model[i] = (m.potential_energy(Trig::of(qp)) - m.potential_energy(Trig::of(qm))) / (2 * h);
      grad_rods[i] = (potential_energy_rods(p, qp) - potential_energy_rods(p, qm)) / (2 * h);
    }
    const Vec2 G = m.gravity_torque(Trig::of(q));
    EXPECT_LE((grad_model - G).norm(), kTolFiniteDiff * gravity_scale(p)) << "q = " << q.transpose();
    EXPECT_LE((grad_rods - G).norm(), kTolFiniteDiff * gravity_scale(p)) << "q = " << q.transpose();
  }
}

// 300 random (q, dq, ddq) per parameter set: the Euler-Lagrange identity
//   d/dt (dT/d dq) - dT/dq = M ddq + C dq
// with every derivative of T taken numerically along the path q(s) = q + s dq + s^2 ddq / 2.
TEST_P(ModelOnParameterSets, EulerLagrangeEquationsOfKineticEnergyGiveMassAndCoriolisTerms) {
  const Parameters p = params();
  const Model m(p);
  const double hs = 1e-4;   // path parameter step
  const double hq = 1e-5;   // step of dT/dq
  Draws draws(kSeed, 8);
  for (int n = 0; n < 300; ++n) {
    const Vec2 q = draws.angles(), dq = draws.uniform2(-5.0, 5.0), ddq = draws.uniform2(-20.0, 20.0);
    const Trig t = Trig::of(q);
    const Vec2 expected = m.mass_matrix(t) * ddq + m.coriolis_torque(t, dq);
    for (int which = 0; which < 2; ++which) {
      const auto T = [&](const Vec2& qq, const Vec2& vv) {
        return which == 0 ? m.kinetic_energy(Trig::of(qq), vv) : kinetic_energy_rods(p, qq, vv);
      };
      // dT/d dq at (qq, vv): T is quadratic in dq, so a unit central difference is exact.
      const auto momentum = [&](const Vec2& qq, const Vec2& vv) {
        Vec2 g;
        for (int i = 0; i < 2; ++i)
          g[i] = (T(qq, Vec2(vv + Vec2::Unit(i))) - T(qq, Vec2(vv - Vec2::Unit(i)))) / 2.0;
        return g;
      };
      const auto at = [&](double s) {
        return std::pair<Vec2, Vec2>(q + s * dq + 0.5 * s * s * ddq, dq + s * ddq);
      };
      const auto [qp, vp] = at(hs);
      const auto [qm, vm] = at(-hs);
      const Vec2 dmomentum_dt = (momentum(qp, vp) - momentum(qm, vm)) / (2.0 * hs);
      Vec2 dT_dq;
      for (int i = 0; i < 2; ++i)
        dT_dq[i] = (T(Vec2(q + hq * Vec2::Unit(i)), dq) - T(Vec2(q - hq * Vec2::Unit(i)), dq)) / (2 * hq);
      const Vec2 lagrange = dmomentum_dt - dT_dq;
      const double scale = m.mass_matrix(t).norm() * ddq.norm() + lumped_p3(p) * dq.squaredNorm();
      EXPECT_LE((lagrange - expected).norm(), kTolNestedDiff * scale)
          << (which == 0 ? "Model::kinetic_energy" : "rods") << ", q = " << q.transpose()
          << ", dq = " << dq.transpose();
    }
  }
}

// 1000 random (q, dq): adding a tip mass mp adds 1/2 mp |v_tip|^2 to T and mp g y_tip to V, with
// v_tip the numerical time derivative of tip_position along dq.
TEST(Model, PayloadIsAPointMassAtTheTip) {
  Parameters bare = paper_parameters();
  Parameters loaded = bare;
  loaded.payload_mass = 0.004;
  const Model m0(bare), m1(loaded);
  const double h = 1e-6;
  Draws draws(kSeed, 9);
  for (int n = 0; n < kRandomStates; ++n) {
    const Vec2 q = draws.angles(), dq = draws.uniform2(-5.0, 5.0);
    const Vec2 v_tip = (m0.tip_position(Vec2(q + h * dq)) - m0.tip_position(Vec2(q - h * dq))) / (2 * h);
    const double T_payload = 0.5 * loaded.payload_mass * v_tip.squaredNorm();
    const Trig t = Trig::of(q);
    const double dT = m1.kinetic_energy(t, dq) - m0.kinetic_energy(t, dq);
    const double T_scale = 0.5 * loaded.payload_mass * std::pow((bare.l1 + bare.l2) * dq.norm(), 2);
    EXPECT_NEAR(dT, T_payload, kTolFiniteDiff * T_scale) << "q = " << q.transpose();
    const double dV = m1.potential_energy(t) - m0.potential_energy(t);
    EXPECT_NEAR(dV, loaded.payload_mass * loaded.g * m0.tip_position(q)[1],
                kTolRoundoff * gravity_scale(loaded));
    // The tip's geometry does not depend on the payload.
    EXPECT_EQ(m1.tip_position(q), m0.tip_position(q));
  }
}

// ---- the paper's printed equations --------------------------------------------------------------

// 1000 random q: M (eq. 8) and G (eq. 11) as printed, Table 1 parameters.
TEST(Model, MassMatrixAndGravityMatchPaperEquations8And11) {
  const Parameters p = paper_parameters();
  const Model m(p);
  Draws draws(kSeed, 10);
  for (int n = 0; n < kRandomStates; ++n) {
    const Vec2 q = draws.angles();
    const Mat2 M = paper_mass_matrix(p, q);
    EXPECT_LE((m.mass_matrix(q) - M).norm(), kTolRoundoff * M.norm());
    EXPECT_LE((m.gravity_torque(Trig::of(q)) - paper_gravity(p, q)).norm(),
              kTolRoundoff * gravity_scale(p));
  }
}

// Erratum (docs/model.md): the paper prints C21 = -(1/2) m2 l1 l2 dq1 sin(q2). With that sign,
// dM/dt - 2C is not skew-symmetric (N12 + N21 = 4 h dq1, h = m2 l1 l2 sin(q2) / 2); the library's
// C21 = +h dq1 is. 1000 random (q, dq).
TEST(Model, PaperPrintedCoriolisSignViolatesSkewSymmetryWhileLibraryFollowsDerivation) {
  const Parameters p = paper_parameters();
  const Model m(p);
  const double p3 = lumped_p3(p);
  Draws draws(kSeed, 11);
  double worst_paper_violation = 0.0;
  for (int n = 0; n < kRandomStates; ++n) {
    const Vec2 q = draws.angles(), dq = draws.uniform2(-5.0, 5.0);
    const double h = 0.5 * p.m2 * p.l1 * p.l2 * std::sin(q[1]);
    const Mat2 dM = mass_matrix_rate(m, q, dq);
    const Mat2 C_lib = m.coriolis_matrix(Trig::of(q), dq);
    const Mat2 C_paper = paper_coriolis_matrix_as_printed(p, q, dq);
    const Mat2 S_lib = dM - 2.0 * C_lib, S_paper = dM - 2.0 * C_paper;
    const double tol = kTolFiniteDiff * p3 * dq.norm();
    EXPECT_LE((S_lib + S_lib.transpose()).norm(), tol);
    // The paper's violation is exactly 4 h dq1 off the diagonal.
    EXPECT_NEAR((S_paper + S_paper.transpose())(1, 0), 4.0 * h * dq[0], tol);
    worst_paper_violation =
        std::max(worst_paper_violation, (S_paper + S_paper.transpose()).norm() / (p3 * dq.norm()));
    // The other entries agree with the paper; C21 has the opposite sign.
    EXPECT_NEAR(C_lib(0, 0), C_paper(0, 0), kTolRoundoff * p3 * dq.norm());
    EXPECT_NEAR(C_lib(0, 1), C_paper(0, 1), kTolRoundoff * p3 * dq.norm());
    EXPECT_NEAR(C_lib(1, 0), +h * dq[0], kTolRoundoff * p3 * dq.norm());
    EXPECT_EQ(C_lib(1, 1), 0.0);
  }
  // sin(q2) dq1 / |dq| is O(1) on most draws, so the violation is O(1) relative, not rounding.
  EXPECT_GT(worst_paper_violation, 1.0);
}

// Paper section 5: start (80, -30) deg -> tip (0.0373, 0.0898) m; goal (45, -45) deg ->
// (0.0834, 0.0412) m, printed to 4 decimals.
TEST(Model, TipPositionsMatchPaperStartAndGoal) {
  const Model m(paper_parameters());
  const Vec2 tip_start = m.tip_position(test::paper_q_start());
  const Vec2 tip_goal = m.tip_position(test::paper_q_goal());
  EXPECT_NEAR(tip_start[0], 0.0373, kTolPaperRounding);
  EXPECT_NEAR(tip_start[1], 0.0898, kTolPaperRounding);
  EXPECT_NEAR(tip_goal[0], 0.0834, kTolPaperRounding);
  EXPECT_NEAR(tip_goal[1], 0.0412, kTolPaperRounding);
}

// Closed forms: the arm stretched along x has its tip at l1 + l2; folded back, at l1 - l2.
TEST(Model, TipPositionOfStretchedAndFoldedArm) {
  const Parameters p = paper_parameters();
  const Model m(p);
  const Vec2 stretched = m.tip_position(Vec2(0.0, 0.0));
  EXPECT_NEAR(stretched[0], p.l1 + p.l2, kTolRoundoff);
  EXPECT_NEAR(stretched[1], 0.0, kTolRoundoff);
  const Vec2 up_folded = m.tip_position(Vec2(kPi / 2, kPi));
  EXPECT_NEAR(up_folded[0], 0.0, kTolRoundoff);
  EXPECT_NEAR(up_folded[1], p.l1 - p.l2, kTolRoundoff);
}

// 1000 random (dq): F = viscous dq + coulomb tanh(dq / v), zero when friction is off; odd in dq.
TEST(Model, FrictionTorqueIsViscousPlusSmoothCoulomb) {
  const Parameters p = test::loaded_parameters();
  const Model m(p), bare(paper_parameters());
  Draws draws(kSeed, 12);
  for (int n = 0; n < kRandomStates; ++n) {
    const Vec2 dq = draws.uniform2(-1.0, 1.0);
    const Vec2 F = m.friction_torque(dq);
    for (int i = 0; i < 2; ++i) {
      const double expected = p.viscous[i] * dq[i] + p.coulomb[i] * std::tanh(dq[i] / p.coulomb_velocity);
      EXPECT_NEAR(F[i], expected, kTolRoundoff * (p.viscous[i] + p.coulomb[i]));
    }
    EXPECT_EQ(m.friction_torque(Vec2(-dq)), Vec2(-F));
    EXPECT_EQ(bare.friction_torque(dq), Vec2::Zero());
  }
}

// The lumped parameters of docs/model.md, computed here from their definitions.
TEST(Model, LumpedParametersMatchTheirDefinitions) {
  const Parameters p = test::loaded_parameters();
  const model::LumpedVector pi = model::lumped_parameters(p);
  const double mp = p.payload_mass;
  const double expected[model::kNumLumped] = {
      (p.m1 / 3 + p.m2 + mp) * p.l1 * p.l1, (p.m2 / 3 + mp) * p.l2 * p.l2,
      (p.m2 / 2 + mp) * p.l1 * p.l2,        (p.m1 / 2 + p.m2 + mp) * p.l1,
      (p.m2 / 2 + mp) * p.l2,               p.viscous[0],
      p.viscous[1],                         p.coulomb[0],
      p.coulomb[1]};
  for (int i = 0; i < model::kNumLumped; ++i)
    EXPECT_NEAR(pi[i], expected[i], kTolRoundoff * std::abs(expected[i])) << "pi[" << i << "]";
}

// ---- Parameters::validate -----------------------------------------------------------------------

TEST(Parameters, DefaultsAndLoadedSetAreValid) {
  EXPECT_NO_THROW(paper_parameters().validate("plant"));
  EXPECT_NO_THROW(test::loaded_parameters().validate("plant"));
  Parameters zero_gravity;
  zero_gravity.g = 0.0;  // 0 disables gravity: allowed
  EXPECT_NO_THROW(zero_gravity.validate("plant"));
}

TEST(Parameters, EveryValidationRuleThrowsNamingTheField) {
  struct Case {
    const char* field;
    void (*mutate)(Parameters&, double);
    double bad_values[3];
  };
  const Case cases[] = {
      {"m1", [](Parameters& p, double v) { p.m1 = v; }, {0.0, -1e-3, test::kNaN}},
      {"l1", [](Parameters& p, double v) { p.l1 = v; }, {0.0, -0.05, kInf}},
      {"m2", [](Parameters& p, double v) { p.m2 = v; }, {0.0, -1e-3, test::kNaN}},
      {"l2", [](Parameters& p, double v) { p.l2 = v; }, {0.0, -0.04, test::kNaN}},
      {"g", [](Parameters& p, double v) { p.g = v; }, {-9.81, test::kNaN, kInf}},
      {"payload_mass", [](Parameters& p, double v) { p.payload_mass = v; }, {-1e-3, test::kNaN, kInf}},
      {"viscous1", [](Parameters& p, double v) { p.viscous[0] = v; }, {-1e-5, test::kNaN, kInf}},
      {"viscous2", [](Parameters& p, double v) { p.viscous[1] = v; }, {-1e-5, test::kNaN, kInf}},
      {"coulomb1", [](Parameters& p, double v) { p.coulomb[0] = v; }, {-1e-5, test::kNaN, kInf}},
      {"coulomb2", [](Parameters& p, double v) { p.coulomb[1] = v; }, {-1e-5, test::kNaN, kInf}},
      {"coulomb_velocity", [](Parameters& p, double v) { p.coulomb_velocity = v; }, {0.0, -1e-3, test::kNaN}},
  };
  for (const Case& c : cases) {
    for (double bad : c.bad_values) {
      SCOPED_TRACE(std::string(c.field) + " = " + std::to_string(bad));
      Parameters p;
      c.mutate(p, bad);
      test::expect_input_error([&] { p.validate("plant"); }, c.field, "plant");
    }
  }
}

// ---- parameter_fields: the one list of the fields of Parameters ---------------------------------

// Every field set away from its default (a hand-written list of today's fields, apart from the
// table): defaulted operator== then tells whether a copy made through the table is complete.
Parameters all_fields_set() {
  Parameters p;
  p.m1 = 0.011;
  p.l1 = 0.061;
  p.m2 = 0.007;
  p.l2 = 0.045;
  p.g = 9.7;
  p.payload_mass = 0.002;
  p.viscous = Vec2(1e-5, 2e-5);
  p.coulomb = Vec2(3e-5, 4e-5);
  p.coulomb_velocity = 2e-3;
  return p;
}

TEST(ParameterFields, TheTableCoversEveryFieldOnceUnderItsOwnName) {
  const Parameters source = all_fields_set();
  Parameters copy;
  ASSERT_FALSE(copy == source);
  std::vector<const double*> addresses;
  for (const model::ParameterField& f : model::parameter_fields()) {
    SCOPED_TRACE(std::string(f.name));
    EXPECT_EQ(model::find_parameter_field(f.name), &f);
    f.field(copy) = f.get(source);
    addresses.push_back(&f.field(copy));
  }
  EXPECT_TRUE(copy == source) << "a field of Parameters is missing from parameter_fields()";
  std::sort(addresses.begin(), addresses.end());
  EXPECT_EQ(std::adjacent_find(addresses.begin(), addresses.end()), addresses.end()) << "two entries, one field";
  EXPECT_EQ(model::find_parameter_field("mass1"), nullptr);
}

TEST(ParameterFields, ValidateRejectsAValueOutsideEachEntrysRangeWithItsRule) {
  int checked = 0;
  for (const model::ParameterField& f : model::parameter_fields()) {
    SCOPED_TRACE(std::string(f.name));
    // The value just outside the range (any range rejects NaN).
    const double bad = f.range == model::ParameterRange::positive ? 0.0
                       : f.range == model::ParameterRange::non_negative ? -0.5 : test::kNaN;
    Parameters p;
    f.field(p) = bad;
    EXPECT_FALSE(f.contains(bad));
    const std::string message = test::expect_input_error([&] { p.validate("plant"); }, f.name, "plant");
    EXPECT_EQ(message, "plant: " + std::string(f.name) + " = " + format_number(f.to_study(bad)) + ": " +
                           std::string(f.rule()));
    f.field(p) = kInf;
    EXPECT_THROW(p.validate("plant"), InputError);
    ++checked;
  }
  EXPECT_EQ(checked, static_cast<int>(model::kNumParameterFields));
}

}  // namespace
}  // namespace flgrip
