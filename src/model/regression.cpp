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
#include "regression_kernels.h"

namespace smoe {
using regression_detail::Acc;
using regression_detail::AccumulateMode;
using regression_detail::Clamp01;
using regression_detail::kChunk;
using regression_detail::kNegInf;
using regression_detail::kScanLeaves;

namespace {

constexpr double kLog2Pi = 1.8378770664093454836;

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

// The first pass of a group: the direction support too when the Lambertian fallback is on.
AccumulateMode SupportMode(bool lambertian) {
  return lambertian ? AccumulateMode::kSupport : AccumulateMode::kGates;
}

// Streams kernel ranges through the accumulators in chunks of kChunk kernels; fragmented ranges
// are gathered into a contiguous copy first, so every chunk (and its max/rescale pass over the
// points) is full. Returns kernel-point evaluations (log weights computed; a block's negligible
// kernels, see AccumulateBlock, count as evaluated; they are added to *skipped).
int64_t Stream(Scratch& s, const KernelEval* ks, const std::vector<std::pair<int, int>>& ranges, const float* u, int n,
               int stride, float logOffset, AccumulateMode mode, Acc& acc,
               float negligible = std::numeric_limits<float>::infinity(), int64_t* skipped = nullptr) {
  // Rows of log weights start on 64-byte boundaries (ld a multiple of 16 floats), so each block
  // of 16 points reads one cache line per kernel.
  const int ld = (n + 15) / 16 * 16;
  const size_t need = static_cast<size_t>(kChunk) * ld + 16;
  if (s.lw.size() < need) s.lw.resize(need), s.lwx.resize(need);
  auto aligned = [](std::vector<float>& v) {
    const uintptr_t p = reinterpret_cast<uintptr_t>(v.data());
    return v.data() + ((64 - p % 64) % 64) / sizeof(float);
  };
  float* const lw = aligned(s.lw);
  float* const lwx = aligned(s.lwx);
  if (s.chunkMax.size() < static_cast<size_t>(n)) s.chunkMax.resize(n), s.chunkMaxX.resize(n);
  s.gather.resize(kChunk);
  int64_t evals = 0;
  auto run = [&](const KernelEval* chunk, int m) {
    regression_detail::LogWeights(chunk, m, u, n, stride, logOffset, lw, lwx, ld);
    const int64_t sk =
        regression_detail::Accumulate(chunk, m, u, n, stride, mode, negligible, lw, lwx, ld, s.chunkMax.data(), s.chunkMaxX.data(), acc);
    if (skipped) *skipped += sk;
    evals += static_cast<int64_t>(m) * n;
  };
  int pending = 0;
  for (const auto& [first, count] : ranges) {
    int c = 0;
    // Whole chunks straight from the kernel array when nothing is pending.
    while (pending == 0 && count - c >= kChunk) {
      run(ks + first + c, kChunk);
      c += kChunk;
    }
    for (; c < count; ++c) {
      s.gather[pending++] = ks[first + c];
      if (pending == kChunk) run(s.gather.data(), pending), pending = 0;
    }
  }
  if (pending > 0) run(s.gather.data(), pending);
  return evals;
}

// Final colour of point i (Lambertian blend as in regression.h). Returns false, writing nothing,
// when the blend is needed but the direction-marginalised colours were not accumulated (kSupport).
bool Finish(const Acc& a, int i, const RegressionParams& p, AccumulateMode mode, const Vec3f& fallback, float* out,
            RegressionStats* stats) {
  if (!(a.sumW[i] > 0.f)) {
    out[0] = fallback[0], out[1] = fallback[1], out[2] = fallback[2];
    return true;
  }
  const float inv = 1.f / a.sumW[i];
  float c[3] = {a.r[i] * inv, a.g[i] * inv, a.b[i] * inv};
  if (mode != AccumulateMode::kGates && a.sumWx[i] > 0.f && a.swc[i] > 0.f) {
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
      if (mode == AccumulateMode::kSupport) return false;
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
    if (!Finish(acc, i, p, SupportMode(lamb), fallback, rgb + 3 * o, stats)) s.subLIdx.push_back(i);
  }
  if (s.subLIdx.empty()) return 0;
  const std::vector<int> need = s.subLIdx;
  GatherPoints(pts, need, s.subL);
  const int m = static_cast<int>(need.size());
  const std::vector<float> sub = s.subL;
  s.accLamb.Reset(m, true, true);
  const int64_t evals = Stream(s, ks, ranges, sub.data(), m, m, logOffset, AccumulateMode::kMarginalColours, s.accLamb);
  for (int t = 0; t < m; ++t) {
    const int o = idx ? (*idx)[need[t]] : need[t];
    Finish(s.accLamb, t, p, AccumulateMode::kMarginalColours, fallback, rgb + 3 * o, stats);
  }
  return evals;
}

}  // namespace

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

// Pass A: kernels of the leaves whose box (union of truncated extents) overlaps the group's
// positions (stamped, so that pass B skips them), except those whose 6-D interval bound is
// firstPassRadius^2 / 2 nats below the largest such bound (typically far out in direction):
// these are deferred to pass B's candidates with that bound instead of being evaluated now.
// Fills s.ranges (kernels to evaluate now, in runs) and s.candidates (the deferred ones).
void FirstPass(Scratch& s, const PreparedObject& obj, const Box6& G, const RegressionParams& params) {
  const bool lamb = params.lambertianFallback;
  const KernelBvh& bvh = obj.bvh;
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
}

// Pass B: skip nodes whose bound fits their share (the nodes' half of the budget shared
// equally by at most leafCount skipped nodes) and collect the kernels of the other leaves not
// in pass A. Kernels whose bounds are kTinyNats below the totals in both b and bx are always
// skipped and counted as e^-kTinyNats of the totals each (an upper bound that needs no exp;
// most kernels the traversal reaches are tiny). Skipped weight is kept relative to the totals
// (each term is at most 1); the caller converts it back to logs. Bounds are compared in float; the
// 1e-3 margins cover its rounding (|bound| < 1e3, so the float error is below 1e-4 nats).
// Returns the skipped weight relative to exp(total) and exp(totalX) (6-D, position marginals).
std::pair<double, double> SecondPass(Scratch& s, const PreparedObject& obj, const Box6& G, double total, double totalX,
                                     bool lamb) {
  const KernelBvh& bvh = obj.bvh;
  const float totalF = static_cast<float>(total), totalXF = static_cast<float>(totalX);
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
        const int r = regression_detail::LeafScan(bvh.leaves, l0, m, G.Q, G.R, nodeBudget, nodeBudgetX, totalF, totalXF,
                                                  lamb, reached, sums);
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
  return {skipRel, skipRelX};
}

}  // namespace

