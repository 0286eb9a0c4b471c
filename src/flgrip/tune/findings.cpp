#include "flgrip/tune/findings.hpp"

#include <cmath>

#include "flgrip/core/format.hpp"

namespace flgrip::tune {

Findings tuning_findings(const TuningOptions& options, const TuningResult& r, const RobustTuning* robust,
                         const RobustVerification* verified) {
  Findings findings;
  if (!r.feasible)
    findings.push_back({"infeasible",
                        "No evaluated point meets the limits: the returned one (the best found) " +
                            (r.recheck.ok() ? "exceeds them by up to " + fmt(100.0 * r.max_violation, "%.3g") + " %"
                                            : "fails to simulate (" + std::string(sim::to_string(r.recheck.status)) + ")") +
                            " in its re-check. Relax tuning.tau_max1/2 (or dq_max, overshoot_max), widen the variable bounds, "
                            "or give more tuning.max_evaluations or a global tuning.algorithm."});
  std::string at_bounds;
  for (std::size_t i = 0; i < options.variables.size() && i < r.x.size(); ++i) {
    const Variable& v = options.variables[i];
    if (at_lower_bound(v, r.x[i])) at_bounds += (at_bounds.empty() ? "" : ", ") + v.name + " at its lower bound " + fmt(v.lower);
    if (at_upper_bound(v, r.x[i])) at_bounds += (at_bounds.empty() ? "" : ", ") + v.name + " at its upper bound " + fmt(v.upper);
  }
  if (!at_bounds.empty())
    findings.push_back({"gains_at_bounds",
                        "The tuned values sit on the search bounds (" + at_bounds +
                            "): the optimum may lie outside them. Widen those [tuning] bounds (LOWER UPPER) if such values "
                            "are acceptable, or add the limit that should bind (torque, tuning.dq_max, overshoot_max, "
                            "sampling and noise in [controller])."});
  if (robust != nullptr && verified != nullptr) {
    std::string not_met;
    for (int k = 0; k < 2; ++k) {
      if (!std::isfinite(options.tau_max[k])) continue;
      const auto& e = verified->torque_exceedance[k];
      if (!chance_constraint_holds(*verified, options.tau_max, k, robust->alpha))
        not_met += (not_met.empty() ? "" : "; ") + std::string("P(peak tau") + std::to_string(k + 1) + " > " +
                   fmt(1e3 * options.tau_max[k]) + " mN m) = " + fmt(100.0 * e.probability, "%.3g") +
                   " %, Wilson 95 % upper end " + fmt(100.0 * e.ci95.high, "%.3g") + " %";
    }
    if (!not_met.empty())
      findings.push_back({"chance_constraint_not_demonstrated",
                          "On the fresh ensemble of " + std::to_string(verified->samples) +
                              " grippers the torque chance constraint (alpha = " + fmt(100.0 * robust->alpha, "%.3g") +
                              " %) is not demonstrated: " + not_met +
                              ". Give more tuning.backoff_rounds or a larger tuning.ensemble_samples, or relax tuning.alpha "
                              "or the torque limits."});
    if (verified->failures > 0)
      findings.push_back({"verification_failures",
                          std::to_string(verified->failures) + " of " + std::to_string(verified->samples) +
                              " simulations of the tuned gains on the fresh ensemble failed: those "
                              "grippers are not controlled. Narrow the [uncertainty] or lower the gains' upper bounds."});
  }
  return findings;
}

}  // namespace flgrip::tune
