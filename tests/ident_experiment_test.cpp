// Simulated identification experiments: the truth is the simulated plant (its torques satisfy
// the plant's inverse dynamics), the measurement noise has the declared statistics and is
// reproducible from its seed, quantization and outliers are as declared.
#include <gtest/gtest.h>

#include <cmath>

#include "flgrip/core/error.hpp"
#include "flgrip/ident/experiment.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/model/dynamics.hpp"

namespace flgrip::ident {
namespace {

constexpr double kTolInverseDynamics = 1e-9;  // relative to the largest torque
constexpr double kTolStd = 0.03;              // relative, 2 x 8001 samples per joint

sim::Scenario loaded_scenario() {
  sim::Scenario sc;
  sc.plant.payload_mass = 0.001;
  sc.plant.viscous = Vec2(2e-6, 1e-6);
  return sc;  // the controller keeps the paper's nominal model
}

TEST(Experiment, TruthTorquesSatisfyThePlantsInverseDynamics) {
  const sim::Scenario sc = loaded_scenario();
  const Experiment ex = simulate_experiment(sc, sim::SimOptions{}, ExperimentOptions{});
  ASSERT_TRUE(ex.summary.ok()) << ex.summary.message;
  ASSERT_EQ(ex.truth.size(), 8001u);  // 0, 1 ms, ..., 8 s
  const model::Model plant(sc.plant);
  double worst = 0.0, scale = 0.0;
  for (std::size_t k = 0; k < ex.truth.size(); ++k) {
    const Vec2 tau = plant.inverse_dynamics(ex.truth.q[k], ex.truth.dq[k], ex.truth.ddq[k]);
    worst = std::max(worst, (tau - ex.truth.tau[k]).cwiseAbs().maxCoeff());
    scale = std::max(scale, ex.truth.tau[k].cwiseAbs().maxCoeff());
  }
  EXPECT_LE(worst, kTolInverseDynamics * scale);
  EXPECT_FALSE(ex.measured.has_velocities());
  EXPECT_EQ(ex.measured.q, ex.truth.q);  // no noise declared: measured == truth
}

TEST(Experiment, NoiseHasTheDeclaredStdAndIsReproducibleFromItsSeed) {
  ExperimentOptions o;
  o.q_noise_std = Vec2(1e-4, 2e-4);
  o.tau_noise_std = Vec2(1e-5, 3e-6);
  o.seed = 7;
  const sim::Scenario sc = loaded_scenario();
  const Experiment a = simulate_experiment(sc, sim::SimOptions{}, o);
  const Experiment b = simulate_experiment(sc, sim::SimOptions{}, o);
  o.seed = 8;
  const Experiment c = simulate_experiment(sc, sim::SimOptions{}, o);
  ASSERT_TRUE(a.summary.ok() && c.summary.ok());
  EXPECT_EQ(a.measured.q, b.measured.q);
  EXPECT_EQ(a.measured.tau, b.measured.tau);
  EXPECT_NE(a.measured.q, c.measured.q);
  const std::size_t n = a.truth.size();
  for (int j = 0; j < 2; ++j) {
    double sq = 0, st = 0, mq = 0, cross = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const double dq = a.measured.q[k][j] - a.truth.q[k][j], dt = a.measured.tau[k][j] - a.truth.tau[k][j];
      sq += dq * dq;
      st += dt * dt;
      mq += dq;
      cross += dq / o.q_noise_std[j] * dt / o.tau_noise_std[j];
    }
    EXPECT_NEAR(std::sqrt(sq / n), o.q_noise_std[j], kTolStd * o.q_noise_std[j]) << "joint " << j;
    EXPECT_NEAR(std::sqrt(st / n), o.tau_noise_std[j], kTolStd * o.tau_noise_std[j]) << "joint " << j;
    EXPECT_LT(std::abs(mq / n), 5.0 * o.q_noise_std[j] / std::sqrt(double(n)));  // zero mean, 5 sigma
    EXPECT_LT(std::abs(cross / n), 5.0 / std::sqrt(double(n)));                   // independent streams
  }
}

TEST(Experiment, QuantizedAnglesAreMultiplesOfTheResolution) {
  ExperimentOptions o;
  o.encoder_resolution = 2.0 * kPi / 4096.0;
  o.q_noise_std = Vec2::Constant(1e-5);
  const Experiment ex = simulate_experiment(sim::Scenario{}, sim::SimOptions{}, o);
  ASSERT_TRUE(ex.summary.ok());
  for (std::size_t k = 0; k < ex.measured.size(); ++k)
    for (int j = 0; j < 2; ++j) {
      const double counts = ex.measured.q[k][j] / o.encoder_resolution;
      EXPECT_NEAR(counts, std::round(counts), 1e-6);
      // Within half a count of the angle shifted by the grid offset drawn from the seed.
      const double shifted = ex.truth.q[k][j] + encoder_offset(o.seed)[j] * o.encoder_resolution;
      EXPECT_LE(std::abs(ex.measured.q[k][j] - shifted), 0.5 * o.encoder_resolution + 6e-5);
    }
}

// The rig (ident/chain.hpp): a digital controller at 1 kHz with a one-sample delay and a 12-bit
// floor encoder logs its own readings and commands.
sim::Scenario rig_scenario() {
  sim::Scenario sc;
  sc.controller.digital.sample_period = 1e-3;
  sc.controller.digital.delay_samples = 1;
  sc.controller.digital.encoder_resolution = 2.0 * kPi / 4096.0;
  sc.controller.digital.encoder_rounding = control::EncoderRounding::floor;
  return sc;
}

TEST(Experiment, DigitalLogHoldsTheControllersReadingsAndItsExactCommands) {
  const sim::Scenario sc = rig_scenario();
  ExperimentOptions o;
  o.tau_noise_std = Vec2(2e-5, 2e-5);
  o.seed = 5;
  const Experiment ex = simulate_experiment(sc, sim::SimOptions{}, o);
  ASSERT_TRUE(ex.summary.ok()) << ex.summary.message;
  const double r = sc.controller.digital.encoder_resolution;
  ASSERT_EQ(ex.measured.size(), 8000u);  // t_k = k ms < 8 s
  EXPECT_EQ(ex.chain.torque, TorqueSignal::command);
  EXPECT_EQ(ex.chain.delay_samples, 1);
  EXPECT_EQ(ex.chain.sample_period, 1e-3);
  EXPECT_EQ(ex.chain.rounding, control::EncoderRounding::floor);
  for (int j = 0; j < 2; ++j) {
    EXPECT_GE(ex.encoder_offset[j], -0.5);
    EXPECT_LT(ex.encoder_offset[j], 0.5);
  }
  const model::Model plant(sc.plant);
  const control::Controller controller(sc.controller);
  double largest_w = 0.0, sum_sq = 0.0;
  for (std::size_t k = 0; k < ex.measured.size(); ++k) {
    ASSERT_EQ(ex.measured.t[k], static_cast<double>(k) * 1e-3) << k;
    for (int j = 0; j < 2; ++j) {
      // The reading: r floor(q / r + o), an integer count, within one count below q + o r.
      const double c = ex.measured.q[k][j] / r;
      ASSERT_NEAR(c, std::round(c), 1e-6) << k;
      const double shifted = ex.truth.q[k][j] + ex.encoder_offset[j] * r;
      ASSERT_LE(ex.measured.q[k][j], shifted + 1e-12) << k;
      ASSERT_GT(ex.measured.q[k][j], shifted - r - 1e-12) << k;
    }
    // The command logged at t_k is the law on that reading; under the delay it acts one sample
    // later, plus the actuator's error: truth.tau[k + 1] - tau[k] is that error, ~2e-5 N m.
    if (k + 1 < ex.measured.size()) {
      const Vec2 w = ex.truth.tau[k + 1] - ex.measured.tau[k];
      largest_w = std::max(largest_w, w.cwiseAbs().maxCoeff());
      sum_sq += w.squaredNorm();
    }
    // The truth's torque is the plant's inverse dynamics at the truth's state.
    const Vec2 tau = plant.inverse_dynamics(ex.truth.q[k], ex.truth.dq[k], ex.truth.ddq[k]);
    ASSERT_LE((tau - ex.truth.tau[k]).cwiseAbs().maxCoeff(), 1e-9 * 0.01) << k;
  }
  const double rms = std::sqrt(sum_sq / (2.0 * static_cast<double>(ex.measured.size() - 1)));
  EXPECT_NEAR(rms, 2e-5, 0.05 * 2e-5);
  EXPECT_LT(largest_w, 6 * 2e-5);
  // Another seed: another grid offset and other actuator errors, so another log.
  o.seed = 6;
  const Experiment other = simulate_experiment(sc, sim::SimOptions{}, o);
  ASSERT_TRUE(other.summary.ok());
  EXPECT_NE(other.encoder_offset, ex.encoder_offset);
  EXPECT_NE(other.measured.q, ex.measured.q);
}

TEST(Experiment, DigitalExperimentRulesNameTheField) {
  const sim::Scenario sc = rig_scenario();
  const auto expect_field = [&](ExperimentOptions o, const std::string& field, const std::string& rule) {
    try {
      check_experiment(sc, o, "experiment");
      ADD_FAILURE() << field << ": nothing thrown";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("experiment: " + field + " = "), std::string::npos) << what;
      EXPECT_NE(what.find(rule), std::string::npos) << what;
    }
  };
  ExperimentOptions o;
  EXPECT_NO_THROW(check_experiment(sc, o, "experiment"));
  o.sample_rate = 500;
  expect_field(o, "sample_rate", "1000 Hz");
  o = {};
  o.q_noise_std[0] = 1e-6;
  expect_field(o, "q1_noise_std", "logs its own readings");
  o = {};
  o.encoder_resolution = 1e-3;
  expect_field(o, "encoder_resolution", "controller's encoder_resolution");
  o.encoder_resolution = sc.controller.digital.encoder_resolution;
  EXPECT_NO_THROW(check_experiment(sc, o, "experiment"));
  o = {};
  o.outlier_fraction = 0.01;
  expect_field(o, "outlier_fraction", "exact");
  // A continuous controller keeps its own sensors.
  o = {};
  o.sample_rate = 500;
  o.q_noise_std[0] = 1e-6;
  EXPECT_NO_THROW(check_experiment(sim::Scenario{}, o, "experiment"));
}

