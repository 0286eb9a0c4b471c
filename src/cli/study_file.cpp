#include "cli/study_file.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <sstream>
#include <vector>

#include "core/error.hpp"

namespace flgrip::cli {
namespace {

enum class Rule { finite, non_negative, positive, positive_or_inf };
// Keys that only apply in one mode of the study.
enum class Group { always, damping, direct, times, limits };

struct NumberKey {
  std::string key, unit, help;
  Rule rule;
  Group group;
  std::function<double&(SimulationStudy&)> ref;
  bool defaults_to_plant = false;  // controller_model keys: default is the plant's value
};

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
    case Group::always: return "";
  }
  return "";
}

void add_parameter_keys(std::vector<NumberKey>& keys, const std::string& section,
                        std::function<model::Parameters&(SimulationStudy&)> sel, bool model) {
  const auto add = [&](const char* name, const char* unit, const char* help, Rule rule,
                       std::function<double&(model::Parameters&)> field) {
    keys.push_back({section + "." + name, unit, help, rule, Group::always,
                    [sel, field](SimulationStudy& s) -> double& { return field(sel(s)); }, model});
  };
  using P = model::Parameters;
  add("m1", "kg", "mass of link 1", Rule::positive, [](P& p) -> double& { return p.m1; });
  add("l1", "m", "length of link 1", Rule::positive, [](P& p) -> double& { return p.l1; });
  add("m2", "kg", "mass of link 2", Rule::positive, [](P& p) -> double& { return p.m2; });
  add("l2", "m", "length of link 2", Rule::positive, [](P& p) -> double& { return p.l2; });
  add("g", "m/s^2", "gravity along -y (0 = none)", Rule::non_negative, [](P& p) -> double& { return p.g; });
  add("payload_mass", "kg", "point mass at the tip", Rule::non_negative,
      [](P& p) -> double& { return p.payload_mass; });
  add("viscous1", "N m s/rad", "viscous friction, joint 1", Rule::non_negative,
      [](P& p) -> double& { return p.viscous[0]; });
  add("viscous2", "N m s/rad", "viscous friction, joint 2", Rule::non_negative,
      [](P& p) -> double& { return p.viscous[1]; });
  add("coulomb1", "N m", "Coulomb friction, joint 1", Rule::non_negative,
      [](P& p) -> double& { return p.coulomb[0]; });
  add("coulomb2", "N m", "Coulomb friction, joint 2", Rule::non_negative,
      [](P& p) -> double& { return p.coulomb[1]; });
  add("coulomb_velocity", "rad/s", "tanh smoothing velocity of Coulomb friction", Rule::positive,
      [](P& p) -> double& { return p.coulomb_velocity; });
}

