// Speed of the identification pipeline, and the statistics of its validation by repetition.
//
// The default identification study (defined here): the paper's FL-PD controller with the nominal
// Table 1 model drives a plant 4-20 % away from it through a fast, large move (80/-30 deg to
// -40/70 deg in Tf = 1.5 s, Ta = 0.5 s), then holds; 6 s sampled at 1 kHz = 6001 samples. Sensors:
// torque noise 2e-5 / 1e-5 N m (the identification's weights), and for the filtered study angle
// noise 2e-6 rad with Savitzky-Golay derivatives (half window 12, order 4).
//
// Timed:
//   BM_NlsFit4Parameters6000Samples   one nonlinear_least_squares, 4 unknowns, from 15-25 % off;
//   BM_Identify6000SamplesFiltered    identify() on t, q, tau: filter + linear LS + NLS;
//   BM_ParallelFilter8000Samples      parallel_filter() alone on the rig's chain (8 s digital);
//   BM_IdentifyParallel8000Samples    identify() with the parallel filter on the same data;
//   BM_IdentifyIv8000Samples          identify_iv() (IDIM-IV) on the same data, converged;
//   BM_Repeat1000*                    repeat_identification, 1000 repetitions on 2 threads, one
//                                     iteration, real time; the statistics are counters.
// Run: build/ident_bench   (targets: fit <= 50 ms; 1000 repetitions <= 60 s on 2 cores)
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "flgrip/core/types.hpp"
#include "flgrip/ident/experiment.hpp"
#include "flgrip/ident/identify.hpp"
#include "flgrip/ident/instrumental.hpp"
#include "flgrip/ident/nonlinear_ls.hpp"
#include "flgrip/ident/parallel_filter.hpp"
#include "flgrip/ident/repetition.hpp"
#include "flgrip/sim/scenario.hpp"

