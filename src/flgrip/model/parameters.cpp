#include "flgrip/model/parameters.hpp"

#include <cmath>

#include "flgrip/core/error.hpp"

namespace flgrip::model {

void Parameters::validate(std::string_view where) const {
  const auto positive = [&](double v, std::string_view name) {
    require(std::isfinite(v) && v > 0.0, where, name, v, "must be a finite number > 0");
  };
  const auto non_negative = [&](double v, std::string_view name) {
    require(std::isfinite(v) && v >= 0.0, where, name, v, "must be a finite number >= 0");
  };
  positive(m1, "m1");
  positive(l1, "l1");
  positive(m2, "m2");
  positive(l2, "l2");
  non_negative(g, "g");
  non_negative(payload_mass, "payload_mass");
  non_negative(viscous[0], "viscous1");
  non_negative(viscous[1], "viscous2");
  non_negative(coulomb[0], "coulomb1");
  non_negative(coulomb[1], "coulomb2");
  positive(coulomb_velocity, "coulomb_velocity");
}

LumpedVector lumped_parameters(const Parameters& p) {
  LumpedVector pi;
  pi << inertial_lumped_parameters(p.m1, p.l1, p.m2, p.l2, p.payload_mass), p.viscous[0], p.viscous[1],
      p.coulomb[0], p.coulomb[1];
  return pi;
}

}  // namespace flgrip::model
