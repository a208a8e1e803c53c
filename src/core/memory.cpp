// ResidentBytes (memory.h): the second field of /proc/self/statm is the resident page count
// (proc(5)).
#include "smoe/core/memory.h"

#include <fstream>

#include <unistd.h>

namespace smoe {

int64_t ResidentBytes() {
  std::ifstream in("/proc/self/statm");
  int64_t size = 0, resident = 0;
  if (!(in >> size >> resident)) return 0;
  const long page = sysconf(_SC_PAGESIZE);
  return page > 0 ? resident * int64_t(page) : 0;
}

}  // namespace smoe
