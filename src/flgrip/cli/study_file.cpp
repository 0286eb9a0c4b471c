#include "flgrip/cli/study_file.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <type_traits>
#include <utility>
#include <vector>

#include "flgrip/core/enum_names.hpp"
#include "flgrip/core/error.hpp"
#include "flgrip/core/field_error.hpp"
#include "flgrip/core/user_file.hpp"
#include "flgrip/ident/excitation.hpp"
#include "flgrip/ident/experiment.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/report/robustness_report.hpp"
#include "flgrip/report/identification_report.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/robust/sampling.hpp"
#include "flgrip/tune/algorithms.hpp"
#include "flgrip/tune/tuning.hpp"

namespace flgrip::cli {
namespace {

using S = SimulationStudy;

constexpr std::size_t kMaxStudyFileBytes = kMiB;  // study files and includes

enum class Rule { finite, non_negative, positive, positive_or_inf };
// Keys that only apply in one mode of the study.
enum class Group { always, damping, direct, times, limits, move, fourier };

const char* rule_text(Rule r) {
  switch (r) {
    case Rule::finite: return "must be a finite number";
    case Rule::non_negative: return "must be a finite number >= 0";
    case Rule::positive: return "must be a finite number > 0";
    case Rule::positive_or_inf: return "must be a number > 0 (inf for none)";
  }
  return "";
}

bool obeys(Rule r, double v) {
  switch (r) {
    case Rule::finite: return std::isfinite(v);
    case Rule::non_negative: return std::isfinite(v) && v >= 0.0;
    case Rule::positive: return std::isfinite(v) && v > 0.0;
    case Rule::positive_or_inf: return !std::isnan(v) && v > 0.0;
  }
  return false;
}

const char* group_text(Group g) {
  switch (g) {
    case Group::damping: return "controller.gains = damping";
    case Group::direct: return "controller.gains = direct";
    case Group::times: return "trajectory.mode = times";
    case Group::limits: return "trajectory.mode = limits";
    case Group::move: return "trajectory.mode = times or limits";
    case Group::fourier: return "trajectory.mode = fourier";
    case Group::always: return "";
  }
  return "";
}

bool group_active(Group g, const S& s) {
  switch (g) {
    case Group::always: return true;
    case Group::damping: return s.gain_form == GainForm::damping;
    case Group::direct: return s.gain_form == GainForm::direct;
    case Group::times: return s.trajectory.mode == TrajectoryMode::times;
    case Group::limits: return s.trajectory.mode == TrajectoryMode::limits;
    case Group::move: return s.trajectory.mode != TrajectoryMode::fourier;
    case Group::fourier: return s.trajectory.mode == TrajectoryMode::fourier;
  }
  return true;
}

const std::vector<std::string>& sections_of(StudyKind kind) {
  static const std::vector<std::string> simulation = {"study", "plant", "controller_model", "controller",
                                                      "trajectory", "sim", "output"};
  static const std::vector<std::string> identification = {"study", "plant", "controller_model", "controller",
                                                          "trajectory", "sim", "experiment", "identification",
                                                          "output"};
  static const std::vector<std::string> robustness = {"study", "plant", "controller_model", "controller",
                                                      "trajectory", "sim", "uncertainty", "robustness", "output"};
  static const std::vector<std::string> tuning = {"study", "plant", "controller_model", "controller", "trajectory",
                                                  "sim", "uncertainty", "tuning", "output"};
  static const std::vector<std::string> study = {"study", "plant", "controller_model", "controller", "trajectory",
                                                 "sim", "excitation", "experiment", "identification", "uncertainty",
                                                 "tuning", "robustness", "output"};
  switch (kind) {
    case StudyKind::study: return study;
    case StudyKind::tuning: return tuning;
    case StudyKind::simulation: return simulation;
    case StudyKind::identification: return identification;
    case StudyKind::robustness: return robustness;
  }
  return simulation;
}

}  // namespace

const char* command_name(StudyKind kind) { return enum_name(kStudyKindCommands, kind).data(); }

std::string bounds_text(const std::optional<std::pair<double, double>>& bounds) {
  return bounds ? format_number(bounds->first) + " " + format_number(bounds->second) : std::string();
}

namespace {

bool in_kind(const std::string& key, StudyKind kind) {
  const std::string section = key.substr(0, key.find('.'));
  for (const std::string& s : sections_of(kind))
    if (s == section) return true;
  return false;
}

// ---- the keys ------------------------------------------------------------------------------------

// One study key, bound to a field of the library's own structs (model::Parameters,
// control::ControllerOptions, sim::SimOptions, ident::..., robust::..., tune::...) or of the study,
// as COLMAP's OptionManager binds an option to a member: its name (section.key), type, help and
// unit, what it accepts, the binding, and how it is read and printed. The helpers below make one
// key a line; the named quantities' keys come from sim::quantities().
enum class KeyType { text, flag, integer, number };

struct Key {
  KeyType type = KeyType::number;
  std::string key, unit, help;
  // number: the bound field in the library's units; its rule and the mode it applies in
  std::function<double&(S&)> ref;
  Rule rule = Rule::finite;
  Group group = Group::always;
  bool degrees = false;            // the key is in degrees, the field in radians: converted at the key
  bool defaults_to_plant = false;  // controller_model keys: default is the plant's value
  std::string field{};             // the field's name in the library's validate() messages; empty = the key's
  int order = 0;                   // its place among its section's keys, where the table has keys there
  // integer: the accepted range and the setter (the getter is `print`)
  long long min = 0, max = 0;
  std::function<void(S&, long long)> set_integer;
  // text and flag: the choices (empty = free text; else the first is the default), parse and print
  std::vector<std::string> choices;
  std::function<void(S&, const std::string&)> parse;
  std::function<std::string(const S&)> print;  // text, flag, integer: the value as resolved.ini writes it
};

Key number(std::string key, std::string unit, std::string help, Rule rule, Group group, std::function<double&(S&)> ref,
           bool degrees = false, std::string field = {}) {
  Key k;
  k.key = std::move(key);
  k.unit = std::move(unit);
  k.help = std::move(help);
  k.ref = std::move(ref);
  k.rule = rule;
  k.group = group;
  k.degrees = degrees;
  k.field = std::move(field);
  return k;
}
// An angle in degrees at the key, bound to a field in radians.
Key degrees(std::string key, std::string help, Rule rule, std::function<double&(S&)> ref, std::string field = {}) {
  return number(std::move(key), "deg", std::move(help), rule, Group::always, std::move(ref), true, std::move(field));
}

// An integer key bound to a field of any integer type through `ref` (S& -> field&).
template <class Ref>
Key integer(std::string key, std::string help, long long min, long long max, Ref ref) {
  using Field = std::remove_reference_t<decltype(ref(std::declval<S&>()))>;
  Key k;
  k.type = KeyType::integer;
  k.key = std::move(key);
  k.help = std::move(help);
  k.min = min;
  k.max = max;
  k.set_integer = [ref](S& s, long long v) { ref(s) = static_cast<Field>(v); };
  k.print = [ref](const S& s) { return std::to_string(static_cast<long long>(ref(const_cast<S&>(s)))); };  // read only
  return k;
}

// A text key with `choices` (empty = free text), read by `parse` and printed by `print`.
Key text(std::string key, std::string help, std::vector<std::string> choices, std::function<std::string(const S&)> print,
         std::function<void(S&, const std::string&)> parse) {
  Key k;
  k.type = KeyType::text;
  k.key = std::move(key);
  k.help = std::move(help);
  k.choices = std::move(choices);
  k.print = std::move(print);
  k.parse = std::move(parse);
  return k;
}
// A free text bound to a string.
Key text(std::string key, std::string help, std::string& (*ref)(S&)) {
  return text(std::move(key), std::move(help), {}, [ref](const S& s) { return ref(const_cast<S&>(s)); },
              [ref](S& s, const std::string& v) { ref(s) = v; });
}
// An enum of the library's structs, read and printed through its names array (the default first in --help).
template <class E, std::size_t N, class Ref>
Key choice(std::string key, std::string help, const EnumNames<E, N>& names, E default_value, Ref ref) {
  return text(std::move(key), std::move(help), enum_choices(names, default_value),
              [&names, ref](const S& s) { return std::string(enum_name(names, ref(const_cast<S&>(s)))); },
              [&names, ref](S& s, const std::string& v) { ref(s) = *find_enum(names, v); });
}
// A boolean: true or false.
Key flag(std::string key, std::string help, bool& (*ref)(S&)) {
  Key k = text(std::move(key), std::move(help), {"true", "false"},
               [ref](const S& s) { return std::string(ref(const_cast<S&>(s)) ? "true" : "false"); },
               [ref](S& s, const std::string& v) { ref(s) = v == "true"; });
  k.type = KeyType::flag;
  return k;
}

// The shortest decimal degrees that convert to `radians`: a value given in degrees is repeated as
// given (the radians of "-30" are not those of rad_to_deg(deg_to_rad(-30)) = -29.999999999999996),
// so resolved.ini repeats the run bit for bit without keeping the given text beside the field.
double shortest_degrees(double radians) {
  const double degrees = rad_to_deg(radians);
  if (!std::isfinite(degrees)) return degrees;
  for (int digits = 1; digits <= 17; ++digits) {
    char text[40];
    std::snprintf(text, sizeof text, "%.*g", digits, degrees);
    const double candidate = std::strtod(text, nullptr);
    if (deg_to_rad(candidate) == radians) return candidate;
  }
  return degrees;
}

// The field's value in the key's units.
double key_units(const Key& k, double field) { return k.degrees ? shortest_degrees(field) : field; }
double key_value(const Key& k, const S& s) { return key_units(k, k.ref(const_cast<S&>(s))); }

// Reads `value` (key units) into the bound field, converted at the key.
void set_key(const Key& k, S& s, double value) { k.ref(s) = k.degrees ? deg_to_rad(value) : value; }

// ---- the keys of the table of named quantities (sim::quantities()) ------------------------------

Rule quantity_rule(const sim::Quantity& q) {
  switch (q.key_rule) {
    case sim::KeyRule::non_negative: return Rule::non_negative;
    case sim::KeyRule::range: break;
  }
  if (q.range.strict) return Rule::positive;
  return q.range.lower == 0.0 ? Rule::non_negative : Rule::finite;
}

Group quantity_group(const sim::Quantity& q) {
  for (Group g : {Group::damping, Group::direct, Group::times, Group::limits, Group::move, Group::fourier})
    if (q.key_when == group_text(g)) return g;
  FLGRIP_DEMAND(q.key_when.empty());
  return Group::always;
}

// The key `section`.<name> of `q`: plant parameters bound to the plant's or the controller's
// model::Parameters field, the damping form to the study's sim::TuningPoint, the others to their
// Scenario field.
Key quantity_key(const sim::Quantity& q, const std::string& section) {
  std::function<double&(S&)> ref;
  if (q.parameter != nullptr && section == "controller_model")
    ref = [p = q.parameter](S& s) -> double& { return p(s.scenario.controller.model); };
  else if (q.parameter != nullptr)
    ref = [p = q.parameter](S& s) -> double& { return p(s.scenario.plant); };
  else if (q.field != nullptr)
    ref = [f = q.field](S& s) -> double& { return f(s.scenario); };
  else if (q.coordinate != nullptr)
    ref = [c = q.coordinate](S& s) -> double& { return c(s.damping); };
  FLGRIP_DEMAND(ref != nullptr);  // a table key needs a binding (or a key of the loader's own)
  const std::string name(q.name);
  const bool in_degrees = q.unit == "deg";
  Key k = number(section == "controller_model" ? section + "." + name : std::string(q.study_key), std::string(q.unit), std::string(q.key_help.empty() ? q.what : q.key_help),
                 quantity_rule(q), quantity_group(q), std::move(ref), in_degrees,
                 in_degrees && name.size() > 4 && name.substr(name.size() - 4) == "_deg" ? name.substr(0, name.size() - 4)
                                                                                         : std::string());
  k.defaults_to_plant = q.parameter != nullptr && section == "controller_model";
  k.order = q.key_order;
  return k;
}

// The table's keys, section by section (controller_model.<name> for every plant parameter), in each
// section by key_order, then table order; skipping those the loader declares itself (`declared`).
std::vector<Key> quantity_keys(const std::vector<Key>& declared) {
  std::vector<const sim::Quantity*> table;
  for (const sim::Quantity& q : sim::quantities())
    if (std::none_of(declared.begin(), declared.end(), [&](const Key& k) { return k.key == q.study_key; }))
      table.push_back(&q);
  std::stable_sort(table.begin(), table.end(),
                   [](const sim::Quantity* a, const sim::Quantity* b) { return a->key_order < b->key_order; });
  std::vector<Key> keys;
  for (const std::string& section : sections_of(StudyKind::study))
    for (const sim::Quantity* q : table) {
      const std::string own = std::string(q->study_key).substr(0, q->study_key.find('.'));
      if (own == section || (section == "controller_model" && q->parameter != nullptr))
        keys.push_back(quantity_key(*q, section));
    }
  return keys;
}

// ---- the loader's own keys ----------------------------------------------------------------------

std::vector<Key> own_number_keys() {
  std::vector<Key> k;
  const auto add = [&](std::string key, const char* unit, std::string help, Rule rule, Group group,
                       std::function<double&(S&)> ref) {
    k.push_back(number(std::move(key), unit, std::move(help), rule, group, std::move(ref)));
  };
  // control::ControllerOptions::tau_max (no named quantity: its default, inf, is no value to vary),
  // placed among the table's controller keys.
  for (int i = 0; i < 2; ++i) {
    const std::string n = std::to_string(i + 1);
    add("controller.tau_max" + n, "N m", "torque limit of joint " + n + " (inf = none)", Rule::positive_or_inf,
        Group::always, [i](S& s) -> double& { return s.scenario.controller.tau_max[i]; });
    k.back().order = 10 + 2 * i;
  }
  for (int i = 0; i < 2; ++i) {
    const std::string n = std::to_string(i + 1);
    k.push_back(degrees("trajectory.q" + n + "_start_deg", "start angle of joint " + n + " (Fourier: the centre q0)",
                        Rule::finite, [i](S& s) -> double& { return s.trajectory.q_start[i]; }));
    k.push_back(number("trajectory.q" + n + "_goal_deg", "deg", "goal angle of joint " + n, Rule::finite, Group::move,
                       [i](S& s) -> double& { return s.trajectory.q_goal[i]; }, true));
  }
  add("trajectory.tf", "s", "duration of the move Tf", Rule::positive, Group::times,
      [](S& s) -> double& { return s.trajectory.tf; });
  add("trajectory.ta", "s", "acceleration time Ta (<= tf/2)", Rule::positive, Group::times,
      [](S& s) -> double& { return s.trajectory.ta; });
  for (int i = 0; i < 2; ++i) {
    const std::string n = std::to_string(i + 1);
    k.push_back(number("trajectory.v" + n + "_max_deg_s", "deg/s", "velocity limit of joint " + n, Rule::positive,
                       Group::limits, [i](S& s) -> double& { return s.trajectory.v_max[i]; }, true));
    k.push_back(number("trajectory.a" + n + "_max_deg_s2", "deg/s^2", "acceleration limit of joint " + n, Rule::positive,
                       Group::limits, [i](S& s) -> double& { return s.trajectory.a_max[i]; }, true));
  }
  add("trajectory.base_frequency", "Hz", "base frequency of the Fourier excitation", Rule::positive,
      Group::fourier, [](S& s) -> double& { return s.trajectory.base_frequency; });
  for (int l = 0; l < trajectory::kMaxHarmonics; ++l)
    for (int i = 0; i < 2; ++i) {
      const std::string n = std::to_string(i + 1), h = std::to_string(l + 1);
      add("trajectory.a" + n + "_" + h, "rad/s", "Fourier sine coefficient of joint " + n + ", harmonic " + h,
          Rule::finite, Group::fourier, [i, l](S& s) -> double& { return s.trajectory.a[l][i]; });
      add("trajectory.b" + n + "_" + h, "rad/s", "Fourier cosine coefficient of joint " + n + ", harmonic " + h,
          Rule::finite, Group::fourier, [i, l](S& s) -> double& { return s.trajectory.b[l][i]; });
    }
  for (int i = 0; i < 2; ++i) {
    const std::string n = std::to_string(i + 1);
    k.push_back(degrees("trajectory.q" + n + "_offset_deg", "initial error of joint " + n + ": q(0) = q_start + offset",
                        Rule::finite, [i](S& s) -> double& { return s.scenario.initial_offset[i]; }));
  }
  add("sim.t_end", "s", "simulated time", Rule::positive, Group::always, [](S& s) -> double& { return s.sim.t_end; });
  add("sim.rtol", "-", "relative tolerance", Rule::positive, Group::always, [](S& s) -> double& { return s.sim.rtol; });
  add("sim.atol", "rad", "absolute tolerance (on the errors e, de)", Rule::positive, Group::always,
      [](S& s) -> double& { return s.sim.atol; });
  add("sim.output_dt", "s", "spacing of trajectory.csv rows", Rule::positive, Group::always,
      [](S& s) -> double& { return s.sim.output_dt; });
  // [excitation]
  add("excitation.base_frequency", "Hz", "base frequency of the designed Fourier excitation of the identification",
      Rule::positive, Group::always, [](S& s) -> double& { return s.excitation.base_frequency; });
  add("excitation.duration", "s", "length of the identification experiment", Rule::positive, Group::always,
      [](S& s) -> double& { return s.excitation.duration; });
  add("excitation.sample_period", "s",
      "controller period during the experiment (0 = continuous, exact angles; -1 = the [controller]'s)",
      Rule::finite, Group::always, [](S& s) -> double& { return s.excitation.sample_period; });
  // [experiment]: ident::ExperimentOptions, angles in degrees at the key
  add("experiment.sample_rate", "Hz", "sampling rate of the measurements", Rule::positive, Group::always,
      [](S& s) -> double& { return s.experiment.sample_rate; });
  for (int i = 0; i < 2; ++i) {
    const std::string n = std::to_string(i + 1);
    k.push_back(degrees("experiment.q" + n + "_noise_std_deg", "Gaussian noise on measured angle " + n,
                        Rule::non_negative, [i](S& s) -> double& { return s.experiment.q_noise_std[i]; },
                        "q" + n + "_noise_std"));
    add("experiment.tau" + n + "_noise_std", "N m", "Gaussian noise on measured torque " + n, Rule::non_negative,
        Group::always, [i](S& s) -> double& { return s.experiment.tau_noise_std[i]; });
  }
  k.push_back(degrees("experiment.encoder_resolution_deg", "angle quantum of the measurements (0 = none)",
                      Rule::non_negative, [](S& s) -> double& { return s.experiment.encoder_resolution; },
                      "encoder_resolution"));
  add("experiment.outlier_fraction", "-", "fraction of torque samples that are outliers", Rule::non_negative,
      Group::always, [](S& s) -> double& { return s.experiment.outlier_fraction; });
  add("experiment.outlier_scale", "torque stds", "size of the outliers", Rule::non_negative, Group::always,
      [](S& s) -> double& { return s.experiment.outlier_scale; });
  // [identification]
  add("identification.data_period", "s",
      "period of the data's rows (0 = controller.sample_period; the controller's an integer multiple of it)",
      Rule::non_negative, Group::always, [](S& s) -> double& { return s.identification.data_period; });
  add("identification.data_jitter", "periods",
      "accepted deviation of a data time stamp from the nominal grid t_0 + k period (< 0.5)", Rule::non_negative,
      Group::always, [](S& s) -> double& { return s.identification.data_jitter; });
  add("identification.loss_scale", "torque stds", "scale of the robust loss", Rule::positive, Group::always,
      [](S& s) -> double& { return s.identification.options.nls.loss_scale; });
  add("identification.filter_cutoff_hz", "Hz",
      "cut-off of the parallel filter (|H| = 1/2); rule: >= 8 x the excitation's highest frequency, 0 = that "
      "(Fourier reference), <= sample rate / 20", Rule::non_negative, Group::always,
      [](S& s) -> double& { return s.identification.options.parallel.cutoff_hz; });
  for (int i = 0; i < 2; ++i) {
    const std::string n = std::to_string(i + 1);
    add("identification.tau" + n + "_std", "N m",
        "torque noise std used as weight, joint " + n + " (0 = the experiment's, else 1e-5)", Rule::non_negative,
        Group::always, [i](S& s) -> double& { return s.identification.tau_std[i]; });
  }
  for (int i = 0; i < 2; ++i) {
    const std::string n = std::to_string(i + 1);
    // ident::ExcitationLimits, angles in degrees at the key
    k.push_back(degrees("identification.q" + n + "_min_deg",
                        "lower position limit of joint " + n + " for the designed excitation", Rule::finite,
                        [i](S& s) -> double& { return s.identification.limits.q_min[i]; }));
    k.push_back(degrees("identification.q" + n + "_max_deg",
                        "upper position limit of joint " + n + " for the designed excitation", Rule::finite,
                        [i](S& s) -> double& { return s.identification.limits.q_max[i]; }));
    add("identification.dq" + n + "_max", "rad/s", "velocity limit of joint " + n + " for the designed excitation",
        Rule::positive, Group::always, [i](S& s) -> double& { return s.identification.limits.dq_max[i]; });
    add("identification.tau" + n + "_max", "N m", "torque limit of joint " + n + " for the designed excitation",
        Rule::positive_or_inf, Group::always, [i](S& s) -> double& { return s.identification.limits.tau_max[i]; });
  }
  for (int i = 0; i < 2; ++i) {
    const std::string n = std::to_string(i + 1);
    add("robustness.final_error_limit" + n, "rad", "spec on |e(t_end)| of joint " + n + " whose exceedance is estimated",
        Rule::positive, Group::always, [i](S& s) -> double& { return s.robustness.final_error_limit[i]; });
    add("robustness.torque_limit" + n, "N m", "spec on the peak |tau| of joint " + n + " (inf = none)",
        Rule::positive_or_inf, Group::always, [i](S& s) -> double& { return s.robustness.torque_limit[i]; });
    add("tuning.tau_max" + n, "N m", "limit on the peak |tau| of joint " + n + " (inf = none)",
        Rule::positive_or_inf, Group::always, [i](S& s) -> double& { return s.tuning.options.tau_max[i]; });
    add(std::string("tuning.dq_max") + n, "rad/s", "limit on the peak |dq| of joint " + n + " (inf = none)",
        Rule::positive_or_inf, Group::always, [i](S& s) -> double& { return s.tuning.options.dq_max[i]; });
    add(std::string("tuning.overshoot_max") + n, "rad",
        "limit on max |e| of joint " + n + " after Tf, the overshoot past the goal (inf = none; derivative-free)",
        Rule::positive_or_inf, Group::always, [i](S& s) -> double& { return s.tuning.options.overshoot_max[i]; });
  }
  add("tuning.effort_weight", "objective / (N^2 m^2 s)",
      "adds effort_weight * sum_j integral tau_j^2 dt to the objective (continuous-time study)", Rule::non_negative,
      Group::always, [](S& s) -> double& { return s.tuning.options.effort_weight; });
  add("tuning.quantile", "-", "robust: the quantile of the objective over the ensemble that is minimized",
      Rule::positive, Group::always, [](S& s) -> double& { return s.tuning.robust_options.quantile; });
  add("tuning.alpha", "-", "robust: allowed probability of exceeding a torque limit (chance constraint)",
      Rule::positive, Group::always, [](S& s) -> double& { return s.tuning.robust_options.alpha; });
  return k;
}

// auto, then the local algorithms (those a global search can be refined by).
std::vector<std::string> local_algorithm_choices() {
  std::vector<std::string> choices = {"auto"};
  for (const auto& [a, name] : tune::kAlgorithmNames)
    if (!tune::is_global(a)) choices.emplace_back(name);
  return choices;
}

// tuning.<name> = LOWER UPPER, or empty (not tuned); `file` names the study in the message.
std::optional<std::pair<double, double>> parse_bounds(const std::string& name, const std::string& text,
                                                      const std::string& file) {
  if (text.empty()) return std::nullopt;
  std::istringstream in(text);
  double lower = 0, upper = 0;
  std::string rest;
  if (!(in >> lower >> upper) || (in >> rest))
    throw InputError(file + ": tuning." + name + " = " + text + ": must be two numbers, LOWER UPPER");
  if (!(std::isfinite(lower) && std::isfinite(upper) && 0.0 < lower && lower < upper))
    throw InputError(file + ": tuning." + name + " = " + text + ": must be finite bounds with 0 < LOWER < UPPER");
  return std::pair(lower, upper);
}

std::vector<Key> tuning_keys() {
  std::vector<Key> keys = {
      choice("tuning.objective", "what the tuning minimizes (sum over the joints; ise = integral of e^2 [rad^2 s])",
             tune::kObjectiveNames, tune::Objective::rms_error,
             [](S& s) -> tune::Objective& { return s.tuning.options.objective; }),
      choice("tuning.algorithm",
             "NLopt algorithm: cobyla, bobyqa (no torque limits), slsqp or mma (exact gradients; continuous-time study, "
             "objective ise or rms_error), global mlsl, isres or direct (each refined by local_algorithm)",
             tune::kAlgorithmNames, tune::Algorithm::cobyla,
             [](S& s) -> tune::Algorithm& { return s.tuning.options.algorithm; }),
      text("tuning.local_algorithm", "refinement after a global search; auto = slsqp where gradients exist, else cobyla",
           local_algorithm_choices(),
           [](const S& s) {
             const std::optional<tune::Algorithm>& local = s.tuning.options.local;
             return local ? std::string(tune::to_string(*local)) : std::string("auto");
           },
           [](S& s, const std::string& v) {
             s.tuning.options.local = v == "auto" ? std::nullopt : std::optional(tune::parse_algorithm(v, "tuning"));
           })};
  std::size_t i = 0;
  for (const sim::Quantity& q : sim::quantities()) {
    if (!q.is(sim::kTunable)) continue;
    keys.push_back(text("tuning." + std::string(q.name),
                        "tune " + std::string(q.name) + " within LOWER UPPER (" + std::string(q.unit) +
                            "); empty = keep the study's value",
                        {}, [i](const S& s) { return bounds_text(s.tuning.bounds[i]); },
                        [i, name = std::string(q.name)](S& s, const std::string& v) {
                          s.tuning.bounds[i] = parse_bounds(name, v, s.file);
                        }));
    ++i;
  }
  return keys;
}

std::vector<Key> uncertainty_keys() {
  std::vector<Key> keys;
  std::size_t i = 0;
  for (const sim::Quantity& q : sim::quantities()) {
    if (!q.is(sim::kUncertain)) continue;
    keys.push_back(text("uncertainty." + std::string(q.name),
                        "distribution of the " + std::string(q.part) + "'s " + std::string(q.name) +
                            ": fixed | uniform P% | uniform LOW HIGH | normal P% | normal MEAN STD | lognormal P% | "
                            "lognormal MEDIAN LOGSTD [truncate LOW HIGH] (default fixed)",
                        {}, [i](const S& s) { return s.uncertainty[i]; },
                        [i](S& s, const std::string& v) { s.uncertainty[i] = v; }));
    ++i;
  }
  keys.push_back(text("uncertainty.from_identification",
                      "estimates.json of an identify run (relative to this file): its parameters vary jointly normal "
                      "with its covariance",
                      [](S& s) -> std::string& { return s.uncertainty_from_identification; }));
  keys.push_back(choice("uncertainty.non_physical",
                        "a draw outside a parameter's physical range (mass, length, sample_period <= 0; g, payload, "
                        "friction, noise std < 0): reject (a failed sample, not simulated), resample (redrawn, "
                        "counter-based) or truncate (clipped to the bound); each counted in summary.json",
                        robust::kNonPhysicalNames, robust::NonPhysical::reject,
                        [](S& s) -> robust::NonPhysical& { return s.non_physical; }));
  return keys;
}

std::vector<Key> base_text_keys() {
  return {
      text("study.name", "study name; default: the file name without .ini", [](S& s) -> std::string& { return s.name; }),
      text("study.description", "one line shown in the report", [](S& s) -> std::string& { return s.description; }),
      text("study.include", "a study file (e.g. an identify run's identified.ini; relative to this file) whose keys this "
           "one inherits; this file and the command line take precedence", [](S& s) -> std::string& { return s.include; }),
      choice("controller.law", "control law", control::kControlLawNames, control::ControlLaw::fl_pd,
             [](S& s) -> control::ControlLaw& { return s.scenario.controller.law; }),
      choice("controller.gains", "gain form: damping (zeta, omega0) or direct (kp, kd)", kGainFormNames,
             GainForm::damping, [](S& s) -> GainForm& { return s.gain_form; }),
      choice("controller.velocity", "digital velocity estimate: backward difference of measured angles, or the true state",
             control::kVelocityEstimateNames, control::VelocityEstimate::difference,
             [](S& s) -> control::VelocityEstimate& { return s.scenario.controller.digital.velocity; }),
      choice("controller.encoder_rounding", "digital encoder: count = round or floor of angle / resolution (a "
             "floor encoder reads the lower edge of its count)", control::kEncoderRoundingNames,
             control::EncoderRounding::round,
             [](S& s) -> control::EncoderRounding& { return s.scenario.controller.digital.encoder_rounding; }),
      choice("trajectory.mode", "times (tf, ta as in the paper), limits (time-optimal from v_max, a_max) or fourier "
             "(excitation series)", kTrajectoryModeNames, TrajectoryMode::times,
             [](S& s) -> TrajectoryMode& { return s.trajectory.mode; }),
      choice("sim.integrator", "dopri5 (fast, dense output), rkf78 (fewest RHS calls, coarser peaks) or cvodes (reference)",
             sim::kIntegratorNames, sim::Integrator::dopri5, [](S& s) -> sim::Integrator& { return s.sim.integrator; }),
      text("identification.data", "measured CSV (t, q1, q2, tau1, tau2 [, dq, ddq]; radians); empty = simulate",
           [](S& s) -> std::string& { return s.identification.data; }),
      choice("identification.data_torque",
             "the data's torque column: command (the digital controller's held command u_k, at the row of t_k), "
             "applied (a torque sensor) or auto (command when controller.sample_period > 0, else applied)",
             kDataTorqueNames, DataTorque::automatic, [](S& s) -> DataTorque& { return s.identification.data_torque; }),
      choice("identification.loss", "robust loss against outliers", ident::kLossNames, ident::NlsOptions::Loss::none,
             [](S& s) -> ident::NlsOptions::Loss& { return s.identification.options.nls.loss; }),
      text("identification.start", "start of the nonlinear fit: the linear estimate, or [controller_model]",
           enum_choices(kFitStartNames, FitStart::linear),
           [](const S& s) {
             return std::string(enum_name(kFitStartNames, s.identification.options.start_from_linear ? FitStart::linear
                                                                                                      : FitStart::model));
           },
           [](S& s, const std::string& v) {
             s.identification.options.start_from_linear = *find_enum(kFitStartNames, v) == FitStart::linear;
           }),
      choice("identification.design_criterion", "criterion of the excitation design", ident::kDesignCriterionNames,
             ident::DesignCriterion::max_relative_std,
             [](S& s) -> ident::DesignCriterion& { return s.identification.design_options.criterion; }),
      choice("identification.filter",
             "derivatives and torques for the fit: savitzky-golay (q only, torque raw) or parallel (the same low-pass on "
             "q and the applied torque, noise model from the residuals)",
             ident::kDerivativeFilterNames, ident::DerivativeFilter::savitzky_golay,
             [](S& s) -> ident::DerivativeFilter& { return s.identification.options.derivative_filter; }),
      choice("robustness.design", "sampling design", robust::kDesignKindNames, robust::DesignKind::monte_carlo,
             [](S& s) -> robust::DesignKind& { return s.robustness.design; }),
      // A path: load_study sets it once the study's name is known.
      text("output.dir", "output directory; default results/<study name>", {},
           [](const S& s) { return s.output_dir.string(); }, [](S&, const std::string&) {}),
  };
}

std::vector<Key> flag_keys() {
  return {
      flag("identification.payload", "estimate the payload mass",
           [](S& s) -> bool& { return s.identification.options.unknowns.payload; }),
      flag("identification.friction", "estimate viscous and Coulomb friction",
           [](S& s) -> bool& { return s.identification.options.unknowns.friction; }),
      flag("identification.continue_when_flagged",
           "flgrip study: tune with a flagged but usable identification (its flags stay on the report's first "
           "screen) instead of stopping after it; flgrip identify ignores it", [](S& s) -> bool& { return s.identification.continue_when_flagged; }),
      flag("identification.cross_check", "also estimate by instrumental variables with instruments from the simulated "
           "closed loop (IDIM-IV) and flag estimators_disagree when it and the parallel filter differ by more than 3 "
           "combined std on a parameter (needs identification.filter = parallel)",
           [](S& s) -> bool& { return s.identification.cross_check; }),
      flag("identification.data_resample", "interpolate the data onto the nominal grid t_0 + k period instead of "
           "refusing time stamps beyond data_jitter", [](S& s) -> bool& { return s.identification.data_resample; }),
      flag("identification.design", "design the Fourier excitation (trajectory.mode = fourier; its base_frequency and "
           "harmonics) with NLopt instead of using the given coefficients",
           [](S& s) -> bool& { return s.identification.design; }),
      flag("robustness.sensitivity", "first-order and total Sobol indices of every metric (N (k + 2) more simulations)",
           [](S& s) -> bool& { return s.robustness.sensitivity; }),
      flag("tuning.robust", "tune over the [uncertainty] ensemble (common random numbers) instead of the nominal plant",
           [](S& s) -> bool& { return s.tuning.robust; }),
      flag("robustness.sweeps", "one-at-a-time sweeps and the worst-case corner search (2^k corners, k <= 12)",
           [](S& s) -> bool& { return s.robustness.sweeps; }),
      flag("output.plots", "make PNG/SVG figures with gnuplot", [](S& s) -> bool& { return s.plots; }),
  };
}

std::vector<Key> integer_keys() {
  return {
      integer("controller.delay_samples", "computation delay in samples (0 or 1; needs sample_period > 0)", 0, 1,
              [](S& s) -> int& { return s.scenario.controller.digital.delay_samples; }),
      integer("controller.noise_seed", "seed of the measurement noise", 0, (1LL << 62),
              [](S& s) -> std::uint64_t& { return s.scenario.controller.digital.noise_seed; }),
      integer("trajectory.harmonics", "number of Fourier harmonics; only with trajectory.mode = fourier", 1,
              trajectory::kMaxHarmonics, [](S& s) -> int& { return s.trajectory.harmonics; }),
      integer("excitation.harmonics", "harmonics of the designed Fourier excitation of the identification", 1,
              trajectory::kMaxHarmonics, [](S& s) -> int& { return s.excitation.harmonics; }),
      integer("sim.max_steps", "integrator step limit per simulation", 1, (1LL << 62),
              [](S& s) -> std::int64_t& { return s.sim.max_steps; }),
      integer("experiment.seed", "seed of the measurement noise", 0, (1LL << 62),
              [](S& s) -> std::uint64_t& { return s.experiment.seed; }),
      integer("identification.filter_half_window", "Savitzky-Golay half window [samples]", 1, 1000,
              [](S& s) -> int& { return s.identification.options.filter.half_window; }),
      integer("identification.filter_order", "Savitzky-Golay polynomial order", 2, 10,
              [](S& s) -> int& { return s.identification.options.filter.order; }),
      integer("identification.repetitions", "repetitions with independent noise for validation (0 = none)", 0,
              1000000, [](S& s) -> int& { return s.identification.repetition.repetitions; }),
      integer("identification.design_evaluations", "criterion evaluations of the excitation design", 10, 1000000,
              [](S& s) -> int& { return s.identification.design_options.max_evaluations; }),
      integer("identification.threads", "threads for the repetitions (0 = all cores)", 0, 1024,
              [](S& s) -> int& { return s.identification.repetition.threads; }),
      integer("robustness.samples", "Monte-Carlo samples", 1, 100000000,
              [](S& s) -> std::size_t& { return s.robustness.samples; }),
      integer("robustness.seed", "seed of the sampling design", 0, (1LL << 62),
              [](S& s) -> std::uint64_t& { return s.robustness.seed; }),
      integer("robustness.threads", "threads (0 = all cores)", 0, 1024,
              [](S& s) -> int& { return s.robustness.threads; }),
      integer("robustness.sensitivity_samples", "base samples N of the Sobol indices", 10, 10000000,
              [](S& s) -> long long& { return s.robustness.sensitivity_samples; }),
      integer("robustness.sweep_points", "points of each one-at-a-time sweep", 2, 1001,
              [](S& s) -> int& { return s.robustness.sweep_points; }),
      integer("tuning.max_evaluations", "candidates the optimizer may evaluate", 1, 1000000,
              [](S& s) -> int& { return s.tuning.options.max_evaluations; }),
      integer("tuning.global_evaluations", "evaluations of the global search (mlsl, isres, direct)", 1, 100000000,
              [](S& s) -> int& { return s.tuning.options.global_evaluations; }),
      integer("tuning.seed", "seed of the stochastic algorithms (nlopt::srand)", 0, (1LL << 62),
              [](S& s) -> std::uint64_t& { return s.tuning.options.seed; }),
      integer("tuning.constraint_samples",
              "gradient-based: torque limits are imposed at constraint_samples + 1 instants of [0, t_end]", 1, 100000,
              [](S& s) -> int& { return s.tuning.options.constraint_samples; }),
      integer("tuning.ensemble_samples", "robust: draws every candidate is simulated on", 8, 1000000,
              [](S& s) -> std::size_t& { return s.tuning.robust_options.samples; }),
      integer("tuning.verification_samples", "robust: draws of the fresh ensemble that verifies the result", 10,
              10000000, [](S& s) -> std::size_t& { return s.tuning.robust_options.verification_samples; }),
      integer("tuning.backoff_rounds",
              "robust: rounds that tighten the design torque limits until a calibration ensemble meets the "
              "chance constraint with its Wilson interval (0 = none)",
              0, 10, [](S& s) -> int& { return s.tuning.robust_options.backoff_rounds; }),
      integer("tuning.landscape_points",
              "two-variable nominal tuning: points per axis of the objective landscape (0 = none)", 0, 201,
              [](S& s) -> int& { return s.tuning.landscape_points; }),
      integer("robustness.envelope_samples", "first samples whose e(t) give the percentile bands (0 = none)", 0,
              100000, [](S& s) -> long long& { return s.robustness.envelope_samples; }),
  };
}

// Every key: text, flag, integer and number keys, each kind in --help order.
const std::vector<Key>& keys() {
  static const std::vector<Key> all = [] {
    std::vector<Key> own = base_text_keys();
    for (std::vector<Key> part : {uncertainty_keys(), tuning_keys(), flag_keys(), integer_keys(), own_number_keys()})
      for (Key& k : part) own.push_back(std::move(k));
    const auto section = [](const Key& key) { return key.key.substr(0, key.key.find('.')); };
    std::vector<Key> k, numbers = quantity_keys(own);
    std::set<std::string> table_sections, listed;
    for (const Key& key : numbers) table_sections.insert(section(key));
    for (Key& key : own) (key.type == KeyType::number ? numbers : k).push_back(std::move(key));
    // The number keys: the table's first; a section the table has keys in is listed together where
    // it first appears, by `order` (then the table's before the loader's).
    for (const Key& key : numbers) {
      const std::string sec = section(key);
      if (!table_sections.count(sec)) {
        k.push_back(key);
        continue;
      }
      if (!listed.insert(sec).second) continue;
      std::vector<Key> run;
      for (const Key& other : numbers)
        if (section(other) == sec) run.push_back(other);
      std::stable_sort(run.begin(), run.end(), [](const Key& x, const Key& y) { return x.order < y.order; });
      for (Key& r : run) k.push_back(std::move(r));
    }
    return k;
  }();
  return all;
}

const Key& find_key(const std::string& key) {
  const auto it = std::find_if(keys().begin(), keys().end(), [&](const Key& k) { return k.key == key; });
  FLGRIP_DEMAND(it != keys().end());
  return *it;
}

bool is_integer_key(const std::string& key) {
  return std::any_of(keys().begin(), keys().end(),
                     [&](const Key& k) { return k.key == key && k.type == KeyType::integer; });
}

// The keys of the Fourier coefficients of harmonics first + 1 .. kMaxHarmonics.
std::vector<std::string> fourier_coefficient_keys(int first) {
  std::vector<std::string> keys;
  for (int l = first; l < trajectory::kMaxHarmonics; ++l)
    for (const char* c : {"a", "b"})
      for (int i = 1; i <= 2; ++i) keys.push_back(std::string("trajectory.") + c + std::to_string(i) + "_" + std::to_string(l + 1));
  return keys;
}

S defaults() {
  S d;
  d.sim.output_dt = 1e-3;
  d.identification.repetition.repetitions = 0;  // the study's default: no validation by repetition
  for (const sim::Quantity& q : sim::quantities())  // the damping form's defaults
    if (q.coordinate != nullptr && !std::isnan(q.key_default)) q.coordinate(d.damping) = q.key_default;
  return d;
}

std::string default_text(const Key& k) {
  if (k.defaults_to_plant) return "the plant's value";
  return format_number(key_value(k, defaults()));
}

// Where each key of the study file stands, and a syntax pre-check of sections.
struct FileIndex {
  std::string file;
  std::map<std::string, int> line_of;  // "section.key" -> first line
  int key_lines = 0;
};

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r"), e = s.find_last_not_of(" \t\r");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

FileIndex index_file(const std::string& file, const std::string& text, StudyKind kind) {
  FileIndex idx{file, {}, 0};
  std::istringstream in(text);
  std::string line, section;
  for (int n = 1; std::getline(in, line); ++n) {
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#' || t[0] == ';') continue;
    if (t[0] == '[') {
      if (t.back() != ']')
        throw InputError(file + ":" + std::to_string(n) + ": section header " + t + ": must be [name]");
      section = trim(t.substr(1, t.size() - 2));
      bool known = false;
      for (const std::string& s : sections_of(kind)) known = known || s == section;
      if (!known) {
        std::string list;
        for (const std::string& s : sections_of(kind)) list += (list.empty() ? "" : ", ") + s;
        throw InputError(file + ":" + std::to_string(n) + ": unknown section [" + section + "]: must be one of " + list);
      }
      continue;
    }
    const auto eq = t.find('=');
    if (eq == std::string::npos)
      throw InputError(file + ":" + std::to_string(n) + ": '" + t + "': expected key = value");
    if (section.empty())
      throw InputError(file + ":" + std::to_string(n) + ": key " + trim(t.substr(0, eq)) +
                       ": must be inside a [section]");
    const std::string key = section + "." + trim(t.substr(0, eq));
    ++idx.key_lines;
    if (idx.line_of.count(key))
      throw InputError(file + ":" + std::to_string(n) + ": duplicate key " + key + " (first at line " +
                       std::to_string(idx.line_of[key]) + "): each key may appear once");
    idx.line_of[key] = n;
  }
  return idx;
}

// Looks up a key's value: command-line override first, then the file, then the file it includes.
class Source {
 public:
  Source(const FileIndex& idx, const po::variables_map& cli, const po::variables_map& file,
         const FileIndex* included_idx = nullptr, const po::variables_map* included = nullptr)
      : idx_(idx), cli_(cli), file_(file), included_idx_(included_idx), included_(included) {}

