// Smooth evaluation with CVODES forward sensitivities (src/flgrip/sim/sensitivity.hpp). Oracles: the
// closed-form error of the exactly linearized loop (docs/model.md) for the ISE; the independent
// Runge-Kutta simulator for the ISE and the torque; central finite differences of the same
// evaluation for every derivative, including Ta, whose breakpoints move (docs/tuning.md).
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "flgrip/core/error.hpp"
#include "flgrip/sim/linear_error.hpp"
#include "flgrip/sim/quantities.hpp"
#include "flgrip/sim/sensitivity.hpp"
#include "flgrip/sim/simulate.hpp"

namespace flgrip::sim {
namespace {

constexpr double kTolGradient = 1e-6;   // relative, exact derivative vs central difference
constexpr double kTolClosedForm = 1e-8; // relative, ISE vs the closed form
constexpr double kTolSimulator = 1e-6;  // relative, ISE and torque vs the RK simulator

const std::vector<std::string> kAll = {"omega0_1", "omega0_2", "zeta1", "zeta2", "ta"};

// The value of the tunable quantity `name` in `scenario` (omega0 = sqrt(Kp), zeta = Kd / (2 omega0), Ta).
double parameter_value(const Scenario& scenario, const std::string& name) {
  return quantity(name, kTunable, "", "").get(scenario);
}

SimOptions tight(double atol = 1e-15) {
  SimOptions o;
  o.rtol = 1e-13;
  o.atol = atol;
  return o;
}

// The scenario with parameter p set to v (gains by eq. 29, the trapezoid rebuilt for Ta).
Scenario with(const Scenario& base, const std::string& p, double v) {
  Scenario sc = base;
  Vec2 omega0(parameter_value(base, "omega0_1"), parameter_value(base, "omega0_2"));
  Vec2 zeta(parameter_value(base, "zeta1"), parameter_value(base, "zeta2"));
  double ta = base.reference.Ta();
  if (p == "omega0_1") omega0[0] = v;
  if (p == "omega0_2") omega0[1] = v;
  if (p == "zeta1") zeta[0] = v;
  if (p == "zeta2") zeta[1] = v;
  if (p == "ta") ta = v;
  sc.controller.gains = control::Gains::from_damping(zeta, omega0);
  sc.controller.gains.ki = base.controller.gains.ki;
  const trajectory::TrapezoidTrajectory& tr = base.reference.trapezoid();
  sc.reference = trajectory::TrapezoidTrajectory::from_times(Vec2(tr.joint(0).q_start(), tr.joint(1).q_start()),
                                                             Vec2(tr.joint(0).q_goal(), tr.joint(1).q_goal()), tr.Tf(), ta);
  return sc;
}

// Every scalar output whose derivative is checked: ISE and effort per joint, and the torque and
// velocity at a few samples (including the ones at t = Ta and around Tf - Ta).
std::vector<double> outputs(const SmoothResult& r, const std::vector<std::size_t>& samples) {
  std::vector<double> v = {r.ise[0], r.ise[1], r.effort[0], r.effort[1]};
  for (std::size_t k : samples)
    for (int j = 0; j < 2; ++j) {
      v.push_back(r.tau[2 * k + j]);
      v.push_back(r.dq[2 * k + j]);
    }
  return v;
}
std::vector<double> derivatives(const SmoothResult& r, const std::vector<std::size_t>& samples, int p) {
  std::vector<double> v = {r.d_ise[p][0], r.d_ise[p][1], r.d_effort[p][0], r.d_effort[p][1]};
  for (std::size_t k : samples)
    for (int j = 0; j < 2; ++j) {
      v.push_back(r.d_tau[(2 * k + j) * kMaxParameters + p]);
      v.push_back(r.d_dq[(2 * k + j) * kMaxParameters + p]);
    }
  return v;
}

// Exact derivatives against central differences of the same evaluation for every parameter,
// extrapolated by Ridders' method (a Richardson table over steps h0 = 0.05 x / 1.4^i; per output
// the entry with the smallest error estimate, Numerical Recipes' dfridr): central differences at
// one fixed step cannot reach 1e-6 here, as a small step amplifies the integration noise (about
// 1e-13 relative at rtol 1e-13) and a large one leaves truncation error. The
// scale of each comparison is the larger of |derivative| and 1e-3 of the output's typical size per
// unit parameter (the value itself for ISE and effort, the largest sample of that signal for tau
// and dq), so outputs that do not depend on a parameter (joint 2's error on joint 1's gains in the
// linearized loop, a settled error) are compared with an absolute tolerance, not at noise level.
// Samples stay >= 0.2 s from the breakpoints, which cross fixed instants as Ta moves.
void check_gradients(const Scenario& base, const std::string& label, double atol = 1e-15) {
  const SimOptions o = tight(atol);
  SmoothEvaluator exact(o, kAll, 80), plain(o, kAll, 80);
  const std::vector<std::size_t> samples = {5, 11, 30, 52, 70};  // t_end = 8 s: t = 0.5, 1.1, 3, 5.2, 7 s
  const SmoothResult& r = exact.run(base, true);
  ASSERT_TRUE(r.ok()) << r.message;
  const std::vector<double> y0 = outputs(r, samples);
  // Typical size of each output: ISE and effort themselves; for tau_j and dq_j the largest sample.
  std::vector<double> typical(y0.size());
  for (std::size_t i = 0; i < 4; ++i) typical[i] = std::abs(y0[i]);
  for (std::size_t i = 4; i < y0.size(); ++i) {
    const std::size_t j = ((i - 4) / 2) % 2, kind = (i - 4) % 2;  // joint; 0 = tau, 1 = dq
    const std::vector<double>& signal = kind == 0 ? r.tau : r.dq;
    for (std::size_t k = 0; k < r.sample_times.size(); ++k) typical[i] = std::max(typical[i], std::abs(signal[2 * k + j]));
  }
  double worst = 0.0;
  for (int p = 0; p < 5; ++p) {
    const double x = parameter_value(base, kAll[p]);
    const auto central = [&](double h) -> std::vector<double> {
      const SmoothResult& up = plain.run(with(base, kAll[p], x + h), false);
      EXPECT_TRUE(up.ok()) << up.message;
      const std::vector<double> yu = outputs(up, samples);
      const SmoothResult& down = plain.run(with(base, kAll[p], x - h), false);
      EXPECT_TRUE(down.ok()) << down.message;
      const std::vector<double> yd = outputs(down, samples);
      std::vector<double> d(yu.size());
      for (std::size_t i = 0; i < d.size(); ++i) d[i] = (yu[i] - yd[i]) / (2.0 * h);
      return d;
    };
    // Ridders: a[i][j] is the j-th extrapolation of the central difference at h0 / con^i.
    constexpr int kTable = 8;
    constexpr double kCon = 1.4, kCon2 = kCon * kCon;
    const std::size_t m = y0.size();
    std::vector<std::vector<std::vector<double>>> a(kTable, std::vector<std::vector<double>>(kTable));
    std::vector<double> best(m, 0.0), err(m, kInf);
    double h = 0.05 * x;
    for (int i = 0; i < kTable; ++i, h /= kCon) {
      a[i][0] = central(h);
      double fac = kCon2;
      for (int j = 1; j <= i; ++j, fac *= kCon2) {
        a[i][j].resize(m);
        for (std::size_t q = 0; q < m; ++q) {
          a[i][j][q] = (a[i][j - 1][q] * fac - a[i - 1][j - 1][q]) / (fac - 1.0);
          const double e = std::max(std::abs(a[i][j][q] - a[i][j - 1][q]), std::abs(a[i][j][q] - a[i - 1][j - 1][q]));
          if (e <= err[q]) {
            err[q] = e;
            best[q] = a[i][j][q];
          }
        }
      }
    }
    const std::vector<double> d = derivatives(exact.run(base, true), samples, p);
    for (std::size_t i = 0; i < d.size(); ++i) {
      const double fd = best[i];
      const double scale = std::max(std::abs(d[i]), 1e-3 * typical[i] / x);
      const double rel = std::abs(d[i] - fd) / scale;
      worst = std::max(worst, rel);
      EXPECT_LE(rel, kTolGradient) << label << ": d output " << i << " / d " << kAll[p] << ": exact " << d[i]
                                   << ", central difference " << fd;
    }
  }
  ::testing::Test::RecordProperty(label + "_worst_relative_error", std::to_string(worst));
  std::printf("%s: worst relative gradient error %.3g\n", label.c_str(), worst);
}

Scenario paper_with(double omega0_1, double omega0_2, double zeta1, double zeta2, double ta) {
  Scenario sc;
  return with(with(with(with(with(sc, "omega0_1", omega0_1), "omega0_2", omega0_2), "zeta1", zeta1), "zeta2", zeta2), "ta",
              ta);
}

TEST(Sensitivity, GradientsMatchCentralDifferencesOnThePaperCase) { check_gradients(Scenario{}, "paper"); }

TEST(Sensitivity, GradientsMatchCentralDifferencesAtUnderdampedGainsAndShortTa) {
  check_gradients(paper_with(4.0, 6.0, 0.4, 0.7, 1.3), "underdamped");
}

TEST(Sensitivity, GradientsMatchCentralDifferencesWithModelMismatchAndComputedTorque) {
  Scenario sc = paper_with(7.0, 11.0, 0.8, 1.2, 2.4);
  sc.controller.law = control::ControlLaw::computed_torque;
  sc.plant.payload_mass = 0.002;
  sc.plant.m1 *= 1.1;
  sc.plant.viscous = Vec2(2e-5, 1e-5);
  sc.plant.coulomb = Vec2(1e-5, 5e-6);
  sc.plant.coulomb_velocity = 0.05;
  sc.initial_offset = Vec2(1e-3, -2e-3);
  check_gradients(sc, "mismatch_computed_torque", 1e-18);  // computed torque: |e| ~ 1e-6 rad
}

// ISE of the exactly linearized loop from the closed form, by 16-point Gauss-Legendre on 1 ms
// panels (the integrand is smooth between breakpoints, which fall on panel edges for these Ta).
double closed_form_ise(const Scenario& sc, int j, double t_end) {
  static const double x[8] = {0.0950125098376374, 0.2816035507792589, 0.4580167776572274, 0.6178762444026438,
                              0.7554044083550030, 0.8656312023878318, 0.9445750230732326, 0.9894009349916499};
  static const double w[8] = {0.1894506104550685, 0.1826034150449236, 0.1691565193950025, 0.1495959888165767,
                              0.1246289712555339, 0.0951585116824928, 0.0622535239386479, 0.0271524594117541};
  const double h = 1e-3;
  const int n = static_cast<int>(std::lround(t_end / h));
  const double kp = sc.controller.gains.kp[j], kd = sc.controller.gains.kd[j];
  double sum = 0.0;
  for (int i = 0; i < n; ++i) {
    const double c = (i + 0.5) * h;
    for (int q = 0; q < 8; ++q)
      for (double sgn : {-1.0, 1.0}) {
        const double e = linear_error(sc.reference.joint(j), kp, kd, c + sgn * 0.5 * h * x[q]);
        sum += 0.5 * h * w[q] * e * e;
      }
  }
  return sum;
}

TEST(Sensitivity, IseMatchesTheClosedFormOfTheLinearizedLoop) {
  for (const Scenario& sc : {Scenario{}, paper_with(4.0, 6.0, 0.4, 0.7, 1.5)}) {
    SmoothEvaluator ev(tight(), {}, 10);  // rtol 1e-13
    const SmoothResult& r = ev.run(sc, false);
    ASSERT_TRUE(r.ok()) << r.message;
    for (int j = 0; j < 2; ++j) EXPECT_NEAR(r.ise[j], closed_form_ise(sc, j, 8.0), kTolClosedForm * r.ise[j]);
  }
}

TEST(Sensitivity, IseAndTorqueMatchTheRungeKuttaSimulator) {
  Scenario sc = paper_with(7.0, 11.0, 0.8, 1.2, 2.4);
  sc.plant.payload_mass = 0.002;  // a mismatch: the loop is no longer linear
  SimOptions so = tight();
  so.output_dt = 0.1;
  TrajectoryLog log;
  const SimSummary s = simulate(sc, so, &log);
  ASSERT_TRUE(s.ok());
  SmoothEvaluator ev(tight(), {}, 80);  // samples every 0.1 s, like the log
  const SmoothResult& r = ev.run(sc, false);
  ASSERT_TRUE(r.ok()) << r.message;
  for (int j = 0; j < 2; ++j) {
    EXPECT_NEAR(r.ise[j], s.metrics.rms_error[j] * s.metrics.rms_error[j] * 8.0, kTolSimulator * r.ise[j]);
    for (std::size_t k = 0; k < r.sample_times.size(); ++k) {
      ASSERT_NEAR(log.rows[k].t, r.sample_times[k], 1e-12);
      EXPECT_NEAR(r.tau[2 * k + j], log.rows[k].tau[j], kTolSimulator * std::abs(log.rows[k].tau[j]) + 1e-15) << k;
      EXPECT_NEAR(r.dq[2 * k + j], log.rows[k].dq[j], kTolSimulator * 1e-2 + 1e-12) << k;
    }
  }
}

TEST(Sensitivity, NonSmoothStudiesAreRefusedNamingTheCause) {
  const auto message = [](const Scenario& sc) {
    try {
      require_smooth(sc, "tuning.algorithm = slsqp");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(message(Scenario{}), "");
  Scenario digital;
  digital.controller.digital.sample_period = 1e-3;
  EXPECT_NE(message(digital).find("controller.sample_period"), std::string::npos);
  Scenario saturated;
  saturated.controller.tau_max = Vec2(0.01, 0.01);
  EXPECT_NE(message(saturated).find("controller.tau_max"), std::string::npos);
  Scenario noisy;
  noisy.controller.digital.noise_std = 1e-4;
  EXPECT_NE(message(noisy).find("tuning.algorithm = slsqp"), std::string::npos);
}

TEST(Sensitivity, TheParametersAreTunableQuantitiesAtMostKDualDirections) {
  const auto message = [](const std::vector<std::string>& names) {
    try {
      SmoothEvaluator ev(tight(), names, 1);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(message(kAll), "");
  EXPECT_EQ(message({"kp1"}), "tuning: variable = kp1: must be one of omega0_1, omega0_2, zeta1, zeta2, ta");
  std::vector<std::string> six = kAll;
  six.push_back("ta");
  EXPECT_EQ(message(six), "tuning: variables = 6 names: must be at most 5 with gradients (one dual direction each, "
                          "sim::kDualDirections)");
  SmoothEvaluator ev(tight(), {"ta", "zeta2"}, 1);
  ASSERT_EQ(ev.parameters().size(), 2U);
  EXPECT_EQ(ev.parameters()[0]->name, "ta");
  EXPECT_EQ(ev.parameters()[1]->name, "zeta2");
}

}  // namespace
}  // namespace flgrip::sim
