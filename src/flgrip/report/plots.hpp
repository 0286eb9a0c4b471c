#pragma once
// gnuplot figures (PNG + SVG) of a simulation: paper Figures 4-11 plus torques.
#include <cstddef>
#include <ostream>
#include <string>
#include <string_view>

#include "flgrip/report/output_dir.hpp"
#include "flgrip/report/simulation_report.hpp"

namespace flgrip::report {

/// Writes plots.gp next to trajectory.csv in `dir` and runs gnuplot on it. A missing or failing
/// gnuplot is reported in the result (made = false), never thrown.
PlotSet make_simulation_plots(const OutputDir& dir, const SimulationRun& run);

/// `text` as a gnuplot single-quoted string literal, the one way any user- or path-derived text
/// enters a gnuplot script: ' is doubled, control characters (C0, DEL, C1) become U+FFFD (tab,
/// CR and newline a space) and bytes that are not valid UTF-8 become U+FFFD. gnuplot performs no
/// backquote command substitution, no @macro expansion and no backslash escapes inside single
/// quotes (docs/architecture.md); draw such text with `noenhanced` to print it literally.
std::string gnuplot_quote(std::string_view text);

/// The 1-based (gnuplot) column of `name` in the CSV header line `header` (the first line of a
/// file this module writes); a name that is not there is a programming error (aborts).
std::size_t csv_column(std::string_view header, std::string_view name);

/// Appends to `gp` the commands that draw one figure as <stem>.png and <stem>.svg (900 x 540) with
/// `title` (quoted here by gnuplot_quote) and the gnuplot commands `body`, and lists it in `set`. `enhanced` = false draws text
/// literally (no '_' subscripts).
void add_figure(std::ostream& gp, PlotSet& set, const std::string& stem, const std::string& title,
                const std::string& body, bool enhanced = true);

/// Writes `script` as plots.gp in `dir` and runs `gnuplot plots.gp` there (exec'd directly, no
/// shell; output in gnuplot.log, kept on failure); sets set.made, or set.message with the reason
/// (gnuplot not found on PATH, or failing). Never throws for gnuplot's sake.
void run_gnuplot_script(const OutputDir& dir, const std::string& script, PlotSet& set);

}  // namespace flgrip::report
