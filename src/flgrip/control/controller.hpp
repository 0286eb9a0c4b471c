#pragma once
// Feedback linearization + PD (paper eq. 26-29) and computed torque, acting on the controller's
// own model of the gripper (the "hats"), which the simulator keeps separate from the plant.
//   tau = M^(q) z + C^(q, dq) dq + G^(q) + F^(dq)
//   fl-pd:            z = Kp e + Kd de + Ki xi          (the paper: no acceleration feedforward)
//   computed-torque:  z = ddq_d + Kp e + Kd de + Ki xi
// with e = q_d - q, de = dq_d - dq and xi = integral of e. Optional per-joint saturation, and an
// optional digital implementation (sample period, zero-order hold, one-sample delay, encoder
// quantization, measurement noise).
#include <algorithm>
#include <cstdint>
#include <string>
#include <string_view>

#include "flgrip/core/enum_names.hpp"
#include "flgrip/core/scalar.hpp"
#include "flgrip/core/types.hpp"
#include "flgrip/model/dynamics.hpp"
#include "flgrip/model/parameters.hpp"
#include "flgrip/trajectory/trapezoid.hpp"

namespace flgrip::control {

enum class ControlLaw { none, fl_pd, computed_torque };
inline constexpr EnumNames<ControlLaw, 3> kControlLawNames{
    {{ControlLaw::none, "none"}, {ControlLaw::fl_pd, "fl-pd"}, {ControlLaw::computed_torque, "computed-torque"}}};
std::string_view to_string(ControlLaw law);
/// Parses "none", "fl-pd", "computed-torque"; throws InputError naming `where` otherwise.
ControlLaw parse_control_law(std::string_view text, std::string_view where);

/// How the digital controller obtains joint velocities.
enum class VelocityEstimate { state, difference };
inline constexpr EnumNames<VelocityEstimate, 2> kVelocityEstimateNames{
    {{VelocityEstimate::state, "state"}, {VelocityEstimate::difference, "difference"}}};
std::string_view to_string(VelocityEstimate v);
VelocityEstimate parse_velocity_estimate(std::string_view text, std::string_view where);

/// How an encoder turns an angle into a count: count = round(q / r + o) or floor(q / r + o), with o
/// the offset of the count grid from the joint's zero [counts, in [-1/2, 1/2)]: a rig zeroed on a
/// count knows its zero only to within one count.
enum class EncoderRounding { round, floor };
inline constexpr EnumNames<EncoderRounding, 2> kEncoderRoundingNames{
    {{EncoderRounding::round, "round"}, {EncoderRounding::floor, "floor"}}};
std::string_view to_string(EncoderRounding r);
EncoderRounding parse_encoder_rounding(std::string_view text, std::string_view where);

/// Per-joint gains. Kp [1/s^2], Kd [1/s], Ki [1/s^3] act on the linearized error dynamics.
struct Gains {
  Vec2 kp = Vec2::Constant(9.3731 * 9.3731);
  Vec2 kd = Vec2::Constant(2.0 * 0.9815 * 9.3731);
  Vec2 ki = Vec2::Zero();
  /// Paper eq. 29: Kp = omega0^2, Kd = 2 zeta omega0 (omega0 [rad/s], zeta [-]).
  static Gains from_damping(const Vec2& zeta, const Vec2& omega0);
};

/// Digital implementation; off when sample_period == 0.
struct DigitalOptions {
  double sample_period = 0.0;      ///< Ts [s]; 0 = continuous-time controller
  int delay_samples = 0;           ///< 0 or 1: torque computed at t_k is applied from t_k or t_{k+1}
  double encoder_resolution = 0.0; ///< angle quantum r [rad]; 0 = exact angles
  EncoderRounding encoder_rounding = EncoderRounding::round;
  /// Offset o of each joint's count grid [counts, in [-1/2, 1/2)]: the reading is r R(q / r + o).
  Vec2 encoder_offset = Vec2::Zero();
  /// The actuator's error [N m]: the torque acting over [t_k, t_(k+1)) is the held command plus a
  /// Gaussian draw of this std per joint and sample (stream 1 of noise_seed); 0 = exact actuator.
  Vec2 actuator_noise_std = Vec2::Zero();
  double noise_std = 0.0;          ///< Gaussian noise on measured angles [rad]
  std::uint64_t noise_seed = 1;    ///< seed of the measurement noise (counter-based, per sample)
  VelocityEstimate velocity = VelocityEstimate::difference;
  bool enabled() const { return sample_period > 0.0; }
};

/// The control laws' own tunable parameters on any scalar S, beside the gains (which every law
/// shares): empty today. A new law with a parameter of its own adds a field here (`S gamma =
/// S(1.0);`), validates it in ControllerOptions::validate, uses it in LawTpl::evaluate and gives it
/// a tunable entry in sim/quantities.cpp (`[](auto& p) -> auto& { return p.law.gamma; }`); the
/// tuning, its exact gradients (the smooth evaluator seeds the dual point from those entries, so
/// every field needs one), tuned.ini, summary.json and `flgrip study` follow the table.
template <class S>
struct LawParametersTpl {};
using LawParameters = LawParametersTpl<double>;
/// The defaults, for a LawTpl made without parameters.
template <class S>
inline const LawParametersTpl<S> kDefaultLawParameters{};

struct ControllerOptions {
  ControlLaw law = ControlLaw::fl_pd;
  Gains gains;
  LawParameters law_parameters;  ///< the law's own parameters (LawParametersTpl)
  Vec2 tau_max = Vec2::Constant(kInf);  ///< per-joint saturation [N m]; inf = none
  model::Parameters model;              ///< the controller's estimate of the plant
  DigitalOptions digital;
  /// Throws InputError naming `where` and the field for negative or non-finite gains,
  /// non-positive tau_max, invalid digital options or an invalid model.
  void validate(std::string_view where) const;
};

/// The output of one control evaluation, on any scalar S (core/scalar.hpp).
template <class S>
struct CommandTpl {
  Vec2T<S> tau = Vec2T<S>::Zero();        ///< applied torque (saturated) [N m]
  Vec2T<S> tau_unsat = Vec2T<S>::Zero();  ///< torque before saturation [N m]
};
using Command = CommandTpl<double>;

/// The continuous control law on any scalar S (double; the sensitivities' Dual, whose gains are
/// differentiable; ceres::Jet; a SIMD batch): the law kind is structural, the model, gains and
/// limits are S. Holds references: make one per evaluation, as Controller::evaluate does.
template <class S>
struct LawTpl {
  ControlLaw law;
  const model::ModelTpl<S>& model;  ///< the controller's model
  const Vec2T<S>& kp;               ///< [1/s^2]
  const Vec2T<S>& kd;               ///< [1/s]
  const Vec2T<S>& ki;               ///< [1/s^3]
  const Vec2T<S>& tau_max;          ///< per-joint saturation [N m]; inf = none
  const LawParametersTpl<S>& parameters = kDefaultLawParameters<S>;  ///< the law's own parameters

