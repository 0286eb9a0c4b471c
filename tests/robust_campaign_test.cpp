// Monte-Carlo campaigns: zero spread reproduces the nominal run exactly, results do not depend on
// the thread count, any sample replays alone, failures are counted, and the settled error of each
// mismatched sample solves the static equilibrium Kp M^(q) e = G(q) - G^(q).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>

#include "flgrip/model/dynamics.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/robust/findings.hpp"
#include "flgrip/robust/statistics.hpp"
#include "flgrip/sim/simulate.hpp"
#include "test_support.hpp"

namespace flgrip::robust {
namespace {

constexpr double kTolEquilibrium = 1e-8;  // [rad]

std::vector<UncertainParameter> mass_and_length_uncertainty(double fraction) {
  const model::Parameters p;
  std::vector<UncertainParameter> u;
  for (const char* name : {"m1", "l1", "m2", "l2"}) {
    model::Parameters copy = p;
    const double nominal = plant_parameter(copy, name);
    Distribution d;
    d.kind = DistributionKind::uniform;
    d.a = nominal * (1.0 - fraction);
    d.b = nominal * (1.0 + fraction);
    u.push_back({name, d});
  }
  return u;
}

TEST(Campaign, ZeroSpreadReproducesTheNominalRunExactly) {
  const sim::Scenario nominal;
  std::vector<UncertainParameter> u;
  for (const char* name : {"m1", "l2"}) {
    model::Parameters p;
    Distribution d;  // fixed at the nominal value
    d.a = plant_parameter(p, name);
    u.push_back({name, d});
  }
  CampaignOptions o;
  o.samples = 8;
  const Campaign c = run_campaign(nominal, sim::SimOptions{}, u, o);
  const sim::SimSummary reference = sim::simulate(nominal, sim::SimOptions{});
  ASSERT_EQ(c.failures, 0u);
  for (const SampleResult& s : c.samples) {
    EXPECT_EQ(s.metrics.max_abs_error, reference.metrics.max_abs_error);
    EXPECT_EQ(s.metrics.rms_error, reference.metrics.rms_error);
    EXPECT_EQ(s.metrics.peak_abs_torque, reference.metrics.peak_abs_torque);
  }
}

TEST(Campaign, ResultsAreIdenticalForAnyThreadCountAndDesign) {
  for (const DesignKind design : {DesignKind::monte_carlo, DesignKind::latin_hypercube, DesignKind::sobol}) {
    SCOPED_TRACE(std::string(to_string(design)));
    CampaignOptions o;
    o.samples = 40;
    o.design = design;
    o.seed = 11;
    o.threads = 1;
    const Campaign one = run_campaign(sim::Scenario{}, sim::SimOptions{}, mass_and_length_uncertainty(0.1), o);
    o.threads = 2;
    const Campaign two = run_campaign(sim::Scenario{}, sim::SimOptions{}, mass_and_length_uncertainty(0.1), o);
    ASSERT_EQ(two.threads_used, 2);
    for (std::size_t i = 0; i < o.samples; ++i) {
      EXPECT_EQ(one.samples[i].parameters, two.samples[i].parameters);
      EXPECT_EQ(one.samples[i].metrics.max_abs_error, two.samples[i].metrics.max_abs_error);
      EXPECT_EQ(one.samples[i].metrics.final_error, two.samples[i].metrics.final_error);
    }
  }
}

TEST(Campaign, AnySampleReplaysAlone) {
  CampaignOptions o;
  o.samples = 30;
  o.seed = 5;
  const auto u = mass_and_length_uncertainty(0.2);
  const Campaign c = run_campaign(sim::Scenario{}, sim::SimOptions{}, u, o);
  const Design design(o.design, o.samples, static_cast<int>(u.size()), o.seed);
  for (std::size_t i : {0u, 7u, 29u}) {
    std::vector<double> drawn(u.size());
    const sim::Scenario sc = sample_scenario(sim::Scenario{}, u, design, i, &drawn);
    EXPECT_EQ(drawn, c.samples[i].parameters);
    const sim::SimSummary s = sim::simulate(sc, sim::SimOptions{});
    EXPECT_EQ(s.metrics.max_abs_error, c.samples[i].metrics.max_abs_error);
    EXPECT_EQ(sc.controller.model, sim::Scenario{}.controller.model);  // the controller keeps its model
  }
}

TEST(Campaign, FailedSamplesAreCountedWithTheirReasonNotThrown) {
  sim::SimOptions so;
  so.max_steps = 5;
  CampaignOptions o;
  o.samples = 6;
  const Campaign c = run_campaign(sim::Scenario{}, so, mass_and_length_uncertainty(0.1), o);
  EXPECT_EQ(c.failures, 6u);
  EXPECT_EQ(c.failure_reasons.at("max_steps"), 6u);
  EXPECT_EQ(c.first_failure_index.at("max_steps"), 0u);
  EXPECT_NE(c.first_failure_message.at("max_steps").find("max_steps"), std::string::npos);
}

// FL-PD holding q_goal: the settled error solves Kp M^(q) e = G(q) - G^(q), q = q_goal - e
// (Newton on this 2x2 system, independent of the simulator).
Vec2 static_equilibrium(const model::Parameters& plant, const model::Parameters& hat, const Vec2& kp, const Vec2& q_goal) {
  const model::Model P(plant), H(hat);
  Vec2 e = Vec2::Zero();
  const auto residual = [&](const Vec2& err) {
    const model::Trig t = model::Trig::of(Vec2(q_goal - err));
    return Vec2(H.mass_matrix(t) * kp.cwiseProduct(err) - (P.gravity_torque(t) - H.gravity_torque(t)));
  };
  for (int it = 0; it < 50; ++it) {
    const Vec2 r = residual(e);
    Mat2 J;
    const double h = 1e-9;
    for (int j = 0; j < 2; ++j) {
      Vec2 d = Vec2::Zero();
      d[j] = h;
      J.col(j) = (residual(Vec2(e + d)) - residual(Vec2(e - d))) / (2 * h);
    }
    e -= J.lu().solve(r);
  }
  return e;
}

TEST(Campaign, SettledErrorOfEverySampleSolvesTheStaticEquilibrium) {
  sim::Scenario nominal;
  sim::SimOptions so;
  so.t_end = nominal.reference.Tf() + 20.0;  // long after the move: settled
  so.rtol = 1e-10;
  so.atol = 1e-12;
  CampaignOptions o;
  o.samples = 12;
  o.seed = 3;
  const auto u = mass_and_length_uncertainty(0.1);
  const Campaign c = run_campaign(nominal, so, u, o);
  ASSERT_EQ(c.failures, 0u);
  const Design design(o.design, o.samples, static_cast<int>(u.size()), o.seed);
  const Vec2 q_goal(nominal.reference.joint(0).q_goal(), nominal.reference.joint(1).q_goal());
  for (std::size_t i = 0; i < o.samples; ++i) {
    const sim::Scenario sc = sample_scenario(nominal, u, design, i);
    const Vec2 e = static_equilibrium(sc.plant, sc.controller.model, sc.controller.gains.kp, q_goal);
    for (int j = 0; j < 2; ++j)
      EXPECT_NEAR(c.samples[i].metrics.final_error[j], std::abs(e[j]), kTolEquilibrium) << "sample " << i << " joint " << j;
  }
}

}  // namespace
}  // namespace flgrip::robust

