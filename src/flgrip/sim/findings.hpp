#pragma once
// The check a simulation is judged by (docs/architecture.md, "Flagged results"): it runs to its
// end. A failed check is a Finding; report/ attaches the stage and formats it.
#include "flgrip/core/finding.hpp"
#include "flgrip/sim/result.hpp"

namespace flgrip::sim {

/// simulation_failed when `summary` did not succeed (it stopped before `t_end` [s]); none otherwise.
Findings simulation_findings(const SimSummary& summary, double t_end);

}  // namespace flgrip::sim
