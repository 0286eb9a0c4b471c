#pragma once
// Consistent ("parallel") filtering of torques and regressor for inverse-dynamics least squares
// (docs/identification.md, "Parallel filtering").
//
// One zero-phase low-pass L with a continuous kernel h(tau) acts on everything:
//   q_f = L q,  dq_f = L' q,  ddq_f = L'' q  with L', L'' the convolutions with h', h'',
// so that L'' q = L ddq (integration by parts; h and h' vanish at the ends of the support), and
//   tau_f = L a,  a(t) the torque acting on the plant.
// Under a digital controller a(t) is piecewise constant, a_j on [t_j, t_(j+1)), and
// L a (t_k) = sum_j a_j * integral over [t_j, t_(j+1)) of h(t_k - s) ds, computed exactly from the
// kernel's antiderivative: the hold's half-sample lag is in the weights. Continuous-time torques
// (chain.sample_period == 0) are sampled values of a smooth signal and are filtered like q.
//
// The kernel is the maximally flat Gaussian-Hermite low-pass of order n:
//   H(omega) = exp(-x) sum_{k=0..n} x^k / k!,  x = sigma^2 omega^2 / 2,
// (the probability that a Poisson(x) variable is <= n): 1 - H = O(omega^(2n+2)) at 0, so a
// signal well inside the pass band passes unchanged to many digits (polynomials of degree
// <= 2n+1 exactly), and the noise above the cut-off is removed. In time,
//   h(tau) = phi(u) sum_k (-1/2)^k / k! He_2k(u) / sigma,  u = tau / sigma,
// phi the standard normal density and He the probabilists' Hermite polynomials; h', h'' and the
// antiderivative are closed forms of the same kind. The support is truncated where |h''| falls
// below 1e-12 of its peak.
//
// The filtered samples within half a support of either end of the record are dropped (they would
// need data outside it), the rest is decimated by D (the residuals of a fit are then nearly white:
// the decimated rate is twice the frequency where |H|^2 = 1/2).
#include <cstddef>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "flgrip/ident/chain.hpp"
#include "flgrip/ident/dataset.hpp"
#include "flgrip/ident/linear_ls.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/model/dynamics.hpp"

namespace flgrip::ident {

/// Settings of the parallel filter.
struct ParallelFilterOptions {
  /// f_c [Hz]: |H| = 1/2 there. The default, 5 Hz, is 8 x the highest harmonic of the designed
  /// excitation (0.625 Hz), where 1 - H = 1.6e-8 (order 4); the rule: cutoff_hz >= 8 x the highest
  /// frequency of the excitation, and <= sample rate / 20 (checked by parallel_filter).
  double cutoff_hz = 5.0;
  int order = 4;        ///< n in 1..12: flatness of the pass band (1 - H = O(omega^(2n+2)))
  int decimation = 0;   ///< D >= 1 keeps every D-th filtered sample; 0 = automatic (see above)

  /// Throws InputError naming `where` and the field unless cutoff_hz is finite and > 0, order is
  /// in 1..12 and decimation >= 0.
  void validate(std::string_view where) const;
};

/// The kernel of order n and cut-off f_c, evaluated in closed form.
class ParallelKernel {
 public:
  /// Throws InputError as ParallelFilterOptions::validate.
  ParallelKernel(double cutoff_hz, int order);

  double sigma() const { return sigma_; }  ///< the Gaussian's width [s]
  /// Half-width of the support [s]: h, h', h'' are taken as 0 beyond it.
  double half_support() const { return half_support_; }
  /// h^(d)(tau) for d = 0, 1, 2 [1/s^(d+1)].
  double derivative(int d, double tau) const;
  /// integral of h from -inf to tau (0 .. 1) [-].
  double integral(double tau) const;
  /// |H(omega)| at frequency f [Hz] (real, between 0 and 1).
  double response(double f_hz) const;
  /// The frequency [Hz] where H = level (0 < level < 1).
  double frequency_at(double level) const;

