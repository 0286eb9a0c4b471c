#include "flgrip/sim/simulate.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>

#include "flgrip/core/error.hpp"
#include "flgrip/sim/closed_loop.hpp"
#include "flgrip/sim/steppers.hpp"

namespace flgrip::sim {

std::string_view to_string(Status status) { return enum_name(kStatusNames, status); }

std::string_view to_string(Integrator integrator) { return enum_name(kIntegratorNames, integrator); }

Integrator parse_integrator(std::string_view text, std::string_view where) {
  return parse_enum(kIntegratorNames, text, where, "integrator");
}

void Scenario::validate() const {
  plant.validate("plant");
  controller.validate("controller");
  require(all_finite(initial_offset), "trajectory", "initial offset",
          std::isfinite(initial_offset[0]) ? initial_offset[1] : initial_offset[0],
          "must be finite");
}

void SimOptions::validate(std::string_view where) const {
  require(std::isfinite(t_end) && t_end > 0.0, where, "t_end", t_end, "must be a finite number > 0 s");
  require(std::isfinite(rtol) && rtol >= 1e-14 && rtol <= 1e-2, where, "rtol", rtol,
          "must be in [1e-14, 1e-2]");
  require(std::isfinite(atol) && atol > 0.0 && atol <= 1e-2, where, "atol", atol,
          "must be in (0, 1e-2]");
  require(std::isfinite(output_dt) && output_dt >= 0.0, where, "output_dt", output_dt,
          "must be a finite number >= 0 s (0 = no trajectory output)");
  require(output_dt == 0.0 || t_end / output_dt <= 1e7, where, "output_dt", output_dt,
          "gives more than 1e7 rows; use a larger output_dt");
  require(max_steps > 0, where, "max_steps", static_cast<double>(max_steps), "must be > 0");
}

namespace {

using trajectory::Phase;

bool same_instant(double a, double b) {
  return std::abs(a - b) <= 8.0 * std::numeric_limits<double>::epsilon() * std::max(1.0, std::abs(b));
}

// Largest |p| at interior critical points of the cubic Hermite interpolant through (0, y0, d0)
// and (h, y1, d1); call only when d0 and d1 have opposite signs (an extremum lies inside).
double hermite_peak(double h, double y0, double d0, double y1, double d1) {
  const double b = h * d0, c = 3.0 * (y1 - y0) - h * (2.0 * d0 + d1),
               d = 2.0 * (y0 - y1) + h * (d0 + d1);
  const auto p = [&](double s) { return std::abs(y0 + s * (b + s * (c + s * d))); };
  double best = 0.0;
  // p'(s) = b + 2 c s + 3 d s^2
  if (std::abs(d) < 1e-14 * (std::abs(b) + std::abs(c))) {
    if (c != 0.0) {
      const double s = -b / (2.0 * c);
      if (s > 0.0 && s < 1.0) best = p(s);
    }
    return best;
  }
  const double disc = c * c - 3.0 * d * b;
  if (disc < 0.0) return best;
  const double sq = std::sqrt(disc);
  // Stable roots of 3 d s^2 + 2 c s + b = 0.
  const double qq = -(c + std::copysign(sq, c));
  const double roots[2] = {qq / (3.0 * d), qq != 0.0 ? b / qq : -1.0};
  for (double s : roots)
    if (s > 0.0 && s < 1.0) best = std::max(best, p(s));
  return best;
}

// |vertex| of the parabola through three samples whose middle one is a local extremum of |y|.
double parabola_peak(double t0, double y0, double t1, double y1, double t2, double y2) {
  const double u0 = t0 - t1, u2 = t2 - t1, v0 = y0 - y1, v2 = y2 - y1;
  if (u0 >= 0.0 || u2 <= 0.0) return std::abs(y1);
  const double alpha = (v2 / u2 - v0 / u0) / (u2 - u0);
  if (alpha == 0.0) return std::abs(y1);
  const double beta = v0 / u0 - alpha * u0;
  const double u = -beta / (2.0 * alpha);
  if (u < u0 || u > u2) return std::abs(y1);
  return std::max(std::abs(y1), std::abs(y1 - beta * beta / (4.0 * alpha)));
}

// Streaming metric accumulators over step ends within segments.
class MetricsAccumulator {
 public:
  void begin_segment(Phase phase, double t, const State& x, const control::Command& c, bool held) {
    phase_ = static_cast<int>(phase);
    held_ = held;
    n_hist_ = 0;
    t_prev_ = t;
    x_prev_ = x;
    add_point(t, x, c);
  }

