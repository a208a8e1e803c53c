// SMoE regression: kernel precomputation, streaming log-sum-exp evaluation, safe BVH culling
// (the bound is derived in regression.h and kernel_bvh.h).
#include "smoe/model/regression.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"

namespace smoe {
namespace {

constexpr float kNegInf = -std::numeric_limits<float>::infinity();
constexpr double kLog2Pi = 1.8378770664093454836;

// exp(x) for float, branch free so loops over points vectorise. Cody-Waite range reduction
// x = n ln2 + r, |r| <= ln2 / 2, and the minimax polynomial of the Cephes library's expf
// (S. L. Moshier, Cephes Math Library 2.2, expf.c): e^r = 1 + r + r^2 P(r), relative error about
// 1e-7 (2 ulp). Inputs below -87 give 0 (never a denormal or NaN), so -inf maps to 0.
inline float FastExp(float x) {
  x = std::max(x, -87.0f);
  x = std::min(x, 88.0f);
  const float t = x * 1.44269504088896341f;
  const int n = static_cast<int>(t + (t >= 0.f ? 0.5f : -0.5f));
  const float fn = static_cast<float>(n);
  float r = x - fn * 0.693359375f;
  r = r - fn * -2.12194440e-4f;
  const float r2 = r * r;
  float p = 1.9875691500E-4f;
  p = p * r + 1.3981999507E-3f;
  p = p * r + 8.3334519073E-3f;
  p = p * r + 4.1665795894E-2f;
  p = p * r + 1.6666665459E-1f;
  p = p * r + 5.0000001201E-1f;
  const float er = p * r2 + r + 1.0f;
  int32_t bits = (n + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return x <= -87.0f ? 0.0f : er * scale;
}

inline float Clamp01(float v) { return std::min(std::max(v, 0.0f), 1.0f); }

// Per-point running accumulators of the streaming log-sum-exp.
struct Acc {
  std::vector<float> maxLw, sumW, r, g, b;          // 6-D gates, experts
  std::vector<float> maxLx, sumWx, rx, gx, bx, sumD;  // position-marginal gates (Lambertian)
  void Reset(int n, bool lamb) {
    auto init = [n](std::vector<float>& v, float x) { v.assign(n, x); };
    init(maxLw, kNegInf), init(sumW, 0.f), init(r, 0.f), init(g, 0.f), init(b, 0.f);
    if (lamb) init(maxLx, kNegInf), init(sumWx, 0.f), init(rx, 0.f), init(gx, 0.f), init(bx, 0.f), init(sumD, 0.f);
  }
};

struct Scratch {
  static constexpr int kChunk = 64;  // kernels evaluated per streaming step
  std::vector<float> lw, lwx, zd;    // kChunk x n
  std::vector<float> chunkMax, chunkMaxX;
  Acc acc, accExact;
  std::vector<std::pair<int, int>> ranges;
  std::vector<uint32_t> stamp;
  uint32_t stampValue = 0;
  std::vector<float> sub;            // SoA of the points that need the exact path
  std::vector<int> subIdx;
  std::vector<float> subRgb;
};

Scratch& ThreadScratch() {
  thread_local Scratch s;
  return s;
}

// Log weights of kernels [k0, k0 + m) at all points (rows of n). The body is written so that
// the loop over points vectorises; target_clones lets it use AVX2 where the CPU has it.
__attribute__((target_clones("avx2", "default")))
void LogWeights(const KernelEval* ks, int m, const float* u, int n, int stride, float logOffset, bool lamb,
                float* lw, float* lwx, float* zd) {
  const float* u0 = u;
  const float* u1 = u + stride;
  const float* u2 = u + 2 * stride;
  const float* u3 = u + 3 * stride;
  const float* u4 = u + 4 * stride;
  const float* u5 = u + 5 * stride;
  for (int j = 0; j < m; ++j) {
    const KernelEval& k = ks[j];
    const float* P = k.P;
    float* out = lw + static_cast<size_t>(j) * n;
    float* outx = lwx + static_cast<size_t>(j) * n;
    float* outd = zd + static_cast<size_t>(j) * n;
    const float ln = k.logNorm + logOffset, lnx = k.logNormX + logOffset;
    for (int i = 0; i < n; ++i) {
      const float e0 = u0[i] - k.mu[0], e1 = u1[i] - k.mu[1], e2 = u2[i] - k.mu[2];
      const float e3 = u3[i] - k.mu[3], e4 = u4[i] - k.mu[4], e5 = u5[i] - k.mu[5];
      const float z0 = P[0] * e0;
      const float z1 = P[1] * e0 + P[2] * e1;
      const float z2 = P[3] * e0 + P[4] * e1 + P[5] * e2;
      const float z3 = P[6] * e0 + P[7] * e1 + P[8] * e2 + P[9] * e3;
      const float z4 = P[10] * e0 + P[11] * e1 + P[12] * e2 + P[13] * e3 + P[14] * e4;
      const float z5 = P[15] * e0 + P[16] * e1 + P[17] * e2 + P[18] * e3 + P[19] * e4 + P[20] * e5;
      const float zx2 = z0 * z0 + z1 * z1 + z2 * z2;
      const float zd2 = z3 * z3 + z4 * z4 + z5 * z5;
      out[i] = ln - 0.5f * (zx2 + zd2);
      if (lamb) {
        outx[i] = lnx - 0.5f * zx2;
        outd[i] = zd2;
      }
    }
  }
}

// Adds rows of log weights into the accumulators (rescaling where a new maximum appears).
__attribute__((target_clones("avx2", "default")))
void Accumulate(const KernelEval* ks, int m, const float* u, int n, int stride, bool lamb, const float* lw,
                const float* lwx, const float* zd, float* chunkMax, float* chunkMaxX, Acc& a) {
  for (int i = 0; i < n; ++i) chunkMax[i] = a.maxLw[i];
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < n; ++i) chunkMax[i] = std::max(chunkMax[i], lw[static_cast<size_t>(j) * n + i]);
  for (int i = 0; i < n; ++i) {
    if (chunkMax[i] > a.maxLw[i]) {
      const float s = a.maxLw[i] == kNegInf ? 0.f : FastExp(a.maxLw[i] - chunkMax[i]);
      a.sumW[i] *= s, a.r[i] *= s, a.g[i] *= s, a.b[i] *= s;
      a.maxLw[i] = chunkMax[i];
    }
  }
  if (lamb) {
    for (int i = 0; i < n; ++i) chunkMaxX[i] = a.maxLx[i];
    for (int j = 0; j < m; ++j)
      for (int i = 0; i < n; ++i) chunkMaxX[i] = std::max(chunkMaxX[i], lwx[static_cast<size_t>(j) * n + i]);
    for (int i = 0; i < n; ++i) {
      if (chunkMaxX[i] > a.maxLx[i]) {
        const float s = a.maxLx[i] == kNegInf ? 0.f : FastExp(a.maxLx[i] - chunkMaxX[i]);
        a.sumWx[i] *= s, a.rx[i] *= s, a.gx[i] *= s, a.bx[i] *= s, a.sumD[i] *= s;
        a.maxLx[i] = chunkMaxX[i];
      }
    }
  }
  const float* u0 = u;
  const float* u1 = u + stride;
  const float* u2 = u + 2 * stride;
  const float* u3 = u + 3 * stride;
  const float* u4 = u + 4 * stride;
  const float* u5 = u + 5 * stride;
  for (int j = 0; j < m; ++j) {
    const KernelEval& k = ks[j];
    const float* W = k.W;
    const float* row = lw + static_cast<size_t>(j) * n;
    for (int i = 0; i < n; ++i) {
      const float w = FastExp(row[i] - a.maxLw[i]);
      const float x0 = u0[i], x1 = u1[i], x2 = u2[i], x3 = u3[i], x4 = u4[i], x5 = u5[i];
      const float mr = Clamp01(k.b[0] + W[0] * x0 + W[1] * x1 + W[2] * x2 + W[3] * x3 + W[4] * x4 + W[5] * x5);
      const float mg = Clamp01(k.b[1] + W[6] * x0 + W[7] * x1 + W[8] * x2 + W[9] * x3 + W[10] * x4 + W[11] * x5);
      const float mb = Clamp01(k.b[2] + W[12] * x0 + W[13] * x1 + W[14] * x2 + W[15] * x3 + W[16] * x4 + W[17] * x5);
      a.sumW[i] += w;
      a.r[i] += w * mr;
      a.g[i] += w * mg;
      a.b[i] += w * mb;
    }
    if (lamb) {
      const float* Wx = k.Wx;
      const float* rowx = lwx + static_cast<size_t>(j) * n;
      const float* rowd = zd + static_cast<size_t>(j) * n;
      for (int i = 0; i < n; ++i) {
        const float wx = FastExp(rowx[i] - a.maxLx[i]);
        const float wd = FastExp(rowx[i] - a.maxLx[i] - 0.5f * rowd[i]);
        const float x0 = u0[i], x1 = u1[i], x2 = u2[i];
        a.sumWx[i] += wx;
        a.sumD[i] += wd;
        a.rx[i] += wx * Clamp01(k.bx[0] + Wx[0] * x0 + Wx[1] * x1 + Wx[2] * x2);
        a.gx[i] += wx * Clamp01(k.bx[1] + Wx[3] * x0 + Wx[4] * x1 + Wx[5] * x2);
        a.bx[i] += wx * Clamp01(k.bx[2] + Wx[6] * x0 + Wx[7] * x1 + Wx[8] * x2);
      }
    }
  }
}

// Streams kernel ranges through the accumulators; returns kernel-point evaluations.
int64_t Stream(Scratch& s, const KernelEval* ks, const std::vector<std::pair<int, int>>& ranges, const float* u, int n,
               int stride, float logOffset, bool lamb, Acc& acc) {
  const size_t need = static_cast<size_t>(Scratch::kChunk) * n;
  if (s.lw.size() < need) s.lw.resize(need), s.lwx.resize(need), s.zd.resize(need);
  if (s.chunkMax.size() < static_cast<size_t>(n)) s.chunkMax.resize(n), s.chunkMaxX.resize(n);
  int64_t evals = 0;
  for (const auto& [first, count] : ranges) {
    for (int c = 0; c < count; c += Scratch::kChunk) {
      const int m = std::min(Scratch::kChunk, count - c);
      LogWeights(ks + first + c, m, u, n, stride, logOffset, lamb, s.lw.data(), s.lwx.data(), s.zd.data());
      Accumulate(ks + first + c, m, u, n, stride, lamb, s.lw.data(), s.lwx.data(), s.zd.data(), s.chunkMax.data(),
                 s.chunkMaxX.data(), acc);
      evals += static_cast<int64_t>(m) * n;
    }
  }
  return evals;
}

// Final colours from the accumulators (Lambertian blend as in regression.h).
void Finish(const Acc& a, int i, const RegressionParams& p, bool lamb, const Vec3f& fallback, float* out,
            RegressionStats* stats) {
  if (!(a.sumW[i] > 0.f)) {
    out[0] = fallback[0], out[1] = fallback[1], out[2] = fallback[2];
    return;
  }
  const float inv = 1.f / a.sumW[i];
  float c[3] = {a.r[i] * inv, a.g[i] * inv, a.b[i] * inv};
  if (lamb && a.sumWx[i] > 0.f) {
    const float invx = 1.f / a.sumWx[i];
    const double logD = std::log(std::max(static_cast<double>(a.sumD[i] * invx), 1e-300));
    const double s2 = p.lambertianStart * p.lambertianStart, f2 = p.lambertianFull * p.lambertianFull;
    const float alpha = static_cast<float>(std::clamp((s2 + 2.0 * logD) / (s2 - f2), 0.0, 1.0));
    if (alpha > 0.f) {
      c[0] += alpha * (a.rx[i] * invx - c[0]);
      c[1] += alpha * (a.gx[i] * invx - c[1]);
      c[2] += alpha * (a.bx[i] * invx - c[2]);
      if (stats) ++stats->lambertianPoints;
    }
  }
  for (int ch = 0; ch < 3; ++ch) out[ch] = Clamp01(c[ch]);
}

// log(e^a + e^b) without overflow.
inline double LogAddExp(double a, double b) {
  if (a == -std::numeric_limits<double>::infinity()) return b;
  if (b == -std::numeric_limits<double>::infinity()) return a;
  const double m = std::max(a, b);
  return m + std::log(std::exp(a - m) + std::exp(b - m));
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
  if (!(lambertianStart > 0 && lambertianFull > lambertianStart && std::isfinite(lambertianFull)))
    throw Error("Lambertian fallback radii {} and {} must satisfy 0 < start < full", lambertianStart, lambertianFull);
}

void RegressionStats::Add(const RegressionStats& o) {
  points += o.points;
  kernelEvals += o.kernelEvals;
  exactPoints += o.exactPoints;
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
  }
  PreparedObject obj;
  obj.bvh = KernelBvh::Build(ext, &obj.order);
  obj.kernels.resize(K);
  for (int i = 0; i < K; ++i) obj.kernels[i] = evals[obj.order[i]];
  return obj;
}

PreparedModel PrepareModel(const Model& model, const RegressionParams& params) {
  params.Validate();
  PreparedModel pm;
  pm.params = params;
  pm.objects.resize(model.objects.size());
  const double total = static_cast<double>(std::max<int64_t>(model.SampleCount(), 1));
  std::vector<std::string> errors(model.objects.size());
  ParallelFor(static_cast<int64_t>(model.objects.size()), 1, [&](int64_t b, int64_t e) {
    for (int64_t o = b; o < e; ++o) {
      try {
        pm.objects[o] = PrepareObject(model.objects[o].kernels, params, "object '" + model.objects[o].name + "'");
      } catch (const Error& err) {
        errors[o] = err.what();
      }
      const double share = static_cast<double>(model.objects[o].samples) / total;
      pm.objects[o].logShare = share > 0 ? std::log(share) : -std::numeric_limits<double>::infinity();
    }
  });
  for (const auto& e : errors)
    if (!e.empty()) throw Error(e);
  return pm;
}

void EvaluateObject(const PreparedObject& obj, const PointsSoA& pts, const RegressionParams& params,
                    const Vec3f& fallback, float* rgb, RegressionStats* stats) {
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
  Scratch& s = ThreadScratch();
  const bool lamb = params.lambertianFallback;
  Acc& acc = s.acc;
  acc.Reset(n, lamb);
  s.ranges.clear();
  std::vector<char> exact;  // filled only on the bvh path
  const bool useBvh = params.cull == CullMode::kBvh && obj.bvh.leafCount > 1;
  if (!useBvh) {
    s.ranges.push_back({0, K});
    local.kernelEvals += Stream(s, obj.kernels.data(), s.ranges, pts.u, n, pts.stride, 0.f, lamb, acc);
  } else {
    Bounds3f Q, R;
    for (int i = 0; i < n; ++i) {
      Q.Extend(Vec3f(pts.u[i], pts.u[pts.stride + i], pts.u[2 * pts.stride + i]));
      R.Extend(Vec3f(pts.u[3 * pts.stride + i], pts.u[4 * pts.stride + i], pts.u[5 * pts.stride + i]));
    }
    const KernelBvh& bvh = obj.bvh;
    if (s.stamp.size() < bvh.nodes.size()) s.stamp.assign(bvh.nodes.size(), 0), s.stampValue = 0;
    if (++s.stampValue == 0) std::fill(s.stamp.begin(), s.stamp.end(), 0), s.stampValue = 1;
    // Pass A: kernels whose truncated extent overlaps the group.
    bvh.ForEachLeafOverlapping(Q, [&](int first, int count) { s.ranges.push_back({first, count}); });
    // Leaves are identified by their first kernel (ranges are disjoint): mark via node index.
    // Recover node indices by a second pass that is cheap (same traversal), marking stamps.
    {
      int stack[64], sp = 0;
      stack[sp++] = 0;
      while (sp > 0) {
        const int ni = stack[--sp];
        const KernelBvhNode& nd = bvh.nodes[ni];
        if (!KernelBvh::Overlaps(nd.box, Q)) continue;
        if (nd.count > 0) s.stamp[ni] = s.stampValue;
        else stack[sp++] = nd.right, stack[sp++] = ni + 1;
      }
    }
    local.kernelEvals += Stream(s, obj.kernels.data(), s.ranges, pts.u, n, pts.stride, 0.f, lamb, acc);
    // Budget from the smallest total weight found (a low outlier only sends itself to the exact
    // path: the floor is the median minus 6 nats).
    std::vector<float> logW(n), logWx(lamb ? n : 0);
    for (int i = 0; i < n; ++i) {
      logW[i] = acc.sumW[i] > 0 ? acc.maxLw[i] + std::log(acc.sumW[i]) : kNegInf;
      if (lamb) logWx[i] = acc.sumWx[i] > 0 ? acc.maxLx[i] + std::log(acc.sumWx[i]) : kNegInf;
    }
    auto floorOf = [n](std::vector<float> v) {
      std::vector<float> sorted = v;
      std::nth_element(sorted.begin(), sorted.begin() + n / 2, sorted.end());
      const float median = sorted[n / 2];
      return std::max(*std::min_element(v.begin(), v.end()), median - 6.f);
    };
    const double logTol = std::log(params.colorTolerance);
    const double logLeaves = std::log(static_cast<double>(bvh.leafCount));
    const double neg = -std::numeric_limits<double>::infinity();
    const double budget = logW.empty() ? neg : logTol + floorOf(logW) - logLeaves;
    const double budgetX = lamb ? logTol + floorOf(logWx) - logLeaves : 0.0;
    // Pass B: skip nodes whose bound fits the budget, evaluate the remaining leaves.
    double skipped = neg, skippedX = neg;
    const size_t firstB = s.ranges.size();
    int stack[64], sp = 0;
    stack[sp++] = 0;
    while (sp > 0) {
      const int ni = stack[--sp];
      const KernelBvhNode& nd = bvh.nodes[ni];
      const double logCount = std::log(static_cast<double>(nd.kernels));
      const double dx = KernelBvh::Distance2(Q, nd.meanBox) * nd.invVarX;
      const double dd = KernelBvh::Distance2(R, nd.dirBox) * nd.invVarD;
      const double bound = logCount + nd.maxLogPeak - 0.5 * std::max(dx, dd);
      const double boundX = logCount + nd.maxLogPeakX - 0.5 * dx;
      if (bound <= budget && (!lamb || boundX <= budgetX)) {
        skipped = LogAddExp(skipped, bound);
        if (lamb) skippedX = LogAddExp(skippedX, boundX);
        continue;
      }
      if (nd.count > 0) {
        if (s.stamp[ni] != s.stampValue) s.ranges.push_back({nd.first, nd.count});
      } else {
        stack[sp++] = nd.right, stack[sp++] = ni + 1;
      }
    }
    if (s.ranges.size() > firstB) {
      std::vector<std::pair<int, int>> more(s.ranges.begin() + firstB, s.ranges.end());
      local.kernelEvals += Stream(s, obj.kernels.data(), more, pts.u, n, pts.stride, 0.f, lamb, acc);
    }
    // Points whose included weight is too small for the skipped bound take the exact path.
    exact.assign(n, 0);
    int nExact = 0;
    if (skipped > neg) {
      for (int i = 0; i < n; ++i) {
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
      s.sub.resize(static_cast<size_t>(6) * nExact);
      for (int j = 0; j < 6; ++j)
        for (int t = 0; t < nExact; ++t) s.sub[j * nExact + t] = pts.u[j * pts.stride + s.subIdx[t]];
      s.accExact.Reset(nExact, lamb);
      std::vector<std::pair<int, int>> all{{0, K}};
      local.kernelEvals += Stream(s, obj.kernels.data(), all, s.sub.data(), nExact, nExact, 0.f, lamb, s.accExact);
      for (int t = 0; t < nExact; ++t) Finish(s.accExact, t, params, lamb, fallback, rgb + 3 * s.subIdx[t], &local);
      local.exactPoints += nExact;
    }
  }
  for (int i = 0; i < n; ++i)
    if (exact.empty() || !exact[i]) Finish(acc, i, params, lamb, fallback, rgb + 3 * i, &local);
  if (stats) stats->Add(local);
}

Vec3f EvaluateObjectAt(const PreparedObject& obj, const Vec6f& u, const RegressionParams& params,
                       const Vec3f& fallback, RegressionStats* stats) {
  float rgb[3];
  EvaluateObject(obj, PointsSoA{u.data(), 1, 1}, params, fallback, rgb, stats);
  return Vec3f(rgb[0], rgb[1], rgb[2]);
}

void EvaluateGlobal(const PreparedModel& model, const PointsSoA& pts, const RegressionParams& params,
                    const Vec3f& fallback, float* rgb, RegressionStats* stats) {
  const int n = pts.n;
  if (n <= 0) return;
  Scratch& s = ThreadScratch();
  const bool lamb = params.lambertianFallback;
  s.acc.Reset(n, lamb);
  RegressionStats local;
  local.points = n;
  for (const PreparedObject& o : model.objects) {
    if (o.kernels.empty() || !std::isfinite(o.logShare)) continue;
    std::vector<std::pair<int, int>> all{{0, static_cast<int>(o.kernels.size())}};
    local.kernelEvals += Stream(s, o.kernels.data(), all, pts.u, n, pts.stride, static_cast<float>(o.logShare), lamb, s.acc);
  }
  for (int i = 0; i < n; ++i) Finish(s.acc, i, params, lamb, fallback, rgb + 3 * i, &local);
  if (stats) stats->Add(local);
}

}  // namespace smoe
