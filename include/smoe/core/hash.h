#pragma once
/// Checksums of file contents (SAMPLES blocks, MODEL.smoe). FastChecksum64 is implemented in
/// src/core/hash.cpp, the only file that includes xxHash.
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

/// XXH3 64-bit hash of bytes with seed 0 (xxHash, Yann Collet; Debian's libxxhash): the block
/// checksum of SAMPLES version 2. FNV-1a's multiply per byte is a serial chain (about 2 ns per
/// byte here, a tenth of preprocessing's time for 24-byte samples); XXH3 reads 32 bytes at a time.
uint64_t FastChecksum64(const void* data, size_t bytes);

}  // namespace smoe