namespace {

using namespace flgrip;
using namespace flgrip::ident;

model::Parameters study_plant() {
  model::Parameters p;
  p.m1 = 0.0091;
  p.l1 = 0.061;
  p.m2 = 0.0048;
  p.l2 = 0.040;
  return p;
}

ExperimentOptions study_sensors(bool angle_noise) {
  ExperimentOptions o;
  o.tau_noise_std = Vec2(2e-5, 1e-5);
  if (angle_noise) o.q_noise_std = Vec2::Constant(2e-6);
  o.seed = 1;
  return o;
}

IdentificationOptions study_identification() {
  IdentificationOptions o;
  o.noise.tau_std = study_sensors(false).tau_noise_std;
  return o;
}

/// The default study's experiment, simulated once per process.
const Experiment& study_experiment() {
  static const Experiment ex = [] {
    sim::Scenario sc;
    sc.plant = study_plant();
    sc.controller.model = model::Parameters{};
    sc.reference = trajectory::TrapezoidTrajectory::from_times(
        Vec2(deg_to_rad(80), deg_to_rad(-30)), Vec2(deg_to_rad(-40), deg_to_rad(70)), 1.5, 0.5);
    sim::SimOptions so;
    so.t_end = 6.0;
    return simulate_experiment(sc, so, study_sensors(true));
  }();
  return ex;
}

void BM_NlsFit4Parameters6000Samples(benchmark::State& state) {
  const Experiment& ex = study_experiment();
  Dataset noisy = measure(ex.truth, study_sensors(false), 1);
  const FitData data{noisy.q, ex.truth.dq, ex.truth.ddq, noisy.tau};
  model::Parameters start = study_plant();
  start.m1 *= 1.2;
  start.l1 *= 0.85;
  start.m2 *= 0.8;
  start.l2 *= 1.25;
  const NoiseModel noise = study_identification().noise;
  int iterations = 0;
  bool converged = true;
  for (auto _ : state) {
    const NlsResult r = nonlinear_least_squares(data, start, {}, noise);
    benchmark::DoNotOptimize(r.final_cost);
    iterations = r.iterations;
    converged = converged && r.converged;
  }
  state.counters["samples"] = static_cast<double>(data.size());
  state.counters["ceres_iterations"] = iterations;
  state.counters["converged"] = converged;
}
BENCHMARK(BM_NlsFit4Parameters6000Samples)->Unit(benchmark::kMillisecond);

void BM_Identify6000SamplesFiltered(benchmark::State& state) {
  const Experiment& ex = study_experiment();
  const IdentificationOptions options = study_identification();
  bool ok = true;
  double fitted = 0;
  for (auto _ : state) {
    const IdentificationResult r = identify(ex.measured, options);
    benchmark::DoNotOptimize(r.nls.final_cost);
    ok = ok && r.ok;
    fitted = static_cast<double>(r.fit.size());
  }
  state.counters["samples"] = static_cast<double>(ex.measured.size());
  state.counters["fitted"] = fitted;
  state.counters["ok"] = ok;
}
BENCHMARK(BM_Identify6000SamplesFiltered)->Unit(benchmark::kMillisecond);

/// The same plant and move under the rig's chain: a 1 kHz digital controller with a one-sample
/// delay and a 4096-count encoder, 8 s = 8001 samples; the measured angles quantized by the same
/// encoder, torque noise 2e-5 N m on the held torque.
sim::Scenario rig_scenario() {
  sim::Scenario sc;
  sc.plant = study_plant();
  sc.controller.model = model::Parameters{};
  sc.reference = trajectory::TrapezoidTrajectory::from_times(
      Vec2(deg_to_rad(80), deg_to_rad(-30)), Vec2(deg_to_rad(-40), deg_to_rad(70)), 1.5, 0.5);
  sc.controller.digital.sample_period = 1e-3;
  sc.controller.digital.delay_samples = 1;
  sc.controller.digital.encoder_resolution = 2.0 * kPi / 4096.0;
  return sc;
}

const Dataset& rig_dataset() {
  static const Dataset d = [] {
    const sim::Scenario sc = rig_scenario();
    sim::SimOptions so;
    so.t_end = 8.0;
    ExperimentOptions sensors;
    sensors.tau_noise_std = Vec2::Constant(2e-5);
    sensors.encoder_resolution = 2.0 * kPi / 4096.0;
    return simulate_experiment(sc, so, sensors).measured;
  }();
  return d;
}

IdentificationOptions rig_identification() {
  IdentificationOptions o = study_identification();
  o.derivative_filter = DerivativeFilter::parallel;
  o.chain.sample_period = 1e-3;
  o.chain.delay_samples = 1;
  o.chain.encoder_resolution = 2.0 * kPi / 4096.0;
  return o;
}

/// The parallel filter alone on 8001 samples (q, its two derivatives and the held torque).
void BM_ParallelFilter8000Samples(benchmark::State& state) {
  const Dataset& d = rig_dataset();
  const IdentificationOptions o = rig_identification();
  double fitted = 0;
  for (auto _ : state) {
    const ParallelFilterResult f = parallel_filter(d, o.chain, o.parallel);
    benchmark::DoNotOptimize(f.fit.tau.data());
    fitted = static_cast<double>(f.fit.size());
  }
  state.counters["samples"] = static_cast<double>(d.size());
  state.counters["fitted"] = fitted;
}
BENCHMARK(BM_ParallelFilter8000Samples)->Unit(benchmark::kMillisecond);

/// identify() with the parallel filter on 8001 samples: filter, two linear fits (noise model),
/// Ceres.
void BM_IdentifyParallel8000Samples(benchmark::State& state) {
  const Dataset& d = rig_dataset();
  const IdentificationOptions o = rig_identification();
  bool ok = true;
  double fitted = 0;
  for (auto _ : state) {
    const IdentificationResult r = identify(d, o);
    benchmark::DoNotOptimize(r.nls.final_cost);
    ok = ok && r.ok;
    fitted = static_cast<double>(r.fit.size());
  }
  state.counters["samples"] = static_cast<double>(d.size());
  state.counters["fitted"] = fitted;
  state.counters["ok"] = ok;
}
BENCHMARK(BM_IdentifyParallel8000Samples)->Unit(benchmark::kMillisecond);

/// identify_iv() on the same 8001 samples, started from identify() with the parallel filter
/// (not timed): each iteration simulates the 8 s closed loop (DOPRI5, rtol 1e-8) and filters it.
void BM_IdentifyIv8000Samples(benchmark::State& state) {
  const Dataset& d = rig_dataset();
  const IdentificationOptions o = rig_identification();
  const IdentificationResult first = identify(d, o);
  const sim::Scenario sc = rig_scenario();
  sim::SimOptions so;
  so.t_end = 8.0;
  bool ok = true;
  int iterations = 0;
  for (auto _ : state) {
    const InstrumentalResult r = identify_iv(d, o, sc, so, first);
    benchmark::DoNotOptimize(r.iv.estimates.data());
    ok = ok && r.ok;
    iterations = r.iterations;
  }
  state.counters["samples"] = static_cast<double>(d.size());
  state.counters["simulations"] = iterations;
  state.counters["ok"] = ok;
}
BENCHMARK(BM_IdentifyIv8000Samples)->Unit(benchmark::kMillisecond);

/// 1000 repetitions on 2 threads; the statistics (worst over the 4 parameters) become counters.
void repeat_1000(benchmark::State& state, bool filtered) {
  const Experiment& ex = study_experiment();
  RepetitionOptions repetition;
  repetition.repetitions = 1000;
  repetition.threads = 2;
  repetition.true_derivatives = !filtered;
  RepetitionSummary s;
  for (auto _ : state) {
    s = repeat_identification(ex.truth, study_plant(), study_sensors(filtered),
                              study_identification(), repetition);
  }
  double worst_rel_bias = 0, worst_crb_dev = 0, worst_reported_dev = 0, worst_cov_dev = 0;
  for (const ParameterStatistics& p : s.parameters) {
    worst_rel_bias = std::max(worst_rel_bias, std::abs(p.relative_bias));
    worst_crb_dev = std::max(worst_crb_dev, std::abs(p.empirical_std / p.crb_std - 1.0));
    worst_reported_dev =
        std::max(worst_reported_dev, std::abs(p.empirical_std / p.mean_reported_std - 1.0));
    worst_cov_dev = std::max(worst_cov_dev, std::abs(p.coverage95 - 0.95));
    state.counters[p.name + "_rel_bias"] = p.relative_bias;
    state.counters[p.name + "_emp/crb"] = p.empirical_std / p.crb_std;
    state.counters[p.name + "_emp/rep"] = p.empirical_std / p.mean_reported_std;
    state.counters[p.name + "_cov95"] = p.coverage95;
  }
  state.counters["failures"] = s.failures;
  state.counters["threads"] = s.threads_used;
  state.counters["max|rel_bias|"] = worst_rel_bias;
  state.counters["max|emp/crb-1|"] = worst_crb_dev;
  state.counters["max|emp/rep-1|"] = worst_reported_dev;
  state.counters["max|cov-0.95|"] = worst_cov_dev;
  state.counters["residual_std"] = s.mean_residual_std;
}

void BM_Repeat1000TorqueNoise(benchmark::State& state) { repeat_1000(state, false); }
BENCHMARK(BM_Repeat1000TorqueNoise)->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond);

void BM_Repeat1000AngleNoiseFiltered(benchmark::State& state) { repeat_1000(state, true); }
BENCHMARK(BM_Repeat1000AngleNoiseFiltered)->Iterations(1)->UseRealTime()->Unit(benchmark::kSecond);

}  // namespace

BENCHMARK_MAIN();
