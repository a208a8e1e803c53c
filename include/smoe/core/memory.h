#pragma once
/// The process's own memory use, for the memory plans of the out-of-core stages.
#include <cstdint>

namespace smoe {

/// Resident set size of this process now, in bytes (Linux /proc/self/statm); 0 where it cannot
/// be read.
int64_t ResidentBytes();

/// Process-wide allocator policy for stages that allocate and free large per-view buffers: freed
/// blocks of up to 32 MiB stay in the process for reuse instead of going back to the kernel
/// (which makes every reuse page-fault again); oneArena also makes all threads share one
/// allocator arena, so that memory freed by one thread is reusable by the others (the memory-
/// bounded preprocessor). Returns false where the C library has no such setting (not glibc) or
/// refuses it; the program still works, only slower. The command-line tool calls it at start-up
/// (oneArena for `smoe preprocess`, before its worker threads start).
bool ReuseFreedMemory(bool oneArena = false);

}  // namespace smoe