  const po::variable_value* find(const std::string& key) const {
    if (given(cli_, key)) return &cli_[key];
    if (given(file_, key)) return &file_[key];
    if (included_ != nullptr && given(*included_, key)) return &(*included_)[key];
    return nullptr;
  }
  /// "file:line" or "command line (--key)".
  std::string where(const std::string& key) const {
    if (given(cli_, key)) return "command line (--" + key + ")";
    const FileIndex& idx = !given(file_, key) && included_ != nullptr && given(*included_, key) ? *included_idx_ : idx_;
    const auto it = idx.line_of.find(key);
    return it == idx.line_of.end() ? idx.file : idx.file + ":" + std::to_string(it->second);
  }
  const FileIndex& index() const { return idx_; }

 private:
  static bool given(const po::variables_map& vm, const std::string& key) {
    return vm.count(key) && !vm[key].defaulted();
  }
  const FileIndex& idx_;
  const po::variables_map& cli_;
  const po::variables_map& file_;
  const FileIndex* included_idx_;
  const po::variables_map* included_;
};

[[noreturn]] void fail(const Source& src, const std::string& key, const std::string& value, const std::string& rule) {
  throw InputError(src.where(key) + ": " + key + " = " + value + ": " + rule);
}

// A library validate() found `e`: names the key bound to the field, with the value in the key's
// units (as given), or, for a field no key binds, "section.field" at the study file.
[[noreturn]] void fail_bound(const Source& src, const InputError& e) {
  const auto* f = dynamic_cast<const FieldError*>(&e);
  if (f == nullptr) throw InputError(src.index().file + ": " + e.what());
  std::string section = f->where();
  if (const auto p = section.find(" ("); p != std::string::npos) section = section.substr(0, p);
  const std::string field = section + "." + f->field();
  for (const Key& k : keys()) {
    if (k.type != KeyType::number) continue;
    const std::string bound = k.field.empty() ? k.key : k.key.substr(0, k.key.find('.') + 1) + k.field;
    if (bound == field) fail(src, k.key, format_number(key_units(k, f->value())), f->rule());
  }
  fail(src, field, format_number(f->value()), f->rule());  // integer keys bind their field's name
}

// The measured data's keys against the [controller] they describe (ident/measured_log.hpp).
void check_data_keys(const Source& src, const S& s) {
  const IdentificationSpec& id = s.identification;
  const double ts = s.scenario.controller.digital.sample_period;
  if (!(id.data_jitter < 0.5))
    fail(src, "identification.data_jitter", format_number(id.data_jitter),
         "must be < 0.5 (of a period: each time stamp must be nearest its own place on the grid)");
  if (id.cross_check && id.options.derivative_filter != ident::DerivativeFilter::parallel)
    fail(src, "identification.cross_check", "true",
         "needs identification.filter = parallel (the IV estimator's instruments are parallel-filtered)");
  if (id.data_torque == DataTorque::command && !(ts > 0.0))
    fail(src, "identification.data_torque", "command",
         "needs controller.sample_period > 0 (the held command of a digital controller)");
  if (id.data_resample && !(ts > 0.0) && !(id.data_period > 0.0))
    fail(src, "identification.data_resample", "true",
         "needs a period to resample to: controller.sample_period > 0 or identification.data_period > 0");
  if (id.data_period > 0.0 && ts > 0.0) {
    const double ratio = ts / id.data_period, n = std::round(ratio);
    if (n < 1.0 || std::abs(ratio - n) > 1e-6 * ratio)
      fail(src, "identification.data_period", format_number(id.data_period),
           "controller.sample_period = " + format_number(ts) +
               " must be an integer multiple of it (the log rate an integer multiple of the controller rate)");
  }
}

// Limits mode needs both limits of each joint (their default, inf, means "not given").
void check_limits_given(const Source& src, const S& s) {
  if (s.trajectory.mode != TrajectoryMode::limits) return;
  for (int i = 0; i < 2; ++i) {
    const std::string n = std::to_string(i + 1);
    if (!std::isfinite(s.trajectory.v_max[i]))
      fail(src, "trajectory.v" + n + "_max_deg_s", "inf", "must be given when mode = limits");
    if (!std::isfinite(s.trajectory.a_max[i]))
      fail(src, "trajectory.a" + n + "_max_deg_s2", "inf", "must be given when mode = limits");
  }
}

void build_scenario(S& s) {
  s.scenario.reference = s.trajectory.make("trajectory");
  if (s.gain_form == GainForm::damping) {  // direct: the kp, kd keys are bound to the gains
    const control::Gains g = control::Gains::from_damping(s.damping.zeta, s.damping.omega0);
    s.scenario.controller.gains.kp = g.kp;
    s.scenario.controller.gains.kd = g.kd;
  }
  // The law's own parameters (keys bound through their tuning coordinate, in either gain form).
  s.scenario.controller.law_parameters = s.damping.law;
}

std::string choices_text(const std::vector<std::string>& choices, const char* separator) {
  std::string list;
  for (const std::string& c : choices) list += (list.empty() ? "" : separator) + c;
  return list;
}

}  // namespace

po::options_description study_options(StudyKind kind) {
  po::options_description desc("Study keys ([section] key = value in the study file, or --section.key value)", 110, 60);
  for (const Key& k : keys()) {
    if (!in_kind(k.key, kind)) continue;
    if (k.type == KeyType::text) {
      std::string help = k.help;
      if (!k.choices.empty()) help += " {" + choices_text(k.choices, "|") + "} (default " + k.choices[0] + ")";
      desc.add_options()(k.key.c_str(), po::value<std::string>()->value_name("TEXT"), help.c_str());
      continue;
    }
    if (k.type == KeyType::flag) {
      const std::string help = k.help + " {true|false} (default " + k.print(defaults()) + ")";
      desc.add_options()(k.key.c_str(), po::value<std::string>()->value_name("BOOL"), help.c_str());
      continue;
    }
    if (k.type == KeyType::integer) {
      const std::string help = k.help + " (default " + k.print(defaults()) + ")";
      desc.add_options()(k.key.c_str(), po::value<long long>()->value_name("N"), help.c_str());
      continue;
    }
    // Whether a key takes inf comes from its rule, so its help cannot leave it out.
    const bool says_inf = k.help.find("(inf = none)") != std::string::npos;
    std::string help = k.help + (k.rule == Rule::positive_or_inf && !says_inf ? " (inf = none)" : "") + " [" + k.unit +
                       "] (default " + default_text(k) + ")";
    if (k.group != Group::always) help += std::string("; only with ") + group_text(k.group);
    desc.add_options()(k.key.c_str(), po::value<double>()->value_name("X"), help.c_str());
  }
  return desc;
}

namespace {

// A study file read and parsed: where its keys stand and their values.
struct ParsedFile {
  FileIndex index;
  po::variables_map values;
};

ParsedFile parse_study_file(const std::string& file, StudyKind kind, const po::options_description& desc) {
  // A regular file of at most 1 MiB (a FIFO or /dev/zero is refused before it is read), all UTF-8.
  const std::string text = read_user_file(file, "study file", kMaxStudyFileBytes);
  if (const std::optional<std::size_t> at = invalid_utf8_offset(text)) {
    const long line = 1 + std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(*at), '\n');
    require_utf8(text, file + ":" + std::to_string(line), "a study file");
  }
  ParsedFile parsed{index_file(file, text, kind), {}};
  const FileIndex& idx = parsed.index;
  if (idx.key_lines == 0)
    throw InputError(file + ": no keys: a study file needs at least one [section] with key = value");
  const char* command = command_name(kind);
  try {
    std::istringstream stream(text);
    po::store(po::parse_config_file(stream, desc, /*allow_unregistered=*/false), parsed.values);
  } catch (const po::unknown_option& e) {
    const std::string key = e.get_option_name();
    const auto it = idx.line_of.find(key);
    throw InputError((it == idx.line_of.end() ? file : file + ":" + std::to_string(it->second)) + ": unknown key " +
                     key + ": not a study key (flgrip " + command + " --help lists them)");
  } catch (const po::invalid_option_value& e) {
    const std::string key = e.get_option_name();
    const auto it = idx.line_of.find(key);
    std::string value;
    if (it != idx.line_of.end()) {
      std::istringstream lines(text);
      std::string l;
      for (int n = 1; std::getline(lines, l); ++n)
        if (n == it->second) value = trim(l.substr(l.find('=') + 1));
    }
    throw InputError((it == idx.line_of.end() ? file : file + ":" + std::to_string(it->second)) + ": " + key +
                     " = " + value + ": must be " + (is_integer_key(key) ? "an integer" : "a number"));
  } catch (const po::error& e) {
    throw InputError(file + ": " + e.what());
  }
  return parsed;
}

}  // namespace

