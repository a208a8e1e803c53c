#include "smoe/core/memory.h"

#include <gtest/gtest.h>

#include <cstring>
#include <memory>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace smoe {
namespace {

// The compiler may not drop an allocation, or the stores into it, that this has seen.
void KeepAlive(const void* p) { asm volatile("" : : "r"(p) : "memory"); }

TEST(Memory, ResidentBytesSeesTouchedPages) {
  const int64_t before = ResidentBytes();
  ASSERT_GT(before, 0);
  constexpr size_t kBytes = size_t(64) << 20;
  std::unique_ptr<char[]> block(new char[kBytes]);
  std::memset(block.get(), 1, kBytes);  // touch every page
  KeepAlive(block.get());
  const int64_t after = ResidentBytes();
  EXPECT_GE(after - before, int64_t(kBytes) / 2) << "64 MiB touched, RSS " << before << " -> " << after;
  // Bytes, not pages or KiB: the growth is not far above what was touched either.
  EXPECT_LE(after - before, 2 * int64_t(kBytes)) << "64 MiB touched, RSS " << before << " -> " << after;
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
  // Under it a 16 MiB block (below the 32 MiB mmap threshold) comes from the heap, which keeps
  // it for reuse once freed, rather than from an mmap of its own.
  const struct mallinfo2 before = mallinfo2();
  std::unique_ptr<char[]> block(new char[size_t(16) << 20]);
  KeepAlive(block.get());
  const struct mallinfo2 held = mallinfo2();
  EXPECT_GE(held.uordblks - before.uordblks, size_t(16) << 20);
  EXPECT_EQ(held.hblkhd, before.hblkhd);
#else
  EXPECT_FALSE(ReuseFreedMemory());
#endif
}

}  // namespace
}  // namespace smoe