namespace flgrip::robust {
namespace {

TEST(Campaign, DigitalControllerParametersAreUncertainAndEachSampleHasItsOwnNoise) {
  sim::Scenario nominal;
  nominal.controller.digital.sample_period = 1e-3;
  nominal.controller.digital.noise_std = deg_to_rad(0.01);
  std::vector<UncertainParameter> u(2);
  u[0].name = "sample_period";
  u[0].distribution.kind = DistributionKind::uniform;
  u[0].distribution.a = 0.5e-3;
  u[0].distribution.b = 2e-3;
  u[1].name = "noise_std_deg";
  u[1].distribution.a = 0.01;  // fixed: the same noise level, but a noise seed per sample
  CampaignOptions o;
  o.samples = 6;
  sim::SimOptions so;
  so.t_end = 2.0;
  const Campaign c = run_campaign(nominal, so, u, o);
  ASSERT_EQ(c.failures, 0u);
  const Design design(o.design, o.samples, 2, o.seed);
  for (std::size_t i = 0; i < o.samples; ++i) {
    const sim::Scenario sc = sample_scenario(nominal, u, design, i);
    EXPECT_EQ(sc.controller.digital.sample_period, c.samples[i].parameters[0]);
    EXPECT_DOUBLE_EQ(sc.controller.digital.noise_std, deg_to_rad(0.01));
    EXPECT_EQ(scenario_parameter(sc, "noise_std_deg"), c.samples[i].parameters[1]);
    if (i > 0) {  // a different noise realisation per sample
      EXPECT_NE(sc.controller.digital.noise_seed, sample_scenario(nominal, u, design, i - 1).controller.digital.noise_seed);
      EXPECT_NE(c.samples[i].metrics.rms_error, c.samples[i - 1].metrics.rms_error);
    }
    EXPECT_EQ(sim::simulate(sc, so).metrics.max_abs_error, c.samples[i].metrics.max_abs_error);  // replay
  }
  // The delay: a draw >= 0.5 is one sample.
  sim::Scenario sc = nominal;
  set_scenario_parameter(sc, "delay_samples", 0.49);
  EXPECT_EQ(sc.controller.digital.delay_samples, 0);
  set_scenario_parameter(sc, "delay_samples", 0.5);
  EXPECT_EQ(sc.controller.digital.delay_samples, 1);
  EXPECT_EQ(scenario_parameter(sc, "delay_samples"), 1.0);
}

}  // namespace
}  // namespace flgrip::robust

