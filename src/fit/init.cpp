// Initial kernels of a layer (fit.h, step 1): the budget split over an object's blocks, k-means++
// seeds per block (Arthur & Vassilvitskii 2007, "k-means++: the advantages of careful
// seeding") over a prefix subsample in a scaled 9-D space, and kernels from the seeds' clusters.
#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "fit_internal.h"
#include "smoe/core/rng.h"

namespace smoe::fit {
namespace {

Vec9d Scale(const ObjectFit& o, int K) {
  Vec9d s;
  const double sx = o.diag / std::sqrt(static_cast<double>(std::max(K, 1)));
  s << sx, sx, sx, 0.5, 0.5, 0.5, 0.1, 0.1, 0.1;
  return s;
}

// k-means++ seeding of k centres among n points (kY floats each) in the scaled space; returns
// point indices.
std::vector<int> KMeansPP(const std::vector<float>& y, int k, const Vec9d& scale, Rng& rng) {
  const int n = static_cast<int>(y.size() / kY);
  std::vector<int> centres;
  if (n == 0 || k <= 0) return centres;
  k = std::min(k, n);
  Vec9d inv = scale.cwiseInverse();
  auto dist2 = [&](int a, int b) {
    double s = 0;
    for (int j = 0; j < kY; ++j) {
      const double d = (static_cast<double>(y[kY * a + j]) - y[kY * b + j]) * inv[j];
      s += d * d;
    }
    return s;
  };
  std::vector<double> best(n, std::numeric_limits<double>::infinity());
  int c = static_cast<int>(rng.UniformInt(static_cast<uint32_t>(n)));
  for (int it = 0; it < k; ++it) {
    centres.push_back(c);
    double total = 0;
    for (int i = 0; i < n; ++i) {
      best[i] = std::min(best[i], dist2(i, c));
      total += best[i];
    }
    if (it + 1 == k) break;
    if (!(total > 0)) {  // all remaining points coincide with centres: take unused ones in order
      for (int i = 0; i < n && static_cast<int>(centres.size()) < k; ++i)
        if (std::find(centres.begin(), centres.end(), i) == centres.end()) centres.push_back(i);
      break;
    }
    double r = rng.UniformDouble() * total;
    c = n - 1;
    for (int i = 0; i < n; ++i) {
      r -= best[i];
      if (r < 0) {
        c = i;
        break;
      }
    }
  }
  return centres;
}

// Kernels from seeds: each subsample point joins its nearest seed (scaled); covariance from the
// cluster scatter shrunk to the default, plus the regulariser (fit.h, step 1).
void KernelsFromSeeds(const std::vector<float>& y, const std::vector<int>& seeds, const Vec9d& scale,
                      const Vec9d& reg, double slant, std::vector<Kernel>& out, std::vector<double>& mass) {
  const int n = static_cast<int>(y.size() / kY), k = static_cast<int>(seeds.size());
  const Vec9d inv = scale.cwiseInverse();
  std::vector<Vec9d> sum(k, Vec9d::Zero());
  std::vector<Mat9d> sum2(k, Mat9d::Zero());
  std::vector<double> cnt(k, 0.0);
  for (int i = 0; i < n; ++i) {
    Vec9d p;
    for (int j = 0; j < kY; ++j) p[j] = y[kY * i + j];
    int bestK = 0;
    double bestD = std::numeric_limits<double>::infinity();
    for (int s = 0; s < k; ++s) {
      double d = 0;
      for (int j = 0; j < kY; ++j) {
        const double e = (p[j] - y[kY * seeds[s] + j]) * inv[j];
        d += e * e;
      }
      if (d < bestD) bestD = d, bestK = s;
    }
    sum[bestK] += p;
    sum2[bestK] += p * p.transpose();
    cnt[bestK] += 1;
  }
  Mat9d S0 = Mat9d::Zero();
  for (int j = 0; j < 3; ++j) S0(j, j) = 0.25 * scale[j] * scale[j];
  for (int j = 3; j < 6; ++j) S0(j, j) = 0.01;
  for (int j = 6; j < 9; ++j) S0(j, j) = 0.0025;
  constexpr double kPseudo = 10.0;
  for (int s = 0; s < k; ++s) {
    Kernel kn;
    Vec9d mu;
    for (int j = 0; j < kY; ++j) mu[j] = y[kY * seeds[s] + j];
    Mat9d scatter = Mat9d::Zero();
    if (cnt[s] > 0) {
      mu = sum[s] / cnt[s];
      scatter = sum2[s] / cnt[s] - mu * mu.transpose();
    }
    kn.mean = mu;
    const Mat9d shrunk = (cnt[s] * scatter + kPseudo * S0) / (cnt[s] + kPseudo);
    kn.cov = Regularise(0.5 * (shrunk + shrunk.transpose()), reg, slant);
    out.push_back(kn);
    mass.push_back(cnt[s] + 1.0);
  }
}

}  // namespace

void InitStats(ObjectFit& o) {
  const size_t K = o.kernels.size();
  o.s0.assign(K, 0);
  o.s1.assign(K, Vec9d::Zero());
  o.s2.assign(K, Mat9d::Zero());
  for (size_t k = 0; k < K; ++k) {
    const Kernel& kn = o.kernels[k];
    Mat9d scatter = Unregularise(kn.cov, o.reg, o.slant);
    if (Eigen::LLT<Mat9d>(scatter).info() != Eigen::Success) scatter = kn.cov;
    o.s0[k] = kn.prior;
    o.s1[k] = kn.prior * kn.mean;
    o.s2[k] = kn.prior * (scatter + kn.mean * kn.mean.transpose());
  }
}

void Initialise(ObjectFit& o, int K, const SampleSource& src, const FitParams& p, int layer) {
  const Vec9d scale = Scale(o, K);
  std::vector<double> mass;
  o.kernels.clear();
  if (K <= 0) {  // a layer without kernels for this object (the residual share rounded to nothing)
    InitStats(o);
    return;
  }
  const int nb = static_cast<int>(o.blocks.size());
  // Each layer draws its own random streams.
  const uint64_t stream = layer == 0 ? 0x1417 : 0x1418;
  if (K >= nb) {
    const std::vector<int64_t> kb = LargestRemainders(o.trainCount, K);
    for (int i = 0; i < nb; ++i) {
      if (kb[i] == 0) continue;
      std::vector<float> y;
      src.Read(o.blocks[i], 0, std::min<int64_t>(o.trainEnd[i], 16 * kb[i] + 64), y);
      Center(y, o.origin);
      Rng rng(p.seed, SeedFrom(stream, o.id, i));
      const std::vector<int> seeds = KMeansPP(y, static_cast<int>(kb[i]), scale, rng);
      KernelsFromSeeds(y, seeds, scale, o.reg, o.slant, o.kernels, mass);
    }
  } else {
    std::vector<float> y;
    const int64_t per = (16 * int64_t(K) + 64 + nb - 1) / nb;
    for (int i = 0; i < nb; ++i) src.Read(o.blocks[i], 0, std::min<int64_t>(o.trainEnd[i], per), y);
    Center(y, o.origin);
    Rng rng(p.seed, SeedFrom(stream, o.id, 1u << 30));
    const std::vector<int> seeds = KMeansPP(y, K, scale, rng);
    KernelsFromSeeds(y, seeds, scale, o.reg, o.slant, o.kernels, mass);
  }
  const double total = std::accumulate(mass.begin(), mass.end(), 0.0);
  for (size_t k = 0; k < o.kernels.size(); ++k) o.kernels[k].prior = mass[k] / total;
  InitStats(o);
}

}  // namespace smoe::fit
