#pragma once
/// Cooperative interruption: the `smoe` command turns the first SIGINT (Ctrl-C) or SIGTERM into
/// a request that long loops honour at their next unit of work (every Progress::Add, every fit
/// iteration) by throwing Interrupted. The stack then unwinds as for any error, so temporary
/// files (WriteAtomically's, preprocessing's spill folder) are removed and nothing incomplete is
/// left under a final name. A second signal, half a second or more after the first, ends the
/// process at once (the default action); one sooner is taken as the same request delivered twice.
#include "smoe/core/error.h"

namespace smoe {

/// Thrown where an interruption request is honoured; signal() is the signal that asked.
class Interrupted : public Error {
 public:
  explicit Interrupted(int signal);
  int signal() const { return signal_; }

 private:
  int signal_;
};

/// Installs the SIGINT and SIGTERM handlers (the first signal only records itself).
void InstallInterruptHandlers();
/// Records an interruption request as the handler does (tests; thread and signal safe).
void RequestInterrupt(int signal);
/// Forgets a request (tests).
void ClearInterrupt();
/// The signal of the pending request, 0 when there is none.
int InterruptSignal();
/// Throws Interrupted when a request is pending.
inline void ThrowIfInterrupted() {
  if (const int s = InterruptSignal()) throw Interrupted(s);
}

}  // namespace smoe
