// Speed of nominal tuning (docs/tuning.md, "Figures"): three variables (omega0_1, omega0_2, Ta) of
// the paper's continuous-time FL-PD case with an exact model, objective rms_error, joint 1's torque
// limited to 4.8065 mN m (it binds: the unconstrained optimum needs 4.8070 mN m), default
// integrator tolerances (rtol 1e-8). One tune() call per iteration; counters give the optimum, the
// evaluations, simulations and gradient (forward-sensitivity) evaluations, and the re-check's
// largest violation.
//
// Timed:
//   BM_Tune3/cobyla   derivative-free, every evaluation one dopri5 simulation;
//   BM_Tune3/slsqp    exact gradients from CVODES forward sensitivities, sampled torque constraints.
//   BM_TuneRobust256  robust tuning of tuning-robust.ini's problem (1 kHz digital FL-PD, one-sample
//                     delay, 4096-count encoder; +-10 % on m1, l1, m2, l2; 5 variables; limits 8 and
//                     3 mN m) on a 256-draw ensemble, 120 candidates, no back-off, both cores
//                     (target: <= 120 s). Counters: simulations, the ensemble P95 RMS error.
// Run: build/tune_bench   (target: <= 5 s per nominal tuning)
#include <benchmark/benchmark.h>

#include "flgrip/core/types.hpp"
#include "flgrip/robust/campaign.hpp"
#include "flgrip/sim/scenario.hpp"
#include "flgrip/tune/tuning.hpp"

namespace {

using namespace flgrip;

void BM_Tune3(benchmark::State& state, tune::Algorithm algorithm) {
  tune::TuningOptions o;
  o.variables = {{"omega0_1", 5.0, 20.0, 9.3731}, {"omega0_2", 5.0, 20.0, 9.3731}, {"ta", 0.8, 3.0, 2.0}};
  o.objective = tune::Objective::rms_error;
  o.tau_max = Vec2(4.8065e-3, kInf);
  o.algorithm = algorithm;
  o.max_evaluations = 300;
  o.xtol_rel = 1e-6;
  const sim::Scenario sc;
  const sim::SimOptions so;
  tune::TuningResult r;
  for (auto _ : state) {
    r = tune::tune(sc, so, o);
    benchmark::DoNotOptimize(r.x.data());  // not the double itself: GCC 12 may route it through "+r" and lose it
  }
  state.counters["rms_error_urad"] = benchmark::Counter(r.objective * 1e6);
  state.counters["omega0_1"] = r.x[0];
  state.counters["omega0_2"] = r.x[1];
  state.counters["ta"] = r.x[2];
  state.counters["evaluations"] = r.evaluations;
  state.counters["simulations"] = r.simulations;
  state.counters["gradient_evaluations"] = r.gradient_evaluations;
  state.counters["max_violation"] = r.max_violation;
  state.counters["feasible"] = r.feasible ? 1 : 0;
}

void BM_TuneRobust256(benchmark::State& state) {
  sim::Scenario sc;
  control::DigitalOptions& d = sc.controller.digital;
  d.sample_period = 1e-3;
  d.delay_samples = 1;
  d.encoder_resolution = 2.0 * kPi / 4096.0;
  tune::TuningOptions o;
  o.variables = {{"omega0_1", 2.0, 60.0, 9.3731}, {"omega0_2", 2.0, 60.0, 9.3731}, {"zeta1", 0.3, 2.0, 0.9815},
                 {"zeta2", 0.3, 2.0, 0.9815}, {"ta", 0.5, 3.0, 2.0}};
  o.tau_max = Vec2(8e-3, 3e-3);
  o.max_evaluations = 120;
  tune::RobustTuning rt;
  for (const char* name : {"m1", "l1", "m2", "l2"}) {
    model::Parameters p = sc.plant;
    const double nominal = robust::plant_parameter(p, name);
    robust::Distribution dist;
    dist.kind = robust::DistributionKind::uniform;
    dist.a = 0.9 * nominal;
    dist.b = 1.1 * nominal;
    rt.uncertain.push_back({name, dist, "uniform 10%"});
  }
  rt.samples = 256;
  rt.backoff_rounds = 0;
  const sim::SimOptions so;  // dopri5, as tuning-robust.ini
  tune::TuningResult r;
  for (auto _ : state) {
    r = tune::tune_robust(sc, so, o, rt);
    benchmark::DoNotOptimize(r.x.data());
  }
  state.counters["p95_rms_error_mrad"] = benchmark::Counter(r.objective * 1e3);
  state.counters["evaluations"] = r.evaluations;
  state.counters["simulations"] = r.simulations;
  state.counters["feasible"] = r.feasible ? 1 : 0;
}

BENCHMARK(BM_TuneRobust256)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

BENCHMARK_CAPTURE(BM_Tune3, cobyla, tune::Algorithm::cobyla)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK_CAPTURE(BM_Tune3, slsqp, tune::Algorithm::slsqp)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace

BENCHMARK_MAIN();
