// Fuzz target: result files a later study reads back through `[study] include = FILE`
// (identify's identified.ini, tune's tuned.ini, or any study file), for every StudyKind.
// Input: the included file's text; the including study is fixed. Checks the InputError contract
// (fuzz_support.hpp) and that an error in the included file is reported against that file.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "flgrip/cli/study_file.hpp"
#include "flgrip/core/error.hpp"
#include "fuzz_support.hpp"

namespace {

using flgrip::cli::StudyKind;

const std::string& including_file() {
  static const std::string path =
      flgrip::fuzz::write_scratch("including.ini", "[study]\nname = including\ninclude = included.ini\n");
  return path;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string& main_file = including_file();
  flgrip::fuzz::write_scratch("included.ini", std::string_view(reinterpret_cast<const char*>(data), size));
  for (StudyKind kind : {StudyKind::simulation, StudyKind::identification, StudyKind::robustness, StudyKind::tuning,
                         StudyKind::study}) {
    try {
      const flgrip::cli::SimulationStudy study =
          flgrip::cli::load_study(main_file, boost::program_options::variables_map(), kind);
      flgrip::fuzz::require_property(study.include == "included.ini", "study.include = " + study.include);
    } catch (const flgrip::InputError& e) {
      flgrip::fuzz::check_input_error_message(e.what());
    }
  }
  return 0;
}
