#pragma once
// Variance-based sensitivity of the robustness metrics to the uncertain parameters: first-order
// and total Sobol indices by the Saltelli scheme (matrices A, B and A with column i from B; N (k+2)
// simulations for k parameters), each with a bootstrap interval (robust/statistics.hpp).
#include <csignal>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "flgrip/robust/campaign.hpp"
#include "flgrip/robust/statistics.hpp"

namespace flgrip::robust {

struct SensitivityOptions {
  std::size_t base_samples = 1000;  ///< N: rows of A and B
  DesignKind design = DesignKind::sobol;
  std::uint64_t seed = 1;
  int threads = 0;
  int bootstrap = 300;
  const volatile std::sig_atomic_t* stop = nullptr;  ///< non-zero: start no further simulation; no indices are computed
  void validate(std::string_view where) const;
};

struct SensitivityResult {
  std::vector<std::string> parameters;  ///< the uncertain parameters, in order
  std::size_t base_samples = 0, simulations = 0;
  std::size_t rows_used = 0, failed_rows = 0;  ///< rows with a failed simulation are left out (counted)
  std::vector<std::pair<std::string, SobolIndices>> metrics;  ///< per metric column (metric_columns())
  double time_s = 0.0;
  int threads_used = 1;
};

/// Sobol indices of every metric column with respect to `uncertain` (k >= 1), from a design of
/// dimension 2k: the first k coordinates of point i are row i of A, the last k row i of B.
SensitivityResult sobol_sensitivity(const sim::Scenario& nominal, const sim::SimOptions& sim_options,
                                    const std::vector<UncertainParameter>& uncertain,
                                    const SensitivityOptions& options);

}  // namespace flgrip::robust
