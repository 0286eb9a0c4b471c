#include "flgrip/ident/findings.hpp"

#include <cmath>

#include "flgrip/core/format.hpp"

namespace flgrip::ident {

bool identifiable(const NlsResult& nls) {
  return nls.rank == static_cast<int>(nls.estimates.size()) && !nls.estimates.empty();
}

std::string why_not_identifiable(const NlsResult& n) {
  std::string why = "rank " + std::to_string(n.rank) + " of " + std::to_string(n.estimates.size()) + " (condition number " +
                    fmt(n.condition_number, "%.3g") + ")";
  for (const std::string& u : n.unidentifiable) why += "; " + u;
  return why;
}

std::pair<double, std::string> worst_relative_std(const NlsResult& n) {
  double worst = 0.0;
  std::string name;
  for (const ParameterEstimate& e : n.estimates) {
    const double rel = e.std / std::abs(e.value);
    if (!(rel <= worst)) {  // NaN and inf count as worst
      worst = rel;
      name = e.name;
    }
  }
  return {worst, name};
}

bool poorly_identifiable(const NlsResult& n) {
  return !identifiable(n) || n.condition_number > kPoorCondition || !(worst_relative_std(n).first <= kPoorRelativeStd);
}

bool estimate_usable(const IdentificationResult& result) { return result.ok && identifiable(result.nls); }

Findings experiment_findings(const sim::SimSummary& experiment) {
  if (experiment.ok()) return {};
  return {{"experiment_failed", "The simulated experiment failed (" + std::string(sim::to_string(experiment.status)) + ": " +
                                    experiment.message +
                                    "), so nothing was identified. Change the excitation ([trajectory] or [excitation]), "
                                    "the [controller] or [sim] so that the experiment runs to the end."}};
}

Findings identification_findings(const IdentificationResult& r, const ExcitationDesign* design,
                                 const RepetitionSummary* repetitions, const CrossCheck* cross_check) {
  const NlsResult& n = r.nls;
  Findings findings;
  if (!r.ok)
    findings.push_back({"identification_failed",
                        "The fit did not succeed (" + std::string(to_string(r.status)) + ": " + r.message +
                            "). Give data that excite every parameter (a longer or richer experiment, identification.design = "
                            "true) or a better start (identification.start, [controller_model])."});
  if (!identifiable(n))
    findings.push_back({"not_identifiable",
                        "The parameters are not separately identifiable from these data: " + why_not_identifiable(n) +
                            ". Their covariance is infinite along those directions, so estimates.json says identifiable: false "
                            "and no later stage (uncertainty.from_identification, flgrip study) uses it. Use an experiment "
                            "that moves both joints over a range with large accelerations (identification.design = true), "
                            "or estimate fewer parameters."});
  else if (poorly_identifiable(n)) {
    const auto [worst, name] = worst_relative_std(n);
    std::string why;
    if (n.condition_number > kPoorCondition)
      why = "condition number " + fmt(n.condition_number, "%.3g") + " (flagged above " + fmt(kPoorCondition, "%.0e") + ")";
    if (!(worst <= kPoorRelativeStd))
      why += (why.empty() ? "" : ", ") + name + " has " + fmt(100.0 * worst, "%.3g") + " % relative std (flagged above " +
             fmt(100.0 * kPoorRelativeStd, "%.3g") + " %)";
    findings.push_back({"poorly_identifiable",
                        "Some parameters are poorly identified: " + why + ". The covariance is honest but wide; an excitation "
                            "with larger accelerations over a wider range (identification.design = true, more "
                            "excitation.harmonics or duration) separates inertia from gravity."});
  }
  if (design != nullptr && !design->feasible)
    findings.push_back({"excitation_infeasible",
                        "The designed excitation violates its own position, velocity or torque limits by up to " +
                            fmt(100.0 * design->max_violation, "%.3g") +
                            " % (relative, on a 1 ms grid, with the nominal model): the experiment leaves the limits it was "
                            "designed for. Raise identification.tau_max1/2 or dq_max1/2 if the rig allows (a heavier gripper "
                            "needs more torque to hold itself), widen the position range, lower excitation.base_frequency or "
                            "harmonics, or give more identification.design_evaluations."});
  if (repetitions != nullptr) {
    const RepetitionSummary& rep = *repetitions;
    std::string why;
    if (rep.failures > 0)
      why = std::to_string(rep.failures) + " of " + std::to_string(rep.repetitions) + " repetitions failed (first: " +
            std::to_string(rep.first_failure) + ")";
    for (const ParameterStatistics& p : rep.parameters)
      if (p.coverage_high < kValidationCoverage)
        why += (why.empty() ? "" : "; ") + std::string("the 95 % intervals of ") + p.name + " hold the truth in only " +
               fmt(100.0 * p.coverage95, "%.3g") + " % of the repetitions (Wilson 95 % upper end " +
               fmt(100.0 * p.coverage_high, "%.3g") + " %)";
    if (rep.joint_coverage_high < kValidationCoverage)
      why += (why.empty() ? "" : "; ") + std::string("the joint 95 % region of the covariance holds the truth in only ") +
             fmt(100.0 * rep.joint_coverage95, "%.3g") + " % of the repetitions (Wilson 95 % upper end " +
             fmt(100.0 * rep.joint_coverage_high, "%.3g") + " %)";
    if (!why.empty())
      findings.push_back({"validation_failed",
                          "Validation by repetition failed: " + why +
                              ". The reported uncertainty is not trustworthy for this experiment: look for a bias (sampling, "
                              "filter window identification.filter_half_window, unmodelled payload or friction) before "
                              "using the estimates."});
  }
  if (cross_check != nullptr && r.ok) {
    const CrossCheck& c = *cross_check;
    if (!c.iv.ok)
      findings.push_back({"estimators_disagree",
                          "The second estimator (instrumental variables, identification.cross_check) failed (" + c.iv.message +
                              "), so nothing confirms the parallel filter's estimate. Check the chain ([controller] period, "
                              "delay, encoder) and the excitation the data were taken with."});
    else if (c.comparison.disagree)
      findings.push_back({"estimators_disagree",
                          "The two estimators disagree beyond their intervals: " + c.comparison.worst +
                              " differs by " + fmt(c.comparison.max_abs_z, "%.3g") +
                              " combined standard deviations between the parallel filter and instrumental variables "
                              "(flagged above " + fmt(kEstimatorDisagreement, "%.0f") +
                              "). The data do not support one estimate: look for an unmodelled effect (friction, payload), "
                              "a wrong chain (period, delay, encoder) or a controller or reference other than the one the data "
                              "were taken with."});
  }
  return findings;
}

}  // namespace flgrip::ident
