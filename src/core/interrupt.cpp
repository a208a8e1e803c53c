#include "smoe/core/interrupt.h"

#include <signal.h>
#include <string.h>

#include <atomic>

namespace smoe {
namespace {

// Lock-free, so storing it is async-signal-safe (C++17 [support.signal]).
std::atomic<int> pendingSignal{0};
static_assert(std::atomic<int>::is_always_lock_free);

extern "C" void OnSignal(int s) { pendingSignal.store(s, std::memory_order_relaxed); }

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
  // file code would report as a broken file. SA_RESETHAND: the next signal takes the default
  // action, so a second Ctrl-C ends a run that reaches no check (one long step) at once.
  sa.sa_flags = SA_RESTART | SA_RESETHAND;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

void RequestInterrupt(int s) { pendingSignal.store(s, std::memory_order_relaxed); }
void ClearInterrupt() { pendingSignal.store(0, std::memory_order_relaxed); }
int InterruptSignal() { return pendingSignal.load(std::memory_order_relaxed); }

}  // namespace smoe
