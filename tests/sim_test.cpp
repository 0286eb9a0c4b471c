// Tests of src/sim: the closed-loop simulator against the closed-form error of the exactly
// linearized loop (derived here, independently of src/flgrip/sim/linear_error.hpp), conservation of
// energy, agreement of the two integrators, the static equilibrium under model mismatch, the
// digital zero-order hold, and failures reported as results.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <vector>

#include "flgrip/control/controller.hpp"
#include "flgrip/model/dynamics.hpp"
#include "flgrip/sim/findings.hpp"
#include "flgrip/sim/linear_error.hpp"
#include "flgrip/sim/result.hpp"
#include "flgrip/sim/scenario.hpp"
#include "flgrip/sim/simulate.hpp"
#include "test_support.hpp"

namespace flgrip {
namespace {

using control::ControlLaw;
using sim::Integrator;
using sim::LogRow;
using sim::Scenario;
using sim::SimOptions;
using sim::SimSummary;
using sim::Status;
using sim::TrajectoryLog;
using trajectory::Phase;
using trajectory::TrapezoidProfile;
using trajectory::TrapezoidTrajectory;

constexpr double kTolClosedForm = 1e-9;     // [rad], simulated vs closed-form error at rtol 1e-10
constexpr double kTolMetric = 1e-3;         // relative: "within 0.1 %" of the true value
// Relative, maxima at the default rtol 1e-8. Step ends alone miss an interior peak by about
// (omega h)^2 / 8 (up to ~6e-4 here, inside 0.1 %); the cubic Hermite refinement on the step's
// end values and slopes is O((omega h)^4) ~ 1e-6, so this tighter bound is what tests it.
constexpr double kTolRefinedMax = 2e-5;
constexpr double kTolQuadrature = 1e-6;     // relative, RMS against Simpson quadrature
constexpr double kTolEnergyDrift = 1e-9;    // relative, zero torque, no friction, rtol 1e-12
constexpr double kTolIntegrators = 1e-8;    // [rad], dopri5 vs cvodes at rtol 1e-10
constexpr double kTolEquilibrium = 1e-8;    // [rad]
constexpr double kTolRkf78Peaks = 1e-4;     // relative, peaks refined inside rkf78's long steps (spec: 1e-3)
constexpr double kTolRoundoff = 1e-12;

const Integrator kIntegrators[] = {Integrator::dopri5, Integrator::rkf78, Integrator::cvodes};
constexpr int kNumIntegrators = 3;  // the last one, CVODES, is the reference

std::string name(Integrator i) { return std::string(sim::to_string(i)); }

// ---- the closed form, derived here ----------------------------------------------------------------
// With plant == model and FL-PD, each joint obeys e'' + kd e' + kp e = ddq_d(t), e(0) = e'(0) = 0,
// and ddq_d = a [H(t) - H(t - Ta) - H(t - (Tf - Ta)) + H(t - Tf)] (a = qdd_max, H = unit step).
// By linearity e is the same combination of the step response S of 1 / (s^2 + kd s + kp):
// with the roots r1, r2 of s^2 + kd s + kp (complex when underdamped), partial fractions give
//   S(t)   = 1/kp + e^{r1 t} / (r1 (r1 - r2)) + e^{r2 t} / (r2 (r2 - r1)),
//   S'(t)  = (e^{r1 t} - e^{r2 t}) / (r1 - r2),
//   S''(t) = (r1 e^{r1 t} - r2 e^{r2 t}) / (r1 - r2),
// for t > 0 and zero before; S(0) = S'(0) = 0, S''(0+) = 1. (Not valid at critical damping.)
class ClosedForm {
 public:
  ClosedForm(double kp, double kd) : kp_(kp) {
    const std::complex<double> disc = std::sqrt(std::complex<double>(kd * kd - 4.0 * kp, 0.0));
    r1_ = 0.5 * (-kd + disc);
    r2_ = 0.5 * (-kd - disc);
  }
  double S(double t, int derivative = 0) const {
    if (t <= 0.0) return 0.0;
    const std::complex<double> e1 = std::exp(r1_ * t), e2 = std::exp(r2_ * t), d = r1_ - r2_;
    switch (derivative) {
      case 0: return 1.0 / kp_ + (e1 / (r1_ * d) - e2 / (r2_ * d)).real();
      case 1: return ((e1 - e2) / d).real();
      default: return ((r1_ * e1 - r2_ * e2) / d).real();
    }
  }
  /// e, e' or e'' of a joint following `p`.
  double error(const TrapezoidProfile& p, double t, int derivative = 0) const {
    const double a = p.qdd_max(), Ta = p.Ta(), Tf = p.Tf();
    return a * (S(t, derivative) - S(t - Ta, derivative) - S(t - (Tf - Ta), derivative) +
                S(t - Tf, derivative));
  }

