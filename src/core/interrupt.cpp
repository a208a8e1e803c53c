#include "smoe/core/interrupt.h"

#include <signal.h>
#include <string.h>
#include <time.h>

#include <atomic>
#include <cstdint>

namespace smoe {
namespace {

// Lock-free, so storing them is async-signal-safe (C++17 [support.signal]).
std::atomic<int> pendingSignal{0};
std::atomic<int64_t> firstSignalNs{0};
static_assert(std::atomic<int>::is_always_lock_free && std::atomic<int64_t>::is_always_lock_free);

// A second signal within this time of the first is the same request delivered twice (GNU timeout,
// for one, passes a SIGINT on to its command and then to the command's process group).
constexpr int64_t kRepeatNs = 500'000'000;

int64_t MonotonicNs() {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);  // async-signal-safe (POSIX.1-2008)
  return int64_t(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

// The first signal is recorded; a later one (past kRepeatNs) takes the default action at once,
// so a second Ctrl-C ends a run that reaches no check (one long step). signal() and raise() are
// async-signal-safe.
extern "C" void OnSignal(int s) {
  const int64_t now = MonotonicNs();
  if (pendingSignal.load(std::memory_order_relaxed) == 0) {
    firstSignalNs.store(now, std::memory_order_relaxed);
    pendingSignal.store(s, std::memory_order_relaxed);
    return;
  }
  if (now - firstSignalNs.load(std::memory_order_relaxed) < kRepeatNs) return;
  signal(s, SIG_DFL);
  raise(s);
}

}  // namespace

Interrupted::Interrupted(int s)
    : Error("interrupted by {} before the run finished (its temporary files were removed)",
            s == SIGINT ? "SIGINT (Ctrl-C)" : s == SIGTERM ? "SIGTERM" : strsignal(s)),
      signal_(s) {}

void InstallInterruptHandlers() {
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  // SA_RESTART: an interrupted read or write resumes instead of failing with EINTR, which the
  // file code would report as a broken file.
  sa.sa_flags = SA_RESTART;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  // Past a file-size limit (ulimit -f) the kernel sends SIGXFSZ, whose default ends the process
  // without a word and leaves temporary files; ignored, the write fails with EFBIG instead and
  // is reported like a full disk, and the temporary files are removed.
  struct sigaction ignore {};
  ignore.sa_handler = SIG_IGN;
  sigemptyset(&ignore.sa_mask);
  sigaction(SIGXFSZ, &ignore, nullptr);
}

void RequestInterrupt(int s) {
  firstSignalNs.store(MonotonicNs(), std::memory_order_relaxed);
  pendingSignal.store(s, std::memory_order_relaxed);
}
void ClearInterrupt() { pendingSignal.store(0, std::memory_order_relaxed); }
int InterruptSignal() { return pendingSignal.load(std::memory_order_relaxed); }

}  // namespace smoe
