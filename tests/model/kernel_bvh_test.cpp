#include "smoe/model/kernel_bvh.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <limits>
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
  // The float arrays are padded past the last leaf for whole-block vector loops.
  ASSERT_EQ(L.peak.size(), size_t(bvh.leafCount + KernelBvhLeaves::kPad));
  ASSERT_EQ(L.white[8].size(), size_t(bvh.leafCount + KernelBvhLeaves::kPad));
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

// The leaves' whitened bound (kernel_bvh.h): at any point x, the squared distances of the
// whitened coordinates W_r x to the intervals of the leaf's whitened means never exceed the
// position Mahalanobis distance of any kernel of the leaf; and for flat kernels on tilted planes
// (surfaces) it is far tighter than the isotropic |x - mu|^2 / lambda_max at points off the plane.
TEST(KernelBvh, WhitenedLeafBoundNeverExceedsTheMahalanobisDistance) {
  Rng rng(12);
  const int K = 400;
  std::vector<KernelExtent> ext(K);
  std::vector<Mat3d> cov(K);
  for (int k = 0; k < K; ++k) {
    // Four tilted planes; kernels flat along each plane's normal, with varied sizes.
    const int plane = k % 4;
    const Mat3d R = Eigen::AngleAxisd(0.3 + 0.7 * plane, Vec3d(1, 2, plane).normalized()).toRotationMatrix();
    const double s = 0.05 + 0.1 * rng.UniformDouble();
    const Vec3d sd(s, s * (0.5 + rng.UniformDouble()), s * 0.02);
    cov[k] = R * sd.cwiseAbs2().asDiagonal() * R.transpose();
    const Vec3d mu = R * Vec3d(rng.UniformDouble() * 2, rng.UniformDouble() * 2, 0.01 * rng.Normal()) + Vec3d(plane, 0, 0);
    KernelExtent& e = ext[k];
    e.mean = mu.cast<float>();
    e.box.Extend(e.mean);
    e.covX = cov[k].cast<float>();
    e.varX = static_cast<float>(Eigen::SelfAdjointEigenSolver<Mat3d>(cov[k]).eigenvalues().maxCoeff());
  }
  std::vector<int> order;
  const KernelBvh bvh = KernelBvh::Build(ext, &order);
  const KernelBvhLeaves& L = bvh.leaves;
  int checked = 0, tighter = 0, informative = 0;
  for (int l = 0; l < bvh.leafCount; ++l) {
    const KernelBvhNode& n = bvh.nodes[size_t(L.node[size_t(l)])];
    for (int trial = 0; trial < 40; ++trial) {
      // Points near the leaf's first kernel, off its plane by up to 10 of its normal deviations.
      const Vec3d c = ext[order[n.first]].mean.cast<double>();
      const Vec3d x = c + 0.2 * Vec3d(rng.Normal(), rng.Normal(), rng.Normal());
      double white = 0;
      for (int r = 0; r < 3; ++r) {
        double p = 0;
        for (int j = 0; j < 3; ++j) p += double(L.white[3 * r + j][size_t(l)]) * x[j];
        const double gap = std::max({double(L.whiteMin[r][size_t(l)]) - p, p - double(L.whiteMax[r][size_t(l)]), 0.0});
        white += gap * gap;
      }
      informative += white > 1.0;
      double isotropic = std::numeric_limits<double>::infinity();
      for (int i = n.first; i < n.first + n.count; ++i) {
        const int k = order[i];
        const Vec3d e = x - ext[k].mean.cast<double>();
        const double maha = e.dot(cov[k].ldlt().solve(e));
        EXPECT_LE(white, maha * (1 + 1e-6) + 1e-9) << "leaf " << l << " kernel " << k;
        isotropic = std::min(isotropic, e.squaredNorm() / double(ext[k].varX));
        ++checked;
      }
      tighter += white > 2 * isotropic + 1;
    }
  }
  EXPECT_GT(checked, 1000);
  EXPECT_GT(informative, bvh.leafCount * 40 / 3) << "the whitened bound is rarely above 1: W is (nearly) zero";
  EXPECT_GT(tighter, bvh.leafCount * 40 / 4) << "the whitened bound is seldom tighter than the isotropic one";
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
