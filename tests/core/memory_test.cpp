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

}  // namespace
}  // namespace smoe