SimulationStudy load_study(const std::string& file, const po::variables_map& overrides, StudyKind kind) {
  const po::options_description desc = study_options(kind);
  const ParsedFile main = parse_study_file(file, kind, desc);
  // [study] include = FILE (relative to this file's folder): its keys come below this file's.
  std::optional<ParsedFile> included;
  {
    const Source plain(main.index, overrides, main.values);
    if (const po::variable_value* v = plain.find("study.include")) {
      std::filesystem::path path = v->as<std::string>();
      if (path.is_relative()) path = (std::filesystem::path(file).parent_path() / path).lexically_normal();
      included = parse_study_file(path.string(), kind, desc);
      if (included->index.line_of.count("study.include"))
        throw InputError(path.string() + ":" + std::to_string(included->index.line_of.at("study.include")) +
                         ": study.include: an included file may not include another");
    }
  }
  const FileIndex& idx = main.index;
  const po::variables_map& file_vm = main.values;
  const Source src = included ? Source(idx, overrides, file_vm, &included->index, &included->values)
                              : Source(idx, overrides, file_vm);

  S s = defaults();
  s.kind = kind;
  s.file = file;
  // Text keys first: they select which number keys apply.
  std::string output_dir;
  for (const Key& k : keys()) {
    if (!in_kind(k.key, kind) || k.type != KeyType::text) continue;
    const po::variable_value* v = src.find(k.key);
    if (v == nullptr) continue;
    // A study file drops what follows '#' and trims the value; hold command-line values to the
    // same, so that resolved.ini repeats the run.
    const std::string value = trim(v->as<std::string>());
    if (value.find_first_of("#\n") != std::string::npos)
      throw InputError(src.where(k.key) + ": " + k.key +
                       ": may not contain '#' or a line break (a study file could not repeat it)");
    if (!k.choices.empty()) {
      bool ok = false;
      for (const std::string& c : k.choices) ok = ok || c == value;
      if (!ok) fail(src, k.key, value, "must be one of " + choices_text(k.choices, ", "));
    }
    if (k.key == "output.dir") output_dir = value;
    else k.parse(s, value);
  }
  for (const Key& k : keys()) {
    if (!in_kind(k.key, kind) || k.type != KeyType::flag) continue;
    const po::variable_value* v = src.find(k.key);
    if (v == nullptr) continue;
    const std::string value = v->as<std::string>();
    if (value != "true" && value != "false") fail(src, k.key, value, "must be one of true, false");
    k.parse(s, value);
  }
  const auto name_char = [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' || c == '_' || c == '.';
  };
  if (src.find("study.name") == nullptr) {
    // The default: the file name without .ini, every other character than a name's made '_'
    // ("my study.ini" -> my_study); "study" if nothing usable is left.
    s.name = std::filesystem::path(file).stem().string();
    for (char& c : s.name)
      if (!name_char(c)) c = '_';
    if (s.name.empty() || s.name == "." || s.name == "..") s.name = "study";
  }
  for (char c : s.name)
    if (!name_char(c)) fail(src, "study.name", s.name, "may contain only letters, digits, '-', '_' and '.'");
  if (s.name.empty() || s.name == "." || s.name == "..")
    fail(src, "study.name", s.name.empty() ? "''" : s.name, "must be a folder name: not empty, '.' or '..'");
  s.output_dir = output_dir.empty() ? std::filesystem::path("results") / s.name : std::filesystem::path(output_dir);

  for (const Key& k : keys()) {
    if (!in_kind(k.key, kind) || k.type != KeyType::integer) continue;
    const po::variable_value* v = src.find(k.key);
    if (v == nullptr) continue;
    const long long value = v->as<long long>();
    if (value < k.min || value > k.max)
      fail(src, k.key, std::to_string(value), "must be an integer in [" + std::to_string(k.min) + ", " +
                                                  std::to_string(k.max) + "]");
    if (k.key == "trajectory.harmonics" && s.trajectory.mode != TrajectoryMode::fourier)
      fail(src, k.key, std::to_string(value), "applies only with trajectory.mode = fourier");
    k.set_integer(s, value);
  }

  std::vector<const Key*> model_defaults;
  for (const Key& k : keys()) {
    if (!in_kind(k.key, kind) || k.type != KeyType::number) continue;
    const po::variable_value* v = src.find(k.key);
    if (v == nullptr) {
      if (k.defaults_to_plant) model_defaults.push_back(&k);
      continue;
    }
    const double value = v->as<double>();
    if (!group_active(k.group, s))
      fail(src, k.key, format_number(value), std::string("applies only with ") + group_text(k.group));
    if (!obeys(k.rule, value)) fail(src, k.key, format_number(value), rule_text(k.rule));
    set_key(k, s, value);
  }
  // Unset controller_model keys take the plant's value: by default the controller knows the plant.
  for (const Key* k : model_defaults) k->ref(s) = find_key("plant." + k->key.substr(k->key.find('.') + 1)).ref(s);
  // The excitation's position limits must leave room to move.
  if (kind == StudyKind::identification)
    for (int j = 0; j < 2; ++j) {
      const std::string n = std::to_string(j + 1);
      const std::string lo = "identification.q" + n + "_min_deg", hi = "identification.q" + n + "_max_deg";
      const double q_min = key_value(find_key(lo), s), q_max = key_value(find_key(hi), s);  // degrees
      if (q_max > q_min) continue;
      if (src.find(hi) != nullptr)
        fail(src, hi, format_number(q_max), "must be > " + lo + " = " + format_number(q_min));
      fail(src, lo, format_number(q_min), "must be < " + hi + " = " + format_number(q_max));
    }
  // A designed excitation is chosen by the optimizer: its coefficients must not also be given.
  if (kind == StudyKind::study && src.find("identification.design") != nullptr)
    fail(src, "identification.design", src.find("identification.design")->as<std::string>(),
         "not a key of a study: its excitation is always designed ([excitation])");
  if (s.identification.design) {
    if (s.trajectory.mode != TrajectoryMode::fourier)
      fail(src, "identification.design", "true", "needs trajectory.mode = fourier (it designs its coefficients)");
    for (const std::string& key : fourier_coefficient_keys(0))
      if (src.find(key) != nullptr)
        fail(src, key, format_number(src.find(key)->as<double>()),
             "not allowed with identification.design = true (the design chooses it)");
  }
  // Fourier coefficients beyond `harmonics` must not be given (they would be silently unused).
  if (s.trajectory.mode == TrajectoryMode::fourier)
    for (const std::string& key : fourier_coefficient_keys(s.trajectory.harmonics))
      if (src.find(key) != nullptr)
        fail(src, key, format_number(src.find(key)->as<double>()),
             "harmonic " + key.substr(key.rfind('_') + 1) + " exceeds trajectory.harmonics = " +
                 std::to_string(s.trajectory.harmonics));
  check_limits_given(src, s);
  if (kind == StudyKind::identification || kind == StudyKind::study) check_data_keys(src, s);
  try {
    build_scenario(s);
    s.scenario.validate();
    s.sim.validate("sim");
    // The experiment's sensors must fit its controller when it is simulated (not for measured data).
    const bool measured = !s.identification.data.empty() || overrides.count("data") > 0;
    if (kind == StudyKind::identification && !measured) ident::check_experiment(s.scenario, s.experiment, "experiment");
    if (kind == StudyKind::identification && measured) s.experiment.validate("experiment");
    // A study's experiment runs under its identify stage's controller ([excitation] sample_period).
    if (kind == StudyKind::study)
      ident::check_experiment(stage_study(s, StudyKind::identification).scenario, s.experiment, "experiment");
  } catch (const InputError& e) {
    fail_bound(src, e);
  }
  // [uncertainty]: each distribution must parse, relative to its nominal value (after the
  // scenario is built, so that angles are in the units scenario_parameter expects).
  if (kind == StudyKind::study && s.excitation.sample_period < 0.0 && s.excitation.sample_period != -1.0)
    fail(src, "excitation.sample_period", format_number(s.excitation.sample_period), "must be >= 0 s, or -1 for the [controller]'s");
  if (kind == StudyKind::study && s.trajectory.mode == TrajectoryMode::fourier)
    fail(src, "trajectory.mode", "fourier", "must be times or limits in a study: [trajectory] is the move that is tuned "
                                            "([excitation] describes the identification experiment)");
  const std::vector<std::string> uncertain_names = sim::quantity_names(sim::kUncertain);
  if (kind == StudyKind::robustness || kind == StudyKind::tuning || kind == StudyKind::study)
    for (std::size_t i = 0; i < uncertain_names.size(); ++i) {
      const std::string& name = uncertain_names[i];
      const std::string key = "uncertainty." + name;
      if (s.uncertainty[i].empty()) continue;
      try {
        robust::Distribution d =
            robust::parse_distribution(s.uncertainty[i], robust::scenario_parameter(s.scenario, name), key);
        d.validate(key);
        // Only non-physical draws would be left: no policy can help (resample would never end).
        const robust::PhysicalRange range = robust::physical_range(name);
        if (s.uncertainty[i] != "fixed" && !range.contains(d.quantile(1.0 - 1e-9)))
          throw InputError(key + " = " + s.uncertainty[i] + ": no draw is physical (" + name + " " + range.rule() + ")");
      } catch (const InputError& e) {
        const std::string message = e.what();
        throw InputError(src.where(key) + ": " + message);
      }
    }
  return s;
}

