// SMoE regression: kernel precomputation, streaming log-sum-exp evaluation, safe BVH culling
// (the bound is derived in regression.h and kernel_bvh.h).
#include "smoe/model/regression.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>

#include "smoe/core/error.h"
#include "smoe/core/fast_math.h"
#include "smoe/core/parallel.h"

namespace smoe {
namespace {

constexpr float kNegInf = -std::numeric_limits<float>::infinity();
constexpr double kLog2Pi = 1.8378770664093454836;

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
  // (only Accumulate's mode 2 reads or rescales them).
  void Reset(int n, bool lamb, bool colours = false) {
    auto init = [n](std::vector<float>& v, float x) { v.assign(n, x); };
    init(maxLw, kNegInf), init(sumW, 0.f), init(r, 0.f), init(g, 0.f), init(b, 0.f), init(swc, 0.f);
    if (lamb) init(maxLx, kNegInf), init(sumWx, 0.f);
    if (colours) init(rx, 0.f), init(gx, 0.f), init(bx, 0.f);
  }
};

// A group's 6-D box: position box Q, direction box R, and the same as centre and half extents
// (h rounded up) for the interval bound.
struct Box6 {
  Bounds3f Q, R;
  float c[6], h[6];
};

}  // namespace

// The working memory of one evaluation at a time (regression.h: RegressionScratch); what it holds
// between calls only saves allocations, never changes a result.
struct RegressionScratch::Impl {
  static constexpr int kChunk = 64;  // kernels evaluated per streaming step
  std::vector<float> lw, lwx;        // kChunk rows of ld >= n (Stream), 64-byte aligned inside
  std::vector<float> chunkMax, chunkMaxX;
  Acc acc, accExact;
  std::vector<std::pair<int, int>> ranges;
  std::vector<uint32_t> stamp;
  uint32_t stampValue = 0;
  std::vector<float> sub;            // SoA of the points that need the exact path
  std::vector<int> subIdx;
  std::vector<KernelEval> gather;
  Acc accLamb;                       // second pass (direction-marginalised colours)
  std::vector<float> logW, logWx, sorted;
  std::vector<std::pair<int, int>> more;
  std::vector<char> exact;
  std::vector<float> subL;
  std::vector<int> subLIdx;
  struct Candidate {
    int k;
    float b, bx;
    float key = 0.f;  // largest of the bounds relative to their budgets (binned for skipping)
  };
  std::vector<Candidate> candidates;  // pass A's deferred and pass B's reached kernels, with their bounds
  struct LeafBound {
    int first, count;
    float b[KernelBvh::kLeafSize], bx[KernelBvh::kLeafSize];
  };
  std::vector<LeafBound> leafBounds;  // pass A's leaves and their kernels' bounds
};

RegressionScratch::RegressionScratch() = default;
RegressionScratch::~RegressionScratch() = default;
RegressionScratch::RegressionScratch(RegressionScratch&&) noexcept = default;
RegressionScratch& RegressionScratch::operator=(RegressionScratch&&) noexcept = default;
RegressionScratch::Impl& RegressionScratch::impl() {
  if (!impl_) impl_ = std::make_unique<Impl>();
  return *impl_;
}

