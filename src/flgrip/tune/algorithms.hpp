#pragma once
// The NLopt algorithms of flgrip tune behind one call: local derivative-free (COBYLA; BOBYQA for
// bound constraints only), local gradient-based (SLSQP, MMA/CCSA) and global searches (MLSL,
// ISRES, DIRECT-L) each followed by a local refinement. Problems live on the unit box [0, 1]^n
// with inequality constraints c_i(u) <= 0. Stochastic algorithms are seeded with nlopt::srand
// right before each optimization (NLopt's generator is process-wide), so seeded runs repeat.
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "flgrip/core/enum_names.hpp"

namespace flgrip::tune {

enum class Algorithm { cobyla, bobyqa, slsqp, mma, mlsl, isres, direct };
inline constexpr EnumNames<Algorithm, 7> kAlgorithmNames{{{Algorithm::cobyla, "cobyla"}, {Algorithm::bobyqa, "bobyqa"}, {Algorithm::slsqp, "slsqp"}, {Algorithm::mma, "mma"}, {Algorithm::mlsl, "mlsl"}, {Algorithm::isres, "isres"}, {Algorithm::direct, "direct"}}};
std::string_view to_string(Algorithm algorithm);
/// Parses the names above; throws InputError naming `where` otherwise.
Algorithm parse_algorithm(std::string_view text, std::string_view where);
/// slsqp and mma use gradients; the global ones use them when their refinement does.
bool is_gradient_based(Algorithm algorithm);
bool is_global(Algorithm algorithm);
/// NLopt's name of a local algorithm, e.g. "LD_SLSQP".
std::string nlopt_name(Algorithm algorithm);

/// A problem on [0, 1]^n. objective(u, grad): grad is nullptr or has n entries to fill.
/// constraints(u, c, jac): c has m entries; jac is nullptr or m x n, row-major.
struct Problem {
  std::size_t n = 0, m = 0;
  std::vector<double> start;
  std::function<double(const double* u, double* grad)> objective;
  std::function<void(const double* u, double* c, double* jac)> constraints;
};

struct OptimizerOptions {
  Algorithm algorithm = Algorithm::cobyla;
  Algorithm local = Algorithm::cobyla;  ///< refinement after a global search (cobyla, bobyqa, slsqp, mma)
  int max_evaluations = 300;            ///< of the local search (the refinement for global ones)
  int global_evaluations = 1000;        ///< of the global search
  std::uint64_t seed = 1;               ///< nlopt::srand before each optimization
  double xtol_rel = 1e-8, ftol_rel = 1e-12;
  double constraint_tol = 1e-9;
};

struct OptimizerOutcome {
  std::vector<double> u;       ///< NLopt's returned point
  double value = 0.0;
  std::string algorithm;       ///< e.g. "GN_ISRES + LD_SLSQP"
  std::string stopping_reason; ///< of the last phase; roundoff-limited is a normal stop
  std::string global_stopping_reason;
};

/// Runs options.algorithm on the problem through the one NLopt driver (core/nlopt_driver.hpp).
/// Never throws for numerical outcomes: NLopt's exceptions (roundoff-limited, forced stop,
/// failures) become the stopping reason, and an exception from problem.objective or
/// problem.constraints inside a run stops it with "forced stop (an evaluation failed: <what>)".
OptimizerOutcome minimize(const Problem& problem, const OptimizerOptions& options);

}  // namespace flgrip::tune
