#include "flgrip/model/dynamics.hpp"

namespace flgrip::model {

template class ModelTpl<double>;

RegressorMatrix regressor(double g, double coulomb_velocity, const Vec2& q, const Vec2& dq,
                          const Vec2& ddq) {
  return regressor<double>(g, coulomb_velocity, q, dq, ddq);
}

}  // namespace flgrip::model
