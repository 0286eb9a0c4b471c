// One-at-a-time sweeps and corners: the values follow the distributions' quantiles, corner c sets
// parameter i high exactly when bit i of c is set, and the two computations agree where they meet.
#include <gtest/gtest.h>

#include "flgrip/robust/sweeps.hpp"
#include "flgrip/sim/simulate.hpp"

namespace flgrip::robust {
namespace {

std::vector<UncertainParameter> box(double fraction) {
  std::vector<UncertainParameter> u;
  const model::Parameters p;
  for (const char* name : {"m2", "l1"}) {
    model::Parameters copy = p;
    Distribution d;
    d.kind = DistributionKind::uniform;
    d.a = plant_parameter(copy, name) * (1 - fraction);
    d.b = plant_parameter(copy, name) * (1 + fraction);
    u.push_back({name, d, ""});
  }
  return u;
}

TEST(Sweeps, OneAtATimeMovesOneParameterAlongItsQuantiles) {
  const auto u = box(0.1);
  const auto points = one_at_a_time(sim::Scenario{}, sim::SimOptions{}, u, 5, 2);
  ASSERT_EQ(points.size(), 10u);
  const model::Parameters nominal;
  for (const SweepPoint& p : points) {
    ASSERT_TRUE(p.status == sim::Status::success);
    const std::size_t other = 1 - p.parameter;
    model::Parameters copy = nominal;
    EXPECT_EQ(p.values[other], plant_parameter(copy, u[other].name));  // the other stays nominal
    EXPECT_EQ(p.values[p.parameter], u[p.parameter].distribution.quantile(p.u));
  }
  EXPECT_DOUBLE_EQ(points.front().u, 0.005);
  EXPECT_DOUBLE_EQ(points[4].u, 0.995);
  for (int k = 1; k < 5; ++k) EXPECT_GT(points[k].values[0], points[k - 1].values[0]);
}

TEST(Sweeps, CornersSetEachParameterByItsBitAndMatchTheSweepEnds) {
  const auto u = box(0.1);
  const auto c = corners(sim::Scenario{}, sim::SimOptions{}, u, 2);
  ASSERT_EQ(c.size(), 4u);
  for (std::size_t k = 0; k < 4; ++k)
    for (std::size_t d = 0; d < 2; ++d)
      EXPECT_EQ(c[k].values[d], u[d].distribution.quantile((k >> d) & 1U ? 0.995 : 0.005));
  // One parameter only: its corners are the end points of its sweep, simulated independently.
  const std::vector<UncertainParameter> one = {u[0]};
  const auto ends = corners(sim::Scenario{}, sim::SimOptions{}, one, 1);
  const auto sweep = one_at_a_time(sim::Scenario{}, sim::SimOptions{}, one, 3, 1);
  EXPECT_EQ(ends[0].metrics.final_error, sweep.front().metrics.final_error);
  EXPECT_EQ(ends[1].metrics.final_error, sweep.back().metrics.final_error);
}

}  // namespace
}  // namespace flgrip::robust
