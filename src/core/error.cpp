#include "smoe/core/error.h"

#include <atomic>
#include <cstdio>
#include <mutex>

namespace smoe {
namespace {
std::atomic<bool> gQuiet{false};
std::mutex gWarnMutex;
}  // namespace

void SetQuiet(bool quiet) { gQuiet = quiet; }
bool IsQuiet() { return gQuiet; }

void Warn(const std::string& msg) {
  if (gQuiet) return;
  std::lock_guard<std::mutex> lock(gWarnMutex);
  std::fprintf(stderr, "warning: %s\n", msg.c_str());
}

void CheckFailed(const char* file, int line, const std::string& what) {
  // A broken invariant is a bug, not bad input; it still surfaces as an exception so that
  // main prints one line and exits non-zero instead of aborting mid-write.
  throw std::logic_error(fmt::format("internal error at {}:{}: {}", file, line, what));
}

}  // namespace smoe