namespace {
using Scratch = RegressionScratch::Impl;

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
  int live[Scratch::kChunk];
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

// Adds rows of log weights into the accumulators (rescaling where a new maximum appears).
// Raw __restrict pointers tell the compiler that rows and accumulators never alias, so the
// loops over points vectorise.
SMOE_KERNEL_CLONES
// mode 0: 6-D only; 1: also the position-marginal weights (direction support); 2: also the
// direction-marginalised colours.
// Returns the kernel-block pairs AccumulateBlock skipped as negligible.
int64_t Accumulate(const KernelEval* ks, int m, const float* __restrict u, int n, int stride, int mode,
                   float negligible, const float* __restrict lw, const float* __restrict lwx, int ld,
                   float* __restrict chunkMax, float* __restrict chunkMaxX, Acc& a) {
  const bool lamb = mode > 0;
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
        if (mode == 2) rx[i] *= s, gx[i] *= s, bx[i] *= s;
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
  // (mode 2, the rare second pass) go kernel by kernel.
  const int full = mode == 2 ? 0 : n / kBlock * kBlock;
  int64_t skipped = 0;
  // Testing for negligible kernels costs about a quarter of accumulating them, so a block is
  // tested only where the block before it (the neighbouring pixels) skipped some, and every
  // fourth block regardless, to find where skipping starts.
  const float inf = std::numeric_limits<float>::infinity();
  int last = 1;
  for (int i0 = 0, q = 0; i0 < full; i0 += kBlock, ++q) {
    const bool test = negligible < inf && (last > 0 || q % 4 == 0);
    last = AccumulateBlock(ks, m, i0, ld, lw, lwx, mode == 1, test ? negligible : inf, u0, u1, u2, u3, u4, u5, maxLw,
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
    if (mode == 1)
      LambertianRow<false>(k, rest, lwx + row, maxLx + full, u0 + full, u1 + full, u2 + full, sumWx + full, rx + full,
                           gx + full, bx + full);
    else if (mode == 2)
      LambertianRow<true>(k, rest, lwx + row, maxLx + full, u0 + full, u1 + full, u2 + full, sumWx + full, rx + full,
                          gx + full, bx + full);
  }
  return skipped;
}

// Streams kernel ranges through the accumulators in chunks of kChunk kernels; fragmented ranges
// are gathered into a contiguous copy first, so every chunk (and its max/rescale pass over the
// points) is full. Returns kernel-point evaluations (log weights computed; a block's negligible
// kernels, see AccumulateBlock, count as evaluated; they are added to *skipped).
int64_t Stream(Scratch& s, const KernelEval* ks, const std::vector<std::pair<int, int>>& ranges, const float* u, int n,
               int stride, float logOffset, int mode, Acc& acc,
               float negligible = std::numeric_limits<float>::infinity(), int64_t* skipped = nullptr) {
  // Rows of log weights start on 64-byte boundaries (ld a multiple of 16 floats), so each block
  // of 16 points reads one cache line per kernel.
  const int ld = (n + 15) / 16 * 16;
  const size_t need = static_cast<size_t>(Scratch::kChunk) * ld + 16;
  if (s.lw.size() < need) s.lw.resize(need), s.lwx.resize(need);
  auto aligned = [](std::vector<float>& v) {
    const uintptr_t p = reinterpret_cast<uintptr_t>(v.data());
    return v.data() + ((64 - p % 64) % 64) / sizeof(float);
  };
  float* const lw = aligned(s.lw);
  float* const lwx = aligned(s.lwx);
  if (s.chunkMax.size() < static_cast<size_t>(n)) s.chunkMax.resize(n), s.chunkMaxX.resize(n);
  s.gather.resize(Scratch::kChunk);
  int64_t evals = 0;
  auto run = [&](const KernelEval* chunk, int m) {
    LogWeights(chunk, m, u, n, stride, logOffset, lw, lwx, ld);
    const int64_t sk =
        Accumulate(chunk, m, u, n, stride, mode, negligible, lw, lwx, ld, s.chunkMax.data(), s.chunkMaxX.data(), acc);
    if (skipped) *skipped += sk;
    evals += static_cast<int64_t>(m) * n;
  };
  int pending = 0;
  for (const auto& [first, count] : ranges) {
    int c = 0;
    // Whole chunks straight from the kernel array when nothing is pending.
    while (pending == 0 && count - c >= Scratch::kChunk) {
      run(ks + first + c, Scratch::kChunk);
      c += Scratch::kChunk;
    }
    for (; c < count; ++c) {
      s.gather[pending++] = ks[first + c];
      if (pending == Scratch::kChunk) run(s.gather.data(), pending), pending = 0;
    }
  }
  if (pending > 0) run(s.gather.data(), pending);
  return evals;
}

// Final colour of point i (Lambertian blend as in regression.h). Returns false, writing nothing,
// when the blend is needed but the direction-marginalised colours were not accumulated (mode 1).
bool Finish(const Acc& a, int i, const RegressionParams& p, int mode, const Vec3f& fallback, float* out,
            RegressionStats* stats) {
  if (!(a.sumW[i] > 0.f)) {
    out[0] = fallback[0], out[1] = fallback[1], out[2] = fallback[2];
    return true;
  }
  const float inv = 1.f / a.sumW[i];
  float c[3] = {a.r[i] * inv, a.g[i] * inv, a.b[i] * inv};
  if (mode > 0 && a.sumWx[i] > 0.f && a.swc[i] > 0.f) {
    // log D = log(ratio) + shift (sumWx >= 1: its largest kernel adds exactly 1).
    const float ratio = a.swc[i] / a.sumWx[i], shift = a.maxLw[i] - a.maxLx[i];
    const float s2 = static_cast<float>(p.lambertianStart * p.lambertianStart);
    const float f2 = static_cast<float>(p.lambertianFull * p.lambertianFull);
    // alpha > 0 only when log D < -s2 / 2. LogLowerBound(ratio) <= the float log(ratio) (and the
    // float sums are monotone), so where that lower bound already gives log D >= -s2 / 2, alpha
    // is exactly 0 and most points need no logarithm; the same bytes either way.
    const bool settled = ratio >= std::numeric_limits<float>::min() && LogLowerBound(ratio) + shift >= -0.5f * s2;
    const float alpha = settled ? 0.f : std::clamp((s2 + 2.f * (std::log(ratio) + shift)) / (s2 - f2), 0.f, 1.f);
    if (alpha > 0.f && p.lambertianToNeutral) {
      for (int ch = 0; ch < 3; ++ch) c[ch] += alpha * (p.neutralColour[ch] - c[ch]);
      if (stats) ++stats->lambertianPoints;
    } else if (alpha > 0.f) {
      if (mode == 1) return false;
      const float invx = 1.f / a.sumWx[i];
      c[0] += alpha * (a.rx[i] * invx - c[0]);
      c[1] += alpha * (a.gx[i] * invx - c[1]);
      c[2] += alpha * (a.bx[i] * invx - c[2]);
      if (stats) ++stats->lambertianPoints;
    }
  }
  for (int ch = 0; ch < 3; ++ch) out[ch] = Clamp01(c[ch]);
  return true;
}

// Copies points idx of pts into a dense SoA.
void GatherPoints(const PointsSoA& pts, const std::vector<int>& idx, std::vector<float>& out) {
  const int m = static_cast<int>(idx.size());
  out.resize(static_cast<size_t>(6) * m);
  for (int j = 0; j < 6; ++j)
    for (int t = 0; t < m; ++t) out[static_cast<size_t>(j) * m + t] = pts.u[static_cast<size_t>(j) * pts.stride + idx[t]];
}

// Finishes points [subset of acc's points, mapped by idx to rgb] and runs the second pass over
// `ranges` for those that need the direction-marginalised colour. idx == nullptr: identity.
int64_t FinishAll(Scratch& s, const KernelEval* ks, const std::vector<std::pair<int, int>>& ranges,
                  const PointsSoA& pts, const std::vector<char>* skip, float logOffset, const RegressionParams& p,
                  const Vec3f& fallback, float* rgb, const Acc& acc, RegressionStats* stats,
                  const std::vector<int>* idx = nullptr) {
  const bool lamb = p.lambertianFallback;
  s.subLIdx.clear();
  for (int i = 0; i < pts.n; ++i) {
    if (skip && (*skip)[i]) continue;
    const int o = idx ? (*idx)[i] : i;
    if (!Finish(acc, i, p, lamb ? 1 : 0, fallback, rgb + 3 * o, stats)) s.subLIdx.push_back(i);
  }
  if (s.subLIdx.empty()) return 0;
  const std::vector<int> need = s.subLIdx;
  GatherPoints(pts, need, s.subL);
  const int m = static_cast<int>(need.size());
  const std::vector<float> sub = s.subL;
  s.accLamb.Reset(m, true, true);
  const int64_t evals = Stream(s, ks, ranges, sub.data(), m, m, logOffset, 2, s.accLamb);
  for (int t = 0; t < m; ++t) {
    const int o = idx ? (*idx)[need[t]] : need[t];
    Finish(s.accLamb, t, p, 2, fallback, rgb + 3 * o, stats);
  }
  return evals;
}

}  // namespace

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
namespace {
constexpr int kLanes = KernelBvh::kLeafSize;
typedef float LeafVec __attribute__((vector_size(kLanes * sizeof(float))));
__attribute__((always_inline)) inline LeafVec Splat(float x) { return LeafVec{} + x; }
}  // namespace

SMOE_KERNEL_CLONES
bool LeafLogWeightBounds(const PreparedObject::LeafBounds& bs, const float* __restrict c, const float* __restrict h,
                         float* __restrict b, float* __restrict bx, float enough, float enoughX) {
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

CullMode ParseCullMode(const std::string& s) {
  if (s == "bvh") return CullMode::kBvh;
  if (s == "object") return CullMode::kObject;
  if (s == "none") return CullMode::kNone;
  throw Error("unknown cull mode '{}' (expected bvh, object or none)", s);
}

std::string CullModeName(CullMode m) {
  switch (m) {
    case CullMode::kBvh: return "bvh";
    case CullMode::kObject: return "object";
    case CullMode::kNone: return "none";
  }
  return "?";
}

void RegressionParams::Validate() const {
  if (!(extentRadius > 0 && std::isfinite(extentRadius))) throw Error("extent radius {} must be > 0", extentRadius);
  if (!(colorTolerance > 0 && colorTolerance < 1)) throw Error("colour tolerance {} must be in (0, 1)", colorTolerance);
  if (!(residualTolerance > 0 && residualTolerance < 1))
    throw Error("residual colour tolerance {} must be in (0, 1)", residualTolerance);
  if (!(firstPassRadius > 0 && std::isfinite(firstPassRadius)))
    throw Error("first-pass radius {} must be > 0", firstPassRadius);
  if (!(lambertianStart > 0 && lambertianFull > lambertianStart && std::isfinite(lambertianFull)))
    throw Error("Lambertian fallback radii {} and {} must satisfy 0 < start < full", lambertianStart, lambertianFull);
}

void RegressionStats::Add(const RegressionStats& o) {
  points += o.points;
  kernelEvals += o.kernelEvals;
  exactPoints += o.exactPoints;
  negligibleBlocks += o.negligibleBlocks;
  lambertianPoints += o.lambertianPoints;
}

PreparedObject PrepareObject(const std::vector<Kernel>& kernels, const RegressionParams& params,
                             const std::string& context) {
  params.Validate();
  const int K = static_cast<int>(kernels.size());
  std::vector<KernelEval> evals(K);
  std::vector<KernelExtent> ext(K);
  for (int k = 0; k < K; ++k) {
    const Kernel& kn = kernels[k];
    ValidateKernel(kn, context, k);
    const Mat6d Suu = kn.cov.topLeftCorner<6, 6>();
    Eigen::LLT<Mat6d> llt(Suu);
    if (llt.info() != Eigen::Success) throw Error("{}: kernel {}: input covariance is not positive definite", context, k);
    const Mat6d L = llt.matrixL();
    const Mat6d P = L.triangularView<Eigen::Lower>().solve(Mat6d::Identity());
    double logDetL = 0, logDetLx = 0;
    for (int i = 0; i < 6; ++i) {
      logDetL += std::log(L(i, i));
      if (i < 3) logDetLx += std::log(L(i, i));
    }
    const Eigen::Matrix<double, 3, 6> W = llt.solve(kn.cov.block<6, 3>(0, 6)).transpose();
    const Vec3d b = kn.mean.tail<3>() - W * kn.mean.head<6>();
    const Mat3d Sxx = kn.cov.topLeftCorner<3, 3>();
    Eigen::LLT<Mat3d> lltx(Sxx);
    const Mat3d Wx = lltx.solve(kn.cov.block<3, 3>(0, 6)).transpose();
    const Vec3d bx = kn.mean.tail<3>() - Wx * kn.mean.head<3>();

    KernelEval& e = evals[k];
    std::memset(&e, 0, sizeof e);
    for (int i = 0; i < 6; ++i) e.mu[i] = static_cast<float>(kn.mean[i]);
    for (int r = 0, o = 0; r < 6; ++r)
      for (int c = 0; c <= r; ++c) e.P[o++] = static_cast<float>(P(r, c));
    const double logPi = std::log(kn.prior);
    e.logNorm = static_cast<float>(logPi - 3.0 * kLog2Pi - logDetL);
    e.logNormX = static_cast<float>(logPi - 1.5 * kLog2Pi - logDetLx);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 6; ++c) e.W[r * 6 + c] = static_cast<float>(W(r, c));
      for (int c = 0; c < 3; ++c) e.Wx[r * 3 + c] = static_cast<float>(Wx(r, c));
      e.b[r] = static_cast<float>(b[r]);
      e.bx[r] = static_cast<float>(bx[r]);
    }
    e.expNegC = static_cast<float>(std::exp(std::clamp(double(e.logNormX) - double(e.logNorm), -80.0, 80.0)));
    if (!std::isfinite(e.logNorm) || !std::isfinite(e.logNormX))
      throw Error("{}: kernel {}: covariance too close to singular for float evaluation", context, k);

    KernelExtent& x = ext[k];
    x.mean = kn.mean.head<3>().cast<float>();
    x.dir = kn.mean.segment<3>(3).cast<float>();
    const Vec3f half = (params.extentRadius * Sxx.diagonal().cwiseSqrt()).cast<float>();
    x.box.Extend(Vec3f(x.mean - half));
    x.box.Extend(Vec3f(x.mean + half));
    x.logPeak = e.logNorm;
    x.logPeakX = e.logNormX;
    Eigen::SelfAdjointEigenSolver<Mat3d> ex, ed;
    ex.computeDirect(Sxx, Eigen::EigenvaluesOnly);
    ed.computeDirect(Mat3d(kn.cov.block<3, 3>(3, 3)), Eigen::EigenvaluesOnly);
    // Slightly enlarged so float rounding never makes the bound unsafe.
    x.varX = static_cast<float>(ex.eigenvalues().maxCoeff() * (1 + 1e-4));
    x.varD = static_cast<float>(ed.eigenvalues().maxCoeff() * (1 + 1e-4));
    x.covX = Sxx.cast<float>();
  }
  PreparedObject obj;
  obj.bvh = KernelBvh::Build(ext, &obj.order);
  obj.kernels.resize(K);
  for (int i = 0; i < K; ++i) obj.kernels[i] = evals[obj.order[i]];
  obj.bounds.assign(static_cast<size_t>(obj.bvh.leafCount), PreparedObject::LeafBounds{});
  for (const KernelBvhNode& nd : obj.bvh.nodes) {
    if (nd.count == 0) continue;
    PreparedObject::LeafBounds& bs = obj.bounds[static_cast<size_t>(nd.leafBegin)];
    for (int l = 0; l < nd.count; ++l) {
      const int i = nd.first + l;
      const KernelExtent& e = ext[obj.order[i]];
      for (int j = 0; j < 6; ++j) bs.mu[j][l] = obj.kernels[i].mu[j];
      for (int t = 0; t < 21; ++t) bs.P[t][l] = obj.kernels[i].P[t];
      bs.invVarX[l] = 1.f / e.varX, bs.invVarD[l] = 1.f / e.varD;
      bs.logPeak[l] = e.logPeak, bs.logPeakX[l] = e.logPeakX;
    }
  }
  return obj;
}

