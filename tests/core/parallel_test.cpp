#include "smoe/core/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <vector>

namespace smoe {

TEST(Parallel, ChunksCoverRangeOnceWithFixedBoundaries) {
  for (int threads : {1, 2}) {
    ThreadLimit limit(threads);
    std::vector<std::atomic<int>> seen(1003);
    std::vector<int64_t> starts(1003, -1);
    ParallelFor(1003, 100, [&](int64_t b, int64_t e) {
      EXPECT_EQ(b % 100, 0);
      EXPECT_EQ(e, std::min<int64_t>(b + 100, 1003));
      for (int64_t i = b; i < e; ++i) seen[i]++;
    });
    for (auto& s : seen) EXPECT_EQ(s.load(), 1);
  }
}

TEST(Parallel, TilesCoverImageOnce) {
  std::vector<std::atomic<int>> seen(37 * 21);
  ParallelForTiles(37, 21, 8, [&](int x0, int y0, int x1, int y1) {
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) seen[y * 37 + x]++;
  });
  for (auto& s : seen) EXPECT_EQ(s.load(), 1);
}

}  // namespace smoe
