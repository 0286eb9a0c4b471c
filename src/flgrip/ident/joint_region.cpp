#include "flgrip/ident/joint_region.hpp"

#include <cmath>
#include <limits>
#include <string>

#include <Eigen/Cholesky>
#include <boost/math/distributions/chi_squared.hpp>

#include "flgrip/core/error.hpp"
#include "flgrip/model/dynamics.hpp"

namespace flgrip::ident {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

Eigen::VectorXd lumped_vector(const model::Parameters& p) {
  const model::LumpedVector pi = model::lumped_parameters(p);
  Eigen::VectorXd v(static_cast<Eigen::Index>(pi.size()));
  for (Eigen::Index i = 0; i < v.size(); ++i) v[i] = pi[i];
  return v;
}

}  // namespace

Eigen::VectorXd JointRegion::offset(const model::Parameters& theta) const {
  FLGRIP_DEMAND(ok());
  // Only the estimated parameters of theta count: the others are those the fit assumed.
  model::Parameters candidate = estimate;
  for (const std::string& name : parameter_names(unknowns)) {
    const model::ParameterField* f = model::find_parameter_field(name);
    FLGRIP_DEMAND(f != nullptr);
    f->field(candidate) = f->get(theta);
  }
  return to_parameters * (lumped_vector(candidate) - lumped);
}

double JointRegion::distance2(const model::Parameters& theta) const {
  if (!ok() || !covariance.allFinite()) return kInfinity;
  const Eigen::LLT<Eigen::MatrixXd> llt(covariance);
  if (llt.info() != Eigen::Success) return kInfinity;
  const Eigen::VectorXd d = offset(theta);
  const double q = d.dot(llt.solve(d));
  return std::isfinite(q) ? q : kInfinity;
}

bool JointRegion::contains(const model::Parameters& theta, double level) const {
  FLGRIP_DEMAND(level > 0.0 && level < 1.0);
  const double p = static_cast<double>(unknowns.count());
  return distance2(theta) <= boost::math::quantile(boost::math::chi_squared(p), level);
}

JointRegion joint_region(const FitData& fit, const NlsResult& nls, const Unknowns& unknowns,
                         const NoiseModel& noise) {
  JointRegion region;
  region.unknowns = unknowns;
  region.estimate = nls.parameters;
  region.covariance = nls.covariance;
  const auto p = static_cast<Eigen::Index>(unknowns.count());
  if (!nls.covariance_ok || nls.covariance.rows() != p || !nls.covariance.allFinite()) return region;
  // A^T A of the weighted regressor rows (9 x 9): the information on the lumped parameters.
  Eigen::MatrixXd info = Eigen::MatrixXd::Zero(9, 9);
  const model::Parameters& e = nls.parameters;
  for (std::size_t s = 0; s < fit.size(); ++s) {
    const model::RegressorMatrix Y = model::regressor(e.g, e.coulomb_velocity, fit.q[s], fit.dq[s], fit.ddq[s]);
    for (int j = 0; j < 2; ++j) {
      const Eigen::Matrix<double, 1, 9> row = Y.row(j) / noise.tau_std[j];
      info.noalias() += row.transpose() * row;
    }
  }
  const Eigen::MatrixXd D = lumped_jacobian(e, unknowns);  // 9 x p
  const Eigen::MatrixXd DtI = D.transpose() * info;        // p x 9
  const Eigen::LDLT<Eigen::MatrixXd> normal(DtI * D);
  if (normal.info() != Eigen::Success || !(normal.vectorD().array() > 0.0).all()) return region;
  Eigen::MatrixXd G = normal.solve(DtI);
  if (!G.allFinite()) return region;
  region.lumped = lumped_vector(e);
  region.to_parameters = std::move(G);
  return region;
}

}  // namespace flgrip::ident
