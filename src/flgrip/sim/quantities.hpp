#pragma once
// One table of the named scalars of a Scenario: every plant parameter, digital-controller value,
// gain and move time that a user can name (in [uncertainty], estimates.json, [tuning], reports)
// is declared here once, with its unit, physical range, get/set on a Scenario and study-file key.
// Uncertainty, tuning variables, identification estimates, the CLI and the reports ask this table;
// adding an uncertain parameter is one entry in quantities.cpp (a plant one: model::parameter_fields()).
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "flgrip/core/types.hpp"
#include "flgrip/model/parameters.hpp"
#include "flgrip/sim/dual.hpp"
#include "flgrip/sim/scenario.hpp"

namespace flgrip::sim {

/// What a quantity may be used as (bit flags of Quantity::uses).
enum QuantityUse : unsigned {
  kUncertain = 1U,   ///< an [uncertainty] key may give it a distribution (study units)
  kIdentified = 2U,  ///< a plant parameter an estimates.json may list (varied jointly in the plant)
  kTunable = 4U,     ///< a [tuning] decision variable (the smooth evaluation differentiates it)
};

/// The physical range of a quantity: value > lower (strict) or value >= lower. NaN is outside.
struct QuantityRange {
  double lower = -kInf;
  bool strict = false;
  bool contains(double value) const { return strict ? value > lower : value >= lower; }
  std::string rule() const;  ///< "must be > 0" or "must be >= 0"
};

/// The decision variables of a tuning on any scalar S (double for the tuning itself, the
/// sensitivities' Dual for its gradients): the gains in the damping form of paper eq. 29
/// (Kp = omega0^2, Kd = 2 zeta omega0), the trapezoid's acceleration time and the control law's own
/// parameters; set together so that the gains are computed once from (omega0, zeta). Each field is
/// the coordinate of one tunable quantity (Quantity::coordinate, dual_coordinate).
template <class S>
struct TuningPointTpl {
  Vec2T<S> omega0 = Vec2T<S>::Zero(), zeta = Vec2T<S>::Zero();
  S ta = S(0.0);
  control::LawParametersTpl<S> law;
};
using TuningPoint = TuningPointTpl<double>;
/// omega0 = sqrt(Kp), zeta = Kd / (2 omega0) (0 where omega0 = 0), ta = Ta (0 without a trapezoid),
/// the law's parameters as they are.
TuningPoint tuning_point(const Scenario& scenario);
/// `base` with gains from the point's (omega0, zeta) (Ki kept), the point's law parameters and, for
/// a trapezoid, the move rebuilt with Ta = min(ta, Tf / 2).
Scenario with_tuning_point(const Scenario& base, const TuningPoint& point);

/// What a quantity's study key accepts: its physical range as a finite number (> 0, >= 0 or any), or
/// a finite number >= 0 (sample_period: 0 = continuous).
enum class KeyRule { range, non_negative };

/// One named scalar of a scenario.
struct Quantity {
  std::string_view name;       ///< as users write it: "m1", "noise_std_deg", "omega0_1", "ta"
  std::string_view unit;       ///< in study units: "kg", "deg", "-"
  std::string_view what;       ///< a few words for reports: "mass of link 1"
  std::string_view part;       ///< whose it is: "plant", "digital controller", "controller", "move"
  std::string_view study_key;  ///< the study-file key of its nominal value: "plant.m1"
  QuantityRange range;         ///< physical range (draws outside it are non-physical)
  unsigned uses;               ///< QuantityUse bits
  double (*get)(const Scenario&);     ///< its value in `scenario`, in study units
  void (*set)(Scenario&, double);     ///< sets it from a value in study units
  /// Plant parameters: the field in a model::Parameters (the plant or the controller's model);
  /// nullptr for the others.
  double& (*parameter)(model::Parameters&) = nullptr;
  /// Tuning variables: the coordinate in a tuning point, on double and on the sensitivities' Dual
  /// (both from one generic accessor, tunable() in quantities.cpp); nullptr for the others.
  double& (*coordinate)(TuningPoint&) = nullptr;
  Dual& (*dual_coordinate)(TuningPointTpl<Dual>&) = nullptr;
  // The study key (cli/study_file.cpp declares it from these fields; a key the loader declares
  // itself, such as an integer key or a time of the move, is not declared twice).
  /// The Scenario field the key is bound to, in SI units (a key in "deg" converts at the key);
  /// nullptr for plant parameters (`parameter`), the damping form (`coordinate`) and others.
  double& (*field)(Scenario&) = nullptr;
  std::string_view key_help{};       ///< the key's --help text; empty = `what`
  std::string_view key_when{};       ///< the setting it applies with ("controller.gains = direct"); empty = always
  KeyRule key_rule = KeyRule::range;  ///< what the key accepts
  double key_default = std::numeric_limits<double>::quiet_NaN();       ///< the default of a key bound through `coordinate`; NaN = the field's
  int key_order = 0;                 ///< its place among its section's keys in --help and resolved.ini

  bool is(unsigned use) const { return (uses & use) == use; }
};

/// Whether `q` is a tuning variable of the control law's own (its coordinate is a field of
/// TuningPoint::law): a tuned value that the gains and Ta do not carry, so tuned.ini, summary.json
/// and `flgrip study` hand it on by name and study key.
bool is_law_parameter(const Quantity& q);
/// The tuning variables that are law parameters, in table order (none today).
std::vector<const Quantity*> law_parameter_quantities();

/// Every quantity, in a fixed order (plant, digital controller, gains, move).
std::span<const Quantity> quantities();
/// The quantity called `name`, or nullptr.
const Quantity* find_quantity(std::string_view name);
/// The names of the quantities with every bit of `uses`, in table order.
std::vector<std::string> quantity_names(unsigned uses);
/// Those names joined by ", " ("m1, l1, m2").
std::string quantity_names_text(unsigned uses);
/// How many quantities have every bit of `uses`.
std::size_t count_quantities(unsigned uses);
/// The quantity `name` with every bit of `uses`; otherwise throws InputError
/// "<where>: <key> = <name>: must be one of a, b, c" (no "<where>: " if where is empty, no
/// "<key> = " if key is empty).
const Quantity& quantity(std::string_view name, unsigned uses, std::string_view where, std::string_view key);

}  // namespace flgrip::sim