PreparedModel PrepareModel(const Model& model, const RegressionParams& params) {
  params.Validate();
  PreparedModel pm;
  pm.params = params;
  const size_t nObj = model.objects.size();
  pm.objects.resize(nObj);
  pm.residual.resize(nObj);
  const double total = static_cast<double>(std::max<int64_t>(model.SampleCount(), 1));
  // Items 0 .. nObj - 1 are the base layers, nObj .. 2 nObj - 1 the residual ones.
  ParallelForEach(static_cast<int64_t>(2 * nObj), [&](int64_t i) {
    const size_t o = size_t(i) % nObj;
    const bool res = size_t(i) >= nObj;
    const ModelObject& mo = model.objects[o];
    PreparedObject& po = res ? pm.residual[o] : pm.objects[o];
    po = PrepareObject(res ? mo.residual : mo.kernels, params, "object '" + mo.name + "'" + (res ? " (residual layer)" : ""));
    const double share = static_cast<double>(mo.samples) / total;
    po.logShare = share > 0 ? std::log(share) : -std::numeric_limits<double>::infinity();
  });
  return pm;
}

namespace {

Box6 BoxOf(const PointsSoA& p) {
  Box6 b;
  for (int j = 0; j < 6; ++j) {
    const float* __restrict v = p.u + static_cast<size_t>(j) * p.stride;
    float lo = v[0], hi = v[0];
    for (int i = 1; i < p.n; ++i) lo = std::min(lo, v[i]), hi = std::max(hi, v[i]);
    Bounds3f& box = j < 3 ? b.Q : b.R;
    box.min[j % 3] = lo, box.max[j % 3] = hi;
  }
  for (int j = 0; j < 3; ++j) {
    b.c[j] = 0.5f * (b.Q.min[j] + b.Q.max[j]), b.h[j] = 0.5f * (b.Q.max[j] - b.Q.min[j]);
    b.c[3 + j] = 0.5f * (b.R.min[j] + b.R.max[j]), b.h[3 + j] = 0.5f * (b.R.max[j] - b.R.min[j]);
  }
  for (int j = 0; j < 6; ++j) b.h[j] = b.h[j] * (1.f + 1e-6f) + 1e-7f * std::abs(b.c[j]);
  return b;
}

// Lower bounds lb_i <= log W_i = maxLw_i + log sumW_i of every point (kNegInf where nothing was
// found; sumW >= 1 otherwise, as its largest kernel adds exactly 1) and the budget floor of
// regression.h from them: max(smallest lb, median - 6 nats), the median taken over at most 15
// evenly strided points. Any floor is safe (points below it take the exact path); this one is
// at most 0.06 nats below the one of exact logarithms.
float BudgetFloor(const std::vector<float>& sum, const std::vector<float>& max, int n, std::vector<float>& lb,
                  std::vector<float>& sample) {
  lb.resize(n);
  float lo = std::numeric_limits<float>::infinity();
  for (int i = 0; i < n; ++i) {
    lb[i] = sum[i] > 0 ? max[i] + LogLowerBound(sum[i]) : kNegInf;
    lo = std::min(lo, lb[i]);
  }
  const int m = std::min(n, 15);
  sample.resize(m);
  for (int t = 0; t < m; ++t) sample[t] = lb[static_cast<size_t>(t) * n / m];
  std::nth_element(sample.begin(), sample.begin() + m / 2, sample.end());
  return std::max(lo, sample[m / 2] - 6.f);
}

constexpr float kTinyNats = 16.f;  // kernels this far below a budget total are "tiny"

}  // namespace

