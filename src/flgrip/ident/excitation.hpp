#pragma once
// Optimal excitation for identification: the predicted accuracy (Cramer-Rao bound) of any
// reference, and an NLopt design of the Fourier coefficients of trajectory::FourierTrajectory
// (Swevers et al., 1997) that minimizes it under joint position, velocity and torque limits.
// NLopt stays inside excitation.cpp.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "flgrip/core/enum_names.hpp"
#include "flgrip/core/types.hpp"
#include "flgrip/ident/linear_ls.hpp"
#include "flgrip/model/parameters.hpp"
#include "flgrip/trajectory/fourier.hpp"
#include "flgrip/trajectory/trajectory.hpp"

namespace flgrip::ident {

/// Limits an excitation must respect over its whole period, checked on a time grid:
/// q_min <= q(t) <= q_max [rad], |dq(t)| <= dq_max [rad/s] and |tau(t)| <= tau_max [N m], with
/// tau the nominal model's inverse dynamics along the reference (tracked exactly). tau_max may be
/// +inf (no torque limit).
struct ExcitationLimits {
  Vec2 q_min = Vec2(deg_to_rad(20.0), deg_to_rad(-90.0));   ///< [rad]
  Vec2 q_max = Vec2(deg_to_rad(100.0), deg_to_rad(0.0));    ///< [rad]
  Vec2 dq_max = Vec2::Constant(2.0);                         ///< [rad/s]
  Vec2 tau_max = Vec2(8e-3, 2e-3);                           ///< [N m]

  /// Throws InputError "<where>: <field> = <value>: <rule>" (fields q_min[i], q_max[i],
  /// dq_max[i], tau_max[i]) unless q_min, q_max are finite with q_min < q_max, dq_max is finite
  /// and > 0, and tau_max is > 0 (+inf allowed).
  void validate(std::string_view where) const;
};

/// What the design minimizes: the largest relative standard deviation of the estimated
/// parameters (the Cramer-Rao bound), or -log det of the Fisher information in relative
/// coordinates (D-optimal).
enum class DesignCriterion { max_relative_std, d_optimal };
inline constexpr EnumNames<DesignCriterion, 2> kDesignCriterionNames{{{DesignCriterion::max_relative_std, "max_relative_std"}, {DesignCriterion::d_optimal, "d_optimal"}}};
std::string_view to_string(DesignCriterion criterion);
/// Parses "max_relative_std" or "d_optimal"; throws InputError naming `where` and `criterion`.
DesignCriterion parse_design_criterion(std::string_view text, std::string_view where);

/// Predicted (Cramer-Rao) accuracy of the estimated parameters, in parameter_names order.
/// Relative coordinates: theta_i / s_i with s_i = |theta_i| of the nominal parameters, or 1e-6
/// (SI units) for a parameter whose nominal value is zero (the convention of nonlinear_ls).
struct PredictedAccuracy {
  std::vector<std::string> names;  ///< parameter_names(unknowns)
  Eigen::VectorXd std;             ///< sqrt(diag CRB) [SI units]
  Eigen::VectorXd relative_std;    ///< std_i / s_i [-]; inf when the information is singular
  double max_relative_std = kInf;  ///< max_i relative_std_i [-]
  /// log det of the Fisher information in relative coordinates, S F S with S = diag(s);
  /// -inf when singular.
  double log_det_information = -kInf;
  double condition_number = kInf;  ///< lambda_max / lambda_min of S F S (inf when singular)
  int num_samples = 0;             ///< samples the information sums over
};

/// Predicted accuracy of identifying `unknowns` of `nominal` from `reference` tracked exactly
/// (q, dq, ddq known), sampled at t_k = k / sample_rate for k = 0 .. round(duration *
/// sample_rate) - 1 (the half-open [0, duration) so that whole periods of a periodic reference
/// are not double-counted), with independent Gaussian torque noise of std noise.tau_std: the
/// Cramer-Rao bound F^-1 of F = sum_k J_k^T Sigma^-1 J_k, J_k = Y(q_d, dq_d, ddq_d)(t_k)
/// d pi / d theta (the formula of cramer_rao_bound; pseudo-inverse when singular). Works for any
/// reference kind. Throws InputError for invalid nominal, noise, sample_rate [Hz] (finite > 0),
/// duration [s] (finite > 0) or too few samples (2 N must exceed unknowns.count()).
PredictedAccuracy predict_accuracy(const trajectory::Trajectory& reference,
                                   const model::Parameters& nominal, const Unknowns& unknowns,
                                   const NoiseModel& noise, double sample_rate, double duration);

/// Settings of design_excitation, with working defaults.
struct ExcitationDesignOptions {
  int harmonics = 5;             ///< L, number of harmonics per joint, 1..kMaxHarmonics
  double base_frequency = 0.1;   ///< f [Hz]; the excitation's period is 1 / f
  DesignCriterion criterion = DesignCriterion::max_relative_std;
  int max_evaluations = 3000;    ///< criterion evaluations, both phases together (>= 10)
  /// Share of max_evaluations spent in the seeded global phase (GN_ISRES) before the local
  /// COBYLA phase; 0 = COBYLA only. In [0, 0.9].
  double global_fraction = 0.0;
  std::uint64_t seed = 1;        ///< seeds the global phase (nlopt::srand)
  double grid_dt = 0.01;         ///< the optimizer's constraint grid [s], <= 1 / (8 f L)
  double sample_rate = 200.0;    ///< [Hz] of the information sum, >= 4 f L
  double recheck_dt = 1e-3;      ///< the independent fine grid of the final check [s], > 0

