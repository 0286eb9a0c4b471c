// Fuzz target: an identify run's estimates.json as a robustness study reads it
// (report::read_identification_estimates, via uncertainty.from_identification).
// Input: the JSON file's bytes. Checks the InputError contract (fuzz_support.hpp) and, on
// success, the shape of the result: distinct known names, a mean and a square covariance of
// matching size.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "flgrip/core/error.hpp"
#include "fuzz_support.hpp"
#include "flgrip/report/identification_report.hpp"
#include "flgrip/robust/campaign.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path =
      flgrip::fuzz::write_scratch("estimates.json", std::string_view(reinterpret_cast<const char*>(data), size));
  try {
    const flgrip::robust::CorrelatedParameters c = flgrip::report::read_identification_estimates(path);
    const auto n = static_cast<Eigen::Index>(c.names.size());
    flgrip::fuzz::require_property(n > 0 && c.mean.size() == n && c.covariance.rows() == n && c.covariance.cols() == n,
                                   "estimates of inconsistent sizes");
    for (std::size_t i = 0; i < c.names.size(); ++i)
      flgrip::fuzz::require_property(std::count(c.names.begin(), c.names.end(), c.names[i]) == 1,
                                     "parameter " + c.names[i] + " listed twice");
  } catch (const flgrip::InputError& e) {
    flgrip::fuzz::check_input_error_message(e.what());
  }
  return 0;
}