namespace {
// Subtrees of at most this many leaves are scanned by LeafScan instead of being descended.
constexpr int kScanLeaves = 64;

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
}  // namespace

// The kBvh cull of regression.h for one group of points (a tile's pixels of one object).
void EvaluateObjectBvh(Scratch& s, const PreparedObject& obj, const PointsSoA& pts, const RegressionParams& params,
                       const Vec3f& fallback, float* rgb, RegressionStats& local) {
  const bool lamb = params.lambertianFallback;
  const int mode = lamb ? 1 : 0;
  const KernelBvh& bvh = obj.bvh;
  const int K = static_cast<int>(obj.kernels.size());
  const int n = pts.n;
  const Box6 G = BoxOf(pts);
  if (s.stamp.size() < bvh.nodes.size()) s.stamp.assign(bvh.nodes.size(), 0), s.stampValue = 0;
  if (++s.stampValue == 0) std::fill(s.stamp.begin(), s.stamp.end(), 0), s.stampValue = 1;
  // Pass A: kernels of the leaves whose box (union of truncated extents) overlaps the group's
  // positions (stamped, so that pass B skips them), except those whose 6-D interval bound is
  // firstPassRadius^2 / 2 nats below the largest such bound (typically far out in direction):
  // these are deferred to pass B's candidates with that bound instead of being evaluated now.
  const float deferHalfR2 = static_cast<float>(0.5 * params.firstPassRadius * params.firstPassRadius);
  float maxB = kNegInf, maxBx = kNegInf;
  {
    int stack[64], sp = 0;
    stack[sp++] = 0;
    while (sp > 0) {
      const int ni = stack[--sp];
      const KernelBvhNode& nd = bvh.nodes[ni];
      if (!KernelBvh::Overlaps(nd.box, G.Q)) continue;
      if (nd.count > 0) {
        s.stamp[ni] = s.stampValue;
        Scratch::LeafBound& lf = s.leafBounds.emplace_back();
        lf.first = nd.first, lf.count = nd.count;
        LeafLogWeightBounds(obj.bounds[size_t(nd.leafBegin)], G.c, G.h, lf.b, lf.bx);
        for (int l = 0; l < nd.count; ++l) maxB = std::max(maxB, lf.b[l]), maxBx = std::max(maxBx, lf.bx[l]);
      } else {
        stack[sp++] = nd.right, stack[sp++] = ni + 1;
      }
    }
  }
  s.ranges.clear();
  s.candidates.clear();
  for (const Scratch::LeafBound& lf : s.leafBounds)
    for (int l = 0; l < lf.count; ++l) {
      const int k = lf.first + l;
      if (lf.b[l] < maxB - deferHalfR2 && (!lamb || lf.bx[l] < maxBx - deferHalfR2))
        s.candidates.push_back({k, lf.b[l], lf.bx[l]});  // capacity kept across calls
      else if (!s.ranges.empty() && s.ranges.back().first + s.ranges.back().second == k)
        ++s.ranges.back().second;
      else
        s.ranges.push_back({k, 1});
    }
  s.leafBounds.clear();
  // A share kBlockShare of the tolerance goes to the kernels that AccumulateBlock skips where
  // they are negligible at all 16 points of a block: such a kernel's weight at point i is below
  // e^-negligible e^maxLw_i <= e^-negligible W_i (the running maximum only grows, and W_i >=
  // e^maxLw_i), and at most K kernels are streamed for a point, so these skips sum to at most
  // K e^-negligible W_i = kBlockShare * tol * W_i. The culling below gets the rest. (1e-3 nats
  // more cover the float rounding of the log weights' differences, |log weight| < 1e3.)
  constexpr double kBlockShare = 1.0 / 16;
  const float negligible = static_cast<float>(std::log(K / (kBlockShare * params.colorTolerance)) + 1e-3);
  Acc& acc = s.acc;
  acc.Reset(n, lamb);
  local.kernelEvals += Stream(s, obj.kernels.data(), s.ranges, pts.u, n, pts.stride, 0.f, mode, acc, negligible,
                              &local.negligibleBlocks);
  // Everything skipped must sum to at most tol * W_floor (in 6-D and, with the fallback, for the
  // position marginals): half of it for the skipped nodes, the rest for single kernels (below).
  const double logTol = std::log(params.colorTolerance * (1 - kBlockShare));
  const double neg = -std::numeric_limits<double>::infinity();
  const double total = logTol + BudgetFloor(acc.sumW, acc.maxLw, n, s.logW, s.sorted) - std::log(2.0);
  const double totalX = lamb ? logTol + BudgetFloor(acc.sumWx, acc.maxLx, n, s.logWx, s.sorted) - std::log(2.0) : 0.0;
  const float totalF = static_cast<float>(total), totalXF = static_cast<float>(totalX);
  // Pass B: skip nodes whose bound fits their share (the nodes' half of the budget shared
  // equally by at most leafCount skipped nodes) and collect the kernels of the other leaves not
  // in pass A. Kernels whose bounds are kTinyNats below the totals in both b and bx are always
  // skipped and counted as e^-kTinyNats of the totals each (an upper bound that needs no exp;
  // most kernels the traversal reaches are tiny). Skipped weight is kept relative to the totals
  // (each term is at most 1); converted back to logs below. Bounds are compared in float; the
  // 1e-3 margins cover its rounding (|bound| < 1e3, so the float error is below 1e-4 nats).
  const double logLeaves = std::log(static_cast<double>(bvh.leafCount));
  const float nodeBudget = static_cast<float>(total - logLeaves - 1e-3);
  const float nodeBudgetX = static_cast<float>(totalX - logLeaves - 1e-3);
  const float tinyB = totalF - kTinyNats, tinyBX = lamb ? totalXF - kTinyNats : std::numeric_limits<float>::infinity();
  double skipRel = 0, skipRelX = 0;
  int64_t tiny = 0;
  // A leaf that is not skipped: unless pass A has it, its kernels are tiny or candidates.
  auto reach = [&](int ni) {
    if (s.stamp[ni] == s.stampValue) return;
    const KernelBvhNode& nd = bvh.nodes[ni];
    float lb[KernelBvh::kLeafSize], lbx[KernelBvh::kLeafSize];
    if (LeafLogWeightBounds(obj.bounds[size_t(nd.leafBegin)], G.c, G.h, lb, lbx, tinyB, tinyBX)) {
      tiny += nd.count;
      return;
    }
    for (int l = 0; l < nd.count; ++l) {
      if (lb[l] < tinyB && lbx[l] < tinyBX) ++tiny;
      else s.candidates.push_back({nd.first + l, lb[l], lbx[l]});
    }
  };
  // Subtrees of at most kScanLeaves leaves are not descended: their leaves are tested in one
  // vectorised pass (LeafScan; a leaf's bound is at most its ancestors', under the same per-node
  // budget), which costs less than the scattered node visits it replaces (BENCHMARKS.md).
  {
    int stack[64], sp = 0;
    stack[sp++] = 0;
    while (sp > 0) {
      const int ni = stack[--sp];
      const KernelBvhNode& nd = bvh.nodes[ni];
      const float dx = KernelBvh::Distance2(G.Q, nd.meanBox) * nd.invVarX;
      const float dd = KernelBvh::Distance2(G.R, nd.dirBox) * nd.invVarD;
      const float bound = nd.logCount + nd.maxLogPeak - 0.5f * std::max(dx, dd);
      const float boundX = nd.logCount + nd.maxLogPeakX - 0.5f * dx;
      if (bound <= nodeBudget && (!lamb || boundX <= nodeBudgetX)) {
        skipRel += FastExp(bound - totalF);
        if (lamb) skipRelX += FastExp(boundX - totalXF);
        continue;
      }
      if (nd.count > 0) {
        reach(ni);
      } else if (nd.leafEnd - nd.leafBegin <= kScanLeaves) {
        const int l0 = nd.leafBegin, m = nd.leafEnd - nd.leafBegin;
        int reached[kScanLeaves];
        double sums[2] = {skipRel, skipRelX};
        const int r = LeafScan(bvh.leaves, l0, m, G.Q, G.R, nodeBudget, nodeBudgetX, totalF, totalXF, lamb, reached, sums);
        skipRel = sums[0], skipRelX = sums[1];
        for (int t = 0; t < r; ++t) reach(bvh.leaves.node[size_t(reached[t])]);
      } else {
        stack[sp++] = nd.right, stack[sp++] = ni + 1;
      }
    }
  }
  const double eTiny = std::exp(-static_cast<double>(kTinyNats));
  skipRel += static_cast<double>(tiny) * eTiny;
  skipRelX += lamb ? static_cast<double>(tiny) * eTiny : 0.0;
  // The kernels get what the skipped nodes and tiny kernels left of the budget (2 in units of
  // exp(total): the nodes used at most 1), spent on the candidates with the smallest bounds, so
  // that as many kernels as possible are skipped while their summed bounds fit (1e-3 headroom
  // for the float bounds).
  const double roomRel = (2.0 - skipRel) / (1 + 1e-3), roomRelX = (2.0 - skipRelX) / (1 + 1e-3);
  // Candidates that fit at all (key <= 0) are binned by key (half-nat bins over [-40, 0], the
  // first bin open below); when they do not all fit together, the largest key threshold (a bin
  // edge) whose candidates below it fit is used, so skipping needs no sort and depends only on
  // the candidates, not on their order. The rest keep their collection order.
  constexpr int kBins = 80;
  double binRel[kBins] = {}, binRelX[kBins] = {};
  auto binOf = [](float key) { return std::clamp(static_cast<int>((key + 40.f) * 2.f), 0, kBins - 1); };
  double usedRel = 0, usedRelX = 0;
  for (Scratch::Candidate& cd : s.candidates) {
    cd.key = lamb ? std::max(cd.b - totalF, cd.bx - totalXF) : cd.b - totalF;
    if (cd.key > 0.f) continue;
    const int bin = binOf(cd.key);
    const double r = FastExp(cd.b - totalF), rx = lamb ? FastExp(cd.bx - totalXF) : 0.0;
    binRel[bin] += r, binRelX[bin] += rx;
    usedRel += r, usedRelX += rx;
  }
  int binLimit = kBins;  // candidates with key <= 0 in bins below this are skipped
  if (usedRel > roomRel || usedRelX > roomRelX) {
    usedRel = 0, usedRelX = 0;
    binLimit = 0;
    while (binLimit < kBins && usedRel + binRel[binLimit] <= roomRel && usedRelX + binRelX[binLimit] <= roomRelX)
      usedRel += binRel[binLimit], usedRelX += binRelX[binLimit], ++binLimit;
  }
  const size_t firstB = s.ranges.size();
  for (const Scratch::Candidate& cd : s.candidates) {
    if (cd.key <= 0.f && binOf(cd.key) < binLimit) continue;
    const int k = cd.k;
    if (s.ranges.size() > firstB && s.ranges.back().first + s.ranges.back().second == k) ++s.ranges.back().second;
    else s.ranges.push_back({k, 1});
  }
  skipRel += usedRel, skipRelX += usedRelX;
  if (s.ranges.size() > firstB) {
    s.more.assign(s.ranges.begin() + firstB, s.ranges.end());
    local.kernelEvals += Stream(s, obj.kernels.data(), s.more, pts.u, n, pts.stride, 0.f, mode, acc, negligible,
                                &local.negligibleBlocks);
  }
  // Float bounds (~1e-4 nats, |bound| < 1e3): 1e-3 headroom keeps the sums upper bounds.
  const double skipped = skipRel > 0 ? total + std::log(skipRel * (1 + 1e-3)) : neg;
  const double skippedX = skipRelX > 0 ? totalX + std::log(skipRelX * (1 + 1e-3)) : neg;
  // Points whose included weight is too small for the skipped bound take the exact path.
  std::vector<char>& exact = s.exact;
  exact.assign(n, 0);
  int nExact = 0;
  if (skipped > neg) {
    // Weights only grow from pass A on, so a point whose lower bound of its pass-A log W already
    // covers the skipped bound needs no logarithm (1e-4 nats of margin for the float
    // conversion, |bound| < 1e3).
    const float safeAbove = static_cast<float>(skipped - logTol + 1e-4);
    const float safeAboveX = static_cast<float>(skippedX - logTol + 1e-4);
    for (int i = 0; i < n; ++i) {
      if (s.logW[i] >= safeAbove && (!lamb || skippedX == neg || s.logWx[i] >= safeAboveX)) continue;
      const double lwi = acc.sumW[i] > 0 ? acc.maxLw[i] + std::log(static_cast<double>(acc.sumW[i])) : neg;
      bool bad = skipped > logTol + lwi;
      if (lamb && skippedX > neg) {
        const double lxi = acc.sumWx[i] > 0 ? acc.maxLx[i] + std::log(static_cast<double>(acc.sumWx[i])) : neg;
        bad = bad || skippedX > logTol + lxi;
      }
      if (bad) exact[i] = 1, ++nExact;
    }
  }
  if (nExact > 0) {
    s.subIdx.clear();
    for (int i = 0; i < n; ++i)
      if (exact[i]) s.subIdx.push_back(i);
    GatherPoints(pts, s.subIdx, s.sub);
    s.accExact.Reset(nExact, lamb);
    const std::vector<std::pair<int, int>> all{{0, K}};
    local.kernelEvals += Stream(s, obj.kernels.data(), all, s.sub.data(), nExact, nExact, 0.f, mode, s.accExact);
    const std::vector<int> idx = s.subIdx;
    local.kernelEvals += FinishAll(s, obj.kernels.data(), all, PointsSoA{s.sub.data(), nExact, nExact}, nullptr, 0.f,
                                   params, fallback, rgb, s.accExact, &local, &idx);
    local.exactPoints += nExact;
  }
  local.kernelEvals += FinishAll(s, obj.kernels.data(), s.ranges, pts, nExact > 0 ? &exact : nullptr, 0.f, params,
                                 fallback, rgb, acc, &local);
}

