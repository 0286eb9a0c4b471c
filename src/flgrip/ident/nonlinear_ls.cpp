#include "flgrip/ident/nonlinear_ls.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <mutex>

#include <Eigen/QR>
#include <Eigen/SVD>
#include <ceres/ceres.h>
#include <glog/logging.h>

#include "flgrip/core/error.hpp"
#include "flgrip/model/dynamics.hpp"

// The robot on Ceres Jets of the nine physical parameters: the identification owns this
// instantiation, so that the simulator's targets need no Ceres.
template class flgrip::model::ModelTpl<ceres::Jet<double, 9>>;

namespace flgrip::ident {
namespace {

// Physical parameters in a fixed order of 9 (the arguments of model::lumped_parameters), named
// as in model::parameter_fields(): m1, l1, m2, l2 | payload | viscous1, viscous2, coulomb1,
// coulomb2. Ceres sees three blocks (4, 1, 4); blocks not estimated are constant.
constexpr int kAll = 9;
constexpr std::array<const char*, kAll> kNames = {"m1",       "l1",       "m2",       "l2",
                                                  "payload_mass", "viscous1", "viscous2",
                                                  "coulomb1", "coulomb2"};
constexpr double kScaleFloor = 1e-6;  // scale [SI] of a parameter whose start (or value) is 0
constexpr double kPositiveBound = 1e-9;  // lower bound on u for masses and lengths (u ~ 1)
constexpr double kZ95 = 1.959963984540054;
// A parameter whose component in the near-null right singular vectors (unit norm) exceeds this
// moves along an undetermined direction: its variance is infinite, not the pseudo-inverse's.
constexpr double kNullShare = 1e-6;
// Without loss, residuals are grouped into blocks of this many (pi(theta) is then evaluated once
// per block); a robust loss needs one block per residual, since Ceres applies rho per block.
constexpr int kChunk = 256;

// The fields of kNames in model::parameter_fields() (their accessors).
const std::array<const model::ParameterField*, kAll>& fields() {
  static const std::array<const model::ParameterField*, kAll> f = [] {
    std::array<const model::ParameterField*, kAll> a{};
    for (int i = 0; i < kAll; ++i) {
      a[i] = model::find_parameter_field(kNames[i]);
      FLGRIP_DEMAND(a[i] != nullptr && "an estimated parameter that is no field of model::Parameters");
    }
    return a;
  }();
  return f;
}

std::array<double, kAll> all_values(const model::Parameters& p) {
  std::array<double, kAll> v{};
  for (int i = 0; i < kAll; ++i) v[i] = fields()[i]->get(p);
  return v;
}

void set_value(model::Parameters& p, int i, double v) {
  FLGRIP_DEMAND(i >= 0 && i < kAll);
  fields()[i]->field(p) = v;
}

std::vector<int> estimated_indices(const Unknowns& u) {
  std::vector<int> idx = {0, 1, 2, 3};
  if (u.payload) idx.push_back(4);
  if (u.friction) idx.insert(idx.end(), {5, 6, 7, 8});
  return idx;
}

/// pi(theta) for the nine physical parameters (docs/model.md, "Lumped parameters"): the model's
/// own template (model::ModelTpl computes its coefficients with it), here on Ceres Jets.
template <class T>
std::array<T, kAll> lumped_of(const T* th) {
  const model::LumpedVectorTpl<T> p =
      model::lumped_parameters(th[0], th[1], th[2], th[3], th[4], th[5], th[6], th[7], th[8]);
  return {p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8]};
}

/// Residuals r_i = b_i - Wy_i . pi(s * u) of `count` consecutive weighted rows. Pure arithmetic on
/// plain arrays: nothing here can throw, so no exception can cross into Ceres.
struct ChunkResidual {
  const double* yw;     // count x 9, row-major weighted regressor rows
  const double* bw;     // count weighted torques
  const double* scale;  // 9 scales s_i
  int count;

  template <class T>
  bool operator()(const T* a, const T* b, const T* c, T* r) const {
    const T th[kAll] = {scale[0] * a[0], scale[1] * a[1], scale[2] * a[2], scale[3] * a[3],
                        scale[4] * b[0], scale[5] * c[0], scale[6] * c[1], scale[7] * c[2],
                        scale[8] * c[3]};
    const std::array<T, kAll> pi = lumped_of(th);
    for (int i = 0; i < count; ++i) {
      const double* y = yw + kAll * i;
      T s(bw[i]);
      for (int j = 0; j < kAll; ++j) {
        if (y[j] != 0.0) s -= y[j] * pi[j];
      }
      r[i] = s;
    }
    return true;
  }
};

void init_logging_once() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (!google::IsGoogleLoggingInitialized()) {
      FLAGS_logtostderr = true;  // no log files
      FLAGS_minloglevel = google::GLOG_ERROR;
      google::InitGoogleLogging("flgrip");
    }
  });
}

