// The NLopt algorithms of flgrip tune on a problem whose optimum is known independently: the
// paper's exactly linearized loop (plant == controller model), where each joint's error obeys
// e'' + Kd e' + Kp e = ddq_d (docs/model.md, "Closed-form error"). With Tf fixed, the peak
// acceleration D / (Ta (Tf - Ta)) makes the RMS error roughly proportional to
// 1 / (Ta^(1/2) (Tf - Ta)), so the objective has an interior minimum in Ta near Tf / 3, and it falls
// monotonically with omega0 (the optimum is on its upper bound). The oracle is the closed-form
// RMS error, integrated by Gauss-Legendre between the breakpoints and minimized by golden section:
// no ODE solver involved.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "flgrip/core/error.hpp"
#include "flgrip/sim/linear_error.hpp"
#include "flgrip/sim/simulate.hpp"
#include "flgrip/trajectory/trapezoid.hpp"
#include "flgrip/tune/algorithms.hpp"
#include "flgrip/tune/tuning.hpp"

namespace flgrip::tune {
namespace {

constexpr double kTolOptimum = 1e-6;  // relative, on every variable

constexpr double kOmega0Upper = 12.0;
constexpr double kT = 8.0;  // t_end [s]

// Closed-form sum over the joints of sqrt(ISE_j / t_end) for the paper's move with Ta = ta and
// joint 1's omega0 = omega0_1 (zeta and joint 2 at the paper's values). 16-point Gauss-Legendre on
// panels of at most 20 ms between the breakpoints, where the integrand is smooth (its time
// constants are >= 50 ms), summed with Kahan compensation: the rounding of a plain sum (about
// 1e-14 relative) would move the minimizer by about 1e-7.
double closed_form_rms(double omega0_1, double ta) {
  static const double x[8] = {0.0950125098376374, 0.2816035507792589, 0.4580167776572274, 0.6178762444026438,
                              0.7554044083550030, 0.8656312023878318, 0.9445750230732326, 0.9894009349916499};
  static const double w[8] = {0.1894506104550685, 0.1826034150449236, 0.1691565193950025, 0.1495959888165767,
                              0.1246289712555339, 0.0951585116824928, 0.0622535239386479, 0.0271524594117541};
  const sim::Scenario sc = apply(sim::Scenario{}, {{"omega0_1", 1, 100, 1}, {"ta", 0.1, 3, 1}}, {omega0_1, ta});
  const double breaks[5] = {0.0, ta, 6.0 - ta, 6.0, kT};
  double rms = 0.0;
  for (int j = 0; j < 2; ++j) {
    const double kp = sc.controller.gains.kp[j], kd = sc.controller.gains.kd[j];
    double ise = 0.0, compensation = 0.0;
    for (int b = 0; b < 4; ++b) {
      const int panels = std::max(1, static_cast<int>(std::ceil((breaks[b + 1] - breaks[b]) / 2e-2)));
      const double h = (breaks[b + 1] - breaks[b]) / panels;
      for (int i = 0; i < panels; ++i) {
        const double c = breaks[b] + (i + 0.5) * h;
        for (int q = 0; q < 8; ++q)
          for (double sgn : {-1.0, 1.0}) {
            const double e = sim::linear_error(sc.reference.joint(j), kp, kd, c + sgn * 0.5 * h * x[q]);
            const double term = 0.5 * h * w[q] * e * e - compensation, sum = ise + term;
            compensation = (sum - ise) - term;
            ise = sum;
          }
      }
    }
    rms += std::sqrt(ise / kT);
  }
  return rms;
}

// argmin over ta in [lo, hi] of closed_form_rms(omega0_1, ta) by golden section.
double oracle_ta(double omega0_1, double lo, double hi) {
  const double r = 0.5 * (std::sqrt(5.0) - 1.0);
  double a = lo, b = hi, c = b - r * (b - a), d = a + r * (b - a);
  double fc = closed_form_rms(omega0_1, c), fd = closed_form_rms(omega0_1, d);
  while (b - a > 1e-10) {
    if (fc < fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - r * (b - a);
      fc = closed_form_rms(omega0_1, c);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + r * (b - a);
      fd = closed_form_rms(omega0_1, d);
    }
  }
  return 0.5 * (a + b);
}

sim::SimOptions tight() {
  sim::SimOptions o;
  o.t_end = kT;
  o.integrator = sim::Integrator::rkf78;
  o.rtol = 1e-13;
  o.atol = 1e-16;
  return o;
}

TuningOptions oracle_problem(Algorithm a) {
  TuningOptions o;
  o.variables = {{"omega0_1", 5.0, kOmega0Upper, 9.3731}, {"ta", 0.8, 3.0, 2.6}};
  o.objective = Objective::rms_error;
  o.algorithm = a;
  o.max_evaluations = 400;
  o.global_evaluations = 200;
  o.xtol_rel = 1e-10;
  o.seed = 3;
  return o;
}

class EveryAlgorithm : public ::testing::TestWithParam<Algorithm> {};

TEST_P(EveryAlgorithm, FindsTheClosedFormOptimumOfTheLinearizedLoop) {
  static const double ta_star = oracle_ta(kOmega0Upper, 0.8, 3.0);
  ASSERT_GT(ta_star, 1.0);  // interior, near Tf / 3
  ASSERT_LT(ta_star, 2.9);
  const TuningOptions o = oracle_problem(GetParam());
  const TuningResult r = tune(sim::Scenario{}, tight(), o);
  ASSERT_TRUE(r.feasible) << r.stopping_reason;
  std::printf("%-7s %-28s omega0_1 %.10g ta %.10g (oracle %.10g): rel. error %.2g, %d evaluations, %d simulations "
              "(%d with sensitivities), %.3g s, %s\n",
              std::string(to_string(o.algorithm)).c_str(), r.algorithm.c_str(), r.x[0], r.x[1], ta_star,
              std::abs(r.x[1] - ta_star) / ta_star, r.evaluations, r.simulations, r.gradient_evaluations, r.time_s,
              r.stopping_reason.c_str());
  EXPECT_NEAR(r.x[0], kOmega0Upper, kTolOptimum * kOmega0Upper);
  EXPECT_NEAR(r.x[1], ta_star, kTolOptimum * ta_star);
  // The reported objective is the independent re-check, and it matches the closed form.
  EXPECT_NEAR(r.objective, closed_form_rms(r.x[0], r.x[1]), 1e-9 * r.objective);
}

INSTANTIATE_TEST_SUITE_P(Tuning, EveryAlgorithm,
                         ::testing::Values(Algorithm::cobyla, Algorithm::bobyqa, Algorithm::slsqp, Algorithm::mma,
                                           Algorithm::mlsl, Algorithm::isres, Algorithm::direct),
                         [](const ::testing::TestParamInfo<Algorithm>& param_info) { return std::string(to_string(param_info.param)); });

// A torque limit that binds: joint 1's peak torque (gravity at the goal plus M |qdd_max| near Tf)
// falls as Ta grows, so below its value at the unconstrained optimum the limit pushes Ta up to
// where the peak equals it. The oracle is a bisection on the simulator's refined peak.
constexpr double kTauLimit = 4.8065e-3;  // N m; the unconstrained optimum has 4.80700e-3

double peak_torque(double ta) {
  const sim::Scenario sc = apply(sim::Scenario{}, {{"omega0_1", 1, 100, 1}, {"ta", 0.1, 3, 1}}, {kOmega0Upper, ta});
  return sim::simulate(sc, tight()).metrics.peak_abs_torque[0];
}

class ConstrainedAlgorithm : public ::testing::TestWithParam<Algorithm> {};

TEST_P(ConstrainedAlgorithm, EndsFeasibleOnTheBindingTorqueLimit) {
  static const double ta_star = [] {
    double lo = 1.9, hi = 3.0;  // peak(lo) > limit > peak(hi)
    EXPECT_GT(peak_torque(lo), kTauLimit);
    EXPECT_LT(peak_torque(hi), kTauLimit);
    while (hi - lo > 1e-11) {
      const double mid = 0.5 * (lo + hi);
      (peak_torque(mid) > kTauLimit ? lo : hi) = mid;
    }
    return hi;
  }();
  TuningOptions o = oracle_problem(GetParam());
  o.tau_max = Vec2(kTauLimit, kInf);
  o.constraint_samples = 200;  // every 40 ms (MMA loses its way with >= 400: docs/tuning.md)
  const TuningResult r = tune(sim::Scenario{}, tight(), o);
  std::printf("%-7s %-28s omega0_1 %.10g ta %.10g (oracle %.10g): rel. error %.2g, violation %.2g, %d evaluations, "
              "%d simulations (%d with sensitivities), %.3g s, %s\n",
              std::string(to_string(o.algorithm)).c_str(), r.algorithm.c_str(), r.x[0], r.x[1], ta_star,
              std::abs(r.x[1] - ta_star) / ta_star, r.max_violation, r.evaluations, r.simulations, r.gradient_evaluations,
              r.time_s, r.stopping_reason.c_str());
  EXPECT_TRUE(r.feasible) << "largest violation " << r.max_violation;
  EXPECT_LE(r.recheck.metrics.peak_abs_torque[0], kTauLimit);
  // Known limitation (docs/tuning.md): MMA steps into the corner (omega0_1, ta) = (12, 3), where its
  // moving asymptotes collapse on both upper bounds, and stops there with "xtol reached": feasible
  // but not optimal. Every other algorithm reaches the oracle.
  if (o.algorithm == Algorithm::mma) return;
  EXPECT_NEAR(r.x[0], kOmega0Upper, kTolOptimum * kOmega0Upper);
  EXPECT_NEAR(r.x[1], ta_star, kTolOptimum * ta_star);
}

INSTANTIATE_TEST_SUITE_P(Tuning, ConstrainedAlgorithm,
                         ::testing::Values(Algorithm::cobyla, Algorithm::slsqp, Algorithm::mma, Algorithm::mlsl,
                                           Algorithm::isres, Algorithm::direct),
                         [](const ::testing::TestParamInfo<Algorithm>& param_info) { return std::string(to_string(param_info.param)); });

// A velocity limit that binds: the cruise velocity D / (Tf - Ta) grows with Ta, so dq_max1 below its
// value at the unconstrained optimum caps Ta. Both the simulated (cobyla) and the smooth, sampled
// (slsqp; its 40 ms samples miss the cruise-end overshoot, which the restoration rounds correct)
// forms end feasible on the re-check with the limit active, at the same Ta. The start is feasible: from an infeasible one,
// SLSQP stalls on the dozens of nearly identical linearized constraints of the cruise plateau
// (docs/tuning.md, limitations).
TEST(TuningAlgorithms, VelocityLimitBindsAndTheResultIsFeasible) {
  const double v_star = 0.14;  // rad/s; the unconstrained optimum cruises at 0.149 rad/s
  double ta[2] = {0.0, 0.0};
  int i = 0;
  for (Algorithm a : {Algorithm::cobyla, Algorithm::slsqp}) {
    TuningOptions o = oracle_problem(a);
    o.dq_max = Vec2(v_star, kInf);
    o.variables[1].start = 1.2;
    const TuningResult r = tune(sim::Scenario{}, tight(), o);
    EXPECT_TRUE(r.feasible) << to_string(a) << ": largest violation " << r.max_violation;
    EXPECT_LE(r.recheck.metrics.peak_abs_velocity[0], v_star);
    EXPECT_GT(r.recheck.metrics.peak_abs_velocity[0], (1.0 - 1e-3) * v_star) << to_string(a);  // active
    EXPECT_LT(r.x[1], 1.8);  // the limit moved Ta below the unconstrained 1.895 s
    std::printf("%-7s ta %.10g peak |dq1| %.10g, %d evaluations, %d restorations\n", std::string(to_string(a)).c_str(),
                r.x[1], r.recheck.metrics.peak_abs_velocity[0], r.evaluations, r.restorations);
    ta[i++] = r.x[1];
  }
  EXPECT_NEAR(ta[0], ta[1], 1e-5 * ta[0]);  // measured: 5e-7 after the restoration rounds
}

// An effort weight moves the interior optimum: w * sum_j int tau_j^2 dt grows with the peak
// acceleration D / (Ta (Tf - Ta)) less than the RMS error does, so Ta* moves down from 1.895 s. No
// closed form here (tau holds gravity): the oracle is the agreement of two independent searches of
// the same smooth objective, derivative-free (COBYLA on values) and gradient-based (SLSQP on the
// forward sensitivities), to 1e-6.
TEST(TuningAlgorithms, EffortWeightMovesTheOptimumAndBothKindsOfSearchAgree) {
  double ta[2] = {0.0, 0.0};
  int i = 0;
  for (Algorithm a : {Algorithm::cobyla, Algorithm::slsqp}) {
    TuningOptions o = oracle_problem(a);
    o.effort_weight = 10.0;  // rad / (N^2 m^2 s)
    const TuningResult r = tune(sim::Scenario{}, tight(), o);
    ASSERT_TRUE(r.feasible) << r.stopping_reason;
    EXPECT_EQ(r.gradient_evaluations > 0, a == Algorithm::slsqp);
    EXPECT_GT(r.objective, closed_form_rms(r.x[0], r.x[1]));  // the effort term is included
    ta[i++] = r.x[1];
  }
  EXPECT_LT(ta[0], 1.88);
  EXPECT_NEAR(ta[0], ta[1], kTolOptimum * ta[0]);
}

std::string message_of(const TuningOptions& o, const sim::Scenario& sc) {
  try {
    o.validate("study.ini: tuning", sc);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// An overshoot limit that binds: after Tf the error decays from about qdd_max / Kp, and
// qdd_max = D / (Ta (Tf - Ta)) falls as Ta grows towards Tf / 2, so a limit below its value at the
// unconstrained optimum pushes Ta up. Oracle: bisection on the simulator's max |e1| after Tf.
// Derivative-free only (a maximum); a gradient algorithm is refused.
TEST(TuningAlgorithms, OvershootLimitAfterTfBindsAndCobylaFindsTheBisectionOptimum) {
  const auto overshoot = [](double ta) {
    const sim::Scenario sc = apply(sim::Scenario{}, {{"omega0_1", 1, 100, 1}, {"ta", 0.1, 3, 1}}, {kOmega0Upper, ta});
    return sim::simulate(sc, tight()).metrics.max_abs_error_phase[static_cast<int>(trajectory::Phase::hold)][0];
  };
  const double limit = 0.95 * overshoot(1.8948);
  double lo = 1.8948, hi = 3.0;
  ASSERT_GT(overshoot(lo), limit);
  ASSERT_LT(overshoot(hi), limit);
  while (hi - lo > 1e-11) {
    const double mid = 0.5 * (lo + hi);
    (overshoot(mid) > limit ? lo : hi) = mid;
  }
  TuningOptions o = oracle_problem(Algorithm::cobyla);
  o.overshoot_max = Vec2(limit, kInf);
  const TuningResult r = tune(sim::Scenario{}, tight(), o);
  EXPECT_TRUE(r.feasible) << "largest violation " << r.max_violation;
  EXPECT_NEAR(r.x[0], kOmega0Upper, kTolOptimum * kOmega0Upper);
  EXPECT_NEAR(r.x[1], hi, kTolOptimum * hi);
  o.algorithm = Algorithm::slsqp;
  EXPECT_NE(message_of(o, sim::Scenario{}).find("tuning.overshoot_max1/2"), std::string::npos);
}

TEST(TuningAlgorithms, SeededStochasticRunsRepeatAndTheSeedMatters) {
  TuningOptions o = oracle_problem(Algorithm::isres);
  o.local = Algorithm::cobyla;
  o.global_evaluations = 60;
  o.max_evaluations = 40;
  sim::SimOptions so;  // default tolerances: this checks repeatability, not accuracy
  const TuningResult a = tune(sim::Scenario{}, so, o), b = tune(sim::Scenario{}, so, o);
  ASSERT_EQ(a.history.size(), b.history.size());
  for (std::size_t k = 0; k < a.history.size(); ++k) EXPECT_EQ(a.history[k].x, b.history[k].x) << k;
  EXPECT_EQ(a.x, b.x);
  o.seed = 4;
  const TuningResult c = tune(sim::Scenario{}, so, o);
  bool differs = c.history.size() != a.history.size();
  for (std::size_t k = 0; !differs && k < a.history.size(); ++k) differs = a.history[k].x != c.history[k].x;
  EXPECT_TRUE(differs) << "ISRES with seeds 3 and 4 sampled the same points";
}

TEST(TuningAlgorithms, BobyqaWithTorqueLimitsIsRejectedNamingTheKey) {
  TuningOptions o = oracle_problem(Algorithm::bobyqa);
  EXPECT_EQ(message_of(o, sim::Scenario{}), "");
  o.tau_max = Vec2(0.01, kInf);
  EXPECT_NE(message_of(o, sim::Scenario{}).find("study.ini: tuning.algorithm = bobyqa"), std::string::npos)
      << message_of(o, sim::Scenario{});
  o.algorithm = Algorithm::direct;
  o.local = Algorithm::bobyqa;
  EXPECT_NE(message_of(o, sim::Scenario{}).find("tuning.local_algorithm = bobyqa"), std::string::npos);
}

TEST(TuningAlgorithms, GradientAlgorithmsRefuseNonSmoothStudiesAndObjectives) {
  sim::Scenario digital;
  digital.controller.digital.sample_period = 1e-3;
  for (Algorithm a : {Algorithm::slsqp, Algorithm::mma}) {
    TuningOptions o = oracle_problem(a);
    const std::string m = message_of(o, digital);
    EXPECT_NE(m.find(std::string("tuning.algorithm = ").append(to_string(a))), std::string::npos) << m;
    EXPECT_NE(m.find("controller.sample_period"), std::string::npos) << m;
    o.objective = Objective::max_error;
    EXPECT_NE(message_of(o, sim::Scenario{}).find("smooth objective"), std::string::npos);
  }
  // A global search on a digital study falls back to a derivative-free refinement, which is fine.
  TuningOptions g = oracle_problem(Algorithm::isres);
  EXPECT_EQ(message_of(g, digital), "");
  EXPECT_EQ(g.local_algorithm(digital), Algorithm::cobyla);
  EXPECT_EQ(g.local_algorithm(sim::Scenario{}), Algorithm::slsqp);
}

TEST(TuningAlgorithms, GradientsForMoreVariablesThanDualDirectionsAreAnInputError) {
  // kDualDirections (sim/dual.hpp) variables are differentiated at once; six (a new law's
  // parameter would make six tunable quantities; here one listed twice) is refused naming the limit.
  TuningOptions o = oracle_problem(Algorithm::slsqp);
  o.variables = {{"omega0_1", 5.0, 20.0, 9.0}, {"omega0_2", 5.0, 20.0, 9.0}, {"zeta1", 0.5, 2.0, 1.0},
                 {"zeta2", 0.5, 2.0, 1.0},     {"ta", 0.8, 3.0, 2.0},         {"omega0_1", 5.0, 20.0, 9.0}};
  EXPECT_EQ(message_of(o, sim::Scenario{}),
            "study.ini: tuning.algorithm = slsqp: differentiates at most 5 variables at once (one dual direction "
            "each), not 6: tune fewer, or use a derivative-free algorithm (cobyla)");
  o.variables.pop_back();
  EXPECT_EQ(message_of(o, sim::Scenario{}), "");
  o.variables.push_back({"omega0_1", 5.0, 20.0, 9.0});
  o.algorithm = Algorithm::cobyla;  // no gradients: no such limit
  EXPECT_EQ(message_of(o, sim::Scenario{}), "");
}

TEST(TuningAlgorithms, AnEvaluationThatThrowsStopsTheSearchWithItsMessage) {
  // The one NLopt driver's policy (core/nlopt_driver.hpp): the exception is caught inside the
  // callback, the run stops and its stopping reason carries the message; minimize() returns.
  for (Algorithm a : {Algorithm::cobyla, Algorithm::bobyqa, Algorithm::slsqp, Algorithm::mma, Algorithm::mlsl,
                      Algorithm::isres, Algorithm::direct}) {
    int calls = 0;
    Problem p;
    p.n = 2;
    p.start = {0.5, 0.5};
    p.objective = [&calls](const double* u, double* grad) {  // (u0 - 0.3)^2 + (u1 - 0.7)^2
      if (++calls == 2) throw std::runtime_error("simulation exploded");
      if (grad != nullptr) {
        grad[0] = 2.0 * (u[0] - 0.3);
        grad[1] = 2.0 * (u[1] - 0.7);
      }
      return (u[0] - 0.3) * (u[0] - 0.3) + (u[1] - 0.7) * (u[1] - 0.7);
    };
    OptimizerOptions o;
    o.algorithm = a;
    o.local = is_gradient_based(a) ? Algorithm::slsqp : Algorithm::cobyla;
    const OptimizerOutcome out = minimize(p, o);
    const std::string& first = is_global(a) ? out.global_stopping_reason : out.stopping_reason;
    EXPECT_EQ(first, "forced stop (an evaluation failed: simulation exploded)") << to_string(a);
    if (!is_global(a)) {
      EXPECT_EQ(calls, 2) << to_string(a);  // nothing evaluated after the failure
    }
  }
}

}  // namespace
}  // namespace flgrip::tune
