#pragma once
// The regression's vectorised kernel loops (regression_kernels.cpp, built with its own flags
// and cloned per instruction set) and the accumulators they fill, as regression.cpp uses them.
// Not installed: only src/model/ includes it.
#include <cstdint>
#include <limits>
#include <vector>

#include "smoe/model/kernel_bvh.h"
#include "smoe/model/regression.h"

namespace smoe::regression_detail {

constexpr float kNegInf = -std::numeric_limits<float>::infinity();
constexpr int kChunk = 64;       // kernels evaluated per streaming step
constexpr int kScanLeaves = 64;  // subtrees of at most this many leaves are scanned by LeafScan

inline float Clamp01(float v) {
  v = v < 0.0f ? 0.0f : v;
  return v > 1.0f ? 1.0f : v;
}

// Per-point running accumulators of the streaming log-sum-exp.
//   6-D gates (shift maxLw): sumW, r, g, b, and swc = sum_k w_k exp(-c_k) with c_k = logNorm_k -
//   logNormX_k, which is the direction support D of regression.h without an exp per kernel:
//   exp(lwx_k - |z_d|^2 / 2) = exp(lw_k - c_k), so D = swc e^maxLw / (sumWx e^maxLx).
//   Position-marginal gates (shift maxLx): sumWx, and the direction-marginalised colour rx, gx, bx
//   (accumulated only in the second pass, for the few points that need it).
struct Acc {
  std::vector<float> maxLw, sumW, r, g, b, swc;
  std::vector<float> maxLx, sumWx, rx, gx, bx;
  // lamb: the position-marginal weights; colours: also the direction-marginalised colours
  // (only Accumulate's kMarginalColours reads or rescales them).
  void Reset(int n, bool lamb, bool colours = false) {
    auto init = [n](std::vector<float>& v, float x) { v.assign(n, x); };
    init(maxLw, kNegInf), init(sumW, 0.f), init(r, 0.f), init(g, 0.f), init(b, 0.f), init(swc, 0.f);
    if (lamb) init(maxLx, kNegInf), init(sumWx, 0.f);
    if (colours) init(rx, 0.f), init(gx, 0.f), init(bx, 0.f);
  }
};

// What Accumulate adds: kGates the 6-D gates and experts only; kSupport also the
// position-marginal weights (the direction support D of the Lambertian fallback); kMarginalColours
// also the direction-marginalised colours (the fallback's second pass, for the few points that
// need it).
enum class AccumulateMode { kGates, kSupport, kMarginalColours };

// Log weights of kernels [0, m) at all n points (SoA u with the given stride, rows of ld floats
// in lw, position marginals in lwx), logOffset added to every one.
void LogWeights(const KernelEval* ks, int m, const float* u, int n, int stride, float logOffset, float* lw,
                float* lwx, int ld);

// Adds rows of log weights of kernels [0, m) into the accumulators (rescaling where a new
// maximum appears); chunkMax and chunkMaxX are n floats of working memory. A kernel whose log
// weights are more than `negligible` nats below a block's running maxima at all of its
// RegressionStats::kBlockPoints points is skipped there (+inf: never). Returns the kernel-block
// pairs so skipped.
int64_t Accumulate(const KernelEval* ks, int m, const float* u, int n, int stride, AccumulateMode mode,
                   float negligible, const float* lw, const float* lwx, int ld, float* chunkMax, float* chunkMaxX,
                   Acc& a);

// The node bound of kernel_bvh.h for the leaves [l0, l0 + m), m <= kScanLeaves, at once (one lane
// per leaf): writes the leaves whose bound exceeds their budget to reached (leaf indices; returns
// their count) and adds the skipped ones' weights relative to the totals, exp(bound - total), to
// sums[0] (6-D) and sums[1] (position marginals), as the node traversal adds them. Whole blocks
// of kPad leaves (KernelBvhLeaves is padded past its end) in GCC vectors, and the skipped
// weights summed in registers: plain loops of m iterations ran mostly in their scalar
// remainders, and per-leaf results passed through memory stalled on store forwarding (a wide
// store read back as scalars).
int LeafScan(const KernelBvhLeaves& L, int l0, int m, const Bounds3f& Q, const Bounds3f& R, float budget,
             float budgetX, float total, float totalX, bool lamb, int* reached, double* sums);

}  // namespace smoe::regression_detail