std::vector<robust::UncertainParameter> uncertain_parameters(const SimulationStudy& study) {
  std::vector<robust::UncertainParameter> out;
  const std::vector<std::string> names = sim::quantity_names(sim::kUncertain);
  for (std::size_t i = 0; i < names.size(); ++i) {
    const std::string& text = study.uncertainty[i];
    if (text.empty() || text == "fixed") continue;
    out.push_back({names[i],
                   robust::parse_distribution(text, robust::scenario_parameter(study.scenario, names[i]),
                                              "uncertainty." + names[i]),
                   text, study.non_physical});
  }
  return out;
}

std::optional<robust::CorrelatedParameters> identified_uncertainty(SimulationStudy& study) {
  if (study.uncertainty_from_identification.empty()) return std::nullopt;
  std::filesystem::path path = study.uncertainty_from_identification;
  if (path.is_relative()) path = (std::filesystem::path(study.file).parent_path() / path).lexically_normal();
  return use_identified_uncertainty(study, report::read_identification_estimates(path.string()));
}

robust::CorrelatedParameters use_identified_uncertainty(SimulationStudy& study, robust::CorrelatedParameters correlated) {
  correlated.non_physical = study.non_physical;
  // The nominal plant is the identification's estimate, around which the samples vary.
  for (std::size_t d = 0; d < correlated.names.size(); ++d)
    robust::plant_parameter(study.scenario.plant, correlated.names[d]) = correlated.mean[static_cast<Eigen::Index>(d)];
  const std::vector<std::string> names = sim::quantity_names(sim::kUncertain);
  for (const std::string& name : correlated.names)
    for (std::size_t i = 0; i < names.size(); ++i)
      if (name == names[i] && !study.uncertainty[i].empty() && study.uncertainty[i] != "fixed")
        throw InputError(study.file + ": uncertainty." + name + " = " + study.uncertainty[i] + ": " + name +
                         " already varies with the covariance of " + correlated.source);
  return correlated;
}

