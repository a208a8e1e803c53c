#include "smoe/core/parallel.h"

#include <gtest/gtest.h>
#include <signal.h>

#include <atomic>
#include <stdexcept>
#include <vector>

#include "smoe/core/error.h"
#include "smoe/core/interrupt.h"

namespace smoe {

// ParallelForEach runs every item and rethrows the exception of the lowest index with its own
// type: an Interrupted from a worker stays an Interrupted (smoe exits 130, not 1).
TEST(Parallel, ForEachRethrowsTheLowestIndexWithItsType) {
  for (int threads : {1, 2}) {
    ThreadLimit limit(threads);
    std::vector<std::atomic<int>> ran(40);
    try {
      ParallelForEach(40, [&](int64_t i) {
        ran[size_t(i)]++;
        if (i == 7) throw Interrupted(SIGINT);
        if (i == 30) throw Error("item 30");
      });
      ADD_FAILURE() << "nothing thrown";
    } catch (const Interrupted& e) {
      EXPECT_EQ(e.signal(), SIGINT);
    }
    for (auto& r : ran) EXPECT_EQ(r.load(), 1);
    try {
      ParallelForEach(40, [&](int64_t i) {
        if (i == 3) throw Error("item 3");
        if (i == 9) throw Interrupted(SIGTERM);
      });
      ADD_FAILURE() << "nothing thrown";
    } catch (const Interrupted&) {
      ADD_FAILURE() << "the lowest index is item 3's Error";
    } catch (const Error& e) {
      EXPECT_STREQ(e.what(), "item 3");
    }
  }
}

TEST(Parallel, ChunksCoverRangeOnceWithFixedBoundaries) {
  for (int threads : {1, 2}) {
    ThreadLimit limit(threads);
    std::vector<std::atomic<int>> seen(1003);
    ParallelFor(1003, 100, [&](int64_t b, int64_t e) {
      EXPECT_EQ(b % 100, 0);
      EXPECT_EQ(e, std::min<int64_t>(b + 100, 1003));
      for (int64_t i = b; i < e; ++i) seen[i]++;
    });
    for (auto& s : seen) EXPECT_EQ(s.load(), 1);
  }
}

// ThreadLocal: threads working at the same time never share a T, one thread keeps its T within
// an item, no more Ts are made than there are slots, and they die with the owner (not with the
// threads, which TBB keeps until the process exits).
namespace {
struct Counted {
  static std::atomic<int> alive;
  std::atomic<int> users{0};
  Counted() { ++alive; }
  ~Counted() { --alive; }
};
std::atomic<int> Counted::alive{0};
}  // namespace

TEST(Parallel, ThreadLocalGivesEachThreadItsOwnAndDiesWithItsOwner) {
  for (int threads : {1, 2}) {
    ThreadLimit limit(threads);
    ASSERT_EQ(Counted::alive.load(), 0);
    {
      ThreadLocal<Counted> local;
      std::atomic<int> shared{0};
      ParallelFor(2000, 1, [&](int64_t, int64_t) {
        Counted& c = local.Get();
        if (c.users.fetch_add(1) != 0) ++shared;
        volatile double x = 0;
        for (int k = 0; k < 2000; ++k) x = x + k;  // long enough for the threads to overlap
        EXPECT_EQ(&local.Get(), &c);
        c.users.fetch_sub(1);
      });
      EXPECT_EQ(shared.load(), 0);
      EXPECT_GE(Counted::alive.load(), 1);
      EXPECT_LE(Counted::alive.load(), ThreadSlots());
      // Outside any loop the caller keeps one T too, within the slots.
      Counted& mine = local.Get();
      EXPECT_EQ(&local.Get(), &mine);
      EXPECT_LE(Counted::alive.load(), ThreadSlots());
    }
    EXPECT_EQ(Counted::alive.load(), 0);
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

// The ordered pipeline: every item is worked once and consumed once, in index order, after its
// work; never more than inFlight items between work and consume (what lets callers keep results
// in slot i % inFlight); an exception in work reaches the caller.
TEST(Parallel, OrderedPipelineConsumesInOrderWithBoundedItemsInFlight) {
  for (int threads : {1, 2}) {
    for (int inFlight : {1, 3}) {
      ThreadLimit limit(threads);
      const int64_t n = 200;
      std::vector<int64_t> slot(size_t(inFlight), -1);
      std::vector<int64_t> consumed;
      std::atomic<int> live{0}, maxLive{0};
      ParallelOrdered(
          n, inFlight,
          [&](int64_t i) {
            const int now = ++live;
            int m = maxLive.load();
            while (now > m && !maxLive.compare_exchange_weak(m, now)) {}
            slot[size_t(i % inFlight)] = i * 7;
          },
          [&](int64_t i) {
            EXPECT_EQ(slot[size_t(i % inFlight)], i * 7) << "slot overwritten before item " << i << " was consumed";
            consumed.push_back(i);
            --live;
          });
      ASSERT_EQ(consumed.size(), size_t(n));
      for (int64_t i = 0; i < n; ++i) EXPECT_EQ(consumed[size_t(i)], i);
      EXPECT_LE(maxLive.load(), inFlight);
    }
  }
  EXPECT_THROW(ParallelOrdered(
                   50, 2, [](int64_t i) { if (i == 17) throw std::runtime_error("item 17"); }, [](int64_t) {}),
               std::runtime_error);
  int calls = 0;
  ParallelOrdered(0, 2, [&](int64_t) { ++calls; }, [&](int64_t) { ++calls; });
  EXPECT_EQ(calls, 0);
}

}  // namespace smoe
