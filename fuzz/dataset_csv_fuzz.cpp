// Fuzz target: the measured-data CSV loader (ident::load_dataset_csv and the parser it uses,
// ident::parse_dataset_csv). Input: the CSV file's bytes. Checks the InputError contract
// (fuzz_support.hpp), that the file and text versions agree, and that a parsed dataset written
// with dataset_csv parses back bit for bit.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "flgrip/core/error.hpp"
#include "fuzz_support.hpp"
#include "flgrip/ident/dataset.hpp"

namespace {

constexpr std::size_t kMinSamples = 2;  // low, so that small inputs reach the success path

std::optional<flgrip::ident::Dataset> parse(std::string_view text) {
  try {
    return flgrip::ident::parse_dataset_csv(text, "fuzz.csv", kMinSamples);
  } catch (const flgrip::InputError& e) {
    flgrip::fuzz::check_input_error_message(e.what());
    return std::nullopt;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const std::optional<flgrip::ident::Dataset> d = parse(text);
  const std::string path = flgrip::fuzz::write_scratch("data.csv", text);
  try {
    const flgrip::ident::Dataset from_file = flgrip::ident::load_dataset_csv(path, kMinSamples);
    flgrip::fuzz::require_property(d && from_file == *d, "load_dataset_csv accepts what parse_dataset_csv rejects, "
                                                         "or reads it differently");
  } catch (const flgrip::InputError& e) {
    flgrip::fuzz::check_input_error_message(e.what());
    flgrip::fuzz::require_property(!d, std::string("load_dataset_csv rejects what parse_dataset_csv accepts: ") +
                                           e.what());
  }
  if (d) {
    const std::optional<flgrip::ident::Dataset> back = parse(flgrip::ident::dataset_csv(*d));
    flgrip::fuzz::require_property(back && *back == *d, "dataset_csv does not parse back to the same dataset");
  }
  return 0;
}
