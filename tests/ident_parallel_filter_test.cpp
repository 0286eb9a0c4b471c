// The parallel filter (ident/parallel_filter.hpp): the kernel's identities, exactness on
// noise-free continuous-time data, and unbiasedness with honest intervals on data from the rig's
// chain (a digital 1 kHz closed loop with a one-sample delay and a 4096-count encoder).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "flgrip/core/parallel.hpp"
#include "flgrip/core/random.hpp"
#include "flgrip/core/statistics.hpp"
#include "flgrip/ident/identify.hpp"
#include "flgrip/ident/parallel_filter.hpp"
#include "flgrip/sim/simulate.hpp"
#include "flgrip/trajectory/fourier.hpp"
#include "test_support.hpp"

namespace flgrip::ident {
namespace {

// ---- the kernel -----------------------------------------------------------------------------

// A smooth test signal: a sum of sines within the pass band, and its derivatives.
struct Signal {
  static constexpr int kCount = 3;
  double amplitude[kCount] = {0.4, 0.25, 0.1};
  double frequency[kCount] = {0.625, 0.375, 1.1};  // [Hz]
  double phase[kCount] = {0.3, -1.0, 2.0};
  double value(int d, double t) const {
    double sum = 0.0;
    for (int i = 0; i < kCount; ++i) {
      const double w = 2.0 * kPi * frequency[i];
      sum += amplitude[i] * std::pow(w, d) * std::sin(w * t + phase[i] + 0.5 * kPi * d);
    }
    return sum;
  }
};

TEST(IdentParallelFilter, SecondDerivativeOfTheFilteredAngleIsTheFilteredAcceleration) {
  const ParallelKernel kernel(5.0, 4);
  const double dt = 1e-3;
  const ParallelWeights w = parallel_weights(kernel, dt);
  const Signal s;
  double worst_identity = 0.0, worst_pass = 0.0;
  for (double t : {1.0, 2.345, 3.9}) {
    double ddq_f = 0.0, l_ddq = 0.0, q_f = 0.0, dq_f = 0.0;
    for (int m = -w.M; m <= w.M; ++m) {
      const double tm = t - m * dt;
      q_f += w.w[0][m + w.M] * s.value(0, tm);
      dq_f += w.w[1][m + w.M] * s.value(0, tm);
      ddq_f += w.w[2][m + w.M] * s.value(0, tm);
      l_ddq += w.w[0][m + w.M] * s.value(2, tm);
    }
    worst_identity = std::max(worst_identity, std::abs(ddq_f - l_ddq));
    // In the pass band the filter is transparent: L q = q, L' q = dq, L'' q = ddq.
    worst_pass = std::max({worst_pass, std::abs(q_f - s.value(0, t)), std::abs(dq_f - s.value(1, t)) / 10.0,
                           std::abs(ddq_f - s.value(2, t)) / 100.0});
  }
  // |ddq| reaches about 8 rad/s^2 here; the identity holds to rounding, the pass to ~1e-6.
  EXPECT_LT(worst_identity, 1e-10);
  EXPECT_LT(worst_pass, 1e-6);
}

TEST(IdentParallelFilter, HoldWeightsIntegrateTheKernelOverEachInterval) {
  const ParallelKernel kernel(5.0, 4);
  const double dt = 1e-3;
  const ParallelWeights w = parallel_weights(kernel, dt);
  // Unit gain; the held weights are centred half a sample late (the hold's lag): a sample held
  // over [t_j, t_j + dt) stands for t_j + dt / 2.
  double sum = 0.0, moment = 0.0, sampled_moment = 0.0;
  for (int m = -w.M; m <= w.M; ++m) {
    sum += w.hold[m + w.M];
    moment += w.hold[m + w.M] * m * dt;
    sampled_moment += w.w[0][m + w.M] * m * dt;
  }
  EXPECT_NEAR(sum, 1.0, 1e-12);
  EXPECT_NEAR(moment, 0.5 * dt, 1e-12);
  EXPECT_NEAR(sampled_moment, 0.0, 1e-12);
  // |H| = 1/2 at the cut-off, maximally flat below it.
  EXPECT_NEAR(kernel.response(5.0), 0.5, 1e-12);
  EXPECT_LT(1.0 - kernel.response(0.625), 1e-7);
  EXPECT_LT(kernel.response(15.0), 1e-6);
}

TEST(IdentParallelFilter, OptionsNameTheirField) {
  ParallelFilterOptions o;
  o.cutoff_hz = 0.0;
  test::expect_input_error([&] { o.validate("p"); }, "cutoff_hz");
  o = {};
  o.order = 0;
  test::expect_input_error([&] { o.validate("p"); }, "order");
  o = {};
  o.decimation = -1;
  test::expect_input_error([&] { o.validate("p"); }, "decimation");
}

// ---- experiments ----------------------------------------------------------------------------

// The designed excitation of studies/identification.ini (its excitation.ini), the study's plant,
// model and FL-PD controller.
sim::Scenario study_scenario() {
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
  return sc;
}

// Samples of the simulated plant at 1 kHz: t, q and the torque of each row (for a digital
// controller, the torque held over [t_k, t_(k+1))).
Dataset run(const sim::Scenario& sc, double t_end, sim::Integrator integrator, double rtol) {
  sim::SimOptions so;
  so.t_end = t_end;
  so.output_dt = 1e-3;
  so.integrator = integrator;
  so.rtol = rtol;
  so.atol = rtol * 1e-2;
  sim::TrajectoryLog log;
  const sim::SimSummary summary = sim::simulate(sc, so, &log);
  EXPECT_TRUE(summary.ok()) << summary.message;
  Dataset d;
  for (const sim::LogRow& row : log.rows) {
    d.t.push_back(row.t);
    d.q.push_back(row.q);
    d.tau.push_back(row.tau);
  }
  return d;
}

IdentificationOptions parallel_options(const model::Parameters& nominal) {
  IdentificationOptions o;
  o.derivative_filter = DerivativeFilter::parallel;
  o.known = nominal;
  return o;
}

TEST(IdentParallelFilter, NoiseFreeContinuousTimeDataGiveTheTruth) {
  // The experiment in continuous time, integrated by CVODES at rtol 1e-11. With a 10 Hz cut-off
  // of order 6 the estimate is the truth to 1e-8 (integrator level; measured 1.4e-9). At the
  // default 5 Hz, order 4, the torque's harmonics beyond the pass band (products of the 0.625 Hz
  // motion: L does not commute exactly with the nonlinear regressor) leave 2.6e-5 (measured),
  // bounded at 5e-5 here: 0.003 of the std with the rig's torque noise.
  const sim::Scenario sc = study_scenario();
  const Dataset d = run(sc, 8.0, sim::Integrator::cvodes, 1e-11);
  const Eigen::VectorXd truth = parameter_values(sc.plant, {});
  struct Case {
    double cutoff;
    int order;
    double tolerance;
  };
  for (const Case& c : {Case{10.0, 6, 1e-8}, Case{5.0, 4, 5e-5}}) {
    IdentificationOptions o = parallel_options(sc.controller.model);
    o.parallel.cutoff_hz = c.cutoff;
    o.parallel.order = c.order;
    const IdentificationResult r = identify(d, o);
    ASSERT_TRUE(r.ok) << r.message;
    for (int i = 0; i < 4; ++i) {
      const double rel = r.nls.estimates[static_cast<std::size_t>(i)].value / truth[i] - 1.0;
      EXPECT_LT(std::abs(rel), c.tolerance) << r.nls.estimates[static_cast<std::size_t>(i)].name << " at " << c.cutoff;
    }
  }
}

// ---- the rig's chain ------------------------------------------------------------------------

struct RigStatistics {
  int n = 0;
  Eigen::Vector4d bias, empirical_std, reported_std;
  Eigen::Vector4i covered;
};

// R closed-loop experiments on the rig's chain, each with its own controller noise seed (angle
// noise 1e-5 rad before the encoder) and an unknown encoder grid offset of the logged angles.
RigStatistics rig_study(int R, double t_end, double tau_noise) {
  const double r = 2.0 * kPi / 4096.0;
  sim::Scenario base = study_scenario();
  base.controller.digital.sample_period = 1e-3;
  base.controller.digital.delay_samples = 1;
  base.controller.digital.encoder_resolution = r;
  base.controller.digital.noise_std = 1e-5;
  const Eigen::VectorXd truth = parameter_values(base.plant, {});
  std::vector<Eigen::VectorXd> value(static_cast<std::size_t>(R)), std(static_cast<std::size_t>(R));
  std::vector<int> ok(static_cast<std::size_t>(R), 0);
  parallel_for(static_cast<std::size_t>(R), 2, [&](std::size_t i, int) {
    sim::Scenario sc = base;
    sc.controller.digital.noise_seed = 1000 + i;
    Dataset d = run(sc, t_end, sim::Integrator::dopri5, 1e-9);
    // The chain's encoder (ident/chain.hpp): reading r round(q / r + o), o unknown, uniform in a count.
    const CounterRng offsets(77, 5);
    const Vec2 offset(offsets.uniform(2 * i) - 0.5, offsets.uniform(2 * i + 1) - 0.5);  // one per joint
    for (Vec2& q : d.q)
      for (int j = 0; j < 2; ++j) q[j] = r * std::round(q[j] / r + offset[j]);
    if (tau_noise > 0.0) {
      const CounterRng noise(2000 + i, 9);
      for (std::size_t k = 0; k < d.size(); ++k)
        d.tau[k] += tau_noise * Vec2(noise.normal(2 * k), noise.normal(2 * k + 1));
    }
    IdentificationOptions o = parallel_options(sc.controller.model);
    o.chain.sample_period = 1e-3;
    o.chain.delay_samples = 1;
    o.chain.encoder_resolution = r;
    o.chain.torque = TorqueSignal::applied;
    const IdentificationResult id = identify(d, o);
    if (!id.ok) return;
    ok[i] = 1;
    value[i].resize(4);
    std[i].resize(4);
    for (int p = 0; p < 4; ++p) {
      value[i][p] = id.nls.estimates[static_cast<std::size_t>(p)].value;
      std[i][p] = id.nls.estimates[static_cast<std::size_t>(p)].std;
    }
  });
  RigStatistics s;
  Eigen::Vector4d sum = Eigen::Vector4d::Zero(), sum_var = Eigen::Vector4d::Zero(), sum_sq = Eigen::Vector4d::Zero();
  s.covered.setZero();
  for (int i = 0; i < R; ++i) {
    if (!ok[static_cast<std::size_t>(i)]) continue;
    ++s.n;
    const Eigen::VectorXd& v = value[static_cast<std::size_t>(i)];
    sum += v - truth;
    sum_sq += (v - truth).cwiseAbs2();
    sum_var += std[static_cast<std::size_t>(i)].cwiseAbs2();
    for (int p = 0; p < 4; ++p)
      s.covered[p] += std::abs(v[p] - truth[p]) <= 1.96 * std[static_cast<std::size_t>(i)][p] ? 1 : 0;
  }
  s.bias = sum / s.n;
  s.empirical_std = ((sum_sq - s.n * s.bias.cwiseAbs2()) / (s.n - 1)).cwiseSqrt();
  s.reported_std = (sum_var / s.n).cwiseSqrt();
  for (int p = 0; p < 4; ++p) {
    const Interval w = wilson_interval(static_cast<std::size_t>(s.covered[p]), static_cast<std::size_t>(s.n));
    std::printf("param %d: truth %.6g bias %.3g (%.3g %%) emp std %.3g rep std %.3g bias/std %.3f coverage %d/%d [%.3f, %.3f]\n",
                p, truth[p], s.bias[p], 100 * s.bias[p] / truth[p], s.empirical_std[p], s.reported_std[p],
                s.bias[p] / s.reported_std[p], s.covered[p], s.n, w.low, w.high);
  }
  return s;
}

// Repetitions of the rig studies (FLGRIP_PARALLEL_REPETITIONS overrides, for the larger study of
// docs/identification.md).
int repetitions(int fallback) {
  const char* env = std::getenv("FLGRIP_PARALLEL_REPETITIONS");
  return env != nullptr ? std::atoi(env) : fallback;
}

TEST(IdentParallelFilter, UnbiasedWithHonestIntervalsOnTheRigsChain) {
  // Torque noise 2e-5 N m on the held torque (the actuator noise, here added to the
  // logged applied torque) beside the encoder and the hold: 200 repetitions. The mean error's own
  // Monte-Carlo std is 0.07 std; the coverage's about 1.5 %.
  const int R = repetitions(200);
  const RigStatistics s = rig_study(R, 8.0, 2e-5);
  ASSERT_EQ(s.n, R);
  for (int p = 0; p < 4; ++p) {
    EXPECT_LE(std::abs(s.bias[p]), 0.3 * s.reported_std[p]) << p;
    EXPECT_NEAR(s.reported_std[p] / s.empirical_std[p], 1.0, 0.2) << p;
    const double coverage = static_cast<double>(s.covered[p]) / s.n;
    EXPECT_GE(coverage, 0.91) << p;
    // l1's error is mostly the grid offsets' (uniform, not Gaussian: its 95 % interval covers
    // nearly always); its std is checked above.
    if (p != 1) {
      EXPECT_LE(coverage, 0.99) << p;
    }
  }
}

TEST(IdentParallelFilter, ExactTorqueAndQuantizedAnglesGiveUnbiasedHonestIntervals) {
  // The torque known exactly (the applied one), the angles through the 4096-count encoder with an
  // unknown grid offset, 200 repetitions: the errors-in-variables bias stays below 0.3 std, and the
  // covariance propagated
  // from the encoder's r^2 / 12 through the filter holds (a white-residual scale would over-state
  // it 2-4 times: the filtered quantization noise is blue, little of it in the excitation's band).
  const int R = repetitions(200);
  const RigStatistics s = rig_study(R, 8.0, 0.0);
  ASSERT_EQ(s.n, R);
  for (int p = 0; p < 4; ++p) {
    EXPECT_LE(std::abs(s.bias[p]), 0.3 * s.reported_std[p]) << p;
    EXPECT_NEAR(s.reported_std[p] / s.empirical_std[p], 1.0, 0.2) << p;  // with the grid offsets' share
    EXPECT_GE(static_cast<double>(s.covered[p]) / s.n, 0.91) << p;
  }
}

}  // namespace
}  // namespace flgrip::ident
