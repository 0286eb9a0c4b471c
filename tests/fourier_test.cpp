// Fourier excitation trajectories: the series' value, derivatives and periodicity against their
// definition, and the closed loop on them (exact linearization with computed torque; the FL-PD
// error obeys e'' + Kd e' + Kp e = ddq_d, checked by finite differences of the logged error).
#include <gtest/gtest.h>

#include <cmath>

#include "flgrip/core/error.hpp"
#include "flgrip/sim/simulate.hpp"
#include "flgrip/trajectory/fourier.hpp"
#include "flgrip/trajectory/trajectory.hpp"

namespace flgrip {
namespace {

using trajectory::FourierTrajectory;

constexpr double kTolSeries = 1e-12;     // relative, closed-form sums
constexpr double kTolFiniteDiff = 1e-6;  // relative, central differences with h = 1e-5 s
constexpr double kTolExact = 1e-9;       // [rad], computed torque with plant == model
constexpr double kTolOdeResidual = 2e-4; // relative to max |ddq_d|, second differences on a 1 ms grid

FourierTrajectory sample_excitation() {
  FourierTrajectory::Coefficients a = FourierTrajectory::zero_coefficients(), b = a;
  a[0] = Vec2(0.30, -0.20);
  a[1] = Vec2(-0.10, 0.25);
  a[2] = Vec2(0.05, -0.05);
  b[0] = Vec2(0.10, 0.15);
  b[1] = Vec2(-0.20, 0.05);
  b[2] = Vec2(0.07, -0.12);
  return FourierTrajectory::make(Vec2(deg_to_rad(60), deg_to_rad(-40)), 0.2, 3, a, b);
}

TEST(Fourier, StartsAtQ0WithVelocitySumOfAAndAccelerationFromB) {
  const FourierTrajectory f = sample_excitation();
  const trajectory::Reference r = f.at(0.0);
  EXPECT_EQ(r.q, f.q0());
  const double w = 2.0 * kPi * f.base_frequency();
  for (int j = 0; j < 2; ++j) {
    double v = 0, acc = 0;
    for (int l = 1; l <= f.harmonics(); ++l) {
      v += f.a()[l - 1][j];
      acc += w * l * f.b()[l - 1][j];
    }
    EXPECT_NEAR(r.dq[j], v, kTolSeries);
    EXPECT_NEAR(r.ddq[j], acc, kTolSeries);
  }
}

TEST(Fourier, VelocityAndAccelerationAreDerivativesOfPosition) {
  const FourierTrajectory f = sample_excitation();
  const double h = 1e-5;
  for (int k = 0; k < 200; ++k) {  // 200 instants over two periods
    const double t = 0.05 * k;
    const trajectory::Reference r = f.at(t), p = f.at(t + h), m = f.at(t - h);
    for (int j = 0; j < 2; ++j) {
      EXPECT_NEAR((p.q[j] - m.q[j]) / (2 * h), r.dq[j], kTolFiniteDiff * (1 + std::abs(r.dq[j])));
      EXPECT_NEAR((p.dq[j] - m.dq[j]) / (2 * h), r.ddq[j], kTolFiniteDiff * (1 + std::abs(r.ddq[j])));
    }
  }
}

TEST(Fourier, IsPeriodicWithTheBasePeriod) {
  const FourierTrajectory f = sample_excitation();
  for (double t : {0.0, 0.7, 2.3, 4.9}) {
    const trajectory::Reference a = f.at(t), b = f.at(t + f.period());
    EXPECT_LT((a.q - b.q).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT((a.dq - b.dq).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(Fourier, InvalidValuesThrowNamingTheField) {
  FourierTrajectory::Coefficients a = FourierTrajectory::zero_coefficients(), b = a;
  const auto message = [&](auto&& make) {
    try {
      make();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message([&] { FourierTrajectory::make(Vec2::Zero(), 0.0, 1, a, b); }).find("base_frequency = 0"), std::string::npos);
  EXPECT_NE(message([&] { FourierTrajectory::make(Vec2::Zero(), 1.0, 0, a, b); }).find("harmonics = 0"), std::string::npos);
  EXPECT_NE(message([&] { FourierTrajectory::make(Vec2::Zero(), 1.0, 13, a, b); }).find("harmonics = 13"), std::string::npos);
  a[1][0] = std::nan("");
  EXPECT_NE(message([&] { FourierTrajectory::make(Vec2::Zero(), 1.0, 2, a, b); }).find("a1_2 = nan"), std::string::npos);
  EXPECT_EQ(message([&] { FourierTrajectory::make(Vec2::Zero(), 1.0, 1, a, b); }), "");  // unused harmonic ignored
  EXPECT_EQ(FourierTrajectory::make(Vec2::Zero(), 1.0, 1, a, b).a()[1], Vec2::Zero());     // and stored as zero
}

TEST(Fourier, TrajectoryHasNoBreakpointsAndOnePhase) {
  const trajectory::Trajectory tr = sample_excitation();
  EXPECT_TRUE(tr.is_fourier());
  EXPECT_EQ(tr.breakpoints().count, 0);
  EXPECT_EQ(tr.phase_at(3.0), trajectory::Phase::cruise);
  const trajectory::Trajectory paper = sim::Scenario{}.reference;
  EXPECT_EQ(paper.breakpoints().count, 3);
}

sim::Scenario excitation_scenario(control::ControlLaw law) {
  sim::Scenario sc;
  sc.reference = sample_excitation();
  sc.plant.payload_mass = 0.0005;
  sc.controller.model = sc.plant;  // exact linearization
  sc.controller.law = law;
  return sc;
}

TEST(FourierClosedLoop, ComputedTorqueTracksExactlyWhenModelIsExact) {
  sim::SimOptions o;
  o.t_end = 10.0;
  o.rtol = 1e-10;
  o.atol = 1e-12;
  sim::Scenario sc = excitation_scenario(control::ControlLaw::computed_torque);
  const sim::SimSummary s = sim::simulate(sc, o);
  ASSERT_TRUE(s.ok()) << s.message;
  // With dq(0) = 0 the initial velocity error decays exponentially; after it has, e ~ 0. The
  // largest error is the initial transient of size |dq_d(0)| / omega0-ish; check the end instead.
  EXPECT_LT(s.metrics.final_error.maxCoeff(), kTolExact);
  EXPECT_EQ(s.solver.segments, 1);
}

TEST(FourierClosedLoop, FlPdErrorSatisfiesTheLinearErrorDynamics) {
  sim::SimOptions o;
  o.t_end = 10.0;
  o.rtol = 1e-11;
  o.atol = 1e-13;
  o.output_dt = 1e-3;
  const sim::Scenario sc = excitation_scenario(control::ControlLaw::fl_pd);
  sim::TrajectoryLog log;
  ASSERT_TRUE(sim::simulate(sc, o, &log).ok());
  const control::Gains& k = sc.controller.gains;
  double worst = 0.0, scale = 0.0;
  const double h = o.output_dt;
  for (std::size_t n = 1; n + 1 < log.rows.size(); ++n) {
    const sim::LogRow &m = log.rows[n - 1], &r = log.rows[n], &p = log.rows[n + 1];
    for (int j = 0; j < 2; ++j) {
      const double e2 = (p.e[j] - 2 * r.e[j] + m.e[j]) / (h * h), e1 = (p.e[j] - m.e[j]) / (2 * h);
      worst = std::max(worst, std::abs(e2 + k.kd[j] * e1 + k.kp[j] * r.e[j] - r.ddqd[j]));
      scale = std::max(scale, std::abs(r.ddqd[j]));
    }
  }
  EXPECT_LT(worst, kTolOdeResidual * scale);
}

TEST(FourierClosedLoop, IntegratorsAgree) {
  sim::Scenario sc = excitation_scenario(control::ControlLaw::fl_pd);
  sc.controller.model = model::Parameters{};  // mismatch: the controller's model lacks the payload
  sim::SimOptions o;
  o.t_end = 10.0;
  o.rtol = 1e-10;
  o.atol = 1e-12;
  o.output_dt = 1e-2;
  sim::TrajectoryLog logs[3];
  const sim::Integrator kinds[3] = {sim::Integrator::dopri5, sim::Integrator::rkf78, sim::Integrator::cvodes};
  for (int i = 0; i < 3; ++i) {
    o.integrator = kinds[i];
    ASSERT_TRUE(sim::simulate(sc, o, &logs[i]).ok());
  }
  for (int i = 0; i < 2; ++i)
    for (std::size_t n = 0; n < logs[2].rows.size(); ++n)
      EXPECT_LT((logs[i].rows[n].e - logs[2].rows[n].e).cwiseAbs().maxCoeff(), 1e-8) << "t = " << logs[2].rows[n].t;
}

}  // namespace
}  // namespace flgrip
