#include <cstdio>
#include <iostream>

#include "flgrip/cli/command_line.hpp"
#include "flgrip/cli/commands.hpp"
#include "flgrip/cli/study_file.hpp"
#include "flgrip/core/error.hpp"
#include "flgrip/sim/verify.hpp"

namespace flgrip::cli {

int verify_command(const std::vector<std::string>& args) {
  const po::options_description keys = simulation_study_options();
  po::options_description extra("Verify options");
  extra.add_options()("states", po::value<int>()->value_name("N")->default_value(1000),
                      "random states per algebraic check")(
      "seed", po::value<unsigned long long>()->value_name("S")->default_value(20261213ULL),
      "seed of the random states");
  const StudyCommandLine cl = parse_study_command_line(args, keys, extra);
  if (cl.help) {
    print_study_help("flgrip verify STUDY.ini [--states N] [--seed S] [--section.key value ...]",
                     "Checks the model of the study's plant against independent computations and conservation\n"
                     "laws (symmetry and definiteness of M, skew symmetry of dM/dt - 2C, inverse vs forward\n"
                     "dynamics, regressor vs inverse dynamics, energy at zero torque) and the closed loop against\n"
                     "its closed form, and prints a table. Exit code 0 when every check passes, 3 otherwise.",
                     keys, extra);
    return kExitOk;
  }
  const SimulationStudy study = load_simulation_study(cl.study_file, cl.overrides);
  sim::VerifyOptions options;
  options.random_states = cl.overrides["states"].as<int>();
  options.seed = cl.overrides["seed"].as<unsigned long long>();
  if (options.random_states < 1) throw InputError("command line: --states = " + std::to_string(options.random_states) + ": must be >= 1");
  const std::vector<sim::CheckResult> checks = sim::verify_model(study.scenario, options);
  std::printf("flgrip verify: study %s, %d random states per check, seed %llu\n\n", study.name.c_str(),
              options.random_states, static_cast<unsigned long long>(options.seed));
  std::printf("%-24s %-12s %-10s %-6s %s\n", "check", "residual", "tolerance", "result", "oracle");
  int failed = 0;
  for (const sim::CheckResult& c : checks) {
    std::printf("%-24s %-12.3e %-10.1e %-6s %s\n", c.name.c_str(), c.residual, c.tolerance,
                c.passed ? "pass" : "FAIL", c.what.c_str());
    failed += c.passed ? 0 : 1;
  }
  std::printf("\n%zu passed, %d failed\n", checks.size() - failed, failed);
  return failed == 0 ? kExitOk : kExitNumerical;
}

}  // namespace flgrip::cli
