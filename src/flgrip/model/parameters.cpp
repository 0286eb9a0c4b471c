#include "flgrip/model/parameters.hpp"

#include <array>
#include <cmath>

#include "flgrip/core/error.hpp"

namespace flgrip::model {

namespace {

using P = Parameters;
constexpr ParameterRange kPositive = ParameterRange::positive, kNonNegative = ParameterRange::non_negative;
constexpr StudyUnit kSi = StudyUnit::si;
constexpr unsigned kMismatch = kMayBeUncertain | kMayBeIdentified;

// name, unit (study units), what, range, study unit, uses, field, the key's help where not `what`.
constexpr std::array<ParameterField, kNumParameterFields> kFields = {{
    {"m1", "kg", "mass of link 1", kPositive, kSi, kMismatch, [](P& p) -> double& { return p.m1; }},
    {"l1", "m", "length of link 1", kPositive, kSi, kMismatch, [](P& p) -> double& { return p.l1; }},
    {"m2", "kg", "mass of link 2", kPositive, kSi, kMismatch, [](P& p) -> double& { return p.m2; }},
    {"l2", "m", "length of link 2", kPositive, kSi, kMismatch, [](P& p) -> double& { return p.l2; }},
    {"g", "m/s^2", "gravity", kNonNegative, kSi, kMismatch, [](P& p) -> double& { return p.g; },
     "gravity along -y (0 = none)"},
    {"payload_mass", "kg", "payload", kNonNegative, kSi, kMismatch, [](P& p) -> double& { return p.payload_mass; },
     "point mass at the tip"},
    {"viscous1", "N m s/rad", "viscous friction of joint 1", kNonNegative, kSi, kMismatch,
     [](P& p) -> double& { return p.viscous[0]; }, "viscous friction, joint 1"},
    {"viscous2", "N m s/rad", "viscous friction of joint 2", kNonNegative, kSi, kMismatch,
     [](P& p) -> double& { return p.viscous[1]; }, "viscous friction, joint 2"},
    {"coulomb1", "N m", "Coulomb friction of joint 1", kNonNegative, kSi, kMismatch,
     [](P& p) -> double& { return p.coulomb[0]; }, "Coulomb friction, joint 1"},
    {"coulomb2", "N m", "Coulomb friction of joint 2", kNonNegative, kSi, kMismatch,
     [](P& p) -> double& { return p.coulomb[1]; }, "Coulomb friction, joint 2"},
    {"coulomb_velocity", "rad/s", "tanh smoothing velocity of Coulomb friction", kPositive, kSi, 0,
     [](P& p) -> double& { return p.coulomb_velocity; }},
}};
static_assert(!kFields.back().name.empty(), "kNumParameterFields counts more fields than kFields declares");

}  // namespace

bool ParameterField::contains(double si) const {
  if (!std::isfinite(si)) return false;
  switch (range) {
    case ParameterRange::positive: return si > 0.0;
    case ParameterRange::non_negative: return si >= 0.0;
    case ParameterRange::any: return true;
  }
  return false;
}

std::string_view ParameterField::rule() const {
  switch (range) {
    case ParameterRange::positive: return "must be a finite number > 0";
    case ParameterRange::non_negative: return "must be a finite number >= 0";
    case ParameterRange::any: return "must be a finite number";
  }
  return "";
}

std::span<const ParameterField, kNumParameterFields> parameter_fields() { return kFields; }

const ParameterField* find_parameter_field(std::string_view name) {
  for (const ParameterField& f : kFields)
    if (f.name == name) return &f;
  return nullptr;
}

void Parameters::validate(std::string_view where) const {
  for (const ParameterField& f : kFields) {
    const double v = f.get(*this);
    require(f.contains(v), where, f.name, f.to_study(v), f.rule());
  }
}

LumpedVector lumped_parameters(const Parameters& p) {
  LumpedVector pi;
  pi << inertial_lumped_parameters(p.m1, p.l1, p.m2, p.l2, p.payload_mass), p.viscous[0], p.viscous[1],
      p.coulomb[0], p.coulomb[1];
  return pi;
}

}  // namespace flgrip::model
