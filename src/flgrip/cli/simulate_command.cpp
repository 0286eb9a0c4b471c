#include <cstdio>
#include <iostream>

#include "flgrip/cli/command_line.hpp"
#include "flgrip/cli/commands.hpp"
#include "flgrip/cli/study_file.hpp"
#include "flgrip/core/error.hpp"
#include "flgrip/report/flags.hpp"
#include "flgrip/report/html.hpp"
#include "flgrip/report/output_dir.hpp"
#include "flgrip/report/plots.hpp"
#include "flgrip/report/simulation_report.hpp"
#include "flgrip/sim/simulate.hpp"

namespace flgrip::cli {

int simulate_command(const std::vector<std::string>& args) {
  const po::options_description keys = simulation_study_options();
  const po::options_description extra("");
  const StudyCommandLine cl = parse_study_command_line(args, keys, extra);
  if (cl.help) {
    print_study_help("flgrip simulate STUDY.ini [--out DIR] [--section.key value ...]",
                     "Simulates the gripper tracking a trapezoidal move under the study's controller and writes\n"
                     "trajectory.csv, summary.json, resolved.ini, figures (PNG, SVG) and report.md to the output\n"
                     "directory, atomically. Angles in study files are in degrees, everything else in SI units.\n"
                     "Exit codes: 0 ok, 2 bad input (nothing written), 3 flagged: the simulation failed (result written,\n"
                     "flags in summary.json and on the report's first screen), 1 I/O failure.",
                     keys, extra);
    return kExitOk;
  }
  SimulationStudy study = load_simulation_study(cl.study_file, cl.overrides);
  if (cl.out_dir) study.output_dir = *cl.out_dir;
  report::OutputDir out(study.output_dir, output_owner(study));  // fails (exit 2) before any simulation work

  sim::TrajectoryLog log;
  sim::Simulator simulator(study.sim);
  const sim::SimSummary summary = simulator.run(study.scenario, &log);

  const report::SimulationRun run{study.name, study.file, study.scenario, study.sim, summary, log};
  out.write("trajectory.csv", report::trajectory_csv(log));
  out.write("resolved.ini", resolved_ini(study));
  report::PlotSet plots;
  if (study.plots) plots = report::make_simulation_plots(out, run);
  else plots.message = "output.plots = false";
  out.write("summary.json", report::summary_json(run, plots));
  report::write_reports(out, report::report_markdown(run, plots), "flgrip simulation: " + study.name);
  out.commit();

  const sim::Metrics& m = summary.metrics;
  std::printf("study %s: %s (%s, %lld steps, %.3g ms)\n", study.name.c_str(),
              std::string(sim::to_string(summary.status)).c_str(),
              std::string(sim::to_string(study.sim.integrator)).c_str(),
              static_cast<long long>(summary.solver.steps), summary.solver.wall_time * 1e3);
  std::printf("  max |e|   %.6g  %.6g rad\n  rms e     %.6g  %.6g rad\n  |e(t_end)| %.3g  %.3g rad\n"
              "  peak |tau| %.6g  %.6g N m\n",
              m.max_abs_error[0], m.max_abs_error[1], m.rms_error[0], m.rms_error[1], m.final_error[0],
              m.final_error[1], m.peak_abs_torque[0], m.peak_abs_torque[1]);
  if (!plots.made) std::printf("  note: %s\n", plots.message.c_str());
  const report::Flags flags = report::simulation_flags(run);
  std::printf("%s", report::flags_text(flags).c_str());
  std::printf("report: %s\n", (out.final_dir() / "report.md").string().c_str());
  return flags.empty() ? kExitOk : kExitNumerical;
}

}  // namespace flgrip::cli
