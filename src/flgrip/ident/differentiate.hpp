#pragma once
// Zero-phase differentiation of sampled joint angles by a Savitzky-Golay filter: around each
// sample, a polynomial of degree `order` is fitted by least squares to the 2m+1 samples of a
// window (m = half_window), and the smoothed angle, velocity and acceleration are the fitted
// polynomial's value and first two derivatives at that sample. Each output is a fixed linear
// combination (an FIR filter) of the input samples, with coefficients computed once with Eigen.
//
// Why zero-phase: identification regresses tau(t_k) on (q, dq, ddq)(t_k). A causal filter
// (a backward difference, a low-pass) delays its output, so the estimated dq and ddq would belong
// to an earlier instant than the measured tau, and that lag biases every estimated parameter. A
// window centred on t_k has symmetric (q, ddq) or antisymmetric (dq) coefficients, hence a purely
// real or imaginary frequency response: no phase shift, no time lag between q, dq, ddq and tau;
// what remains is an amplitude error that savitzky_golay_bias predicts.
//
// Input angles must be continuous (unwrapped), uniformly sampled, in radians; outputs are in
// rad, rad/s and rad/s^2.
#include <Eigen/Core>
#include <cstddef>
#include <string_view>
#include <vector>

#include "flgrip/core/types.hpp"

namespace flgrip::ident {

/// Savitzky-Golay filter settings: a window of 2*half_window+1 samples and a fitted polynomial of
/// degree `order`; polynomials of degree <= order pass exactly, wider windows average more noise
/// but bias faster signals more.
struct SavitzkyGolayOptions {
  int half_window = 12;  ///< m: the window holds 2m+1 samples
  int order = 4;         ///< degree of the fitted polynomial

  /// Throws InputError naming `where` and the field unless order >= 2 (so that ddq exists) and
  /// half_window >= order/2 + 1 (integer division), which makes the window 2m+1 > order.
  void validate(std::string_view where) const;
};

/// Smoothed angle q [rad] and its first two derivatives dq [rad/s], ddq [rad/s^2], one per input
/// sample. Samples first..last (first = m, last = n-1-m) are computed with the window centred on
/// them: zero-phase, with the bias and noise of savitzky_golay_bias and savitzky_golay_noise_gain.
/// The m samples at each end are the first/last window's polynomial evaluated off-centre: still
/// exact for polynomials of degree <= order, but not zero-phase, and noisier towards the ends (for
/// the default window the first and last sample have about 2x the centred noise gain on q and
/// 5-7x on dq, ddq; see savitzky_golay_weights); drop them when fitting.
struct DerivativeEstimate {
  std::vector<Vec2> q, dq, ddq;
  std::size_t first = 0, last = 0;  ///< inclusive range of centred (zero-phase) samples
};

/// Filters both joint angles q [rad] sampled at times t [s]. Throws InputError (after validating
/// options) unless there are at least 2*half_window+1 samples and the sampling is uniform,
/// |dt_k - dt_mean| <= 1e-6 dt_mean for every step k, naming the sample index and time that end
/// the most deviating step;
/// t and q must have equal lengths (a programming error otherwise).
DerivativeEstimate savitzky_golay(const std::vector<double>& t, const std::vector<Vec2>& q,
                                  const SavitzkyGolayOptions& options);

/// The filter's coefficients h (2m+1 of them) for derivative d = 0, 1, 2 evaluated at `offset`
/// samples from the window centre (-m..m; 0 = centred), in per-sample units: the estimate of the
/// d-th derivative [rad/s^d] at sample k = sum_j h[j] q[k - offset - m + j] / dt^d. Throws
/// InputError for invalid options, d or offset.
Eigen::VectorXd savitzky_golay_weights(const SavitzkyGolayOptions& options, int derivative,
                                       int offset = 0);

/// Standard deviation of the centred estimates of q, dq, ddq per unit standard deviation of white
/// noise on q, ||h_d||_2 / dt^d for d = 0, 1, 2 [rad, rad/s, rad/s^2 per rad]; dt [s] > 0.
Eigen::Vector3d savitzky_golay_noise_gain(const SavitzkyGolayOptions& options, double dt);

/// Relative bias of the centred d-th derivative estimate (d = 0, 1, 2) of a sinusoid of angular
/// frequency omega [rad/s] > 0 sampled every dt [s]: |H_d(omega) - (i omega)^d| / omega^d, with
/// H_d the filter's frequency response (d = 0: |H_0 - 1|); dimensionless.
double savitzky_golay_bias(const SavitzkyGolayOptions& options, double dt, int derivative,
                           double omega);

}  // namespace flgrip::ident
