// Fuzz target: the study-file loader (cli::load_study) with command-line overrides, for every
// StudyKind, as `flgrip <command> study.ini ARGS` reads them.
// Input: the study file's text, optionally followed by a line "%%" and one argument per line
// (e.g. "--plant.m1=0.008"); `[study] include = base.ini` finds a small fixed study. Besides the InputError contract (fuzz_support.hpp) it checks that a
// loaded study's resolved.ini loads back to the same resolved.ini (it must repeat the run).
#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <sstream>
#include <string>
#include <string_view>

#include "flgrip/cli/command_line.hpp"
#include "flgrip/cli/study_file.hpp"
#include "flgrip/core/error.hpp"
#include "fuzz_support.hpp"

namespace {

using flgrip::cli::StudyKind;
namespace po = boost::program_options;

// A fixed study beside the fuzzed one, for `include = base.ini`.
void write_base_study() {
  static const bool written = [] {
    flgrip::fuzz::write_scratch("base.ini",
                                "[study]\nname = base\n[plant]\nm1 = 0.009\n[controller]\nzeta1 = 1\n"
                                "[trajectory]\ntf = 4\nta = 1\n");
    return true;
  }();
  (void)written;
}

// resolved.ini without its comment lines (they name the file it came from and its include).
std::string resolved_body(const flgrip::cli::SimulationStudy& s) {
  std::istringstream in(flgrip::cli::resolved_ini(s));
  std::string body, line;
  while (std::getline(in, line))
    if (line.empty() || line[0] != '#') body += line + '\n';
  return body;
}

void load(const std::string& file, const std::vector<std::string>& args, StudyKind kind) {
  try {
    std::vector<std::string> argv{file};
    argv.insert(argv.end(), args.begin(), args.end());
    static const std::array<po::options_description, 5> keys = {
        flgrip::cli::study_options(StudyKind::simulation), flgrip::cli::study_options(StudyKind::identification),
        flgrip::cli::study_options(StudyKind::robustness), flgrip::cli::study_options(StudyKind::tuning),
        flgrip::cli::study_options(StudyKind::study)};
    const flgrip::cli::StudyCommandLine cl =
        flgrip::cli::parse_study_command_line(argv, keys[static_cast<int>(kind)], {});
    if (cl.help) return;  // the command prints its help and reads nothing
    const flgrip::cli::SimulationStudy study = flgrip::cli::load_study(file, cl.overrides, kind);
    const std::string body = resolved_body(study);
    const std::string again_file = flgrip::fuzz::write_scratch("resolved.ini", flgrip::cli::resolved_ini(study));
    flgrip::cli::SimulationStudy again;
    try {
      again = flgrip::cli::load_study(again_file, po::variables_map(), kind);
    } catch (const flgrip::InputError& e) {
      flgrip::fuzz::require_property(false, std::string("resolved.ini does not load: ") + e.what());
    }
    std::filesystem::remove(again_file);  // so that no later input can include it
    flgrip::fuzz::require_property(resolved_body(again) == body,
                                   "resolved.ini loads back differently:\n" + body + "--- became ---\n" +
                                       resolved_body(again));
  } catch (const flgrip::InputError& e) {
    flgrip::fuzz::check_input_error_message(e.what());
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto [text, args] =
      flgrip::fuzz::split_file_and_args(std::string_view(reinterpret_cast<const char*>(data), size));
  write_base_study();
  const std::string file = flgrip::fuzz::write_scratch("study.ini", text);
  for (StudyKind kind : {StudyKind::simulation, StudyKind::identification, StudyKind::robustness, StudyKind::tuning,
                         StudyKind::study})
    load(file, args, kind);
  return 0;
}
