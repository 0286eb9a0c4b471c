#pragma once
// gnuplot figures (PNG + SVG) of a simulation: paper Figures 4-11 plus torques.
#include <string>

#include "report/output_dir.hpp"
#include "report/simulation_report.hpp"

namespace flgrip::report {

/// Writes plots.gp next to trajectory.csv in `dir` and runs gnuplot on it. A missing or failing
/// gnuplot is reported in the result (made = false), never thrown.
PlotSet make_simulation_plots(const OutputDir& dir, const SimulationRun& run);

/// Writes `script` as plots.gp in `dir` and runs gnuplot there; sets set.made, or set.message
/// with the reason (gnuplot missing or failing). Never throws for gnuplot's sake.
void run_gnuplot_script(const OutputDir& dir, const std::string& script, PlotSet& set);

}  // namespace flgrip::report
