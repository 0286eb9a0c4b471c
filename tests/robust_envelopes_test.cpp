// Time envelopes: with zero spread every percentile is the nominal error curve, bit for bit; with
// spread the bands are ordered and contain the nominal curve's sample-independent start.
#include <gtest/gtest.h>

#include "flgrip/robust/envelopes.hpp"
#include "flgrip/sim/simulate.hpp"

namespace flgrip::robust {
namespace {

TEST(Envelopes, ZeroSpreadGivesTheNominalErrorCurve) {
  std::vector<UncertainParameter> u(1);
  u[0].name = "m1";
  u[0].distribution.a = sim::Scenario{}.plant.m1;  // fixed at nominal
  CampaignOptions o;
  o.samples = 20;
  const Envelopes env = time_envelopes(sim::Scenario{}, sim::SimOptions{}, u, o, 10, 81);
  sim::SimOptions logged;
  logged.output_dt = logged.t_end / 80;
  sim::TrajectoryLog log;
  ASSERT_TRUE(sim::simulate(sim::Scenario{}, logged, &log).ok());
  ASSERT_EQ(env.t.size(), 81u);
  EXPECT_EQ(env.samples_used, 10u);
  for (std::size_t k = 0; k < env.t.size(); ++k) {
    EXPECT_EQ(env.p05[k], log.rows[k].e);
    EXPECT_EQ(env.p95[k], log.rows[k].e);
  }
}

TEST(Envelopes, BandsAreOrdered) {
  std::vector<UncertainParameter> u(1);
  u[0].name = "l1";
  u[0].distribution.kind = DistributionKind::uniform;
  u[0].distribution.a = 0.9 * sim::Scenario{}.plant.l1;
  u[0].distribution.b = 1.1 * sim::Scenario{}.plant.l1;
  CampaignOptions o;
  o.samples = 200;
  const Envelopes env = time_envelopes(sim::Scenario{}, sim::SimOptions{}, u, o, 100, 41);
  for (std::size_t k = 0; k < env.t.size(); ++k)
    for (int j = 0; j < 2; ++j) {
      EXPECT_LE(env.p05[k][j], env.p50[k][j]);
      EXPECT_LE(env.p50[k][j], env.p95[k][j]);
    }
  EXPECT_EQ(env.p05[0], Vec2::Zero());  // every sample starts on the reference
  EXPECT_LT(env.p05.back()[1], env.p95.back()[1]);  // and the spread is real at the end
}

}  // namespace
}  // namespace flgrip::robust
