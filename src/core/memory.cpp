// ResidentBytes (memory.h): the second field of /proc/self/statm is the resident page count
// (proc(5)). ReuseFreedMemory: glibc's mallopt(3) M_MMAP_THRESHOLD and M_TRIM_THRESHOLD.
#include "smoe/core/memory.h"

#include <fstream>
#include <string>

#include <unistd.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace smoe {

int64_t ResidentBytes() {
  std::ifstream in("/proc/self/statm");
  int64_t size = 0, resident = 0;
  if (!(in >> size >> resident)) return 0;
  const long page = sysconf(_SC_PAGESIZE);
  return page > 0 ? resident * int64_t(page) : 0;
}

bool ReuseFreedMemory(bool oneArena) {
#if defined(__GLIBC__)
  // By default glibc serves blocks above a dynamic threshold (128 KiB at first) with their own
  // mmap and unmaps them on free, and trims the heap's top past 128 KiB: a stage that decodes an
  // image and fills sample arrays per view then page-faults every byte of them again for every
  // view (measured: 400 k minor faults and a third of preprocess's CPU time for 169 views of
  // 512x512). 32 MiB is the largest mmap threshold mallopt accepts on 64-bit systems
  // (DEFAULT_MMAP_THRESHOLD_MAX); blocks below it come from the heap and, with the trim threshold
  // raised, stay there for the next view.
  bool ok = mallopt(M_MMAP_THRESHOLD, 32 << 20) == 1;
  ok = mallopt(M_TRIM_THRESHOLD, 256 << 20) == 1 && ok;
  // One arena for all threads: with one per thread, a block freed by the thread that consumes a
  // view stays in the arena of the worker that allocated it and is reusable by that worker only,
  // so every arena keeps its own free view's worth (measured: 252 against 216 MiB peak for
  // preprocessing 676 views with --memory 256M, at the same speed). Stages that allocate small
  // blocks from many threads (the renderer's ray batches) are better off with the default.
  if (oneArena) ok = mallopt(M_ARENA_MAX, 1) == 1 && ok;
  return ok;
#else
  (void)oneArena;
  return false;
#endif
}

}  // namespace smoe
