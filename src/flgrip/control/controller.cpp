#include "flgrip/control/controller.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "flgrip/core/error.hpp"
#include "flgrip/core/random.hpp"

namespace flgrip::control {

std::string_view to_string(ControlLaw law) { return enum_name(kControlLawNames, law); }

ControlLaw parse_control_law(std::string_view text, std::string_view where) {
  return parse_enum(kControlLawNames, text, where, "law");
}

std::string_view to_string(VelocityEstimate v) { return enum_name(kVelocityEstimateNames, v); }

VelocityEstimate parse_velocity_estimate(std::string_view text, std::string_view where) {
  return parse_enum(kVelocityEstimateNames, text, where, "velocity");
}

std::string_view to_string(EncoderRounding r) { return enum_name(kEncoderRoundingNames, r); }

EncoderRounding parse_encoder_rounding(std::string_view text, std::string_view where) {
  return parse_enum(kEncoderRoundingNames, text, where, "encoder_rounding");
}

Gains Gains::from_damping(const Vec2& zeta, const Vec2& omega0) {
  Gains g;
  g.kp = omega0.cwiseProduct(omega0);
  g.kd = 2.0 * zeta.cwiseProduct(omega0);
  return g;
}

void ControllerOptions::validate(std::string_view where) const {
  for (int i = 0; i < 2; ++i) {
    const std::string n = std::to_string(i + 1);
    require(std::isfinite(gains.kp[i]) && gains.kp[i] >= 0.0, where, "kp" + n, gains.kp[i],
            "must be a finite number >= 0 [1/s^2]");
    require(std::isfinite(gains.kd[i]) && gains.kd[i] >= 0.0, where, "kd" + n, gains.kd[i],
            "must be a finite number >= 0 [1/s]");
    require(std::isfinite(gains.ki[i]) && gains.ki[i] >= 0.0, where, "ki" + n, gains.ki[i],
            "must be a finite number >= 0 [1/s^3]");
    require(!std::isnan(tau_max[i]) && tau_max[i] > 0.0, where, "tau_max" + n, tau_max[i],
            "must be > 0 N m (inf for no limit)");
  }
  const DigitalOptions& d = digital;
  require(std::isfinite(d.sample_period) && d.sample_period >= 0.0, where, "sample_period",
          d.sample_period, "must be a finite number >= 0 s (0 = continuous)");
  require(d.delay_samples == 0 || d.delay_samples == 1, where, "delay_samples", d.delay_samples,
          "must be 0 or 1");
  require(d.delay_samples == 0 || d.enabled(), where, "delay_samples", d.delay_samples,
          "needs sample_period > 0");
  require(std::isfinite(d.encoder_resolution) && d.encoder_resolution >= 0.0, where,
          "encoder_resolution", d.encoder_resolution, "must be a finite number >= 0");
  require(d.encoder_resolution == 0.0 || d.enabled(), where, "encoder_resolution",
          d.encoder_resolution, "needs sample_period > 0");
  for (int i = 0; i < 2; ++i) {
    const std::string n = std::to_string(i + 1);
    require(std::isfinite(d.encoder_offset[i]) && d.encoder_offset[i] >= -0.5 && d.encoder_offset[i] < 0.5, where,
            "encoder_offset" + n, d.encoder_offset[i], "must be in [-0.5, 0.5) counts");
    require(std::isfinite(d.actuator_noise_std[i]) && d.actuator_noise_std[i] >= 0.0, where,
            "actuator_noise_std" + n, d.actuator_noise_std[i], "must be a finite number >= 0 N m");
    require(d.actuator_noise_std[i] == 0.0 || d.enabled(), where, "actuator_noise_std" + n,
            d.actuator_noise_std[i], "needs sample_period > 0");
  }
  require(std::isfinite(d.noise_std) && d.noise_std >= 0.0, where, "noise_std", d.noise_std,
          "must be a finite number >= 0");
  require(d.noise_std == 0.0 || d.enabled(), where, "noise_std", d.noise_std,
          "needs sample_period > 0");
  model.validate(std::string(where) + "_model");
}

Controller::Controller(const ControllerOptions& options)
    : options_(options), model_(options.model) {}



Command Controller::sample(DigitalState& s, std::uint64_t k, const Vec2& q, const Vec2& dq,
                           const trajectory::Reference& ref) const {
  const DigitalOptions& d = options_.digital;
  Vec2 q_meas = q;
  if (d.noise_std > 0.0) {
    const CounterRng rng(d.noise_seed, /*stream=*/0);
    q_meas += d.noise_std * Vec2(rng.normal(2 * k), rng.normal(2 * k + 1));
  }
  if (d.encoder_resolution > 0.0) {
    const double r = d.encoder_resolution;
    for (int j = 0; j < 2; ++j) {
      const double c = q_meas[j] / r + d.encoder_offset[j];
      q_meas[j] = r * (d.encoder_rounding == EncoderRounding::floor ? std::floor(c) : std::round(c));
    }
  }
  s.q_meas = q_meas;
  if (!s.started) s.q_meas_prev = q_meas;  // at rest before the first sample
  const Vec2 dq_meas =
      d.velocity == VelocityEstimate::state ? dq : Vec2((q_meas - s.q_meas_prev) / d.sample_period);
  s.q_meas_prev = q_meas;

  const Vec2 e = ref.q - q_meas, de = ref.dq - dq_meas;
  const Command now = evaluate(model::Trig::of(q_meas), dq_meas, e, de, s.integral, ref.ddq);
  if (has_integral()) s.integral += d.sample_period * integral_rate(e, now);
  s.computed = now;
  const auto with_actuator_error = [&](Command c) {
    if (d.actuator_noise_std[0] > 0.0 || d.actuator_noise_std[1] > 0.0) {
      const CounterRng rng(d.noise_seed, /*stream=*/1);
      const Vec2 w = d.actuator_noise_std.cwiseProduct(Vec2(rng.normal(2 * k), rng.normal(2 * k + 1)));
      c.tau += w;
      c.tau_unsat += w;
    }
    return c;
  };
  if (d.delay_samples == 0) {
    s.started = true;
    return with_actuator_error(now);
  }
  // One-sample delay: apply what was computed at the previous sample. Before t = 0 the gripper
  // rested at the start pose under a controller holding it there (reference at rest: no
  // velocity or acceleration feedforward), which is what the first interval applies.
  const Command applied =
      s.started ? s.pending
                : evaluate(model::Trig::of(q_meas), dq_meas, e, -dq_meas, Vec2::Zero(), Vec2::Zero());
  s.pending = now;
  s.started = true;
  return with_actuator_error(applied);
}

}  // namespace flgrip::control
