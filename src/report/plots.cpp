#include "report/plots.hpp"

#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "core/error.hpp"
#include "core/types.hpp"

namespace flgrip::report {
namespace {

struct Curve {
  std::string desired, simulated;  // gnuplot using-expressions on trajectory.csv columns
};

// Column numbers in trajectory.csv (1-based for gnuplot).
constexpr int kT = 1;
int col_q(int j) { return 2 + j; }
int col_dq(int j) { return 4 + j; }
int col_ddq(int j) { return 6 + j; }
int col_qd(int j) { return 8 + j; }
int col_dqd(int j) { return 10 + j; }
int col_ddqd(int j) { return 12 + j; }
int col_tau(int j) { return 14 + j; }
int col_e(int j) { return 16 + j; }

std::string deg(int c) { return "(column(" + std::to_string(c) + ")*180/pi)"; }

}  // namespace

PlotSet make_simulation_plots(const OutputDir& dir, const SimulationRun& run) {
  PlotSet set;
  std::ostringstream gp;
  gp << "# gnuplot script written by flgrip; rerun with: gnuplot plots.gp\n"
        "set datafile separator ','\n"
        "set key autotitle columnhead top right\n"
        "set grid\nset xlabel 't [s]'\n"
        "data = 'trajectory.csv'\n";
  const auto figure = [&](const std::string& stem, const std::string& title, const std::string& ylabel,
                          const std::string& body, const std::string& extra = "") {
    set.figures.push_back({stem, title});
    for (const char* term : {"png", "svg"}) {
      if (std::string(term) == "png")
        gp << "set terminal pngcairo size 900,540 font 'sans,11'\n";
      else
        gp << "set terminal svg size 900,540 font 'sans,11' dynamic\n";
      gp << "set output '" << stem << "." << term << "'\n"
         << "set title \"" << title << "\"\nset ylabel '" << ylabel << "'\n"
         << extra << "plot " << body << "\n" << (extra.empty() ? "" : "unset xrange\nunset yrange\n");
    }
  };
  const auto pair_plot = [&](int c_des, int c_sim, bool in_deg) {
    const std::string d = in_deg ? deg(c_des) : "" + std::to_string(c_des);
    const std::string s = in_deg ? deg(c_sim) : "" + std::to_string(c_sim);
    return "data using " + std::to_string(kT) + ":" + d + " with lines lw 2 lc rgb '#1f77b4' title 'desired', " +
           "data using " + std::to_string(kT) + ":" + s + " with lines lw 2 dt 2 lc rgb '#d62728' title 'simulated'";
  };
  // Detail window (paper Fig. 5): the arrival at the goal, tall enough to show the lag of q1.
  const trajectory::Trajectory& ref = run.scenario.reference;
  std::string detail_range;
  if (ref.is_trapezoid()) {
    const double Tf = ref.Tf(), Ta = ref.Ta();
    const double x0 = std::max(0.0, Tf - 0.25 * Ta), x1 = std::min(run.options.t_end, Tf + 0.5 * Ta);
    const double goal1 = rad_to_deg(ref.joint(0).q_goal());
    const double half = std::max(4.0 * rad_to_deg(run.summary.metrics.max_abs_error[0]), 1e-3);
    detail_range = "set xrange [" + format_number(x0) + ":" + format_number(x1) + "]\nset yrange [" +
                   format_number(goal1 - half) + ":" + format_number(goal1 + half) + "]\n";
  }
  for (int j = 0; j < 2; ++j) {
    const std::string n = std::to_string(j + 1);
    const std::string fig_pos = j == 0 ? "4" : "8", fig_vel = j == 0 ? "6" : "9", fig_acc = j == 0 ? "7" : "10";
    figure("position_link" + n, "Desired and simulated position, link " + n + " (paper Fig. " + fig_pos + ")",
           "q" + n + " [deg]", pair_plot(col_qd(j), col_q(j), true));
    if (j == 0 && !detail_range.empty())
      figure("position_link1_detail", "Detail of the position of link 1 near the end of the move (paper Fig. 5)",
             "q1 [deg]", pair_plot(col_qd(j), col_q(j), true), detail_range);
    figure("velocity_link" + n, "Desired and simulated velocity, link " + n + " (paper Fig. " + fig_vel + ")",
           "dq" + n + " [deg/s]", pair_plot(col_dqd(j), col_dq(j), true));
    figure("acceleration_link" + n,
           "Desired and simulated acceleration, link " + n + " (paper Fig. " + fig_acc + ")",
           "ddq" + n + " [deg/s^2]", pair_plot(col_ddqd(j), col_ddq(j), true));
  }
  figure("tracking_errors", "Position tracking errors e = q_d - q (paper Fig. 11)", "e [mrad]",
         "data using 1:(column(" + std::to_string(col_e(0)) + ")*1000) with lines lw 2 title 'e1', "
         "data using 1:(column(" + std::to_string(col_e(1)) + ")*1000) with lines lw 2 title 'e2'");
  figure("torques", "Applied joint torques", "tau [mN m]",
         "data using 1:(column(" + std::to_string(col_tau(0)) + ")*1000) with lines lw 2 title 'tau1', "
         "data using 1:(column(" + std::to_string(col_tau(1)) + ")*1000) with lines lw 2 title 'tau2'");
  run_gnuplot_script(dir, gp.str(), set);
  return set;
}

void add_figure(std::ostream& gp, PlotSet& set, const std::string& stem, const std::string& title,
                const std::string& body, bool enhanced) {
  set.figures.push_back({stem, title});
  const char* text = enhanced ? "" : " noenhanced";
  gp << "set terminal pngcairo size 900,540 font 'sans,11'" << text << "\nset output '" << stem << ".png'\nset title \""
     << title << "\"\n" << body << "\n";
  gp << "set terminal svg size 900,540 font 'sans,11' dynamic" << text << "\nset output '" << stem << ".svg'\nset title \""
     << title << "\"\n" << body << "\n";
}

void run_gnuplot_script(const OutputDir& dir, const std::string& script, PlotSet& set) {
  dir.write("plots.gp", script);
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0) {
    set.message = "gnuplot not found: figures skipped (plots.gp is written; install gnuplot-nox)";
    return;
  }
  const std::string cmd = "cd '" + dir.staging().string() + "' && gnuplot plots.gp > gnuplot.log 2>&1";
  if (std::system(cmd.c_str()) != 0) {
    set.message = "gnuplot failed: see gnuplot.log";
    return;
  }
  std::error_code ec;
  std::filesystem::remove(dir.path("gnuplot.log"), ec);
  set.made = true;
}

}  // namespace flgrip::report
