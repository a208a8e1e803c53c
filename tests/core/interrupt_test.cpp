#include "smoe/core/interrupt.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <time.h>
#include <unistd.h>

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

// The handler installed by the `smoe` command records the signal instead of ending the process,
// and a repeat within half a second (the same request delivered twice) does not end it either.
TEST(Interrupt, HandlerRecordsTheSignal) {
  ClearOnExit clear;
  struct sigaction beforeTerm {}, beforeInt {};
  sigaction(SIGTERM, nullptr, &beforeTerm);
  sigaction(SIGINT, nullptr, &beforeInt);
  InstallInterruptHandlers();
  ASSERT_EQ(raise(SIGTERM), 0);
  EXPECT_EQ(InterruptSignal(), SIGTERM);
  ASSERT_EQ(raise(SIGTERM), 0);
  EXPECT_EQ(InterruptSignal(), SIGTERM);
  sigaction(SIGTERM, &beforeTerm, nullptr);
  sigaction(SIGINT, &beforeInt, nullptr);
}

// What the death test below runs in its child: the first SIGTERM is recorded, a second one
// 0.6 s later must end the process.
[[noreturn]] void SignalTwiceApart() {
  InstallInterruptHandlers();
  raise(SIGTERM);
  if (InterruptSignal() != SIGTERM) _exit(3);
  const timespec wait{0, 600'000'000};
  nanosleep(&wait, nullptr);
  raise(SIGTERM);
  _exit(4);  // not reached when the second signal ended the process
}

// A second signal later than that ends the process with the signal's default action.
TEST(InterruptDeathTest, SecondSignalEndsTheProcess) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(SignalTwiceApart(), ::testing::KilledBySignal(SIGTERM), "");
}

}  // namespace
}  // namespace smoe