// The kBvh cull of regression.h for one group of points (a tile's pixels of one object).
void EvaluateObjectBvh(Scratch& s, const PreparedObject& obj, const PointsSoA& pts, const RegressionParams& params,
                       const Vec3f& fallback, float* rgb, RegressionStats& local) {
  const bool lamb = params.lambertianFallback;
  const AccumulateMode mode = SupportMode(lamb);
  const KernelBvh& bvh = obj.bvh;
  const int K = static_cast<int>(obj.kernels.size());
  const int n = pts.n;
  const Box6 G = BoxOf(pts);
  if (s.stamp.size() < bvh.nodes.size()) s.stamp.assign(bvh.nodes.size(), 0), s.stampValue = 0;
  if (++s.stampValue == 0) std::fill(s.stamp.begin(), s.stamp.end(), 0), s.stampValue = 1;
  FirstPass(s, obj, G, params);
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
  const auto [skipRelB, skipRelXB] = SecondPass(s, obj, G, total, totalX, lamb);
  double skipRel = skipRelB, skipRelX = skipRelXB;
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
    local.kernelEvals += Stream(s, obj.kernels.data(), s.ranges, pts.u, n, pts.stride, 0.f, SupportMode(lamb), s.acc);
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
  auto streamAll = [&](const float* u, int m, int stride, AccumulateMode mode, Acc& acc) {
    for (const PreparedObject& o : objects) {
      if (o.kernels.empty() || !std::isfinite(o.logShare)) continue;
      const std::vector<std::pair<int, int>> all{{0, static_cast<int>(o.kernels.size())}};
      local.kernelEvals += Stream(s, o.kernels.data(), all, u, m, stride, static_cast<float>(o.logShare), mode, acc);
    }
  };
  streamAll(pts.u, n, pts.stride, SupportMode(lamb), s.acc);
  std::vector<int> need;
  for (int i = 0; i < n; ++i)
    if (!Finish(s.acc, i, params, SupportMode(lamb), fallback, rgb + 3 * i, &local)) need.push_back(i);
  if (!need.empty()) {
    std::vector<float> sub;
    GatherPoints(pts, need, sub);
    const int m = static_cast<int>(need.size());
    s.accLamb.Reset(m, true, true);
    streamAll(sub.data(), m, m, AccumulateMode::kMarginalColours, s.accLamb);
    for (int t = 0; t < m; ++t) Finish(s.accLamb, t, params, AccumulateMode::kMarginalColours, fallback, rgb + 3 * need[t], &local);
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