std::string number3(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

/// A readable description of a near-null direction v of the Jacobian in relative coordinates.
std::string describe_null_direction(Eigen::VectorXd v, const std::vector<int>& idx,
                                    const std::vector<bool>& log_coordinate, double ratio) {
  const double vmax = v.cwiseAbs().maxCoeff();
  std::vector<int> sig;
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (std::abs(v[i]) >= 0.05 * vmax) sig.push_back(static_cast<int>(i));
  }
  // Sign convention: the smallest significant component positive.
  int smallest = sig.front();
  for (int i : sig) {
    if (std::abs(v[i]) < std::abs(v[smallest])) smallest = i;
  }
  if (v[smallest] < 0.0) v = -v;
  std::string names, combination;
  bool all_log = true;
  for (int i : sig) {
    const std::string name = kNames[idx[i]];
    names += (names.empty() ? "" : ", ") + name;
    const double c = v[i];
    combination += combination.empty() ? (c < 0 ? "-" : "") : (c < 0 ? " - " : " + ");
    combination += number3(std::abs(c)) + " ";
    combination += log_coordinate[i] ? "log " + name : name + "/" + number3(kScaleFloor);
    all_log = all_log && log_coordinate[i];
  }
  std::string text = names + (sig.size() > 1 ? " are" : " is") + " not separately identifiable " +
                     "(sigma/sigma_max = " + number3(ratio) + "): changing " + combination +
                     " leaves the torques unchanged";
  // A power law theta_i -> a^k_i theta_i when the exponents are (near) integers.
  if (all_log && sig.size() > 1) {
    bool integral = true;
    std::string law;
    for (int i : sig) {
      const double k = v[i] / v[smallest];
      const double kr = std::round(k);
      integral = integral && std::abs(k - kr) < 0.02;
      const std::string name = kNames[idx[i]];
      law += (law.empty() ? "" : ", ") + name + " -> " + name +
             (kr == 1.0 ? " a" : " a^" + number3(kr));
    }
    if (integral) text += ", i.e. " + law + " for any a > 0";
  }
  return text;
}

}  // namespace

std::vector<std::string> parameter_names(const Unknowns& unknowns) {
  std::vector<std::string> names;
  for (int i : estimated_indices(unknowns)) names.emplace_back(kNames[i]);
  return names;
}

Eigen::VectorXd parameter_values(const model::Parameters& p, const Unknowns& unknowns) {
  const std::vector<int> idx = estimated_indices(unknowns);
  const std::array<double, kAll> all = all_values(p);
  Eigen::VectorXd v(static_cast<Eigen::Index>(idx.size()));
  for (std::size_t i = 0; i < idx.size(); ++i) v[static_cast<Eigen::Index>(i)] = all[idx[i]];
  return v;
}

Eigen::MatrixXd lumped_jacobian(const model::Parameters& p, const Unknowns& unknowns) {
  using Jet = ceres::Jet<double, kAll>;
  const std::array<double, kAll> all = all_values(p);
  Jet th[kAll];
  for (int i = 0; i < kAll; ++i) th[i] = Jet(all[i], i);
  const std::array<Jet, kAll> pi = lumped_of(th);
  const std::vector<int> idx = estimated_indices(unknowns);
  Eigen::MatrixXd D(kAll, static_cast<Eigen::Index>(idx.size()));
  for (int r = 0; r < kAll; ++r) {
    for (std::size_t c = 0; c < idx.size(); ++c) D(r, static_cast<Eigen::Index>(c)) = pi[r].v[idx[c]];
  }
  return D;
}

void NlsOptions::validate(std::string_view where) const {
  require(std::isfinite(loss_scale) && loss_scale > 0.0, where, "loss_scale", loss_scale,
          "must be a finite number > 0");
  require(max_iterations >= 1, where, "max_iterations", max_iterations, "must be >= 1");
  require(function_tolerance >= 0.0, where, "function_tolerance", function_tolerance,
          "must be >= 0");
  require(gradient_tolerance >= 0.0, where, "gradient_tolerance", gradient_tolerance,
          "must be >= 0");
  require(parameter_tolerance >= 0.0, where, "parameter_tolerance", parameter_tolerance,
          "must be >= 0");
  require(rank_tolerance > 0.0 && rank_tolerance < 1.0, where, "rank_tolerance", rank_tolerance,
          "must be in (0, 1)");
}

std::string_view to_string(NlsOptions::Loss loss) { return enum_name(kLossNames, loss, "unknown"); }

NlsOptions::Loss parse_loss(std::string_view text, std::string_view where) {
  return parse_enum(kLossNames, text, where, "loss");
}