 private:
  double kp_;
  std::complex<double> r1_, r2_;
};

Scenario paper_scenario() { return Scenario{}; }

SimOptions accurate_options(Integrator integrator, double t_end = 8.0) {
  SimOptions o;
  o.integrator = integrator;
  o.t_end = t_end;
  o.rtol = 1e-10;
  o.atol = 1e-12;
  o.output_dt = 1e-3;
  return o;
}

// max over [t0, t1] of f: a grid of spacing <= dt, then golden-section refinement around the best
// grid point (f is smooth between the breakpoints, which are grid points here).
template <class F>
double maximize(F&& f, double t0, double t1, double dt = 1e-3) {
  const int n = std::max(2, static_cast<int>(std::ceil((t1 - t0) / dt)));
  const double h = (t1 - t0) / n;
  int best = 0;
  double best_value = f(t0);
  for (int i = 1; i <= n; ++i) {
    const double v = f(t0 + i * h);
    if (v > best_value) best_value = v, best = i;
  }
  double a = t0 + std::max(0, best - 1) * h, b = t0 + std::min(n, best + 1) * h;
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  for (int it = 0; it < 80; ++it) {
    const double c = b - g * (b - a), d = a + g * (b - a);
    if (f(c) > f(d)) b = d; else a = c;
  }
  return std::max(best_value, f(0.5 * (a + b)));
}

// Composite Simpson rule over [a, b] with n (even) intervals.
template <class F>
double simpson(F&& f, double a, double b, int n) {
  const double h = (b - a) / n;
  double s = f(a) + f(b);
  for (int i = 1; i < n; ++i) s += (i % 2 ? 4.0 : 2.0) * f(a + i * h);
  return s * h / 3.0;
}

// Phase intervals of a trajectory clipped to [0, t_end], each closed (a metric includes both ends).
std::vector<std::pair<double, double>> phase_intervals(const TrapezoidTrajectory& tr, double t_end) {
  const auto s = tr.phase_starts();
  const double ends[4] = {s[1], s[2], s[3], std::max(t_end, s[3])};
  std::vector<std::pair<double, double>> out;
  for (int k = 0; k < 4; ++k) out.emplace_back(std::min(s[k], t_end), std::min(ends[k], t_end));
  return out;
}

// ---- the closed-form oracle -------------------------------------------------------------------------

// Every logged row (8001 rows) against the closed form, for both integrators.
TEST(SimClosedForm, FlPdErrorEqualsClosedFormForBothIntegrators) {
  const Scenario sc = paper_scenario();
  const control::Gains& k = sc.controller.gains;
  for (const Integrator integrator : kIntegrators) {
    SCOPED_TRACE(name(integrator));
    TrajectoryLog log;
    const SimSummary s = sim::simulate(sc, accurate_options(integrator), &log);
    ASSERT_TRUE(s.ok()) << s.message;
    ASSERT_EQ(log.rows.size(), 8001u);
    double worst = 0.0;
    for (std::size_t n = 0; n < log.rows.size(); ++n) {
      const LogRow& r = log.rows[n];
      EXPECT_NEAR(r.t, 1e-3 * static_cast<double>(n), 1e-12);
      for (int i = 0; i < 2; ++i) {
        const double expected = ClosedForm(k.kp[i], k.kd[i]).error(sc.reference.joint(i), r.t);
        worst = std::max(worst, std::abs(r.e[i] - expected));
        EXPECT_NEAR(r.q[i], r.qd[i] - r.e[i], kTolRoundoff);  // e = q_d - q
      }
    }
    EXPECT_LE(worst, kTolClosedForm);
  }
}

// src/flgrip/sim/linear_error.hpp against the closed form above (under- and overdamped gains, 2000
// instants each), and, for critical damping too, against the ODE residual.
TEST(SimClosedForm, LinearErrorHelpersMatchClosedFormAndSatisfyTheOde) {
  const TrapezoidProfile p = paper_scenario().reference.joint(0);
  const double a = std::abs(p.qdd_max());
  struct G { double kp, kd; };
  const G gains[] = {{87.855, 18.39939}, {36.0, 2.4}, {25.0, 15.0}, {25.0, 10.0}};  // last: critical
  for (const G& g : gains) {
    SCOPED_TRACE("kp = " + std::to_string(g.kp) + ", kd = " + std::to_string(g.kd));
    const bool critical = g.kd * g.kd == 4.0 * g.kp;
    // Near critical damping the closed form is evaluated just above it; the error is O(1e-6).
    const ClosedForm cf(g.kp, critical ? g.kd * (1.0 + 1e-6) : g.kd);
    const double tol_cf = critical ? 1e-5 * a / g.kp : kTolRoundoff * 10 * a / g.kp;
    const double h = 1e-5;
    for (int j = 0; j < 2000; ++j) {
      const double t = 8.0 * (j + 0.5) / 2000.0;
      const double e = sim::linear_error(p, g.kp, g.kd, t);
      const double de = sim::linear_error_rate(p, g.kp, g.kd, t);
      EXPECT_NEAR(e, cf.error(p, t), tol_cf) << "t = " << t;
      EXPECT_NEAR(de, cf.error(p, t, 1), tol_cf * g.kd) << "t = " << t;
      // ODE residual with e'' from central differences of e' (away from the breakpoints).
      const auto starts = paper_scenario().reference.trapezoid().phase_starts();
      bool near_break = false;
      for (double b : starts) near_break |= std::abs(t - b) < 2 * h;
      if (near_break) continue;
      const double dde = (sim::linear_error_rate(p, g.kp, g.kd, t + h) -
                          sim::linear_error_rate(p, g.kp, g.kd, t - h)) / (2 * h);
      EXPECT_NEAR(dde + g.kd * de + g.kp * e, p.at(t).ddq, 1e-7 * a) << "t = " << t;
      // e' is the derivative of e.
      const double de_fd = (sim::linear_error(p, g.kp, g.kd, t + h) -
                            sim::linear_error(p, g.kp, g.kd, t - h)) / (2 * h);
      EXPECT_NEAR(de_fd, de, 1e-7 * a / std::sqrt(g.kp));
    }
    EXPECT_EQ(sim::linear_error(p, g.kp, g.kd, 0.0), 0.0);
    EXPECT_EQ(sim::linear_error_rate(p, g.kp, g.kd, 0.0), 0.0);
    EXPECT_EQ(sim::linear_error(p, g.kp, g.kd, -1.0), 0.0);
  }
}

// An initial offset with computed torque: the homogeneous solution e(t) = e0 (1 - kp S(t)),
// e(0) = e0 = -offset, e'(0) = 0 (dq(0) = dq_d(0) = 0).
TEST(SimClosedForm, InitialOffsetDecaysAsHomogeneousSolution) {
  Scenario sc = paper_scenario();
  sc.controller.law = ControlLaw::computed_torque;
  sc.initial_offset = Vec2(0.01, -0.02);
  const control::Gains& k = sc.controller.gains;
  TrajectoryLog log;
  const SimSummary s = sim::simulate(sc, accurate_options(Integrator::dopri5, 3.0), &log);
  ASSERT_TRUE(s.ok()) << s.message;
  double worst = 0.0;
  for (const LogRow& r : log.rows)
    for (int i = 0; i < 2; ++i) {
      const double e0 = -sc.initial_offset[i];
      const double expected = e0 * (1.0 - k.kp[i] * ClosedForm(k.kp[i], k.kd[i]).S(r.t));
      worst = std::max(worst, std::abs(r.e[i] - expected));
    }
  EXPECT_LE(worst, kTolClosedForm);
  EXPECT_NEAR(log.rows[0].q[0], log.rows[0].qd[0] + sc.initial_offset[0], kTolRoundoff);
}

TEST(SimClosedForm, ComputedTorqueWithExactModelTracksExactly) {
  Scenario sc = paper_scenario();
  sc.controller.law = ControlLaw::computed_torque;
  sc.plant = test::loaded_parameters();
  sc.controller.model = sc.plant;
  for (const Integrator integrator : kIntegrators) {
    SCOPED_TRACE(name(integrator));
    TrajectoryLog log;
    const SimSummary s = sim::simulate(sc, accurate_options(integrator), &log);
    ASSERT_TRUE(s.ok()) << s.message;
    double worst = 0.0;
    for (const LogRow& r : log.rows) worst = std::max(worst, r.e.cwiseAbs().maxCoeff());
    EXPECT_LE(worst, kTolClosedForm);
    EXPECT_LE(s.metrics.max_abs_error.maxCoeff(), kTolClosedForm);
  }
}

// ---- metrics ------------------------------------------------------------------------------------

struct TrueMetrics {
  Vec2 max_abs_error, rms_error, final_error, peak_abs_torque;
  std::array<Vec2, 4> max_abs_error_phase;
};

// The metrics of the exactly linearized FL-PD loop from the closed form: maxima by grid +
// golden section, RMS by Simpson per phase, torque by the plant's inverse dynamics at
// q = q_d - e, dq = dq_d - e', ddq = kp e + kd e' (= z, the linearized acceleration).
TrueMetrics true_metrics(const Scenario& sc, double t_end) {
  const control::Gains& k = sc.controller.gains;
  const model::Model plant(sc.plant);
  const auto phases = phase_intervals(sc.reference.trapezoid(), t_end);
  TrueMetrics m;
  for (int i = 0; i < 2; ++i) {
    const ClosedForm cf(k.kp[i], k.kd[i]);
    const TrapezoidProfile& p = sc.reference.joint(i);
    const auto abs_e = [&](double t) { return std::abs(cf.error(p, t)); };
    const auto e2 = [&](double t) { return std::pow(cf.error(p, t), 2); };
    double integral = 0.0;
    m.max_abs_error[i] = 0.0;
    for (int ph = 0; ph < 4; ++ph) {
      const auto [lo, hi] = phases[ph];
      m.max_abs_error_phase[ph][i] = hi > lo ? maximize(abs_e, lo, hi) : 0.0;
      m.max_abs_error[i] = std::max(m.max_abs_error[i], m.max_abs_error_phase[ph][i]);
      if (hi > lo) integral += simpson(e2, lo, hi, 4000);
    }
    m.rms_error[i] = std::sqrt(integral / t_end);
    m.final_error[i] = std::abs(cf.error(p, t_end));
  }
  const auto tau = [&](double t, int i) {
    const trajectory::Reference r = sc.reference.at(t);
    Vec2 e, de;
    for (int j = 0; j < 2; ++j) {
      const ClosedForm cf(k.kp[j], k.kd[j]);
      e[j] = cf.error(sc.reference.joint(j), t);
      de[j] = cf.error(sc.reference.joint(j), t, 1);
    }
    const Vec2 z = k.kp.cwiseProduct(e) + k.kd.cwiseProduct(de);
    return std::abs(plant.inverse_dynamics(Vec2(r.q - e), Vec2(r.dq - de), z)[i]);
  };
  for (int i = 0; i < 2; ++i) {
    m.peak_abs_torque[i] = 0.0;
    for (const auto& [lo, hi] : phases)
      if (hi > lo) m.peak_abs_torque[i] = std::max(m.peak_abs_torque[i], maximize([&](double t) { return tau(t, i); }, lo, hi));
  }
  return m;
}

void expect_relative(double actual, double expected, double tol, const std::string& what) {
  EXPECT_NEAR(actual, expected, tol * std::abs(expected)) << what;
}

// Paper case at the default rtol 1e-8: max |e1| ~ qdd_max1 / Kp = 8.69e-4 rad (the step response
// of the accelerate phase), every maximum within 0.1 % of the closed form's (in fact within
// kTolRefinedMax).
TEST(SimMetrics, PaperCaseMaximaMatchClosedFormAtDefaultTolerance) {
  const Scenario sc = paper_scenario();
  const TrueMetrics truth = true_metrics(sc, 8.0);
  const double a1 = std::abs(sc.reference.joint(0).qdd_max()), kp1 = sc.controller.gains.kp[0];
  // The closed form itself: the plateau a / kp, reached (to 1e-6) inside the accelerate phase.
  EXPECT_NEAR(truth.max_abs_error[0], a1 / kp1, 1e-6 * a1 / kp1);
  EXPECT_NEAR(a1 / kp1, 8.69e-4, 5e-7);
  EXPECT_NEAR(truth.max_abs_error_phase[0][0], truth.max_abs_error[0], 1e-6 * truth.max_abs_error[0]);
  for (const Integrator integrator : kIntegrators) {
    SCOPED_TRACE(name(integrator));
    SimOptions o;
    o.integrator = integrator;
    const SimSummary s = sim::simulate(sc, o);
    ASSERT_TRUE(s.ok()) << s.message;
    const double tol = integrator == Integrator::rkf78 ? kTolRkf78Peaks : kTolRefinedMax;
    for (int i = 0; i < 2; ++i) {
      expect_relative(s.metrics.max_abs_error[i], truth.max_abs_error[i], tol, "max |e|");
      for (int ph = 0; ph < 4; ++ph)
        expect_relative(s.metrics.max_abs_error_phase[ph][i], truth.max_abs_error_phase[ph][i],
                        tol, "max |e| in phase " + std::to_string(ph));
      expect_relative(s.metrics.peak_abs_torque[i], truth.peak_abs_torque[i], tol, "peak |tau|");
    }
    // The accelerate phase holds the maximum (to the 0.1 % resolution of the metric).
    EXPECT_GE(s.metrics.max_abs_error_phase[0][0], (1.0 - kTolMetric) * s.metrics.max_abs_error[0]);
  }
}

// Light damping (zeta = 0.2): the error overshoots by ~50 % and its peaks fall between integrator
// steps; the in-step refinement recovers them to kTolRefinedMax at the default rtol 1e-8.
TEST(SimMetrics, MaximaAreRefinedBetweenStepsAtDefaultTolerance) {
  Scenario sc = paper_scenario();
  sc.controller.gains = control::Gains::from_damping(Vec2(0.2, 0.2), Vec2(6.0, 6.0));
  sc.plant.payload_mass = 0.002;  // the same payload in plant and model: still exact
  sc.controller.model = sc.plant;
  const TrueMetrics truth = true_metrics(sc, 8.0);
  for (const Integrator integrator : kIntegrators) {
    SCOPED_TRACE(name(integrator));
    SimOptions o;
    o.integrator = integrator;
    const SimSummary s = sim::simulate(sc, o);
    ASSERT_TRUE(s.ok()) << s.message;
    const double tol = integrator == Integrator::rkf78 ? kTolRkf78Peaks : kTolRefinedMax;
    for (int i = 0; i < 2; ++i) {
      expect_relative(s.metrics.max_abs_error[i], truth.max_abs_error[i], tol, "max |e|");
      for (int ph = 0; ph < 4; ++ph)
        expect_relative(s.metrics.max_abs_error_phase[ph][i], truth.max_abs_error_phase[ph][i],
                        tol, "max |e| in phase " + std::to_string(ph));
      expect_relative(s.metrics.peak_abs_torque[i], truth.peak_abs_torque[i], tol, "peak |tau|");
    }
  }
}

// RMS, |e(Tf)| and |e(t_end)| against the closed form at rtol 1e-10, for t_end after Tf (8 s), at
// it (6 s) and before it (5 s: error_at_tf is NaN, the final error is mid-deceleration).
TEST(SimMetrics, RmsAndEndpointErrorsMatchClosedForm) {
  const Scenario sc = paper_scenario();
  const control::Gains& k = sc.controller.gains;
  for (const double t_end : {8.0, 6.0, 5.0}) {
    const TrueMetrics truth = true_metrics(sc, t_end);
    for (const Integrator integrator : kIntegrators) {
      SCOPED_TRACE(name(integrator) + ", t_end = " + std::to_string(t_end));
      SimOptions o = accurate_options(integrator, t_end);
      o.output_dt = 0.0;
      const SimSummary s = sim::simulate(sc, o);
      ASSERT_TRUE(s.ok()) << s.message;
      EXPECT_EQ(s.t_reached, t_end);
      for (int i = 0; i < 2; ++i) {
        const ClosedForm cf(k.kp[i], k.kd[i]);
        expect_relative(s.metrics.rms_error[i], truth.rms_error[i], kTolQuadrature, "rms");
        EXPECT_NEAR(s.metrics.final_error[i], truth.final_error[i], kTolClosedForm);
        if (t_end >= sc.reference.Tf())
          EXPECT_NEAR(s.metrics.error_at_tf[i], std::abs(cf.error(sc.reference.joint(i), 6.0)),
                      kTolClosedForm);
        else
          EXPECT_TRUE(std::isnan(s.metrics.error_at_tf[i]));
        EXPECT_EQ(s.metrics.saturated_fraction[i], 0.0);
      }
    }
  }
  // The 5 s case ends mid-deceleration, where |e| ~ a / kp: final_error is not trivially small.
  EXPECT_GT(true_metrics(sc, 5.0).final_error[0], 1e-4);
}

// ---- energy -------------------------------------------------------------------------------------

Scenario passive_scenario() {
  Scenario sc = paper_scenario();
  sc.controller.law = ControlLaw::none;
  return sc;
}

// Zero torque, no friction: the gripper swings as a double pendulum for 2 s; E = T + V stays
// constant (rows every 1 ms, rtol 1e-12).
TEST(SimEnergy, TotalEnergyIsConservedWithoutTorqueOrFriction) {
  const Scenario sc = passive_scenario();
  const model::Model plant(sc.plant);
  for (const Integrator integrator : kIntegrators) {
    SCOPED_TRACE(name(integrator));
    SimOptions o = accurate_options(integrator, 2.0);
    o.rtol = 1e-12;
    o.atol = 1e-14;
    TrajectoryLog log;
    const SimSummary s = sim::simulate(sc, o, &log);
    ASSERT_TRUE(s.ok()) << s.message;
    ASSERT_EQ(log.rows.size(), 2001u);
    const double E0 = plant.total_energy(log.rows[0].q, log.rows[0].dq);
    double drift = 0.0, max_speed = 0.0;
    for (const LogRow& r : log.rows) {
      drift = std::max(drift, std::abs(plant.total_energy(r.q, r.dq) - E0) / std::abs(E0));
      max_speed = std::max(max_speed, r.dq.norm());
      EXPECT_EQ(r.tau, Vec2::Zero());
    }
    EXPECT_LE(drift, kTolEnergyDrift);
    EXPECT_GT(max_speed, 1.0);  // it really moved: energy was exchanged between T and V
  }
}

// Viscous friction: dE/dt = -dq^T F dq <= 0, so E never increases (up to integration error) and
// the loss equals the dissipated work int dq^T diag(b) dq dt (trapezoidal rule on the 1 ms log).
TEST(SimEnergy, ViscousFrictionDissipatesEnergyMonotonically) {
  Scenario sc = passive_scenario();
  sc.plant.viscous = Vec2(2e-6, 1e-6);
  const model::Model plant(sc.plant);
  SimOptions o = accurate_options(Integrator::dopri5, 2.0);
  o.rtol = 1e-12;
  o.atol = 1e-14;
  TrajectoryLog log;
  const SimSummary s = sim::simulate(sc, o, &log);
  ASSERT_TRUE(s.ok()) << s.message;
  const double E0 = plant.total_energy(log.rows[0].q, log.rows[0].dq);
  double previous = E0, dissipated = 0.0;
  for (std::size_t n = 1; n < log.rows.size(); ++n) {
    const LogRow& r = log.rows[n];
    const double E = plant.total_energy(r.q, r.dq);
    EXPECT_LE(E, previous + kTolEnergyDrift * std::abs(E0)) << "t = " << r.t;
    previous = E;
    const auto power = [&](const LogRow& x) {
      return sc.plant.viscous.dot(x.dq.cwiseProduct(x.dq));
    };
    dissipated += 0.5 * (r.t - log.rows[n - 1].t) * (power(r) + power(log.rows[n - 1]));
  }
  EXPECT_GT(E0 - previous, 1e-3 * std::abs(E0));  // a visible loss
  EXPECT_NEAR(E0 - previous, dissipated, 1e-3 * dissipated);
}

// ---- integrators agree --------------------------------------------------------------------------

void expect_integrators_agree(const Scenario& sc, double t_end, double tol) {
  TrajectoryLog logs[kNumIntegrators];
  SimSummary sums[kNumIntegrators];
  for (int j = 0; j < kNumIntegrators; ++j) {
    sums[j] = sim::simulate(sc, accurate_options(kIntegrators[j], t_end), &logs[j]);
    ASSERT_TRUE(sums[j].ok()) << sums[j].message;
  }
  const int ref = kNumIntegrators - 1;
  for (int j = 0; j < ref; ++j) {
    SCOPED_TRACE(name(kIntegrators[j]) + " vs " + name(kIntegrators[ref]));
    ASSERT_EQ(logs[j].rows.size(), logs[ref].rows.size());
    double worst = 0.0;
    for (std::size_t n = 0; n < logs[j].rows.size(); ++n) {
      ASSERT_EQ(logs[j].rows[n].t, logs[ref].rows[n].t);
      worst = std::max(worst, (logs[j].rows[n].e - logs[ref].rows[n].e).cwiseAbs().maxCoeff());
    }
    EXPECT_LE(worst, tol);
    const sim::Metrics &a = sums[j].metrics, &b = sums[ref].metrics;
    // Peaks are refined inside steps by Hermite interpolation (O((omega h)^4)); rkf78's steps
    // are long, so its peaks are good to kTolRkf78Peaks relative rather than to the state tolerance.
    const bool long_steps = kIntegrators[j] == Integrator::rkf78;
    for (int i = 0; i < 2; ++i) {
      EXPECT_NEAR(a.max_abs_error[i], b.max_abs_error[i],
                  long_steps ? kTolRkf78Peaks * b.max_abs_error[i] : tol);
      EXPECT_NEAR(a.rms_error[i], b.rms_error[i], tol);
      EXPECT_NEAR(a.final_error[i], b.final_error[i], tol);
      EXPECT_NEAR(a.peak_abs_torque[i], b.peak_abs_torque[i],
                  (long_steps ? kTolRkf78Peaks : 1e-6) * b.peak_abs_torque[i]);
    }
    EXPECT_EQ(sums[j].solver.segments, sums[ref].solver.segments);
  }
}

// Model mismatch (controller model m2 +20 %, 2 g payload and friction in the plant only).
TEST(SimIntegrators, Dopri5AndCvodesAgreeUnderModelMismatch) {
  Scenario sc = paper_scenario();
  sc.plant.payload_mass = 0.002;
  sc.plant.viscous = Vec2(1e-5, 5e-6);
  sc.plant.coulomb = Vec2(2e-6, 1e-6);
  sc.plant.coulomb_velocity = 1e-2;
  sc.controller.model.m2 *= 1.2;
  expect_integrators_agree(sc, 8.0, kTolIntegrators);
}

// Digital controller: 1 ms sampling, one-sample delay, difference velocity, measurement noise,
// 3 s (3000 segments). No encoder here: with quantized angles the torque is locally constant in
// the state, so between quantization flips the loop is open and the plant's open-loop instability
// (measured growth ~ e^{28 t}) amplifies 1e-11 integrator differences until a flip; agreement is
// then not a property of the integrators. The encoder path is checked exactly by
// SimDigital.TorqueIsHeldBetweenSamplesAndEqualsControllerSample.
TEST(SimIntegrators, Dopri5AndCvodesAgreeForDigitalController) {
  Scenario sc = paper_scenario();
  sc.controller.model.m2 *= 1.1;
  sc.controller.digital.sample_period = 1e-3;
  sc.controller.digital.delay_samples = 1;
  sc.controller.digital.noise_std = 1e-5;
  expect_integrators_agree(sc, 3.0, kTolIntegrators);
}

// ---- static equilibrium under mismatch ------------------------------------------------------------

// Long after Tf the reference rests at q_goal; at rest the plant needs tau = G(q) and FL-PD gives
// tau = M^(q) Kp e + G^(q), so the settled error solves Kp M^(q) e = G(q) - G^(q), q = q_goal - e.
// Solved here by Newton's method with a finite-difference Jacobian.
TEST(SimEquilibrium, SettledErrorSolvesStaticBalanceUnderMismatch) {
  Scenario sc = paper_scenario();
  sc.plant.payload_mass = 2e-4;
  sc.plant.viscous = Vec2(1e-5, 5e-6);  // vanishes at rest
  sc.controller.model.m2 *= 1.2;
  const model::Model plant(sc.plant), hat(sc.controller.model);
  const Vec2 kp = sc.controller.gains.kp;
  const Vec2 q_goal = sc.reference.at(1e9).q;
  const auto residual = [&](const Vec2& e) {
    const model::Trig t = model::Trig::of(Vec2(q_goal - e));
    return Vec2(hat.mass_matrix(t) * kp.cwiseProduct(e) - (plant.gravity_torque(t) - hat.gravity_torque(t)));
  };
  Vec2 e = Vec2::Zero();
  for (int it = 0; it < 50; ++it) {
    Mat2 J;
    const double h = 1e-7;
    for (int j = 0; j < 2; ++j)
      J.col(j) = (residual(Vec2(e + h * Vec2::Unit(j))) - residual(Vec2(e - h * Vec2::Unit(j)))) / (2 * h);
    const Vec2 step = J.inverse() * residual(e);
    e -= step;
    if (step.norm() < 1e-15) break;
  }
  ASSERT_LE(residual(e).norm(), 1e-15);
  ASSERT_GT(e.norm(), 1e-3);  // the mismatch gives a sizeable offset: the test can fail

  for (const Integrator integrator : kIntegrators) {
    SCOPED_TRACE(name(integrator));
    SimOptions o = accurate_options(integrator, sc.reference.Tf() + 20.0);
    o.output_dt = 1.0;
    TrajectoryLog log;
    const SimSummary s = sim::simulate(sc, o, &log);
    ASSERT_TRUE(s.ok()) << s.message;
    ASSERT_EQ(log.rows.back().t, o.t_end);
    EXPECT_NEAR(log.rows.back().e[0], e[0], kTolEquilibrium);
    EXPECT_NEAR(log.rows.back().e[1], e[1], kTolEquilibrium);
    EXPECT_NEAR(s.metrics.final_error[0], std::abs(e[0]), kTolEquilibrium);
    EXPECT_LE(log.rows.back().dq.norm(), 1e-9);
  }
}

// With integral action (Ki = 100 < Kd Kp, Routh-stable) the integral absorbs the constant
// gravity mismatch at rest, so the settled error is zero instead of the FL-PD offset.
TEST(SimEquilibrium, IntegralActionRemovesSteadyStateErrorUnderMismatch) {
  Scenario sc = paper_scenario();
  sc.plant.payload_mass = 2e-4;
  sc.controller.model.m2 *= 1.2;
  sc.controller.gains.ki = Vec2(100.0, 100.0);
  SimOptions o = accurate_options(Integrator::dopri5, sc.reference.Tf() + 20.0);
  o.output_dt = 1.0;
  TrajectoryLog log;
  const SimSummary s = sim::simulate(sc, o, &log);
  ASSERT_TRUE(s.ok()) << s.message;
  EXPECT_LE(log.rows.back().e.cwiseAbs().maxCoeff(), kTolEquilibrium);
  // ... while during the move the mismatch did produce a sizeable error.
  EXPECT_GT(s.metrics.max_abs_error.maxCoeff(), 1e-3);
}

// ---- failures are results -------------------------------------------------------------------------

TEST(SimFailures, StepLimitGivesMaxStepsStatusWithMessage) {
  for (const Integrator integrator : kIntegrators) {
    SCOPED_TRACE(name(integrator));
    SimOptions o;
    o.integrator = integrator;
    o.max_steps = 10;
    SimSummary s;
    ASSERT_NO_THROW(s = sim::simulate(paper_scenario(), o));
    EXPECT_EQ(s.status, Status::max_steps);
    EXPECT_FALSE(s.ok());
    EXPECT_NE(s.message.find("max_steps"), std::string::npos) << s.message;
    EXPECT_LT(s.t_reached, o.t_end);
    EXPECT_EQ(s.solver.steps, o.max_steps + 1);
  }
}

// Kp = 1e4 sampled every 0.5 s: the discrete loop multiplies the error by ~ -Kp Ts^2 / 2 per sample.
TEST(SimFailures, UnstableDigitalLoopReportsNonSuccessWithoutThrowing) {
  Scenario sc = paper_scenario();
  sc.controller.gains.kp = Vec2(1e4, 1e4);
  sc.controller.gains.kd = Vec2::Zero();
  sc.controller.digital.sample_period = 0.5;
  sc.controller.digital.velocity = control::VelocityEstimate::state;
  sc.initial_offset = Vec2(1e-3, 0.0);
  ASSERT_NO_THROW(sc.validate());
  for (const Integrator integrator : kIntegrators) {
    SCOPED_TRACE(name(integrator));
    SimOptions o;
    o.integrator = integrator;
    o.output_dt = 0.01;
    TrajectoryLog log;
    SimSummary s;
    ASSERT_NO_THROW(s = sim::simulate(sc, o, &log));
    EXPECT_NE(s.status, Status::success);
    EXPECT_FALSE(s.message.empty());
    EXPECT_LT(s.t_reached, o.t_end);
  }
}

// ---- breakpoints and the digital hold ---------------------------------------------------------------

std::int64_t segments(const Scenario& sc, double t_end) {
  SimOptions o;
  o.t_end = t_end;
  const SimSummary s = sim::simulate(sc, o);
  EXPECT_TRUE(s.ok()) << s.message;
  return s.solver.segments;
}

TEST(SimBreakpoints, SegmentsAreBreakpointsInsideTheRunPlusOne) {
  const Scenario paper = paper_scenario();
  EXPECT_EQ(segments(paper, 8.0), 4);   // breaks at 2, 4, 6
  EXPECT_EQ(segments(paper, 6.0), 3);   // 6 is the end, not a break
  EXPECT_EQ(segments(paper, 5.0), 3);
  EXPECT_EQ(segments(paper, 1.5), 1);
  Scenario triangle = paper;  // Ta = Tf - Ta is a single break
  triangle.reference = TrapezoidTrajectory::from_times(test::paper_q_start(), test::paper_q_goal(), 2.0, 1.0);
  EXPECT_EQ(segments(triangle, 3.0), 3);
  Scenario digital = paper;
  digital.controller.digital.sample_period = 0.01;
  EXPECT_EQ(segments(digital, 1.0), 100);  // samples at 0, 0.01, ..., 0.99; no phase break < 1 s
  // Phase breaks off the sample grid (0.3025, 0.6025, 0.905) add one segment each.
  digital.reference = TrapezoidTrajectory::from_times(test::paper_q_start(), test::paper_q_goal(), 0.905, 0.3025);
  EXPECT_EQ(segments(digital, 1.0), 103);
}

// Dyadic sample period and log spacing so that sample instants are exact rows: every row's torque
// is the one held since the last sample, and replaying Controller::sample on the logged state at
// the sample instants reproduces it bit for bit (delay 1, 12-bit encoder, model mismatch).
TEST(SimDigital, TorqueIsHeldBetweenSamplesAndEqualsControllerSample) {
  Scenario sc = paper_scenario();
  sc.controller.model.m2 *= 1.2;
  const double Ts = 0.015625;  // 2^-6 s
  sc.controller.digital.sample_period = Ts;
  sc.controller.digital.delay_samples = 1;
  sc.controller.digital.encoder_resolution = 0x1.0p-12;
  sc.controller.tau_max = Vec2(3e-3, 1e-3);
  SimOptions o;
  o.t_end = 2.5;
  o.output_dt = Ts / 8;
  TrajectoryLog log;
  const SimSummary s = sim::simulate(sc, o, &log);
  ASSERT_TRUE(s.ok()) << s.message;
  const control::Controller replay(sc.controller);
  control::DigitalState state;
  control::Command held;
  int changes = 0, saturated[2] = {0, 0};
  std::uint64_t k = 0;
  for (const LogRow& r : log.rows) {
    if (r.t == static_cast<double>(k) * Ts && r.t < o.t_end) {
      const control::Command next = replay.sample(state, k, r.q, r.dq, {r.qd, r.dqd, r.ddqd});
      changes += k > 0 && next.tau_unsat != held.tau_unsat;
      for (int i = 0; i < 2; ++i) saturated[i] += next.tau[i] != next.tau_unsat[i];
      held = next;
      ++k;
    }
    EXPECT_EQ(r.tau, held.tau) << "t = " << r.t;
  }
  EXPECT_EQ(k, 160u);  // 2.5 s / 2^-6 s
  EXPECT_GT(changes, 100);  // the controller's output does change from sample to sample
  // A held torque is saturated over whole sample intervals: the saturated fraction counts them.
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(s.metrics.saturated_fraction[i], saturated[i] * Ts / o.t_end, kTolRoundoff)
        << "joint " << i + 1;
  }
  EXPECT_GT(saturated[0] + saturated[1], 0);
  EXPECT_LT(saturated[0] + saturated[1], 2 * static_cast<int>(k));
}

// Regression for the phase chosen at a segment start: Tf - Ta = 2.7 - 0.9 is 1.8000000000000003
// in double while sample 180 of Ts = 0.01 is at 1.8 (two ulp earlier). The logged reference must
// still be the trajectory's value at every row.
TEST(SimDigital, LoggedReferenceEqualsTrajectoryWhenSamplesFallJustBeforeAPhaseBreak) {
  // Regression test (FAILED at commit 4e19b52, see the test report): in Simulator::run
  // (src/flgrip/sim/simulate.cpp) the phase break 1.8000000000000003 was skipped at t = 1.8 as "the same
  // instant" but the segment's phase was taken from phase_at(1.8) = cruise, so [1.8, 1.81) was
  // integrated with the cruise formula while the trajectory decelerates; the logged q_d was off by
  // up to |a| Ts^2 / 2 = 1.5e-5 rad and q = q_d - e jumped at 1.81 s.
  Scenario sc = paper_scenario();
  sc.reference = TrapezoidTrajectory::from_times(test::paper_q_start(), test::paper_q_goal(), 2.7, 0.9);
  ASSERT_GT(sc.reference.trapezoid().phase_starts()[2], 1.8);  // the premise: the break is just after 1.8
  sc.controller.digital.sample_period = 0.01;
  SimOptions o;
  o.t_end = 3.0;
  o.output_dt = 1e-3;
  TrajectoryLog log;
  const SimSummary s = sim::simulate(sc, o, &log);
  ASSERT_TRUE(s.ok()) << s.message;
  double worst_q = 0.0, worst_dq = 0.0;
  for (const LogRow& r : log.rows) {
    const trajectory::Reference ref = sc.reference.at(r.t);
    worst_q = std::max(worst_q, (r.qd - ref.q).cwiseAbs().maxCoeff());
    worst_dq = std::max(worst_dq, (r.dqd - ref.dq).cwiseAbs().maxCoeff());
  }
  EXPECT_LE(worst_q, kTolRoundoff);
  EXPECT_LE(worst_dq, kTolRoundoff);
}

// A time-optimal triangle from TrapezoidTrajectory::from_limits (D = 0.13 rad, a_max = 1 rad/s^2,
// v_max not reached), simulated with FL-PD and plant == model: the logged reference is the
// trajectory and the error is the closed form (a triangle is the trapezoid with Tf - Ta = Ta).
TEST(SimClosedForm, TimeOptimalTriangleFromLimitsFollowsClosedForm) {
  // Regression test (found while writing this suite; FAILED at commit 4e19b52, see the test
  // report): from_limits returns Ta one ulp below Tf - Ta (src/flgrip/trajectory/trapezoid.cpp), and
  // Simulator::run (src/flgrip/sim/simulate.cpp) skipped the break Tf - Ta as "the same instant" as Ta
  // while taking the segment's phase from phase_at(Ta) = cruise, so the whole deceleration was
  // integrated with the cruise formula (logged q_d off by 0.065 rad).
  Scenario sc = paper_scenario();
  sc.reference = TrapezoidTrajectory::from_limits(Vec2(0.5, 0.2), Vec2(0.63, 0.265), Vec2(100, 100),
                                                  Vec2(1.0, 1.0));
  const double Tf = 2.0 * std::sqrt(0.13 / 1.0);
  ASSERT_NEAR(sc.reference.Tf(), Tf, kTolRoundoff);
  const control::Gains& k = sc.controller.gains;
  TrajectoryLog log;
  const SimSummary s = sim::simulate(sc, accurate_options(Integrator::dopri5, Tf + 1.0), &log);
  ASSERT_TRUE(s.ok()) << s.message;
  double worst_ref = 0.0, worst_e = 0.0;
  for (const LogRow& r : log.rows) {
    worst_ref = std::max(worst_ref, (r.qd - sc.reference.at(r.t).q).cwiseAbs().maxCoeff());
    for (int i = 0; i < 2; ++i)
      worst_e = std::max(worst_e, std::abs(r.e[i] - ClosedForm(k.kp[i], k.kd[i]).error(sc.reference.joint(i), r.t)));
  }
  EXPECT_LE(worst_ref, kTolRoundoff);
  EXPECT_LE(worst_e, kTolClosedForm);
}

// Continuous-time runs log the trajectory's reference at every row too (paper case).
TEST(SimDigital, LoggedReferenceEqualsTrajectoryForContinuousController) {
  const Scenario sc = paper_scenario();
  SimOptions o;
  o.output_dt = 1e-3;
  TrajectoryLog log;
  ASSERT_TRUE(sim::simulate(sc, o, &log).ok());
  for (const LogRow& r : log.rows) {
    const trajectory::Reference ref = sc.reference.at(r.t);
    EXPECT_NEAR((r.qd - ref.q).cwiseAbs().maxCoeff(), 0.0, kTolRoundoff) << "t = " << r.t;
    EXPECT_NEAR((r.dqd - ref.dq).cwiseAbs().maxCoeff(), 0.0, kTolRoundoff) << "t = " << r.t;
  }
}

// ---- determinism --------------------------------------------------------------------------------

void expect_same_summary(const SimSummary& a, const SimSummary& b) {
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.message, b.message);
  EXPECT_EQ(a.t_reached, b.t_reached);
  const sim::Metrics &x = a.metrics, &y = b.metrics;
  EXPECT_EQ(x.max_abs_error, y.max_abs_error);
  EXPECT_EQ(x.rms_error, y.rms_error);
  EXPECT_EQ(x.final_error, y.final_error);
  for (int i = 0; i < 2; ++i)  // NaN when Tf > t_end: compare bit patterns via isnan
    EXPECT_TRUE(x.error_at_tf[i] == y.error_at_tf[i] ||
                (std::isnan(x.error_at_tf[i]) && std::isnan(y.error_at_tf[i])));
  for (int p = 0; p < 4; ++p) EXPECT_EQ(x.max_abs_error_phase[p], y.max_abs_error_phase[p]);
  EXPECT_EQ(x.peak_abs_torque, y.peak_abs_torque);
  EXPECT_EQ(x.saturated_fraction, y.saturated_fraction);
  EXPECT_EQ(a.solver.steps, b.solver.steps);
  EXPECT_EQ(a.solver.rhs_evaluations, b.solver.rhs_evaluations);
  EXPECT_EQ(a.solver.segments, b.solver.segments);
}

