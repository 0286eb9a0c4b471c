#pragma once
// The smooth form of a nominal tuning problem on the continuous-time loop, with exact gradients
// from CVODES forward sensitivities (sim/sensitivity.hpp; docs/tuning.md, "Gradients"):
//   objective  ise:       sum_j int e_j^2 dt            rms_error: sum_j sqrt(int e_j^2 dt / t_end)
//              plus effort_weight * sum_j int tau_j^2 dt
//   constraints (tau_j(t_k) / tau_max_j)^2 - 1 <= 0 at the sample instants t_k (and the same for
//              dq_j against dq_max_j): smooth, exact at the samples; the independent re-check of
//              the returned point by the simulator reports the refined peak between them.
#include <vector>

#include "flgrip/sim/sensitivity.hpp"
#include "flgrip/tune/tuning.hpp"

namespace flgrip::tune {

class SmoothTuning {
 public:
  /// options must be valid with options.uses_smooth_evaluator() (validate() checks the study).
  SmoothTuning(const sim::Scenario& base, const sim::SimOptions& sim_options, const TuningOptions& options);

  struct Value {
    sim::Status status = sim::Status::success;
    double objective = 0.0;
    std::vector<double> gradient;     ///< d objective / d x, n entries
    std::vector<double> constraints;  ///< constraint_count() entries
    std::vector<double> jacobian;     ///< constraint_count() x n, row-major
    Vec2 peak_torque = Vec2::Zero();  ///< max over the samples of |tau_j|
    Vec2 peak_velocity = Vec2::Zero(); ///< max over the samples of |dq_j|
    Vec2 effort = Vec2::Zero();       ///< int tau_j^2 dt
  };

  std::size_t constraint_count() const { return limits_.size() * samples_; }
  /// Evaluates at x (TuningOptions::variables order, unscaled); gradients when `gradient`.
  const Value& evaluate(const std::vector<double>& x, bool gradient);

  /// The whole state of the last value as numbers, and the value restored from them (a replayed
  /// evaluation: counted as a run, as the live one was).
  std::vector<double> pack() const;
  const Value& restore(const std::vector<double>& packed, bool gradient);

  int runs() const { return runs_; }
  int gradient_runs() const { return gradient_runs_; }

 private:
  struct Limit {
    bool torque;  // else velocity
    int joint;
    double bound;
  };
  const sim::Scenario& base_;
  const TuningOptions& options_;
  double t_end_;
  sim::SmoothEvaluator evaluator_;
  std::vector<Limit> limits_;
  std::size_t samples_;
  Value value_;
  int runs_ = 0, gradient_runs_ = 0;
};

/// The smooth objective of a smooth evaluation (see above); failed runs are not passed here.
double smooth_objective(const sim::SmoothResult& r, Objective objective, double effort_weight, double t_end);

}  // namespace flgrip::tune
