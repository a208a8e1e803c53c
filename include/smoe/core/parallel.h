#pragma once
/// The one place smoe touches TBB. Per-item code knows nothing about threads.
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "smoe/core/error.h"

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

/// The calling thread's slot in the TBB task arena it works in, in [0, ThreadSlots()): two
/// threads working in one arena at the same time never share a slot (a slot may pass to another
/// worker between tasks). A thread that has not used TBB yet is an external thread, which takes
/// its arena's reserved slot 0 when it does, so it gets 0.
int ThreadSlot();
/// The number of slots of the calling thread's task arena (all cores, whatever ThreadLimit says:
/// a limit caps the workers, not the slots).
int ThreadSlots();

/// Per-thread working memory owned by a call, as pbrt-v4's ThreadLocal: the call (or an object
/// that outlives many calls, where the memory should persist between them) owns one, each thread
/// gets its own T on its first Get(), and every T is destroyed with the owner. Not a function's
/// thread_local: that lives as long as TBB's workers, i.e. until the process exits, and is freed
/// at exit after the tools that watch it (png.cpp records a LeakSanitizer crash from that).
/// One T per ThreadSlot(), so threads working at the same time never share one, but a T may
/// serve another thread later and must not depend on which thread used it before; Get()'s
/// reference must not be held across a wait for other parallel work (the waiting thread may run
/// another item of the same loop in the same slot). Get() is thread safe; moving or destroying
/// the owner is not.
template <typename T>
class ThreadLocal {
 public:
  ThreadLocal() : slots_(size_t(ThreadSlots())) {}
  ThreadLocal(ThreadLocal&&) noexcept = default;
  ThreadLocal& operator=(ThreadLocal&&) noexcept = default;
  /// The calling thread's T (value-initialised on first use).
  T& Get() {
    const int slot = ThreadSlot();
    SMOE_CHECK_LT(slot, int(slots_.size()));
    std::unique_ptr<T>& p = slots_[size_t(slot)];
    if (!p) p = std::make_unique<T>();
    return *p;
  }

 private:
  std::vector<std::unique_ptr<T>> slots_;
};

}  // namespace smoe
