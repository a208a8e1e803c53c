#pragma once
/// Progress with an ETA on stderr, only when stderr is a terminal and not quiet. Thread safe.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace smoe {

class Progress {
 public:
  Progress(std::string label, int64_t total);
  ~Progress();  ///< Finishes the line.
  /// Counts n more units done. Throws Interrupted when an interruption is pending
  /// (core/interrupt.h), so every loop with progress stops at Ctrl-C.
  void Add(int64_t n = 1);
  void Done();
 private:
  void Print(bool final);
  std::string label_;
  int64_t total_;
  std::atomic<int64_t> done_{0};
  std::chrono::steady_clock::time_point start_, lastPrint_;
  std::mutex mutex_;
  bool enabled_ = false, finished_ = false;
};

}  // namespace smoe
