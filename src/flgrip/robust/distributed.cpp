#include "flgrip/robust/distributed.hpp"

#include <mpi.h>

#include <cstdlib>
#include <vector>

#include "flgrip/core/error.hpp"
#include "flgrip/core/parallel.hpp"

namespace flgrip::robust {
namespace {

bool launched_by_mpirun() {
  for (const char* variable : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"})
    if (std::getenv(variable) != nullptr) return true;
  return false;
}


}  // namespace

Ranks::Ranks() {
  if (!launched_by_mpirun()) return;
  int provided = 0;
  MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);  // worker threads make no MPI calls
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
  std::atexit([] {
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (!finalized) MPI_Finalize();
  });
}

Ranks& Ranks::world() {
  static Ranks ranks;
  return ranks;
}

std::size_t Ranks::max(std::size_t value) const {
  if (size_ == 1) return value;
  unsigned long long v = value, out = 0;
  MPI_Allreduce(&v, &out, 1, MPI_UNSIGNED_LONG_LONG, MPI_MAX, MPI_COMM_WORLD);
  return static_cast<std::size_t>(out);
}

std::size_t Ranks::broadcast(std::size_t value) const {
  if (size_ == 1) return value;
  unsigned long long v = value;
  MPI_Bcast(&v, 1, MPI_UNSIGNED_LONG_LONG, 0, MPI_COMM_WORLD);
  return static_cast<std::size_t>(v);
}

void Ranks::run_range(Campaign& c, std::size_t first, std::size_t count, const sim::Scenario& nominal,
                      const sim::SimOptions& sim_options, const std::vector<UncertainParameter>& uncertain,
                      const CampaignOptions& options, void (*progress)(std::size_t, std::size_t),
                      const CorrelatedParameters* correlated, const volatile std::sig_atomic_t* stop) const {
  if (size_ == 1) {
    run_campaign_range(c, first, count, nominal, sim_options, uncertain, options, progress, correlated, stop);
    return;
  }
  const auto [begin, end] = block_range(count, rank_, size_);  // contiguous block of this rank
  run_campaign_range(c, first + begin, end - begin, nominal, sim_options, uncertain, options,
                     is_root() ? progress : nullptr, correlated, stop);
  // Gather the blocks' records at rank 0.
  const int dims = design_dimensions(uncertain, correlated);
  const std::size_t doubles = sample_record_doubles(dims);
  std::vector<double> mine((end - begin) * doubles);
  for (std::size_t i = begin; i < end; ++i) pack_sample(c.samples[first + i], dims, mine.data() + (i - begin) * doubles);
  std::vector<int> counts(static_cast<std::size_t>(size_)), offsets(static_cast<std::size_t>(size_));
  for (int r = 0; r < size_; ++r) {
    const auto [b, e] = block_range(count, r, size_);
    counts[static_cast<std::size_t>(r)] = static_cast<int>((e - b) * doubles);
    offsets[static_cast<std::size_t>(r)] = static_cast<int>(b * doubles);
  }
  std::vector<double> all(is_root() ? count * doubles : 0);
  MPI_Gatherv(mine.data(), static_cast<int>(mine.size()), MPI_DOUBLE, all.data(), counts.data(), offsets.data(),
              MPI_DOUBLE, 0, MPI_COMM_WORLD);
  if (is_root())
    for (std::size_t i = 0; i < count; ++i) unpack_sample(all.data() + i * doubles, dims, c.samples[first + i]);
}

}  // namespace flgrip::robust
