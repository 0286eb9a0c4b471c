#pragma once
// The one threaded loop of flgrip: a parallel for over the indices [0, n) with a static,
// deterministic partition, so that what a result depends on is the index, never the thread count
// or the scheduling.
#include <csignal>
#include <cstddef>
#include <functional>
#include <utility>

namespace flgrip {

/// The number of workers parallel_for uses for n indices: `threads` (0 = the hardware
/// concurrency), at least 1 and at most max(n, 1). Throws nothing.
int worker_count(std::size_t n, int threads);

/// The contiguous block [begin, end) of `count` items that part r of `parts` owns: the first
/// count % parts parts get one item more (the partition of MPI ranks; r in [0, parts)).
std::pair<std::size_t, std::size_t> block_range(std::size_t count, int r, int parts);

/// Calls body(i, worker) for every i in [0, n). Worker w in [0, worker_count(n, threads)) owns the
/// indices i = w, w + W, w + 2 W, ... (round robin, W workers) and runs them in increasing order
/// on one thread, so per-worker state indexed by `worker` needs no lock and the partition is the
/// same in every run. Worker 0 runs on the calling thread; a thread that cannot be started leaves
/// its worker to the calling thread (same partition, fewer threads). `body` must write the result
/// of index i only at index i (a reduction in index order afterwards then does not depend on the
/// thread count).
///
/// Exceptions: an exception thrown by `body` is caught in its worker; indices above the lowest
/// failed one are no longer started, and after all threads are joined the exception of the
/// lowest failed index is rethrown on the calling thread (never std::terminate).
/// Stop: once `*stop` is non-zero (a signal handler's flag), no further index is started; the
/// caller must then treat the results as incomplete.
/// Returns the number of threads that ran (the calling thread included).
int parallel_for(std::size_t n, int threads, const std::function<void(std::size_t i, int worker)>& body,
                 const volatile std::sig_atomic_t* stop = nullptr);

}  // namespace flgrip