const std::vector<NumberKey>& number_keys() {
  static const std::vector<NumberKey> keys = [] {
    std::vector<NumberKey> k;
    add_parameter_keys(k, "plant", [](SimulationStudy& s) -> model::Parameters& { return s.scenario.plant; }, false);
    add_parameter_keys(k, "controller_model",
                       [](SimulationStudy& s) -> model::Parameters& { return s.scenario.controller.model; }, true);
    const auto add = [&](std::string key, const char* unit, std::string help, Rule rule, Group group,
                         std::function<double&(SimulationStudy&)> ref) {
      k.push_back({std::move(key), unit, std::move(help), rule, group, std::move(ref)});
    };
    using S = SimulationStudy;
    for (int i = 0; i < 2; ++i) {
      const std::string n = std::to_string(i + 1);
      add("controller.zeta" + n, "-", "damping ratio of joint " + n + " (paper eq. 29)", Rule::non_negative, Group::damping,
          [i](S& s) -> double& { return s.gains.zeta[i]; });
      add("controller.omega0_" + n, "rad/s", "natural frequency of joint " + n + " (paper eq. 29)", Rule::non_negative,
          Group::damping, [i](S& s) -> double& { return s.gains.omega0[i]; });
      add("controller.kp" + n, "1/s^2", "proportional gain of joint " + n, Rule::non_negative, Group::direct,
          [i](S& s) -> double& { return s.gains.kp[i]; });
      add("controller.kd" + n, "1/s", "derivative gain of joint " + n, Rule::non_negative, Group::direct,
          [i](S& s) -> double& { return s.gains.kd[i]; });
    }
    for (int i = 0; i < 2; ++i) {
      const std::string n = std::to_string(i + 1);
      add("controller.ki" + n, "1/s^3", "integral gain of joint " + n + " (0 = none)", Rule::non_negative, Group::always,
          [i](S& s) -> double& { return s.scenario.controller.gains.ki[i]; });
      add("controller.tau_max" + n, "N m", "torque limit of joint " + n + " (inf = none)", Rule::positive_or_inf, Group::always,
          [i](S& s) -> double& { return s.scenario.controller.tau_max[i]; });
    }
    add("controller.sample_period", "s", "digital controller period Ts (0 = continuous)", Rule::non_negative,
        Group::always, [](S& s) -> double& { return s.scenario.controller.digital.sample_period; });
    add("controller.encoder_resolution_deg", "deg", "encoder quantum (0 = exact angles)", Rule::non_negative,
        Group::always, [](S& s) -> double& { return s.scenario.controller.digital.encoder_resolution; });
    add("controller.noise_std_deg", "deg", "Gaussian noise on measured angles", Rule::non_negative, Group::always,
        [](S& s) -> double& { return s.scenario.controller.digital.noise_std; });
    for (int i = 0; i < 2; ++i) {
      const std::string n = std::to_string(i + 1);
      add("trajectory.q" + n + "_start_deg", "deg", "start angle of joint " + n, Rule::finite, Group::always,
          [i](S& s) -> double& { return s.trajectory.q_start_deg[i]; });
      add("trajectory.q" + n + "_goal_deg", "deg", "goal angle of joint " + n, Rule::finite, Group::always,
          [i](S& s) -> double& { return s.trajectory.q_goal_deg[i]; });
    }
    add("trajectory.tf", "s", "duration of the move Tf", Rule::positive, Group::times,
        [](S& s) -> double& { return s.trajectory.tf; });
    add("trajectory.ta", "s", "acceleration time Ta (<= tf/2)", Rule::positive, Group::times,
        [](S& s) -> double& { return s.trajectory.ta; });
    for (int i = 0; i < 2; ++i) {
      const std::string n = std::to_string(i + 1);
      add("trajectory.v" + n + "_max_deg_s", "deg/s", "velocity limit of joint " + n, Rule::positive, Group::limits,
          [i](S& s) -> double& { return s.trajectory.v_max_deg_s[i]; });
      add("trajectory.a" + n + "_max_deg_s2", "deg/s^2", "acceleration limit of joint " + n, Rule::positive, Group::limits,
          [i](S& s) -> double& { return s.trajectory.a_max_deg_s2[i]; });
    }
    for (int i = 0; i < 2; ++i) {
      const std::string n = std::to_string(i + 1);
      add("trajectory.q" + n + "_offset_deg", "deg", "initial error of joint " + n + ": q(0) = q_start + offset", Rule::finite,
          Group::always, [i](S& s) -> double& { return s.trajectory.offset_deg[i]; });
    }
    add("sim.t_end", "s", "simulated time", Rule::positive, Group::always, [](S& s) -> double& { return s.sim.t_end; });
    add("sim.rtol", "-", "relative tolerance", Rule::positive, Group::always, [](S& s) -> double& { return s.sim.rtol; });
    add("sim.atol", "rad", "absolute tolerance (on the errors e, de)", Rule::positive, Group::always,
        [](S& s) -> double& { return s.sim.atol; });
    add("sim.output_dt", "s", "spacing of trajectory.csv rows", Rule::positive, Group::always,
        [](S& s) -> double& { return s.sim.output_dt; });
    return k;
  }();
  return keys;
}

struct TextKey {
  std::string key, help;
  std::vector<std::string> choices;  // empty = free text
};

const std::vector<TextKey>& text_keys() {
  static const std::vector<TextKey> keys = {
      {"study.name", "study name; default: the file name without .ini", {}},
      {"study.description", "one line shown in the report", {}},
      {"controller.law", "control law", {"fl-pd", "computed-torque", "none"}},
      {"controller.gains", "gain form: damping (zeta, omega0) or direct (kp, kd)", {"damping", "direct"}},
      {"controller.velocity", "digital velocity estimate: backward difference of measured angles, or the true state",
       {"difference", "state"}},
      {"trajectory.mode", "times (tf, ta as in the paper) or limits (time-optimal from v_max, a_max)",
       {"times", "limits"}},
      {"sim.integrator", "dopri5 (fast, dense output), rkf78 (fewest RHS calls, coarser peaks) or cvodes (reference)",
       {"dopri5", "rkf78", "cvodes"}},
      {"output.dir", "output directory; default results/<study name>", {}},
      {"output.plots", "make PNG/SVG figures with gnuplot", {"true", "false"}},
  };
  return keys;
}

struct IntegerKey {
  std::string key, help;
  long long min, max;
};

