#pragma once
// The checks a tuning is judged by (docs/architecture.md, "Flagged results"): feasibility, tuned
// values on the search bounds, and for a robust tuning the chance constraint and the simulations on
// the fresh ensemble. Each failed check is a Finding; report/ attaches the stage and formats it.
#include "flgrip/core/finding.hpp"
#include "flgrip/tune/tuning.hpp"

namespace flgrip::tune {

/// The checks `result` (of `options`) fails, in this order: infeasible (the re-check violates a limit
/// or fails), gains_at_bounds (at_lower_bound / at_upper_bound of a variable); and when `robust` and
/// `verified` (the tuned gains on the fresh ensemble) are both given: chance_constraint_not_demonstrated
/// (chance_constraint_holds fails for a joint with a torque limit, at robust->alpha) and
/// verification_failures (simulations on the fresh ensemble failed).
Findings tuning_findings(const TuningOptions& options, const TuningResult& result, const RobustTuning* robust,
                         const RobustVerification* verified);

}  // namespace flgrip::tune