SimulationStudy stage_study(const SimulationStudy& pipeline, StudyKind kind) {
  SimulationStudy s = pipeline;
  s.kind = kind;
  if (kind == StudyKind::identification) {
    // The experiment: a Fourier excitation designed by the identify stage (unless data is given).
    s.trajectory.mode = TrajectoryMode::fourier;
    s.trajectory.base_frequency = pipeline.excitation.base_frequency;
    s.trajectory.harmonics = pipeline.excitation.harmonics;
    s.trajectory.a = s.trajectory.b = trajectory::FourierTrajectory::zero_coefficients();
    s.identification.design = s.identification.data.empty();
    s.sim.t_end = pipeline.excitation.duration;
    s.scenario.reference = s.trajectory.make("excitation");
    s.scenario.initial_offset = Vec2::Zero();
    if (pipeline.excitation.sample_period >= 0.0 &&
        pipeline.excitation.sample_period != pipeline.scenario.controller.digital.sample_period) {
      control::DigitalOptions& d = s.scenario.controller.digital;
      if (pipeline.excitation.sample_period == 0.0) d = control::DigitalOptions{};  // continuous, exact angles
      else d.sample_period = pipeline.excitation.sample_period;
    }
  }
  // What the stage's study file can say: the sections of its kind; the others are at their defaults
  // there, and so here (e.g. a tune stage's ensembles use the default robustness.seed).
  const SimulationStudy defaults;
  const auto lacks = [kind](const char* section) { return !in_kind(std::string(section) + ".", kind); };
  if (lacks("robustness")) s.robustness = defaults.robustness;
  if (lacks("tuning")) s.tuning = defaults.tuning;
  if (lacks("identification")) s.identification = defaults.identification;
  if (lacks("excitation")) s.excitation = defaults.excitation;
  if (lacks("experiment")) s.experiment = defaults.experiment;
  if (lacks("uncertainty")) {
    s.uncertainty = defaults.uncertainty;
    s.uncertainty_from_identification = defaults.uncertainty_from_identification;
    s.non_physical = defaults.non_physical;
  }
  return s;
}

