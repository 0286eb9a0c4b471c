#pragma once
// Nominal tuning of the FL-PD gains and the acceleration time with NLopt: decision variables
// among omega0_1, omega0_2, zeta1, zeta2 (paper eq. 29, Kp = omega0^2, Kd = 2 zeta omega0) and Ta
// (Tf fixed, Ta <= Tf / 2), each within bounds; the objective is a tracking metric of one
// simulation; the constraints keep the peak torques within their limits. Every evaluation is a
// simulation, recorded in the history; the returned point is re-checked by an independent run.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "flgrip/robust/campaign.hpp"
#include "flgrip/tune/algorithms.hpp"
#include "flgrip/robust/statistics.hpp"
#include "flgrip/sim/result.hpp"
#include "flgrip/sim/scenario.hpp"

namespace flgrip::tune {

/// One decision variable: "omega0_1", "omega0_2", "zeta1", "zeta2" or "ta", with bounds and start.
struct Variable {
  std::string name;
  double lower, upper, start;
};

/// x sits on v's lower (upper) bound: within 1e-6 times the bounds' span of it. The one rule for
/// TuningResult::active and the finding gains_at_bounds (tune/findings.hpp).
inline bool at_lower_bound(const Variable& v, double x) { return x <= v.lower + 1e-6 * (v.upper - v.lower); }
inline bool at_upper_bound(const Variable& v, double x) { return x >= v.upper - 1e-6 * (v.upper - v.lower); }

/// rms_error, max_error, final_error: sums over the joints [rad]; ise: the sum of the integrals of
/// e_j^2 over [0, t_end] [rad^2 s]. Smooth (usable with gradients): rms_error and ise.
enum class Objective { rms_error, max_error, final_error, ise };
inline constexpr EnumNames<Objective, 4> kObjectiveNames{{{Objective::rms_error, "rms_error"}, {Objective::max_error, "max_error"}, {Objective::final_error, "final_error"}, {Objective::ise, "ise"}}};
std::string_view to_string(Objective objective);
Objective parse_objective(std::string_view text, std::string_view where);
/// The objective's value for one simulation's metrics: what tuning minimizes (and reports).
double objective_value(Objective objective, const sim::Metrics& m);

/// The evaluations of a tuning run in the order the optimizer asked for them, so that a restarted
/// run replays them without simulating (report/tuning_checkpoint.hpp keeps one on disk). The
/// optimizer is re-run from the start; NLopt is deterministic, so it asks for the same points again.
class EvaluationJournal {
 public:
  /// What was evaluated: a simulation, an ensemble, a smooth evaluation without or with gradients.
  enum Kind : std::uint32_t { simulation = 1, ensemble = 2, smooth = 3, smooth_gradient = 4 };
  virtual ~EvaluationJournal() = default;
  /// The values of the next recorded evaluation when it is of `kind` at x (bit for bit), else
  /// nullptr; from the first mismatch on nothing more is replayed (the rest of the record goes).
  virtual const std::vector<double>* replay(Kind kind, const std::vector<double>& x) = 0;
  /// Appends a live evaluation.
  virtual void record(Kind kind, const std::vector<double>& x, const std::vector<double>& values) = 0;
};

struct TuningOptions {
  std::vector<Variable> variables;
  Objective objective = Objective::rms_error;       ///< the sum over the two joints [rad]
  Vec2 tau_max = Vec2::Constant(kInf);             ///< peak |tau_i| <= tau_max_i [N m]; inf = none
  Vec2 dq_max = Vec2::Constant(kInf);              ///< peak |dq_i| <= dq_max_i [rad/s]; inf = none
  /// max |e_i| after Tf (the overshoot past the goal) <= overshoot_max_i [rad]; derivative-free only
  Vec2 overshoot_max = Vec2::Constant(kInf);
  int max_evaluations = 300;
  double xtol_rel = 1e-8;
  /// NLopt algorithm (tune/algorithms.hpp); `local` refines a global one's result; "auto" picks
  /// slsqp where gradients are available, else cobyla (and bobyqa never with constraints).
  Algorithm algorithm = Algorithm::cobyla;
  std::optional<Algorithm> local;       ///< empty = auto
  int global_evaluations = 1000;        ///< evaluations of the global search
  std::uint64_t seed = 1;               ///< nlopt::srand before each optimization
  double effort_weight = 0.0;           ///< adds effort_weight * sum_j integral tau_j^2 dt to the objective
  int constraint_samples = 200;         ///< smooth constraints: tau_j and dq_j at samples + 1 instants
  /// Called after every simulated evaluation with the evaluations so far (of this optimization);
  /// may be null. For progress on a terminal: no result depends on it.
  void (*progress)(std::size_t evaluations, int max_evaluations) = nullptr;
  /// Where evaluations are recorded and replayed from (a checkpoint); null = none, and no I/O.
  EvaluationJournal* journal = nullptr;
  /// Throws InputError naming `where` and the field: known names, finite bounds with lower < upper,
  /// start inside them, ta <= Tf / 2 of `base`, positive limits; bobyqa only without limits;
  /// gradient-based algorithms (and effort_weight > 0) only on a smooth objective and a smooth
  /// (continuous-time, unsaturated) study.
  void validate(std::string_view where, const sim::Scenario& base) const;
  /// True when the evaluation needs the smooth CVODES evaluator (gradients or effort).
  bool uses_smooth_evaluator(const sim::Scenario& base) const;
  /// The refinement algorithm of a global search (or the algorithm itself for a local one).
  Algorithm local_algorithm(const sim::Scenario& base) const;
};

struct Evaluation {
  std::vector<double> x;
  double objective = 0.0;
  Vec2 peak_torque = Vec2::Zero();
  Vec2 peak_velocity = Vec2::Zero();
  Vec2 overshoot = Vec2::Zero();  ///< max |e_j| after Tf
  sim::Status status = sim::Status::success;
};


/// Robust tuning over a mismatch ensemble: every candidate is simulated on the same `samples` draws
/// of `uncertain` (common random numbers: design seed `seed`), the objective is the `quantile` of the
/// per-sample objective (P95 by default), and the chance constraint P(peak |tau_j| > tau_max_j) <=
/// alpha is imposed in its quantile form, the (1 - alpha) quantile of peak |tau_j| <= tau_max_j.
struct RobustTuning {
  std::vector<robust::UncertainParameter> uncertain;
  std::size_t samples = 64;
  std::uint64_t seed = 1;
  double quantile = 0.95;
  double alpha = 0.05;
  int threads = 0;
  std::size_t verification_samples = 1000;  ///< the fresh ensemble (another seed) of the check
  /// Parameters that vary jointly normal (e.g. an identification's covariance), besides `uncertain`.
  std::optional<robust::CorrelatedParameters> correlated;
  /// Back-off rounds: after tuning, a calibration ensemble (seed + 2, verification_samples draws)
  /// checks the chance constraint with its Wilson interval; where the upper end exceeds 0.8 alpha
  /// (a margin for the scatter of the fresh verification ensemble), the
  /// design limit of that joint is scaled by tau_max / (its (1 - alpha/2) quantile of peak |tau|),
  /// the exceedance allowed on the tuning ensemble is halved, and the tuning restarts from the last
  /// optimum. 0 = no back-off.
  int backoff_rounds = 3;
};

/// The check of robustly tuned gains on a fresh, independent ensemble.
struct RobustVerification {
  std::size_t samples = 0, failures = 0;
  double objective_quantile = kInf;          ///< the same quantile, on the fresh ensemble
  robust::Interval objective_quantile_ci95;  ///< its distribution-free interval
  std::array<robust::Exceedance, 2> torque_exceedance;  ///< P(peak |tau_j| > tau_max_j), Wilson
};

/// The torque chance constraint's one rule, for every check of it (tune's back-off, tune's flag,
/// the choice of `flgrip study`): on an ensemble `v`, joint j holds when tau_max_j is infinite or
/// its exceedance P(peak |tau_j| > tau_max_j) has its Wilson 95 % upper end <= `limit`.
bool chance_constraint_holds(const RobustVerification& v, const Vec2& tau_max, int j, double limit);
/// Demonstrated on a fresh ensemble: both joints hold at `alpha` (tune's flag
/// chance_constraint_not_demonstrated is its negation; `flgrip study` chooses by it).
bool chance_constraint_demonstrated(const RobustVerification& v, const Vec2& tau_max, double alpha);
/// A back-off round is accepted when both joints hold at kCalibrationMargin * alpha on the
/// calibration ensemble: the margin leaves room for the scatter of the fresh ensemble, on which
/// chance_constraint_demonstrated must then hold at alpha.
inline constexpr double kCalibrationMargin = 0.8;

/// One back-off round of robust tuning: the design limits tuned against and what the calibration
/// ensemble showed at that optimum.
struct BackoffRound {
  Vec2 design_limit = Vec2::Constant(kInf);  ///< [N m]
  double design_alpha = 0.0;                 ///< the exceedance allowed on the tuning ensemble
  std::vector<double> x;                     ///< the optimum of the round
  RobustVerification calibration;
  bool met = false;                          ///< accepted: every Wilson upper end <= 0.8 alpha
};

struct TuningResult {
  std::vector<double> x;                 ///< the optimum, in TuningOptions::variables order
  double objective = kInf;
  bool feasible = false;                 ///< the re-check meets the torque limits
  double max_violation = 0.0;            ///< max over the limits of (peak / limit - 1), clipped at 0
  std::vector<std::string> active;       ///< torque limits within 1 % of being reached, bounds hit
  std::string algorithm, stopping_reason;
  std::string global_stopping_reason;    ///< of the global search (mlsl, isres, direct)
  int evaluations = 0;                   ///< objective evaluations requested by NLopt
  int simulations = 0;                   ///< closed-loop integrations, the re-check included
  int gradient_evaluations = 0;          ///< of them, integrations with forward sensitivities
  int restorations = 0;                  ///< rounds with backed-off sampled limits (gradient path)
  double time_s = 0.0;
  std::vector<Evaluation> history;       ///< every evaluation, in order
  sim::SimSummary recheck;               ///< the independent simulation at the optimum
  std::vector<BackoffRound> backoff;     ///< robust tuning: the back-off rounds, in order
};

/// The scenario with the variables set to x (gains from omega0/zeta; the trapezoid rebuilt for Ta).
sim::Scenario apply(const sim::Scenario& base, const std::vector<Variable>& variables, const std::vector<double>& x);

/// Robust tuning (see RobustTuning); result.objective is the ensemble quantile at the optimum.
TuningResult tune_robust(const sim::Scenario& base, const sim::SimOptions& sim_options, const TuningOptions& options,
                         const RobustTuning& robust);
/// Evaluates gains x on a fresh ensemble of robust.verification_samples (seed robust.seed + 1).
RobustVerification verify_robust(const sim::Scenario& base, const sim::SimOptions& sim_options,
                                 const TuningOptions& options, const RobustTuning& robust, const std::vector<double>& x);

/// The nominal objective over a grid of the two decision variables of a two-variable problem.
struct Landscape {
  std::vector<double> x, y;         ///< grid values of variables[0] and variables[1]
  std::vector<double> objective;    ///< [i * y.size() + k] at (x[i], y[k]); failed runs: inf
  std::vector<char> feasible;       ///< the torque limits hold there
};
/// Simulates the `points` x `points` grid spanning the bounds (threads: 0 = all cores). Throws
/// InputError unless there are exactly two variables and points >= 2.
Landscape objective_landscape(const sim::Scenario& base, const sim::SimOptions& sim_options,
                              const TuningOptions& options, int points, int threads = 0);

/// Minimizes options.objective with NLopt's COBYLA (derivative-free, inequality constraints) on
/// variables scaled to [0, 1]. Numerical outcomes (failed simulations, NLopt's roundoff-limited
/// stop) are recorded, never thrown.
TuningResult tune(const sim::Scenario& base, const sim::SimOptions& sim_options, const TuningOptions& options);

}  // namespace flgrip::tune
