// The simulator's hot path: a reused Simulator runs a scenario without a single heap
// allocation (Monte-Carlo and optimizers call it 1e4 to 1e6 times), and the digital controller
// converges to the continuous one as its sample period goes to zero.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "flgrip/sim/simulate.hpp"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

// Counting replacements of the global allocation functions (this test binary only).
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace flgrip::sim {
namespace {

Scenario mismatched_digital_scenario() {
  Scenario sc;
  sc.plant.payload_mass = 0.001;  // the controller's model keeps the nominal parameters
  sc.plant.viscous = Vec2::Constant(1e-6);
  sc.controller.digital.sample_period = 1e-3;
  sc.controller.digital.delay_samples = 1;
  sc.controller.digital.encoder_resolution = 2.0 * kPi / 4096.0;
  sc.controller.tau_max = Vec2::Constant(0.01);
  return sc;
}

TEST(HotPath, ReusedSimulatorRunsWithoutHeapAllocation) {
  for (const Integrator integrator : {Integrator::dopri5, Integrator::rkf78, Integrator::cvodes}) {
    SCOPED_TRACE(std::string(to_string(integrator)));
    SimOptions options;
    options.integrator = integrator;
    Simulator simulator(options);
    for (const Scenario& sc : {Scenario{}, mismatched_digital_scenario()}) {
      const SimSummary warm = simulator.run(sc);  // first run may set up integrator memory
      ASSERT_TRUE(warm.ok()) << warm.message;
      const long before = g_allocations.load();
      const SimSummary again = simulator.run(sc);
      const long allocations = g_allocations.load() - before;
      ASSERT_TRUE(again.ok());
      EXPECT_EQ(allocations, 0);
      EXPECT_EQ(again.metrics.max_abs_error, warm.metrics.max_abs_error);  // and the same result
    }
    // The counter sees allocations: a run that fills a log allocates its rows.
    SimOptions logging = options;
    logging.output_dt = 1e-2;
    Simulator logged(logging);
    TrajectoryLog log;
    const long before = g_allocations.load();
    ASSERT_TRUE(logged.run(Scenario{}, &log).ok());
    EXPECT_GT(g_allocations.load() - before, 0);
  }
}

// A zero-order hold with Ts -> 0 (no delay, exact measurements) approaches the continuous law:
// the deviation of the max error shrinks at least linearly in Ts.
TEST(HotPath, DigitalControlConvergesToContinuousAsSamplePeriodShrinks) {
  Scenario continuous;
  continuous.plant.payload_mass = 0.0005;  // some mismatch so that the error is not trivial
  const SimSummary reference = simulate(continuous, SimOptions{});
  ASSERT_TRUE(reference.ok());
  double previous = kInf;
  for (const double Ts : {4e-3, 2e-3, 1e-3, 5e-4}) {
    Scenario digital = continuous;
    digital.controller.digital.sample_period = Ts;
    digital.controller.digital.velocity = control::VelocityEstimate::state;
    const SimSummary s = simulate(digital, SimOptions{});
    ASSERT_TRUE(s.ok()) << s.message;
    const double deviation = (s.metrics.max_abs_error - reference.metrics.max_abs_error).cwiseAbs().maxCoeff();
    EXPECT_LT(deviation, 0.6 * previous) << "Ts = " << Ts;  // halving Ts must at least ~halve it
    previous = deviation;
  }
  EXPECT_LT(previous, 1e-3 * reference.metrics.max_abs_error.maxCoeff());
}

}  // namespace
}  // namespace flgrip::sim
