#pragma once
// Campaigns across MPI ranks. Under mpirun (detected from the launcher's environment) the samples
// of a range are split into contiguous blocks, one per rank, each run on that rank's threads and
// gathered at rank 0; without mpirun there is one rank and no MPI call is made. Samples are keyed by
// (seed, index), so results are identical for any number of ranks and threads.
#include <csignal>
#include <cstddef>

#include "flgrip/robust/campaign.hpp"

namespace flgrip::robust {

class Ranks {
 public:
  /// The world: initializes MPI on first use when launched by mpirun (finalized at exit).
  static Ranks& world();

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool is_root() const { return rank_ == 0; }

  /// run_campaign_range over [first, first + count) split across the ranks; on rank 0 every row of
  /// the range is filled (other ranks hold only their block). Failure counts are not gathered: call
  /// recount_failures on rank 0. `stop` as in run_campaign_range (the range may then be incomplete).
  void run_range(Campaign& campaign, std::size_t first, std::size_t count, const sim::Scenario& nominal,
                 const sim::SimOptions& sim_options, const std::vector<UncertainParameter>& uncertain,
                 const CampaignOptions& options, void (*progress)(std::size_t, std::size_t),
                 const CorrelatedParameters* correlated,
                 const volatile std::sig_atomic_t* stop = nullptr) const;

  /// `value` of rank 0, on every rank.
  std::size_t broadcast(std::size_t value) const;
  /// The largest `value` over the ranks, on every rank.
  std::size_t max(std::size_t value) const;

 private:
  Ranks();
  int rank_ = 0, size_ = 1;
};

}  // namespace flgrip::robust