  /// tau = M^ z + C^ dq + G^ + F^ with z of the law, then saturated by clamp (a select).
  CommandTpl<S> evaluate(const model::TrigTpl<S>& trig, const Vec2T<S>& dq, const Vec2T<S>& e,
                         const Vec2T<S>& de, const Vec2T<S>& xi, const Vec2T<S>& ddq_d) const;
};

/// Rate of the integral state xi with conditional integration (anti-windup): a joint's integral
/// is frozen while it is saturated and the error would drive it further into saturation. A select
/// per joint, on any scalar.
template <class S>
Vec2T<S> integral_rate(const Vec2T<S>& e, const CommandTpl<S>& command);

/// Mutable per-run state of a digital controller (one per simulation; the Controller is const).
struct DigitalState {
  Vec2 q_meas = Vec2::Zero();       ///< the reading at the last sample [rad]
  Command computed;                 ///< the command computed at the last sample (before any delay)
  Vec2 q_meas_prev = Vec2::Zero();
  Vec2 integral = Vec2::Zero();
  Command pending;  ///< computed, waiting one sample when delay_samples == 1
  bool started = false;
};

class Controller {
 public:
  explicit Controller(const ControllerOptions& options);

  const ControllerOptions& options() const { return options_; }
  const model::Model& model() const { return model_; }
  bool has_integral() const { return options_.gains.ki.any(); }

  /// The control law on measured angles (via their trig), velocities, errors and integral state.
  Command evaluate(const model::Trig& trig, const Vec2& dq, const Vec2& e, const Vec2& de,
                   const Vec2& xi, const Vec2& ddq_d) const;

  /// Rate of the integral state xi with conditional integration (anti-windup): a joint's
  /// integral is frozen while it is saturated and the error would drive it further into saturation.
  Vec2 integral_rate(const Vec2& e, const Command& command) const;

  /// Digital controller at sample k (time t_k): measures q (noise, then the encoder), estimates
  /// dq, evaluates the law and returns the torque acting over [t_k, t_{k+1}): the command of this
  /// sample or, under a one-sample delay, of the previous one, plus the actuator's error. The
  /// reading and the command computed are left in `state` (q_meas, computed).
  Command sample(DigitalState& state, std::uint64_t k, const Vec2& q, const Vec2& dq,
                 const trajectory::Reference& ref) const;

 private:
  ControllerOptions options_;
  model::Model model_;
};

template <class S>
inline CommandTpl<S> LawTpl<S>::evaluate(const model::TrigTpl<S>& trig, const Vec2T<S>& dq,
                                         const Vec2T<S>& e, const Vec2T<S>& de, const Vec2T<S>& xi,
                                         const Vec2T<S>& ddq_d) const {
  if (law == ControlLaw::none) return {Vec2T<S>::Zero(), Vec2T<S>::Zero()};
  Vec2T<S> z = kp.cwiseProduct(e) + kd.cwiseProduct(de) + ki.cwiseProduct(xi);
  if (law == ControlLaw::computed_torque) z += ddq_d;
  // eq. 26 (with the model's friction, zero unless the controller model declares it).
  const Vec2T<S> tau = model.mass_matrix(trig) * z + model.coriolis_torque(trig, dq) +
                       model.gravity_torque(trig) + model.friction_torque(dq);
  const Vec2T<S>& lim = tau_max;
  return {Vec2T<S>(clamp<S>(tau[0], -lim[0], lim[0]), clamp<S>(tau[1], -lim[1], lim[1])), tau};
}

template <class S>
inline Vec2T<S> integral_rate(const Vec2T<S>& e, const CommandTpl<S>& c) {
  Vec2T<S> rate;
  for (int i = 0; i < 2; ++i) {
    const auto freeze = both(c.tau[i] != c.tau_unsat[i], e[i] * c.tau_unsat[i] > 0.0);
    rate[i] = select(freeze, S(0.0), e[i]);
  }
  return rate;
}

inline Command Controller::evaluate(const model::Trig& trig, const Vec2& dq, const Vec2& e,
                                    const Vec2& de, const Vec2& xi, const Vec2& ddq_d) const {
  const Gains& k = options_.gains;
  return LawTpl<double>{options_.law, model_, k.kp, k.kd, k.ki, options_.tau_max, options_.law_parameters}.evaluate(
      trig, dq, e, de, xi, ddq_d);
}

inline Vec2 Controller::integral_rate(const Vec2& e, const Command& c) const {
  return control::integral_rate(e, c);
}

}  // namespace flgrip::control