// The estimators' view: the angle at the cell centre and the torque acting on each interval.
TEST(Chain, AlignToAppliedTorqueShiftsADelayedCommandAndCentresAFloorReading) {
  Dataset d;
  for (int k = 0; k < 5; ++k) {
    d.t.push_back(1e-3 * k);
    d.q.push_back(Vec2(0.1 * k, -0.2 * k));
    d.tau.push_back(Vec2(1.0 + k, 2.0 + k));
  }
  MeasurementChain chain{1e-3, 1, 0.01, control::EncoderRounding::floor, TorqueSignal::command};
  const Dataset a = align_to_applied_torque(d, chain);
  ASSERT_EQ(a.size(), 4u);
  for (std::size_t j = 0; j < 4; ++j) {
    EXPECT_EQ(a.t[j], d.t[j + 1]);
    EXPECT_EQ(a.q[j], d.q[j + 1] + Vec2::Constant(0.005));
    EXPECT_EQ(a.tau[j], d.tau[j]);  // u_(j-1) acts on [t_j, t_(j+1))
  }
  chain.rounding = control::EncoderRounding::round;
  chain.torque = TorqueSignal::applied;  // a torque sensor: already the applied torque
  EXPECT_EQ(align_to_applied_torque(d, chain), d);
  chain.torque = TorqueSignal::command;
  chain.delay_samples = 0;
  EXPECT_EQ(align_to_applied_torque(d, chain), d);
}