void EvaluateObject(const PreparedObject& obj, const PointsSoA& pts, const RegressionParams& params,
                    const Vec3f& fallback, float* rgb, RegressionStats* stats, RegressionScratch* scratch) {
  const int n = pts.n;
  if (n <= 0) return;
  const int K = static_cast<int>(obj.kernels.size());
  RegressionStats local;
  local.points = n;
  if (K == 0) {
    for (int i = 0; i < n; ++i) rgb[3 * i] = fallback[0], rgb[3 * i + 1] = fallback[1], rgb[3 * i + 2] = fallback[2];
    if (stats) stats->Add(local);
    return;
  }
  RegressionScratch own;
  Scratch& s = scratch ? scratch->impl() : own.impl();
  if (params.cull == CullMode::kBvh && obj.bvh.leafCount > 1) {
    EvaluateObjectBvh(s, obj, pts, params, fallback, rgb, local);
  } else {
    const bool lamb = params.lambertianFallback;
    s.acc.Reset(n, lamb);
    s.ranges.assign(1, {0, K});
    local.kernelEvals += Stream(s, obj.kernels.data(), s.ranges, pts.u, n, pts.stride, 0.f, lamb ? 1 : 0, s.acc);
    local.kernelEvals += FinishAll(s, obj.kernels.data(), s.ranges, pts, nullptr, 0.f, params, fallback, rgb, s.acc, &local);
  }
  if (stats) stats->Add(local);
}

