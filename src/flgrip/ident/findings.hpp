#pragma once
// The checks an identification's results are judged by (docs/architecture.md, "Flagged results"):
// identifiability, how well the estimate is determined, the designed excitation's limits and the
// validation by repetition. Each failed check is a Finding; report/ attaches the stage and formats it.
#include <string>
#include <utility>

#include "flgrip/core/finding.hpp"
#include "flgrip/ident/excitation.hpp"
#include "flgrip/ident/experiment.hpp"
#include "flgrip/ident/identify.hpp"
#include "flgrip/ident/instrumental.hpp"
#include "flgrip/ident/repetition.hpp"

namespace flgrip::ident {

/// Full rank, but a condition number above this (of the Jacobian in relative coordinates) means some
/// combination of the parameters is poorly determined: finding poorly_identifiable.
inline constexpr double kPoorCondition = 1e6;
/// A relative std (std / |value|) above this means an estimate is poorly determined: poorly_identifiable.
inline constexpr double kPoorRelativeStd = 0.05;
/// Validation by repetition fails when a parameter's 95 % intervals demonstrably hold the truth less
/// often than this: the Wilson 95 % upper end of their coverage below it (validation_failed).
inline constexpr double kValidationCoverage = 0.95;

/// False when the estimate's Jacobian is rank deficient (some combination of the parameters does not
/// change the torques), or there is no estimate: the covariance is then infinite along it, and no
/// later stage may use it (finding not_identifiable).
bool identifiable(const NlsResult& nls);
/// Why not: "rank R of P (condition number C)", then each unidentifiable combination after "; ".
std::string why_not_identifiable(const NlsResult& nls);
/// The largest relative std of the estimates (std / |value|; NaN and inf count as largest) and
/// whose it is; {0, ""} without estimates.
std::pair<double, std::string> worst_relative_std(const NlsResult& nls);
/// Not identifiable, or a condition number above kPoorCondition, or a relative std above
/// kPoorRelativeStd (or not finite).
bool poorly_identifiable(const NlsResult& nls);
/// A later stage may use the estimate: the fit succeeded and the parameters are identifiable. A
/// poorly identified (or otherwise flagged) estimate is usable; its findings travel with it.
bool estimate_usable(const IdentificationResult& result);

/// experiment_failed when the simulated experiment (Experiment::summary) did not run to its end:
/// nothing can be identified from it. None otherwise.
Findings experiment_findings(const sim::SimSummary& experiment);

/// The checks `result` fails, in this order: identification_failed (not ok), not_identifiable, else
/// poorly_identifiable; excitation_infeasible when `design` (the designed excitation, may be null)
/// violates its limits; validation_failed when `repetitions` (may be null) has failed repetitions
/// or a parameter's coverage below kValidationCoverage.
/// With `cross_check` (may be null; ident/instrumental.hpp): estimators_disagree when the IV
/// estimate differs from the parallel filter's by more than kEstimatorDisagreement combined std on
/// a parameter, or when the IV estimator failed (the check could not confirm the estimate).
Findings identification_findings(const IdentificationResult& result, const ExcitationDesign* design,
                                 const RepetitionSummary* repetitions, const CrossCheck* cross_check = nullptr);

}  // namespace flgrip::ident
