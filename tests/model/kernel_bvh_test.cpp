#include "smoe/model/kernel_bvh.h"

#include <gtest/gtest.h>

#include <set>

#include "smoe/core/rng.h"

namespace smoe {
namespace {

TEST(KernelBvh, OverlapQueryFindsExactlyTheOverlappingKernels) {
  Rng rng(4);
  std::vector<KernelExtent> ext(500);
  for (auto& e : ext) {
    e.mean = Vec3f(rng.Uniform(), rng.Uniform(), rng.Uniform()) * 10.f;
    const Vec3f h = Vec3f(rng.Uniform(), rng.Uniform(), rng.Uniform()) * 0.5f;
    e.box.Extend(Vec3f(e.mean - h));
    e.box.Extend(Vec3f(e.mean + h));
  }
  std::vector<int> order;
  const KernelBvh bvh = KernelBvh::Build(ext, &order);
  ASSERT_EQ(order.size(), ext.size());
  EXPECT_EQ(std::set<int>(order.begin(), order.end()).size(), ext.size());
  EXPECT_EQ(bvh.nodes[0].kernels, 500);
  for (int q = 0; q < 50; ++q) {
    Bounds3f box;
    const Vec3f c = Vec3f(rng.Uniform(), rng.Uniform(), rng.Uniform()) * 10.f;
    box.Extend(c);
    box.Extend(Vec3f(c + Vec3f::Constant(0.3f)));
    std::set<int> found;
    bvh.ForEachLeafOverlapping(box, [&](int first, int count) {
      for (int i = first; i < first + count; ++i)
        if (KernelBvh::Overlaps(ext[order[i]].box, box)) found.insert(order[i]);
    });
    std::set<int> want;
    for (int i = 0; i < 500; ++i)
      if (KernelBvh::Overlaps(ext[i].box, box)) want.insert(i);
    EXPECT_EQ(found, want);
  }
}

TEST(KernelBvh, EmptyAndDeterministic) {
  std::vector<int> order;
  EXPECT_TRUE(KernelBvh::Build({}, &order).nodes.empty());
  std::vector<KernelExtent> ext(100);
  for (int i = 0; i < 100; ++i) ext[i].mean = Vec3f(float(i % 7), 0.f, 0.f), ext[i].box.Extend(ext[i].mean);
  std::vector<int> a, b;
  KernelBvh::Build(ext, &a);
  KernelBvh::Build(ext, &b);
  EXPECT_EQ(a, b);
}

}  // namespace
}  // namespace smoe