Vec3f EvaluateObjectAt(const PreparedObject& obj, const Vec6f& u, const RegressionParams& params,
                       const Vec3f& fallback, RegressionStats* stats) {
  float rgb[3];
  EvaluateObject(obj, PointsSoA{u.data(), 1, 1}, params, fallback, rgb, stats);
  return Vec3f(rgb[0], rgb[1], rgb[2]);
}

void EvaluateGlobal(const std::vector<PreparedObject>& objects, const PointsSoA& pts, const RegressionParams& params,
                    const Vec3f& fallback, float* rgb, RegressionStats* stats, RegressionScratch* scratch) {
  const int n = pts.n;
  if (n <= 0) return;
  RegressionScratch own;
  Scratch& s = scratch ? scratch->impl() : own.impl();
  const bool lamb = params.lambertianFallback;
  s.acc.Reset(n, lamb);
  RegressionStats local;
  local.points = n;
  auto streamAll = [&](const float* u, int m, int stride, int mode, Acc& acc) {
    for (const PreparedObject& o : objects) {
      if (o.kernels.empty() || !std::isfinite(o.logShare)) continue;
      const std::vector<std::pair<int, int>> all{{0, static_cast<int>(o.kernels.size())}};
      local.kernelEvals += Stream(s, o.kernels.data(), all, u, m, stride, static_cast<float>(o.logShare), mode, acc);
    }
  };
  streamAll(pts.u, n, pts.stride, lamb ? 1 : 0, s.acc);
  std::vector<int> need;
  for (int i = 0; i < n; ++i)
    if (!Finish(s.acc, i, params, lamb ? 1 : 0, fallback, rgb + 3 * i, &local)) need.push_back(i);
  if (!need.empty()) {
    std::vector<float> sub;
    GatherPoints(pts, need, sub);
    const int m = static_cast<int>(need.size());
    s.accLamb.Reset(m, true, true);
    streamAll(sub.data(), m, m, 2, s.accLamb);
    for (int t = 0; t < m; ++t) Finish(s.accLamb, t, params, 2, fallback, rgb + 3 * need[t], &local);
  }
  if (stats) stats->Add(local);
}

