#pragma once
/// The one place smoe touches TBB. Per-item code knows nothing about threads.
#include <cstdint>
#include <functional>

namespace smoe {

/// Calls body(begin, end) over [0, n) in chunks of `chunk` items (last chunk shorter).
/// Chunk boundaries depend only on n and chunk, never on the thread count, so per-chunk
/// partial results reduced in chunk order are identical for any thread count.
void ParallelFor(int64_t n, int64_t chunk, const std::function<void(int64_t begin, int64_t end)>& body);

/// Calls body(i) for every i in [0, n) in parallel (one item per task). An exception thrown by
/// an item does not stop the others; once all have run, the one of the lowest index is rethrown
/// with its own type (one std::exception_ptr per item), so which error a caller sees does not
/// depend on the thread count, and an Interrupted stays an Interrupted.
void ParallelForEach(int64_t n, const std::function<void(int64_t i)>& body);

/// An ordered pipeline over items [0, n): work(i) runs in parallel, for at most `inFlight` items
/// at a time; consume(i) runs on one thread at a time, in index order, after work(i) finished,
/// overlapping the work of later items. Items whose work is done but not yet consumed count as in
/// flight, so a caller can keep item i's result in slot i % inFlight of a fixed array.
void ParallelOrdered(int64_t n, int inFlight, const std::function<void(int64_t i)>& work,
                     const std::function<void(int64_t i)>& consume);

/// Calls body(x0, y0, x1, y1) for every tile of a width x height image.
void ParallelForTiles(int width, int height, int tileSize,
                      const std::function<void(int x0, int y0, int x1, int y1)>& body);

/// Limits worker threads for the lifetime of the returned scope (0 = all cores).
class ThreadLimit {
 public:
  explicit ThreadLimit(int threads);
  ~ThreadLimit();
  ThreadLimit(const ThreadLimit&) = delete;
  ThreadLimit& operator=(const ThreadLimit&) = delete;
 private:
  void* control_ = nullptr;
};

/// Number of worker threads currently allowed.
int MaxThreads();

}  // namespace smoe