  /// Throws InputError "<where>: <field> = <value>: <rule>" for values outside the ranges above.
  void validate(std::string_view where) const;
};

/// Result of design_excitation. Numerical outcomes (limits not met, optimizer stopped early)
/// are recorded here, never thrown.
struct ExcitationDesign {
  trajectory::FourierTrajectory excitation;  ///< the design (the start if nothing better)
  PredictedAccuracy predicted;               ///< over one period at options.sample_rate
  PredictedAccuracy start_predicted;         ///< of the (scaled) hand-picked start
  double criterion_value = kInf;             ///< the criterion at the design
  double start_criterion_value = kInf;       ///< the criterion at the start
  /// max over the fine grid (options.recheck_dt; each local peak refined by parabolic
  /// interpolation) of the relative violation: (q - q_max) / range, (q_min - q) / range,
  /// |dq| / dq_max - 1, |tau| / tau_max - 1, clipped at 0; computed by FourierTrajectory::at and
  /// the nominal inverse dynamics, independently of the optimizer's tables.
  double max_violation = 0.0;
  bool feasible = false;                     ///< max_violation <= 1e-9
  double start_scale = 1.0;                  ///< factor applied to the hand-picked coefficients
  std::string algorithm;                     ///< e.g. "LN_COBYLA" or "GN_ISRES+LN_COBYLA"
  std::string stopping_reason;               ///< NLopt's result per phase, plus any repair
  int evaluations = 0;                       ///< criterion evaluations
  double time_s = 0.0;                       ///< wall time of the call [s]
};

/// Chooses the Fourier coefficients a_il, b_il (q0 = the midpoint of [q_min, q_max]; search box
/// |a_il|, |b_il| <= min(dq_max_i, r_i w l), r_i the half range, w = 2 pi base_frequency: the
/// amplitude at which one harmonic alone reaches a limit) that minimize options.criterion of the
/// predicted accuracy over one period 1 / base_frequency under `limits` (checked on the
/// options.grid_dt grid as eight max-over-grid constraints). NLopt: an optional seeded GN_ISRES
/// phase, then LN_COBYLA, restarted from its best point while it improves. Starts from
/// hand_picked_excitation, scaled down until feasible; the returned point is the best feasible
/// one the optimizer evaluated (COBYLA may end at an infeasible one), re-checked on the fine grid
/// (and scaled down, with a note in stopping_reason, should a peak between grid points violate a
/// limit; the start is returned if that made it worse than the start). When even resting at q0
/// violates the limits, the result says so (feasible = false) without optimizing. Repeatable: the same inputs and seed give the same coefficients (the global
/// phase uses NLopt's process-wide generator: do not run concurrently with other seeded NLopt
/// uses). Throws InputError for invalid inputs.
ExcitationDesign design_excitation(const model::Parameters& nominal, const Unknowns& unknowns,
                                   const NoiseModel& noise, const ExcitationLimits& limits,
                                   const ExcitationDesignOptions& options);

/// A simple hand-picked excitation about the midpoint q0 of the position limits, with r_i the
/// half range and w = 2 pi base_frequency:
///   q_1(t) = q0_1 + 0.4 r_1 sin(w t) + 0.2 r_1 sin(min(3, L) w t),
///   q_2(t) = q0_2 + 0.4 r_2 sin(min(2, L) w t) - 0.2 r_2 sin(w t),
/// (sines only: a_il = amplitude w l, b_il = 0), each joint scaled down if needed so that
/// sum_l |a_il| <= 0.5 dq_max_i. It respects the position and velocity limits; the torque limit
/// needs a model and is left to the caller (design_excitation scales it). Throws InputError for
/// invalid limits, base_frequency [Hz] or harmonics (1..kMaxHarmonics).
trajectory::FourierTrajectory hand_picked_excitation(const ExcitationLimits& limits,
                                                     double base_frequency, int harmonics);

}  // namespace flgrip::ident
