#pragma once
/// A compact bounding-volume hierarchy over the kernels of one object.
///
/// Built over kernels' position means by median splits of the longest axis; leaves hold up to
/// kLeafSize consecutive kernels (the caller stores kernels in the BVH's order, so a leaf is a
/// contiguous range). Every node keeps, for its kernels:
///   box        union of the truncated position extents (a query box that misses it can skip it);
///   meanBox    box of the position means; dirBox: box of the direction means;
///   maxLogPeak max log of the kernel's unnormalised gate weight at its mean, log pi + log N(0);
///   invVarX    1 / the largest eigenvalue of any Sigma_xx below (and invVarD for Sigma_dd).
/// The last three give a safe upper bound on the gate weight of any kernel below the node at
/// any point u whose position lies in a box Q and whose direction lies in a box R:
///   log w_k(u) <= maxLogPeak - 0.5 * max(dist(Q, meanBox)^2 * invVarX, dist(R, dirBox)^2 * invVarD),
/// because the Mahalanobis distance in 6-D is at least the one of either marginal (the marginal
/// quadratic form minimises the joint one over the other variables) and a quadratic form is at
/// least |e|^2 / lambda_max.
///
/// Leaves also keep a whitened bound, which follows the flat, anisotropic kernels of surfaces
/// (a query box just in front of or behind a leaf's surface is close in Euclidean distance but
/// far in Mahalanobis terms). With S the mean of the leaf's Sigma_xx,k, S = L L^T, and
/// alpha = min_k 1 / lambda_max(L^-1 Sigma_xx,k L^-T), every kernel satisfies Sigma_xx,k <= S / alpha,
/// so e^T Sigma_xx,k^-1 e >= |W e|^2 with W = sqrt(alpha) L^-1. Over x in Q and the leaf's means,
/// each coordinate r of W (x - mu_k) lies in (W_r Q) - [min_k W_r mu_k, max_k W_r mu_k], so
///   dist_Mahalanobis^2 >= sum_r gap(W_r Q, [min_k W_r mu_k, max_k W_r mu_k])^2
/// (interval arithmetic: W_r Q is W_r c +- sum_j |W_rj| h_j for Q's centre c and half extents h).
#include <cstdint>
#include <vector>

#include "smoe/core/math.h"

namespace smoe {

struct KernelBvhNode {
  Bounds3f box, meanBox, dirBox;
  float maxLogPeak = 0.f;
  float maxLogPeakX = 0.f;  ///< Same for the position marginal, log pi + log N(mu_x; mu_x, Sigma_xx).
  float invVarX = 0.f, invVarD = 0.f;
  int first = 0;   ///< Leaf: first kernel. Inner: index of the left child (always node index + 1).
  int count = 0;   ///< Leaf: kernel count (> 0). Inner: 0.
  int right = -1;  ///< Inner: index of the right child.
  int kernels = 0; ///< Kernels below this node.
  float logCount = 0.f;  ///< log(kernels).
  int leafBegin = 0, leafEnd = 0;  ///< The leaves below, as a range of KernelBvh::leaves (DFS order).
};

/// Every leaf's bound data (KernelBvhNode's meanBox, dirBox, logCount + maxLogPeak(X), invVarX,
/// invVarD) in structure-of-arrays form, in depth-first order, so that the leaves of any subtree
/// are a contiguous range that a vectorised loop can test at once. The float arrays have kPad
/// entries (zeros) past the last leaf, so such a loop may read whole blocks of kPad leaves.
struct KernelBvhLeaves {
  static constexpr int kPad = 16;
  std::vector<float> meanMin[3], meanMax[3], dirMin[3], dirMax[3];
  std::vector<float> peak, peakX, invVarX, invVarD;
  /// The whitened bound (above): W row-major (white[3 r + j] = W_rj; all 0: no bound) and the
  /// intervals of the means' whitened coordinates.
  std::vector<float> white[9], whiteMin[3], whiteMax[3];
  std::vector<int> node;  ///< Index into KernelBvh::nodes.
};

/// What the BVH needs to know of one kernel.
struct KernelExtent {
  Vec3f mean, dir;       ///< Position and direction means.
  Bounds3f box;          ///< Truncated position extent.
  float logPeak = 0.f;   ///< log pi + log N(mu; mu, Sigma_uu).
  float logPeakX = 0.f;  ///< log pi + log N(mu_x; mu_x, Sigma_xx).
  float varX = 0.f, varD = 0.f;  ///< Largest eigenvalues of Sigma_xx and Sigma_dd.
  Mat3f covX = Mat3f::Zero();    ///< Sigma_xx (the leaves' whitened bound).
};

struct KernelBvh {
  static constexpr int kLeafSize = 8;
  std::vector<KernelBvhNode> nodes;  ///< nodes[0] is the root (empty when there are no kernels).
  KernelBvhLeaves leaves;
  int leafCount = 0;

  /// Builds over extents; writes into order the kernel permutation (order[i] = original index of
  /// the i-th kernel in BVH order). Deterministic.
  static KernelBvh Build(const std::vector<KernelExtent>& extents, std::vector<int>* order);

  /// Calls leaf(first, count) for every leaf whose box overlaps q (in depth-first order).
  template <typename F>
  void ForEachLeafOverlapping(const Bounds3f& q, F&& leaf) const {
    if (nodes.empty()) return;
    int stack[64];
    int sp = 0;
    stack[sp++] = 0;
    while (sp > 0) {
      const KernelBvhNode& n = nodes[stack[--sp]];
      if (!Overlaps(n.box, q)) continue;
      if (n.count > 0) {
        leaf(n.first, n.count);
      } else {
        const int self = static_cast<int>(&n - nodes.data());
        stack[sp++] = n.right;
        stack[sp++] = self + 1;
      }
    }
  }

  static bool Overlaps(const Bounds3f& a, const Bounds3f& b) {
    return (a.min.array() <= b.max.array()).all() && (b.min.array() <= a.max.array()).all();
  }
  /// Squared distance between two boxes (0 when they overlap).
  static float Distance2(const Bounds3f& a, const Bounds3f& b) {
    const Eigen::Array3f gap = (a.min.array() - b.max.array()).cwiseMax(b.min.array() - a.max.array()).cwiseMax(0.f);
    return gap.matrix().squaredNorm();
  }
};

}  // namespace smoe
