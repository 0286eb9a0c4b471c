// Speed and accuracy of the closed-loop simulator (docs/performance.md).
//
// Timed: one full simulation (paper case, 8 s) per iteration with a reused Simulator, or one
// closed-loop RHS evaluation. Accuracy counters come from one extra logged simulation outside the
// timed loop, compared with the closed-form error of the exactly linearized loop (docs/model.md,
// "Closed-form error"): the paper case has plant == controller model, so e_sim must equal it.
// The closed-form maxima and RMS are computed once per process.
//
// Run: build/flgrip_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "flgrip/control/controller.hpp"
#include "flgrip/core/error.hpp"
#include "flgrip/core/types.hpp"
#include "flgrip/model/dynamics.hpp"
#include "flgrip/sim/closed_loop.hpp"
#include "flgrip/sim/linear_error.hpp"
#include "flgrip/sim/simulate.hpp"
#include "flgrip/trajectory/trapezoid.hpp"

namespace {

using namespace flgrip;

/// The paper case: default Scenario (Table 1, eq. 28-29 gains, 80/-30 deg -> 45/-45 deg in 6 s).
sim::Scenario paper_case() { return sim::Scenario{}; }

/// Closed-form e(t) of joint i for the scenario's gains.
double closed_form_error(const sim::Scenario& sc, int i, double t) {
  return sim::linear_error(sc.reference.joint(i), sc.controller.gains.kp[i],
                           sc.controller.gains.kd[i], t);
}

/// max over [0, t_end] of |e_closed_form| for joint i: a 10 us grid, then golden-section
/// refinement in the grid cell pair around the best sample.
double closed_form_max(const sim::Scenario& sc, int i, double t_end) {
  const double dt = 1e-5;
  const auto n = static_cast<long>(std::ceil(t_end / dt));
  double best = 0.0, t_best = 0.0;
  for (long k = 0; k <= n; ++k) {
    const double t = std::min(t_end, static_cast<double>(k) * dt);
    const double v = std::abs(closed_form_error(sc, i, t));
    if (v > best) {
      best = v;
      t_best = t;
    }
  }
  double a = std::max(0.0, t_best - dt), b = std::min(t_end, t_best + dt);
  const double r = 0.5 * (std::sqrt(5.0) - 1.0);
  const auto f = [&](double t) { return std::abs(closed_form_error(sc, i, t)); };
  for (int it = 0; it < 60; ++it) {
    const double c = b - r * (b - a), d = a + r * (b - a);
    if (f(c) > f(d)) b = d;
    else a = c;
  }
  return std::max(best, f(0.5 * (a + b)));
}

/// Closed-form maxima and RMS of |e| over [0, t_end] for the paper case (computed once).
struct ClosedFormReference {
  Vec2 max_abs_error, rms_error;
};

/// Composite Simpson on each trajectory phase (e is smooth inside a phase, kinked at its ends).
double closed_form_rms(const sim::Scenario& sc, int i, double t_end) {
  const auto starts = sc.reference.trapezoid().phase_starts();
  double edges[6] = {0.0, starts[1], starts[2], starts[3], t_end, t_end};
  int n_edges = 0;
  for (double e : edges)
    if (e <= t_end && (n_edges == 0 || e > edges[n_edges - 1])) edges[n_edges++] = e;
  const auto f = [&](double t) {
    const double e = closed_form_error(sc, i, t);
    return e * e;
  };
  double integral = 0.0;
  for (int s = 0; s + 1 < n_edges; ++s) {
    const int n = 200000;  // even
    const double a = edges[s], h = (edges[s + 1] - a) / n;
    double acc = f(a) + f(edges[s + 1]);
    for (int k = 1; k < n; ++k) acc += (k % 2 != 0 ? 4.0 : 2.0) * f(a + k * h);
    integral += acc * h / 3.0;
  }
  return std::sqrt(integral / t_end);
}

const ClosedFormReference& paper_case_reference(double t_end) {
  static const ClosedFormReference ref = [&] {
    const sim::Scenario sc = paper_case();
    ClosedFormReference r;
    for (int i = 0; i < 2; ++i) {
      r.max_abs_error[i] = closed_form_max(sc, i, t_end);
      r.rms_error[i] = closed_form_rms(sc, i, t_end);
    }
    return r;
  }();
  return ref;
}

struct Accuracy {
  double max_state_error = 0.0;       ///< max over the 1 ms grid and joints of |e_sim - e_cf| [rad]
  double max_metric_rel_error = 0.0;  ///< max over joints of |max|e|_metrics / max|e|_cf - 1|
  double rms_rel_error = 0.0;         ///< max over joints of |rms_metrics / rms_cf - 1|
};

/// One logged simulation of the paper case on a 1 ms grid, compared with the closed form
/// (outside timed loops).
Accuracy measure_accuracy(const sim::Scenario& sc, sim::SimOptions options) {
  FLGRIP_DEMAND(options.t_end == sim::SimOptions{}.t_end);  // the cached reference is for 8 s
  options.output_dt = 1e-3;
  sim::TrajectoryLog log;
  const sim::SimSummary s = sim::simulate(sc, options, &log);
  Accuracy acc;
  if (!s.ok()) {
    acc.max_state_error = acc.max_metric_rel_error = acc.rms_rel_error = kInf;
    return acc;
  }
  for (const sim::LogRow& row : log.rows)
    for (int i = 0; i < 2; ++i)
      acc.max_state_error =
          std::max(acc.max_state_error, std::abs(row.e[i] - closed_form_error(sc, i, row.t)));
  const ClosedFormReference& ref = paper_case_reference(options.t_end);
  for (int i = 0; i < 2; ++i) {
    acc.max_metric_rel_error = std::max(
        acc.max_metric_rel_error, std::abs(s.metrics.max_abs_error[i] / ref.max_abs_error[i] - 1.0));
    acc.rms_rel_error =
        std::max(acc.rms_rel_error, std::abs(s.metrics.rms_error[i] / ref.rms_error[i] - 1.0));
  }
  return acc;
}

void set_solver_counters(benchmark::State& state, const sim::SimSummary& s) {
  state.counters["steps"] = static_cast<double>(s.solver.steps);
  state.counters["rhs_evals"] = static_cast<double>(s.solver.rhs_evaluations);
  state.counters["segments"] = static_cast<double>(s.solver.segments);
}

/// Times Simulator::run on `sc` and reports solver counters; accuracy counters when `accuracy`.
void run_simulation_benchmark(benchmark::State& state, const sim::Scenario& sc,
                              const sim::SimOptions& options, bool accuracy) {
  sim::Simulator simulator(options);
  sim::SimSummary summary = simulator.run(sc);  // warm-up and failure check
  if (!summary.ok()) {
    state.SkipWithError(("simulation failed: " + summary.message).c_str());
    return;
  }
  for (auto _ : state) {
    summary = simulator.run(sc);
    benchmark::DoNotOptimize(summary.metrics.max_abs_error.data());
    benchmark::ClobberMemory();
  }
  if (!summary.ok()) {
    state.SkipWithError(("simulation failed: " + summary.message).c_str());
    return;
  }
  set_solver_counters(state, summary);
  state.counters["max_abs_e1_rad"] = summary.metrics.max_abs_error[0];
  if (accuracy) {
    const Accuracy acc = measure_accuracy(sc, options);
    state.counters["state_err_rad"] = acc.max_state_error;
    state.counters["max_metric_rel_err"] = acc.max_metric_rel_error;
    state.counters["rms_rel_err"] = acc.rms_rel_error;
  }
}

// ---- paper case -------------------------------------------------------------------------------

void BM_PaperCase_Dopri5(benchmark::State& state) {
  sim::SimOptions options;  // t_end 8 s, rtol 1e-8, atol 1e-10, no log
  options.integrator = sim::Integrator::dopri5;
  run_simulation_benchmark(state, paper_case(), options, /*accuracy=*/true);
}
BENCHMARK(BM_PaperCase_Dopri5)->Unit(benchmark::kMicrosecond);

void BM_PaperCase_Rkf78(benchmark::State& state) {
  sim::SimOptions options;  // the default integrator
  options.integrator = sim::Integrator::rkf78;
  run_simulation_benchmark(state, paper_case(), options, /*accuracy=*/true);
}
BENCHMARK(BM_PaperCase_Rkf78)->Unit(benchmark::kMicrosecond);

void BM_PaperCase_Cvodes(benchmark::State& state) {
  sim::SimOptions options;
  options.integrator = sim::Integrator::cvodes;
  run_simulation_benchmark(state, paper_case(), options, /*accuracy=*/true);
}
BENCHMARK(BM_PaperCase_Cvodes)->Unit(benchmark::kMicrosecond);

// ---- one closed-loop right-hand side ----------------------------------------------------------

void BM_RhsEvaluation(benchmark::State& state) {
  const sim::Scenario sc = paper_case();
  const model::Model plant(sc.plant);
  const control::Controller controller(sc.controller);
  sim::ClosedLoop system(plant, controller, sc.reference);
  system.begin_segment(trajectory::Phase::cruise, nullptr);
  // A representative mid-cruise state: errors of the size the paper case produces.
  sim::State x{1e-5, 4e-6, -2e-5, -8e-6, 0.0, 0.0, 1e-7, 2e-8};
  sim::State dx{};
  double t = 3.0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(x);
    benchmark::DoNotOptimize(t);
    system(x, dx, t);
    benchmark::DoNotOptimize(dx);
  }
}
BENCHMARK(BM_RhsEvaluation)->Unit(benchmark::kNanosecond);

