#pragma once
// The one NLopt driver of flgrip (target flgrip_optimize, the only one besides its users that
// links NLopt; flgrip_core does not). tune and ident configure their nlopt::opt objects
// (algorithm, bounds, tolerances, budgets) and run them through it, so that both share one policy
// for what goes wrong inside a callback and one classification of how a run ended.
//
// Callback error policy (STYLE tier 4): an exception thrown by the objective or the constraints
// is caught before it reaches NLopt; the first one's message of the run is recorded, the run is
// stopped (nlopt::opt::force_stop, NLopt's forced stop), the callback returns HUGE_VAL (for the
// constraints: every value HUGE_VAL), and run() reports Stop::callback_failed with that message.
// Numerical outcomes, NLopt's own exceptions included (roundoff_limited, failures), are results:
// run() never throws them.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlopt.hpp>

namespace flgrip {

/// How one NLopt run ended.
struct NloptOutcome {
  enum class Stop {
    result,            ///< optimize() returned `result` (a success code)
    roundoff_limited,  ///< NLopt threw roundoff_limited (usually a normal stop: the point is fine)
    callback_failed,   ///< a callback threw: `message` is its what() (the policy above)
    forced_stop,       ///< forced stop with no callback error (force_stop from elsewhere)
    error,             ///< NLopt threw another exception (invalid arguments, failure): `message`
  };
  Stop stop = Stop::error;
  nlopt::result result = nlopt::FAILURE;  ///< NLopt's return code when stop == Stop::result
  std::string message;                    ///< for callback_failed and error, else empty
};

/// NLopt's result code as a name: "success", "stopval_reached", "ftol_reached", "xtol_reached",
/// "maxeval_reached", "maxtime_reached", "failure", "invalid_args", "out_of_memory",
/// "roundoff_limited", "forced_stop", otherwise "nlopt result <code>".
std::string nlopt_result_name(nlopt::result result);

/// An objective and constraints bound to nlopt::opt objects behind the callback error policy.
/// The driver must outlive every nlopt::opt it is bound to while that one runs.
class NloptDriver {
 public:
  /// f(x, grad): grad is nullptr or has n entries to fill.
  using Objective = std::function<double(const double* x, double* grad)>;
  /// constraints(x, c, jac): c has m entries (c_i <= 0 is feasible); jac is nullptr or an
  /// m x n row-major array to fill.
  using Constraints = std::function<void(const double* x, double* c, double* jac)>;

  explicit NloptDriver(Objective objective, Constraints constraints = {});
  NloptDriver(const NloptDriver&) = delete;
  NloptDriver& operator=(const NloptDriver&) = delete;

  /// opt.set_min_objective with the guarded objective.
  void set_min_objective(nlopt::opt& opt);
  /// opt.add_inequality_mconstraint with the guarded constraints, m = tolerances.size().
  void add_inequality_constraints(nlopt::opt& opt, const std::vector<double>& tolerances);

  /// nlopt::srand(*seed) if a seed is given (NLopt's generator is process-wide: right before the
  /// run), then opt.optimize(x, value); x and value are updated as NLopt leaves them. Never
  /// throws for a numerical outcome (header comment).
  NloptOutcome run(nlopt::opt& opt, std::vector<double>& x, double& value,
                   std::optional<std::uint64_t> seed = std::nullopt);

 private:
  static double objective_callback(unsigned n, const double* x, double* grad, void* data);
  static void constraints_callback(unsigned m, double* c, unsigned n, const double* x, double* grad, void* data);
  void fail(std::string_view what);

  Objective objective_;
  Constraints constraints_;
  nlopt::opt* running_ = nullptr;  // the opt being optimized (force_stop target)
  std::string callback_error_;     // first callback exception of the current run
  bool callback_failed_ = false;
};

}  // namespace flgrip
