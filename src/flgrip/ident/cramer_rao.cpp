#include "flgrip/ident/cramer_rao.hpp"

#include <cmath>
#include <string>

#include <Eigen/Eigenvalues>

#include "flgrip/core/error.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"

namespace flgrip::ident {
namespace {

constexpr double kScaleFloor = 1e-6;      // relative scale [SI] of a parameter at zero
constexpr double kPinvThreshold = 1e-16;  // eigenvalues <= this * lambda_max count as zero

Eigen::VectorXd relative_scales(const Eigen::VectorXd& values) {
  Eigen::VectorXd s(values.size());
  for (Eigen::Index c = 0; c < values.size(); ++c) s[c] = values[c] != 0.0 ? std::abs(values[c]) : kScaleFloor;
  return s;
}

CramerRaoBound bound_with_scales(const Eigen::MatrixXd& F, const Eigen::VectorXd& s) {
  const Eigen::MatrixXd Fs = s.asDiagonal() * F * s.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(Fs);
  CramerRaoBound out;
  out.scale = s;
  out.solved = eig.info() == Eigen::Success;
  if (out.solved) {
    out.eigenvalues = eig.eigenvalues();
    out.eigenvectors = eig.eigenvectors();
  }
  return out;
}

}  // namespace

bool CramerRaoBound::singular() const {
  if (!solved || eigenvalues.size() == 0) return true;
  const double lambda_max = eigenvalues[eigenvalues.size() - 1];
  return !(lambda_max > 0.0) || !(eigenvalues[0] > kPinvThreshold * lambda_max);
}

Eigen::VectorXd CramerRaoBound::relative_variances() const {
  FLGRIP_DEMAND(!singular());
  // diag(V Lambda^-1 V^T)_i = sum_c V_ic^2 / lambda_c
  const Eigen::VectorXd inv = eigenvalues.cwiseInverse();
  return eigenvectors.cwiseAbs2() * inv;
}

Eigen::MatrixXd CramerRaoBound::covariance() const {
  const Eigen::Index p = scale.size();
  if (!solved) return Eigen::MatrixXd::Constant(p, p, kInf);
  const double lambda_max = p > 0 ? eigenvalues[p - 1] : 0.0;
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(p);
  for (Eigen::Index c = 0; c < p; ++c) {
    if (eigenvalues[c] > kPinvThreshold * lambda_max) inv[c] = 1.0 / eigenvalues[c];
  }
  const Eigen::MatrixXd relative = eigenvectors * inv.asDiagonal() * eigenvectors.transpose();
  return scale.asDiagonal() * relative * scale.asDiagonal();
}

FisherInformation::FisherInformation(const model::Parameters& at, const Unknowns& unknowns, const Vec2& tau_std)
    : g_(at.g),
      coulomb_velocity_(at.coulomb_velocity),
      inv_var_(tau_std.cwiseAbs2().cwiseInverse()),
      D_(lumped_jacobian(at, unknowns)),
      s_(relative_scales(parameter_values(at, unknowns))) {}

CramerRaoBound FisherInformation::bound() const { return bound_with_scales(D_.transpose() * A_ * D_, s_); }

CramerRaoBound bound_of_information(const Eigen::MatrixXd& information, const Eigen::VectorXd& values) {
  FLGRIP_DEMAND(information.rows() == values.size() && information.cols() == values.size());
  return bound_with_scales(information, relative_scales(values));
}

// Declared in nonlinear_ls.hpp, where the estimator it bounds lives.
Eigen::MatrixXd cramer_rao_bound(const FitData& data, const model::Parameters& truth, const Unknowns& unknowns,
                                 const NoiseModel& noise) {
  constexpr std::string_view kWhere = "cramer_rao_bound";
  data.validate(kWhere, unknowns.count());
  noise.validate(kWhere);
  truth.validate(std::string(kWhere) + ": truth");
  FisherInformation information(truth, unknowns, noise.tau_std);
  for (std::size_t k = 0; k < data.size(); ++k) information.add(data.q[k], data.dq[k], data.ddq[k]);
  return information.bound().covariance();
}

}  // namespace flgrip::ident