  void on_step(double t, const State& x, const control::Command& c) {
    const double h = t - t_prev_;
    for (int i = 0; i < 2; ++i) {
      const double d0 = x_prev_[2 + i], d1 = x[2 + i];
      if (d0 * d1 < 0.0) update_error(i, hermite_peak(h, x_prev_[i], d0, x[i], d1));
      const bool s0 = saturated_[i], s1 = c.tau[i] != c.tau_unsat[i];
      saturated_time_[i] += held_ ? (s1 ? h : 0.0) : 0.5 * h * (double(s0) + double(s1));
    }
    t_prev_ = t;
    x_prev_ = x;
    add_point(t, x, c);
  }

  void finish(Metrics& m, double t_end, const State& x_end) const {
    m.max_abs_error = max_error_;
    m.max_abs_error_phase = max_error_phase_;
    m.peak_abs_torque = peak_tau_;
    for (int i = 0; i < 2; ++i) {
      m.final_error[i] = std::abs(x_end[i]);
      m.rms_error[i] = std::sqrt(std::max(0.0, x_end[6 + i]) / t_end);
      m.ise[i] = std::max(0.0, x_end[6 + i]);
      m.saturated_fraction[i] = saturated_time_[i] / t_end;
    }
  }

 private:
  void update_error(int i, double v) {
    max_error_[i] = std::max(max_error_[i], v);
    max_error_phase_[phase_][i] = std::max(max_error_phase_[phase_][i], v);
  }
  void add_point(double t, const State& x, const control::Command& c) {
    for (int i = 0; i < 2; ++i) {
      update_error(i, std::abs(x[i]));
      peak_tau_[i] = std::max(peak_tau_[i], std::abs(c.tau[i]));
      saturated_[i] = c.tau[i] != c.tau_unsat[i];
    }
    // Three-point parabola refinement of the torque peak inside a continuous segment.
    hist_t_[0] = hist_t_[1];
    hist_t_[1] = hist_t_[2];
    hist_t_[2] = t;
    for (int i = 0; i < 2; ++i) {
      hist_tau_[i][0] = hist_tau_[i][1];
      hist_tau_[i][1] = hist_tau_[i][2];
      hist_tau_[i][2] = c.tau[i];
    }
    if (++n_hist_ >= 3 && !held_) {
      for (int i = 0; i < 2; ++i) {
        const double* y = hist_tau_[i];
        const double a0 = std::abs(y[0]), a1 = std::abs(y[1]), a2 = std::abs(y[2]);
        if (a1 >= a0 && a1 >= a2 && (a1 > a0 || a1 > a2))
          peak_tau_[i] = std::max(peak_tau_[i],
                                  parabola_peak(hist_t_[0], y[0], hist_t_[1], y[1], hist_t_[2], y[2]));
      }
    }
  }