 private:
  int order_;
  double sigma_ = 0.0, half_support_ = 0.0;
  Eigen::VectorXd a_;  // (-1/2)^k / k!
};

/// FIR weights of the filter on a uniform grid of step dt [s] (offsets m = -M..M, index m + M):
/// L^(d) x (t_k) = sum_m w[d][m + M] x_(k-m) for a sampled smooth x (d = 0, 1, 2), and
/// L a (t_k) = sum_m hold[m + M] a_(k-m) for a held a (a_j acting on [t_j, t_(j+1))).
struct ParallelWeights {
  int M = 0;                   ///< half length in samples
  Eigen::VectorXd w[3];        ///< dt h^(d)(m dt)
  Eigen::VectorXd hold;        ///< integral of h over ((m-1) dt, m dt]
};
ParallelWeights parallel_weights(const ParallelKernel& kernel, double dt);

/// What parallel_filter returns: the decimated, filtered samples for the fit.
struct ParallelFilterResult {
  std::vector<double> t;  ///< times of the fitted samples [s]
  FitData fit;            ///< q_f (+ the reading offset), dq_f, ddq_f, tau_f
  int decimation = 1;     ///< D used
  int half_length = 0;    ///< M: samples dropped at each end (plus the delay's at the start)
  double cutoff_hz = 0.0;
  /// Noise gains per unit std of white angle noise [rad, rad/s, rad/s^2 per rad].
  Eigen::Vector3d noise_gain = Eigen::Vector3d::Zero();
  // What propagated_covariance needs: the rows fitted, the weights, the torque rows' shift.
  std::vector<std::size_t> rows;  ///< row of the dataset of each fitted sample
  std::size_t raw_samples = 0;    ///< rows of the dataset
  ParallelWeights weights;
  bool held = false;              ///< the torque weights are weights.hold (else weights.w[0])
  int shift = 0;                  ///< a_j = tau[j - shift]
};

/// Filters a dataset (t uniform within 1e-6 of the mean step, q [rad], tau [N m]; dq, ddq are not
/// used) measured through `chain`: the reading offset r/2 of a floor encoder is added to q; a
/// digital chain's torque column is the applied torque held over [t_k, t_(k+1)) (torque =
/// applied) or the command u_k, applied over [t_(k+d), t_(k+d+1)) (torque = command: rows shift
/// by d controller periods); the controller's period must be a whole multiple of the sampling
/// step. Throws InputError (naming `where`) for invalid options, non-uniform sampling, a cut-off
/// above sample rate / 20, or a record shorter than the filter's support plus a few samples.
ParallelFilterResult parallel_filter(const Dataset& data, const MeasurementChain& chain,
                                     const ParallelFilterOptions& options,
                                     std::string_view where = "parallel_filter");

/// The covariance of the fitted parameters propagated from white noise on the dataset's rows
/// through the filter and the linearized fit at `estimate` (p x p, parameter_names order, SI):
/// angle noise of variance angle_variance [rad^2] per joint (an encoder's r^2 / 12), and torque
/// noise whose variance per joint is estimated from the fit's residuals: their mean square (times
/// n / (n - p/2)) less what the angle noise explains, floored at 0. `weights` are the fit's
/// residual weights. The filtered residuals of angle noise are blue (most of their power near the
/// cut-off, little in the excitation's band), which a white-residual scale would over-state.
struct PropagatedCovariance {
  Eigen::MatrixXd covariance;
  Vec2 torque_noise_std = Vec2::Zero();  ///< estimated std of white torque noise per row [N m]
};
/// With `instruments` (one Z_k per fitted sample, ident/instrumental.hpp) the fit is the IV one,
/// sum (Z_k G)^T W r_k = 0, and the covariance its sandwich.
PropagatedCovariance propagated_covariance(const ParallelFilterResult& filtered, const model::Parameters& estimate,
                                           const Unknowns& unknowns, const NoiseModel& weights,
                                           const Vec2& angle_variance,
                                           const std::vector<model::RegressorMatrix>* instruments = nullptr);

/// Replaces nls.covariance by `covariance` and updates the stds, 95 % intervals and correlation.
void replace_covariance(NlsResult& nls, const Eigen::MatrixXd& covariance);

}  // namespace flgrip::ident
