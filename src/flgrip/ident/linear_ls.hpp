#pragma once
// Linear least squares on the lumped parameters, tau = Y(q, dq, ddq) pi (docs/model.md,
// "Regressor"), and the closed-form map from pi back to the physical parameters. Also the input
// types shared with the nonlinear estimator (nonlinear_ls.hpp).
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "flgrip/core/enum_names.hpp"
#include "flgrip/core/types.hpp"
#include "flgrip/model/parameters.hpp"

namespace flgrip::ident {

/// Which physical parameters are estimated: m1, l1, m2, l2 always; the tip payload mass and the
/// four friction coefficients (viscous1, viscous2, coulomb1, coulomb2) on request. The others stay
/// at their given (known) values; g and coulomb_velocity are always known.
struct Unknowns {
  bool payload = false;   ///< estimate payload_mass [kg]
  bool friction = false;  ///< estimate viscous [N m s/rad] and coulomb [N m] of both joints

  /// Number of estimated physical parameters: 4, 5, 8 or 9.
  int count() const { return 4 + (payload ? 1 : 0) + (friction ? 4 : 0); }
};

/// Samples for a fit, all of the same length: joint angles [rad], velocities [rad/s],
/// accelerations [rad/s^2] (measured or estimated) and joint torques [N m].
struct FitData {
  std::vector<Vec2> q, dq, ddq, tau;

  std::size_t size() const { return q.size(); }
  /// Throws InputError naming `where` and the field unless all four series have the same length,
  /// there are more residuals (2 per sample) than `num_unknowns`, and every value is finite.
  void validate(std::string_view where, int num_unknowns) const;
};

/// Per-joint standard deviation of the torque noise [N m]; residuals are divided by it (weights).
struct NoiseModel {
  Vec2 tau_std = Vec2::Constant(1e-5);

  /// Throws InputError naming `where` and the field unless both entries are finite and > 0.
  void validate(std::string_view where) const;
};

/// Outcome of a fit or of the pi -> physical map; numerical outcomes, never thrown.
enum class LinearStatus {
  ok,              ///< full rank and the map gave positive, finite physical parameters
  rank_deficient,  ///< the weighted regressor has numerical rank < fitted columns (pi is min-norm)
  non_physical,    ///< pi was found, but maps to non-positive or non-finite physical values
};
inline constexpr EnumNames<LinearStatus, 3> kLinearStatusNames{{{LinearStatus::ok, "ok"}, {LinearStatus::rank_deficient, "rank_deficient"}, {LinearStatus::non_physical, "non_physical"}}};
std::string_view to_string(LinearStatus status);

/// Physical parameters recovered from lumped parameters by the closed form.
struct LumpedInversion {
  LinearStatus status = LinearStatus::ok;
  std::string message;            ///< empty when ok, else which quantity failed and its value
  model::Parameters parameters;   ///< `known` with the estimated fields replaced
  /// Relative residual (p1 - (m1/3 + m2 + mp) l1^2) / p1 of the one over-determined relation when
  /// the payload is known (a consistency check, ~0 for data the model explains); NaN when the
  /// payload is estimated too (5 equations, 5 unknowns: nothing left over).
  double consistency_residual = 0.0;
};

/// Inverts model::lumped_parameters in closed form. Known payload mp (mp = 0 gives the simple
/// form l1 = p3/p5, l2 = 1.5 p2/p5, m2 = 2 p5/l2, m1 = 2 (p4/l1 - m2)):
///   l1 = p3/p5, l2 = 3 p2 / (p5 + sqrt(p5^2 + 3 mp p2)), m2 = 2 (p5/l2 - mp),
///   m1 = 2 (p4/l1 - m2 - mp); p1 is the consistency check.
/// Unknown payload: l1 = p3/p5, m1 = 6 (p4/l1 - p1/l1^2), M = m2 + mp = p1/l1^2 - m1/3,
///   l2 = 3 p2 / (2 p5 + sqrt(4 p5^2 - 3 M p2)) (the root with m2, mp >= 0), m2 = 2 (M - p5/l2).
/// Friction is taken from pi[5..8] when unknowns.friction, else from `known`; g and
/// coulomb_velocity always from `known`. Never throws: failures are in status/message.
LumpedInversion physical_from_lumped(const model::LumpedVector& pi, const Unknowns& unknowns,
                                     const model::Parameters& known);

/// Result of linear_least_squares. Sizes: k fitted columns (5, or 9 with friction).
struct LinearLsResult {
  LinearStatus status = LinearStatus::ok;
  std::string message;  ///< empty when ok, else the reason (rank, which physical value failed)
  /// All nine lumped parameters: the fitted columns estimated, the others at their known values.
  model::LumpedVector pi = model::LumpedVector::Zero();
  std::vector<int> fitted_columns;  ///< 0-based columns of Y / entries of pi that were fitted
  /// k x k covariance s^2 (W^T W)^+ of the fitted entries of pi (order of fitted_columns), W the
  /// regressor with rows divided by tau_std and s^2 = |r_w|^2 / (2N - rank) the estimated residual
  /// variance (~1 when the noise model is right); pseudo-inverse when rank deficient.
  Eigen::MatrixXd covariance;
  Eigen::VectorXd singular_values;  ///< of W restricted to the fitted columns, descending
  double condition_number = kInf;   ///< sigma_max / sigma_min (inf if sigma_min = 0)
  int rank = 0;                     ///< number of sigma_i > 1e-8 sigma_max
  double residual_rms = 0.0;        ///< sqrt(|r_w|^2 / 2N), in units of tau_std (~1 if correct)
  int num_residuals = 0;            ///< 2N
  model::Parameters parameters;     ///< physical parameters from physical_from_lumped(pi)
  double consistency_residual = 0.0;  ///< see LumpedInversion
};

/// d(Y(q, dq, ddq) pi) / dq [N m/rad], 2 x 2, column j the change of the torques Y pi explains per
/// radian of a constant error in joint j's angle (dq, ddq held), by central differences (step
/// 1e-6 rad). What an encoder's unknown grid offset does to an inverse-dynamics fit.
Mat2 torque_angle_jacobian(double g, double coulomb_velocity, const Vec2& q, const Vec2& dq, const Vec2& ddq,
                           const model::LumpedVector& pi);

/// Weighted linear least squares of tau = Y pi over the fitted columns (p1..p5, plus the four
/// friction columns when unknowns.friction; known friction from `known` is subtracted from tau),
/// by Householder QR of the column-equilibrated [W | b] and an SVD of R; then the closed-form map
/// to physical parameters (payload from pi when unknowns.payload, else known.payload_mass).
/// Throws InputError for invalid data, noise or `known` (see FitData::validate); numerical
/// outcomes (rank deficiency, non-physical values) are reported in the result.
LinearLsResult linear_least_squares(const FitData& data, const model::Parameters& known,
                                    const Unknowns& unknowns, const NoiseModel& noise);

/// As above with known payload and friction zero and the given g [m/s^2] and Coulomb smoothing
/// velocity [rad/s].
LinearLsResult linear_least_squares(const FitData& data, double g, double coulomb_velocity,
                                    const Unknowns& unknowns, const NoiseModel& noise);

}  // namespace flgrip::ident
