// Tests of src/control: feedback linearization + PD / computed torque (paper eq. 26-29),
// saturation with conditional integration, and the digital implementation.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "flgrip/control/controller.hpp"
#include "flgrip/model/dynamics.hpp"
#include "test_support.hpp"

namespace flgrip {
namespace {

using control::Command;
using control::ControlLaw;
using control::Controller;
using control::ControllerOptions;
using control::DigitalState;
using control::Gains;
using control::VelocityEstimate;
using model::Trig;
using test::Draws;
using trajectory::Reference;

constexpr std::uint64_t kSeed = 4242;
constexpr int kRandomStates = 1000;
constexpr double kTolRoundoff = 1e-12;
// The paper prints omega0 = 9.3731 and Kp = 87.8555; 9.3731^2 = 87.85500, so its Kp was computed
// from an unrounded omega0 (~9.37313). Rounding omega0 to 4 decimals moves Kp = omega0^2 by up to
// 2 omega0 * 5e-5 = 9.4e-4 and Kd = 2 zeta omega0 by up to 1e-4; Kd = 18.4000 is itself rounded
// (2 * 0.9815 * 9.3731 = 18.39939).
constexpr double kTolPaperKp = 1e-3;
constexpr double kTolPaperKd = 1e-3;

struct RandomInput {
  Vec2 q, dq, e, de, xi;
  Reference ref;
};

RandomInput random_input(Draws& d) {
  RandomInput in;
  in.q = d.angles();
  in.dq = d.uniform2(-3.0, 3.0);
  in.e = d.uniform2(-0.2, 0.2);
  in.de = d.uniform2(-1.0, 1.0);
  in.xi = d.uniform2(-0.05, 0.05);
  in.ref.q = in.q + in.e;
  in.ref.dq = in.dq + in.de;
  in.ref.ddq = d.uniform2(-2.0, 2.0);
  return in;
}

ControllerOptions exact_model_options(ControlLaw law) {
  ControllerOptions o;
  o.law = law;
  o.model = test::loaded_parameters();  // payload and friction: every model term is exercised
  o.gains.kp = Vec2(87.0, 120.0);
  o.gains.kd = Vec2(18.0, 25.0);
  o.gains.ki = Vec2(3.0, 5.0);
  return o;
}

// ---- gains --------------------------------------------------------------------------------------

TEST(Gains, FromDampingMatchesPaperEquation29AndPrintedValues) {
  const double zeta = 0.9815, omega0 = 9.3731;
  const Gains g = Gains::from_damping(Vec2(zeta, zeta), Vec2(omega0, omega0));
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(g.kp[i], omega0 * omega0, kTolRoundoff * 100);
    EXPECT_NEAR(g.kd[i], 2.0 * zeta * omega0, kTolRoundoff * 20);
    EXPECT_NEAR(g.kp[i], 87.8555, kTolPaperKp);  // paper section 4, printed value
    EXPECT_NEAR(g.kd[i], 18.4000, kTolPaperKd);
    EXPECT_EQ(g.ki[i], 0.0);
  }
  // Per-joint values are independent.
  const Gains h = Gains::from_damping(Vec2(0.5, 2.0), Vec2(3.0, 7.0));
  EXPECT_EQ(h.kp, Vec2(9.0, 49.0));
  EXPECT_EQ(h.kd, Vec2(3.0, 28.0));
  // The defaults are the paper's gains.
  const Gains defaults;
  EXPECT_EQ(defaults.kp, g.kp);
  EXPECT_EQ(defaults.kd, g.kd);
}

// ---- the feedback-linearization identity (paper eq. 27) ----------------------------------------

// 1000 random states per law, plant == model with payload and friction: the plant's forward
// dynamics under the controller's torque is exactly the commanded acceleration z.
TEST(Controller, FeedbackLinearizationMakesPlantAccelerationEqualCommand) {
  for (const ControlLaw law : {ControlLaw::fl_pd, ControlLaw::computed_torque}) {
    SCOPED_TRACE(std::string(control::to_string(law)));
    const ControllerOptions o = exact_model_options(law);
    const Controller c(o);
    const model::Model plant(o.model);
    Draws draws(kSeed, static_cast<std::uint64_t>(law));
    for (int n = 0; n < kRandomStates; ++n) {
      const RandomInput in = random_input(draws);
      const Trig t = Trig::of(in.q);
      const Command cmd = c.evaluate(t, in.dq, in.e, in.de, in.xi, in.ref.ddq);
      EXPECT_EQ(cmd.tau, cmd.tau_unsat);  // no saturation configured
      Vec2 z = o.gains.kp.cwiseProduct(in.e) + o.gains.kd.cwiseProduct(in.de) +
               o.gains.ki.cwiseProduct(in.xi);
      if (law == ControlLaw::computed_torque) z += in.ref.ddq;
      const Vec2 ddq = plant.forward_dynamics(t, in.dq, cmd.tau);
      // Rounding scale: the passive acceleration that the torque cancels.
      const double scale = z.norm() + plant.forward_dynamics(t, in.dq, Vec2::Zero()).norm();
      EXPECT_LE((ddq - z).norm(), kTolRoundoff * scale) << "n = " << n;
    }
  }
}

TEST(Controller, NoneLawGivesZeroTorque) {
  ControllerOptions o = exact_model_options(ControlLaw::none);
  const Controller c(o);
  Draws draws(kSeed, 7);
  for (int n = 0; n < 100; ++n) {  // 100 random states
    const RandomInput in = random_input(draws);
    const Command cmd = c.evaluate(Trig::of(in.q), in.dq, in.e, in.de, in.xi, in.ref.ddq);
    EXPECT_EQ(cmd.tau, Vec2::Zero());
    EXPECT_EQ(cmd.tau_unsat, Vec2::Zero());
  }
}

// 1000 random states with limits below the typical torque: tau = clamp(tau_unsat, +-tau_max),
// and tau_unsat = inverse dynamics of the controller's model at the commanded acceleration.
TEST(Controller, SaturationClampsEachJointAndReportsUnsaturatedTorque) {
  ControllerOptions o = exact_model_options(ControlLaw::fl_pd);
  o.tau_max = Vec2(3e-3, 4e-4);
  const Controller c(o);
  const model::Model m(o.model);
  Draws draws(kSeed, 8);
  int clipped_high[2] = {0, 0}, clipped_low[2] = {0, 0}, free_[2] = {0, 0};
  for (int n = 0; n < kRandomStates; ++n) {
    const RandomInput in = random_input(draws);
    const Trig t = Trig::of(in.q);
    const Command cmd = c.evaluate(t, in.dq, in.e, in.de, in.xi, in.ref.ddq);
    const Vec2 z = o.gains.kp.cwiseProduct(in.e) + o.gains.kd.cwiseProduct(in.de) +
                   o.gains.ki.cwiseProduct(in.xi);
    const Vec2 tau_id = m.inverse_dynamics(t, in.dq, z);
    for (int i = 0; i < 2; ++i) {
      EXPECT_NEAR(cmd.tau_unsat[i], tau_id[i], kTolRoundoff * (std::abs(tau_id[i]) + 1e-2));
      const double lim = o.tau_max[i];
      if (cmd.tau_unsat[i] > lim) {
        EXPECT_EQ(cmd.tau[i], lim);
        ++clipped_high[i];
      } else if (cmd.tau_unsat[i] < -lim) {
        EXPECT_EQ(cmd.tau[i], -lim);
        ++clipped_low[i];
      } else {
        EXPECT_EQ(cmd.tau[i], cmd.tau_unsat[i]);
        ++free_[i];
      }
    }
  }
  for (int i = 0; i < 2; ++i) {  // the draw covers all three regimes on both joints
    EXPECT_GT(clipped_high[i], 0) << "joint " << i + 1;
    EXPECT_GT(clipped_low[i], 0) << "joint " << i + 1;
    EXPECT_GT(free_[i], 0) << "joint " << i + 1;
  }
}

// Conditional integration: the integral of a saturated joint is frozen only while e has the
// sign of tau_unsat (more error would push further into saturation); otherwise its rate is e.
TEST(Controller, IntegralRateFreezesOnlyJointsPushedFurtherIntoSaturation) {
  const Controller c(exact_model_options(ControlLaw::fl_pd));
  const auto rate = [&](Vec2 e, Vec2 tau, Vec2 tau_unsat) {
    Command cmd;
    cmd.tau = tau;
    cmd.tau_unsat = tau_unsat;
    return c.integral_rate(e, cmd);
  };
  // Not saturated: rate = e, whatever the signs.
  EXPECT_EQ(rate(Vec2(0.1, -0.2), Vec2(1, -1), Vec2(1, -1)), Vec2(0.1, -0.2));
  // Saturated high / low with e pushing further in: frozen.
  EXPECT_EQ(rate(Vec2(0.1, -0.2), Vec2(1, -1), Vec2(2, -3)), Vec2(0.0, 0.0));
  // Saturated with e pulling back out: keeps integrating.
  EXPECT_EQ(rate(Vec2(-0.1, 0.2), Vec2(1, -1), Vec2(2, -3)), Vec2(-0.1, 0.2));
  // Mixed: joint 1 frozen, joint 2 not saturated.
  EXPECT_EQ(rate(Vec2(0.1, 0.2), Vec2(1, 0.5), Vec2(2, 0.5)), Vec2(0.0, 0.2));
  // Through evaluate(): a large positive error saturates high and freezes.
  ControllerOptions o = exact_model_options(ControlLaw::fl_pd);
  o.tau_max = Vec2(1e-4, 1e-4);
  o.model.g = 0.0;  // the sign of tau then follows M z with z = Kp e
  const Controller sat(o);
  const Vec2 e(0.5, 0.0);
  const Command cmd = sat.evaluate(Trig::of(Vec2(0.3, 0.4)), Vec2::Zero(), e, Vec2::Zero(),
                                   Vec2::Zero(), Vec2::Zero());
  ASSERT_GT(cmd.tau_unsat[0], o.tau_max[0]);
  EXPECT_EQ(sat.integral_rate(e, cmd)[0], 0.0);
  EXPECT_EQ(sat.integral_rate(Vec2(-0.5, 0.0), cmd)[0], -0.5);
}

// ---- digital implementation ---------------------------------------------------------------------

ControllerOptions digital_options() {
  ControllerOptions o = exact_model_options(ControlLaw::fl_pd);
  o.digital.sample_period = 1e-3;
  return o;
}

// 1000 random states: with resolution r the controller acts on r * round(q / r).
TEST(DigitalController, EncoderQuantizationRoundsAnglesToTheResolution) {
  ControllerOptions o = digital_options();
  o.digital.encoder_resolution = 2.0 * kPi / 4096.0;  // a 12-bit encoder
  o.digital.velocity = VelocityEstimate::state;
  const double r = o.digital.encoder_resolution;
  const Controller c(o);
  Draws draws(kSeed, 9);
  int differs_from_exact = 0;
  for (int n = 0; n < kRandomStates; ++n) {
    const RandomInput in = random_input(draws);
    DigitalState s;
    const Command cmd = c.sample(s, 0, in.q, in.dq, in.ref);
    const Vec2 q_quant(r * std::round(in.q[0] / r), r * std::round(in.q[1] / r));
    ASSERT_LE((q_quant - in.q).cwiseAbs().maxCoeff(), 0.5 * r * (1 + 1e-12));
    const Command expected = c.evaluate(Trig::of(q_quant), in.dq, in.ref.q - q_quant,
                                        in.ref.dq - in.dq, Vec2::Zero(), in.ref.ddq);
    EXPECT_EQ(cmd.tau, expected.tau) << "n = " << n;
    const Command exact = c.evaluate(Trig::of(in.q), in.dq, in.ref.q - in.q, in.ref.dq - in.dq,
                                     Vec2::Zero(), in.ref.ddq);
    differs_from_exact += cmd.tau != exact.tau;
  }
  EXPECT_GT(differs_from_exact, kRandomStates / 2);  // quantization does change the torque
}

// A floor encoder with a grid offset o reads r floor(q / r + o): the reading lies within one count
// below q + o r, and the controller acts on that reading (left in the state).
TEST(DigitalController, FloorEncoderWithAGridOffsetReadsTheLowerEdgeOfItsCount) {
  ControllerOptions o = digital_options();
  o.digital.encoder_resolution = 2.0 * kPi / 4096.0;
  o.digital.encoder_rounding = flgrip::control::EncoderRounding::floor;
  o.digital.encoder_offset = Vec2(0.3, -0.35);
  o.digital.velocity = VelocityEstimate::state;
  const double r = o.digital.encoder_resolution;
  const Controller c(o);
  Draws draws(kSeed, 10);
  for (int n = 0; n < kRandomStates; ++n) {
    const RandomInput in = random_input(draws);
    DigitalState s;
    const Command cmd = c.sample(s, 0, in.q, in.dq, in.ref);
    for (int j = 0; j < 2; ++j) {
      const double shifted = in.q[j] + o.digital.encoder_offset[j] * r;  // q + o r
      ASSERT_EQ(s.q_meas[j], r * std::floor(in.q[j] / r + o.digital.encoder_offset[j])) << n;
      ASSERT_LE(s.q_meas[j], shifted * (1 + 1e-15) + 1e-15) << n;
      ASSERT_GT(s.q_meas[j], shifted - r * (1 + 1e-12)) << n;
    }
    const Command expected = c.evaluate(Trig::of(s.q_meas), in.dq, in.ref.q - s.q_meas, in.ref.dq - in.dq,
                                        Vec2::Zero(), in.ref.ddq);
    EXPECT_EQ(cmd.tau, expected.tau) << n;
    EXPECT_EQ(s.computed.tau, cmd.tau) << n;
  }
}

// The actuator's error: what acts over [t_k, t_(k+1)) is the held command (this sample's, or the
// previous one's under the delay) plus a seeded draw of the declared std; the command computed is
// untouched, so a log of commands is exact.
TEST(DigitalController, ActuatorNoiseIsAddedToTheHeldCommandNotToTheComputedOne) {
  for (const int delay : {0, 1}) {
    ControllerOptions o = digital_options();
    o.digital.delay_samples = delay;
    o.digital.actuator_noise_std = Vec2(2e-5, 5e-6);
    o.digital.noise_seed = 11;
    ControllerOptions exact = o;
    exact.digital.actuator_noise_std = Vec2::Zero();
    const Controller noisy(o), clean(exact);
    Draws draws(kSeed, 11);
    DigitalState sn, sc;
    Vec2 previous = Vec2::Zero();
    double sum[2] = {0, 0}, sum_sq[2] = {0, 0};
    const int n = 20000;
    for (int k = 0; k < n; ++k) {
      const RandomInput in = random_input(draws);
      const Command applied = noisy.sample(sn, static_cast<std::uint64_t>(k), in.q, in.dq, in.ref);
      const Command reference = clean.sample(sc, static_cast<std::uint64_t>(k), in.q, in.dq, in.ref);
      ASSERT_EQ(sn.computed.tau, sc.computed.tau) << k;  // the command is exact
      if (k > 0 || delay == 0) {
        const Vec2 held = delay == 0 ? sc.computed.tau : previous;
        ASSERT_EQ(reference.tau, held) << k;
      }
      previous = sc.computed.tau;
      for (int j = 0; j < 2; ++j) {
        const double w = applied.tau[j] - reference.tau[j];
        sum[j] += w;
        sum_sq[j] += w * w;
      }
    }
    for (int j = 0; j < 2; ++j) {
      const double sigma = o.digital.actuator_noise_std[j];
      EXPECT_NEAR(sum[j] / n, 0.0, 4.0 * sigma / std::sqrt(n)) << j;
      EXPECT_NEAR(std::sqrt(sum_sq[j] / n), sigma, 0.03 * sigma) << j;  // 4 std of the std estimate
    }
  }
}

// The difference estimate is (q_k - q_{k-1}) / Ts, and zero at the first sample (rest before it).
TEST(DigitalController, DifferenceVelocityIsBackwardDifferenceOfMeasuredAngles) {
  const ControllerOptions o = digital_options();
  const Controller c(o);
  const double Ts = o.digital.sample_period;
  Draws draws(kSeed, 10);
  DigitalState s;
  Vec2 q_prev = Vec2::Zero();
  Vec2 xi = Vec2::Zero();
  for (int k = 0; k < 50; ++k) {  // 50 consecutive samples
    const RandomInput in = random_input(draws);
    const Vec2 dq_meas = k == 0 ? Vec2::Zero() : Vec2((in.q - q_prev) / Ts);
    const Vec2 e = in.ref.q - in.q;
    const Command expected =
        c.evaluate(Trig::of(in.q), dq_meas, e, in.ref.dq - dq_meas, xi, in.ref.ddq);
    const Command got = c.sample(s, static_cast<std::uint64_t>(k), in.q, in.dq, in.ref);
    EXPECT_EQ(got.tau, expected.tau) << "k = " << k;
    xi += Ts * c.integral_rate(e, expected);  // forward-Euler integral, as documented
    q_prev = in.q;
  }
}

// With delay_samples = 1 the torque returned at sample k >= 1 is the one a delay-free controller
// returned at sample k - 1. (What is applied over the first interval, before any computed torque
// is available, is a convention of the implementation and is not asserted here.) 100 samples.
TEST(DigitalController, OneSampleDelayReturnsThePreviousSamplesTorque) {
  ControllerOptions now_options = digital_options();
  ControllerOptions late_options = now_options;
  late_options.digital.delay_samples = 1;
  const Controller now_c(now_options), late_c(late_options);
  DigitalState now_s, late_s;
  Draws draws(kSeed, 11);
  std::vector<Vec2> now_tau;
  for (int k = 0; k < 100; ++k) {
    const RandomInput in = random_input(draws);
    const auto kk = static_cast<std::uint64_t>(k);
    now_tau.push_back(now_c.sample(now_s, kk, in.q, in.dq, in.ref).tau);
    const Vec2 late_tau = late_c.sample(late_s, kk, in.q, in.dq, in.ref).tau;
    if (k == 0) continue;
    EXPECT_EQ(late_tau, now_tau[k - 1]) << "k = " << k;
    EXPECT_NE(late_tau, now_tau[k]);
  }
}

// Fixed input, 20 samples: the same seed gives the same torques, another seed different ones.
TEST(DigitalController, MeasurementNoiseIsReproducibleFromItsSeed) {
  ControllerOptions o = digital_options();
  o.digital.noise_std = 1e-4;
  o.digital.noise_seed = 17;
  ControllerOptions other = o;
  other.digital.noise_seed = 18;
  ControllerOptions quiet = o;
  quiet.digital.noise_std = 0.0;
  const Controller a1(o), a2(o), b(other), q0(quiet);
  DigitalState s1, s2, sb, s0;
  Draws draws(kSeed, 12);
  const RandomInput in = random_input(draws);
  for (std::uint64_t k = 0; k < 20; ++k) {
    const Vec2 t1 = a1.sample(s1, k, in.q, in.dq, in.ref).tau;
    const Vec2 t2 = a2.sample(s2, k, in.q, in.dq, in.ref).tau;
    const Vec2 tb = b.sample(sb, k, in.q, in.dq, in.ref).tau;
    const Vec2 t0 = q0.sample(s0, k, in.q, in.dq, in.ref).tau;
    EXPECT_EQ(t1, t2) << "k = " << k;
    EXPECT_NE(t1, tb) << "k = " << k;
    EXPECT_NE(t1, t0) << "k = " << k;
  }
}

// 20000 samples: the noise added to each measured angle is recovered exactly from the torque
// (gains zero, dq = 0, so tau = G^(q_meas); at q = (pi/2, 0), G1 - G2 = -g p4 sin(n1) and
// G2 = -g p5 sin(n1 + n2)). Its empirical mean, std and cross-correlation match N(0, std^2)
// within 5 standard errors.
TEST(DigitalController, MeasurementNoiseHasTheConfiguredStandardDeviation) {
  ControllerOptions o = digital_options();
  o.gains = Gains{Vec2::Zero(), Vec2::Zero(), Vec2::Zero()};
  o.model = model::Parameters{};  // no friction, no payload
  o.digital.velocity = VelocityEstimate::state;
  o.digital.noise_std = 1e-4;
  o.digital.noise_seed = 99;
  const Controller c(o);
  const model::LumpedVector pi = model::lumped_parameters(o.model);
  const double g = o.model.g, p4 = pi[3], p5 = pi[4];
  const Vec2 q(kPi / 2, 0.0);
  Reference ref{q, Vec2::Zero(), Vec2::Zero()};
  constexpr int kSamples = 20000;
  DigitalState s;
  double sum[2] = {0, 0}, sum2[2] = {0, 0}, cross = 0;
  for (int k = 0; k < kSamples; ++k) {
    const Vec2 tau = c.sample(s, static_cast<std::uint64_t>(k), q, Vec2::Zero(), ref).tau;
    const double n1 = -std::asin((tau[0] - tau[1]) / (g * p4));
    const double n2 = -std::asin(tau[1] / (g * p5)) - n1;
    const double n[2] = {n1, n2};
    for (int i = 0; i < 2; ++i) {
      sum[i] += n[i];
      sum2[i] += n[i] * n[i];
    }
    cross += n1 * n2;
  }
  const double sigma = o.digital.noise_std, N = kSamples;
  for (int i = 0; i < 2; ++i) {
    const double mean = sum[i] / N;
    const double sd = std::sqrt(sum2[i] / N - mean * mean);
    EXPECT_NEAR(mean, 0.0, 5.0 * sigma / std::sqrt(N)) << "joint " << i + 1;
    EXPECT_NEAR(sd, sigma, 5.0 * sigma / std::sqrt(2.0 * N)) << "joint " << i + 1;
  }
  EXPECT_NEAR(cross / N / (sigma * sigma), 0.0, 5.0 / std::sqrt(N));
}

// ---- parsing and validation ---------------------------------------------------------------------

TEST(Controller, LawAndVelocityNamesRoundTrip) {
  for (const ControlLaw law : {ControlLaw::none, ControlLaw::fl_pd, ControlLaw::computed_torque})
    EXPECT_EQ(control::parse_control_law(control::to_string(law), "x"), law);
  for (const VelocityEstimate v : {VelocityEstimate::state, VelocityEstimate::difference})
    EXPECT_EQ(control::parse_velocity_estimate(control::to_string(v), "x"), v);
  test::expect_input_error([] { control::parse_control_law("pid", "config.ini"); }, "law",
                           "config.ini");
  test::expect_input_error([] { control::parse_velocity_estimate("kalman", "cli"); }, "velocity",
                           "cli");
}

TEST(ControllerOptions, DefaultsAreValid) {
  EXPECT_NO_THROW(ControllerOptions{}.validate("controller"));
  ControllerOptions digital = digital_options();
  digital.digital.delay_samples = 1;
  digital.digital.encoder_resolution = 1e-4;
  digital.digital.noise_std = 1e-5;
  EXPECT_NO_THROW(digital.validate("controller"));
}

TEST(ControllerOptions, EveryValidationRuleThrowsNamingTheField) {
  struct Case {
    const char* field;
    void (*mutate)(ControllerOptions&);
  };
  const Case cases[] = {
      {"kp1", [](ControllerOptions& o) { o.gains.kp[0] = -1.0; }},
      {"kp2", [](ControllerOptions& o) { o.gains.kp[1] = test::kNaN; }},
      {"kd1", [](ControllerOptions& o) { o.gains.kd[0] = kInf; }},
      {"kd2", [](ControllerOptions& o) { o.gains.kd[1] = -0.5; }},
      {"ki1", [](ControllerOptions& o) { o.gains.ki[0] = -1.0; }},
      {"ki2", [](ControllerOptions& o) { o.gains.ki[1] = test::kNaN; }},
      {"tau_max1", [](ControllerOptions& o) { o.tau_max[0] = 0.0; }},
      {"tau_max1", [](ControllerOptions& o) { o.tau_max[0] = -kInf; }},
      {"tau_max2", [](ControllerOptions& o) { o.tau_max[1] = test::kNaN; }},
      {"tau_max2", [](ControllerOptions& o) { o.tau_max[1] = -1e-3; }},
      {"sample_period", [](ControllerOptions& o) { o.digital.sample_period = -1e-3; }},
      {"sample_period", [](ControllerOptions& o) { o.digital.sample_period = test::kNaN; }},
      {"sample_period", [](ControllerOptions& o) { o.digital.sample_period = kInf; }},
      {"delay_samples", [](ControllerOptions& o) { o.digital.delay_samples = 2; }},
      {"delay_samples", [](ControllerOptions& o) { o.digital.delay_samples = -1; }},
      {"delay_samples", [](ControllerOptions& o) {  // needs a sampled controller
         o.digital.sample_period = 0.0;
         o.digital.delay_samples = 1;
       }},
      {"encoder_resolution", [](ControllerOptions& o) { o.digital.encoder_resolution = -1e-4; }},
      {"encoder_resolution", [](ControllerOptions& o) { o.digital.encoder_resolution = test::kNaN; }},
      {"encoder_resolution", [](ControllerOptions& o) {
         o.digital.sample_period = 0.0;
         o.digital.encoder_resolution = 1e-4;
       }},
      {"encoder_offset1", [](ControllerOptions& o) { o.digital.encoder_offset[0] = 0.5; }},
      {"encoder_offset2", [](ControllerOptions& o) { o.digital.encoder_offset[1] = -0.6; }},
      {"actuator_noise_std1", [](ControllerOptions& o) { o.digital.actuator_noise_std[0] = -1e-5; }},
      {"actuator_noise_std2", [](ControllerOptions& o) {
         o.digital.sample_period = 0.0;
         o.digital.actuator_noise_std[1] = 1e-5;
       }},
      {"noise_std", [](ControllerOptions& o) { o.digital.noise_std = -1e-5; }},
      {"noise_std", [](ControllerOptions& o) { o.digital.noise_std = kInf; }},
      {"noise_std", [](ControllerOptions& o) {
         o.digital.sample_period = 0.0;
         o.digital.noise_std = 1e-5;
       }},
      {"m1", [](ControllerOptions& o) { o.model.m1 = 0.0; }},
      {"l2", [](ControllerOptions& o) { o.model.l2 = -0.04; }},
      {"viscous2", [](ControllerOptions& o) { o.model.viscous[1] = -1.0; }},
      {"payload_mass", [](ControllerOptions& o) { o.model.payload_mass = test::kNaN; }},
  };
  int index = 0;
  for (const Case& c : cases) {
    SCOPED_TRACE("case " + std::to_string(index++) + ": " + c.field);
    ControllerOptions o;
    o.digital.sample_period = 1e-3;  // valid base with a sampled controller
    ASSERT_NO_THROW(o.validate("controller"));
    c.mutate(o);
    const bool model_field = std::string(c.field) == "m1" || std::string(c.field) == "l2" ||
                             std::string(c.field) == "viscous2" ||
                             std::string(c.field) == "payload_mass";
    const std::string message = test::expect_input_error([&] { o.validate("controller"); }, c.field,
                                                         "controller");
    // Errors in the controller's plant model say so (the exact suffix, "_model", is the CLI's
    // section name).
    EXPECT_EQ(message.find("model") != std::string::npos, model_field) << message;
  }
}

}  // namespace
}  // namespace flgrip
