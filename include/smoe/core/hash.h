#pragma once
/// Checksums of file contents (SAMPLES blocks, MODEL.smoe).
#include <cstddef>
#include <cstdint>

namespace smoe {

/// FNV-1a 64-bit hash of bytes (Fowler, Noll, Vo); seed chains calls over several buffers.
inline uint64_t Checksum64(const void* data, size_t bytes, uint64_t seed = 0xcbf29ce484222325ULL) {
  const uint8_t* p = static_cast<const uint8_t*>(data);
  uint64_t h = seed;
  for (size_t i = 0; i < bytes; ++i) {
    h ^= p[i];
    h *= 0x100000001b3ULL;
  }
  return h;
}

}  // namespace smoe
