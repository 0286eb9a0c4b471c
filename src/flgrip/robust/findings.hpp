#pragma once
// The checks a robustness campaign is judged by (docs/architecture.md, "Flagged results"): the
// nominal run, failed samples, non-physical draws and the final-error and torque specs. Each failed
// check is a Finding; report/ attaches the stage and formats it.
#include <string>
#include <vector>

#include "flgrip/core/finding.hpp"
#include "flgrip/core/types.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/robust/statistics.hpp"
#include "flgrip/sim/result.hpp"

namespace flgrip::robust {

/// A spec is flagged when more than this fraction of the ensemble exceeds it, demonstrably (the
/// Wilson 95 % interval's lower end above it): more than 1 gripper in 20 misses the spec.
inline constexpr double kSpecExceedanceFlag = 0.05;

/// One spec of a campaign and how often its successful samples exceed it.
struct SpecExceedance {
  std::string metric;  ///< the metric column, "final_error1", "peak_abs_torque2", ...
  int joint = 1;       ///< 1 or 2
  bool torque = false; ///< a torque spec (peak_abs_torque), else a final-error spec
  double limit = 0.0;  ///< [rad] or [N m]
  Exceedance exceedance;
};

/// The finite specs (limits [rad], [N m]; inf = no spec) over the successful samples of `c`: joint 1
/// then joint 2, each final_error then peak_abs_torque.
std::vector<SpecExceedance> spec_exceedances(const Campaign& c, const Vec2& final_error_limit, const Vec2& torque_limit);

/// The checks a campaign fails, in this order: nominal_failed (the run without mismatch fails),
/// failed_samples (simulations that failed, non-physical rejections aside), non_physical_draws
/// (rejected draws), spec_exceeded (per spec whose exceedance has its Wilson 95 % lower end above
/// kSpecExceedanceFlag).
Findings campaign_findings(const Campaign& c, const sim::SimSummary& nominal, const Vec2& final_error_limit,
                           const Vec2& torque_limit);

}  // namespace flgrip::robust
