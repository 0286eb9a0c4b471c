#include "cli/command_line.hpp"

#include <iostream>

#include "core/error.hpp"

namespace flgrip::cli {

namespace {
po::options_description generic_options() {
  po::options_description d("Options");
  d.add_options()("help,h", "show this help and exit")(
      "out", po::value<std::string>()->value_name("DIR"),
      "output directory (default: [output] dir, else results/<study name>)");
  return d;
}
}  // namespace

StudyCommandLine parse_study_command_line(const std::vector<std::string>& args,
                                          const po::options_description& study_keys,
                                          const po::options_description& extra) {
  po::options_description all;
  all.add(generic_options()).add(extra).add(study_keys);
  all.add_options()("study", po::value<std::string>(), "study file");
  po::positional_options_description positional;
  positional.add("study", 1);
  StudyCommandLine cl;
  try {
    po::store(po::command_line_parser(args).options(all).positional(positional).run(), cl.overrides);
  } catch (const po::error& e) {
    throw InputError(std::string("command line: ") + e.what());
  }
  cl.help = cl.overrides.count("help") > 0;
  if (cl.overrides.count("study")) cl.study_file = cl.overrides["study"].as<std::string>();
  if (cl.overrides.count("out")) cl.out_dir = cl.overrides["out"].as<std::string>();
  if (!cl.help && cl.study_file.empty()) throw InputError("command line: missing STUDY.ini (see --help)");
  return cl;
}

void print_study_help(const std::string& usage, const std::string& about,
                      const po::options_description& study_keys, const po::options_description& extra) {
  std::cout << "Usage: " << usage << "\n\n" << about << "\n\n" << generic_options();
  if (!extra.options().empty()) std::cout << "\n" << extra;
  std::cout << "\n" << study_keys << "\n";
}

}  // namespace flgrip::cli
