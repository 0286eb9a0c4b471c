#pragma once
// The identification pipeline on one measured dataset: joint velocities and accelerations from
// the dataset when it has them, else from a zero-phase Savitzky-Golay filter of the angles; then
// weighted linear least squares on the lumped parameters (a start that needs no guess), then
// Ceres nonlinear least squares on the physical parameters started from it, with covariance.
// Bad input throws InputError; numerical outcomes are in the result (error tiers 2 and 3).
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "flgrip/core/enum_names.hpp"
#include "flgrip/core/types.hpp"
#include "flgrip/ident/chain.hpp"
#include "flgrip/ident/dataset.hpp"
#include "flgrip/ident/differentiate.hpp"
#include "flgrip/ident/linear_ls.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/ident/parallel_filter.hpp"
#include "flgrip/model/parameters.hpp"

namespace flgrip::ident {

/// How identify() turns the samples into FitData: a Savitzky-Golay filter of q (torques raw), or
/// the parallel filter of q and the applied torque (parallel_filter.hpp) with the noise model
/// estimated from the residuals.
enum class DerivativeFilter { savitzky_golay, parallel };
inline constexpr EnumNames<DerivativeFilter, 2> kDerivativeFilterNames{
    {{DerivativeFilter::savitzky_golay, "savitzky-golay"}, {DerivativeFilter::parallel, "parallel"}}};

/// Settings of identify(), with working defaults.
struct IdentificationOptions {
  Unknowns unknowns;             ///< m1, l1, m2, l2 always; payload, friction on request
  NoiseModel noise;              ///< torque noise std [N m] per joint, used as residual weights
  SavitzkyGolayOptions filter;   ///< differentiates q when the dataset lacks dq or ddq
  /// savitzky_golay: `filter` (above); parallel: `parallel` (below), always from q and tau, the
  /// dataset's dq and ddq unused, `noise` only the first pass's weights.
  DerivativeFilter derivative_filter = DerivativeFilter::savitzky_golay;
  ParallelFilterOptions parallel;  ///< cut-off, order, decimation of the parallel filter
  NlsOptions nls;                ///< Ceres settings (the solver always runs single-threaded)
  /// Start Ceres from the linear estimate; when that is unusable (rank deficient or
  /// non-physical), or when false, start from `known`.
  bool start_from_linear = true;
  /// g [m/s^2] and coulomb_velocity [rad/s] (always known), the values of the parameters not
  /// estimated, and the Ceres start when the linear estimate is not used.
  model::Parameters known;
  /// How the dataset was logged (ident/chain.hpp): the controller's period and delay, the encoder,
  /// what the torque column is.
  MeasurementChain chain;

  /// Throws InputError "<where>: <field> = <value>: <rule>" (fields noise.tau_std[i],
  /// "filter: order", "filter: half_window", "parallel: <option>", "nls: <option>", "known: <parameter>") unless every
  /// part is valid.
  void validate(std::string_view where) const;
};

/// How identify() ended; `ok` is the only success.
enum class IdentificationStatus {
  ok,                 ///< Ceres converged and the covariance was computed
  no_convergence,     ///< Ceres stopped without convergence (iteration limit, numerical failure)
  covariance_failed,  ///< Ceres converged but the covariance could not be computed
};
inline constexpr EnumNames<IdentificationStatus, 3> kIdentificationStatusNames{{{IdentificationStatus::ok, "ok"}, {IdentificationStatus::no_convergence, "no_convergence"}, {IdentificationStatus::covariance_failed, "covariance_failed"}}};
std::string_view to_string(IdentificationStatus status);

/// What identify() returns. Sizes: p = options.unknowns.count() estimates; t, fit and
/// tau_predicted have one entry per sample used.
struct IdentificationResult {
  bool ok = false;  ///< status == ok: the NLS estimate and its covariance are usable
  IdentificationStatus status = IdentificationStatus::no_convergence;
  std::string message;   ///< empty when ok, else the reason (Ceres termination, covariance)
  std::string start_note;  ///< why Ceres did not start from the linear estimate; empty if it did
  bool started_from_linear = false;  ///< Ceres started from linear.parameters
  LinearLsResult linear;  ///< the linear fit (its status is informative, not a failure)
  NlsResult nls;          ///< the nonlinear fit: estimates, stds, 95 % intervals, covariance
  /// Sample times [s] of the samples used: all of them when the dataset has dq and ddq, else the
  /// filter's centred (zero-phase) interior, dropping half_window samples at each end.
  std::vector<double> t;
  /// The samples fitted: q [rad], dq [rad/s], ddq [rad/s^2], tau [N m]. When derivatives were
  /// estimated, q is the filter's smoothed angle (consistent with its dq, ddq).
  FitData fit;
  /// Y(q, dq, ddq) pi(theta_hat) at those samples [N m]: the torques the estimate explains.
  std::vector<Vec2> tau_predicted;
  bool derivatives_estimated = false;  ///< dq and/or ddq came from the filter
  /// The share of nls.covariance from the encoder's unknown grid offset (options.chain's
  /// resolution r > 0): S diag(r^2 / 12) S^T, S the estimate's sensitivity to a constant angle
  /// error per joint [SI units squared]; empty without an encoder or a usable fit.
  Eigen::MatrixXd encoder_offset_covariance;
  /// Standard deviations of the filtered q, dq, ddq per unit std of white angle noise
  /// [rad, rad/s, rad/s^2 per rad] (savitzky_golay_noise_gain); zero when nothing was filtered.
  Eigen::Vector3d filter_noise_gain = Eigen::Vector3d::Zero();
  /// Parallel filter only: the decimation D used (1 otherwise), and the per-joint residual std of
  /// the first linear fit [N m, filtered], the weights of the second linear fit and of Ceres.
  int decimation = 1;
  NoiseModel estimated_noise;
  /// Parallel filter only: the std of white torque noise on the rows [N m] that the residuals
  /// imply beside the encoder's quantization (propagated_covariance); the covariance is propagated
  /// from both.
  Vec2 torque_noise_std = Vec2::Zero();
};

/// Identifies the plant from measured data `data` (t [s], q [rad], tau [N m], optional dq, ddq):
/// measured dq and ddq are used where present, missing ones are estimated with options.filter
/// (needs uniform sampling and at least 2 half_window + 1 samples); then linear least squares,
/// then Ceres from the linear estimate. Throws InputError for invalid options or data (lengths,
/// non-finite values, non-uniform sampling when filtering); every numerical outcome is returned
/// in the result. Thread-safe (no shared state); prints nothing.
IdentificationResult identify(const Dataset& data, const IdentificationOptions& options);

}  // namespace flgrip::ident
