#include "flgrip/robust/findings.hpp"

#include <cmath>
#include <tuple>

#include "flgrip/core/format.hpp"
#include "flgrip/robust/metrics.hpp"

namespace flgrip::robust {

std::vector<SpecExceedance> spec_exceedances(const Campaign& c, const Vec2& final_error_limit, const Vec2& torque_limit) {
  std::vector<SpecExceedance> specs;
  for (int j = 0; j < 2; ++j) {
    const std::string n = std::to_string(j + 1);
    for (const auto& [metric, limit, torque] : {std::tuple<std::string, double, bool>{"final_error" + n, final_error_limit[j], false},
                                                std::tuple<std::string, double, bool>{"peak_abs_torque" + n, torque_limit[j], true}}) {
      if (!std::isfinite(limit)) continue;
      for (const MetricColumn& m : metric_columns())
        if (m.name == metric) specs.push_back({metric, j + 1, torque, limit, exceedance(successful_values(c, m), limit)});
    }
  }
  return specs;
}

Findings campaign_findings(const Campaign& c, const sim::SimSummary& nominal, const Vec2& final_error_limit,
                           const Vec2& torque_limit) {
  Findings findings;
  if (!nominal.ok())
    findings.push_back({"nominal_failed", "The nominal run (no mismatch) fails: " + std::string(sim::to_string(nominal.status)) +
                                              ": " + nominal.message + ". Fix the study's own move, gains or [sim] first."});
  std::size_t failed = 0;
  std::string reasons;
  for (const auto& [reason, count] : c.failure_reasons) {
    if (reason == "non_physical") continue;
    failed += count;
    reasons += (reasons.empty() ? "" : ", ") + std::to_string(count) + " " + reason + " (first: sample " +
               std::to_string(c.first_failure_index.at(reason)) + ")";
  }
  if (failed > 0)
    findings.push_back({"failed_samples",
                        std::to_string(failed) + " of " + std::to_string(c.samples.size()) + " simulations failed (" +
                            reasons +
                            "); the statistics cover only the successful ones. Replay one with --replay I; raise "
                            "sim.max_steps or narrow the [uncertainty] if the failures are not what the study is about."});
  if (c.non_physical.rejected > 0)
    findings.push_back({"non_physical_draws",
                        std::to_string(c.non_physical.rejected) + " of " + std::to_string(c.samples.size()) +
                            " draws were non-physical (e.g. a negative mass) and rejected (uncertainty.non_physical = "
                            "reject); the statistics cover only the others. Narrow the distributions, or choose "
                            "non_physical = resample or truncate."});
  for (const SpecExceedance& s : spec_exceedances(c, final_error_limit, torque_limit)) {
    const Exceedance& e = s.exceedance;
    if (!(e.ci95.low > kSpecExceedanceFlag)) continue;
    const char* what = s.torque ? "torque spec" : "final-error spec";
    const char* unit = s.torque ? "N m" : "rad";
    const char* change =
        s.torque ? "lower gains, a longer Ta or robust tuning (flgrip tune with tuning.robust = true) reduce it"
                 : "integral action ([controller] ki), higher gains or a better model of the gripper and what it holds reduce it";
    findings.push_back({"spec_exceeded",
                        "Joint " + std::to_string(s.joint) + " misses its " + what + " (" + s.metric + " <= " +
                            fmt(s.limit, "%.3g") + " " + unit + ") in " + fmt(100.0 * e.probability, "%.3g") + " % of the " +
                            std::to_string(e.n) + " grippers (Wilson 95 % [" + fmt(100.0 * e.ci95.low, "%.3g") + ", " +
                            fmt(100.0 * e.ci95.high, "%.3g") + "] %; flagged above " +
                            fmt(100.0 * kSpecExceedanceFlag, "%.3g") + " %): " + change +
                            ", or the spec is tighter than this controller can meet."});
  }
  return findings;
}

}  // namespace flgrip::robust