  int phase_ = 0;
  bool held_ = false;
  int n_hist_ = 0;
  double t_prev_ = 0.0;
  State x_prev_{};
  Vec2 max_error_ = Vec2::Zero(), peak_tau_ = Vec2::Zero();
  std::array<Vec2, trajectory::kNumPhases> max_error_phase_{Vec2::Zero(), Vec2::Zero(),
                                                           Vec2::Zero(), Vec2::Zero()};
  bool saturated_[2] = {false, false};
  double saturated_time_[2] = {0.0, 0.0};
  double hist_t_[3] = {0, 0, 0};
  double hist_tau_[2][3] = {{0, 0, 0}, {0, 0, 0}};
};

LogRow make_row(double t, const Signals& s) {
  return {t, s.q, s.dq, s.ddq, s.ref.q, s.ref.dq, s.ref.ddq, s.command.tau, s.e};
}

bool diverged(const State& x) {
  for (double v : x)
    if (!std::isfinite(v)) return true;
  return std::abs(x[0]) > 1e3 || std::abs(x[1]) > 1e3 || std::abs(x[2]) > 1e6 ||
         std::abs(x[3]) > 1e6;
}

}  // namespace

Simulator::Simulator(const SimOptions& options) : options_(options) {
  switch (options.integrator) {
    case Integrator::rkf78: stepper_ = make_rkf78_stepper(options); break;
    case Integrator::dopri5: stepper_ = make_dopri5_stepper(options); break;
    case Integrator::cvodes: stepper_ = make_cvodes_stepper(options); break;
  }
}
Simulator::~Simulator() = default;
Simulator::Simulator(Simulator&&) noexcept = default;
Simulator& Simulator::operator=(Simulator&&) noexcept = default;

SimSummary Simulator::run(const Scenario& scenario, TrajectoryLog* log) {
  const auto wall_start = std::chrono::steady_clock::now();
  const SimOptions& o = options_;
  const model::Model plant(scenario.plant);
  const control::Controller controller(scenario.controller);
  const trajectory::Trajectory& reference = scenario.reference;
  ClosedLoop system(plant, controller, reference);
  stepper_->bind(system);

  const control::DigitalOptions& digital = scenario.controller.digital;
  const bool is_digital = digital.enabled() && scenario.controller.law != control::ControlLaw::none;
  control::DigitalState digital_state;
  control::Command held;

  // Breakpoints of the reference in (0, t_end), ascending.
  const trajectory::Trajectory::Breakpoints all_breaks = reference.breakpoints();
  double phase_breaks[3];
  int n_breaks = 0;
  for (int k = 0; k < all_breaks.count; ++k)
    if (all_breaks.times[k] < o.t_end) phase_breaks[n_breaks++] = all_breaks.times[k];

  const bool logging = log != nullptr && o.output_dt > 0.0;
  std::int64_t next_row = 0;
  if (logging) {
    log->rows.clear();
    log->rows.reserve(static_cast<std::size_t>(o.t_end / o.output_dt) + 2);
    log->samples.clear();
    if (is_digital) log->samples.reserve(static_cast<std::size_t>(o.t_end / digital.sample_period) + 2);
  }

  SimSummary summary;
  MetricsAccumulator metrics;
  // Peak |dq_j| = |dq_d - de| at the segment starts and step ends.
  Vec2 peak_velocity = Vec2::Zero();
  const auto update_peak_velocity = [&peak_velocity](const Vec2& dq_d, const State& xs) {
    for (int j = 0; j < 2; ++j) peak_velocity[j] = std::max(peak_velocity[j], std::abs(dq_d[j] - xs[2 + j]));
  };
  State x{};
  {
    const trajectory::Reference r0 = reference.at(0.0);
    const Vec2 q0 = r0.q + scenario.initial_offset;
    x[0] = r0.q[0] - q0[0];
    x[1] = r0.q[1] - q0[1];
    x[2] = r0.dq[0];
    x[3] = r0.dq[1];
  }
  double t = 0.0;
  std::uint64_t next_sample = 0;
  std::string reason;
  State x_row;

  while (t < o.t_end && summary.ok()) {
    // The segment [t, t_b): up to the next phase change, sample instant or t_end.
    double t_b = o.t_end;
    for (int k = 0; k < n_breaks; ++k)
      if (phase_breaks[k] > t && !same_instant(t, phase_breaks[k])) {
        t_b = std::min(t_b, phase_breaks[k]);
        break;
      }
    const bool sample_due =
        is_digital && same_instant(t, static_cast<double>(next_sample) * digital.sample_period);
    if (is_digital)
      t_b = std::min(t_b, static_cast<double>(next_sample + (sample_due ? 1 : 0)) * digital.sample_period);
    // The segment's phase is read at its midpoint: a segment start that rounds to just below a
    // phase break (k Ts for a sample instant) must not take the previous phase's formula.
    const Phase phase = reference.phase_at(0.5 * (t + t_b));
    if (sample_due) {
      // Measure, compute and hold (zero-order hold) at the sample instant.
      system.begin_segment(phase, nullptr);
      const Signals s = system.signals(x, t);
      held = controller.sample(digital_state, next_sample, s.q, s.dq, s.ref);
      if (logging)
        log->samples.push_back({static_cast<double>(next_sample) * digital.sample_period, digital_state.q_meas,
                                digital_state.computed.tau, held.tau});
      ++next_sample;
    }
    system.begin_segment(phase, is_digital ? &held : nullptr);
    stepper_->restart(t, x);
    ++summary.solver.segments;
    metrics.begin_segment(phase, t, x, system.command_at(x, t), is_digital);
    update_peak_velocity(reference.at(t, phase).dq, x);

    double t_prev = t;
    while (true) {
      // Rows on the grid in [t_prev, t] of this segment (a row at t_b belongs to the next).
      if (logging) {
        for (;;) {
          const double tr = static_cast<double>(next_row) * o.output_dt;
          if (tr > stepper_->time() || tr >= t_b || tr > o.t_end) break;
          if (same_instant(tr, stepper_->time())) x_row = stepper_->state();
          else stepper_->interpolate(tr, x_row);
          log->rows.push_back(make_row(tr, system.signals(x_row, tr)));
          ++next_row;
        }
      }
      if (stepper_->time() >= t_b) break;
      if (!stepper_->step(t_b, reason)) {
        summary.status = Status::integrator_failure;
        summary.message = reason + " at t = " + format_number(stepper_->time()) + " s";
        break;
      }
      ++summary.solver.steps;
      const double tn = stepper_->time();
      const State& xn = stepper_->state();
      if (diverged(xn)) {
        summary.status = Status::diverged;
        summary.message = "state diverged (non-finite or |e| > 1e3 rad) at t = " + format_number(tn) + " s";
        break;
      }
      if (summary.solver.steps > o.max_steps) {
        summary.status = Status::max_steps;
        summary.message = "more than max_steps = " + std::to_string(o.max_steps) + " steps by t = " +
                          format_number(tn) + " s";
        break;
      }
      metrics.on_step(tn, xn, system.command_at(xn, tn));
      update_peak_velocity(reference.at(tn, phase).dq, xn);
      t_prev = tn;
    }
    (void)t_prev;
    x = stepper_->state();
    t = stepper_->time();
    if (summary.ok() && reference.is_trapezoid() && reference.Tf() <= o.t_end && same_instant(t, reference.Tf()))
      summary.metrics.error_at_tf = Vec2(std::abs(x[0]), std::abs(x[1]));
  }

  summary.t_reached = t;
  metrics.finish(summary.metrics, std::max(t, 1e-300), x);
  summary.metrics.peak_abs_velocity = peak_velocity;
  if (logging && summary.ok()) {
    const double last = log->rows.empty() ? -1.0 : log->rows.back().t;
    if (!same_instant(last, o.t_end)) log->rows.push_back(make_row(o.t_end, system.signals(x, o.t_end)));
  }
  summary.solver.rhs_evaluations = stepper_->rhs_evaluations();
  summary.solver.wall_time =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return summary;
}

SimSummary simulate(const Scenario& scenario, const SimOptions& options, TrajectoryLog* log) {
  Simulator simulator(options);
  return simulator.run(scenario, log);
}

}  // namespace flgrip::sim