RegressionParams ResidualParams(const RegressionParams& base) {
  RegressionParams rp = base;
  rp.colorTolerance = base.residualTolerance;
  rp.lambertianToNeutral = true;
  rp.neutralColour = Vec3f::Constant(0.5f);
  return rp;
}

bool PreparedModel::HasResidual() const {
  for (const PreparedObject& o : residual)
    if (!o.kernels.empty()) return true;
  return false;
}

void ReflectDirections(const PointsSoA& pts, const float* normals, int normalStride, float* out) {
  const int n = pts.n;
  for (int j = 0; j < 3; ++j) std::copy_n(pts.u + size_t(j) * pts.stride, n, out + size_t(j) * n);
  const float *dx = pts.u + 3 * size_t(pts.stride), *dy = dx + pts.stride, *dz = dy + pts.stride;
  const float *nx = normals, *ny = normals + normalStride, *nz = normals + 2 * size_t(normalStride);
  float *rx = out + 3 * size_t(n), *ry = rx + n, *rz = ry + n;
  for (int i = 0; i < n; ++i) {
    const float t = 2.f * (nx[i] * dx[i] + ny[i] * dy[i] + nz[i] * dz[i]);
    // A reflection of unit vectors about a unit normal is unit; renormalised against rounding.
    float x = t * nx[i] - dx[i], y = t * ny[i] - dy[i], z = t * nz[i] - dz[i];
    const float l = std::sqrt(x * x + y * y + z * z);
    const float inv = l > 0 ? 1.f / l : 0.f;
    rx[i] = x * inv, ry[i] = y * inv, rz[i] = z * inv;
  }
}