Scenario busy_scenario() {
  Scenario sc = paper_scenario();
  sc.plant.payload_mass = 0.001;
  sc.controller.model.m2 *= 1.1;
  sc.controller.gains.ki = Vec2(5.0, 5.0);
  sc.controller.tau_max = Vec2(6e-3, 1e-3);
  return sc;
}

TEST(SimDeterminism, RepeatedRunsGiveBitIdenticalSummaries) {
  for (const Integrator integrator : kIntegrators) {
    SCOPED_TRACE(name(integrator));
    SimOptions o;
    o.integrator = integrator;
    o.output_dt = 0.01;
    TrajectoryLog l1, l2;
    const SimSummary a = sim::simulate(busy_scenario(), o, &l1);
    const SimSummary b = sim::simulate(busy_scenario(), o, &l2);
    ASSERT_TRUE(a.ok()) << a.message;
    expect_same_summary(a, b);
    ASSERT_EQ(l1.rows.size(), l2.rows.size());
    for (std::size_t n = 0; n < l1.rows.size(); ++n) {
      EXPECT_EQ(l1.rows[n].e, l2.rows[n].e);
      EXPECT_EQ(l1.rows[n].tau, l2.rows[n].tau);
    }
  }
}

TEST(SimDeterminism, ReusedSimulatorMatchesFreshOne) {
  for (const Integrator integrator : kIntegrators) {
    SCOPED_TRACE(name(integrator));
    SimOptions o;
    o.integrator = integrator;
    Scenario other = paper_scenario();
    other.controller.digital.sample_period = 0.01;
    other.controller.digital.delay_samples = 1;
    sim::Simulator reused(o);
    const SimSummary first = reused.run(busy_scenario());
    (void)reused.run(other);
    const SimSummary again = reused.run(busy_scenario());
    const SimSummary fresh = sim::Simulator(o).run(busy_scenario());
    expect_same_summary(first, fresh);
    expect_same_summary(again, fresh);
  }
}

