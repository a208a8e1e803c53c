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

// The leaf arrays (KernelBvhLeaves) list the leaves in depth-first order, every node's leaf
// range is exactly the leaves below it, and the arrays hold the leaves' own bound data.
TEST(KernelBvh, LeafRangesCoverExactlyTheLeavesBelowEachNode) {
  Rng rng(8);
  std::vector<KernelExtent> ext(777);
  for (auto& e : ext) {
    e.mean = Vec3f(rng.Uniform(), rng.Uniform(), rng.Uniform()) * 5.f;
    e.dir = Vec3f(rng.Uniform(), rng.Uniform(), rng.Uniform());
    e.box.Extend(e.mean);
    e.logPeak = rng.Uniform(), e.logPeakX = rng.Uniform();
    e.varX = 0.1f + rng.Uniform(), e.varD = 0.1f + rng.Uniform();
  }
  std::vector<int> order;
  const KernelBvh bvh = KernelBvh::Build(ext, &order);
  const KernelBvhLeaves& L = bvh.leaves;
  ASSERT_EQ(L.node.size(), size_t(bvh.leafCount));
  ASSERT_EQ(L.peak.size(), size_t(bvh.leafCount));
  int kernels = 0;
  for (int l = 0; l < bvh.leafCount; ++l) {
    const KernelBvhNode& n = bvh.nodes[size_t(L.node[size_t(l)])];
    ASSERT_GT(n.count, 0);
    EXPECT_EQ(n.leafBegin, l);
    EXPECT_EQ(n.leafEnd, l + 1);
    EXPECT_EQ(n.first, kernels) << "leaves in depth-first order hold consecutive kernels";
    kernels += n.count;
    for (int j = 0; j < 3; ++j) {
      EXPECT_EQ(L.meanMin[j][size_t(l)], n.meanBox.min[j]);
      EXPECT_EQ(L.dirMax[j][size_t(l)], n.dirBox.max[j]);
    }
    EXPECT_EQ(L.peak[size_t(l)], n.logCount + n.maxLogPeak);
    EXPECT_EQ(L.invVarD[size_t(l)], n.invVarD);
  }
  EXPECT_EQ(kernels, 777);
  // Inner nodes: the range of the left child followed by the right child's.
  for (size_t i = 0; i < bvh.nodes.size(); ++i) {
    const KernelBvhNode& n = bvh.nodes[i];
    if (n.count > 0) continue;
    const KernelBvhNode& left = bvh.nodes[i + 1];
    const KernelBvhNode& right = bvh.nodes[size_t(n.right)];
    EXPECT_EQ(n.leafBegin, left.leafBegin);
    EXPECT_EQ(left.leafEnd, right.leafBegin);
    EXPECT_EQ(n.leafEnd, right.leafEnd);
    int below = 0;
    for (int l = n.leafBegin; l < n.leafEnd; ++l) below += bvh.nodes[size_t(L.node[size_t(l)])].count;
    EXPECT_EQ(below, n.kernels);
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
