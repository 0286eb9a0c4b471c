#include "flgrip/sim/quantities.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <utility>

#include "flgrip/core/error.hpp"

namespace flgrip::sim {

std::string QuantityRange::rule() const {
  return std::string(strict ? "must be > " : "must be >= ") + format_number(lower);
}

TuningPoint tuning_point(const Scenario& sc) {
  TuningPoint p;
  p.omega0 = sc.controller.gains.kp.cwiseSqrt();
  for (int j = 0; j < 2; ++j) p.zeta[j] = p.omega0[j] > 0.0 ? sc.controller.gains.kd[j] / (2.0 * p.omega0[j]) : 0.0;
  p.ta = sc.reference.is_trapezoid() ? sc.reference.Ta() : 0.0;
  p.law = sc.controller.law_parameters;
  return p;
}

Scenario with_tuning_point(const Scenario& base, const TuningPoint& p) {
  Scenario sc = base;
  const Vec2 ki = sc.controller.gains.ki;
  sc.controller.gains = control::Gains::from_damping(p.zeta, p.omega0);
  sc.controller.gains.ki = ki;
  sc.controller.law_parameters = p.law;
  if (base.reference.is_trapezoid()) {
    const trajectory::TrapezoidTrajectory& tr = base.reference.trapezoid();
    const Vec2 q0(tr.joint(0).q_start(), tr.joint(1).q_start()), qf(tr.joint(0).q_goal(), tr.joint(1).q_goal());
    sc.reference = trajectory::TrapezoidTrajectory::from_times(q0, qf, tr.Tf(), std::min(p.ta, 0.5 * tr.Tf()));
  }
  return sc;
}

namespace {

constexpr QuantityRange kPositive{0.0, true}, kNonNegative{0.0, false}, kAny{-kInf, false};

// The plant's quantities: one per model::parameter_fields() entry, with its name, unit, words,
// range and uses, study key plant.<name>; get/set act on the plant, `parameter` on any
// model::Parameters.
constexpr QuantityRange range_of(model::ParameterRange r) {
  switch (r) {
    case model::ParameterRange::positive: return kPositive;
    case model::ParameterRange::non_negative: return kNonNegative;
    case model::ParameterRange::any: return kAny;
  }
  return kAny;
}

constexpr unsigned uses_of(unsigned model_uses) {
  return ((model_uses & model::kMayBeUncertain) != 0 ? kUncertain : 0U) |
         ((model_uses & model::kMayBeIdentified) != 0 ? kIdentified : 0U);
}

template <std::size_t I>
Quantity plant() {
  const model::ParameterField& f = model::parameter_fields()[I];
  static const std::string study_key = "plant." + std::string(f.name);
  Quantity q{f.name, f.unit, f.what, "plant", study_key, range_of(f.range), uses_of(f.uses),
          [](const Scenario& sc) {
            const model::ParameterField& field = model::parameter_fields()[I];
            return field.to_study(field.get(sc.plant));
          },
          [](Scenario& sc, double v) {
            const model::ParameterField& field = model::parameter_fields()[I];
            field.field(sc.plant) = field.from_study(v);
          },
          f.field, nullptr};
  q.key_help = f.help;
  return q;
}

template <std::size_t... I>
std::vector<Quantity> plant_quantities(std::index_sequence<I...>) {
  return {plant<I>()...};
}

// A tuning variable: `access` is one generic accessor of its coordinate in a tuning point,
// `[](auto& p) -> auto& { return p.ta; }`, which gives the coordinate on double and on Dual; set
// moves that coordinate of the scenario's TuningPoint; get defaults to reading it.
template <class Access>
Quantity tunable(std::string_view name, std::string_view unit, std::string_view what, std::string_view part,
                 std::string_view key, double (*get)(const Scenario&), Access) {
  Quantity q{name, unit, what, part, key, kNonNegative, kTunable, get,
             [](Scenario& sc, double v) {
               TuningPoint p = tuning_point(sc);
               Access{}(p) = v;
               sc = with_tuning_point(sc, p);
             },
             nullptr, [](TuningPoint& p) -> double& { return Access{}(p); }};
  q.dual_coordinate = [](TuningPointTpl<Dual>& p) -> Dual& { return Access{}(p); };
  if (q.get == nullptr) q.get = [](const Scenario& sc) {
    TuningPoint p = tuning_point(sc);
    return Access{}(p);
  };
  return q;
}

// A field of the scenario in SI units, the same in the study file.
Quantity plain(std::string_view name, std::string_view unit, std::string_view what, std::string_view part,
               std::string_view key, QuantityRange range, unsigned uses, double (*get)(const Scenario&),
               void (*set)(Scenario&, double)) {
  return {name, unit, what, part, key, range, uses, get, set, nullptr, nullptr};
}

// The study key of `q` (cli/study_file.cpp): its place among its section's table keys, its help
// where it is not `what`, the Scenario field it is bound to, and what it accepts.
Quantity key(Quantity q, int order, std::string_view help = {}, double& (*field)(Scenario&) = nullptr,
             std::string_view when = {}, KeyRule rule = KeyRule::range,
             double default_value = std::numeric_limits<double>::quiet_NaN()) {
  q.key_order = order;
  q.key_help = help;
  q.field = field;
  q.key_when = when;
  q.key_rule = rule;
  q.key_default = default_value;
  return q;
}
constexpr std::string_view kDamping = "controller.gains = damping", kDirect = "controller.gains = direct";
// The damping form's defaults: control::Gains' default Kp = omega0^2, Kd = 2 zeta omega0.
constexpr double kDefaultZeta = 0.9815, kDefaultOmega0 = 9.3731;


// The trapezoid with another Tf (same Ta); a move that is not a trapezoid has no Tf to set.
void set_tf(Scenario& sc, double tf) {
  if (!sc.reference.is_trapezoid()) throw InputError("trajectory: tf: applies only with trajectory.mode = times or limits");
  const trajectory::TrapezoidTrajectory& tr = sc.reference.trapezoid();
  const Vec2 q0(tr.joint(0).q_start(), tr.joint(1).q_start()), qf(tr.joint(0).q_goal(), tr.joint(1).q_goal());
  sc.reference = trajectory::TrapezoidTrajectory::from_times(q0, qf, tf, tr.Ta());
}

std::vector<Quantity> make_table() {
  using S = Scenario;
  std::vector<Quantity> t = {
      // The digital controller.
      key(plain("sample_period", "s", "sample period of the digital controller", "digital controller", "controller.sample_period",
                    kPositive, kUncertain, [](const S& s) { return s.controller.digital.sample_period; },
                    [](S& s, double v) { s.controller.digital.sample_period = v; }),
          13, "digital controller period Ts (0 = continuous)",
          [](S& s) -> double& { return s.controller.digital.sample_period; }, {}, KeyRule::non_negative),
      key(plain("noise_std_deg", "deg", "noise on the measured angles", "digital controller", "controller.noise_std_deg", kNonNegative,
                    kUncertain, [](const S& s) { return rad_to_deg(s.controller.digital.noise_std); },
                    [](S& s, double v) { s.controller.digital.noise_std = deg_to_rad(v); }),
          15, "Gaussian noise on measured angles", [](S& s) -> double& { return s.controller.digital.noise_std; }),
      // A value >= 0.5 is a one-sample delay, so that "uniform 0 1" is a fair coin.
      plain("delay_samples", "-", "computation delay in samples", "digital controller", "controller.delay_samples", kAny, kUncertain,
                    [](const S& s) { return static_cast<double>(s.controller.digital.delay_samples); },
                    [](S& s, double v) { s.controller.digital.delay_samples = v >= 0.5 ? 1 : 0; }),
      key(plain("encoder_resolution_deg", "deg", "encoder quantum", "digital controller", "controller.encoder_resolution_deg",
                    kNonNegative, 0, [](const S& s) { return rad_to_deg(s.controller.digital.encoder_resolution); },
                    [](S& s, double v) { s.controller.digital.encoder_resolution = deg_to_rad(v); }),
          14, "encoder quantum (0 = exact angles)",
          [](S& s) -> double& { return s.controller.digital.encoder_resolution; }),
      // The gains in the damping form (paper eq. 29) and the move's acceleration time: the tuning variables.
      key(tunable("omega0_1", "rad/s", "natural frequency of joint 1", "controller", "controller.omega0_1",
                  [](const S& s) { return std::sqrt(s.controller.gains.kp[0]); }, [](auto& p) -> auto& { return p.omega0[0]; }),
          2, "natural frequency of joint 1 (paper eq. 29)", nullptr, kDamping, KeyRule::range, kDefaultOmega0),
      key(tunable("omega0_2", "rad/s", "natural frequency of joint 2", "controller", "controller.omega0_2",
                  [](const S& s) { return std::sqrt(s.controller.gains.kp[1]); }, [](auto& p) -> auto& { return p.omega0[1]; }),
          6, "natural frequency of joint 2 (paper eq. 29)", nullptr, kDamping, KeyRule::range, kDefaultOmega0),
      key(tunable("zeta1", "-", "damping ratio of joint 1", "controller", "controller.zeta1",
                  [](const S& s) { return s.controller.gains.kd[0] / (2.0 * std::sqrt(s.controller.gains.kp[0])); },
                  [](auto& p) -> auto& { return p.zeta[0]; }),
          1, "damping ratio of joint 1 (paper eq. 29)", nullptr, kDamping, KeyRule::range, kDefaultZeta),
      key(tunable("zeta2", "-", "damping ratio of joint 2", "controller", "controller.zeta2",
                  [](const S& s) { return s.controller.gains.kd[1] / (2.0 * std::sqrt(s.controller.gains.kp[1])); },
                  [](auto& p) -> auto& { return p.zeta[1]; }),
          5, "damping ratio of joint 2 (paper eq. 29)", nullptr, kDamping, KeyRule::range, kDefaultZeta),
      tunable("ta", "s", "acceleration time Ta", "move", "trajectory.ta",
              [](const S& s) { return s.reference.is_trapezoid() ? s.reference.Ta() : 0.0; },
              [](auto& p) -> auto& { return p.ta; }),
      // The control law's own parameters (control::LawParametersTpl) follow here, none today; get
      // nullptr reads the coordinate: tunable(..., nullptr, [](auto& p) -> auto& { return p.law.gamma; }).
      // The gains as given directly.
      key(plain("kp1", "1/s^2", "proportional gain of joint 1", "controller", "controller.kp1", kNonNegative, 0,
                    [](const S& s) { return s.controller.gains.kp[0]; }, [](S& s, double v) { s.controller.gains.kp[0] = v; }),
          3, {}, [](S& s) -> double& { return s.controller.gains.kp[0]; }, kDirect),
      key(plain("kp2", "1/s^2", "proportional gain of joint 2", "controller", "controller.kp2", kNonNegative, 0,
                    [](const S& s) { return s.controller.gains.kp[1]; }, [](S& s, double v) { s.controller.gains.kp[1] = v; }),
          7, {}, [](S& s) -> double& { return s.controller.gains.kp[1]; }, kDirect),
      key(plain("kd1", "1/s", "derivative gain of joint 1", "controller", "controller.kd1", kNonNegative, 0,
                    [](const S& s) { return s.controller.gains.kd[0]; }, [](S& s, double v) { s.controller.gains.kd[0] = v; }),
          4, {}, [](S& s) -> double& { return s.controller.gains.kd[0]; }, kDirect),
      key(plain("kd2", "1/s", "derivative gain of joint 2", "controller", "controller.kd2", kNonNegative, 0,
                    [](const S& s) { return s.controller.gains.kd[1]; }, [](S& s, double v) { s.controller.gains.kd[1] = v; }),
          8, {}, [](S& s) -> double& { return s.controller.gains.kd[1]; }, kDirect),
      key(plain("ki1", "1/s^3", "integral gain of joint 1", "controller", "controller.ki1", kNonNegative, 0,
                    [](const S& s) { return s.controller.gains.ki[0]; }, [](S& s, double v) { s.controller.gains.ki[0] = v; }),
          9, "integral gain of joint 1 (0 = none)", [](S& s) -> double& { return s.controller.gains.ki[0]; }),
      key(plain("ki2", "1/s^3", "integral gain of joint 2", "controller", "controller.ki2", kNonNegative, 0,
                    [](const S& s) { return s.controller.gains.ki[1]; }, [](S& s, double v) { s.controller.gains.ki[1] = v; }),
          11, "integral gain of joint 2 (0 = none)", [](S& s) -> double& { return s.controller.gains.ki[1]; }),
      plain("tf", "s", "duration of the move Tf", "move", "trajectory.tf", kPositive, 0,
                    [](const S& s) { return s.reference.is_trapezoid() ? s.reference.Tf() : 0.0; }, set_tf),
  };
  // The plant first (the controller's model has the same fields, study keys controller_model.*).
  const std::vector<Quantity> plant_entries = plant_quantities(std::make_index_sequence<model::kNumParameterFields>{});
  t.insert(t.begin(), plant_entries.begin(), plant_entries.end());
  return t;
}

}  // namespace

bool is_law_parameter(const Quantity& q) {
  if (q.coordinate == nullptr) return false;
  TuningPoint p;
  const std::less<const void*> before;  // a total order on addresses, also across objects
  const void* at = &q.coordinate(p);
  return !before(at, &p.law) && before(at, &p.law + 1);
}

std::vector<const Quantity*> law_parameter_quantities() {
  std::vector<const Quantity*> law;
  for (const Quantity& q : quantities())
    if (is_law_parameter(q)) law.push_back(&q);
  return law;
}

std::span<const Quantity> quantities() {
  static const std::vector<Quantity> table = make_table();
  return table;
}

const Quantity* find_quantity(std::string_view name) {
  for (const Quantity& q : quantities())
    if (q.name == name) return &q;
  return nullptr;
}

std::vector<std::string> quantity_names(unsigned uses) {
  std::vector<std::string> names;
  for (const Quantity& q : quantities())
    if (q.is(uses)) names.emplace_back(q.name);
  return names;
}

std::string quantity_names_text(unsigned uses) {
  std::string text;
  for (const std::string& name : quantity_names(uses)) text.append(text.empty() ? "" : ", ").append(name);
  return text;
}

std::size_t count_quantities(unsigned uses) { return quantity_names(uses).size(); }

const Quantity& quantity(std::string_view name, unsigned uses, std::string_view where, std::string_view key) {
  if (const Quantity* q = find_quantity(name); q != nullptr && q->is(uses)) return *q;
  std::string message;
  if (!where.empty()) message.append(where).append(": ");
  if (!key.empty()) message.append(key).append(" = ");
  message.append(name).append(": must be one of ").append(quantity_names_text(uses));
  throw InputError(message);
}

}  // namespace flgrip::sim
