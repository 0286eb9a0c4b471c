// Nominal tuning: on the paper case (plant == model) the tracking error falls monotonically with
// omega0 (the accelerating plateau is qdd_max / omega0^2), so the optimum is the upper bound; the
// returned point is re-checked by an independent simulation; infeasible limits are reported.
#include <gtest/gtest.h>

#include <cmath>

#include "flgrip/core/error.hpp"
#include "flgrip/sim/simulate.hpp"
#include "smoke.hpp"
#include "test_support.hpp"
#include "flgrip/tune/findings.hpp"
#include "flgrip/tune/tuning.hpp"

namespace flgrip::tune {
namespace {

constexpr double kTolOptimum = 1e-6;  // relative, on the optimal omega0

TEST(Tuning, MonotoneObjectiveReachesItsUpperBoundOptimum) {
  TuningOptions o;
  o.variables = {{"omega0_1", 5.0, 20.0, 9.3731}, {"omega0_2", 5.0, 20.0, 9.3731}};
  const TuningResult r = tune(sim::Scenario{}, sim::SimOptions{}, o);
  ASSERT_TRUE(r.feasible) << r.stopping_reason;
  EXPECT_NEAR(r.x[0], 20.0, kTolOptimum * 20.0);
  EXPECT_NEAR(r.x[1], 20.0, kTolOptimum * 20.0);
  EXPECT_EQ(r.active.size(), 2u);  // both variables at their upper bounds
  // The objective is the re-check's sum of RMS errors, and it beats the paper's gains.
  const sim::SimSummary at = sim::simulate(apply(sim::Scenario{}, o.variables, r.x), sim::SimOptions{});
  EXPECT_EQ(r.objective, at.metrics.rms_error.sum());
  EXPECT_LT(r.objective, sim::simulate(sim::Scenario{}, sim::SimOptions{}).metrics.rms_error.sum());
  EXPECT_EQ(r.evaluations, static_cast<int>(r.history.size()));
}

TEST(Tuning, ApplySetsGainsByEquation29AndRebuildsTheTrapezoid) {
  const std::vector<Variable> v = {{"omega0_1", 1, 30, 10}, {"zeta2", 0.1, 2, 1}, {"ta", 0.5, 3, 1}};
  const sim::Scenario sc = apply(sim::Scenario{}, v, {12.0, 0.7, 1.5});
  EXPECT_DOUBLE_EQ(sc.controller.gains.kp[0], 144.0);
  EXPECT_DOUBLE_EQ(sc.controller.gains.kd[1], 2.0 * 0.7 * 9.3731);  // omega0_2 kept at the paper's
  EXPECT_DOUBLE_EQ(sc.reference.Ta(), 1.5);
  EXPECT_DOUBLE_EQ(sc.reference.Tf(), 6.0);
}

TEST(Tuning, UnreachableTorqueLimitIsReportedNotThrown) {
  TuningOptions o;
  o.variables = {{"omega0_1", 5.0, 20.0, 9.0}};
  const double gravity_peak = sim::simulate(sim::Scenario{}, sim::SimOptions{}).metrics.peak_abs_torque[0];
  o.tau_max = Vec2(0.9 * gravity_peak, kInf);  // below the gravity torque at the start: nowhere feasible
  o.max_evaluations = 30;
  const TuningResult r = tune(sim::Scenario{}, sim::SimOptions{}, o);
  EXPECT_FALSE(r.feasible);
  EXPECT_GT(r.max_violation, 0.05);
  o.tau_max = Vec2(1.1 * gravity_peak, kInf);  // above it: feasible, and the limit is not active
  const TuningResult ok = tune(sim::Scenario{}, sim::SimOptions{}, o);
  EXPECT_TRUE(ok.feasible);
  EXPECT_EQ(ok.max_violation, 0.0);
}

TEST(Tuning, RepeatedRunsAreIdentical) {
  TuningOptions o;
  o.variables = {{"omega0_1", 5.0, 20.0, 7.0}, {"ta", 0.5, 3.0, 2.0}};
  const TuningResult a = tune(sim::Scenario{}, sim::SimOptions{}, o), b = tune(sim::Scenario{}, sim::SimOptions{}, o);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.evaluations, b.evaluations);
}

TEST(Tuning, InvalidOptionsNameTheField) {
  const auto message = [](TuningOptions o) {
    try {
      o.validate("tuning", sim::Scenario{});
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  TuningOptions o;
  EXPECT_NE(message(o).find("variables"), std::string::npos);
  o.variables = {{"kp9", 1, 2, 1.5}};
  EXPECT_NE(message(o).find("variable kp9"), std::string::npos);
  o.variables = {{"ta", 0.5, 4.0, 1.0}};  // Tf / 2 = 3 s
  EXPECT_NE(message(o).find("ta_upper = 4"), std::string::npos);
  o.variables = {{"zeta1", 0.5, 2.0, 3.0}};
  EXPECT_NE(message(o).find("zeta1_start = 3"), std::string::npos);
  o.variables = {{"zeta1", 0.5, 2.0, 1.0}};
  o.tau_max = Vec2(0.0, 1.0);
  EXPECT_NE(message(o).find("tau_max1 = 0"), std::string::npos);
}

}  // namespace
}  // namespace flgrip::tune

namespace flgrip::tune {
namespace {

RobustTuning mass_uncertainty(std::size_t samples) {
  RobustTuning rt;
  const model::Parameters p;
  for (const char* name : {"m1", "m2"}) {
    model::Parameters copy = p;
    robust::Distribution d;
    d.kind = robust::DistributionKind::uniform;
    d.a = 0.9 * robust::plant_parameter(copy, name);
    d.b = 1.1 * robust::plant_parameter(copy, name);
    rt.uncertain.push_back({name, d, ""});
  }
  rt.samples = samples;
  rt.seed = 17;
  rt.verification_samples = 400;
  return rt;
}

TEST(RobustTuning, ObjectiveIsTheEnsembleQuantileAndBeatsThePaperGainsOnAFreshEnsemble) {
  TuningOptions o;
  o.variables = {{"omega0_1", 5.0, 20.0, 9.3731}, {"omega0_2", 5.0, 20.0, 9.3731}};
  o.max_evaluations = 60;
  sim::SimOptions so;
  so.integrator = sim::Integrator::rkf78;
  const RobustTuning rt = mass_uncertainty(48);
  const TuningResult r = tune_robust(sim::Scenario{}, so, o, rt);
  ASSERT_TRUE(r.feasible) << r.stopping_reason;
  // Identity: the reported objective is the P95 of the per-sample objective over the same ensemble.
  robust::CampaignOptions co;
  co.samples = rt.samples;
  co.seed = rt.seed;
  co.design = robust::DesignKind::latin_hypercube;
  const robust::Campaign c = robust::run_campaign(apply(sim::Scenario{}, o.variables, r.x), so, rt.uncertain, co);
  std::vector<double> v;
  for (const auto& s : c.samples) v.push_back(s.metrics.rms_error.sum());
  EXPECT_EQ(r.objective, robust::summarize(v).p95);
  // On a fresh ensemble the robust gains beat the paper's, with a margin beyond the P95 intervals.
  const RobustVerification tuned = verify_robust(sim::Scenario{}, so, o, rt, r.x);
  const RobustVerification paper = verify_robust(sim::Scenario{}, so, o, rt, {9.3731, 9.3731});
  EXPECT_EQ(tuned.failures, 0u);
  EXPECT_LT(tuned.objective_quantile_ci95.high, paper.objective_quantile_ci95.low);
}


// Back-off: each round that misses the chance constraint on the calibration ensemble tightens the
// failing joint's design limit; the rounds stop at the first one that meets it (or at the limit).
TEST(RobustTuning, BackoffTightensTheDesignLimitUntilTheCalibrationMeetsTheChanceConstraint) {
  sim::Scenario sc;
  control::DigitalOptions& d = sc.controller.digital;  // encoder chatter makes the torque depend on the gains
  d.sample_period = 1e-3;
  d.delay_samples = 1;
  d.encoder_resolution = 2.0 * kPi / 4096.0;
  TuningOptions o;
  o.variables = {{"omega0_1", 5.0, 40.0, 9.3731}, {"omega0_2", 5.0, 40.0, 9.3731}};
  // Heavy (tests/CMakeLists.txt): at smoke size fewer evaluations and calibration samples; every
  // assertion below holds for any outcome of the rounds.
  o.max_evaluations = test::full_or_smoke("evaluations", 25, 10);
  o.tau_max = Vec2(0.0062, kInf);
  sim::SimOptions so;
  so.integrator = sim::Integrator::rkf78;
  RobustTuning rt = mass_uncertainty(8);  // the max of 8 draws: a noisy (1 - alpha) quantile
  rt.verification_samples = test::full_or_smoke("verification samples", 200, 80);
  rt.backoff_rounds = 3;
  const TuningResult r = tune_robust(sc, so, o, rt);
  ASSERT_FALSE(r.backoff.empty());
  EXPECT_EQ(r.backoff.front().design_limit[0], o.tau_max[0]);
  EXPECT_LE(static_cast<int>(r.backoff.size()), rt.backoff_rounds);
  for (std::size_t i = 0; i < r.backoff.size(); ++i) {
    const BackoffRound& b = r.backoff[i];
    EXPECT_EQ(b.met, b.calibration.torque_exceedance[0].ci95.high <= 0.8 * rt.alpha) << "round " << i;
    EXPECT_EQ(b.calibration.samples, rt.verification_samples);
    if (i + 1 < r.backoff.size()) {
      EXPECT_FALSE(b.met) << "a met round is the last";
      EXPECT_LT(r.backoff[i + 1].design_limit[0], b.design_limit[0]) << "round " << i;
    }
  }
  EXPECT_TRUE(r.backoff.back().met || static_cast<int>(r.backoff.size()) == rt.backoff_rounds);
  EXPECT_EQ(r.x, r.backoff.back().x);  // the result is the last checked optimum
  rt.backoff_rounds = 0;
  EXPECT_TRUE(tune_robust(sc, so, o, rt).backoff.empty());
}


// The landscape is the objective of independent simulations at its grid points, and marks exactly
// the points that break a torque limit as infeasible.
TEST(Landscape, GridValuesAreIndependentSimulationsOfTheObjective) {
  TuningOptions o;
  o.variables = {{"omega0_1", 4.0, 16.0, 9.3731}, {"ta", 1.0, 3.0, 2.0}};
  sim::SimOptions so;
  so.integrator = sim::Integrator::rkf78;
  const sim::Scenario base;
  // A limit between the smallest and largest peak torque of the grid, so both kinds occur.
  o.tau_max = Vec2(sim::simulate(apply(base, o.variables, {10.0, 2.0}), so).metrics.peak_abs_torque[0], kInf);
  const Landscape l = objective_landscape(base, so, o, 5, 2);
  ASSERT_EQ(l.x.size(), 5u);
  ASSERT_EQ(l.y.size(), 5u);
  EXPECT_EQ(l.x.front(), 4.0);
  EXPECT_EQ(l.x.back(), 16.0);
  EXPECT_EQ(l.y.back(), 3.0);
  int feasible = 0;
  for (std::size_t i = 0; i < 5; ++i)
    for (std::size_t k = 0; k < 5; ++k) {
      const sim::SimSummary s = sim::simulate(apply(base, o.variables, {l.x[i], l.y[k]}), so);
      EXPECT_EQ(l.objective[i * 5 + k], s.metrics.rms_error.sum());
      EXPECT_EQ(l.feasible[i * 5 + k] != 0, s.metrics.peak_abs_torque[0] <= o.tau_max[0]);
      feasible += l.feasible[i * 5 + k];
    }
  EXPECT_GT(feasible, 0);
  EXPECT_LT(feasible, 25);
  o.variables.pop_back();
  EXPECT_THROW(objective_landscape(base, so, o, 5), InputError);
}

}  // namespace
}  // namespace flgrip::tune

namespace flgrip::tune {

// The torque chance constraint has one rule in tune (docs/tuning.md): tune's back-off accepts a round
// by it at 0.8 alpha on the calibration ensemble, tune's flag and `flgrip study`'s choice of gains
// decide by it at alpha on the fresh ensemble.
TEST(TuneChanceConstraint, OneRuleForTheBackoffTheFlagAndTheStudysChoice) {
  RobustVerification v;
  v.samples = 1000;
  v.torque_exceedance[0].ci95 = {0.01, 0.045};  // between 0.8 alpha and alpha
  v.torque_exceedance[1].ci95 = {0.0, 0.004};
  const double alpha = 0.05;
  const Vec2 both(0.008, 0.003);
  EXPECT_TRUE(chance_constraint_demonstrated(v, both, alpha));
  EXPECT_FALSE(chance_constraint_holds(v, both, 0, kCalibrationMargin * alpha));  // a back-off round goes on
  EXPECT_TRUE(chance_constraint_holds(v, both, 1, kCalibrationMargin * alpha));
  v.torque_exceedance[0].ci95.high = alpha;  // the upper end at alpha is still demonstrated
  EXPECT_TRUE(chance_constraint_demonstrated(v, both, alpha));
  v.torque_exceedance[0].ci95.high = 0.051;
  EXPECT_FALSE(chance_constraint_demonstrated(v, both, alpha));
  // A joint without a torque limit has no constraint, whatever its exceedance.
  EXPECT_TRUE(chance_constraint_demonstrated(v, Vec2(kInf, 0.003), alpha));
  // An interval that could not be computed (NaN) demonstrates nothing.
  v.torque_exceedance[0].ci95.high = std::nan("");
  EXPECT_FALSE(chance_constraint_demonstrated(v, both, alpha));
  EXPECT_TRUE(chance_constraint_demonstrated(v, Vec2(kInf, 0.003), alpha));
}

TEST(TuneObjective, IsTheSumOverTheJointsOfTheChosenMetric) {
  sim::Metrics m;
  m.rms_error = Vec2(1.0, 2.0);
  m.max_abs_error = Vec2(3.0, 5.0);
  m.final_error = Vec2(7.0, 11.0);
  m.ise = Vec2(13.0, 17.0);
  EXPECT_EQ(objective_value(Objective::rms_error, m), 3.0);
  EXPECT_EQ(objective_value(Objective::max_error, m), 8.0);
  EXPECT_EQ(objective_value(Objective::final_error, m), 18.0);
  EXPECT_EQ(objective_value(Objective::ise, m), 30.0);
}


// The checks of a tuning (tune/findings.hpp), on hand-made results.
TEST(TuningFindings, ValuesWithinTheBoundRuleOfTheirBoundsAreFlaggedInteriorOnesAreNot) {
  TuningOptions options;
  options.variables = {{"omega0_1", 10.0, 110.0, 50.0}, {"ta", 0.1, 0.2, 0.15}};
  TuningResult r;
  r.feasible = true;
  r.x = {50.0, 0.15};
  EXPECT_TRUE(tuning_findings(options, r, nullptr, nullptr).empty());
  // The rule: within 1e-6 of the span (100 for omega0_1) of a bound.
  r.x = {110.0 - 0.5e-4, 0.15};
  EXPECT_TRUE(at_upper_bound(options.variables[0], r.x[0]));
  Findings f = tuning_findings(options, r, nullptr, nullptr);
  ASSERT_EQ(test::checks(f), std::vector<std::string>{"gains_at_bounds"});
  EXPECT_NE(f[0].message.find("(omega0_1 at its upper bound 110)"), std::string::npos) << f[0].message;
  r.x = {110.0 - 2e-4, 0.15};
  EXPECT_FALSE(at_upper_bound(options.variables[0], r.x[0]));
  EXPECT_TRUE(tuning_findings(options, r, nullptr, nullptr).empty());
  r.x = {50.0, 0.1};
  EXPECT_TRUE(at_lower_bound(options.variables[1], r.x[1]));
  f = tuning_findings(options, r, nullptr, nullptr);
  ASSERT_EQ(test::checks(f), std::vector<std::string>{"gains_at_bounds"});
  EXPECT_NE(f[0].message.find("(ta at its lower bound 0.1)"), std::string::npos) << f[0].message;
}

TEST(TuningFindings, InfeasibleResultAndAFreshEnsembleThatMissesTheChanceConstraintAreFlagged) {
  TuningOptions options;
  options.variables = {{"omega0_1", 10.0, 110.0, 50.0}};
  options.tau_max = Vec2(0.008, kInf);
  TuningResult r;
  r.x = {50.0};
  r.feasible = false;
  r.max_violation = 0.125;
  Findings f = tuning_findings(options, r, nullptr, nullptr);
  ASSERT_EQ(test::checks(f), std::vector<std::string>{"infeasible"});
  EXPECT_NE(f[0].message.find("exceeds them by up to 12.5 %"), std::string::npos) << f[0].message;
  r.feasible = true;
  RobustTuning robust;
  robust.alpha = 0.05;
  RobustVerification v;
  v.samples = 1000;
  v.torque_exceedance[0].probability = 0.03;
  v.torque_exceedance[0].ci95 = {0.02, 0.045};  // demonstrated at alpha
  v.torque_exceedance[1].ci95 = {0.5, 0.9};     // joint 2 has no torque limit
  EXPECT_TRUE(tuning_findings(options, r, &robust, &v).empty());
  EXPECT_TRUE(tuning_findings(options, r, &robust, nullptr).empty());  // nothing verified, nothing judged
  v.torque_exceedance[0].ci95.high = 0.06;
  f = tuning_findings(options, r, &robust, &v);
  ASSERT_EQ(test::checks(f), std::vector<std::string>{"chance_constraint_not_demonstrated"});
  EXPECT_NE(f[0].message.find("P(peak tau1 > 8 mN m) = 3 %, Wilson 95 % upper end 6 %"), std::string::npos) << f[0].message;
  v.torque_exceedance[0].ci95.high = 0.045;
  v.failures = 3;
  EXPECT_EQ(test::checks(tuning_findings(options, r, &robust, &v)), std::vector<std::string>{"verification_failures"});
}

}  // namespace flgrip::tune