const std::vector<IntegerKey>& integer_keys() {
  static const std::vector<IntegerKey> keys = {
      {"controller.delay_samples", "computation delay in samples (0 or 1; needs sample_period > 0)", 0, 1},
      {"controller.noise_seed", "seed of the measurement noise", 0, (1LL << 62)},
      {"sim.max_steps", "integrator step limit per simulation", 1, (1LL << 62)},
  };
  return keys;
}

const std::vector<std::string>& known_sections() {
  static const std::vector<std::string> s = {"study", "plant", "controller_model", "controller", "trajectory",
                                             "sim", "output"};
  return s;
}

std::string default_text(const NumberKey& k) {
  if (k.defaults_to_plant) return "the plant's value";
  SimulationStudy defaults;
  defaults.sim.output_dt = 1e-3;
  return format_number(k.ref(defaults));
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

FileIndex index_file(const std::string& file, const std::string& text) {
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
      for (const std::string& s : known_sections()) known = known || s == section;
      if (!known) {
        std::string list;
        for (const std::string& s : known_sections()) list += (list.empty() ? "" : ", ") + s;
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

// Looks up a key's value: command-line override first, then the file.
class Source {
 public:
  Source(const FileIndex& idx, const po::variables_map& cli, const po::variables_map& file)
      : idx_(idx), cli_(cli), file_(file) {}

  const po::variable_value* find(const std::string& key) const {
    if (cli_.count(key) && !cli_[key].defaulted()) return &cli_[key];
    if (file_.count(key) && !file_[key].defaulted()) return &file_[key];
    return nullptr;
  }
  /// "file:line" or "command line (--key)".
  std::string where(const std::string& key) const {
    if (cli_.count(key) && !cli_[key].defaulted()) return "command line (--" + key + ")";
    const auto it = idx_.line_of.find(key);
    return it == idx_.line_of.end() ? idx_.file : idx_.file + ":" + std::to_string(it->second);
  }
  const FileIndex& index() const { return idx_; }

 private:
  const FileIndex& idx_;
  const po::variables_map& cli_;
  const po::variables_map& file_;
};

[[noreturn]] void fail(const Source& src, const std::string& key, const std::string& value, const std::string& rule) {
  throw InputError(src.where(key) + ": " + key + " = " + value + ": " + rule);
}

// Maps a library validation message "section: field = value: rule" to the key's location.
[[noreturn]] void relocate(const Source& src, const InputError& e) {
  std::string msg = e.what();
  const auto colon = msg.find(": ");
  if (colon != std::string::npos) {
    std::string section = msg.substr(0, colon);
    if (const auto p = section.find(" ("); p != std::string::npos) section = section.substr(0, p);
    const std::string rest = msg.substr(colon + 2);
    const auto eq = rest.find(" = ");
    if (eq != std::string::npos) {
      std::string key = section + "." + rest.substr(0, eq), tail = rest.substr(eq);
      // Fields that the study file gives in degrees: name the key and show the value as given.
      for (const char* field : {"controller.encoder_resolution", "controller.noise_std"}) {
        if (key != field) continue;
        key += "_deg";
        const std::string value_and_rule = rest.substr(eq + 3);
        const auto end = value_and_rule.find(": ");
        tail = " = " + format_number(rad_to_deg(std::strtod(value_and_rule.c_str(), nullptr))) +
               value_and_rule.substr(end == std::string::npos ? value_and_rule.size() : end);
      }
      throw InputError(src.where(key) + ": " + key + tail);
    }
  }
  throw InputError(src.index().file + ": " + msg);
}

bool group_active(Group g, const SimulationStudy& s) {
  switch (g) {
    case Group::always: return true;
    case Group::damping: return s.gains.form == "damping";
    case Group::direct: return s.gains.form == "direct";
    case Group::times: return s.trajectory.mode == "times";
    case Group::limits: return s.trajectory.mode == "limits";
  }
  return true;
}

void build_scenario(SimulationStudy& s) {
  const TrajectorySpec& t = s.trajectory;
  const Vec2 q0(deg_to_rad(t.q_start_deg[0]), deg_to_rad(t.q_start_deg[1]));
  const Vec2 qf(deg_to_rad(t.q_goal_deg[0]), deg_to_rad(t.q_goal_deg[1]));
  if (t.mode == "times") {
    s.scenario.reference = trajectory::TrapezoidTrajectory::from_times(q0, qf, t.tf, t.ta, "trajectory");
  } else {
    for (int i = 0; i < 2; ++i) {
      const std::string n = std::to_string(i + 1);
      if (!std::isfinite(t.v_max_deg_s[i]))
        throw InputError("trajectory: v" + n + "_max_deg_s = inf: must be given when mode = limits");
      if (!std::isfinite(t.a_max_deg_s2[i]))
        throw InputError("trajectory: a" + n + "_max_deg_s2 = inf: must be given when mode = limits");
    }
    s.scenario.reference = trajectory::TrapezoidTrajectory::from_limits(
        q0, qf, t.v_max_deg_s * (kPi / 180.0), t.a_max_deg_s2 * (kPi / 180.0), 1e-3, "trajectory");
  }
  s.scenario.initial_offset = t.offset_deg * (kPi / 180.0);
  control::Gains& g = s.scenario.controller.gains;
  const Vec2 ki = g.ki;
  if (s.gains.form == "damping") {
    g = control::Gains::from_damping(s.gains.zeta, s.gains.omega0);
  } else {
    g.kp = s.gains.kp;
    g.kd = s.gains.kd;
  }
  g.ki = ki;
}

}  // namespace

po::options_description simulation_study_options() {
  po::options_description desc("Study keys ([section] key = value in the study file, or --section.key value)", 110, 60);
  for (const TextKey& k : text_keys()) {
    std::string help = k.help;
    if (!k.choices.empty()) {
      help += " {";
      for (std::size_t i = 0; i < k.choices.size(); ++i) help += (i ? "|" : "") + k.choices[i];
      help += "} (default " + k.choices[0] + ")";
    }
    desc.add_options()(k.key.c_str(), po::value<std::string>()->value_name("TEXT"), help.c_str());
  }
  for (const IntegerKey& k : integer_keys()) {
    SimulationStudy d;
    const long long def = k.key == "sim.max_steps" ? d.sim.max_steps
                          : k.key == "controller.noise_seed" ? static_cast<long long>(d.scenario.controller.digital.noise_seed)
                                                             : d.scenario.controller.digital.delay_samples;
    const std::string help = k.help + " (default " + std::to_string(def) + ")";
    desc.add_options()(k.key.c_str(), po::value<long long>()->value_name("N"), help.c_str());
  }
  for (const NumberKey& k : number_keys()) {
    std::string help = k.help + " [" + k.unit + "] (default " + default_text(k) + ")";
    if (k.group != Group::always) help += std::string("; only with ") + group_text(k.group);
    desc.add_options()(k.key.c_str(), po::value<double>()->value_name("X"), help.c_str());
  }
  return desc;
}

SimulationStudy load_simulation_study(const std::string& file, const po::variables_map& overrides) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file + ": cannot open study file: " + std::strerror(errno));
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  const FileIndex idx = index_file(file, text);
  if (idx.key_lines == 0)
    throw InputError(file + ": no keys: a study file needs at least one [section] with key = value");

  po::variables_map file_vm;
  const po::options_description desc = simulation_study_options();
  try {
    std::istringstream stream(text);
    po::store(po::parse_config_file(stream, desc, /*allow_unregistered=*/false), file_vm);
  } catch (const po::unknown_option& e) {
    const std::string key = e.get_option_name();
    const auto it = idx.line_of.find(key);
    throw InputError((it == idx.line_of.end() ? file : file + ":" + std::to_string(it->second)) + ": unknown key " +
                     key + ": not a study key (flgrip simulate --help lists them)");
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
                     " = " + value + ": must be a number");
  } catch (const po::error& e) {
    throw InputError(file + ": " + e.what());
  }
  const Source src(idx, overrides, file_vm);

  SimulationStudy s;
  s.file = file;
  s.sim.output_dt = 1e-3;
  // Text keys first: they select which number keys apply.
  for (const TextKey& k : text_keys()) {
    const po::variable_value* v = src.find(k.key);
    if (v == nullptr) continue;
    const std::string value = v->as<std::string>();
    if (!k.choices.empty()) {
      bool ok = false;
      std::string list;
      for (const std::string& c : k.choices) {
        ok = ok || c == value;
        list += (list.empty() ? "" : ", ") + c;
      }
      if (!ok) fail(src, k.key, value, "must be one of " + list);
    }
    if (k.key == "study.name") s.name = value;
    else if (k.key == "study.description") s.description = value;
    else if (k.key == "controller.law") s.scenario.controller.law = control::parse_control_law(value, k.key);
    else if (k.key == "controller.gains") s.gains.form = value;
    else if (k.key == "controller.velocity")
      s.scenario.controller.digital.velocity = control::parse_velocity_estimate(value, k.key);
    else if (k.key == "trajectory.mode") s.trajectory.mode = value;
    else if (k.key == "sim.integrator") s.sim.integrator = sim::parse_integrator(value, k.key);
    else if (k.key == "output.dir") s.output_dir = value;
    else if (k.key == "output.plots") s.plots = value == "true";
  }
  if (s.name.empty()) s.name = std::filesystem::path(file).stem().string();
  for (char c : s.name)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.'))
      fail(src, "study.name", s.name, "may contain only letters, digits, '-', '_' and '.'");
  if (s.output_dir.empty()) s.output_dir = std::filesystem::path("results") / s.name;

  for (const IntegerKey& k : integer_keys()) {
    const po::variable_value* v = src.find(k.key);
    if (v == nullptr) continue;
    const long long value = v->as<long long>();
    if (value < k.min || value > k.max)
      fail(src, k.key, std::to_string(value), "must be an integer in [" + std::to_string(k.min) + ", " +
                                                  std::to_string(k.max) + "]");
    if (k.key == "controller.delay_samples") s.scenario.controller.digital.delay_samples = static_cast<int>(value);
    else if (k.key == "controller.noise_seed") s.scenario.controller.digital.noise_seed = static_cast<std::uint64_t>(value);
    else if (k.key == "sim.max_steps") s.sim.max_steps = value;
  }

  std::vector<const NumberKey*> model_defaults;
  for (const NumberKey& k : number_keys()) {
    const po::variable_value* v = src.find(k.key);
    if (v == nullptr) {
      if (k.defaults_to_plant) model_defaults.push_back(&k);
      continue;
    }
    const double value = v->as<double>();
    if (!group_active(k.group, s))
      fail(src, k.key, format_number(value), std::string("applies only with ") + group_text(k.group));
    if (!obeys(k.rule, value)) fail(src, k.key, format_number(value), rule_text(k.rule));
    k.ref(s) = value;
  }
  // Unset controller_model keys take the plant's value: by default the controller knows the plant.
  for (const NumberKey* k : model_defaults) {
    const std::string plant_key = "plant." + k->key.substr(k->key.find('.') + 1);
    for (const NumberKey& p : number_keys())
      if (p.key == plant_key) k->ref(s) = p.ref(s);
  }
  // Degrees to radians for the digital measurement keys.
  control::DigitalOptions& d = s.scenario.controller.digital;
  d.encoder_resolution = deg_to_rad(d.encoder_resolution);
  d.noise_std = deg_to_rad(d.noise_std);
  try {
    build_scenario(s);
    s.scenario.validate();
    s.sim.validate("sim");
  } catch (const InputError& e) {
    relocate(src, e);
  }
  return s;
}

