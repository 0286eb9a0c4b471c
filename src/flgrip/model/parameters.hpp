#pragma once
// Physical parameters of the two-link gripper (paper Table 1 as defaults) plus the plant-only
// effects the paper ignores: a point payload at the tip and smooth joint friction.
#include <cstddef>
#include <span>
#include <string_view>

#include "flgrip/core/types.hpp"

namespace flgrip::model {

/// Link masses and lengths, gravity, payload and friction. Units: kg, m, m/s^2, N*m*s/rad, N*m.
/// Links are uniform rods (centre of mass at mid-length, I = m l^2 / 12 about it, paper eq. 1).
struct Parameters {
  double m1 = 0.00799;  ///< mass of link 1 [kg]
  double l1 = 0.05831;  ///< length of link 1 [m]
  double m2 = 0.00521;  ///< mass of link 2 [kg]
  double l2 = 0.0422;   ///< length of link 2 [m]
  double g = 9.81;      ///< gravitational acceleration along -y [m/s^2]; 0 disables gravity
  double payload_mass = 0.0;            ///< point mass at the tip [kg]
  Vec2 viscous = Vec2::Zero();          ///< viscous friction per joint [N*m*s/rad]
  Vec2 coulomb = Vec2::Zero();          ///< Coulomb friction level per joint [N*m]
  double coulomb_velocity = 1e-3;       ///< tanh smoothing velocity of Coulomb friction [rad/s]

  /// Throws InputError "<where>: <name> = <value>: <rule>" for the first field (in
  /// parameter_fields() order) outside its range: masses, lengths and coulomb_velocity must be
  /// finite and > 0, g, payload and friction finite and >= 0.
  void validate(std::string_view where) const;

  bool has_friction() const { return viscous.any() || coulomb.any(); }
  bool operator==(const Parameters&) const = default;
};

/// The physical range of a parameter field; NaN and infinities are never in it.
enum class ParameterRange { positive, non_negative, any };

/// How a field's value [SI] is written in a study file.
enum class StudyUnit { si, degrees };

/// What a field may be used as beyond its nominal value (bits of ParameterField::uses).
enum ParameterUse : unsigned {
  kMayBeUncertain = 1U,   ///< the plant's value may be unknown: an [uncertainty] key may vary it
  kMayBeIdentified = 2U,  ///< an estimates.json may give it (set in the plant and the controller's model)
};

/// One scalar field of Parameters, as users name it. A Vec2 field is one entry per joint
/// ("viscous1", "viscous2").
struct ParameterField {
  std::string_view name;  ///< as users write it: "m1", "viscous2" (the study key after "plant.")
  std::string_view unit;  ///< in study units: "kg", "N m s/rad"
  std::string_view what;  ///< a few words for reports: "mass of link 1"
  ParameterRange range;
  StudyUnit study_unit;
  unsigned uses;                         ///< ParameterUse bits
  double& (*field)(Parameters&);         ///< the field itself [SI]
  std::string_view help{};               ///< the study key's --help text; empty = `what`

  double get(const Parameters& p) const { return field(const_cast<Parameters&>(p)); }  ///< [SI]
  /// A value [SI] in study units, and back.
  double to_study(double si) const { return study_unit == StudyUnit::degrees ? rad_to_deg(si) : si; }
  double from_study(double v) const { return study_unit == StudyUnit::degrees ? deg_to_rad(v) : v; }
  /// Whether `si` is finite and inside the range.
  bool contains(double si) const;
  /// The rule of the range, as validate() words it: "must be a finite number > 0".
  std::string_view rule() const;
};

/// How many entries parameter_fields() has.
inline constexpr std::size_t kNumParameterFields = 11;
/// Every scalar field of Parameters, once, in a fixed order (the order of validate(), of the
/// plant's named quantities and of identified.ini). Declaring a new field of Parameters here is
/// what makes it validated, nameable ([uncertainty], estimates.json) and written to identified.ini.
std::span<const ParameterField, kNumParameterFields> parameter_fields();
/// The field called `name`, or nullptr.
const ParameterField* find_parameter_field(std::string_view name);

/// Number of lumped (base) parameters in the linear-in-parameters form tau = Y pi.
inline constexpr int kNumLumped = 9;
template <class S>
using LumpedVectorTpl = Eigen::Matrix<S, kNumLumped, 1>;
using LumpedVector = LumpedVectorTpl<double>;

/// The five inertial lumped parameters (p1..p5 below) of link masses and lengths and a tip
/// payload; templated so that Ceres can differentiate it (AutoDiff Jets).
template <class T>
Eigen::Matrix<T, 5, 1> inertial_lumped_parameters(const T& m1, const T& l1, const T& m2, const T& l2,
                                                  const T& mp) {
  Eigen::Matrix<T, 5, 1> p;
  p << (m1 / 3.0 + m2 + mp) * l1 * l1, (m2 / 3.0 + mp) * l2 * l2, (m2 / 2.0 + mp) * l1 * l2,
      (m1 / 2.0 + m2 + mp) * l1, (m2 / 2.0 + mp) * l2;
  return p;
}

/// All nine lumped parameters of physical parameters on any scalar (model::ModelTpl; the
/// identification's Ceres Jets): the inertial five, then the friction coefficients as they are.
template <class S>
LumpedVectorTpl<S> lumped_parameters(const S& m1, const S& l1, const S& m2, const S& l2, const S& mp,
                                     const S& viscous1, const S& viscous2, const S& coulomb1,
                                     const S& coulomb2) {
  const Eigen::Matrix<S, 5, 1> p = inertial_lumped_parameters(m1, l1, m2, l2, mp);
  LumpedVectorTpl<S> pi;
  pi << p[0], p[1], p[2], p[3], p[4], viscous1, viscous2, coulomb1, coulomb2;
  return pi;
}

/// Lumped parameters pi, in docs/model.md notation:
///   p1 = (m1/3 + m2 + mp) l1^2, p2 = (m2/3 + mp) l2^2, p3 = (m2/2 + mp) l1 l2,
///   p4 = (m1/2 + m2 + mp) l1,   p5 = (m2/2 + mp) l2,
///   then viscous1, viscous2, coulomb1, coulomb2.
LumpedVector lumped_parameters(const Parameters& p);

}  // namespace flgrip::model
