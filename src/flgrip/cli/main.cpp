#include <cstdio>
#include <exception>
#include <iostream>

#include "flgrip/cli/commands.hpp"
#include "flgrip/core/error.hpp"
#include "flgrip/core/version.hpp"

namespace flgrip::cli {
namespace {

struct Subcommand {
  const char* name;
  const char* summary;
  int (*run)(const std::vector<std::string>&);
};

constexpr Subcommand kSubcommands[] = {
    {"simulate", "simulate a study's move and write trajectory, metrics, figures and a report", simulate_command},
    {"verify", "check the model and simulator against independent oracles on a study's parameters", verify_command},
    {"identify", "estimate link masses and lengths from measured or simulated data, with uncertainty", identify_command},
    {"robustness", "Monte-Carlo campaign of tracking degradation under parameter mismatch", robustness_command},
    {"tune", "tune the FL-PD gains and Ta with NLopt under torque limits, nominally or robustly", tune_command},
    {"study", "the whole loop: identify the gripper, tune nominally and robustly, Monte-Carlo the result", study_command},
};

void print_usage() {
  std::printf("flgrip %s: optimization and robustness studies of a two-link gripper under\n"
              "feedback-linearization control.\n\nUsage: flgrip <subcommand> STUDY.ini [options]\n"
              "       flgrip <subcommand> --help\n       flgrip --version\n\nSubcommands:\n",
              std::string(version()).c_str());
  for (const Subcommand& s : kSubcommands) std::printf("  %-10s %s\n", s.name, s.summary);
  std::printf("\nExit codes: 0 ok, 1 I/O failure, 2 bad input (nothing written), 3 flagged: the result ran but failed a\n"
              "check (written in full, its flags in summary.json and on the report's first screen), 130 interrupted\n"
              "(a partial result was written).\n");
}

}  // namespace

int run_main(const std::vector<std::string>& args) {
  if (args.empty() || args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
    print_usage();
    return args.empty() ? kExitBadInput : kExitOk;
  }
  if (args[0] == "--version") {
    std::printf("flgrip %s\n", std::string(version()).c_str());
    return kExitOk;
  }
  for (const Subcommand& s : kSubcommands) {
    if (args[0] != s.name) continue;
    const std::vector<std::string> rest(args.begin() + 1, args.end());
    try {
      return s.run(rest);
    } catch (const InputError& e) {
      std::fprintf(stderr, "flgrip %s: error: %s\n", s.name, e.what());
      return kExitBadInput;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "flgrip %s: failed: %s\n", s.name, e.what());
      return kExitIo;
    }
  }
  std::fprintf(stderr, "flgrip: error: unknown subcommand '%s' (flgrip --help lists them)\n", args[0].c_str());
  return kExitBadInput;
}

}  // namespace flgrip::cli
