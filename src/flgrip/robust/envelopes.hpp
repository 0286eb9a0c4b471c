#pragma once
// Time envelopes of the tracking error over the ensemble: percentile bands of e1(t), e2(t). They
// come from the campaign's first `samples` samples (the same design points, so the same draws),
// logged on a uniform grid; memory is samples x grid points, bounded whatever the campaign's N.
#include <csignal>
#include <vector>

#include "flgrip/robust/campaign.hpp"

namespace flgrip::robust {

struct Envelopes {
  std::vector<double> t;  ///< grid [s]
  /// Per joint and grid point: P5, P50, P95 of e [rad] over the successful samples used.
  std::vector<Vec2> p05, p50, p95;
  std::size_t samples_used = 0;
};

/// Envelopes of samples [0, samples) of a campaign of options.samples over `grid_points` points of
/// [0, t_end]; failed samples are left out (samples_used counts the others). Once `stop` is
/// non-zero no further sample starts (the result is then incomplete).
Envelopes time_envelopes(const sim::Scenario& nominal, const sim::SimOptions& sim_options,
                         const std::vector<UncertainParameter>& uncertain, const CampaignOptions& options,
                         std::size_t samples, int grid_points, const CorrelatedParameters* correlated = nullptr,
                         const volatile std::sig_atomic_t* stop = nullptr);

}  // namespace flgrip::robust