NlsResult nonlinear_least_squares(const FitData& data, const model::Parameters& start,
                                  const Unknowns& unknowns, const NoiseModel& noise,
                                  const NlsOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  constexpr std::string_view kWhere = "nonlinear_least_squares";
  const std::vector<int> idx = estimated_indices(unknowns);
  const int p = static_cast<int>(idx.size());
  data.validate(kWhere, p);
  noise.validate(kWhere);
  options.validate(kWhere);
  start.validate(std::string(kWhere) + ": start");
  init_logging_once();

  // Weighted regressor rows and torques, 2 per sample; known (constant) parameters stay in pi.
  const std::size_t n = data.size();
  const int num_residuals = static_cast<int>(2 * n);
  std::vector<double> yw(static_cast<std::size_t>(num_residuals) * kAll), bw(num_residuals);
  for (std::size_t s = 0; s < n; ++s) {
    const model::RegressorMatrix Y =
        model::regressor(start.g, start.coulomb_velocity, data.q[s], data.dq[s], data.ddq[s]);
    for (int j = 0; j < 2; ++j) {
      const double w = 1.0 / noise.tau_std[j];
      const std::size_t r = 2 * s + j;
      for (int c = 0; c < kAll; ++c) yw[r * kAll + c] = w * Y(j, c);
      bw[r] = w * data.tau[s][j];
    }
  }

  // Scaled unknowns theta_i = s_i u_i; u = 1 at the start (0 for a zero start).
  const std::array<double, kAll> theta0 = all_values(start);
  std::array<double, kAll> scale{}, u{};
  for (int i = 0; i < kAll; ++i) {
    scale[i] = theta0[i] != 0.0 ? std::abs(theta0[i]) : kScaleFloor;
    u[i] = theta0[i] / scale[i];
  }
  double* ua = u.data();
  double* ub = u.data() + 4;
  double* uc = u.data() + 5;

  std::unique_ptr<ceres::LossFunction> loss;
  if (options.loss == NlsOptions::Loss::huber) loss = std::make_unique<ceres::HuberLoss>(options.loss_scale);
  if (options.loss == NlsOptions::Loss::cauchy) loss = std::make_unique<ceres::CauchyLoss>(options.loss_scale);
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  const int chunk = loss ? 1 : kChunk;
  for (int begin = 0; begin < num_residuals; begin += chunk) {
    const int count = std::min(chunk, num_residuals - begin);
    auto* functor = new ChunkResidual{yw.data() + static_cast<std::size_t>(begin) * kAll,
                                      bw.data() + begin, scale.data(), count};
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<ChunkResidual, ceres::DYNAMIC, 4, 1, 4>(functor, count),
        loss.get(), ua, ub, uc);
  }
  std::vector<double*> blocks = {ua};
  for (int i = 0; i < 4; ++i) problem.SetParameterLowerBound(ua, i, kPositiveBound);
  if (unknowns.payload) {
    blocks.push_back(ub);
    problem.SetParameterLowerBound(ub, 0, 0.0);
  } else {
    problem.SetParameterBlockConstant(ub);
  }
  if (unknowns.friction) {
    blocks.push_back(uc);
    for (int i = 0; i < 4; ++i) problem.SetParameterLowerBound(uc, i, 0.0);
  } else {
    problem.SetParameterBlockConstant(uc);
  }

  ceres::Solver::Options solver_options;
  solver_options.minimizer_type = ceres::TRUST_REGION;
  solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.gradient_tolerance = options.gradient_tolerance;
  solver_options.parameter_tolerance = options.parameter_tolerance;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  solver_options.num_threads = 1;

  NlsResult result;
  result.num_residuals = num_residuals;
  result.parameters = start;
  std::string invalid;
  if (!solver_options.IsValid(&invalid)) {
    result.termination = "invalid Ceres options: " + invalid;
    return result;
  }
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  const bool solver_converged = summary.termination_type == ceres::CONVERGENCE ||
                                summary.termination_type == ceres::USER_SUCCESS;
  result.termination =
      std::string(ceres::TerminationTypeToString(summary.termination_type)) + ": " + summary.message;
  result.iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
  result.initial_cost = summary.initial_cost;
  result.final_cost = summary.final_cost;

  std::array<double, kAll> theta{};
  for (int i = 0; i < kAll; ++i) theta[i] = scale[i] * u[i];
  for (int i : idx) set_value(result.parameters, i, theta[i]);
  const double dof = static_cast<double>(num_residuals - p);
  const double variance = 2.0 * summary.final_cost / dof;
  result.residual_std = std::sqrt(variance);

  // Identifiability: Jacobian d r / d u at the solution, turned into relative coordinates.
  {
    ceres::Problem::EvaluateOptions eval;
    eval.parameter_blocks = blocks;
    eval.apply_loss_function = false;
    double cost = 0.0;
    ceres::CRSMatrix crs;
    if (problem.Evaluate(eval, &cost, nullptr, nullptr, &crs)) {
      std::vector<bool> log_coordinate(p);
      Eigen::VectorXd to_relative(p);
      for (int c = 0; c < p; ++c) {
        const double th = std::abs(theta[idx[c]]);
        log_coordinate[c] = th > kScaleFloor;
        to_relative[c] = (log_coordinate[c] ? th : kScaleFloor) / scale[idx[c]];
      }
      Eigen::MatrixXd J = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
      for (int r = 0; r < crs.num_rows; ++r) {
        for (int k = crs.rows[r]; k < crs.rows[r + 1]; ++k) J(r, crs.cols[k]) = crs.values[k];
      }
      J = J * to_relative.asDiagonal();
      const Eigen::HouseholderQR<Eigen::MatrixXd> qr(J);
      const Eigen::MatrixXd R = qr.matrixQR().topRows(p).triangularView<Eigen::Upper>();
      const Eigen::JacobiSVD<Eigen::MatrixXd> svd(R, Eigen::ComputeFullV);
      result.singular_values = svd.singularValues();
      const double smax = result.singular_values[0], smin = result.singular_values[p - 1];
      result.condition_number = smin > 0.0 ? smax / smin : kInf;
      result.rank = 0;
      for (int c = 0; c < p; ++c) {
        result.rank += result.singular_values[c] > options.rank_tolerance * smax;
      }
      result.null_directions = svd.matrixV().rightCols(p - result.rank);
      for (int c = result.rank; c < p; ++c) {
        const double ratio = smax > 0.0 ? result.singular_values[c] / smax : 0.0;
        result.unidentifiable.push_back(
            describe_null_direction(svd.matrixV().col(c), idx, log_coordinate, ratio));
      }
    } else {
      result.termination += "; Jacobian evaluation at the solution failed";
    }
  }

  // Covariance of u from Ceres (unscaled (J^T J)^+), times the residual variance, mapped to theta.
  ceres::Covariance::Options cov_options;
  cov_options.algorithm_type = ceres::DENSE_SVD;
  cov_options.null_space_rank = -1;
  cov_options.min_reciprocal_condition_number = options.rank_tolerance * options.rank_tolerance;
  cov_options.num_threads = 1;
  ceres::Covariance covariance(cov_options);
  std::vector<const double*> const_blocks(blocks.begin(), blocks.end());
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> cov_u(p, p);
  result.covariance = Eigen::MatrixXd::Constant(p, p, std::nan(""));
  if (covariance.Compute(const_blocks, &problem) &&
      covariance.GetCovarianceMatrix(const_blocks, cov_u.data())) {
    result.covariance_ok = true;
    Eigen::VectorXd s(p);
    for (int c = 0; c < p; ++c) s[c] = scale[idx[c]];
    result.covariance = variance * (s.asDiagonal() * cov_u * s.asDiagonal());
  } else {
    result.termination += "; covariance computation failed";
  }
  // Rank deficient: Ceres' pseudo-inverse gives zero variance along the near-null directions, i.e.
  // claims exact knowledge of precisely the combinations the data do not determine. The honest
  // variance there is infinite: every parameter with a share in such a direction gets an infinite
  // variance and undefined covariances.
  for (int c = 0; c < p && result.covariance_ok; ++c) {
    if (result.null_directions.cols() == 0 || result.null_directions.row(c).norm() <= kNullShare) continue;
    result.covariance.row(c).setConstant(std::nan(""));
    result.covariance.col(c).setConstant(std::nan(""));
    result.covariance(c, c) = kInf;
  }
  result.converged = solver_converged && result.covariance_ok;

  Eigen::VectorXd stds(p);
  for (int c = 0; c < p; ++c) {
    const double v = result.covariance(c, c);
    stds[c] = std::isnan(v) ? v : std::sqrt(std::max(v, 0.0));
  }
  result.correlation = Eigen::MatrixXd::Zero(p, p);
  for (int r = 0; r < p; ++r) {
    for (int c = 0; c < p; ++c) {
      const double d = stds[r] * stds[c];
      if (r == c) result.correlation(r, c) = 1.0;
      else if (!std::isfinite(d)) result.correlation(r, c) = std::nan("");
      else result.correlation(r, c) = d > 0.0 ? result.covariance(r, c) / d : 0.0;
    }
  }
  for (int c = 0; c < p; ++c) {
    const double v = theta[idx[c]];
    result.estimates.push_back({kNames[idx[c]], v, stds[c], v - kZ95 * stds[c], v + kZ95 * stds[c]});
  }
  result.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace flgrip::ident
