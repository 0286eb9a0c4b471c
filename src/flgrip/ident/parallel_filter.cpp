#include "flgrip/ident/parallel_filter.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "flgrip/core/error.hpp"
#include "flgrip/model/dynamics.hpp"

namespace flgrip::ident {
namespace {

constexpr int kMaxOrder = 12;
constexpr double kUniformTolerance = 1e-6;  // relative spread of the sampling interval
constexpr double kTruncation = 1e-12;       // |h''| below this share of its peak counts as 0
constexpr double kMaxCutoffShare = 0.05;    // cutoff_hz <= sample rate / 20
constexpr double kPi = 3.14159265358979323846;

double normal_pdf(double u) { return std::exp(-0.5 * u * u) / std::sqrt(2.0 * kPi); }
double normal_cdf(double u) { return 0.5 * std::erfc(-u / std::sqrt(2.0)); }

// He_0(u) .. He_(count-1)(u), probabilists' Hermite polynomials.
void hermite(double u, int count, double* he) {
  he[0] = 1.0;
  if (count > 1) he[1] = u;
  for (int m = 1; m + 1 < count; ++m) he[m + 1] = u * he[m] - m * he[m - 1];
}

// P(Poisson(x) <= n) = exp(-x) sum_{k<=n} x^k / k!.
double poisson_cdf(int n, double x) {
  double term = std::exp(-x), sum = term;
  for (int k = 1; k <= n; ++k) {
    term *= x / k;
    sum += term;
  }
  return sum;
}

// x with P(Poisson(x) <= n) = level, by bisection (the cdf decreases in x).
double poisson_level(int n, double level) {
  double lo = 0.0, hi = 10.0 * n + 100.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (poisson_cdf(n, mid) > level ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace

void ParallelFilterOptions::validate(std::string_view where) const {
  require(std::isfinite(cutoff_hz) && cutoff_hz > 0.0, where, "cutoff_hz", cutoff_hz,
          "must be a finite number > 0 Hz");
  require(order >= 1 && order <= kMaxOrder, where, "order", order,
          "must be in 1.." + std::to_string(kMaxOrder));
  require(decimation >= 0, where, "decimation", decimation, "must be >= 0 (0 = automatic)");
}

ParallelKernel::ParallelKernel(double cutoff_hz, int order) : order_(order) {
  ParallelFilterOptions o;
  o.cutoff_hz = cutoff_hz;
  o.order = order;
  o.validate("parallel filter");
  a_.resize(order + 1);
  double factorial = 1.0;
  for (int k = 0; k <= order; ++k) {
    if (k > 0) factorial *= k;
    a_[k] = std::pow(-0.5, k) / factorial;
  }
  // |H| = 1/2 at f_c: x = sigma^2 omega_c^2 / 2 = poisson_level(n, 1/2).
  sigma_ = std::sqrt(2.0 * poisson_level(order, 0.5)) / (2.0 * kPi * cutoff_hz);
  // Support: the last u where |h''| (the slowest to decay) exceeds kTruncation of its peak.
  double peak = 0.0, last = 0.0;
  for (double u = 0.0; u <= 60.0; u += 0.005) peak = std::max(peak, std::abs(derivative(2, u * sigma_)));
  for (double u = 0.0; u <= 60.0; u += 0.005)
    if (std::abs(derivative(2, u * sigma_)) > kTruncation * peak) last = u;
  half_support_ = (last + 0.01) * sigma_;
}

double ParallelKernel::derivative(int d, double tau) const {
  FLGRIP_DEMAND(d >= 0 && d <= 2);
  const double u = tau / sigma_;
  double he[2 * kMaxOrder + 3];
  hermite(u, 2 * order_ + 3, he);
  double sum = 0.0;
  for (int k = 0; k <= order_; ++k) sum += a_[k] * he[2 * k + d];
  const double sign = d == 1 ? -1.0 : 1.0;
  return sign * normal_pdf(u) * sum / std::pow(sigma_, d + 1);
}

double ParallelKernel::integral(double tau) const {
  const double u = tau / sigma_;
  double he[2 * kMaxOrder + 3];
  hermite(u, 2 * order_ + 3, he);
  double sum = 0.0;
  for (int k = 1; k <= order_; ++k) sum += a_[k] * he[2 * k - 1];
  return normal_cdf(u) - normal_pdf(u) * sum;
}

double ParallelKernel::response(double f_hz) const {
  const double w = 2.0 * kPi * f_hz;
  return poisson_cdf(order_, 0.5 * sigma_ * sigma_ * w * w);
}

double ParallelKernel::frequency_at(double level) const {
  FLGRIP_DEMAND(level > 0.0 && level < 1.0);
  return std::sqrt(2.0 * poisson_level(order_, level)) / sigma_ / (2.0 * kPi);
}

ParallelWeights parallel_weights(const ParallelKernel& kernel, double dt) {
  FLGRIP_DEMAND(std::isfinite(dt) && dt > 0.0);
  ParallelWeights pw;
  pw.M = static_cast<int>(std::ceil(kernel.half_support() / dt));
  const int n = 2 * pw.M + 1;
  for (Eigen::VectorXd& w : pw.w) w.resize(n);
  pw.hold.resize(n);
  for (int m = -pw.M; m <= pw.M; ++m) {
    const double tau = m * dt;
    for (int d = 0; d < 3; ++d) pw.w[d][m + pw.M] = dt * kernel.derivative(d, tau);
    pw.hold[m + pw.M] = kernel.integral(tau) - kernel.integral(tau - dt);
  }
  return pw;
}

ParallelFilterResult parallel_filter(const Dataset& data, const MeasurementChain& chain,
                                     const ParallelFilterOptions& options, std::string_view where) {
  const std::string w(where);
  options.validate(w + ": parallel filter");
  FLGRIP_DEMAND(data.q.size() == data.t.size() && data.tau.size() == data.t.size());
  const std::size_t n = data.t.size();
  require(n >= 3, where, "samples", static_cast<double>(n), "must be >= 3");
  const double dt = (data.t.back() - data.t.front()) / static_cast<double>(n - 1);
  require(std::isfinite(dt) && dt > 0.0, where, "mean dt", dt, "must be a finite number > 0 [s] (t must increase)");
  for (std::size_t k = 1; k < n; ++k) {
    const double step = data.t[k] - data.t[k - 1];
    if (!(std::abs(step - dt) <= kUniformTolerance * dt))
      throw InputError(w + ": t[" + std::to_string(k) + "] = " + format_number(data.t[k]) +
                       ": sampling must be uniform: the step " + format_number(step) + " s differs from the mean step " +
                       format_number(dt) + " s by more than 1e-6 of it");
  }
  const double rate = 1.0 / dt;
  require(options.cutoff_hz <= kMaxCutoffShare * rate, where, "parallel filter: cutoff_hz", options.cutoff_hz,
          "must be <= sample rate / 20 = " + format_number(kMaxCutoffShare * rate) + " Hz");

  // Rows of the torque acting over [t_j, t_(j+1)): a_j = tau[j - shift].
  int shift = 0;
  if (chain.digital()) {
    const double ratio = chain.sample_period / dt;
    const double whole = std::round(ratio);
    require(whole >= 1.0 && std::abs(ratio - whole) <= 1e-6 * ratio, where, "chain.sample_period",
            chain.sample_period,
            "must be a whole multiple of the sampling step " + format_number(dt) + " s (the hold is on the data's grid)");
    if (chain.torque == TorqueSignal::command) shift = chain.delay_samples * static_cast<int>(whole);
  }

  const ParallelKernel kernel(options.cutoff_hz, options.order);
  const ParallelWeights pw = parallel_weights(kernel, dt);
  const int M = pw.M;
  const auto first = static_cast<std::size_t>(M + shift);
  require(n >= first + static_cast<std::size_t>(M) + 3, where, "samples", static_cast<double>(n),
          "must be >= the filter's support 2 M + 1 = " + std::to_string(2 * M + 1) + " (" +
              format_number(2 * kernel.half_support()) + " s at cutoff_hz = " + format_number(options.cutoff_hz) +
              " Hz) plus the delay and a few samples");
  const std::size_t last = n - 1 - static_cast<std::size_t>(M);
  int D = options.decimation;
  if (D == 0) D = std::max(1, static_cast<int>(std::floor(rate / (2.0 * kernel.frequency_at(std::sqrt(0.5))))));

  ParallelFilterResult out;
  out.decimation = D;
  out.half_length = M;
  out.cutoff_hz = options.cutoff_hz;
  out.noise_gain = Eigen::Vector3d(pw.w[0].norm(), pw.w[1].norm(), pw.w[2].norm());
  const bool held = chain.digital();
  const Eigen::VectorXd& wt = held ? pw.hold : pw.w[0];
  const Vec2 offset = Vec2::Constant(chain.reading_offset());
  // Centre the decimated grid in the usable range.
  out.raw_samples = n;
  out.weights = pw;
  out.held = held;
  out.shift = shift;
  const std::size_t count = (last - first) / static_cast<std::size_t>(D) + 1;
  const std::size_t start = first + ((last - first) - (count - 1) * static_cast<std::size_t>(D)) / 2;
  FitData& fit = out.fit;
  for (auto* v : {&fit.q, &fit.dq, &fit.ddq, &fit.tau}) v->reserve(count);
  out.t.reserve(count);
  for (std::size_t k = start; k <= last; k += static_cast<std::size_t>(D)) {
    Vec2 s[3] = {Vec2::Zero(), Vec2::Zero(), Vec2::Zero()};
    Vec2 tau = Vec2::Zero();
    for (int m = -M; m <= M; ++m) {
      const std::size_t j = k - static_cast<std::size_t>(m);  // k - m >= 0 since k >= M
      const Vec2& q = data.q[j];
      for (int d = 0; d < 3; ++d) s[d] += pw.w[d][m + M] * q;
      tau += wt[m + M] * data.tau[j - static_cast<std::size_t>(shift)];
    }
    out.t.push_back(data.t[k]);
    out.rows.push_back(k);
    fit.q.push_back(s[0] + offset);
    fit.dq.push_back(s[1]);
    fit.ddq.push_back(s[2]);
    fit.tau.push_back(tau);
  }
  return out;
}

PropagatedCovariance propagated_covariance(const ParallelFilterResult& f, const model::Parameters& estimate,
                                           const Unknowns& unknowns, const NoiseModel& weights,
                                           const Vec2& angle_variance,
                                           const std::vector<model::RegressorMatrix>* instruments) {
  const int p = unknowns.count();
  const FitData& fit = f.fit;
  const std::size_t n = fit.size();
  FLGRIP_DEMAND(f.rows.size() == n && n > 0);
  const Eigen::MatrixXd G = lumped_jacobian(estimate, unknowns);  // 9 x p
  const model::LumpedVector pi = model::lumped_parameters(estimate);
  const double g = estimate.g, v = estimate.coulomb_velocity;
  const Eigen::Vector2d w = weights.tau_std.cwiseInverse();
  const auto torque = [&](const Vec2& q, const Vec2& dq, const Vec2& ddq) -> Vec2 {
    return model::regressor(g, v, q, dq, ddq) * pi;
  };
  // Per fitted sample: J (2 x p) and d(Y pi)/d(q, dq, ddq) (2 x 2 each), weighted.
  std::vector<Eigen::MatrixXd> J(n);
  std::vector<Eigen::Matrix2d> B[3];
  for (auto& b : B) b.resize(n);
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(p, p);
  Vec2 mean_square = Vec2::Zero();
  for (std::size_t s = 0; s < n; ++s) {
    const Vec2 &q = fit.q[s], &dq = fit.dq[s], &ddq = fit.ddq[s];
    J[s] = w.asDiagonal() * (model::regressor(g, v, q, dq, ddq) * G);
    A += J[s].transpose() * J[s];
    mean_square += (w.asDiagonal() * (fit.tau[s] - torque(q, dq, ddq))).cwiseAbs2();
    for (int i = 0; i < 2; ++i) {
      const Vec2 e = Vec2::Unit(i);
      constexpr double h = 1e-6;
      B[0][s].col(i) = w.asDiagonal() * ((torque(q + h * e, dq, ddq) - torque(q - h * e, dq, ddq)) / (2 * h));
      B[1][s].col(i) = w.asDiagonal() * ((torque(q, dq + h * e, ddq) - torque(q, dq - h * e, ddq)) / (2 * h));
      B[2][s].col(i) = w.asDiagonal() * (torque(q, dq, ddq + e) - torque(q, dq, ddq));
    }
  }
  Eigen::MatrixXd A_inv;
  if (instruments == nullptr) {
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(A);
    FLGRIP_DEMAND(ldlt.info() == Eigen::Success);
    A_inv = ldlt.solve(Eigen::MatrixXd::Identity(p, p));
  } else {
    // IV: d theta = H^-1 sum (W Z_s G)^T dr_s, H = sum (W Z_s G)^T J_s; C below uses W Z_s G.
    FLGRIP_DEMAND(instruments->size() == n);
    Eigen::MatrixXd H = Eigen::MatrixXd::Zero(p, p);
    for (std::size_t s = 0; s < n; ++s) {
      Eigen::MatrixXd Jz = w.asDiagonal() * ((*instruments)[s] * G);
      H += Jz.transpose() * J[s];
      J[s] = std::move(Jz);
    }
    A_inv = H.partialPivLu().inverse();
  }

  // d theta / d noise of each row: g_j (angle), h_j (torque), p x 2 each (column = joint).
  const ParallelWeights& pw = f.weights;
  const int M = pw.M;
  const Eigen::VectorXd& wt = f.held ? pw.hold : pw.w[0];
  std::vector<Eigen::MatrixXd> ga(f.raw_samples, Eigen::MatrixXd::Zero(p, 2)), gt(ga);
  Vec2 angle_explained = Vec2::Zero();  // mean weighted residual variance due to angle noise
  for (std::size_t s = 0; s < n; ++s) {
    const Eigen::MatrixXd C = A_inv * J[s].transpose();  // p x 2 (weighted residual -> theta)
    const Eigen::MatrixXd Ct = C * w.asDiagonal();        // per unit raw torque
    for (int m = -M; m <= M; ++m) {
      const Eigen::Matrix2d D = -(pw.w[0][m + M] * B[0][s] + pw.w[1][m + M] * B[1][s] + pw.w[2][m + M] * B[2][s]);
      const std::size_t j = f.rows[s] - static_cast<std::size_t>(m);
      ga[j] += C * D;
      gt[j - static_cast<std::size_t>(f.shift)] += wt[m + M] * Ct;
      angle_explained += (D * angle_variance.asDiagonal() * D.transpose()).diagonal();
    }
  }
  const double nn = static_cast<double>(n);
  const double dof = nn / std::max(1.0, nn - 0.5 * p);
  const double wt2 = wt.squaredNorm();
  PropagatedCovariance out;
  Vec2 torque_variance;
  for (int i = 0; i < 2; ++i) {
    const double excess = std::max(0.0, mean_square[i] * dof / nn - angle_explained[i] / nn);
    torque_variance[i] = excess / (w[i] * w[i] * wt2);
    out.torque_noise_std[i] = std::sqrt(torque_variance[i]);
  }
  out.covariance = Eigen::MatrixXd::Zero(p, p);
  for (std::size_t j = 0; j < f.raw_samples; ++j)
    out.covariance += ga[j] * angle_variance.asDiagonal() * ga[j].transpose() +
                      gt[j] * torque_variance.asDiagonal() * gt[j].transpose();
  return out;
}

void replace_covariance(NlsResult& nls, const Eigen::MatrixXd& covariance) {
  const auto p = covariance.rows();
  FLGRIP_DEMAND(covariance.cols() == p && static_cast<std::size_t>(p) == nls.estimates.size());
  nls.covariance = covariance;
  Eigen::VectorXd stds(p);
  for (Eigen::Index c = 0; c < p; ++c) stds[c] = std::sqrt(std::max(covariance(c, c), 0.0));
  for (Eigen::Index r = 0; r < p; ++r)
    for (Eigen::Index c = 0; c < p; ++c) {
      const double d = stds[r] * stds[c];
      nls.correlation(r, c) = r == c ? 1.0 : d > 0.0 ? covariance(r, c) / d : 0.0;
    }
  constexpr double kZ95 = 1.959963984540054;
  for (Eigen::Index c = 0; c < p; ++c) {
    ParameterEstimate& e = nls.estimates[static_cast<std::size_t>(c)];
    e.std = stds[c];
    e.lower95 = e.value - kZ95 * e.std;
    e.upper95 = e.value + kZ95 * e.std;
  }
}

}  // namespace flgrip::ident
