// The truncated E-step (fit.h, step 3): each sample is evaluated against the kernels whose
// position extent (truncation standard deviations per axis) contains it, found through the
// kernel BVH, or against all kernels when none does; responsibilities are grouped by kernel in
// sample order (a counting sort), so the statistics summed from them do not depend on the
// thread count.
#include <Eigen/Cholesky>
#include <cmath>
#include <limits>

#include "fit_internal.h"
#include "smoe/core/error.h"
#include "smoe/core/parallel.h"

namespace smoe::fit {
namespace {

constexpr double kLog2Pi = 1.8378770664093454836;

// Returns false when the covariance is not positive definite.
bool MakeEKernel(const Kernel& kn, double truncation, EKernel& e) {
  Eigen::LLT<Mat9d> llt(kn.cov);
  if (llt.info() != Eigen::Success) return false;
  const Mat9d L = llt.matrixL();
  const Mat9d P = L.triangularView<Eigen::Lower>().solve(Mat9d::Identity());
  double logDet = 0;
  for (int i = 0; i < 9; ++i) logDet += std::log(L(i, i));
  for (int i = 0; i < 9; ++i) e.mu[i] = kn.mean[i];
  for (int r = 0, o = 0; r < 9; ++r)
    for (int c = 0; c <= r; ++c) e.P[o++] = P(r, c);
  e.logNorm = std::log(kn.prior) - 4.5 * kLog2Pi - logDet;
  const Vec3f m = kn.mean.head<3>().cast<float>();
  const Vec3f half = (truncation * kn.cov.diagonal().head<3>().cwiseSqrt()).cast<float>();
  e.box = Bounds3f();
  e.box.Extend(Vec3f(m - half));
  e.box.Extend(Vec3f(m + half));
  return std::isfinite(e.logNorm);
}

inline double LogDensity(const EKernel& e, const float* y) {
  double d[9];
  for (int i = 0; i < 9; ++i) d[i] = static_cast<double>(y[i]) - e.mu[i];
  double q = 0;
  const double* P = e.P;
  for (int r = 0; r < 9; ++r) {
    double z = 0;
    for (int c = 0; c <= r; ++c) z += P[c] * d[c];
    P += r + 1;
    q += z * z;
  }
  return e.logNorm - 0.5 * q;
}

}  // namespace

EModel BuildEModel(const std::vector<Kernel>& kernels, double truncation) {
  EModel m;
  const int K = static_cast<int>(kernels.size());
  std::vector<EKernel> ek(K);
  std::vector<KernelExtent> ext(K);
  for (int k = 0; k < K; ++k) {
    if (!MakeEKernel(kernels[k], truncation, ek[k]))
      throw Error("kernel {}: covariance lost positive definiteness during the fit (enable regularisation)", k);
    ext[k].mean = kernels[k].mean.head<3>().cast<float>();
    ext[k].dir = kernels[k].mean.segment<3>(3).cast<float>();
    ext[k].box = ek[k].box;
  }
  m.bvh = KernelBvh::Build(ext, &m.order);
  m.k.resize(K);
  for (int i = 0; i < K; ++i) m.k[i] = ek[m.order[i]];
  return m;
}

Responsibilities EStep(const EModel& em, const std::vector<float>& y, bool exact) {
  const int64_t n = static_cast<int64_t>(y.size() / kY);
  const int K = static_cast<int>(em.k.size());
  const int64_t chunks = (n + kChunk - 1) / kChunk;
  struct ChunkOut {
    std::vector<int32_t> k, s;
    std::vector<double> r;
    double ll = 0;
  };
  std::vector<ChunkOut> out(chunks);
  Responsibilities res;
  res.best.assign(n, -1);
  ParallelFor(chunks, 1, [&](int64_t c0, int64_t c1) {
    std::vector<std::pair<int, double>> cand;
    for (int64_t c = c0; c < c1; ++c) {
      ChunkOut& co = out[c];
      const int64_t s0 = c * kChunk, s1 = std::min(n, s0 + kChunk);
      for (int64_t s = s0; s < s1; ++s) {
        const float* ys = y.data() + kY * s;
        cand.clear();
        if (!exact) {
          const Vec3f x(ys[0], ys[1], ys[2]);
          Bounds3f q;
          q.Extend(x);
          em.bvh.ForEachLeafOverlapping(q, [&](int first, int count) {
            for (int k = first; k < first + count; ++k)
              if (em.k[k].box.Contains(x)) cand.push_back({k, LogDensity(em.k[k], ys)});
          });
        }
        if (cand.empty())
          for (int k = 0; k < K; ++k) cand.push_back({k, LogDensity(em.k[k], ys)});
        double m = -std::numeric_limits<double>::infinity();
        for (const auto& [k, l] : cand) m = std::max(m, l);
        double sum = 0;
        for (const auto& [k, l] : cand) sum += std::exp(l - m);
        const double lse = m + std::log(sum);
        co.ll += lse;
        double bestR = -1;
        for (const auto& [k, l] : cand) {
          const double r = std::exp(l - lse);
          if (!exact && r < 1e-10) continue;
          co.k.push_back(em.order[k]);
          co.s.push_back(static_cast<int32_t>(s));
          co.r.push_back(r);
          if (r > bestR) bestR = r, res.best[s] = em.order[k];
        }
      }
    }
  });
  // Counting sort by kernel, keeping sample order within a kernel.
  res.offset.assign(K + 1, 0);
  for (const auto& co : out) {
    res.llSum += co.ll;
    for (int32_t k : co.k) ++res.offset[k + 1];
  }
  for (int k = 0; k < K; ++k) res.offset[k + 1] += res.offset[k];
  res.sample.resize(res.offset[K]);
  res.r.resize(res.offset[K]);
  std::vector<int64_t> pos(res.offset.begin(), res.offset.end() - 1);
  for (const auto& co : out)
    for (size_t i = 0; i < co.k.size(); ++i) {
      const int64_t at = pos[co.k[i]]++;
      res.sample[at] = co.s[i];
      res.r[at] = co.r[i];
    }
  return res;
}

}  // namespace smoe::fit