TEST(Experiment, OutliersOccurAtTheDeclaredRateAndSize) {
  ExperimentOptions o;
  o.tau_noise_std = Vec2::Constant(1e-6);
  o.outlier_fraction = 0.01;
  o.outlier_scale = 20.0;
  const Experiment ex = simulate_experiment(sim::Scenario{}, sim::SimOptions{}, o);
  ASSERT_TRUE(ex.summary.ok());
  const double n = 2.0 * ex.measured.size();
  double outliers = 0;
  for (std::size_t k = 0; k < ex.measured.size(); ++k)
    for (int j = 0; j < 2; ++j)
      outliers += std::abs(ex.measured.tau[k][j] - ex.truth.tau[k][j]) > 10.0 * o.tau_noise_std[j];  // 10 sigma
  const double p = o.outlier_fraction, sigma = std::sqrt(n * p * (1 - p));
  EXPECT_NEAR(outliers, n * p, 4.0 * sigma);
}

TEST(Experiment, FailedSimulationIsReportedNotThrown) {
  sim::SimOptions so;
  so.max_steps = 3;
  const Experiment ex = simulate_experiment(sim::Scenario{}, so, ExperimentOptions{});
  EXPECT_EQ(ex.summary.status, sim::Status::max_steps);
  EXPECT_EQ(ex.measured.size(), 0u);
}