namespace flgrip::robust {
namespace {

// docs/robustness.md: at the study's t_end (2 s after the move) not every sample of
// studies/robustness.ini has settled to its static equilibrium; the settled ones match it to
// kTolEquilibrium. The same campaign as the study (paper move, m1 l1 m2 l2 uniform +-10 %, Latin
// hypercube, seed 2026, 10 000 samples, rkf78), each sample against its own equilibrium.
TEST(Campaign, AtTheStudysEndAboutOneSampleInTenHasNotSettledToItsEquilibrium) {
  const sim::Scenario nominal;
  sim::SimOptions so;
  so.integrator = sim::parse_integrator("rkf78", "sim");
  CampaignOptions o;
  o.samples = 10000;
  o.design = DesignKind::latin_hypercube;
  o.seed = 2026;
  const auto u = mass_and_length_uncertainty(0.1);
  const Campaign c = run_campaign(nominal, so, u, o);
  ASSERT_EQ(c.failures, 0u);
  const Design design(o.design, o.samples, static_cast<int>(u.size()), o.seed);
  const Vec2 q_goal(nominal.reference.joint(0).q_goal(), nominal.reference.joint(1).q_goal());
  std::size_t unsettled = 0, far = 0;  // off the equilibrium by more than kTolEquilibrium / 1 mrad
  double worst = 0.0;
  for (std::size_t i = 0; i < o.samples; ++i) {
    const sim::Scenario sc = sample_scenario(nominal, u, design, i);
    const Vec2 e = static_equilibrium(sc.plant, sc.controller.model, sc.controller.gains.kp, q_goal);
    double off = 0.0;
    for (int j = 0; j < 2; ++j) off = std::max(off, std::abs(c.samples[i].metrics.final_error[j] - std::abs(e[j])));
    unsettled += off > kTolEquilibrium;
    far += off > 1e-3;
    worst = std::max(worst, off);
  }
  std::printf("  %zu of %zu samples off their equilibrium by > 1e-8 rad at t_end = 8 s, %zu by > 1 mrad (worst %.3g rad)\n",
              unsettled, o.samples, far, worst);
  // What docs/robustness.md states: about one in ten (5-15 %), under 1 % more than 1 mrad off.
  EXPECT_GT(unsettled, o.samples / 20);
  EXPECT_LT(unsettled, o.samples * 15 / 100);
  EXPECT_GT(far, 0u);
  EXPECT_LT(far, o.samples / 100);
  // And its headline: 95 % of moves end within 1.18 rad of the goal (P95 of the worse joint's final
  // error, as the report computes it), while the exact model ends within 1e-9 rad, its largest
  // error during the move being 0.869 mrad.
  std::vector<double> worse;
  for (const SampleResult& s : c.samples) worse.push_back(s.metrics.final_error.maxCoeff());
  EXPECT_NEAR(summarize(worse).p95, 1.18, 0.005);
  sim::Simulator simulator(so);
  const sim::SimSummary exact = simulator.run(nominal);
  EXPECT_LT(exact.metrics.final_error.maxCoeff(), 1e-9);
  EXPECT_NEAR(exact.metrics.max_abs_error.maxCoeff(), 0.869e-3, 0.0005e-3);
}


// The checks of a campaign (robust/findings.hpp), on hand-made campaigns.
// `n` successful samples of which the first `over` end 2 mrad off on joint 1 (0 otherwise).
Campaign campaign_with_final_errors(std::size_t n, std::size_t over) {
  Campaign c;
  c.samples.resize(n);
  for (std::size_t i = 0; i < over; ++i) c.samples[i].metrics.final_error[0] = 2e-3;
  return c;
}

TEST(CampaignFindings, SpecIsFlaggedOnlyWhenTheWilsonLowerEndOfItsExceedanceIsAboveTheThreshold) {
  const sim::SimSummary nominal;
  const Vec2 final_limit(1e-3, kInf), no_torque = Vec2::Constant(kInf);
  const Campaign clear = campaign_with_final_errors(100, 20);  // 20 %: lower end about 13 %
  const Findings f = campaign_findings(clear, nominal, final_limit, no_torque);
  ASSERT_EQ(test::checks(f), std::vector<std::string>{"spec_exceeded"});
  EXPECT_NE(f[0].message.find("Joint 1 misses its final-error spec (final_error1 <= 0.001 rad) in 20 % of the 100 grippers"),
            std::string::npos)
      << f[0].message;
  // 8 %: above the threshold, but not demonstrably (the Wilson lower end is below it).
  const Campaign unsure = campaign_with_final_errors(100, 8);
  const std::vector<SpecExceedance> specs = spec_exceedances(unsure, final_limit, no_torque);
  ASSERT_EQ(specs.size(), 1U);  // the infinite limits are no specs
  EXPECT_EQ(specs[0].metric, "final_error1");
  EXPECT_GT(specs[0].exceedance.probability, kSpecExceedanceFlag);
  EXPECT_LT(specs[0].exceedance.ci95.low, kSpecExceedanceFlag);
  EXPECT_TRUE(campaign_findings(unsure, nominal, final_limit, no_torque).empty());
  // A torque spec on joint 2: its own metric, its own text.
  Campaign torque = campaign_with_final_errors(100, 0);
  for (SampleResult& sample : torque.samples) sample.metrics.peak_abs_torque[1] = 0.5;
  const Findings t = campaign_findings(torque, nominal, Vec2::Constant(kInf), Vec2(kInf, 0.4));
  ASSERT_EQ(test::checks(t), std::vector<std::string>{"spec_exceeded"});
  EXPECT_NE(t[0].message.find("Joint 2 misses its torque spec (peak_abs_torque2 <= 0.4 N m)"), std::string::npos) << t[0].message;
}

TEST(CampaignFindings, FailedNominalFailedSamplesAndRejectedDrawsAreFlaggedApart) {
  const Vec2 none = Vec2::Constant(kInf);
  Campaign c = campaign_with_final_errors(10, 0);
  sim::SimSummary nominal;
  EXPECT_TRUE(campaign_findings(c, nominal, none, none).empty());
  nominal.status = sim::Status::max_steps;
  nominal.message = "too many steps";
  EXPECT_EQ(test::checks(campaign_findings(c, nominal, none, none)), std::vector<std::string>{"nominal_failed"});
  nominal.status = sim::Status::success;
  // Rejected non-physical draws are failures too, but flagged as such, not as failed simulations.
  c.failure_reasons = {{"non_physical", 2}};
  c.first_failure_index = {{"non_physical", 3}};
  c.non_physical.rejected = 2;
  EXPECT_EQ(test::checks(campaign_findings(c, nominal, none, none)), std::vector<std::string>{"non_physical_draws"});
  c.failure_reasons["diverged"] = 1;
  c.first_failure_index["diverged"] = 5;
  const Findings f = campaign_findings(c, nominal, none, none);
  ASSERT_EQ(test::checks(f), (std::vector<std::string>{"failed_samples", "non_physical_draws"}));
  EXPECT_EQ(f[0].message.rfind("1 of 10 simulations failed (1 diverged (first: sample 5))", 0), 0U) << f[0].message;
}

}  // namespace
}  // namespace flgrip::robust
