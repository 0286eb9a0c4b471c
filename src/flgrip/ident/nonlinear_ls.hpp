#pragma once
// Nonlinear least squares directly on the physical parameters (Ceres, kept out of this header),
// with covariance, identifiability analysis and the Cramer-Rao bound.
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "flgrip/core/enum_names.hpp"
#include "flgrip/ident/linear_ls.hpp"
#include "flgrip/model/parameters.hpp"

namespace flgrip::ident {

/// Names of the estimated physical parameters in estimation order: m1, l1, m2, l2, then
/// payload_mass (if unknowns.payload), then viscous1, viscous2, coulomb1, coulomb2 (if friction).
std::vector<std::string> parameter_names(const Unknowns& unknowns);

/// Values of the estimated parameters of `p`, in parameter_names order [SI units].
Eigen::VectorXd parameter_values(const model::Parameters& p, const Unknowns& unknowns);

/// d pi / d theta at `p`: 9 x unknowns.count(), pi = model::lumped_parameters, theta in
/// parameter_names order (exact, by automatic differentiation). For the delta method.
Eigen::MatrixXd lumped_jacobian(const model::Parameters& p, const Unknowns& unknowns);

/// Options of nonlinear_least_squares, with working defaults.
struct NlsOptions {
  enum class Loss { none, huber, cauchy };
  Loss loss = Loss::none;
  double loss_scale = 3.0;  ///< robust-loss threshold in units of the torque noise std (> 0)
  int max_iterations = 200;
  double function_tolerance = 1e-14;   ///< Ceres: relative cost change
  double gradient_tolerance = 1e-14;   ///< Ceres: max-norm of the projected gradient
  double parameter_tolerance = 1e-12;  ///< Ceres: relative step size (scaled parameters)
  double rank_tolerance = 1e-8;        ///< sigma_i > rank_tolerance * sigma_max counts for rank

  /// Throws InputError naming `where` and the field unless the values above are in range
  /// (loss_scale > 0, max_iterations >= 1, tolerances >= 0, 0 < rank_tolerance < 1).
  void validate(std::string_view where) const;
};
inline constexpr EnumNames<NlsOptions::Loss, 3> kLossNames{{{NlsOptions::Loss::none, "none"}, {NlsOptions::Loss::huber, "huber"}, {NlsOptions::Loss::cauchy, "cauchy"}}};
std::string_view to_string(NlsOptions::Loss loss);
/// Parses "none", "huber", "cauchy"; throws InputError naming `where` otherwise.
NlsOptions::Loss parse_loss(std::string_view text, std::string_view where);

/// One estimated parameter: value, standard deviation and the 95 % interval value +- 1.96 std.
struct ParameterEstimate {
  std::string name;
  double value = 0.0, std = 0.0, lower95 = 0.0, upper95 = 0.0;
};

/// Result of nonlinear_least_squares. p = unknowns.count(); matrices in parameter_names order.
struct NlsResult {
  bool converged = false;   ///< Ceres reported convergence and the covariance was computed
  bool covariance_ok = false;
  std::string termination;  ///< Ceres' termination type and message, plus covariance problems
  int iterations = 0;       ///< successful + unsuccessful steps
  double initial_cost = 0.0, final_cost = 0.0;  ///< 0.5 sum rho(r^2), r in units of tau_std
  double time_s = 0.0;      ///< wall time of the whole call [s]
  std::vector<ParameterEstimate> estimates;
  /// p x p, SI units, scaled by the residual variance. When rank < p, a parameter with a share in
  /// a near-null direction has variance +inf and NaN covariances (not the pseudo-inverse's 0).
  Eigen::MatrixXd covariance;
  Eigen::MatrixXd correlation;  ///< p x p (0 where a std is 0, NaN where one is infinite)
  /// Identifiability, from the Jacobian at the solution in relative coordinates (d log theta_i;
  /// for a parameter at zero, d theta_i / floor with floor 1e-6 in SI units): descending.
  Eigen::VectorXd singular_values;
  double condition_number = kInf;  ///< sigma_max / sigma_min (inf if sigma_min = 0)
  int rank = 0;                    ///< number of sigma_i > rank_tolerance * sigma_max
  /// One readable line per near-null right singular vector: which parameters move together and how.
  std::vector<std::string> unidentifiable;
  /// p x (p - rank): the near-null right singular vectors (unit norm, in the relative coordinates).
  Eigen::MatrixXd null_directions;
  double residual_std = 0.0;     ///< sqrt(2 cost / (N - p)), in units of tau_std (~1 if correct)
  int num_residuals = 0;         ///< N = 2 x samples
  model::Parameters parameters;  ///< start with the estimated fields replaced
};

/// Ceres nonlinear least squares on the physical parameters: one residual per sample and joint,
/// r = (tau - Y(q, dq, ddq) pi(theta)) / tau_std, with Y precomputed by model::regressor (g and
/// coulomb_velocity from `start`) and pi(theta) = model::inertial_lumped_parameters plus friction
/// (automatic differentiation). Unknowns are solved for as theta_i = s_i u_i with
/// s_i = |start_i| (1e-6 for a zero start) and bounds u >= 0 (masses, lengths > 0). The
/// covariance is Ceres' (DENSE_SVD) times 2 cost / (N - p), mapped back through the scaling; when
/// the Jacobian is rank deficient, infinite for the parameters in its near-null directions.
/// Throws InputError for invalid data, noise, start or options; numerical failures (no
/// convergence, covariance failure) are reported in the result. Prints nothing.
NlsResult nonlinear_least_squares(const FitData& data, const model::Parameters& start,
                                  const Unknowns& unknowns, const NoiseModel& noise,
                                  const NlsOptions& options = {});

/// The Cramer-Rao bound (J^T Sigma^-1 J)^-1 (p x p, SI units, parameter_names order) of the
/// estimated physical parameters at `truth`, for independent Gaussian torque noise of std
/// noise.tau_std and exactly known q, dq, ddq; a pseudo-inverse when the information is singular.
/// The one bound of cramer_rao.hpp (FisherInformation), defined in cramer_rao.cpp.
/// Throws InputError for invalid data, noise or truth.
Eigen::MatrixXd cramer_rao_bound(const FitData& data, const model::Parameters& truth,
                                 const Unknowns& unknowns, const NoiseModel& noise);

}  // namespace flgrip::ident
