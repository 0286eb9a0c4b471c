#pragma once
// Instrumental-variable inverse dynamics (IDIM-IV) with instruments from the simulated model
// (Janot, Vandanjon, Gautier, IEEE TCST 22(1), 2014), the second estimator of the rig's chain
// beside the parallel filter (docs/identification.md, "Instrumental variables").
//
// Phi: the parallel-filtered regressor of the measured data, Y(q_f, dq_f, ddq_f) per fitted
// sample; tau_f the filtered applied torque (parallel_filter.hpp). Instruments: the same filtered
// regressor Z built from a noise-free closed-loop simulation of the experiment with the current
// estimate as the plant (the study's controller with its own model, period, delay and reference;
// exact angles, exact actuator), so Z is uncorrelated with the measurement noise. On the physical
// parameters theta, with G = d pi / d theta and W the residual weights, the IV equations
//   sum_k (Z_k G)^T W (tau_k - Phi_k pi(theta)) = 0
// are solved by Newton steps (the instruments fixed), then the simulation is repeated at the new
// estimate, until the estimate moves less than `tolerance` of its std. The covariance is the IV
// sandwich H^-1 (sum A_k^T Cov(r) A_k) H^-T propagated from white angle noise (r^2 / 12) and the
// torque noise the residuals imply, as propagated_covariance does for the parallel filter, plus the
// encoder grid offset's share S diag(r^2 / 12) S^T with the IV's sensitivity S.
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "flgrip/ident/dataset.hpp"
#include "flgrip/ident/identify.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/sim/result.hpp"
#include "flgrip/sim/scenario.hpp"

namespace flgrip::ident {

/// Settings of identify_iv().
struct InstrumentalOptions {
  int max_iterations = 5;   ///< simulations of the instruments, 1..20
  double tolerance = 0.01;  ///< stop when every parameter moved less than this share of its std (> 0)

  /// Throws InputError naming `where` and the field unless the values above are in range.
  void validate(std::string_view where) const;
};

/// What identify_iv() returns.
struct InstrumentalResult {
  bool ok = false;          ///< converged, full rank, covariance computed
  std::string message;      ///< empty when ok, else the reason
  /// Estimates, stds, 95 % intervals, covariance and correlation (parameter_names order, SI), and
  /// parameters (the known values with the estimated fields replaced). Only these fields of the
  /// NlsResult are set, plus rank (of H) and num_residuals.
  NlsResult iv;
  int iterations = 0;             ///< simulations of the instruments done
  bool converged = false;         ///< the last step moved every parameter < tolerance x its std
  std::vector<double> steps;      ///< per iteration: the largest |step| / std over the parameters
  Eigen::MatrixXd encoder_offset_covariance;  ///< S diag(r^2 / 12) S^T (empty without an encoder)
  Vec2 torque_noise_std = Vec2::Zero();  ///< as IdentificationResult::torque_noise_std, at the IV estimate
  sim::SimSummary simulation;     ///< the last simulation of the instruments
};

/// IDIM-IV on `data` (t, q, tau as identify() takes them, logged through options.chain), started
/// from `first`, the parallel filter's identify() on the same data and options (its estimate and
/// its residual weights estimated_noise). `scenario` is the experiment: its controller, reference
/// and initial offset are simulated with the estimate as the plant, exact angles and actuator
/// (encoder, noise_std and actuator noise are ignored), over the data's time span at its sampling
/// step from t = 0 at the data's first row. Throws InputError as identify() and parallel_filter()
/// do, and when `first` is not from the parallel filter; numerical outcomes (a failed simulation,
/// a singular H, no convergence) are in the result. Thread-safe; prints nothing.
InstrumentalResult identify_iv(const Dataset& data, const IdentificationOptions& options, const sim::Scenario& scenario,
                               const sim::SimOptions& sim_options, const IdentificationResult& first,
                               const InstrumentalOptions& iv_options = {});

/// The two estimators side by side (the cross-check of docs/identification.md): per parameter
/// the difference b - a and z = (b - a) / sqrt(var_a + var_b). The two estimates come from the
/// same data and are positively correlated, so the std of b - a is below sqrt(var_a + var_b) and
/// the rule |z| > kEstimatorDisagreement on any parameter is conservative.
inline constexpr double kEstimatorDisagreement = 3.0;
struct EstimatorComparison {
  std::vector<std::string> names;
  Eigen::VectorXd a, b, std_a, std_b, difference, z;
  double max_abs_z = 0.0;
  std::string worst;        ///< the parameter of max_abs_z
  bool disagree = false;    ///< max_abs_z > kEstimatorDisagreement (or not finite)
};
/// Compares two fits of the same parameters (same parameter order).
EstimatorComparison compare_estimators(const NlsResult& a, const NlsResult& b);

/// The cross-check of a run: the IV estimator and, when it succeeded, its comparison with the
/// parallel filter's estimate (a = parallel filter, b = IV).
struct CrossCheck {
  InstrumentalResult iv;
  EstimatorComparison comparison;  ///< empty unless iv.ok
};

}  // namespace flgrip::ident
