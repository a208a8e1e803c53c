// The regression's vectorised kernel loops (declared in regression_kernels.h, used by
// regression.cpp): log weights, the streaming log-sum-exp accumulation of gates and experts,
// and the interval bounds of the bvh cull (LeafLogWeightBounds, LeafScan). In: kernels in
// KernelEval form and points as SoA; out: the accumulators of regression_kernels.h's Acc.
// The only file built with -fno-trapping-math (CMakeLists.txt) and cloned per instruction set.
#include "regression_kernels.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "smoe/core/fast_math.h"

namespace smoe {
namespace regression_detail {

// GCC clones the kernel loops per instruction set (AVX-512, AVX2, baseline). Clang, which only
// the fuzz build uses (`make fuzz`), cannot clone function templates (clang 14), so there they
// compile once for the baseline; the shuffles are spelled in each compiler's vector extension.
#if defined(__clang__)
#define SMOE_KERNEL_CLONES
#define SMOE_SHUFFLE(v, ...) __builtin_shufflevector(v, v, __VA_ARGS__)
#else
#define SMOE_KERNEL_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#define SMOE_SHUFFLE(v, ...) __builtin_shuffle(v, BlockIdx{__VA_ARGS__})
#endif

// Log weights of kernels [0, m) at all n points (rows of ld floats). The body is written so that
// the loop over points vectorises; target_clones lets it use AVX2 where the CPU has it.
SMOE_KERNEL_CLONES
void LogWeights(const KernelEval* ks, int m, const float* __restrict u, int n, int stride, float logOffset,
                float* __restrict lw, float* __restrict lwx, int ld) {
  const float* __restrict u0 = u;
  const float* __restrict u1 = u + stride;
  const float* __restrict u2 = u + 2 * stride;
  const float* __restrict u3 = u + 3 * stride;
  const float* __restrict u4 = u + 4 * stride;
  const float* __restrict u5 = u + 5 * stride;
  for (int j = 0; j < m; ++j) {
    const KernelEval& k = ks[j];
    float P[21];
    for (int t = 0; t < 21; ++t) P[t] = k.P[t];
    const float m0 = k.mu[0], m1 = k.mu[1], m2 = k.mu[2], m3 = k.mu[3], m4 = k.mu[4], m5 = k.mu[5];
    float* __restrict out = lw + static_cast<size_t>(j) * ld;
    float* __restrict outx = lwx + static_cast<size_t>(j) * ld;
    const float ln = k.logNorm + logOffset, lnx = k.logNormX + logOffset;
    for (int i = 0; i < n; ++i) {
      const float e0 = u0[i] - m0, e1 = u1[i] - m1, e2 = u2[i] - m2;
      const float e3 = u3[i] - m3, e4 = u4[i] - m4, e5 = u5[i] - m5;
      const float z0 = P[0] * e0;
      const float z1 = P[1] * e0 + P[2] * e1;
      const float z2 = P[3] * e0 + P[4] * e1 + P[5] * e2;
      const float z3 = P[6] * e0 + P[7] * e1 + P[8] * e2 + P[9] * e3;
      const float z4 = P[10] * e0 + P[11] * e1 + P[12] * e2 + P[13] * e3 + P[14] * e4;
      const float z5 = P[15] * e0 + P[16] * e1 + P[17] * e2 + P[18] * e3 + P[19] * e4 + P[20] * e5;
      const float zx2 = z0 * z0 + z1 * z1 + z2 * z2;
      const float zd2 = z3 * z3 + z4 * z4 + z5 * z5;
      // Written also when the Lambertian fallback is off: a store is cheaper than the branch,
      // which would keep the loop from vectorising.
      out[i] = ln - 0.5f * (zx2 + zd2);
      outx[i] = lnx - 0.5f * zx2;
    }
  }
}

namespace {

// One kernel's contribution to the 6-D accumulators: gate weight times clamped expert.
SMOE_KERNEL_CLONES
void ExpertRow(const KernelEval& k, int n, const float* __restrict row, const float* __restrict maxLw,
               const float* __restrict u0, const float* __restrict u1, const float* __restrict u2,
               const float* __restrict u3, const float* __restrict u4, const float* __restrict u5,
               float* __restrict sumW, float* __restrict ar, float* __restrict ag, float* __restrict ab,
               float* __restrict swc) {
  const float W0 = k.W[0], W1 = k.W[1], W2 = k.W[2], W3 = k.W[3], W4 = k.W[4], W5 = k.W[5];
  const float W6 = k.W[6], W7 = k.W[7], W8 = k.W[8], W9 = k.W[9], W10 = k.W[10], W11 = k.W[11];
  const float W12 = k.W[12], W13 = k.W[13], W14 = k.W[14], W15 = k.W[15], W16 = k.W[16], W17 = k.W[17];
  const float b0 = k.b[0], b1 = k.b[1], b2 = k.b[2];
  const float ec = k.expNegC;
  for (int i = 0; i < n; ++i) {
    const float w = FastExp(row[i] - maxLw[i]);
    const float x0 = u0[i], x1 = u1[i], x2 = u2[i], x3 = u3[i], x4 = u4[i], x5 = u5[i];
    const float mr = Clamp01(b0 + W0 * x0 + W1 * x1 + W2 * x2 + W3 * x3 + W4 * x4 + W5 * x5);
    const float mg = Clamp01(b1 + W6 * x0 + W7 * x1 + W8 * x2 + W9 * x3 + W10 * x4 + W11 * x5);
    const float mb = Clamp01(b2 + W12 * x0 + W13 * x1 + W14 * x2 + W15 * x3 + W16 * x4 + W17 * x5);
    sumW[i] += w;
    ar[i] += w * mr;
    ag[i] += w * mg;
    ab[i] += w * mb;
    swc[i] += w * ec;
  }
}

// One kernel's contribution to the position-marginal accumulators: the weight sum always, the
// direction-marginalised colour only when Colours (a function of its own so GCC vectorises it).
template <bool Colours>
SMOE_KERNEL_CLONES
void LambertianRow(const KernelEval& k, int n, const float* __restrict rowx, const float* __restrict maxLx,
                   const float* __restrict u0, const float* __restrict u1, const float* __restrict u2,
                   float* __restrict sumWx, float* __restrict rx, float* __restrict gx, float* __restrict bx) {
  const float V0 = k.Wx[0], V1 = k.Wx[1], V2 = k.Wx[2], V3 = k.Wx[3], V4 = k.Wx[4], V5 = k.Wx[5];
  const float V6 = k.Wx[6], V7 = k.Wx[7], V8 = k.Wx[8];
  const float c0 = k.bx[0], c1 = k.bx[1], c2 = k.bx[2];
  for (int i = 0; i < n; ++i) {
    const float wx = FastExp(rowx[i] - maxLx[i]);
    sumWx[i] += wx;
    if (Colours) {
      const float x0 = u0[i], x1 = u1[i], x2 = u2[i];
      rx[i] += wx * Clamp01(c0 + V0 * x0 + V1 * x1 + V2 * x2);
      gx[i] += wx * Clamp01(c1 + V3 * x0 + V4 * x1 + V5 * x2);
      bx[i] += wx * Clamp01(c2 + V6 * x0 + V7 * x1 + V8 * x2);
    }
  }
}

// kBlock points [i0, i0 + kBlock) against kernels [0, m) of a chunk: the same sums as ExpertRow
// (and LambertianRow<false> when lamb) in the same kernel order, but with the block's
// accumulators and coordinates in local arrays the compiler keeps in vector registers, so each
// kernel costs one load of its log-weight row instead of a pass over every accumulator.
// A kernel whose log weights (6-D, and position-marginal when lamb) are more than `negligible`
// nats below the block's running maxima at all kBlock points adds nothing that matters and is
// skipped (+inf: never; the bvh cull's accounting of this is in EvaluateObjectBvh).
constexpr int kBlock = RegressionStats::kBlockPoints;
// max_l max(row[l] - mw[l], lamb ? rowx[l] - mx[l] : -inf) over a block, in GCC vectors with a
// shuffle tree (the auto-vectoriser reduced through the stack, which stalled on store forwarding).
// This and the other vector helpers below are always inlined into each target clone, so the
// vector ABI of a call (what -Wpsabi warns about, also for the clones' resolver at the end of
// this file) never arises.
#pragma GCC diagnostic ignored "-Wpsabi"
typedef float BlockVec __attribute__((vector_size(kBlock * sizeof(float))));
typedef int BlockIdx __attribute__((vector_size(kBlock * sizeof(int))));
// Lane-wise helpers for every GCC vector type of this file.
template <typename V>
__attribute__((always_inline)) inline V LoadVec(const float* p) {
  V v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <typename V>
__attribute__((always_inline)) inline V MaxVec(V a, V b) {
  return a > b ? a : b;
}
template <typename V>
__attribute__((always_inline)) inline V AbsVec(V v) {
  return v < 0 ? -v : v;
}
__attribute__((always_inline)) inline float BlockMax(const float* row, const float* mw, const float* rowx,
                                                     const float* mx, bool lamb) {
  BlockVec t = LoadVec<BlockVec>(row) - LoadVec<BlockVec>(mw);
  if (lamb) t = MaxVec(t, LoadVec<BlockVec>(rowx) - LoadVec<BlockVec>(mx));
  t = MaxVec(t, SMOE_SHUFFLE(t, 8, 9, 10, 11, 12, 13, 14, 15, 0, 1, 2, 3, 4, 5, 6, 7));
  t = MaxVec(t, SMOE_SHUFFLE(t, 4, 5, 6, 7, 0, 1, 2, 3, 4, 5, 6, 7, 0, 1, 2, 3));
  t = MaxVec(t, SMOE_SHUFFLE(t, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1));
  t = MaxVec(t, SMOE_SHUFFLE(t, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0));
  return t[0];
}
SMOE_KERNEL_CLONES
int AccumulateBlock(const KernelEval* ks, int m, int i0, int ld, const float* __restrict lw, const float* __restrict lwx,
                    bool lamb, float negligible, const float* __restrict u0, const float* __restrict u1,
                    const float* __restrict u2, const float* __restrict u3, const float* __restrict u4,
                    const float* __restrict u5, const float* __restrict maxLw, const float* __restrict maxLx,
                    float* __restrict sumW, float* __restrict ar, float* __restrict ag, float* __restrict ab,
                    float* __restrict swc, float* __restrict sumWx) {
  constexpr int B = kBlock;
  float x0[B], x1[B], x2[B], x3[B], x4[B], x5[B], mw[B], mx[B];
  float sw[B], r[B], g[B], b[B], sc[B], swx[B];
  for (int l = 0; l < B; ++l) {
    x0[l] = u0[i0 + l], x1[l] = u1[i0 + l], x2[l] = u2[i0 + l];
    x3[l] = u3[i0 + l], x4[l] = u4[i0 + l], x5[l] = u5[i0 + l];
    mw[l] = maxLw[i0 + l], mx[l] = lamb ? maxLx[i0 + l] : 0.f;
    sw[l] = sumW[i0 + l], r[l] = ar[i0 + l], g[l] = ag[i0 + l], b[l] = ab[i0 + l], sc[l] = swc[i0 + l];
    swx[l] = lamb ? sumWx[i0 + l] : 0.f;
  }
  // The kernels to add: all, or (skips) the live ones, listed without a branch per kernel (a
  // skip branch mispredicted too often to pay off).
  int live[kChunk];
  int nLive = 0;
  if (negligible < std::numeric_limits<float>::infinity()) {
    for (int j = 0; j < m; ++j) {
      live[nLive] = j;
      const size_t o = static_cast<size_t>(j) * ld + i0;
      nLive += BlockMax(lw + o, mw, lwx + o, mx, lamb) >= -negligible;
    }
  } else {
    for (int j = 0; j < m; ++j) live[j] = j;
    nLive = m;
  }
  for (int t = 0; t < nLive; ++t) {
    const int j = live[t];
    const KernelEval& k = ks[j];
    const float* __restrict row = lw + static_cast<size_t>(j) * ld + i0;
    const float* __restrict rowx = lwx + static_cast<size_t>(j) * ld + i0;
    const float W0 = k.W[0], W1 = k.W[1], W2 = k.W[2], W3 = k.W[3], W4 = k.W[4], W5 = k.W[5];
    const float W6 = k.W[6], W7 = k.W[7], W8 = k.W[8], W9 = k.W[9], W10 = k.W[10], W11 = k.W[11];
    const float W12 = k.W[12], W13 = k.W[13], W14 = k.W[14], W15 = k.W[15], W16 = k.W[16], W17 = k.W[17];
    const float b0 = k.b[0], b1 = k.b[1], b2 = k.b[2], ec = k.expNegC;
    for (int l = 0; l < B; ++l) {
      const float w = FastExp(row[l] - mw[l]);
      const float mr = Clamp01(b0 + W0 * x0[l] + W1 * x1[l] + W2 * x2[l] + W3 * x3[l] + W4 * x4[l] + W5 * x5[l]);
      const float mg = Clamp01(b1 + W6 * x0[l] + W7 * x1[l] + W8 * x2[l] + W9 * x3[l] + W10 * x4[l] + W11 * x5[l]);
      const float mb = Clamp01(b2 + W12 * x0[l] + W13 * x1[l] + W14 * x2[l] + W15 * x3[l] + W16 * x4[l] + W17 * x5[l]);
      sw[l] += w, r[l] += w * mr, g[l] += w * mg, b[l] += w * mb, sc[l] += w * ec;
    }
    if (lamb)
      for (int l = 0; l < B; ++l) swx[l] += FastExp(rowx[l] - mx[l]);
  }
  for (int l = 0; l < B; ++l) {
    sumW[i0 + l] = sw[l], ar[i0 + l] = r[l], ag[i0 + l] = g[l], ab[i0 + l] = b[l], swc[i0 + l] = sc[l];
    if (lamb) sumWx[i0 + l] = swx[l];
  }
  return m - nLive;
}

}  // namespace

// Raw __restrict pointers tell the compiler that rows and accumulators never alias, so the
// loops over points vectorise.
SMOE_KERNEL_CLONES
int64_t Accumulate(const KernelEval* ks, int m, const float* __restrict u, int n, int stride, AccumulateMode mode,
                   float negligible, const float* __restrict lw, const float* __restrict lwx, int ld,
                   float* __restrict chunkMax, float* __restrict chunkMaxX, Acc& a) {
  const bool lamb = mode != AccumulateMode::kGates;
  float* __restrict maxLw = a.maxLw.data();
  float* __restrict sumW = a.sumW.data();
  float* __restrict ar = a.r.data();
  float* __restrict ag = a.g.data();
  float* __restrict ab = a.b.data();
  float* __restrict maxLx = a.maxLx.data();
  float* __restrict sumWx = a.sumWx.data();
  float* __restrict rx = a.rx.data();
  float* __restrict gx = a.gx.data();
  float* __restrict bx = a.bx.data();
  float* __restrict swc = a.swc.data();
  for (int i = 0; i < n; ++i) chunkMax[i] = maxLw[i];
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < n; ++i) chunkMax[i] = std::max(chunkMax[i], lw[static_cast<size_t>(j) * ld + i]);
  for (int i = 0; i < n; ++i) {
    if (chunkMax[i] > maxLw[i]) {
      const float s = maxLw[i] == kNegInf ? 0.f : FastExp(maxLw[i] - chunkMax[i]);
      sumW[i] *= s, ar[i] *= s, ag[i] *= s, ab[i] *= s, swc[i] *= s;
      maxLw[i] = chunkMax[i];
    }
  }
  if (lamb) {
    for (int i = 0; i < n; ++i) chunkMaxX[i] = maxLx[i];
    for (int j = 0; j < m; ++j)
      for (int i = 0; i < n; ++i) chunkMaxX[i] = std::max(chunkMaxX[i], lwx[static_cast<size_t>(j) * ld + i]);
    for (int i = 0; i < n; ++i) {
      if (chunkMaxX[i] > maxLx[i]) {
        const float s = maxLx[i] == kNegInf ? 0.f : FastExp(maxLx[i] - chunkMaxX[i]);
        sumWx[i] *= s;
        if (mode == AccumulateMode::kMarginalColours) rx[i] *= s, gx[i] *= s, bx[i] *= s;
        maxLx[i] = chunkMaxX[i];
      }
    }
  }
  const float* __restrict u0 = u;
  const float* __restrict u1 = u + stride;
  const float* __restrict u2 = u + 2 * stride;
  const float* __restrict u3 = u + 3 * stride;
  const float* __restrict u4 = u + 4 * stride;
  const float* __restrict u5 = u + 5 * stride;
  // Full blocks of kBlock points take every kernel of the chunk with the accumulators held in
  // registers (AccumulateBlock); the remaining points and the direction-marginalised colours
  // (kMarginalColours, the rare second pass) go kernel by kernel.
  const int full = mode == AccumulateMode::kMarginalColours ? 0 : n / kBlock * kBlock;
  int64_t skipped = 0;
  // Testing for negligible kernels costs about a quarter of accumulating them, so a block is
  // tested only where the block before it (the neighbouring pixels) skipped some, and every
  // fourth block regardless, to find where skipping starts.
  const float inf = std::numeric_limits<float>::infinity();
  int last = 1;
  for (int i0 = 0, q = 0; i0 < full; i0 += kBlock, ++q) {
    const bool test = negligible < inf && (last > 0 || q % 4 == 0);
    last = AccumulateBlock(ks, m, i0, ld, lw, lwx, mode == AccumulateMode::kSupport, test ? negligible : inf, u0, u1, u2, u3, u4, u5, maxLw,
                           maxLx, sumW, ar, ag, ab, swc, sumWx);
    skipped += last;
  }
  if (full == n) return skipped;
  const int rest = n - full;
  for (int j = 0; j < m; ++j) {
    const KernelEval& k = ks[j];
    const size_t row = static_cast<size_t>(j) * ld + full;
    ExpertRow(k, rest, lw + row, maxLw + full, u0 + full, u1 + full, u2 + full, u3 + full, u4 + full, u5 + full,
              sumW + full, ar + full, ag + full, ab + full, swc + full);
    if (mode == AccumulateMode::kSupport)
      LambertianRow<false>(k, rest, lwx + row, maxLx + full, u0 + full, u1 + full, u2 + full, sumWx + full, rx + full,
                           gx + full, bx + full);
    else if (mode == AccumulateMode::kMarginalColours)
      LambertianRow<true>(k, rest, lwx + row, maxLx + full, u0 + full, u1 + full, u2 + full, sumWx + full, rx + full,
                          gx + full, bx + full);
  }
  return skipped;
}

// One lane per kernel of a leaf (LeafLogWeightBounds).
constexpr int kLanes = KernelBvh::kLeafSize;
typedef float LeafVec __attribute__((vector_size(kLanes * sizeof(float))));
__attribute__((always_inline)) inline LeafVec Splat(float x) { return LeafVec{} + x; }


// The node bound of kernel_bvh.h for the leaves [l0, l0 + m), m <= kScanLeaves, at once (one lane
// per leaf): writes the leaves whose bound exceeds their budget to reached (leaf indices; returns
// their count) and adds the skipped ones' weights relative to the totals, exp(bound - total), to
// sums[0] (6-D) and sums[1] (position marginals), as the node traversal adds them. Whole blocks
// of kPad leaves (KernelBvhLeaves is padded past its end) in GCC vectors, and the skipped
// weights summed in registers: plain loops of m iterations ran mostly in their scalar
// remainders, and per-leaf results passed through memory stalled on store forwarding (a wide
// store read back as scalars).
typedef float ScanVec __attribute__((vector_size(KernelBvhLeaves::kPad * sizeof(float))));
typedef int ScanInt __attribute__((vector_size(KernelBvhLeaves::kPad * sizeof(int))));
__attribute__((always_inline)) inline ScanVec FastExpScan(ScanVec x) { return FastExpLanes<ScanVec, ScanInt>(x); }

SMOE_KERNEL_CLONES
int LeafScan(const KernelBvhLeaves& L, int l0, int m, const Bounds3f& Q, const Bounds3f& R, float budget,
             float budgetX, float total, float totalX, bool lamb, int* __restrict reached, double* sums) {
  constexpr int B = KernelBvhLeaves::kPad;
  const ScanVec zero = ScanVec{} + 0.f;
  ScanInt lane;
  for (int l = 0; l < B; ++l) lane[l] = l;
  ScanVec sumE = zero, sumEx = zero;
  int count = 0;
  // The whitened bound of kernel_bvh.h needs Q as centre qc and half extents qh.
  float qc[3], qh[3];
  for (int j = 0; j < 3; ++j) qc[j] = 0.5f * (Q.min[j] + Q.max[j]), qh[j] = 0.5f * (Q.max[j] - Q.min[j]);
  for (int t0 = 0; t0 < m; t0 += B) {
    const size_t o = size_t(l0 + t0);
    // Squared box gaps of the mean boxes to Q (g) and of the direction boxes to R (h).
    ScanVec g = zero, h = zero, wb = zero;
    for (int j = 0; j < 3; ++j) {
      const ScanVec gx = MaxVec(MaxVec(LoadVec<ScanVec>(&L.meanMin[j][o]) - Q.max[j], Q.min[j] - LoadVec<ScanVec>(&L.meanMax[j][o])), zero);
      const ScanVec gd = MaxVec(MaxVec(LoadVec<ScanVec>(&L.dirMin[j][o]) - R.max[j], R.min[j] - LoadVec<ScanVec>(&L.dirMax[j][o])), zero);
      g += gx * gx, h += gd * gd;
    }
    // Per whitened coordinate r: W_r Q is W_r qc +- sum_j |W_rj| qh_j; its gap to the means'
    // interval, shrunk by 1e-5 of the magnitudes involved (far more than float rounding). The
    // squared gaps sum to a lower bound of every kernel's position Mahalanobis distance.
    for (int r = 0; r < 3; ++r) {
      const ScanVec w0 = LoadVec<ScanVec>(&L.white[3 * r][o]), w1 = LoadVec<ScanVec>(&L.white[3 * r + 1][o]);
      const ScanVec w2 = LoadVec<ScanVec>(&L.white[3 * r + 2][o]);
      const ScanVec lo = LoadVec<ScanVec>(&L.whiteMin[r][o]), hi = LoadVec<ScanVec>(&L.whiteMax[r][o]);
      const ScanVec c0 = w0 * qc[0], c1 = w1 * qc[1], c2 = w2 * qc[2];
      const ScanVec pc = c0 + c1 + c2;
      const ScanVec pr = AbsVec(w0) * qh[0] + AbsVec(w1) * qh[1] + AbsVec(w2) * qh[2];
      const ScanVec mag = AbsVec(c0) + AbsVec(c1) + AbsVec(c2) + pr + MaxVec(AbsVec(lo), AbsVec(hi));
      const ScanVec gap = MaxVec(MaxVec(lo - (pc + pr), (pc - pr) - hi) - 1e-5f * mag, zero);
      wb += gap * gap;
    }
    const ScanVec dx = MaxVec(g * LoadVec<ScanVec>(&L.invVarX[o]), wb), dd = h * LoadVec<ScanVec>(&L.invVarD[o]);
    const ScanVec b = LoadVec<ScanVec>(&L.peak[o]) - 0.5f * MaxVec(dx, dd);
    const ScanVec bx = LoadVec<ScanVec>(&L.peakX[o]) - 0.5f * dx;
    const ScanInt live = lane < m - t0;  // lanes past m are padding
    const ScanInt skip = (b <= budget) & ((bx <= budgetX) | (lamb ? 0 : -1)) & live;
    sumE += skip ? FastExpScan(b - total) : zero;
    if (lamb) sumEx += skip ? FastExpScan(bx - totalX) : zero;
    const ScanInt keep = ~skip & live;
    for (int l = 0; l < B; ++l)
      if (keep[l]) reached[count++] = int(o) + l;
  }
  // Lane sums in a fixed order; at most 64 terms of at most 1 each (float rounding < 4e-6
  // relative, far inside the caller's 1e-3 headroom).
  double se = 0, sex = 0;
  for (int l = 0; l < B; ++l) se += sumE[l], sex += sumEx[l];
  sums[0] += se, sums[1] += sex;
  return count;
}

}  // namespace regression_detail

// LeafLogWeightBounds (regression.h): one lane per kernel so the loops vectorise. Two lower
// bounds of each Mahalanobis distance are combined (the larger is used):
//   isotropic: the box's distance to the kernel's mean over the largest marginal eigenvalue
//     (kernel_bvh.h's argument for single kernels);
//   interval: through the kernel's whitening z = L^-1 (u - mu) (lower-triangular, so its first
//     three rows are the position marginal's whitening), |z_r| over the box is at least
//     |z_r(c)| - sum_j |L^-1_rj| h_j (interval arithmetic), and the sum of the squares of those
//     lower bounds bounds |z|^2 from below. It follows each kernel's anisotropy and
//     position-direction correlation, so it is much tighter for the flat, elongated kernels
//     surfaces produce.
// Float rounding is covered by shrinking each |z_r| bound by 1e-5 of the magnitudes summed.
// Written with GCC vector extensions (one vector per leaf row): the auto-vectoriser left these
// loops scalar. (-Wpsabi is silenced above BlockMax, see there.)
SMOE_KERNEL_CLONES
bool LeafLogWeightBounds(const PreparedObject::LeafBounds& bs, const float* __restrict c, const float* __restrict h,
                         float* __restrict b, float* __restrict bx, float enough, float enoughX) {
  using namespace regression_detail;
  const LeafVec zero = Splat(0.f);
  LeafVec ev[6];
  for (int j = 0; j < 6; ++j) ev[j] = Splat(c[j]) - LoadVec<LeafVec>(bs.mu[j]);
  LeafVec ox = zero, od = zero;
  for (int j = 0; j < 3; ++j) {
    const LeafVec gx = MaxVec(AbsVec(ev[j]) - h[j], zero), gd = MaxVec(AbsVec(ev[3 + j]) - h[3 + j], zero);
    ox += gx * gx, od += gd * gd;
  }
  const LeafVec kx = ox * LoadVec<LeafVec>(bs.invVarX), kd = od * LoadVec<LeafVec>(bs.invVarD);
  const LeafVec peak = LoadVec<LeafVec>(bs.logPeak), peakX = LoadVec<LeafVec>(bs.logPeakX);
  LeafVec vb = peak - 0.5f * MaxVec(kx, kd), vbx = peakX - 0.5f * kx;
  // When the isotropic bounds alone are low enough for every lane, they are the answer.
  const auto high = (vb >= enough) | (vbx >= enoughX);
  bool low = true;
  for (int l = 0; l < kLanes; ++l) low = low && high[l] == 0;
  if (!low) {
    LeafVec m6 = zero, m3 = zero;
    for (int r = 0, t0 = 0; r < 6; t0 += ++r) {
      LeafVec cen = zero, rad = zero, mag = zero;
      for (int j = 0; j <= r; ++j) {
        const LeafVec P = LoadVec<LeafVec>(bs.P[t0 + j]);
        const LeafVec pe = P * ev[j];
        cen += pe, rad += AbsVec(P) * h[j], mag += AbsVec(pe);
      }
      const LeafVec g = MaxVec(zero, AbsVec(cen) - rad * (1.f + 1e-5f) - 1e-5f * mag);
      m6 += g * g;
      if (r == 2) m3 = m6;
    }
    vb = peak - 0.5f * MaxVec(MaxVec(kx, kd), m6 * (1.f - 1e-5f));
    vbx = peakX - 0.5f * MaxVec(kx, m3 * (1.f - 1e-5f));
  }
  std::memcpy(b, &vb, sizeof vb);
  std::memcpy(bx, &vbx, sizeof vbx);
  return low;
}

}  // namespace smoe
