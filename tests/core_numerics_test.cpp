// Tests of the shared numerics in src/flgrip/core: the empirical-quantile rule on small samples
// with known order statistics (and the round-off case it exists for), the Wilson interval against
// Newcombe (1998), the parallel for (each index once, on the worker the partition names, the same
// result for any thread count, the lowest failed index's exception rethrown) and the NLopt
// driver's callback error policy (a throwing callback stops the run, which reports the message).
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "flgrip/core/nlopt_driver.hpp"
#include "flgrip/core/parallel.hpp"
#include "flgrip/core/random.hpp"
#include "flgrip/core/statistics.hpp"
#include "test_support.hpp"

namespace flgrip {
namespace {

constexpr double kTolPublished4dp = 5e-5;  // published values rounded to 4 decimals

// ---- empirical quantile ------------------------------------------------------------------

TEST(CoreQuantile, IsTheOrderStatisticOfRankCeilNp) {
  // 1..10 in scrambled order: X_(k) = k, so the quantile is its rank. Hyndman & Fan (1996)
  // definition 1 (R's quantile(1:10, type = 1)): p = 0.1 -> 1, 0.25 -> 3, 0.5 -> 5, 0.9 -> 9.
  const std::vector<double> x = {7, 3, 10, 1, 5, 9, 2, 8, 4, 6};
  EXPECT_EQ(empirical_quantile(x, 0.10), 1.0);
  EXPECT_EQ(empirical_quantile(x, 0.25), 3.0);
  EXPECT_EQ(empirical_quantile(x, 0.50), 5.0);
  EXPECT_EQ(empirical_quantile(x, 0.51), 6.0);  // ceil(5.1) = 6: never an interpolation
  EXPECT_EQ(empirical_quantile(x, 0.90), 9.0);
  EXPECT_EQ(empirical_quantile(x, 0.95), 10.0);
  EXPECT_EQ(empirical_quantile(x, 1.00), 10.0);
  EXPECT_EQ(empirical_quantile(x, 0.0), 1.0);  // rank clamped to 1
  EXPECT_EQ(empirical_quantile({42.0}, 0.5), 42.0);
  const std::vector<double> sorted = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  EXPECT_EQ(sorted_quantile(sorted, 0.25), 3.0);
}

TEST(CoreQuantile, RankIgnoresTheRoundOffOfNp) {
  // 0.07 * 100 is 7.000000000000001 in double: a plain ceil would take X_(8).
  ASSERT_GT(0.07 * 100.0, 7.0);
  EXPECT_EQ(quantile_rank(100, 0.07), 7u);
  EXPECT_EQ(quantile_rank(100, 0.95), 95u);
  EXPECT_EQ(quantile_rank(2000, 0.975), 1950u);
  EXPECT_EQ(quantile_rank(64, 0.95), 61u);  // 60.8 -> 61
  EXPECT_EQ(quantile_rank(32, 0.975), 32u);  // 31.2 -> 32
  EXPECT_EQ(quantile_rank(3, 0.5), 2u);
  EXPECT_EQ(quantile_rank(1, 0.01), 1u);
}

// ---- Wilson interval ---------------------------------------------------------------------

TEST(CoreWilson, MatchesNewcombe1998TableI) {
  // Newcombe (1998), Stat. Med. 17:857, Table I, method 3 (score interval without correction).
  struct Case { std::size_t x, n; double low, high; };
  const Case cases[] = {{81, 263, 0.2553, 0.3662}, {15, 148, 0.0624, 0.1605}, {0, 20, 0.0, 0.1611}, {1, 29, 0.0061, 0.1718}};
  for (const Case& c : cases) {
    const Interval ci = wilson_interval(c.x, c.n);
    EXPECT_NEAR(ci.low, c.low, kTolPublished4dp) << c.x << "/" << c.n;
    EXPECT_NEAR(ci.high, c.high, kTolPublished4dp) << c.x << "/" << c.n;
  }
  // Exact ends at 0 and n successes (the round-off of the formula would leave ~1e-17).
  EXPECT_EQ(wilson_interval(0, 20).low, 0.0);
  for (std::size_t n : {10u, 13u, 25u, 192u, 1000u}) EXPECT_EQ(wilson_interval(n, n).high, 1.0) << n;
  EXPECT_TRUE(std::isnan(wilson_interval(0, 0).low));
}

TEST(CoreWilson, NamesTheCallerInItsErrors) {
  test::expect_input_error([] { wilson_interval(5, 4, 0.95, "repeat_identification"); }, "successes",
                           "repeat_identification");
  test::expect_input_error([] { wilson_interval(1, 4, 1.0); }, "confidence", "wilson_interval");
}

// ---- parallel for ------------------------------------------------------------------------

/// A value that depends on i only, costly enough that threads overlap.
double work(std::size_t i) {
  const CounterRng rng(7, i);
  double s = 0.0;
  for (std::uint64_t k = 0; k < 200; ++k) s += rng.uniform(k);
  return s;
}

TEST(CoreParallelFor, RunsEachIndexOnceOnItsWorkerWithTheSameResultForAnyThreadCount) {
  // 1, 2, 3, 8 and 64 threads on 1000 indices (64 > the cores: the threads interleave).
  constexpr std::size_t kN = 1000;
  std::vector<double> reference(kN);
  for (std::size_t i = 0; i < kN; ++i) reference[i] = work(i);
  for (int threads : {1, 2, 3, 8, 64}) {
    const int workers = worker_count(kN, threads);
    ASSERT_EQ(workers, threads);
    std::vector<double> out(kN, -1.0);
    std::vector<std::atomic<int>> visits(kN);
    std::vector<std::size_t> last(static_cast<std::size_t>(workers), 0);  // per-worker state, no lock
    std::vector<std::size_t> count(static_cast<std::size_t>(workers), 0);
    std::atomic<bool> order_ok{true}, worker_ok{true};
    const int used = parallel_for(kN, threads, [&](std::size_t i, int w) {
      const auto ws = static_cast<std::size_t>(w);
      if (i % static_cast<std::size_t>(workers) != ws) worker_ok = false;  // round robin
      if (count[ws] > 0 && i <= last[ws]) order_ok = false;                // increasing per worker
      last[ws] = i;
      ++count[ws];
      ++visits[i];
      out[i] = work(i);
    });
    EXPECT_EQ(used, threads);
    EXPECT_TRUE(worker_ok) << threads;
    EXPECT_TRUE(order_ok) << threads;
    for (std::size_t i = 0; i < kN; ++i) ASSERT_EQ(visits[i].load(), 1) << "i = " << i << ", threads " << threads;
    EXPECT_EQ(out, reference) << threads;  // bit for bit
  }
}

TEST(CoreParallelFor, RethrowsTheExceptionOfTheLowestFailedIndexForAnyThreadCount) {
  // Indices 37 and 80 throw (also when a thread reaches 80 first); every index below 37 runs.
  constexpr std::size_t kN = 200;
  for (int threads : {1, 2, 4, 16}) {
    std::vector<std::atomic<int>> visits(kN);
    std::string message;
    try {
      parallel_for(kN, threads, [&](std::size_t i, int) {
        ++visits[i];
        if (i == 37 || i == 80) throw std::runtime_error("index " + std::to_string(i));
        (void)work(i);
      });
      ADD_FAILURE() << "nothing was rethrown, threads " << threads;
    } catch (const std::runtime_error& e) {
      message = e.what();
    }
    EXPECT_EQ(message, "index 37") << threads;
    for (std::size_t i = 0; i <= 37; ++i) EXPECT_EQ(visits[i].load(), 1) << "i = " << i << ", threads " << threads;
  }
}

TEST(CoreParallelFor, StartsNoIndexOnceStopIsSet) {
  volatile std::sig_atomic_t stop = 1;
  std::atomic<int> ran{0};
  parallel_for(100, 4, [&](std::size_t, int) { ++ran; }, &stop);
  EXPECT_EQ(ran.load(), 0);
  stop = 0;
  parallel_for(100, 4, [&](std::size_t, int) { ++ran; }, &stop);
  EXPECT_EQ(ran.load(), 100);
}

TEST(CoreParallelFor, WorkerCountAndBlocks) {
  EXPECT_EQ(worker_count(3, 8), 3);   // never more workers than indices
  EXPECT_EQ(worker_count(0, 8), 1);
  EXPECT_GE(worker_count(100, 0), 1);  // 0 = hardware concurrency
  // 10 items in 3 blocks: the first 10 % 3 = 1 block gets one more.
  using Range = std::pair<std::size_t, std::size_t>;
  EXPECT_EQ(block_range(10, 0, 3), (Range{0, 4}));
  EXPECT_EQ(block_range(10, 1, 3), (Range{4, 7}));
  EXPECT_EQ(block_range(10, 2, 3), (Range{7, 10}));
  EXPECT_EQ(block_range(2, 2, 3), (Range{2, 2}));
}

// ---- NLopt driver ------------------------------------------------------------------------

/// (x0 - 0.3)^2 + (x1 + 0.2)^2 with its gradient; throws on evaluation `throw_at` (1-based).
struct Quadratic {
  int calls = 0, throw_at = 0;
  double operator()(const double* x, double* grad) {
    if (++calls == throw_at) throw std::runtime_error("model evaluation failed");
    if (grad != nullptr) {
      grad[0] = 2.0 * (x[0] - 0.3);
      grad[1] = 2.0 * (x[1] + 0.2);
    }
    return (x[0] - 0.3) * (x[0] - 0.3) + (x[1] + 0.2) * (x[1] + 0.2);
  }
};

nlopt::opt bounded(nlopt::algorithm algorithm) {
  nlopt::opt opt(algorithm, 2);
  opt.set_lower_bounds(std::vector<double>(2, -1.0));
  opt.set_upper_bounds(std::vector<double>(2, 1.0));
  opt.set_xtol_rel(1e-10);
  opt.set_maxeval(500);
  return opt;
}

TEST(CoreNloptDriver, ConvergesAndReportsNloptsResult) {
  Quadratic f;
  NloptDriver driver([&f](const double* x, double* g) { return f(x, g); });
  nlopt::opt opt = bounded(nlopt::LD_SLSQP);
  driver.set_min_objective(opt);
  std::vector<double> x = {0.9, 0.9};
  double value = 0.0;
  const NloptOutcome out = driver.run(opt, x, value);
  ASSERT_EQ(out.stop, NloptOutcome::Stop::result) << out.message;
  EXPECT_GT(out.result, 0);
  EXPECT_TRUE(out.message.empty());
  EXPECT_NEAR(x[0], 0.3, 1e-6);
  EXPECT_NEAR(x[1], -0.2, 1e-6);
  EXPECT_EQ(nlopt_result_name(nlopt::XTOL_REACHED), "xtol_reached");
}

TEST(CoreNloptDriver, AThrowingObjectiveStopsTheRunWhichReportsTheMessage) {
  // Local (COBYLA, SLSQP) and nested (MLSL with a local optimizer) runs: the objective is not
  // evaluated again after it threw, and nothing escapes run().
  for (nlopt::algorithm algorithm : {nlopt::LN_COBYLA, nlopt::LD_SLSQP, nlopt::G_MLSL_LDS}) {
    Quadratic f;
    f.throw_at = 5;
    NloptDriver driver([&f](const double* x, double* g) { return f(x, g); });
    nlopt::opt opt = bounded(algorithm);
    nlopt::opt local(nlopt::LN_COBYLA, 2);
    local.set_xtol_rel(1e-6);
    if (algorithm == nlopt::G_MLSL_LDS) opt.set_local_optimizer(local);
    driver.set_min_objective(opt);
    std::vector<double> x = {0.9, 0.9};
    double value = 0.0;
    const NloptOutcome out = driver.run(opt, x, value, 1);
    EXPECT_EQ(out.stop, NloptOutcome::Stop::callback_failed) << opt.get_algorithm_name();
    EXPECT_EQ(out.message, "model evaluation failed") << opt.get_algorithm_name();
    EXPECT_EQ(f.calls, 5) << opt.get_algorithm_name();
  }
}

TEST(CoreNloptDriver, AThrowingConstraintStopsTheRunAndTheNextRunStartsClean) {
  Quadratic f;
  int constraint_calls = 0;
  NloptDriver driver([&f](const double* x, double* g) { return f(x, g); },
                     [&constraint_calls](const double* x, double* c, double*) {
                       if (++constraint_calls == 3) throw 42;  // not a std::exception
                       c[0] = x[0] + x[1] - 0.5;
                     });
  nlopt::opt opt = bounded(nlopt::LN_COBYLA);
  driver.set_min_objective(opt);
  driver.add_inequality_constraints(opt, {1e-9});
  std::vector<double> x = {0.0, 0.0};
  double value = 0.0;
  const NloptOutcome failed = driver.run(opt, x, value);
  EXPECT_EQ(failed.stop, NloptOutcome::Stop::callback_failed);
  EXPECT_EQ(failed.message, "unknown exception");
  EXPECT_EQ(constraint_calls, 3);
  // The same driver again: the recorded failure belongs to the run that had it.
  x = {0.0, 0.0};
  const NloptOutcome again = driver.run(opt, x, value);
  EXPECT_EQ(again.stop, NloptOutcome::Stop::result) << again.message;
  EXPECT_NEAR(x[0], 0.3, 1e-4);
  EXPECT_NEAR(x[1], -0.2, 1e-4);
}

}  // namespace
}  // namespace flgrip