// ---- validation ---------------------------------------------------------------------------------

TEST(SimOptions, DefaultsAreValidAndEveryRuleNamesItsField) {
  EXPECT_NO_THROW(SimOptions{}.validate("sim"));
  struct Case {
    const char* field;
    void (*mutate)(SimOptions&);
  };
  const Case cases[] = {
      {"t_end", [](SimOptions& o) { o.t_end = 0.0; }},
      {"t_end", [](SimOptions& o) { o.t_end = test::kNaN; }},
      {"t_end", [](SimOptions& o) { o.t_end = kInf; }},
      {"rtol", [](SimOptions& o) { o.rtol = 1e-15; }},
      {"rtol", [](SimOptions& o) { o.rtol = 0.1; }},
      {"rtol", [](SimOptions& o) { o.rtol = test::kNaN; }},
      {"atol", [](SimOptions& o) { o.atol = 0.0; }},
      {"atol", [](SimOptions& o) { o.atol = 0.1; }},
      {"output_dt", [](SimOptions& o) { o.output_dt = -1e-3; }},
      {"output_dt", [](SimOptions& o) { o.output_dt = test::kNaN; }},
      {"output_dt", [](SimOptions& o) { o.output_dt = 1e-7; }},  // 8e7 rows
      {"max_steps", [](SimOptions& o) { o.max_steps = 0; }},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.field);
    SimOptions o;
    c.mutate(o);
    test::expect_input_error([&] { o.validate("[sim]"); }, c.field, "[sim]");
  }
}