// ---- digital controller on a mismatched plant -------------------------------------------------

sim::Scenario mismatch_case(bool digital) {
  sim::Scenario sc = paper_case();
  sc.plant.payload_mass = 0.002;          // the controller's model keeps payload 0
  sc.plant.viscous = Vec2::Constant(1e-5);
  if (digital) {
    control::DigitalOptions& d = sc.controller.digital;
    d.sample_period = 1e-3;
    d.delay_samples = 1;
    d.encoder_resolution = 2.0 * kPi / 4096.0;
  }
  return sc;
}

/// 1 kHz controller with one-sample delay and a 12-bit encoder: 8000 sample instants, each a
/// breakpoint where the integrator restarts.
void BM_Mismatch_Digital(benchmark::State& state) {
  run_simulation_benchmark(state, mismatch_case(true), sim::SimOptions{}, /*accuracy=*/false);
}
BENCHMARK(BM_Mismatch_Digital)->Unit(benchmark::kMicrosecond);

/// The same plant mismatch with the continuous-time controller, to isolate the breakpoint cost.
void BM_Mismatch_Continuous(benchmark::State& state) {
  run_simulation_benchmark(state, mismatch_case(false), sim::SimOptions{}, /*accuracy=*/false);
}
BENCHMARK(BM_Mismatch_Continuous)->Unit(benchmark::kMicrosecond);

