#include "flgrip/sim/findings.hpp"

#include "flgrip/core/format.hpp"

namespace flgrip::sim {

Findings simulation_findings(const SimSummary& s, double t_end) {
  if (s.ok()) return {};
  return {{"simulation_failed",
           "The simulation stopped at t = " + fmt(s.t_reached) + " s of " + fmt(t_end) + " s (" + std::string(to_string(s.status)) +
               ": " + s.message +
               "); the metrics cover only that part. Change the gains, the move or [sim] (max_steps, rtol) so that it runs "
               "to the end."}};
}

}  // namespace flgrip::sim