TEST(Scenario, DefaultIsValidAndErrorsNameThePartAndField) {
  EXPECT_NO_THROW(Scenario{}.validate());
  {
    Scenario sc;
    sc.plant.m1 = -1.0;
    test::expect_input_error([&] { sc.validate(); }, "m1", "plant");
  }
  {
    Scenario sc;
    sc.controller.gains.kd[1] = -1.0;
    test::expect_input_error([&] { sc.validate(); }, "kd2", "controller");
  }
  {
    Scenario sc;
    sc.controller.model.l2 = 0.0;
    const std::string message = test::expect_input_error([&] { sc.validate(); }, "l2", "controller");
    EXPECT_NE(message.find("model"), std::string::npos) << message;  // the model, not the plant
  }
  {
    Scenario sc;
    sc.controller.digital.noise_std = 1e-4;  // continuous controller
    test::expect_input_error([&] { sc.validate(); }, "noise_std", "controller");
  }
  {
    Scenario sc;
    sc.initial_offset[1] = std::numeric_limits<double>::quiet_NaN();
    test::expect_input_error([&] { sc.validate(); }, "initial offset");
  }
}

TEST(SimOptions, IntegratorAndStatusNamesRoundTrip) {
  for (const Integrator i : kIntegrators) EXPECT_EQ(sim::parse_integrator(sim::to_string(i), "x"), i);
  test::expect_input_error([] { sim::parse_integrator("rk4", "cli"); }, "integrator", "cli");
  EXPECT_EQ(sim::to_string(Status::success), "success");
  EXPECT_EQ(sim::to_string(Status::max_steps), "max_steps");
}


// The check of a simulation (sim/findings.hpp): a run that stopped early is flagged with where.
TEST(SimFindings, ARunThatStoppedBeforeItsEndIsFlaggedACompleteOneIsNot) {
  sim::SimSummary s;
  s.t_reached = 2.0;
  EXPECT_TRUE(sim::simulation_findings(s, 2.0).empty());
  s.status = Status::max_steps;
  s.message = "step limit";
  s.t_reached = 0.75;
  const Findings f = sim::simulation_findings(s, 2.0);
  ASSERT_EQ(f.size(), 1U);
  EXPECT_EQ(f[0].check, "simulation_failed");
  EXPECT_EQ(f[0].message.rfind("The simulation stopped at t = 0.75 s of 2 s (max_steps: step limit);", 0), 0U) << f[0].message;
}

}  // namespace
}  // namespace flgrip
