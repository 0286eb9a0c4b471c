// Sobol sensitivity of campaign metrics: a parameter that cannot change a metric gets a total
// index of zero, the only influential one explains nearly all of its variance, and first-order
// indices do not exceed total ones.
#include <gtest/gtest.h>

#include "flgrip/robust/sensitivity.hpp"

namespace flgrip::robust {
namespace {

TEST(Sensitivity, ParameterThatCannotChangeTheSettledErrorHasZeroTotalIndex) {
  // Long after the move the gripper rests: viscous friction (zero at rest) cannot change the
  // settled error, which is set by the gravity mismatch and hence by m1.
  sim::Scenario nominal;
  sim::SimOptions so;
  so.t_end = nominal.reference.Tf() + 20.0;
  std::vector<UncertainParameter> u(2);
  u[0].name = "m1";
  u[0].distribution.kind = DistributionKind::uniform;
  u[0].distribution.a = 0.9 * nominal.plant.m1;
  u[0].distribution.b = 1.1 * nominal.plant.m1;
  u[1].name = "viscous1";
  u[1].distribution.kind = DistributionKind::uniform;
  u[1].distribution.a = 0.0;
  u[1].distribution.b = 1e-5;
  SensitivityOptions o;
  o.base_samples = 256;
  o.seed = 4;
  const SensitivityResult r = sobol_sensitivity(nominal, so, u, o);
  EXPECT_EQ(r.simulations, 256u * 4u);
  EXPECT_EQ(r.failed_rows, 0u);
  const SobolIndices* final1 = nullptr;
  for (const auto& [name, s] : r.metrics)
    if (name == "final_error1") final1 = &s;
  ASSERT_NE(final1, nullptr);
  EXPECT_LT(std::abs(final1->total[1]), 1e-6);  // viscous1: exactly no effect on the settled error
  EXPECT_GT(final1->first[0], 0.99);             // m1 explains it all
  EXPECT_NEAR(final1->total[0], 1.0, 0.01);
  for (const auto& [name, s] : r.metrics)
    for (std::size_t i = 0; i < s.first.size(); ++i)
      if (std::isfinite(s.first[i]) && std::isfinite(s.total_ci95[i].high)) {
        EXPECT_LE(s.first[i], s.total_ci95[i].high + 0.05) << name << " " << i;
      }
}

}  // namespace
}  // namespace flgrip::robust
