// FastChecksum64 (hash.h) through xxHash's XXH3 (xxhash.h, libxxhash 0.8; the hash is stable
// across xxHash versions since 0.8.0).
#include "smoe/core/hash.h"

#include <xxhash.h>

namespace smoe {

uint64_t FastChecksum64(const void* data, size_t bytes) { return uint64_t(XXH3_64bits(data, bytes)); }

}  // namespace smoe
