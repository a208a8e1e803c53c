#include "smoe/core/interrupt.h"

#include <gtest/gtest.h>
#include <signal.h>

#include "smoe/core/progress.h"
#include "test_util.h"

namespace smoe {
namespace {

// Clears any request however the test ends, so no other test sees one.
struct ClearOnExit {
  ~ClearOnExit() { ClearInterrupt(); }
};

TEST(Interrupt, ProgressHonoursAPendingRequest) {
  ClearOnExit clear;
  Progress progress("test", 10);
  progress.Add();
  EXPECT_EQ(InterruptSignal(), 0);
  RequestInterrupt(SIGINT);
  try {
    progress.Add();
    ADD_FAILURE() << "Progress::Add did not throw with a request pending";
  } catch (const Interrupted& e) {
    EXPECT_EQ(e.signal(), SIGINT);
    EXPECT_NE(std::string(e.what()).find("SIGINT"), std::string::npos) << e.what();
  }
  // An Interrupted is an Error: code that reports errors reports it too.
  EXPECT_THROW(ThrowIfInterrupted(), Error);
  ClearInterrupt();
  EXPECT_NO_THROW(progress.Add());
  RequestInterrupt(SIGTERM);
  try {
    ThrowIfInterrupted();
    ADD_FAILURE() << "no throw";
  } catch (const Interrupted& e) {
    EXPECT_EQ(e.signal(), SIGTERM);
    EXPECT_NE(std::string(e.what()).find("SIGTERM"), std::string::npos) << e.what();
  }
}

// The handler installed by the `smoe` command records the signal instead of ending the process.
TEST(Interrupt, HandlerRecordsTheSignal) {
  ClearOnExit clear;
  struct sigaction beforeTerm {}, beforeInt {};
  sigaction(SIGTERM, nullptr, &beforeTerm);
  sigaction(SIGINT, nullptr, &beforeInt);
  InstallInterruptHandlers();
  ASSERT_EQ(raise(SIGTERM), 0);
  EXPECT_EQ(InterruptSignal(), SIGTERM);
  // SA_RESETHAND: the next SIGTERM would take the default action again.
  struct sigaction now {};
  sigaction(SIGTERM, nullptr, &now);
  EXPECT_EQ(now.sa_handler, SIG_DFL);
  sigaction(SIGTERM, &beforeTerm, nullptr);
  sigaction(SIGINT, &beforeInt, nullptr);
}

}  // namespace
}  // namespace smoe
