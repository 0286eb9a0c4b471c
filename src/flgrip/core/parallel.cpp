#include "flgrip/core/parallel.hpp"

#include <algorithm>
#include <atomic>
#include <exception>
#include <limits>
#include <system_error>
#include <thread>
#include <vector>

#include "flgrip/core/error.hpp"

namespace flgrip {

int worker_count(std::size_t n, int threads) {
  int count = threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency());
  const std::size_t cap = std::min<std::size_t>(std::max<std::size_t>(n, 1), std::numeric_limits<int>::max());
  return std::max(1, std::min(count, static_cast<int>(cap)));
}

std::pair<std::size_t, std::size_t> block_range(std::size_t count, int r, int parts) {
  FLGRIP_DEMAND(parts >= 1 && r >= 0 && r < parts);
  const std::size_t base = count / static_cast<std::size_t>(parts), extra = count % static_cast<std::size_t>(parts);
  const std::size_t rr = static_cast<std::size_t>(r);
  const std::size_t begin = rr * base + std::min(rr, extra);
  return {begin, begin + base + (rr < extra ? 1 : 0)};
}

int parallel_for(std::size_t n, int threads, const std::function<void(std::size_t, int)>& body,
                 const volatile std::sig_atomic_t* stop) {
  const int workers = worker_count(n, threads);
  const auto stride = static_cast<std::size_t>(workers);
  // The lowest index whose body threw so far (n: none); indices above it are not started.
  std::atomic<std::size_t> failed_at{n};
  std::vector<std::exception_ptr> errors(stride);
  std::vector<std::size_t> error_index(stride, n);
  const auto run = [&](int w) {
    for (std::size_t i = static_cast<std::size_t>(w); i < n; i += stride) {
      if ((stop != nullptr && *stop != 0) || i > failed_at.load()) return;
      try {
        body(i, w);
      } catch (...) {
        errors[static_cast<std::size_t>(w)] = std::current_exception();
        error_index[static_cast<std::size_t>(w)] = i;
        std::size_t seen = failed_at.load();
        while (i < seen && !failed_at.compare_exchange_weak(seen, i)) {
        }
        return;
      }
    }
  };
  std::vector<std::thread> pool;
  std::vector<int> orphans;  // workers whose thread could not be started
  for (int w = 1; w < workers; ++w) {
    try {
      pool.emplace_back(run, w);
    } catch (const std::system_error&) {
      orphans.push_back(w);
    }
  }
  run(0);
  for (int w : orphans) run(w);
  for (std::thread& t : pool) t.join();
  std::size_t lowest = n;
  std::exception_ptr error;
  for (std::size_t w = 0; w < stride; ++w) {
    if (errors[w] && error_index[w] < lowest) {
      lowest = error_index[w];
      error = errors[w];
    }
  }
  if (error) std::rethrow_exception(error);
  return 1 + static_cast<int>(pool.size());
}

}  // namespace flgrip
