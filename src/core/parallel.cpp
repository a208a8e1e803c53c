#include "smoe/core/parallel.h"

#include <tbb/blocked_range.h>
#include <tbb/blocked_range2d.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <exception>
#include <vector>

namespace smoe {

void ParallelFor(int64_t n, int64_t chunk, const std::function<void(int64_t, int64_t)>& body) {
  if (n <= 0) return;
  chunk = std::max<int64_t>(1, chunk);
  const int64_t nChunks = (n + chunk - 1) / chunk;
  if (nChunks == 1) { body(0, n); return; }
  // One task per fixed chunk: boundaries are a function of (n, chunk) only.
  tbb::parallel_for(tbb::blocked_range<int64_t>(0, nChunks, 1), [&](const tbb::blocked_range<int64_t>& r) {
    for (int64_t c = r.begin(); c != r.end(); ++c) body(c * chunk, std::min(n, (c + 1) * chunk));
  });
}

void ParallelForEach(int64_t n, const std::function<void(int64_t)>& body) {
  if (n <= 0) return;
  std::vector<std::exception_ptr> errors(static_cast<size_t>(n));
  ParallelFor(n, 1, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      try {
        body(i);
      } catch (...) {
        errors[static_cast<size_t>(i)] = std::current_exception();
      }
    }
  });
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);
}

void ParallelOrdered(int64_t n, int inFlight, const std::function<void(int64_t)>& work,
                     const std::function<void(int64_t)>& consume) {
  if (n <= 0) return;
  inFlight = std::max(1, inFlight);
  int64_t next = 0;
  // A token lives from the input filter until the consume filter has run, so at most inFlight
  // items are between work and consume at any time (TBB's max_number_of_live_tokens).
  tbb::parallel_pipeline(
      size_t(inFlight),
      tbb::make_filter<void, int64_t>(tbb::filter_mode::serial_in_order,
                                      [&](tbb::flow_control& fc) -> int64_t {
                                        if (next >= n) {
                                          fc.stop();
                                          return 0;
                                        }
                                        return next++;
                                      }) &
          tbb::make_filter<int64_t, int64_t>(tbb::filter_mode::parallel,
                                             [&](int64_t i) {
                                               work(i);
                                               return i;
                                             }) &
          tbb::make_filter<int64_t, void>(tbb::filter_mode::serial_in_order, [&](int64_t i) { consume(i); }));
}

void ParallelForTiles(int width, int height, int tileSize, const std::function<void(int, int, int, int)>& body) {
  if (width <= 0 || height <= 0) return;
  tileSize = std::max(1, tileSize);
  const int nx = (width + tileSize - 1) / tileSize, ny = (height + tileSize - 1) / tileSize;
  ParallelFor(int64_t(nx) * ny, 1, [&](int64_t b, int64_t e) {
    for (int64_t t = b; t < e; ++t) {
      const int tx = int(t % nx), ty = int(t / nx);
      body(tx * tileSize, ty * tileSize, std::min(width, (tx + 1) * tileSize), std::min(height, (ty + 1) * tileSize));
    }
  });
}

ThreadLimit::ThreadLimit(int threads) {
  if (threads > 0)
    control_ = new tbb::global_control(tbb::global_control::max_allowed_parallelism, size_t(threads));
}
ThreadLimit::~ThreadLimit() { delete static_cast<tbb::global_control*>(control_); }

int MaxThreads() {
  return int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
}

int ThreadSlot() {
  const int slot = tbb::this_task_arena::current_thread_index();
  return slot == tbb::task_arena::not_initialized ? 0 : slot;
}

int ThreadSlots() { return tbb::this_task_arena::max_concurrency(); }

}  // namespace smoe