std::string resolved_ini(const SimulationStudy& s_in) {
  SimulationStudy s = s_in;
  control::DigitalOptions& d = s.scenario.controller.digital;
  d.encoder_resolution = rad_to_deg(d.encoder_resolution);
  d.noise_std = rad_to_deg(d.noise_std);
  std::ostringstream out;
  out << "# Resolved configuration of study '" << s.name << "' (from " << s.file << ").\n"
      << "# Every key has its effective value; `flgrip simulate resolved.ini` repeats the run.\n";
  const std::map<std::string, std::string> text = {
      {"study.name", s.name},
      {"study.description", s.description},
      {"controller.law", std::string(control::to_string(s.scenario.controller.law))},
      {"controller.gains", s.gains.form},
      {"controller.velocity", std::string(control::to_string(d.velocity))},
      {"trajectory.mode", s.trajectory.mode},
      {"sim.integrator", std::string(sim::to_string(s.sim.integrator))},
      {"output.dir", s.output_dir.string()},
      {"output.plots", s.plots ? "true" : "false"},
  };
  const std::map<std::string, std::string> integers = {
      {"controller.delay_samples", std::to_string(d.delay_samples)},
      {"controller.noise_seed", std::to_string(d.noise_seed)},
      {"sim.max_steps", std::to_string(s.sim.max_steps)},
  };
  for (const std::string& section : known_sections()) {
    out << "\n[" << section << "]\n";
    const auto in_section = [&](const std::string& key) { return key.rfind(section + ".", 0) == 0; };
    const auto name = [&](const std::string& key) { return key.substr(section.size() + 1); };
    for (const TextKey& k : text_keys())
      if (in_section(k.key) && !(k.key == "study.description" && s.description.empty()))
        out << name(k.key) << " = " << text.at(k.key) << "\n";
    for (const IntegerKey& k : integer_keys())
      if (in_section(k.key)) out << name(k.key) << " = " << integers.at(k.key) << "\n";
    for (const NumberKey& k : number_keys())
      if (in_section(k.key) && group_active(k.group, s)) out << name(k.key) << " = " << format_number(k.ref(s)) << "\n";
  }
  return out.str();
}

}  // namespace flgrip::cli