void EvaluateLayers(const PreparedModel& model, int object, const PointsSoA& pts, const float* normals, int normalStride,
                    const RegressionParams& params, const Vec3f& fallback, float* rgb, RegressionStats* stats,
                    RegressionScratch* scratch) {
  const int n = pts.n;
  if (n <= 0) return;
  const bool global = params.cull == CullMode::kNone;
  RegressionScratch own;
  RegressionScratch& sc = scratch ? *scratch : own;
  if (global) EvaluateGlobal(model.objects, pts, params, fallback, rgb, stats, &sc);
  else EvaluateObject(model.objects[size_t(object)], pts, params, fallback, rgb, stats, &sc);
  const bool residual = global ? model.HasResidual()
                               : size_t(object) < model.residual.size() && !model.residual[size_t(object)].kernels.empty();
  if (!residual || !normals) return;
  std::vector<float> r(6 * size_t(n)), res(3 * size_t(n));
  ReflectDirections(pts, normals, normalStride, r.data());
  const RegressionParams rp = ResidualParams(params);
  const PointsSoA rpts{r.data(), n, n};
  const Vec3f zero(0.5f, 0.5f, 0.5f);  // no residual
  if (global) EvaluateGlobal(model.residual, rpts, rp, zero, res.data(), stats, &sc);
  else EvaluateObject(model.residual[size_t(object)], rpts, rp, zero, res.data(), stats, &sc);
  for (size_t i = 0; i < 3 * size_t(n); ++i) rgb[i] = std::clamp(rgb[i] + 2.f * res[i] - 1.f, 0.f, 1.f);
}

}  // namespace smoe
