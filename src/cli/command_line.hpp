#pragma once
// Shared command-line parsing for subcommands that read a study file.
#include <boost/program_options.hpp>
#include <optional>
#include <string>
#include <vector>

namespace flgrip::cli {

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

/// Prints usage, the description and all options to stdout.
void print_study_help(const std::string& usage, const std::string& about,
                      const po::options_description& study_keys, const po::options_description& extra);

}  // namespace flgrip::cli