namespace {
// `text` for one comment line of an INI file: control characters (a newline in a file name would
// end the comment and start a key) written as \xNN.
std::string comment_text(std::string_view text) {
  std::string out;
  for (const char c : text) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7f) {
      char escaped[5];
      std::snprintf(escaped, sizeof escaped, "\\x%02x", u);
      out += escaped;
    } else {
      out += c;
    }
  }
  return out;
}
}  // namespace

std::string resolved_ini(const SimulationStudy& s) {
  const char* command = command_name(s.kind);
  std::ostringstream out;
  out << "# Resolved configuration of study '" << s.name << "' (from " << comment_text(s.file) << ").\n"
      << "# Every key has its effective value; `flgrip " << command << " resolved.ini` repeats the run.\n";
  for (const std::string& section : sections_of(s.kind)) {
    out << "\n[" << section << "]\n";
    for (const Key& k : keys()) {
      if (k.key.rfind(section + ".", 0) != 0) continue;
      const std::string name = k.key.substr(section.size() + 1);
      if (k.key == "study.include") {  // resolved.ini is self-contained: the included values are written out
        if (!s.include.empty()) out << "# include = " << s.include << " (its values are resolved below)\n";
        continue;
      }
      if (k.type == KeyType::number) {
        if (!group_active(k.group, s)) continue;
        // Only the harmonics in use of a Fourier excitation.
        if (k.group == Group::fourier && k.key != "trajectory.base_frequency") {
          const int harmonic = std::stoi(k.key.substr(k.key.rfind('_') + 1));
          if (harmonic > s.trajectory.harmonics || s.identification.design) continue;
        }
        out << name << " = " << format_number(key_value(k, s)) << "\n";
        continue;
      }
      if (k.type == KeyType::flag && s.kind == StudyKind::study && k.key == "identification.design") continue;  // implied
      if (k.key == "trajectory.harmonics" && s.trajectory.mode != TrajectoryMode::fourier) continue;
      const std::string value = k.print(s);
      if (k.type == KeyType::text && value.empty() && k.choices.empty() && k.key != "output.dir") continue;  // left empty
      out << name << " = " << value << "\n";
    }
  }
  return out.str();
}

