#pragma once
// The one Cramer-Rao bound of flgrip: the Fisher information of the estimated physical parameters
// for independent Gaussian torque noise and exactly known q, dq, ddq, accumulated sample by sample,
// and its inverse in relative coordinates. cramer_rao_bound (nonlinear_ls.hpp), predict_accuracy
// and the excitation design (excitation.hpp) all use it.
//
//   F = D^T (sum_k Y_k^T Sigma^-1 Y_k) D,   D = d pi / d theta,   Sigma = diag(tau_std^2),
//   CRB = S (S F S)^+ S,                    S = diag(s), s_i = |theta_i| (1e-6 [SI] when 0),
//
// with (S F S)^+ = V Lambda^+ V^T from the symmetric eigendecomposition S F S = V Lambda V^T,
// eigenvalues <= 1e-16 lambda_max dropped. Relative coordinates put grams and centimetres alike.
#include <Eigen/Core>

#include "flgrip/core/types.hpp"
#include "flgrip/ident/linear_ls.hpp"
#include "flgrip/model/dynamics.hpp"
#include "flgrip/model/parameters.hpp"

namespace flgrip::ident {

/// The eigendecomposition of the relative information S F S and the bound it gives.
struct CramerRaoBound {
  Eigen::VectorXd scale;          ///< s [SI units of each parameter]
  Eigen::VectorXd eigenvalues;    ///< of S F S, ascending (empty when the solver failed)
  Eigen::MatrixXd eigenvectors;   ///< V, columns in the order of the eigenvalues
  bool solved = false;            ///< the eigensolver converged

  /// True unless the information is positive definite to 1e-16 relative: lambda_max > 0 and
  /// lambda_min > 1e-16 lambda_max (and solved).
  bool singular() const;
  /// diag((S F S)^-1)_i = sum_c V_ic^2 / lambda_c (relative variances); only when !singular().
  Eigen::VectorXd relative_variances() const;
  /// The bound S (S F S)^+ S [SI units squared], p x p; a pseudo-inverse when singular; infinite
  /// entries when the solver failed.
  Eigen::MatrixXd covariance() const;
};

/// The bound of a Fisher information F (p x p, SI) of parameters with values `values` (SI, p):
/// the relative scales and the eigendecomposition above, as FisherInformation::bound() makes them.
CramerRaoBound bound_of_information(const Eigen::MatrixXd& information, const Eigen::VectorXd& values);

/// Fisher information of `unknowns` at `at` for torque noise of std tau_std [N m], accumulated one
/// sample at a time (no allocation per sample).
class FisherInformation {
 public:
  using LumpedMatrix = Eigen::Matrix<double, model::kNumLumped, model::kNumLumped>;

  FisherInformation(const model::Parameters& at, const Unknowns& unknowns, const Vec2& tau_std);

  /// A += Y(q, dq, ddq)^T Sigma^-1 Y(q, dq, ddq).
  void add(const Vec2& q, const Vec2& dq, const Vec2& ddq) {
    const model::RegressorMatrix Y = model::regressor(g_, coulomb_velocity_, q, dq, ddq);
    A_.noalias() += Y.transpose() * inv_var_.asDiagonal() * Y;
  }
  /// Forgets the samples added so far.
  void clear() { A_.setZero(); }
  /// The bound of the samples added so far.
  CramerRaoBound bound() const;

 private:
  double g_, coulomb_velocity_;
  Vec2 inv_var_;
  Eigen::MatrixXd D_;  // d pi / d theta, kNumLumped x p
  Eigen::VectorXd s_;  // relative scales
  LumpedMatrix A_ = LumpedMatrix::Zero();
};

}  // namespace flgrip::ident
