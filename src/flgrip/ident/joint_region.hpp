#pragma once
// The joint confidence region of an identified parameter vector, in the coordinates in which the
// model is linear. tau = Y(q, dq, ddq) pi(theta) is linear in the lumped parameters pi
// (model::lumped_parameters) but not in the physical ones theta (products such as m2 l2^2): on
// the rig's experiments the best-determined combination of theta is so narrow that the curvature
// of pi(theta) along the poorly determined ones (a few 1e-5 relative) exceeds its width, and the
// ellipsoid (x - theta_hat)^T Cov^-1 (x - theta_hat) <= chi2_p(level) holds the truth less often
// than it claims (92.4 % for 95 % on studies/identification.ini). The region here measures the
// distance of a candidate theta to the estimate through the model's predictions: the difference
// of the lumped parameters, projected onto the fit's tangent space with the fit's own weights,
//   d(theta) = G (pi(theta) - pi(theta_hat)),   G = (D^T A^T A D)^-1 D^T A^T A,
// A the weighted regressor rows of the fit, D = d pi / d theta at theta_hat (G D = I, so to first
// order d = theta - theta_hat and the region is the covariance's ellipsoid), and
//   theta in the region  <=>  d^T Cov^-1 d <= chi2_p(level).
// This is the tangent-plane (score) region of Bates & Watts (Nonlinear Regression Analysis, 1988,
// ch. 6): it does not depend on how the parameters are written, and its coverage is that of the
// linearized estimator (docs/identification.md, "The experiment on the rig's chain").
#include <Eigen/Core>

#include "flgrip/ident/linear_ls.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/model/parameters.hpp"

namespace flgrip::ident {

/// The joint region of one fit (see above). Default-constructed: holds nothing (ok() false).
struct JointRegion {
  Unknowns unknowns;
  model::Parameters estimate;     ///< theta_hat (and the known parameters)
  Eigen::VectorXd lumped;         ///< pi(theta_hat), 9 entries
  Eigen::MatrixXd to_parameters;  ///< G, p x 9
  Eigen::MatrixXd covariance;     ///< the fit's reported covariance, p x p (parameter_names order)

  bool ok() const { return to_parameters.size() > 0; }
  /// d(theta) = G (pi(theta) - pi(theta_hat)) [SI units of the parameters, parameter_names order].
  Eigen::VectorXd offset(const model::Parameters& theta) const;
  /// d^T Cov^-1 d; +inf when the region holds nothing or Cov is not positive definite.
  double distance2(const model::Parameters& theta) const;
  /// distance2(theta) <= the chi-square quantile of p degrees of freedom at `level` in (0, 1).
  bool contains(const model::Parameters& theta, double level = 0.95) const;
};

/// The joint region of `nls` fitted to `fit` with residual weights 1 / noise.tau_std (the fit's
/// own). Not ok when the fit has no positive definite covariance or D^T A^T A D is singular.
JointRegion joint_region(const FitData& fit, const NlsResult& nls, const Unknowns& unknowns,
                         const NoiseModel& noise);

}  // namespace flgrip::ident
