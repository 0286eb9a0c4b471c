// Non-physical draws ([uncertainty] non_physical): reject counts them at the analytic rate and
// never simulates them, resample leaves no non-physical value, follows the conditioned
// distribution and does not depend on the thread count, truncate clips to the physical bound; the
// same for parameters drawn jointly from a covariance.
#include <gtest/gtest.h>

#include <boost/math/distributions/normal.hpp>
#include <cmath>

#include "flgrip/core/error.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/sim/simulate.hpp"

namespace flgrip::robust {
namespace {

// A binomial count's tolerance: 5 standard deviations (a false alarm once in ~1.7 million runs).
constexpr double kSigmas = 5.0;

double phi(double z) { return boost::math::cdf(boost::math::normal_distribution<double>(0.0, 1.0), z); }
double density(double z) { return boost::math::pdf(boost::math::normal_distribution<double>(0.0, 1.0), z); }

UncertainParameter normal_parameter(const char* name, double mean, double std, NonPhysical policy) {
  Distribution d;
  d.kind = DistributionKind::normal;
  d.a = mean;
  d.b = std;
  return {name, d, "", policy};
}

struct Tally {
  std::size_t rejected = 0, resampled = 0, truncated = 0, non_physical_values = 0;
  double sum = 0.0;  // of the first parameter over the samples that are not rejected
  std::size_t kept = 0;
};

// Draws n samples of the design (no simulation) and tallies what the guard did.
Tally draw(const std::vector<UncertainParameter>& u, std::size_t n, const CorrelatedParameters* joint = nullptr,
           std::vector<std::vector<double>>* values = nullptr) {
  const Design design(DesignKind::monte_carlo, n, design_dimensions(u, joint), 7);
  Tally t;
  std::vector<double> drawn(static_cast<std::size_t>(design_dimensions(u, joint)));
  const sim::Scenario nominal;
  for (std::size_t i = 0; i < n; ++i) {
    DrawGuard g;
    sample_scenario(nominal, u, design, i, &drawn, joint, &g);
    t.rejected += g.rejected;
    t.resampled += g.resampled;
    t.truncated += g.truncated;
    const std::vector<std::string> names = [&] {
      std::vector<std::string> v;
      for (const UncertainParameter& p : u) v.push_back(p.name);
      if (joint != nullptr) v.insert(v.end(), joint->names.begin(), joint->names.end());
      return v;
    }();
    for (std::size_t d = 0; d < drawn.size(); ++d) t.non_physical_values += !physical_range(names[d]).contains(drawn[d]);
    if (!g.rejected) {
      t.sum += drawn[0];
      ++t.kept;
    }
    if (values != nullptr) values->push_back(drawn);
  }
  return t;
}

TEST(NonPhysical, RejectedCountMatchesTheNormalTailProbability) {
  // m1 ~ N(mu, sigma^2) with sigma = 0.8 mu: P(m1 <= 0) = Phi(-1.25) ~ 0.106.
  const double mu = 0.008, sigma = 0.8 * mu;
  const std::size_t n = 20000;
  const Tally t = draw({normal_parameter("m1", mu, sigma, NonPhysical::reject)}, n);
  const double p = phi(-mu / sigma), expected = n * p, sd = std::sqrt(n * p * (1 - p));
  EXPECT_NEAR(static_cast<double>(t.rejected), expected, kSigmas * sd);
  EXPECT_EQ(t.rejected, t.non_physical_values);  // reject leaves the draw as it was, and flags each one
  EXPECT_EQ(t.resampled + t.truncated, 0u);
}

TEST(NonPhysical, RejectedSamplesAreFailuresThatAreNotSimulated) {
  const sim::Scenario nominal;
  sim::SimOptions so;
  so.t_end = 0.5;
  CampaignOptions o;
  o.samples = 120;
  o.seed = 3;
  o.threads = 2;
  const std::vector<UncertainParameter> u = {normal_parameter("m1", nominal.plant.m1, 0.8 * nominal.plant.m1, NonPhysical::reject)};
  const Campaign c = run_campaign(nominal, so, u, o);
  std::size_t negative = 0;
  for (const SampleResult& s : c.samples) {
    const bool bad = s.parameters[0] <= 0.0;
    negative += bad;
    EXPECT_EQ(s.status == sim::Status::non_physical, bad) << s.parameters[0];
  }
  ASSERT_GT(negative, 0u) << "the seed must give some non-physical draws for this test to mean something";
  EXPECT_EQ(c.samples.size(), o.samples);
  EXPECT_EQ(c.non_physical.rejected, negative);
  EXPECT_EQ(c.failures, negative);
  EXPECT_EQ(c.failure_reasons.at("non_physical"), negative);
  EXPECT_NE(c.first_failure_message.at("non_physical").find("non-physical parameter: m1 = -"), std::string::npos)
      << c.first_failure_message.at("non_physical");
}

TEST(NonPhysical, ResampleLeavesNoNonPhysicalValueAndFollowsTheTruncatedNormal) {
  const double mu = 0.008, sigma = 0.8 * mu;
  const std::size_t n = 20000;
  const Tally reject = draw({normal_parameter("m1", mu, sigma, NonPhysical::reject)}, n);
  const Tally t = draw({normal_parameter("m1", mu, sigma, NonPhysical::resample)}, n);
  EXPECT_EQ(t.non_physical_values, 0u);
  EXPECT_EQ(t.rejected, 0u);
  // The same first draws: exactly the samples reject rejects are resampled.
  EXPECT_EQ(t.resampled, reject.rejected);
  // Mean of N(mu, sigma^2) truncated to (0, inf): mu + sigma phi(a) / (1 - Phi(a)), a = -mu / sigma.
  const double a = -mu / sigma, mean = mu + sigma * density(a) / (1.0 - phi(a));
  const double sd_truncated = sigma * std::sqrt(1.0 + a * density(a) / (1 - phi(a)) -
                                                std::pow(density(a) / (1 - phi(a)), 2));
  EXPECT_NEAR(t.sum / static_cast<double>(t.kept), mean, kSigmas * sd_truncated / std::sqrt(static_cast<double>(n)));
}

TEST(NonPhysical, ResampledCampaignIsIdenticalForAnyThreadCount) {
  const sim::Scenario nominal;
  sim::SimOptions so;
  so.t_end = 0.5;
  CampaignOptions o;
  o.samples = 64;
  o.seed = 5;
  const std::vector<UncertainParameter> u = {
      normal_parameter("m1", nominal.plant.m1, 0.8 * nominal.plant.m1, NonPhysical::resample),
      normal_parameter("l2", nominal.plant.l2, 0.9 * nominal.plant.l2, NonPhysical::resample)};
  o.threads = 1;
  const Campaign one = run_campaign(nominal, so, u, o);
  o.threads = 2;
  const Campaign two = run_campaign(nominal, so, u, o);
  ASSERT_GT(one.non_physical.resampled, 0u);
  EXPECT_EQ(one.non_physical.resampled, two.non_physical.resampled);
  EXPECT_EQ(one.failures, two.failures);
  for (std::size_t i = 0; i < o.samples; ++i) {
    EXPECT_EQ(one.samples[i].parameters, two.samples[i].parameters) << i;
    EXPECT_EQ(one.samples[i].metrics.max_abs_error, two.samples[i].metrics.max_abs_error) << i;
    EXPECT_GT(one.samples[i].parameters[0], 0.0);
    EXPECT_GT(one.samples[i].parameters[1], 0.0);
  }
  // A resumed run recounts from the draws alone and finds the same numbers.
  Campaign again = one;
  again.non_physical = NonPhysicalCounts{};
  recount_failures(again, nominal, so, u, o);
  EXPECT_EQ(again.non_physical.resampled, one.non_physical.resampled);
  EXPECT_EQ(again.non_physical.policy, NonPhysical::resample);
}

TEST(NonPhysical, TruncateClampsToTheBoundAndKeepsPhysicalDraws) {
  const double mu = 0.008, sigma = 0.8 * mu;
  const std::size_t n = 5000;
  std::vector<std::vector<double>> rejected_values, truncated_values;
  const Tally reject = draw({normal_parameter("m1", mu, sigma, NonPhysical::reject),
                             normal_parameter("viscous1", 0.0, 1e-4, NonPhysical::reject)},
                            n, nullptr, &rejected_values);
  const Tally t = draw({normal_parameter("m1", mu, sigma, NonPhysical::truncate),
                        normal_parameter("viscous1", 0.0, 1e-4, NonPhysical::truncate)},
                       n, nullptr, &truncated_values);
  EXPECT_EQ(t.non_physical_values, 0u);
  EXPECT_EQ(t.truncated, reject.rejected);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t d = 0; d < 2; ++d) {
      const double before = rejected_values[i][d], after = truncated_values[i][d];
      const PhysicalRange range = physical_range(d == 0 ? "m1" : "viscous1");
      if (range.contains(before)) EXPECT_EQ(after, before);
      else EXPECT_EQ(after, d == 0 ? 1e-3 * mu : 0.0);  // 1e-3 of the centre for a mass; 0 for friction
    }
}

TEST(NonPhysical, JointNormalDrawsFollowThePolicyToo) {
  CorrelatedParameters joint;
  joint.names = {"m2", "l2"};
  joint.mean = Eigen::Vector2d(0.005, 0.04);
  const double s1 = 0.005, s2 = 0.04;  // 100 %: P(<= 0) = Phi(-1) per component
  joint.covariance = Eigen::Matrix2d{{s1 * s1, 0.0}, {0.0, s2 * s2}};
  const std::size_t n = 20000;
  joint.non_physical = NonPhysical::reject;
  const Tally reject = draw({}, n, &joint);
  const double p = 1.0 - std::pow(1.0 - phi(-1.0), 2);  // either component non-physical (independent)
  EXPECT_NEAR(static_cast<double>(reject.rejected), n * p, kSigmas * std::sqrt(n * p * (1 - p)));
  joint.non_physical = NonPhysical::resample;
  const Tally resample = draw({}, n, &joint);
  EXPECT_EQ(resample.non_physical_values, 0u);
  EXPECT_EQ(resample.resampled, reject.rejected);
  joint.non_physical = NonPhysical::truncate;
  std::vector<std::vector<double>> values;
  const Tally truncate = draw({}, n, &joint, &values);
  EXPECT_EQ(truncate.non_physical_values, 0u);
  EXPECT_EQ(truncate.truncated, reject.rejected);
  for (const std::vector<double>& v : values) {
    EXPECT_TRUE(v[0] == 1e-3 * 0.005 || v[0] > 0.0);
    EXPECT_TRUE(v[1] == 1e-3 * 0.04 || v[1] > 0.0);
  }
}

TEST(NonPhysical, PhysicalRangesFollowTheStudyFileRules) {
  for (const char* name : {"m1", "l1", "m2", "l2", "sample_period"}) {
    EXPECT_FALSE(physical_range(name).contains(0.0)) << name;
    EXPECT_TRUE(physical_range(name).contains(1e-300)) << name;
  }
  for (const char* name : {"g", "payload_mass", "viscous1", "viscous2", "coulomb1", "coulomb2", "noise_std_deg"}) {
    EXPECT_TRUE(physical_range(name).contains(0.0)) << name;
    EXPECT_FALSE(physical_range(name).contains(-1e-300)) << name;
  }
  EXPECT_TRUE(physical_range("delay_samples").contains(-5.0));
  EXPECT_FALSE(physical_range("m1").contains(std::nan("")));
  EXPECT_EQ(parse_non_physical("resample", "u"), NonPhysical::resample);
  EXPECT_THROW(parse_non_physical("ignore", "u"), InputError);
}

}  // namespace
}  // namespace flgrip::robust
