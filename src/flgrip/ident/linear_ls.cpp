#include "flgrip/ident/linear_ls.hpp"

#include <cmath>
#include <limits>

#include <Eigen/QR>
#include <Eigen/SVD>

#include "flgrip/core/error.hpp"
#include "flgrip/model/dynamics.hpp"

namespace flgrip::ident {
namespace {

constexpr double kRankTolerance = 1e-8;  // sigma_i > kRankTolerance * sigma_max counts
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool positive_finite(double v) { return std::isfinite(v) && v > 0.0; }

std::string failed(std::string_view name, double value, std::string_view rule) {
  return std::string(name) + " = " + format_number(value) + ": " + std::string(rule);
}

}  // namespace

std::string_view to_string(LinearStatus status) { return enum_name(kLinearStatusNames, status, "unknown"); }

void FitData::validate(std::string_view where, int num_unknowns) const {
  const double n = static_cast<double>(q.size());
  require(dq.size() == q.size(), where, "data.dq.size()", static_cast<double>(dq.size()),
          "must equal data.q.size() = " + format_number(n));
  require(ddq.size() == q.size(), where, "data.ddq.size()", static_cast<double>(ddq.size()),
          "must equal data.q.size() = " + format_number(n));
  require(tau.size() == q.size(), where, "data.tau.size()", static_cast<double>(tau.size()),
          "must equal data.q.size() = " + format_number(n));
  require(2.0 * n > num_unknowns, where, "data.size()", n,
          "need more residuals (2 per sample) than the " + std::to_string(num_unknowns) +
              " unknowns");
  const auto finite = [&](const std::vector<Vec2>& v, const char* field) {
    for (std::size_t k = 0; k < v.size(); ++k) {
      if (!all_finite(v[k])) {
        require(false, where, std::string(field) + "[" + std::to_string(k) + "]",
                std::isfinite(v[k][0]) ? v[k][1] : v[k][0], "must be finite");
      }
    }
  };
  finite(q, "data.q");
  finite(dq, "data.dq");
  finite(ddq, "data.ddq");
  finite(tau, "data.tau");
}

void NoiseModel::validate(std::string_view where) const {
  require(std::isfinite(tau_std[0]) && tau_std[0] > 0.0, where, "noise.tau_std[0]", tau_std[0],
          "must be a finite number > 0");
  require(std::isfinite(tau_std[1]) && tau_std[1] > 0.0, where, "noise.tau_std[1]", tau_std[1],
          "must be a finite number > 0");
}

LumpedInversion physical_from_lumped(const model::LumpedVector& pi, const Unknowns& unknowns,
                                     const model::Parameters& known) {
  LumpedInversion out;
  out.parameters = known;
  model::Parameters& p = out.parameters;
  if (unknowns.friction) {
    p.viscous = Vec2(pi[5], pi[6]);
    p.coulomb = Vec2(pi[7], pi[8]);
  }
  const double p1 = pi[0], p2 = pi[1], p3 = pi[2], p4 = pi[3], p5 = pi[4];
  const auto fail = [&](std::string message) {
    out.status = LinearStatus::non_physical;
    out.message = std::move(message);
    out.consistency_residual = kNaN;
    return out;
  };
  if (!positive_finite(p5)) return fail(failed("p5", p5, "must be > 0 (divides l1, l2)"));
  if (!positive_finite(p2)) return fail(failed("p2", p2, "must be > 0"));
  const double l1 = p3 / p5;
  if (!positive_finite(l1)) return fail(failed("l1 = p3/p5", l1, "must be > 0"));

  double m1, m2, l2, mp;
  if (unknowns.payload) {
    // 5 equations, 5 unknowns; p1 and p4 give m1 and M = m2 + mp, then p2, p5 give l2 and m2.
    m1 = 6.0 * (p4 / l1 - p1 / (l1 * l1));
    const double M = p1 / (l1 * l1) - m1 / 3.0;
    const double disc = 4.0 * p5 * p5 - 3.0 * M * p2;
    if (!(disc >= 0.0)) return fail(failed("4 p5^2 - 3 (m2 + mp) p2", disc, "must be >= 0"));
    // The root with mp >= 0, written without cancellation.
    l2 = 3.0 * p2 / (2.0 * p5 + std::sqrt(disc));
    m2 = 2.0 * (M - p5 / l2);
    mp = M - m2;
    out.consistency_residual = kNaN;
    if (!(std::isfinite(mp) && mp >= 0.0)) return fail(failed("payload_mass", mp, "must be >= 0"));
  } else {
    mp = known.payload_mass;
    l2 = 3.0 * p2 / (p5 + std::sqrt(p5 * p5 + 3.0 * mp * p2));
    m2 = 2.0 * (p5 / l2 - mp);
    m1 = 2.0 * (p4 / l1 - m2 - mp);
    out.consistency_residual = (p1 - (m1 / 3.0 + m2 + mp) * l1 * l1) / p1;
  }
  if (!positive_finite(l2)) return fail(failed("l2", l2, "must be > 0"));
  if (!positive_finite(m2)) return fail(failed("m2", m2, "must be > 0"));
  if (!positive_finite(m1)) return fail(failed("m1", m1, "must be > 0"));
  p.m1 = m1;
  p.l1 = l1;
  p.m2 = m2;
  p.l2 = l2;
  p.payload_mass = mp;
  return out;
}

LinearLsResult linear_least_squares(const FitData& data, const model::Parameters& known,
                                    const Unknowns& unknowns, const NoiseModel& noise) {
  constexpr std::string_view kWhere = "linear_least_squares";
  const int k = unknowns.friction ? 9 : 5;
  data.validate(kWhere, k);
  noise.validate(kWhere);
  known.validate(std::string(kWhere) + ": known parameters");

  LinearLsResult result;
  for (int j = 0; j < k; ++j) result.fitted_columns.push_back(j);
  const model::LumpedVector pi_known = model::lumped_parameters(known);

  // Weighted system [W | b], two rows per sample, rows divided by tau_std.
  const Eigen::Index n = static_cast<Eigen::Index>(data.size());
  Eigen::MatrixXd A(2 * n, k + 1);
  for (Eigen::Index s = 0; s < n; ++s) {
    const model::RegressorMatrix Y =
        model::regressor(known.g, known.coulomb_velocity, data.q[s], data.dq[s], data.ddq[s]);
    Vec2 b = data.tau[s];
    if (!unknowns.friction) b -= Y.rightCols<4>() * pi_known.tail<4>();
    for (int j = 0; j < 2; ++j) {
      const double w = 1.0 / noise.tau_std[j];
      A.row(2 * s + j).head(k) = w * Y.row(j).head(k);
      A(2 * s + j, k) = w * b[j];
    }
  }
  // Equilibrate columns (gravity columns carry g, friction columns are O(1)); zero columns stay.
  Eigen::VectorXd col_scale(k);
  for (int j = 0; j < k; ++j) {
    const double norm = A.col(j).norm();
    col_scale[j] = norm > 0.0 ? 1.0 / norm : 1.0;
  }
  A.leftCols(k) = A.leftCols(k) * col_scale.asDiagonal();

  // QR of [W D | b]: R's top-left block is the R of W D, its last column holds Q^T b, and the
  // remaining norm of the last column is the residual norm.
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(A);
  const Eigen::MatrixXd R = qr.matrixQR().topRows(k + 1).triangularView<Eigen::Upper>();
  const Eigen::MatrixXd Rs = R.topLeftCorner(k, k);
  const Eigen::VectorXd qtb = R.col(k).head(k);
  const double rnorm_qr = std::abs(R(k, k));

  // Reported identifiability: singular values of W itself (R D^-1 has the same ones).
  const Eigen::MatrixXd Rw = Rs * col_scale.cwiseInverse().asDiagonal();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd_w(Rw);
  result.singular_values = svd_w.singularValues();
  const double smax = result.singular_values[0];
  const double smin = result.singular_values[k - 1];
  result.condition_number = smin > 0.0 ? smax / smin : kInf;
  result.rank = 0;
  for (int j = 0; j < k; ++j) result.rank += result.singular_values[j] > kRankTolerance * smax;

  // Solve and invert on the equilibrated system (pseudo-inverse if rank deficient).
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(Rs, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::VectorXd& sv = svd.singularValues();
  Eigen::VectorXd inv_sv = Eigen::VectorXd::Zero(k);
  int rank_scaled = 0;
  for (int j = 0; j < k; ++j) {
    if (sv[j] > kRankTolerance * sv[0]) {
      inv_sv[j] = 1.0 / sv[j];
      ++rank_scaled;
    }
  }
  const Eigen::VectorXd y = svd.matrixV() * (inv_sv.asDiagonal() * (svd.matrixU().transpose() * qtb));
  const Eigen::VectorXd x = col_scale.asDiagonal() * y;

  // Residual norm: from the QR when full rank, else add the part of Q^T b left unexplained.
  const double unexplained = (Rs * y - qtb).norm();
  const double rss = rnorm_qr * rnorm_qr + unexplained * unexplained;
  result.num_residuals = static_cast<int>(2 * n);
  result.residual_rms = std::sqrt(rss / (2.0 * n));
  const int dof = static_cast<int>(2 * n) - rank_scaled;
  const double s2 = dof > 0 ? rss / dof : kNaN;
  const Eigen::MatrixXd cov_scaled =
      svd.matrixV() * inv_sv.cwiseAbs2().asDiagonal() * svd.matrixV().transpose();
  result.covariance = s2 * (col_scale.asDiagonal() * cov_scaled * col_scale.asDiagonal());

  result.pi = pi_known;
  result.pi.head(k) = x;

  const LumpedInversion inv = physical_from_lumped(result.pi, unknowns, known);
  result.parameters = inv.parameters;
  result.consistency_residual = inv.consistency_residual;
  if (result.rank < k) {
    result.status = LinearStatus::rank_deficient;
    result.message = "weighted regressor has numerical rank " + std::to_string(result.rank) +
                     " < " + std::to_string(k) + " fitted columns (condition number " +
                     format_number(result.condition_number) + "); pi is the minimum-norm solution";
    if (inv.status != LinearStatus::ok) result.message += "; " + inv.message;
  } else if (inv.status != LinearStatus::ok) {
    result.status = inv.status;
    result.message = inv.message;
  }
  return result;
}

LinearLsResult linear_least_squares(const FitData& data, double g, double coulomb_velocity,
                                    const Unknowns& unknowns, const NoiseModel& noise) {
  model::Parameters known;
  known.g = g;
  known.coulomb_velocity = coulomb_velocity;
  known.payload_mass = 0.0;
  known.viscous = Vec2::Zero();
  known.coulomb = Vec2::Zero();
  return linear_least_squares(data, known, unknowns, noise);
}

Mat2 torque_angle_jacobian(double g, double coulomb_velocity, const Vec2& q, const Vec2& dq, const Vec2& ddq,
                           const model::LumpedVector& pi) {
  constexpr double h = 1e-6;
  Mat2 J;
  for (int j = 0; j < 2; ++j) {
    Vec2 up = q, down = q;
    up[j] += h;
    down[j] -= h;
    J.col(j) = (model::regressor(g, coulomb_velocity, up, dq, ddq) - model::regressor(g, coulomb_velocity, down, dq, ddq)) *
               pi / (2.0 * h);
  }
  return J;
}

}  // namespace flgrip::ident
