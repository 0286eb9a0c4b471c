#pragma once
// gnuplot figures (PNG + SVG) of a simulation: paper Figures 4-11 plus torques.
#include <ostream>
#include <string>

#include "report/output_dir.hpp"
#include "report/simulation_report.hpp"

namespace flgrip::report {

/// Writes plots.gp next to trajectory.csv in `dir` and runs gnuplot on it. A missing or failing
/// gnuplot is reported in the result (made = false), never thrown.
PlotSet make_simulation_plots(const OutputDir& dir, const SimulationRun& run);

/// Appends to `gp` the commands that draw one figure as <stem>.png and <stem>.svg (900 x 540) with
/// `title` and the gnuplot commands `body`, and lists it in `set`. `enhanced` = false draws text
/// literally (no '_' subscripts).
void add_figure(std::ostream& gp, PlotSet& set, const std::string& stem, const std::string& title,
                const std::string& body, bool enhanced = true);

/// Writes `script` as plots.gp in `dir` and runs gnuplot there; sets set.made, or set.message
/// with the reason (gnuplot missing or failing). Never throws for gnuplot's sake.
void run_gnuplot_script(const OutputDir& dir, const std::string& script, PlotSet& set);

}  // namespace flgrip::report