std::string excitation_ini(const SimulationStudy& study, const trajectory::FourierTrajectory& excitation) {
  S s = study;
  s.trajectory.mode = TrajectoryMode::fourier;
  s.trajectory.q_start = excitation.q0();
  s.trajectory.base_frequency = excitation.base_frequency();
  s.trajectory.harmonics = excitation.harmonics();
  s.trajectory.a = excitation.a();
  s.trajectory.b = excitation.b();
  s.identification.design = false;
  std::ostringstream out;
  out << "# The Fourier excitation of identify study '" << s.name << "' (from " << comment_text(s.file) << ").\n"
      << "# `[study] include = excitation.ini` (or this section pasted) makes a study's reference repeat it.\n"
      << "\n[trajectory]\n";
  for (const Key& k : keys()) {
    if (k.key.rfind("trajectory.", 0) != 0 || k.key.find("_offset_deg") != std::string::npos) continue;
    const std::string name = k.key.substr(std::string("trajectory.").size());
    if (k.type == KeyType::number) {
      if (!group_active(k.group, s)) continue;
      if (k.group == Group::fourier && k.key != "trajectory.base_frequency" &&
          std::stoi(k.key.substr(k.key.rfind('_') + 1)) > s.trajectory.harmonics)
        continue;
      out << name << " = " << format_number(key_value(k, s)) << "\n";
    } else {
      out << name << " = " << k.print(s) << "\n";
    }
  }
  return out.str();
}

}  // namespace flgrip::cli
