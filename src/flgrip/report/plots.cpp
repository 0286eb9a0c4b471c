#include "flgrip/report/plots.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <sstream>

#include "flgrip/core/error.hpp"
#include "flgrip/core/types.hpp"
#include "flgrip/core/user_file.hpp"

extern char** environ;

namespace flgrip::report {
namespace {

// Column numbers in trajectory.csv (1-based for gnuplot), from the header trajectory_csv writes.
int col(const std::string& name) { return static_cast<int>(csv_column(trajectory_csv_header(), name)); }
// Column `stem` of joint j (0-based), e.g. "q" and 0 -> q1.
int col(const char* stem, int j) {
  std::string name = stem;
  name += static_cast<char>('1' + j);
  return col(name);
}
int col_q(int j) { return col("q", j); }
int col_dq(int j) { return col("dq", j); }
int col_ddq(int j) { return col("ddq", j); }
int col_qd(int j) { return col("qd", j); }
int col_dqd(int j) { return col("dqd", j); }
int col_ddqd(int j) { return col("ddqd", j); }
int col_tau(int j) { return col("tau", j); }
int col_e(int j) { return col("e", j); }

std::string deg(int c) { return "(column(" + std::to_string(c) + ")*180/pi)"; }

}  // namespace

std::string gnuplot_quote(std::string_view text) {
  static constexpr const char* kReplacement = "\xEF\xBF\xBD";  // U+FFFD
  std::string out = "'";
  for (std::size_t i = 0; i < text.size();) {
    const std::size_t n = utf8_sequence_length(text, i);
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (n == 0) {
      out += kReplacement;
      ++i;
      continue;
    }
    if (n == 1) {
      if (c == '\'') out += "''";
      else if (c == '\t' || c == '\n' || c == '\r') out += ' ';
      else if (c < 0x20 || c == 0x7F) out += kReplacement;
      else out += static_cast<char>(c);
    } else if (n == 2 && c == 0xC2 && static_cast<unsigned char>(text[i + 1]) < 0xA0) {
      out += kReplacement;  // C1 control characters U+0080..U+009F
    } else {
      out.append(text.substr(i, n));
    }
    i += n;
  }
  return out + "'";
}

std::size_t csv_column(std::string_view header, std::string_view name) {
  std::size_t column = 1, begin = 0;
  for (;;) {
    const std::size_t end = std::min(header.find_first_of(",\n", begin), header.size());
    if (header.substr(begin, end - begin) == name) return column;
    if (end >= header.size() || header[end] == '\n') break;
    begin = end + 1;
    ++column;
  }
  FLGRIP_DEMAND(!"csv_column: the header lacks the named column");
  return 0;
}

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
    add_figure(gp, set, stem, title,
               "set ylabel " + gnuplot_quote(ylabel) + "\n" + extra + "plot " + body +
                   (extra.empty() ? "" : "\nunset xrange\nunset yrange"));
  };
  const auto pair_plot = [&](int c_des, int c_sim, bool in_deg) {
    const std::string d = in_deg ? deg(c_des) : "" + std::to_string(c_des);
    const std::string s = in_deg ? deg(c_sim) : "" + std::to_string(c_sim);
    return "data using " + std::to_string(col("t")) + ":" + d + " with lines lw 2 lc rgb '#1f77b4' title 'desired', " +
           "data using " + std::to_string(col("t")) + ":" + s + " with lines lw 2 dt 2 lc rgb '#d62728' title 'simulated'";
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
  const std::string quoted = gnuplot_quote(title);
  gp << "set terminal pngcairo size 900,540 font 'sans,11'" << text << "\nset output " << gnuplot_quote(stem + ".png")
     << "\nset title " << quoted << "\n" << body << "\n";
  gp << "set terminal svg size 900,540 font 'sans,11' dynamic" << text << "\nset output " << gnuplot_quote(stem + ".svg")
     << "\nset title " << quoted << "\n" << body << "\n";
}

void run_gnuplot_script(const OutputDir& dir, const std::string& script, PlotSet& set) {
  dir.write("plots.gp", script);
  // `gnuplot plots.gp` in the staging folder, exec'd without a shell: no path reaches a command line.
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  int rc = posix_spawn_file_actions_addchdir_np(&actions, dir.staging().c_str());
  if (rc == 0) rc = posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  if (rc == 0)  // relative to the staging folder: the chdir comes first
    rc = posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "gnuplot.log", O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (rc == 0) rc = posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  pid_t pid = -1;
  std::string arg0 = "gnuplot", arg1 = "plots.gp";
  char* argv[] = {arg0.data(), arg1.data(), nullptr};
  if (rc == 0) rc = posix_spawnp(&pid, "gnuplot", &actions, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc == ENOENT) {
    set.message = "gnuplot not found: figures skipped (plots.gp is written; install gnuplot-nox)";
    return;
  }
  if (rc != 0) {
    set.message = std::string("gnuplot could not be started: ") + std::strerror(rc);
    return;
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) {
      set.message = std::string("gnuplot: waitpid failed: ") + std::strerror(errno);
      return;
    }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    set.message = "gnuplot failed: see gnuplot.log";
    return;
  }
  std::error_code ec;
  std::filesystem::remove(dir.path("gnuplot.log"), ec);
  set.made = true;
}

}  // namespace flgrip::report
