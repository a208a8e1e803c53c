#pragma once
/// The process's own memory use, for the memory plans of the out-of-core stages.
#include <cstdint>

namespace smoe {

/// Resident set size of this process now, in bytes (Linux /proc/self/statm); 0 where it cannot
/// be read.
int64_t ResidentBytes();

}  // namespace smoe
