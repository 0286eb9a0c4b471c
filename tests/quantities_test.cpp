// The table of named quantities (sim/quantities.hpp) and the enum names helper
// (core/enum_names.hpp): every entry's get/set, the names users give today, the messages for
// names that are unknown or do not apply, and the study keys the loader accepts.
#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "flgrip/cli/study_file.hpp"
#include "flgrip/control/controller.hpp"
#include "flgrip/core/enum_names.hpp"
#include "flgrip/core/error.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/model/parameters.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/robust/sampling.hpp"
#include "flgrip/sim/quantities.hpp"
#include "flgrip/sim/sensitivity.hpp"
#include "flgrip/tune/algorithms.hpp"
#include "flgrip/tune/tuning.hpp"

namespace flgrip {
namespace {

template <class F>
std::string message_of(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(nothing thrown)";
}

// A scenario where every quantity applies: a digital controller with a delay, friction in the plant.
sim::Scenario full_scenario() {
  sim::Scenario sc;
  sc.controller.digital.sample_period = 1e-3;
  sc.controller.digital.delay_samples = 1;
  sc.controller.digital.noise_std = deg_to_rad(0.01);
  sc.controller.digital.encoder_resolution = deg_to_rad(0.05);
  sc.plant.viscous = Vec2(1e-5, 2e-5);
  sc.plant.coulomb = Vec2(3e-5, 4e-5);
  sc.plant.payload_mass = 1e-3;
  sc.controller.gains.ki = Vec2(5.0, 6.0);
  return sc;
}

// Whether setting `a` may move `b`: the gains of one joint are one thing in two forms (Kp, Kd or
// omega0, zeta), and a tuning variable recomputes the gains from (omega0, zeta).
bool coupled(const sim::Quantity& a, const sim::Quantity& b) {
  const auto gain = [](const sim::Quantity& q) { return q.part == "controller"; };
  return (gain(a) || a.is(sim::kTunable)) && gain(b);
}

TEST(Quantities, EveryEntrysSetIsReadBackByItsGetAndMovesNothingElse) {
  int checked = 0;
  for (const sim::Quantity& q : sim::quantities()) {
    SCOPED_TRACE(std::string(q.name));
    sim::Scenario sc = full_scenario();
    const double before = q.get(sc);
    ASSERT_TRUE(std::isfinite(before));
    // A new value inside the physical range; delay_samples is 0 or 1.
    const double value = q.name == "delay_samples" ? 0.0 : q.name == "ta" ? 0.8 * before : 1.25 * before + 0.5;
    ASSERT_TRUE(q.range.contains(value));
    q.set(sc, value);
    EXPECT_DOUBLE_EQ(q.get(sc), value);  // within 4 ulps: degrees and (omega0, zeta) convert
    const sim::Scenario reference = full_scenario();
    for (const sim::Quantity& other : sim::quantities()) {
      if (&other == &q || coupled(q, other)) continue;
      EXPECT_DOUBLE_EQ(other.get(sc), other.get(reference)) << "setting " << q.name << " moved " << other.name;
    }
    if (q.parameter != nullptr) {  // the same field of any model::Parameters
      model::Parameters p;
      q.parameter(p) = value;
      sim::Scenario with;
      with.plant = p;
      EXPECT_EQ(q.get(with), value);
    }
    ++checked;
  }
  EXPECT_EQ(checked, static_cast<int>(sim::quantities().size()));
}

TEST(Quantities, TheNamesUsersGiveKeepTheirSpelling) {
  EXPECT_EQ(sim::quantity_names_text(sim::kUncertain),
            "m1, l1, m2, l2, g, payload_mass, viscous1, viscous2, coulomb1, coulomb2, sample_period, noise_std_deg, "
            "delay_samples");
  EXPECT_EQ(robust::uncertain_parameter_names(), sim::quantity_names(sim::kUncertain));
  EXPECT_EQ(sim::quantity_names_text(sim::kTunable), "omega0_1, omega0_2, zeta1, zeta2, ta");
  EXPECT_EQ(sim::quantity_names_text(sim::kIdentified), "m1, l1, m2, l2, g, payload_mass, viscous1, viscous2, coulomb1, coulomb2");
  // Every parameter an identification estimates may be listed in its estimates.json.
  ident::Unknowns all;
  all.payload = all.friction = true;
  for (const std::string& name : ident::parameter_names(all)) {
    const sim::Quantity* q = sim::find_quantity(name);
    ASSERT_NE(q, nullptr) << name;
    EXPECT_TRUE(q->is(sim::kIdentified)) << name;
    EXPECT_NE(q->parameter, nullptr) << name;
  }
  // Each tuning variable is one the smooth evaluation differentiates: its coordinates on double and
  // on Dual are the same field of a tuning point, and no two variables share one.
  sim::TuningPoint p;
  sim::TuningPointTpl<sim::Dual> d;
  double value = 0.0;
  for (const std::string& name : sim::quantity_names(sim::kTunable)) {
    const sim::Quantity& q = sim::quantity(name, sim::kTunable, "", "");
    ASSERT_NE(q.coordinate, nullptr) << name;
    ASSERT_NE(q.dual_coordinate, nullptr) << name;
    value += 1.0;
    q.coordinate(p) = value;
    q.dual_coordinate(d) = sim::Dual(value);
    const bool gain_or_ta = name == "omega0_1" || name == "omega0_2" || name == "zeta1" || name == "zeta2" || name == "ta";
    EXPECT_EQ(sim::is_law_parameter(q), !gain_or_ta) << name;  // the others are the law's own
  }
  value = 0.0;
  for (const std::string& name : sim::quantity_names(sim::kTunable)) {
    const sim::Quantity& q = sim::quantity(name, sim::kTunable, "", "");
    value += 1.0;
    EXPECT_EQ(q.coordinate(p), value) << name;
    EXPECT_EQ(q.dual_coordinate(d).v, value) << name;
  }
  EXPECT_EQ(Vec2(d.omega0[0].v, d.omega0[1].v), p.omega0);
  EXPECT_EQ(Vec2(d.zeta[0].v, d.zeta[1].v), p.zeta);
  EXPECT_EQ(d.ta.v, p.ta);
  EXPECT_EQ(sim::law_parameter_quantities().size(), sim::count_quantities(sim::kTunable) - 5);  // none today
}

TEST(Quantities, AnUnknownOrNonApplicableNameIsAnInputErrorListingTheValidNames) {
  EXPECT_EQ(message_of([] { sim::quantity("mass", sim::kUncertain, "study.ini:3", "uncertainty"); }),
            "study.ini:3: uncertainty = mass: must be one of m1, l1, m2, l2, g, payload_mass, viscous1, viscous2, "
            "coulomb1, coulomb2, sample_period, noise_std_deg, delay_samples");
  // Known, but not a plant parameter.
  EXPECT_EQ(message_of([] { sim::quantity("sample_period", sim::kIdentified, "est.json", "names[1]"); }),
            "est.json: names[1] = sample_period: must be one of m1, l1, m2, l2, g, payload_mass, viscous1, viscous2, "
            "coulomb1, coulomb2");
  EXPECT_EQ(message_of([] { sim::quantity("kp1", sim::kTunable, "", "variable"); }),
            "variable = kp1: must be one of omega0_1, omega0_2, zeta1, zeta2, ta");
  EXPECT_EQ(&sim::quantity("zeta2", sim::kTunable, "w", "k"), sim::find_quantity("zeta2"));
  EXPECT_EQ(sim::find_quantity("ta "), nullptr);  // exact names only
}

TEST(Quantities, TheTableNamesAreTheKeysTheStudyLoaderAccepts) {
  const cli::po::options_description desc = cli::study_options(cli::StudyKind::study);
  std::set<std::string> keys;
  for (const auto& option : desc.options()) keys.insert(option->long_name());
  std::set<std::string> uncertainty_keys, tuning_bound_keys;
  for (const std::string& key : keys) {
    if (key.rfind("uncertainty.", 0) == 0 && key != "uncertainty.from_identification" && key != "uncertainty.non_physical")
      uncertainty_keys.insert(key.substr(12));
    const std::string name = key.substr(key.find('.') + 1);
    if (key.rfind("tuning.", 0) == 0 && sim::find_quantity(name) != nullptr) tuning_bound_keys.insert(name);
  }
  const std::vector<std::string> uncertain = sim::quantity_names(sim::kUncertain), tunable = sim::quantity_names(sim::kTunable);
  EXPECT_EQ(uncertainty_keys, std::set<std::string>(uncertain.begin(), uncertain.end()));
  EXPECT_EQ(tuning_bound_keys, std::set<std::string>(tunable.begin(), tunable.end()));
  for (const sim::Quantity& q : sim::quantities()) {
    EXPECT_TRUE(keys.count(std::string(q.study_key))) << q.name << ": " << q.study_key << " is not a study key";
    if (q.parameter != nullptr) {
      EXPECT_EQ(q.study_key, "plant." + std::string(q.name));
      EXPECT_TRUE(keys.count("controller_model." + std::string(q.name))) << q.name;
    }
  }
}

// The loader declares the keys of the table's quantities from the table: the help text, the unit
// and, for plant parameters, the controller_model twin come from the entry (issue 11, step 4).
TEST(Quantities, TheLoaderTakesEachTableKeysHelpAndUnitFromTheTable) {
  const cli::po::options_description desc = cli::study_options(cli::StudyKind::study);
  int checked = 0;
  for (const sim::Quantity& q : sim::quantities()) {
    if (q.parameter == nullptr && q.field == nullptr && q.coordinate == nullptr) continue;
    if (std::string(q.study_key) == "trajectory.ta") continue;  // a time of the move: the loader's own key
    const std::string help = std::string(q.key_help.empty() ? q.what : q.key_help) + " [" + std::string(q.unit) + "]";
    std::vector<std::string> keys = {std::string(q.study_key)};
    if (q.parameter != nullptr) keys.push_back("controller_model." + std::string(q.name));
    for (const std::string& key : keys) {
      const auto* option = desc.find_nothrow(key, false);
      ASSERT_NE(option, nullptr) << key;
      EXPECT_EQ(option->description().rfind(help, 0), 0U) << key << ": " << option->description();
      ++checked;
    }
  }
  EXPECT_GE(checked, 2 * 11 + 13);  // plant and controller_model; the controller's gains and digital values
}

TEST(Quantities, ATuningPointSetsTheGainsOnceFromOmegaAndZeta) {
  sim::Scenario sc;
  sim::TuningPoint p = sim::tuning_point(sc);
  EXPECT_EQ(p.omega0[0], std::sqrt(sc.controller.gains.kp[0]));
  EXPECT_EQ(p.ta, sc.reference.Ta());
  p.omega0[1] = 12.0;
  p.zeta[1] = 0.5;
  p.ta = 1.5;
  const sim::Scenario tuned = sim::with_tuning_point(sc, p);
  EXPECT_EQ(tuned.controller.gains.kp[1], 12.0 * 12.0);         // paper eq. 29, Kp = omega0^2
  EXPECT_EQ(tuned.controller.gains.kd[1], 2.0 * (0.5 * 12.0));  // Kd = 2 zeta omega0
  EXPECT_EQ(tuned.reference.Ta(), 1.5);
  EXPECT_EQ(tuned.reference.Tf(), sc.reference.Tf());
  p.ta = 10.0;  // clipped to Tf / 2
  EXPECT_EQ(sim::with_tuning_point(sc, p).reference.Ta(), 0.5 * sc.reference.Tf());
}

// ---- the enum names helper ------------------------------------------------------------------------

enum class Colour { red, green, blue };
constexpr EnumNames<Colour, 3> kColours{{{Colour::red, "red"}, {Colour::green, "green"}, {Colour::blue, "blue"}}};

TEST(EnumNames, PrintingAndParsingUseTheOneArray) {
  static_assert(enum_name(kColours, Colour::green) == "green");
  static_assert(find_enum(kColours, "blue") == Colour::blue);
  static_assert(!find_enum(kColours, "Blue").has_value());
  for (const auto& [c, name] : kColours) EXPECT_EQ(parse_enum(kColours, enum_name(kColours, c), "w", "k"), c);
  EXPECT_EQ(enum_name(kColours, static_cast<Colour>(7), "unknown"), "unknown");
  EXPECT_EQ(enum_names_text(kColours), "red, green, blue");
  EXPECT_EQ(enum_names_text(kColours, "|"), "red|green|blue");
  EXPECT_EQ(enum_names_text(kColours, ", ", " or "), "red, green or blue");
  EXPECT_EQ(enum_choices(kColours, Colour::green), (std::vector<std::string>{"green", "blue", "red"}));
  EXPECT_EQ(message_of([] { parse_enum(kColours, "pink", "paint.ini:4", "colour"); }),
            "paint.ini:4: colour = pink: must be one of red, green, blue");
  EXPECT_EQ(message_of([] { parse_enum(kColours, "pink", "paint", ""); }), "paint: pink: must be one of red, green, blue");
}

// The messages and choice lists of the enums parsed from study files, byte for byte as before the
// names arrays (the bad-input catalogue and users' scripts read them).
TEST(EnumNames, MessagesAndChoiceListsAreThoseOfTheHandWrittenParsers) {
  EXPECT_EQ(message_of([] { control::parse_control_law("pid", "controller"); }),
            "controller: law = pid: must be one of none, fl-pd, computed-torque");
  EXPECT_EQ(message_of([] { control::parse_velocity_estimate("kalman", "controller"); }),
            "controller: velocity = kalman: must be one of state, difference");
  EXPECT_EQ(message_of([] { sim::parse_integrator("euler", "sim"); }), "sim: integrator = euler: must be one of dopri5, rkf78, cvodes");
  EXPECT_EQ(message_of([] { tune::parse_algorithm("nm", "s.ini: tuning.algorithm"); }),
            "s.ini: tuning.algorithm = nm: must be one of cobyla, bobyqa, slsqp, mma, mlsl, isres, direct");
  EXPECT_EQ(message_of([] { tune::parse_objective("fast", "tuning"); }),
            "tuning: objective = fast: must be one of rms_error, max_error, final_error, ise");
  EXPECT_EQ(message_of([] { ident::parse_loss("l1", "identification"); }),
            "identification: loss = l1: must be one of none, huber, cauchy");
  EXPECT_EQ(message_of([] { robust::parse_non_physical("ignore", "uncertainty.non_physical"); }),
            "uncertainty.non_physical: ignore: must be one of reject, resample, truncate");
  EXPECT_EQ(message_of([] { robust::parse_design("halton", "robustness"); }),
            "robustness: halton: unknown design (expected monte_carlo, latin_hypercube or sobol)");
  EXPECT_EQ(message_of([] { robust::parse_distribution("beta 1 2", 1.0, "u"); }),
            "u: beta 1 2: unknown distribution 'beta' (expected fixed, uniform, normal or lognormal)");
  EXPECT_EQ(std::string(cli::command_name(cli::StudyKind::tuning)), "tune");
  // The CLI lists choices default first.
  const cli::po::options_description desc = cli::study_options(cli::StudyKind::study);
  const auto help = [&](const char* key) { return desc.find(key, false).description(); };
  EXPECT_NE(help("controller.law").find("{fl-pd|computed-torque|none} (default fl-pd)"), std::string::npos);
  EXPECT_NE(help("controller.velocity").find("{difference|state} (default difference)"), std::string::npos);
  EXPECT_NE(help("tuning.local_algorithm").find("{auto|cobyla|bobyqa|slsqp|mma} (default auto)"), std::string::npos);
  EXPECT_NE(help("uncertainty.non_physical").find("{reject|resample|truncate} (default reject)"), std::string::npos);
}

// The plant's entries are model::parameter_fields(), in its order, and are those of the table
// before it was derived from the model (names, units, words, ranges, uses as users see them).
TEST(Quantities, ThePlantEntriesAreTheModelsParameterFieldsInTheirOrder) {
  const auto fields = model::parameter_fields();
  const std::span<const sim::Quantity> table = sim::quantities();
  ASSERT_GE(table.size(), fields.size());
  std::vector<std::string> seen;
  for (std::size_t i = 0; i < table.size(); ++i) {
    const sim::Quantity& q = table[i];
    SCOPED_TRACE(std::string(q.name));
    if (i >= fields.size()) {
      EXPECT_NE(q.part, "plant");
      EXPECT_EQ(q.parameter, nullptr);
      continue;
    }
    const model::ParameterField& f = fields[i];
    EXPECT_EQ(q.name, f.name);
    EXPECT_EQ(q.unit, f.unit);
    EXPECT_EQ(q.what, f.what);
    EXPECT_EQ(q.part, "plant");
    EXPECT_EQ(q.study_key, "plant." + std::string(f.name));
    EXPECT_EQ(q.parameter, f.field);
    EXPECT_EQ(q.coordinate, nullptr);
    EXPECT_EQ(q.is(sim::kUncertain), (f.uses & model::kMayBeUncertain) != 0);
    EXPECT_EQ(q.is(sim::kIdentified), (f.uses & model::kMayBeIdentified) != 0);
    EXPECT_FALSE(q.is(sim::kTunable));
    // The same range.
    EXPECT_EQ(q.range.lower, f.range == model::ParameterRange::any ? -kInf : 0.0);
    EXPECT_EQ(q.range.strict, f.range == model::ParameterRange::positive);
    // get/set act on the plant, in study units.
    sim::Scenario sc;
    q.set(sc, 0.375);
    EXPECT_EQ(f.get(sc.plant), f.from_study(0.375));
    EXPECT_EQ(q.get(sc), f.to_study(f.get(sc.plant)));
    seen.push_back(std::string(q.name) + " [" + std::string(q.unit) + "] " + std::string(q.what) + ", " +
                   q.range.rule() + ", uses " + std::to_string(q.uses));
  }
  const std::vector<std::string> today = {
      "m1 [kg] mass of link 1, must be > 0, uses 3",
      "l1 [m] length of link 1, must be > 0, uses 3",
      "m2 [kg] mass of link 2, must be > 0, uses 3",
      "l2 [m] length of link 2, must be > 0, uses 3",
      "g [m/s^2] gravity, must be >= 0, uses 3",
      "payload_mass [kg] payload, must be >= 0, uses 3",
      "viscous1 [N m s/rad] viscous friction of joint 1, must be >= 0, uses 3",
      "viscous2 [N m s/rad] viscous friction of joint 2, must be >= 0, uses 3",
      "coulomb1 [N m] Coulomb friction of joint 1, must be >= 0, uses 3",
      "coulomb2 [N m] Coulomb friction of joint 2, must be >= 0, uses 3",
      "coulomb_velocity [rad/s] tanh smoothing velocity of Coulomb friction, must be > 0, uses 0",
  };
  EXPECT_EQ(seen, today);
}

}  // namespace
}  // namespace flgrip
