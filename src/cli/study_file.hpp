#pragma once
// INI study files for `flgrip simulate` and `flgrip verify`. One table of keys serves the
// Boost.Program_options description (so `--plant.m1 0.008` overrides `[plant] m1 = 0.008`), the
// --help text with units and defaults, validation with file:line messages, and resolved.ini.
#include <boost/program_options.hpp>
#include <filesystem>
#include <string>

#include "sim/scenario.hpp"

namespace flgrip::cli {

namespace po = boost::program_options;

/// Trajectory keys as the user gives them (degrees), before the profile is built.
struct TrajectorySpec {
  std::string mode = "times";  ///< "times" (tf, ta) or "limits" (v_max, a_max)
  Vec2 q_start_deg{80.0, -30.0}, q_goal_deg{45.0, -45.0};
  double tf = 6.0, ta = 2.0;
  Vec2 v_max_deg_s = Vec2::Constant(kInf), a_max_deg_s2 = Vec2::Constant(kInf);
  Vec2 offset_deg = Vec2::Zero();
};

/// Gains as given: damping form (zeta, omega0; paper eq. 29) or direct (Kp, Kd).
struct GainSpec {
  std::string form = "damping";
  Vec2 zeta = Vec2::Constant(0.9815), omega0 = Vec2::Constant(9.3731);
  Vec2 kp = Vec2::Constant(9.3731 * 9.3731), kd = Vec2::Constant(2.0 * 0.9815 * 9.3731);
};

/// A fully resolved simulation study.
struct SimulationStudy {
  std::string name, description;
  std::string file;  ///< the study file as given on the command line
  TrajectorySpec trajectory;
  GainSpec gains;
  sim::Scenario scenario;
  sim::SimOptions sim;
  std::filesystem::path output_dir;
  bool plots = true;
};

/// The study keys (section.key) with defaults, units and help.
po::options_description simulation_study_options();

/// Loads `file`, with `overrides` (from the command line, parsed with simulation_study_options)
/// taking precedence. Throws InputError with a one-line message naming the file and line (or the
/// command-line option), the key, the value and the rule.
SimulationStudy load_simulation_study(const std::string& file, const po::variables_map& overrides);

/// The INI text that repeats the study: every key with its effective value.
std::string resolved_ini(const SimulationStudy& study);

}  // namespace flgrip::cli
