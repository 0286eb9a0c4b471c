// Tests of the scalar-templated robot (model::ModelTpl, the trapezoid's sample, the control law)
// instantiated on the sensitivities' dual number (sim/dual.hpp): the dual's value part equals the
// double instantiation bit for bit (the same operations in the same order), and its derivative
// part equals central finite differences of the double instantiation. The helpers of
// core/scalar.hpp equal the ternary operator and std::clamp on double.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "flgrip/control/controller.hpp"
#include "flgrip/core/scalar.hpp"
#include "flgrip/model/dynamics.hpp"
#include "flgrip/sim/dual.hpp"
#include "flgrip/trajectory/trapezoid.hpp"
#include "test_support.hpp"

namespace flgrip {
namespace {

using sim::Dual;
using DVec2 = Vec2T<Dual>;

constexpr std::uint64_t kSeed = 20261217;
constexpr int kRandomStates = 200;
constexpr double kStep = 1e-6;           // central-difference step [rad, rad/s, s]
constexpr double kTolFiniteDiff = 1e-6;  // relative to max(1, |derivative|) times the output scale
constexpr double kTolRounding = 1e-14;   // [rad] two orders of one product, positions of order 1 rad

// A dual vector whose value is v and whose derivative direction k is the unit vector of
// component `component` (or none when component < 0).
DVec2 seeded(const Vec2& v, int component, int k) {
  DVec2 d{Dual(v[0]), Dual(v[1])};
  if (component >= 0) d[component].d[k] = 1.0;
  return d;
}

// Bitwise equality of doubles (0.0 and -0.0 differ, NaN equals NaN of the same payload).
bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

#define EXPECT_SAME_BITS(a, b) EXPECT_TRUE(same_bits((a), (b))) << (a) << " vs " << (b)

TEST(ScalarHelpers, SelectMinMaxClampEqualTernaryAndStdOnDouble) {
  const double inf = std::numeric_limits<double>::infinity();
  const double values[] = {-2.0, -1.0, -0.0, 0.0, 0.5, 1.0, 3.0, inf, -inf};
  for (double v : values)
    for (double lo : {-1.0, -inf, 0.0})
      for (double hi : {1.0, inf, 0.0}) {
        if (hi < lo) continue;
        EXPECT_SAME_BITS(clamp(v, lo, hi), std::clamp(v, lo, hi));
        EXPECT_SAME_BITS(min(v, lo), std::min(v, lo));
        EXPECT_SAME_BITS(max(v, hi), std::max(v, hi));
        EXPECT_SAME_BITS(select(v < lo, lo, hi), v < lo ? lo : hi);
      }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(std::isnan(clamp(nan, -1.0, 1.0)));
}

class ModelOnDual : public ::testing::TestWithParam<bool> {
 protected:
  model::Parameters params() const { return GetParam() ? test::loaded_parameters() : model::Parameters{}; }
};

TEST_P(ModelOnDual, ValuesEqualDoubleBitForBitAndDerivativesEqualFiniteDifferences) {
  const model::Model m(params());
  const model::ModelTpl<Dual> md = m.cast<Dual>();
  test::Draws draws(kSeed, GetParam() ? 1 : 0);
  for (int n = 0; n < kRandomStates; ++n) {
    const Vec2 q = draws.angles(), dq = draws.uniform2(-3.0, 3.0), ddq = draws.uniform2(-10.0, 10.0);
    const Vec2 tau = draws.uniform2(-0.01, 0.01);
    // Directions 0, 1: q1, q2; 2, 3: dq1, dq2.
    DVec2 qd = seeded(q, 0, 0), dqd = seeded(dq, 0, 2);
    qd[1].d[1] = 1.0;
    dqd[1].d[3] = 1.0;
    const DVec2 ddqd = seeded(ddq, -1, 0), taud = seeded(tau, -1, 0);
    const model::Trig t = model::Trig::of(q);
    const model::TrigTpl<Dual> td = model::TrigTpl<Dual>::of(qd);

    const Vec2 id = m.inverse_dynamics(t, dq, ddq), fd = m.forward_dynamics(t, dq, tau);
    const DVec2 idd = md.inverse_dynamics(td, dqd, ddqd), fdd = md.forward_dynamics(td, dqd, taud);
    const Dual ke = md.kinetic_energy(td, dqd), pe = md.potential_energy(td);
    const DVec2 tip = md.tip_position(td), bias = md.bias_torque(td, dqd);
    for (int j = 0; j < 2; ++j) {
      EXPECT_SAME_BITS(idd[j].v, id[j]);
      EXPECT_SAME_BITS(fdd[j].v, fd[j]);
      EXPECT_SAME_BITS(tip[j].v, m.tip_position(t)[j]);
      EXPECT_SAME_BITS(bias[j].v, m.bias_torque(t, dq)[j]);
      EXPECT_SAME_BITS(md.gravity_torque(td)[j].v, m.gravity_torque(t)[j]);
      EXPECT_SAME_BITS(md.friction_torque(dqd)[j].v, m.friction_torque(dq)[j]);
    }
    EXPECT_SAME_BITS(ke.v, m.kinetic_energy(t, dq));
    EXPECT_SAME_BITS(pe.v, m.potential_energy(t));

    // d/d(q_k, dq_k) of the inverse and forward dynamics and the total energy.
    for (int k = 0; k < 4; ++k) {
      Vec2 qp = q, qm = q, dqp = dq, dqm = dq;
      if (k < 2) {
        qp[k] += kStep;
        qm[k] -= kStep;
      } else {
        dqp[k - 2] += kStep;
        dqm[k - 2] -= kStep;
      }
      const Vec2 did = (m.inverse_dynamics(qp, dqp, ddq) - m.inverse_dynamics(qm, dqm, ddq)) / (2 * kStep);
      const Vec2 dfd = (m.forward_dynamics(qp, dqp, tau) - m.forward_dynamics(qm, dqm, tau)) / (2 * kStep);
      const double de = (m.total_energy(qp, dqp) - m.total_energy(qm, dqm)) / (2 * kStep);
      const double id_scale = std::max(1e-3, id.cwiseAbs().maxCoeff());
      const double fd_scale = std::max(1.0, fd.cwiseAbs().maxCoeff());
      for (int j = 0; j < 2; ++j) {
        EXPECT_NEAR(idd[j].d[k], did[j], kTolFiniteDiff * id_scale) << "state " << n << " direction " << k;
        EXPECT_NEAR(fdd[j].d[k], dfd[j], kTolFiniteDiff * fd_scale) << "state " << n << " direction " << k;
      }
      EXPECT_NEAR((ke + pe).d[k], de, kTolFiniteDiff * std::max(1e-4, std::abs(ke.v + pe.v)));
    }
  }
}

INSTANTIATE_TEST_SUITE_P(PaperAndLoaded, ModelOnDual, ::testing::Bool());

TEST(ModelOnDual, RegressorEqualsDoubleBitForBit) {
  const model::Parameters p = test::loaded_parameters();
  test::Draws draws(kSeed, 2);
  for (int n = 0; n < kRandomStates; ++n) {
    const Vec2 q = draws.angles(), dq = draws.uniform2(-3.0, 3.0), ddq = draws.uniform2(-10.0, 10.0);
    const model::RegressorMatrix Y = model::regressor(p.g, p.coulomb_velocity, q, dq, ddq);
    const model::RegressorMatrixTpl<Dual> Yd = model::regressor<Dual>(
        Dual(p.g), Dual(p.coulomb_velocity), seeded(q, -1, 0), seeded(dq, -1, 0), seeded(ddq, -1, 0));
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < model::kNumLumped; ++c) EXPECT_SAME_BITS(Yd(r, c).v, Y(r, c));
  }
}

TEST(TrapezoidOnDual, SampleWithDualTaEqualsDoubleAndItsTaDerivative) {
  using trajectory::Phase;
  const auto tr = trajectory::TrapezoidTrajectory::from_times(test::paper_q_start(), test::paper_q_goal(),
                                                              test::kPaperTf, test::kPaperTa);
  const double ta = tr.Ta();
  const auto shifted = [&](double dta) {
    return trajectory::TrapezoidTrajectory::from_times(test::paper_q_start(), test::paper_q_goal(),
                                                       test::kPaperTf, ta + dta);
  };
  const auto plus = shifted(kStep), minus = shifted(-kStep);
  Dual ta_d(ta);
  ta_d.d[0] = 1.0;
  const Phase phases[] = {Phase::accelerate, Phase::cruise, Phase::decelerate, Phase::hold};
  for (int i = 0; i <= 60; ++i) {
    const double t = 0.1 * i;
    for (Phase phase : phases) {
      const trajectory::Reference r = tr.at(t, phase);
      const trajectory::Reference rd = tr.at(t, phase, ta);  // the template on double
      const trajectory::ReferenceTpl<Dual> d = tr.at(t, phase, ta_d);
      const trajectory::Reference rp = plus.at(t, phase), rm = minus.at(t, phase);
      // The smooth evaluator's form: the same sample up to the rounding of the position product.
      const trajectory::ReferenceTpl<Dual> f = tr.at<trajectory::PositionForm::time_factor>(t, phase, ta_d);
      for (int j = 0; j < 2; ++j) {
        EXPECT_NEAR(f.q[j].v, r.q[j], kTolRounding) << t;
        EXPECT_NEAR(f.q[j].d[0], d.q[j].d[0], kTolFiniteDiff) << t;
        EXPECT_SAME_BITS(f.dq[j].v, r.dq[j] == 0.0 ? f.dq[j].v : r.dq[j]);  // t = 0 may give -0
        EXPECT_SAME_BITS(f.ddq[j].v, r.ddq[j]);
      }
      for (int j = 0; j < 2; ++j) {
        EXPECT_SAME_BITS(rd.q[j], r.q[j]);
        EXPECT_SAME_BITS(d.q[j].v, r.q[j]);
        EXPECT_SAME_BITS(d.dq[j].v, r.dq[j]);
        EXPECT_SAME_BITS(d.ddq[j].v, r.ddq[j]);
        EXPECT_NEAR(d.q[j].d[0], (rp.q[j] - rm.q[j]) / (2 * kStep), kTolFiniteDiff) << t;
        EXPECT_NEAR(d.dq[j].d[0], (rp.dq[j] - rm.dq[j]) / (2 * kStep), kTolFiniteDiff) << t;
        EXPECT_NEAR(d.ddq[j].d[0], (rp.ddq[j] - rm.ddq[j]) / (2 * kStep), kTolFiniteDiff) << t;
      }
    }
  }
}

TEST(ControlLawOnDual, EvaluateAndIntegralRateEqualControllerBitForBit) {
  control::ControllerOptions o;
  o.model = test::loaded_parameters();
  o.gains.ki = Vec2(3.0, 2.0);
  o.tau_max = Vec2(2e-3, 1e-3);  // saturates some of the draws below
  const control::ControlLaw laws[] = {control::ControlLaw::none, control::ControlLaw::fl_pd,
                                      control::ControlLaw::computed_torque};
  test::Draws draws(kSeed, 3);
  int saturated = 0, frozen = 0;
  for (control::ControlLaw law : laws) {
    o.law = law;
    const control::Controller c(o);
    const model::ModelTpl<Dual> md = c.model().cast<Dual>();
    const DVec2 kp = seeded(o.gains.kp, -1, 0), kd = seeded(o.gains.kd, -1, 0), ki = seeded(o.gains.ki, -1, 0);
    const DVec2 lim = seeded(o.tau_max, -1, 0);
    const control::LawTpl<Dual> law_d{law, md, kp, kd, ki, lim};
    for (int n = 0; n < kRandomStates; ++n) {
      const Vec2 q = draws.angles(), dq = draws.uniform2(-2.0, 2.0), e = draws.uniform2(-0.3, 0.3);
      const Vec2 de = draws.uniform2(-1.0, 1.0), xi = draws.uniform2(-0.1, 0.1), ddq_d = draws.uniform2(-1.0, 1.0);
      const control::Command cmd = c.evaluate(model::Trig::of(q), dq, e, de, xi, ddq_d);
      const control::CommandTpl<Dual> cd =
          law_d.evaluate(model::TrigTpl<Dual>::of(seeded(q, -1, 0)), seeded(dq, -1, 0), seeded(e, -1, 0),
                         seeded(de, -1, 0), seeded(xi, -1, 0), seeded(ddq_d, -1, 0));
      const Vec2 rate = c.integral_rate(e, cmd);
      const DVec2 rate_d = control::integral_rate(seeded(e, -1, 0), cd);
      for (int j = 0; j < 2; ++j) {
        EXPECT_SAME_BITS(cd.tau[j].v, cmd.tau[j]);
        EXPECT_SAME_BITS(cd.tau_unsat[j].v, cmd.tau_unsat[j]);
        EXPECT_SAME_BITS(rate_d[j].v, rate[j]);
        saturated += cmd.tau[j] != cmd.tau_unsat[j];
        frozen += rate[j] == 0.0 && e[j] != 0.0;
      }
    }
  }
  EXPECT_GT(saturated, 0);  // the clamp's select was exercised
  EXPECT_GT(frozen, 0);     // and the anti-windup's
}

}  // namespace
}  // namespace flgrip
