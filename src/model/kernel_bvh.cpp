// Kernel BVH construction: recursive median split of the position means on the longest axis.
#include "smoe/model/kernel_bvh.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "smoe/core/error.h"

namespace smoe {
namespace {

struct Builder {
  const std::vector<KernelExtent>& ext;
  std::vector<int>& idx;
  std::vector<KernelBvhNode>& nodes;
  int leaves = 0;

  int Build(int begin, int end, int depth) {
    const int self = static_cast<int>(nodes.size());
    nodes.emplace_back();
    KernelBvhNode n;
    n.maxLogPeak = -std::numeric_limits<float>::infinity();
    n.maxLogPeakX = -std::numeric_limits<float>::infinity();
    float maxVarX = 0.f, maxVarD = 0.f;
    for (int i = begin; i < end; ++i) {
      const KernelExtent& e = ext[idx[i]];
      n.box.Extend(e.box);
      n.meanBox.Extend(e.mean);
      n.dirBox.Extend(e.dir);
      n.maxLogPeak = std::max(n.maxLogPeak, e.logPeak);
      n.maxLogPeakX = std::max(n.maxLogPeakX, e.logPeakX);
      maxVarX = std::max(maxVarX, e.varX);
      maxVarD = std::max(maxVarD, e.varD);
    }
    n.invVarX = maxVarX > 0.f ? 1.f / maxVarX : 0.f;
    n.invVarD = maxVarD > 0.f ? 1.f / maxVarD : 0.f;
    n.kernels = end - begin;
    n.logCount = std::log(static_cast<float>(n.kernels));
    // The stack of ForEachLeafOverlapping holds at most depth + 1 entries; median splits keep
    // the depth at log2(K / kLeafSize) + 1, far below 60 for any kernel count that fits in memory.
    if (end - begin <= KernelBvh::kLeafSize || depth >= 60) {
      n.first = begin;
      n.count = end - begin;
      n.leafBegin = leaves, n.leafEnd = leaves + 1;
      nodes[self] = n;
      ++leaves;
      return self;
    }
    const Vec3f extent = n.meanBox.Extent();
    int axis = 0;
    if (extent[1] > extent[axis]) axis = 1;
    if (extent[2] > extent[axis]) axis = 2;
    const int mid = begin + (end - begin) / 2;
    // Ties broken by original index so the order is deterministic.
    std::nth_element(idx.begin() + begin, idx.begin() + mid, idx.begin() + end, [&](int a, int b) {
      const float ka = ext[a].mean[axis], kb = ext[b].mean[axis];
      return ka < kb || (ka == kb && a < b);
    });
    n.leafBegin = leaves;
    nodes[self] = n;
    Build(begin, mid, depth + 1);
    const int right = Build(mid, end, depth + 1);
    nodes[self].right = right;
    nodes[self].first = self + 1;
    nodes[self].leafEnd = leaves;
    return self;
  }
};

}  // namespace

KernelBvh KernelBvh::Build(const std::vector<KernelExtent>& extents, std::vector<int>* order) {
  KernelBvh bvh;
  std::vector<int> idx(extents.size());
  std::iota(idx.begin(), idx.end(), 0);
  if (!extents.empty()) {
    bvh.nodes.reserve(2 * extents.size() / kLeafSize + 2);
    Builder b{extents, idx, bvh.nodes};
    b.Build(0, static_cast<int>(extents.size()), 0);
    bvh.leafCount = b.leaves;
  }
  KernelBvhLeaves& L = bvh.leaves;
  for (const KernelBvhNode& n : bvh.nodes) {
    if (n.count == 0) continue;
    // The leaf's whitened bound (kernel_bvh.h), in double; alpha is shrunk by 1e-4 so that
    // float rounding never makes the bound unsafe (as the variances of the node bounds).
    Mat3d S = Mat3d::Zero();
    for (int i = n.first; i < n.first + n.count; ++i) S += extents[idx[i]].covX.cast<double>();
    S /= n.count;
    Eigen::LLT<Mat3d> llt(S);
    Mat3d W = Mat3d::Zero();
    if (llt.info() == Eigen::Success) {
      const Mat3d Linv = Mat3d(llt.matrixL()).inverse();
      double lmax = 0;
      for (int i = n.first; i < n.first + n.count; ++i) {
        const Mat3d A = Linv * extents[idx[i]].covX.cast<double>() * Linv.transpose();
        Eigen::SelfAdjointEigenSolver<Mat3d> es;
        es.computeDirect(0.5 * (A + A.transpose()), Eigen::EigenvaluesOnly);
        lmax = std::max(lmax, es.eigenvalues().maxCoeff());
      }
      if (lmax > 0 && std::isfinite(lmax) && Linv.allFinite()) W = std::sqrt((1 - 1e-4) / lmax) * Linv;
    }
    for (int r = 0; r < 3; ++r) {
      double lo = std::numeric_limits<double>::infinity(), hi = -lo;
      for (int i = n.first; i < n.first + n.count; ++i) {
        const double p = W.row(r).dot(extents[idx[i]].mean.cast<double>());
        lo = std::min(lo, p), hi = std::max(hi, p);
      }
      for (int j = 0; j < 3; ++j) L.white[3 * r + j].push_back(static_cast<float>(W(r, j)));
      L.whiteMin[r].push_back(static_cast<float>(lo)), L.whiteMax[r].push_back(static_cast<float>(hi));
    }
    for (int j = 0; j < 3; ++j) {
      L.meanMin[j].push_back(n.meanBox.min[j]), L.meanMax[j].push_back(n.meanBox.max[j]);
      L.dirMin[j].push_back(n.dirBox.min[j]), L.dirMax[j].push_back(n.dirBox.max[j]);
    }
    L.peak.push_back(n.logCount + n.maxLogPeak), L.peakX.push_back(n.logCount + n.maxLogPeakX);
    L.invVarX.push_back(n.invVarX), L.invVarD.push_back(n.invVarD);
    L.node.push_back(static_cast<int>(&n - bvh.nodes.data()));
  }
  for (int t = 0; t < KernelBvhLeaves::kPad; ++t) {
    for (int j = 0; j < 3; ++j) {
      L.meanMin[j].push_back(0.f), L.meanMax[j].push_back(0.f), L.dirMin[j].push_back(0.f), L.dirMax[j].push_back(0.f);
      L.whiteMin[j].push_back(0.f), L.whiteMax[j].push_back(0.f);
    }
    for (int j = 0; j < 9; ++j) L.white[j].push_back(0.f);
    L.peak.push_back(0.f), L.peakX.push_back(0.f), L.invVarX.push_back(0.f), L.invVarD.push_back(0.f);
  }
  if (order) *order = std::move(idx);
  return bvh;
}

}  // namespace smoe
