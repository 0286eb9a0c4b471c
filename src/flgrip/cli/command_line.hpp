#pragma once
// Shared command-line parsing for subcommands that read a study file.
#include <boost/program_options.hpp>
#include <optional>
#include <string>
#include <vector>

#include "flgrip/report/output_dir.hpp"

namespace flgrip::cli {

struct SimulationStudy;

namespace po = boost::program_options;

/// The parsed command line of a study subcommand: `flgrip NAME STUDY.ini [--out DIR] [--key value]`.
struct StudyCommandLine {
  bool help = false;
  std::string study_file;
  std::optional<std::string> out_dir;
  po::variables_map overrides;
};

/// Parses `args` against the generic options, `study_keys` and one positional STUDY file. Throws
/// InputError("command line: ...") on errors. `extra` holds subcommand-specific options.
StudyCommandLine parse_study_command_line(const std::vector<std::string>& args,
                                          const po::options_description& study_keys,
                                          const po::options_description& extra);

/// The resolved configuration that decides a run's results: resolved.ini without its comments, its
/// study file and its output folder (so the same study named by another path has the same text).
std::string configuration_text(const SimulationStudy& study);

/// Who makes `study`'s output folder (its marker): the subcommand, the study name, a hash of
/// configuration_text and a hash of the study file's canonical path.
report::OutputOwner output_owner(const SimulationStudy& study);

/// Refuses (InputError "<study file>: robustness.samples = N: needs about ... GB ...") a campaign of
/// `dimensions` drawn parameters (`sobol_parameters` of them for Sobol indices) whose samples would
/// not fit in the memory this process may use (MemAvailable, RLIMIT_AS, RLIMIT_DATA, the cgroup's
/// memory.max), before it starts: the samples are kept until the statistics.
void check_campaign_memory(const SimulationStudy& study, int dimensions, std::size_t sobol_parameters);

/// Prints usage, the description and all options to stdout.
void print_study_help(const std::string& usage, const std::string& about,
                      const po::options_description& study_keys, const po::options_description& extra);

}  // namespace flgrip::cli
