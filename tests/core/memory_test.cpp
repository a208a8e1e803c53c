#include "smoe/core/memory.h"

#include <gtest/gtest.h>

#include <cstring>
#include <memory>

namespace smoe {
namespace {

TEST(Memory, ResidentBytesSeesTouchedPages) {
  const int64_t before = ResidentBytes();
  ASSERT_GT(before, 0);
  constexpr size_t kBytes = size_t(64) << 20;
  std::unique_ptr<char[]> block(new char[kBytes]);
  std::memset(block.get(), 1, kBytes);  // touch every page
  const int64_t after = ResidentBytes();
  EXPECT_GE(after - before, int64_t(kBytes) / 2) << "64 MiB touched, RSS " << before << " -> " << after;
  EXPECT_EQ(block[kBytes - 1], 1);
}

// The allocator policy the command-line tool sets: glibc must accept both settings (mallopt
// returns 1). Its effect on page faults is measured in bench/ (BENCHMARKS.md, preprocessing),
// not here: glibc's dynamic thresholds make a small in-process check depend on earlier tests.
TEST(Memory, AllocatorPolicyIsAccepted) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer replaces malloc; the glibc policy does not apply";
#elif defined(__GLIBC__)
  EXPECT_TRUE(ReuseFreedMemory());
  EXPECT_TRUE(ReuseFreedMemory(/*oneArena=*/true));
  std::unique_ptr<char[]> block(new char[size_t(16) << 20]);  // allocation still works under it
  std::memset(block.get(), 2, size_t(16) << 20);
  EXPECT_EQ(block[123], 2);
#else
  EXPECT_FALSE(ReuseFreedMemory());
#endif
}

}  // namespace
}  // namespace smoe
