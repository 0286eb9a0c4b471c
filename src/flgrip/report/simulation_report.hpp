#pragma once
// Files of a `flgrip simulate` run: trajectory.csv, summary.json, report.md (plots in plots.hpp).
#include <string>
#include <vector>

#include "flgrip/report/flags.hpp"
#include "flgrip/report/output_dir.hpp"
#include "flgrip/sim/result.hpp"
#include "flgrip/sim/scenario.hpp"

namespace flgrip::report {

/// Everything a simulation report shows; references stay owned by the caller.
struct SimulationRun {
  std::string study_name;
  std::string study_file;
  const sim::Scenario& scenario;
  const sim::SimOptions& options;
  const sim::SimSummary& summary;
  const sim::TrajectoryLog& log;
};

/// Figures made for a report (file names relative to the output directory).
struct PlotSet {
  bool made = false;
  std::string message;  ///< why not, when made == false
  struct Figure {
    std::string stem, title;
  };
  std::vector<Figure> figures;  ///< each as <stem>.png and <stem>.svg
};

/// The header line of trajectory_csv (no newline): the one place its columns are named.
const char* trajectory_csv_header();
/// sim::simulation_findings of the run (simulation_failed: it did not reach t_end), as flags of `stage`.
Flags simulation_flags(const SimulationRun& run, const std::string& stage = "simulate");

/// CSV with header t,q1,q2,dq1,dq2,ddq1,ddq2,qd1,qd2,dqd1,dqd2,ddqd1,ddqd2,tau1,tau2,e1,e2 (SI, rad).
std::string trajectory_csv(const sim::TrajectoryLog& log);
/// summary.json: flags (simulation_flags), status, metrics (2-element arrays, joint 1 then joint 2; NaN as null), solver,
/// trajectory, controller, paper checks.
std::string summary_json(const SimulationRun& run, const PlotSet& plots);
/// report.md: the flags first, then the key numbers and the figures.
std::string report_markdown(const SimulationRun& run, const PlotSet& plots);

}  // namespace flgrip::report
