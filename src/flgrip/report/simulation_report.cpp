#include "flgrip/report/simulation_report.hpp"

#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>

#include "flgrip/core/error.hpp"
#include "flgrip/core/version.hpp"
#include "flgrip/report/format.hpp"
#include "flgrip/model/dynamics.hpp"
#include "flgrip/sim/findings.hpp"

namespace flgrip::report {
namespace {

using nlohmann::json;

json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
json pair(const Vec2& v) { return json::array({number(v[0]), number(v[1])}); }

void append_row(std::string& out, double t, std::initializer_list<Vec2> cols) {
  out += format_number(t);
  for (const Vec2& c : cols) {
    out += ',';
    out += format_number(c[0]);
    out += ',';
    out += format_number(c[1]);
  }
  out += '\n';
}

}  // namespace

const char* trajectory_csv_header() { return "t,q1,q2,dq1,dq2,ddq1,ddq2,qd1,qd2,dqd1,dqd2,ddqd1,ddqd2,tau1,tau2,e1,e2"; }
Flags simulation_flags(const SimulationRun& run, const std::string& stage) {
  return flags_of(stage, sim::simulation_findings(run.summary, run.options.t_end));
}

std::string trajectory_csv(const sim::TrajectoryLog& log) {
  std::string out = std::string(trajectory_csv_header()) + "\n";
  out.reserve(out.size() + log.rows.size() * 17 * 22);
  for (const sim::LogRow& r : log.rows)
    append_row(out, r.t, {r.q, r.dq, r.ddq, r.qd, r.dqd, r.ddqd, r.tau, r.e});
  return out;
}

std::string summary_json(const SimulationRun& run, const PlotSet& plots) {
  const sim::SimSummary& s = run.summary;
  const sim::Metrics& m = s.metrics;
  const trajectory::Trajectory& ref = run.scenario.reference;
  const control::ControllerOptions& c = run.scenario.controller;
  json phases = json::object();
  for (int k = 0; k < trajectory::kNumPhases; ++k)
    phases[std::string(trajectory::to_string(static_cast<trajectory::Phase>(k)))] = pair(m.max_abs_error_phase[k]);
  const model::Model plant(run.scenario.plant);
  json trajectory_json;
  Vec2 predicted = Vec2::Constant(std::nan(""));
  if (ref.is_trapezoid()) {
    const Vec2 qdd(ref.joint(0).qdd_max(), ref.joint(1).qdd_max());
    // qdd_max / Kp: the error the exactly linearized loop settles to while accelerating.
    predicted = Vec2(std::abs(qdd[0]) / c.gains.kp[0], std::abs(qdd[1]) / c.gains.kp[1]);
    trajectory_json = {{"kind", "trapezoid"},
                       {"tf", ref.Tf()},
                       {"ta", ref.Ta()},
                       {"triangular", ref.joint(0).is_triangular()},
                       {"q_start", pair(Vec2(ref.joint(0).q_start(), ref.joint(1).q_start()))},
                       {"q_goal", pair(Vec2(ref.joint(0).q_goal(), ref.joint(1).q_goal()))},
                       {"qdd_max", pair(qdd)},
                       {"qd_max", pair(Vec2(ref.joint(0).qd_max(), ref.joint(1).qd_max()))},
                       {"tip_start", pair(plant.tip_position(Vec2(ref.joint(0).q_start(), ref.joint(1).q_start())))},
                       {"tip_goal", pair(plant.tip_position(Vec2(ref.joint(0).q_goal(), ref.joint(1).q_goal())))}};
  } else {
    const trajectory::FourierTrajectory& f = ref.fourier();
    trajectory_json = {{"kind", "fourier"},
                       {"base_frequency", f.base_frequency()},
                       {"harmonics", f.harmonics()},
                       {"q_start", pair(f.q0())}};
  }
  json j = {
      {"flgrip_version", std::string(version())},
      {"study", run.study_name},
      {"study_file", run.study_file},
      {"flags", flags_json(simulation_flags(run))},
      {"status", std::string(sim::to_string(s.status))},
      {"message", s.message},
      {"t_reached", s.t_reached},
      {"units", {{"angle", "rad"}, {"torque", "N m"}, {"time", "s"}}},
      {"metrics",
       {{"max_abs_error", pair(m.max_abs_error)},
        {"rms_error", pair(m.rms_error)},
        {"error_at_tf", pair(m.error_at_tf)},
        {"final_error", pair(m.final_error)},
        {"max_abs_error_by_phase", phases},
        {"peak_abs_torque", pair(m.peak_abs_torque)},
        {"saturated_fraction", pair(m.saturated_fraction)}}},
      {"solver",
       {{"integrator", std::string(sim::to_string(run.options.integrator))},
        {"rtol", run.options.rtol},
        {"atol", run.options.atol},
        {"steps", s.solver.steps},
        {"rhs_evaluations", s.solver.rhs_evaluations},
        {"segments", s.solver.segments},
        {"wall_time_s", s.solver.wall_time}}},
      {"trajectory", trajectory_json},
      {"controller",
       {{"law", std::string(control::to_string(c.law))},
        {"kp", pair(c.gains.kp)},
        {"kd", pair(c.gains.kd)},
        {"ki", pair(c.gains.ki)},
        {"tau_max", pair(c.tau_max)},
        {"sample_period", c.digital.sample_period},
        {"model_equals_plant", c.model == run.scenario.plant}}},
      {"predicted_acceleration_error", pair(predicted)},
      {"plots", {{"made", plots.made}, {"message", plots.message}}},
  };
  return j.dump(2) + "\n";
}

std::string report_markdown(const SimulationRun& run, const PlotSet& plots) {
  const sim::SimSummary& s = run.summary;
  const sim::Metrics& m = s.metrics;
  const trajectory::Trajectory& ref = run.scenario.reference;
  const control::ControllerOptions& c = run.scenario.controller;
  const model::Model plant(run.scenario.plant);
  std::ostringstream md;
  md << "# Simulation report: " << run.study_name << "\n\n" << flags_markdown(simulation_flags(run));
  md << "Study file `" << run.study_file << "`, flgrip " << version() << ". The configuration that "
     << "repeats this run is `resolved.ini` (`flgrip simulate resolved.ini`).\n\n";
  if (!s.ok()) md << "**The simulation failed: " << sim::to_string(s.status) << ": " << s.message << ".** "
                  << "The numbers below cover [0, " << fmt(s.t_reached) << "] s.\n\n";
  const double e1 = m.max_abs_error[0];
  md << "**Headline.** With the " << control::to_string(c.law) << " controller the largest tracking errors are "
     << fmt(e1 * 1e3, "%.4g") << " mrad (" << fmt(rad_to_deg(e1), "%.3g") << " deg) on link 1 and "
     << fmt(m.max_abs_error[1] * 1e3, "%.4g") << " mrad (" << fmt(rad_to_deg(m.max_abs_error[1]), "%.3g")
     << " deg) on link 2; at t = " << fmt(run.options.t_end) << " s they are " << fmt(m.final_error[0] * 1e3, "%.3g")
     << " and " << fmt(m.final_error[1] * 1e3, "%.3g") << " mrad.";
  if (!(c.model == run.scenario.plant)) md << " The controller's model differs from the plant.";
  md << "\n\n";
  md << "| metric | joint 1 | joint 2 | unit |\n|---|---|---|---|\n";
  const auto row = [&](const char* name, const Vec2& v, double scale, const char* unit, const char* f = "%.6g") {
    md << "| " << name << " | " << fmt(v[0] * scale, f) << " | " << fmt(v[1] * scale, f) << " | " << unit << " |\n";
  };
  row("max abs error", m.max_abs_error, 1e3, "mrad");
  row("RMS error", m.rms_error, 1e3, "mrad");
  row("abs error at Tf", m.error_at_tf, 1e3, "mrad");
  row("abs error at t_end", m.final_error, 1e3, "mrad");
  for (int k = 0; k < trajectory::kNumPhases; ++k) {
    const std::string name = "max abs error, " + std::string(trajectory::to_string(static_cast<trajectory::Phase>(k)));
    row(name.c_str(), m.max_abs_error_phase[k], 1e3, "mrad");
  }
  row("peak abs torque", m.peak_abs_torque, 1e3, "mN m");
  row("time saturated", m.saturated_fraction, 100.0, "%", "%.3g");
  if (ref.is_trapezoid()) {
    const Vec2 qdd(ref.joint(0).qdd_max(), ref.joint(1).qdd_max());
    row("trajectory qdd_max (eq. 18)", qdd, 1.0, "rad/s^2");
    row("predicted accel. error qdd_max/Kp", Vec2(std::abs(qdd[0]) / c.gains.kp[0], std::abs(qdd[1]) / c.gains.kp[1]),
        1e3, "mrad");
  }
  md << "\n";
  if (ref.is_trapezoid()) {
    const Vec2 tip0 = plant.tip_position(Vec2(ref.joint(0).q_start(), ref.joint(1).q_start()));
    const Vec2 tip1 = plant.tip_position(Vec2(ref.joint(0).q_goal(), ref.joint(1).q_goal()));
    md << "Move: Tf = " << fmt(ref.Tf()) << " s, Ta = " << fmt(ref.Ta()) << " s"
       << (ref.joint(0).is_triangular() ? " (triangular profile)" : "") << "; tip from (" << fmt(tip0[0]) << ", "
       << fmt(tip0[1]) << ") m to (" << fmt(tip1[0]) << ", " << fmt(tip1[1]) << ") m.";
  } else {
    md << "Excitation: Fourier series with " << ref.fourier().harmonics() << " harmonics of "
       << fmt(ref.fourier().base_frequency()) << " Hz.";
  }
  md << " Gains Kp = (" << fmt(c.gains.kp[0], "%.6g") << ", " << fmt(c.gains.kp[1], "%.6g") << ") 1/s^2, Kd = ("
     << fmt(c.gains.kd[0], "%.6g") << ", " << fmt(c.gains.kd[1], "%.6g") << ") 1/s.\n\n";
  md << "Solver: " << sim::to_string(run.options.integrator) << ", rtol " << fmt(run.options.rtol) << ", atol "
     << fmt(run.options.atol) << "; " << s.solver.steps << " steps, " << s.solver.rhs_evaluations
     << " right-hand-side evaluations, " << s.solver.segments << " segments between breakpoints, "
     << fmt(s.solver.wall_time * 1e3, "%.3g") << " ms.\n\n";
  md << "Files: `trajectory.csv` (every " << fmt(run.options.output_dt) << " s, SI units), `summary.json`, "
     << "`resolved.ini`" << (plots.made ? ", figures as PNG and SVG (`plots.gp` redraws them)" : "") << ".\n\n";
  if (!plots.made) md << "Figures: not made (" << plots.message << ").\n\n";
  else
    for (const PlotSet::Figure& f : plots.figures)
      md << "## " << f.title << "\n\n![" << f.title << "](" << f.stem << ".png)\n\n";
  return md.str();
}

}  // namespace flgrip::report