// ---- tolerance sweeps (paper case) ----------------------------------------------------

/// rtol = 10^-arg with atol = rtol / 100 (the ratio of the defaults 1e-8 / 1e-10).
void BM_Dopri5_Rtol(benchmark::State& state) {
  sim::SimOptions options;
  options.integrator = sim::Integrator::dopri5;
  options.rtol = std::pow(10.0, -static_cast<double>(state.range(0)));
  options.atol = 1e-2 * options.rtol;
  run_simulation_benchmark(state, paper_case(), options, /*accuracy=*/true);
}
BENCHMARK(BM_Dopri5_Rtol)->DenseRange(6, 10)->Unit(benchmark::kMicrosecond);

/// rtol = 10^-arg with atol fixed at its default 1e-10: the states are tracking errors of order
/// 1e-3, so below rtol ~ 1e-7 atol dominates and rtol hardly matters.
void BM_Dopri5_RtolFixedAtol(benchmark::State& state) {
  sim::SimOptions options;
  options.integrator = sim::Integrator::dopri5;
  options.rtol = std::pow(10.0, -static_cast<double>(state.range(0)));
  run_simulation_benchmark(state, paper_case(), options, /*accuracy=*/true);
}
BENCHMARK(BM_Dopri5_RtolFixedAtol)->DenseRange(6, 10)->Unit(benchmark::kMicrosecond);

/// The same sweep for the default integrator, Fehlberg 7(8).
void BM_Rkf78_Rtol(benchmark::State& state) {
  sim::SimOptions options;
  options.integrator = sim::Integrator::rkf78;
  options.rtol = std::pow(10.0, -static_cast<double>(state.range(0)));
  options.atol = 1e-2 * options.rtol;
  run_simulation_benchmark(state, paper_case(), options, /*accuracy=*/true);
}
BENCHMARK(BM_Rkf78_Rtol)->DenseRange(6, 10)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
