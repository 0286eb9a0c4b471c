// The instrumental-variable estimator (ident/instrumental.hpp): the truth from noise-free data,
// unbiasedness with honest intervals on the rig's chain (ident::simulate_experiment: a digital
// 1 kHz closed loop with a one-sample delay, a 4096-count encoder with an unknown grid offset and
// actuator noise), agreement with the parallel filter there, and what a wrongly declared chain does.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "flgrip/core/parallel.hpp"
#include "flgrip/core/statistics.hpp"
#include "flgrip/ident/experiment.hpp"
#include "flgrip/ident/findings.hpp"
#include "flgrip/ident/identify.hpp"
#include "flgrip/ident/instrumental.hpp"
#include "flgrip/trajectory/fourier.hpp"
#include "test_support.hpp"

namespace flgrip::ident {
namespace {

constexpr double kResolution = 2.0 * kPi / 4096.0;  // the 4096-count encoder [rad]

// The designed excitation of studies/identification.ini (its excitation.ini), the study's plant,
// model and FL-PD controller, run by the rig's digital controller: 1 kHz, delay 1, and the
// encoder when `encoder`.
sim::Scenario rig_scenario(bool encoder) {
  trajectory::FourierTrajectory::Coefficients a = trajectory::FourierTrajectory::zero_coefficients(), b = a;
  const double c[5][4] = {{0.1502556234903701, -0.02022812776056073, -0.1274391298647683, -0.08265416014744739},
                          {-0.14711835713697008, -0.15203557617378521, 0.145905864551569, -0.12023414970099072},
                          {-0.0032167408999160788, 0.013775867170435474, 0.09750321921435982, -0.08077919141860558},
                          {0.13135764808170847, -0.09202122238117771, 0.18093488186425297, 0.29816032020661437},
                          {1.6917720937289196, 0.5638181707682097, 1.694795074767775, -0.24533703055696743}};
  for (int l = 0; l < 5; ++l) {
    a[l] = Vec2(c[l][0], c[l][2]);
    b[l] = Vec2(c[l][1], c[l][3]);
  }
  sim::Scenario sc;
  sc.reference = trajectory::FourierTrajectory::make(Vec2(deg_to_rad(60), deg_to_rad(-45)), 0.125, 5, a, b);
  sc.plant.m1 = 0.0083;
  sc.plant.l1 = 0.0601;
  sc.plant.m2 = 0.0049;
  sc.plant.l2 = 0.0445;
  sc.controller.model.m1 = 0.00799;
  sc.controller.model.l1 = 0.05831;
  sc.controller.model.m2 = 0.00521;
  sc.controller.model.l2 = 0.0422;
  sc.controller.gains = control::Gains::from_damping(Vec2::Constant(0.9815), Vec2::Constant(9.3731));
  sc.controller.digital.sample_period = 1e-3;
  sc.controller.digital.delay_samples = 1;
  if (encoder) sc.controller.digital.encoder_resolution = kResolution;
  return sc;
}

IdentificationOptions iv_options(const Experiment& ex, const model::Parameters& nominal) {
  IdentificationOptions o;
  o.derivative_filter = DerivativeFilter::parallel;
  o.known = nominal;
  o.chain = ex.chain;
  return o;
}

// The estimators' simulation (not the experiment's: no inverse crime).
sim::SimOptions estimator_sim() {
  sim::SimOptions so;
  so.t_end = 8.0;
  return so;
}

struct Both {
  IdentificationResult first;
  InstrumentalResult iv;
};

Both identify_both(const Experiment& ex, const IdentificationOptions& o, const sim::Scenario& declared) {
  Both b;
  b.first = identify(ex.measured, o);
  b.iv = identify_iv(ex.measured, o, declared, estimator_sim(), b.first);
  return b;
}

TEST(IdentInstrumental, NoiseFreeDataGiveTheTruth) {
  // The digital experiment without encoder or actuator noise, integrated by CVODES at rtol 1e-11;
  // the estimator simulates its instruments with DOPRI5 at 1e-8. At a 10 Hz cut-off of order 6
  // the IV estimate is the truth to 1e-7 (the integrators' and the filter's level); at the
  // default 5 Hz, order 4, to 5e-5 (the filter's pass band: L does not commute exactly with the
  // nonlinear regressor, as for the parallel filter alone).
  const sim::Scenario sc = rig_scenario(false);
  sim::SimOptions truth_sim;
  truth_sim.t_end = 8.0;
  truth_sim.integrator = sim::Integrator::cvodes;
  truth_sim.rtol = 1e-11;
  truth_sim.atol = 1e-13;
  ExperimentOptions e;
  e.sample_rate = 1000.0;
  const Experiment ex = simulate_experiment(sc, truth_sim, e);
  ASSERT_TRUE(ex.summary.ok()) << ex.summary.message;
  const Eigen::VectorXd truth = parameter_values(sc.plant, {});
  struct Case {
    double cutoff;
    int order;
    double tolerance;
  };
  for (const Case& c : {Case{10.0, 6, 1e-7}, Case{5.0, 4, 5e-5}}) {
    IdentificationOptions o = iv_options(ex, sc.controller.model);
    o.parallel.cutoff_hz = c.cutoff;
    o.parallel.order = c.order;
    const Both b = identify_both(ex, o, sc);
    ASSERT_TRUE(b.first.ok) << b.first.message;
    ASSERT_TRUE(b.iv.ok) << b.iv.message;
    for (int i = 0; i < 4; ++i) {
      const double rel = b.iv.iv.estimates[static_cast<std::size_t>(i)].value / truth[i] - 1.0;
      std::printf("cutoff %g: %s rel error %.3g (parallel filter %.3g)\n", c.cutoff,
                  b.iv.iv.estimates[static_cast<std::size_t>(i)].name.c_str(), rel,
                  b.first.nls.estimates[static_cast<std::size_t>(i)].value / truth[i] - 1.0);
      EXPECT_LT(std::abs(rel), c.tolerance) << b.iv.iv.estimates[static_cast<std::size_t>(i)].name << " at " << c.cutoff;
    }
  }
}

TEST(IdentInstrumental, OptionsNameTheirFieldAndTheFilterMustBeParallel) {
  InstrumentalOptions o;
  o.max_iterations = 0;
  test::expect_input_error([&] { o.validate("iv"); }, "max_iterations");
  o = {};
  o.tolerance = 0.0;
  test::expect_input_error([&] { o.validate("iv"); }, "tolerance");
  const sim::Scenario sc = rig_scenario(false);
  IdentificationOptions id;  // savitzky-golay
  test::expect_input_error([&] { identify_iv(Dataset{}, id, sc, estimator_sim(), IdentificationResult{}); },
                           "derivative_filter");
}

TEST(IdentInstrumental, ComparisonIsInUnitsOfTheCombinedStd) {
  NlsResult a, b;
  a.estimates = {{"m1", 1.0, 0.3, 0, 0}, {"l1", 2.0, 0.1, 0, 0}};
  b.estimates = {{"m1", 1.0 + 3.0 * 0.5 + 0.01, 0.4, 0, 0}, {"l1", 2.0 - 0.1, 0.1, 0, 0}};  // combined std 0.5, 0.141
  const EstimatorComparison c = compare_estimators(a, b);
  EXPECT_NEAR(c.z[0], 3.02, 1e-12);
  EXPECT_NEAR(c.z[1], -0.1 / std::sqrt(0.02), 1e-12);
  EXPECT_EQ(c.worst, "m1");
  EXPECT_TRUE(c.disagree);
  b.estimates[0].value = 1.0 + 3.0 * 0.5 - 0.01;
  EXPECT_FALSE(compare_estimators(a, b).disagree);
}

TEST(IdentInstrumental, DisagreementOrAFailedIvIsFlagged) {
  // The trust rule: a cross-check that fails (beyond 3 combined std, or no IV estimate) flags.
  IdentificationResult r;
  r.ok = true;
  r.status = IdentificationStatus::ok;
  r.nls.estimates = {{"m1", 1.0, 0.3, 0, 0}, {"l1", 2.0, 0.1, 0, 0}};
  r.nls.rank = 2;
  r.nls.condition_number = 10.0;
  const auto has = [](const Findings& f) {
    return std::any_of(f.begin(), f.end(), [](const Finding& x) { return x.check == "estimators_disagree"; });
  };
  CrossCheck c;
  c.iv.ok = true;
  c.iv.iv.estimates = {{"m1", 1.0 + 1.0, 0.4, 0, 0}, {"l1", 2.0, 0.1, 0, 0}};  // 2 combined std
  c.comparison = compare_estimators(r.nls, c.iv.iv);
  EXPECT_FALSE(has(identification_findings(r, nullptr, nullptr, &c)));
  c.iv.iv.estimates[0].value = 1.0 + 1.6;  // 3.2 combined std
  c.comparison = compare_estimators(r.nls, c.iv.iv);
  EXPECT_TRUE(has(identification_findings(r, nullptr, nullptr, &c)));
  c.iv.ok = false;
  c.iv.message = "no convergence";
  EXPECT_TRUE(has(identification_findings(r, nullptr, nullptr, &c)));
  EXPECT_FALSE(has(identification_findings(r, nullptr, nullptr, nullptr)));
}

// ---- the rig's chain ------------------------------------------------------------------------

struct Statistics {
  int n = 0, disagreements = 0;
  Eigen::Vector4d bias, empirical_std, reported_std, max_abs_z;
  Eigen::Vector4i covered;
};

// R experiments on the rig's chain (each its own closed loop, seed, encoder grid offset and
// actuator noise 2e-5 N m), identified by both estimators; `declared` is the scenario the
// estimators are told (its chain and its controller's delay); statistics of the IV estimate.
Statistics rig_study(int R, int declared_delay) {
  const sim::Scenario sc = rig_scenario(true);
  sim::Scenario declared = sc;
  declared.controller.digital.delay_samples = declared_delay;
  sim::SimOptions truth_sim;
  truth_sim.t_end = 8.0;
  truth_sim.rtol = 1e-9;
  truth_sim.atol = 1e-11;
  const Eigen::VectorXd truth = parameter_values(sc.plant, {});
  std::vector<Eigen::VectorXd> value(static_cast<std::size_t>(R)), std(static_cast<std::size_t>(R));
  std::vector<Eigen::Vector4d> z(static_cast<std::size_t>(R));
  std::vector<int> ok(static_cast<std::size_t>(R), 0), disagree(static_cast<std::size_t>(R), 0);
  parallel_for(static_cast<std::size_t>(R), 2, [&](std::size_t i, int) {
    ExperimentOptions e;
    e.sample_rate = 1000.0;
    e.encoder_resolution = kResolution;
    e.tau_noise_std = Vec2::Constant(2e-5);
    e.seed = 500 + i;
    const Experiment ex = simulate_experiment(sc, truth_sim, e);
    if (!ex.summary.ok()) return;
    IdentificationOptions o = iv_options(ex, sc.controller.model);
    o.chain.delay_samples = declared_delay;
    const Both b = identify_both(ex, o, declared);
    if (!b.first.ok || !b.iv.ok) return;
    ok[i] = 1;
    const EstimatorComparison c = compare_estimators(b.first.nls, b.iv.iv);
    disagree[i] = c.disagree ? 1 : 0;
    z[i] = c.z.head<4>();
    value[i].resize(4);
    std[i].resize(4);
    for (int p = 0; p < 4; ++p) {
      value[i][p] = b.iv.iv.estimates[static_cast<std::size_t>(p)].value;
      std[i][p] = b.iv.iv.estimates[static_cast<std::size_t>(p)].std;
    }
  });
  Statistics s;
  Eigen::Vector4d sum = Eigen::Vector4d::Zero(), sum_var = Eigen::Vector4d::Zero(), sum_sq = Eigen::Vector4d::Zero();
  s.covered.setZero();
  s.max_abs_z.setZero();
  for (int i = 0; i < R; ++i) {
    const auto u = static_cast<std::size_t>(i);
    if (!ok[u]) continue;
    ++s.n;
    s.disagreements += disagree[u];
    sum += value[u] - truth;
    sum_sq += (value[u] - truth).cwiseAbs2();
    sum_var += std[u].cwiseAbs2();
    s.max_abs_z = s.max_abs_z.cwiseMax(z[u].cwiseAbs());
    for (int p = 0; p < 4; ++p) s.covered[p] += std::abs(value[u][p] - truth[p]) <= 1.96 * std[u][p] ? 1 : 0;
  }
  s.bias = sum / s.n;
  s.empirical_std = ((sum_sq - s.n * s.bias.cwiseAbs2()) / (s.n - 1)).cwiseSqrt();
  s.reported_std = (sum_var / s.n).cwiseSqrt();
  for (int p = 0; p < 4; ++p)
    std::printf("IV param %d: bias %.3g (%.3g %%) emp std %.3g rep std %.3g bias/std %.3f coverage %d/%d max|z| %.3g\n", p,
                s.bias[p], 100 * s.bias[p] / truth[p], s.empirical_std[p], s.reported_std[p],
                s.bias[p] / s.reported_std[p], s.covered[p], s.n, s.max_abs_z[p]);
  std::printf("disagreements %d of %d\n", s.disagreements, s.n);
  return s;
}

int repetitions(int fallback) {
  const char* env = std::getenv("FLGRIP_IV_REPETITIONS");
  return env != nullptr ? std::atoi(env) : fallback;
}

TEST(IdentInstrumental, RigsChainUnbiasedHonestAndAgreeingWithTheParallelFilter) {
  // 100 repetitions: the mean error's Monte-Carlo std is 0.1 std, the coverage's about 2 %.
  const int R = repetitions(100);
  const Statistics s = rig_study(R, 1);
  ASSERT_EQ(s.n, R);
  for (int p = 0; p < 4; ++p) {
    EXPECT_LE(std::abs(s.bias[p]), 0.3 * s.reported_std[p]) << p;
    EXPECT_NEAR(s.reported_std[p] / s.empirical_std[p], 1.0, 0.2) << p;
    const double coverage = static_cast<double>(s.covered[p]) / s.n;
    EXPECT_GE(coverage, 0.90) << p;
    if (p != 1) {  // l1: mostly the grid offsets' uniform error
      EXPECT_LE(coverage, 0.99) << p;
    }
  }
  EXPECT_EQ(s.disagreements, 0);  // honest data: no estimators_disagree
}

TEST(IdentInstrumental, RigsChainWithTheDelayDeclaredZeroIsBiasedButBothAgree) {
  // Data logged with delay 1, the chain (and the simulated controller) declared with delay 0: the
  // torque is read 1 ms early. Both estimators are biased alike (measured over 100 repetitions:
  // m2 and l2 about 0.6 std, l1 0.3 std; the two estimates within 0.2 combined std of each other):
  // the bias shows over repetitions (here > 3 of its Monte-Carlo standard errors on some
  // parameter, 40 repetitions; with the right delay it stays within about 1), not in the
  // cross-check, which sees no disagreement. A wrong delay is the chain's to state, not the
  // cross-check's to find.
  const int R = repetitions(40);
  const Statistics s = rig_study(R, 0);
  ASSERT_EQ(s.n, R);
  double worst = 0.0;
  for (int p = 0; p < 4; ++p) worst = std::max(worst, std::abs(s.bias[p]) / (s.empirical_std[p] / std::sqrt(s.n)));
  EXPECT_GT(worst, 3.0);
  EXPECT_EQ(s.disagreements, 0);
}

}  // namespace
}  // namespace flgrip::ident
