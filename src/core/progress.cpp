#include "smoe/core/progress.h"

#include <unistd.h>

#include <cstdio>

#include "smoe/core/error.h"
#include "smoe/core/interrupt.h"

namespace smoe {

Progress::Progress(std::string label, int64_t total)
    : label_(std::move(label)), total_(total), start_(std::chrono::steady_clock::now()), lastPrint_(start_) {
  enabled_ = !IsQuiet() && isatty(fileno(stderr)) && total_ > 0;
}

Progress::~Progress() { Done(); }

void Progress::Add(int64_t n) {
  ThrowIfInterrupted();  // every unit of work reports here: the place to honour Ctrl-C
  done_ += n;
  if (!enabled_) return;
  auto now = std::chrono::steady_clock::now();
  std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
  if (!lock.owns_lock() || now - lastPrint_ < std::chrono::milliseconds(250)) return;
  lastPrint_ = now;
  Print(false);
}

void Progress::Done() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (enabled_) Print(true);
}

void Progress::Print(bool final) {
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const int64_t done = std::min<int64_t>(done_, total_);
  const double frac = total_ > 0 ? double(done) / double(total_) : 1.0;
  const double eta = frac > 0 ? elapsed * (1.0 - frac) / frac : 0.0;
  if (final)
    std::fprintf(stderr, "\r%s: %lld/%lld done in %.1f s\033[K\n", label_.c_str(), (long long)done, (long long)total_, elapsed);
  else
    std::fprintf(stderr, "\r%s: %lld/%lld (%3.0f%%) %.1f s, ETA %.1f s\033[K", label_.c_str(), (long long)done,
                 (long long)total_, 100.0 * frac, elapsed, eta);
  std::fflush(stderr);
}

}  // namespace smoe