TEST(Experiment, EveryValidationRuleNamesTheField) {
  const auto expect_field = [](ExperimentOptions o, const std::string& field) {
    try {
      o.validate("experiment");
      ADD_FAILURE() << field << ": nothing thrown";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("experiment: " + field + " = "), std::string::npos) << e.what();
    }
  };
  ExperimentOptions o;
  EXPECT_NO_THROW(o.validate("experiment"));
  o.sample_rate = 0;
  expect_field(o, "sample_rate");
  o = {};
  o.q_noise_std[1] = -1;
  expect_field(o, "q2_noise_std");
  o = {};
  o.tau_noise_std[0] = std::nan("");
  expect_field(o, "tau1_noise_std");
  o = {};
  o.encoder_resolution = -1;
  expect_field(o, "encoder_resolution");
  o = {};
  o.outlier_fraction = 0.7;
  expect_field(o, "outlier_fraction");
  o = {};
  o.outlier_scale = -2;
  expect_field(o, "outlier_scale");
}

}  // namespace
}  // namespace flgrip::ident


namespace flgrip::ident {
namespace {

// End to end: a noise-free simulated experiment with the true velocities and accelerations gives
// back the plant's masses, lengths and payload (the controller's nominal model knows none of it).
TEST(Experiment, NoiseFreeExperimentIdentifiesThePlant) {
  sim::Scenario sc;
  sc.plant.m1 = 0.0091;
  sc.plant.l1 = 0.061;
  sc.plant.m2 = 0.0048;
  sc.plant.l2 = 0.040;
  sc.plant.payload_mass = 0.0007;
  sc.controller.model = model::Parameters{};
  const Experiment ex = simulate_experiment(sc, sim::SimOptions{}, ExperimentOptions{});
  ASSERT_TRUE(ex.summary.ok());
  FitData data{ex.truth.q, ex.truth.dq, ex.truth.ddq, ex.truth.tau};
  Unknowns unknowns;
  unknowns.payload = true;
  model::Parameters start;  // the paper's values, with a guess for the payload
  start.payload_mass = 0.001;
  const NlsResult r = nonlinear_least_squares(data, start, unknowns, NoiseModel{}, NlsOptions{});
  ASSERT_TRUE(r.converged) << r.termination;
  EXPECT_NEAR(r.parameters.m1, sc.plant.m1, 1e-6 * sc.plant.m1);
  EXPECT_NEAR(r.parameters.l1, sc.plant.l1, 1e-6 * sc.plant.l1);
  EXPECT_NEAR(r.parameters.m2, sc.plant.m2, 1e-6 * sc.plant.m2);
  EXPECT_NEAR(r.parameters.l2, sc.plant.l2, 1e-6 * sc.plant.l2);
  EXPECT_NEAR(r.parameters.payload_mass, sc.plant.payload_mass, 1e-6 * sc.plant.payload_mass);
}

}  // namespace
}  // namespace flgrip::ident
