#include "flgrip/ident/differentiate.hpp"

#include <Eigen/QR>
#include <array>
#include <cmath>
#include <complex>
#include <string>

#include "flgrip/core/error.hpp"

namespace flgrip::ident {
namespace {

constexpr std::string_view kWhere = "savitzky_golay";
constexpr int kMaxOrder = 10;
constexpr int kMaxHalfWindow = 1000;
constexpr double kUniformTolerance = 1e-6;  // relative spread of the sampling interval

// Weights of all three derivatives at every offset r = -m..m: column (r + m) of result[d] holds h
// with estimate_d = sum_j h[j] q[window_start + j] / dt^d (d-th derivative per sample^d).
// The polynomial is fitted in the scaled coordinate u = (j - m) / m in [-1, 1], which keeps the
// monomial least-squares problem well conditioned; d/dj = (1/m) d/du.
std::array<Eigen::MatrixXd, 3> weights_at_offsets(const SavitzkyGolayOptions& o) {
  const int m = o.half_window, p = o.order, n = 2 * m + 1;
  Eigen::MatrixXd A(n, p + 1);
  for (int j = 0; j < n; ++j) {
    const double u = static_cast<double>(j - m) / m;
    double power = 1.0;
    for (int i = 0; i <= p; ++i, power *= u) A(j, i) = power;
  }
  // Least-squares fit of the coefficients a = P y, P = (A^T A)^-1 A^T via column-pivoted QR.
  const Eigen::MatrixXd P =
      A.colPivHouseholderQr().solve(Eigen::MatrixXd::Identity(n, n));  // (p+1) x n
  std::array<Eigen::MatrixXd, 3> result;
  for (int d = 0; d < 3; ++d) {
    // E(i, r + m) = d^d/du^d u^i at u = r/m, scaled by (1/m)^d to per-sample units.
    Eigen::MatrixXd E = Eigen::MatrixXd::Zero(p + 1, n);
    const double scale = std::pow(1.0 / m, d);
    for (int c = 0; c < n; ++c) {
      const double u = static_cast<double>(c - m) / m;
      for (int i = d; i <= p; ++i) {
        double falling = 1.0;
        for (int k = 0; k < d; ++k) falling *= (i - k);
        E(i, c) = falling * std::pow(u, i - d) * scale;
      }
    }
    result[d] = P.transpose() * E;  // n x n
  }
  return result;
}

void require_derivative(int derivative) {
  require(derivative >= 0 && derivative <= 2, kWhere, "derivative", derivative,
          "must be 0 (angle), 1 (velocity) or 2 (acceleration)");
}

void require_dt(double dt) {
  require(std::isfinite(dt) && dt > 0.0, kWhere, "dt", dt, "must be a finite number > 0 [s]");
}

}  // namespace

void SavitzkyGolayOptions::validate(std::string_view where) const {
  require(order >= 2, where, "order", order, "must be >= 2 (ddq needs a quadratic)");
  require(order <= kMaxOrder, where, "order", order,
          "must be <= " + std::to_string(kMaxOrder) +
              " (higher degrees make the least-squares fit ill-conditioned)");
  const int min_half = order / 2 + 1;
  require(half_window >= min_half, where, "half_window", half_window,
          "must be >= order/2 + 1 = " + std::to_string(min_half) +
              " so that the window of 2 half_window + 1 samples exceeds order");
  require(half_window <= kMaxHalfWindow, where, "half_window", half_window,
          "must be <= " + std::to_string(kMaxHalfWindow));
}

Eigen::VectorXd savitzky_golay_weights(const SavitzkyGolayOptions& options, int derivative,
                                       int offset) {
  options.validate(kWhere);
  require_derivative(derivative);
  const int m = options.half_window;
  require(offset >= -m && offset <= m, kWhere, "offset", offset,
          "must be within [-half_window, half_window] = [-" + std::to_string(m) + ", " +
              std::to_string(m) + "]");
  return weights_at_offsets(options)[derivative].col(offset + m);
}

DerivativeEstimate savitzky_golay(const std::vector<double>& t, const std::vector<Vec2>& q,
                                  const SavitzkyGolayOptions& options) {
  options.validate(kWhere);
  FLGRIP_DEMAND(t.size() == q.size());
  const int m = options.half_window;
  const std::size_t n = t.size(), width = static_cast<std::size_t>(2 * m + 1);
  require(n >= width, kWhere, "samples", static_cast<double>(n),
          "must be >= 2 half_window + 1 = " + std::to_string(width));

  const double dt = (t.back() - t.front()) / static_cast<double>(n - 1);
  require(std::isfinite(dt) && dt > 0.0, kWhere, "mean dt", dt,
          "must be a finite number > 0 [s] (t must increase)");
  // Name the sample whose step deviates most (a gap or a duplicate stands out that way).
  std::size_t worst = 0;
  double worst_deviation = 0.0;
  for (std::size_t k = 1; k < n; ++k) {
    const double deviation = std::abs((t[k] - t[k - 1]) - dt);
    if (!(deviation <= worst_deviation)) {  // also catches NaN
      worst = k;
      worst_deviation = deviation;
      if (std::isnan(deviation)) break;
    }
  }
  if (!(worst_deviation <= kUniformTolerance * dt)) {
    const std::string k = std::to_string(worst), previous = std::to_string(worst - 1);
    throw InputError(std::string(kWhere) + ": t[" + k + "] = " + format_number(t[worst]) +
                     ": sampling must be uniform: t[" + k + "] - t[" + previous + "] = " +
                     format_number(t[worst] - t[worst - 1]) + " s differs from the mean step " +
                     format_number(dt) + " s by more than 1e-6 of it");
  }

  const std::array<Eigen::MatrixXd, 3> W = weights_at_offsets(options);
  const double scale[3] = {1.0, 1.0 / dt, 1.0 / (dt * dt)};
  DerivativeEstimate out;
  out.q.resize(n);
  out.dq.resize(n);
  out.ddq.resize(n);
  out.first = static_cast<std::size_t>(m);
  out.last = n - 1 - static_cast<std::size_t>(m);
  std::vector<Vec2>* targets[3] = {&out.q, &out.dq, &out.ddq};
  for (std::size_t k = 0; k < n; ++k) {
    // The window [start, start + 2m] is centred on k in the interior and clamped at the ends.
    const std::size_t start = k < out.first ? 0 : (k > out.last ? n - width : k - out.first);
    const int column = static_cast<int>(k - start);  // = offset + m
    for (int d = 0; d < 3; ++d) {
      Vec2 sum = Vec2::Zero();
      for (std::size_t j = 0; j < width; ++j) sum += W[d](static_cast<Eigen::Index>(j), column) * q[start + j];
      (*targets[d])[k] = sum * scale[d];
    }
  }
  return out;
}

Eigen::Vector3d savitzky_golay_noise_gain(const SavitzkyGolayOptions& options, double dt) {
  options.validate(kWhere);
  require_dt(dt);
  const std::array<Eigen::MatrixXd, 3> W = weights_at_offsets(options);
  const int m = options.half_window;
  return Eigen::Vector3d(W[0].col(m).norm(), W[1].col(m).norm() / dt,
                         W[2].col(m).norm() / (dt * dt));
}

double savitzky_golay_bias(const SavitzkyGolayOptions& options, double dt, int derivative,
                           double omega) {
  options.validate(kWhere);
  require_dt(dt);
  require_derivative(derivative);
  require(std::isfinite(omega) && omega > 0.0, kWhere, "omega", omega,
          "must be a finite number > 0 [rad/s]");
  const int m = options.half_window;
  const Eigen::VectorXd h = weights_at_offsets(options)[derivative].col(m);
  // H_d(omega) = sum_j h_j exp(i omega (j - m) dt) / dt^d for an input exp(i omega t).
  std::complex<double> H = 0.0;
  for (int j = 0; j <= 2 * m; ++j) {
    H += h[j] * std::polar(1.0, omega * (j - m) * dt);
  }
  const double omega_d = std::pow(omega, derivative);
  H /= std::pow(dt, derivative);
  const std::complex<double> exact = derivative == 0   ? std::complex<double>(1.0, 0.0)
                                     : derivative == 1 ? std::complex<double>(0.0, omega)
                                                       : std::complex<double>(-omega * omega, 0.0);
  return std::abs(H - exact) / omega_d;
}

}  // namespace flgrip::ident
