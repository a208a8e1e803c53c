// Minibatch EM for per-object SMoE models (algorithm and citations in fit.h).
// Parallelism lives here only: objects in parallel, and within an object the E-step over
// fixed-size chunks of the minibatch and the statistics over kernels.
#include "smoe/fit/fit.h"
#include "smoe/fit/refine.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <numeric>

#include "smoe/core/error.h"
#include "smoe/core/interrupt.h"
#include "smoe/core/parallel.h"
#include "smoe/core/rng.h"
#include "smoe/model/kernel_bvh.h"
#include "smoe/model/model_io.h"
#include "smoe/model/regression.h"
#include "smoe/preprocess/samples.h"

namespace smoe {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kLog2Pi = 1.8378770664093454836;
constexpr int kChunk = 256;  // samples per E-step chunk (fixed: results independent of threads)

// ---------------------------------------------------------------------------------------------
// Samples: non-repeat samples of stored index windows, cached in memory when they fit.

struct BlockCache {
  std::vector<float> y;         // 9 floats per non-repeat sample, world coordinates
  std::vector<int64_t> stored;  // their stored indices (ascending)
};

class SampleSource {
 public:
  SampleSource(std::string folder, const SamplesIndex& index, bool cache)
      : folder_(std::move(folder)), index_(index), cached_(cache) {
    if (!cache) return;
    blocks_.resize(index.blocks.size());
    std::vector<std::string> errors(index.blocks.size());
    ParallelFor(static_cast<int64_t>(index.blocks.size()), 1, [&](int64_t b0, int64_t b1) {
      for (int64_t b = b0; b < b1; ++b) {
        try {
          const Block blk = ReadBlock(folder_, index_, static_cast<int>(b));
          BlockCache& c = blocks_[b];
          for (size_t i = 0; i < blk.samples.size(); ++i) {
            if (blk.samples[i].repeat) continue;
            Append(blk.samples[i], c.y);
            c.stored.push_back(static_cast<int64_t>(i));
          }
        } catch (const Error& e) {
          errors[b] = e.what();
        }
      }
    });
    for (const auto& e : errors)
      if (!e.empty()) throw Error(e);
  }

  // Appends the non-repeat samples of stored range [a, b) of a block to out (9 floats each).
  void Read(int block, int64_t a, int64_t b, std::vector<float>& out) const {
    if (b <= a) return;
    if (cached_) {
      const BlockCache& c = blocks_[block];
      const auto lo = std::lower_bound(c.stored.begin(), c.stored.end(), a) - c.stored.begin();
      const auto hi = std::lower_bound(c.stored.begin(), c.stored.end(), b) - c.stored.begin();
      out.insert(out.end(), c.y.begin() + lo * 9, c.y.begin() + hi * 9);
      return;
    }
    for (const Sample& s : ReadBlockSamples(folder_, index_, block, a, b - a))
      if (!s.repeat) Append(s, out);
  }

 private:
  static void Append(const Sample& s, std::vector<float>& out) {
    out.insert(out.end(), s.position.data(), s.position.data() + 3);
    out.insert(out.end(), s.direction.data(), s.direction.data() + 3);
    out.insert(out.end(), s.color.data(), s.color.data() + 3);
  }
  std::string folder_;
  const SamplesIndex& index_;
  bool cached_;
  std::vector<BlockCache> blocks_;
};

// ---------------------------------------------------------------------------------------------
// E-step kernels: 9-D inverse Cholesky factors and truncated position extents.

struct EKernel {
  double mu[9];
  double P[45];  // L^-1 packed by rows (lower triangular)
  double logNorm;
  Bounds3f box;
};

struct EModel {
  std::vector<EKernel> k;   // in BVH order
  std::vector<int> order;   // k[i] is kernel order[i]
  KernelBvh bvh;
};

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

// ---------------------------------------------------------------------------------------------
// Per-object fitting state.

struct ObjectFit {
  int id = 0;
  std::string name;
  std::vector<int> blocks;
  std::vector<int64_t> trainEnd;   // per block: stored index where validation starts
  std::vector<int64_t> trainCount; // per block: non-repeat training samples (estimate when out of core)
  int64_t nTrain = 0;
  Vec3d origin = Vec3d::Zero();
  double diag = 1.0;
  Bounds3f bounds;
  std::vector<Kernel> kernels;  // object-centred coordinates (x - origin)
  std::vector<double> s0;
  std::vector<Vec9d> s1;
  std::vector<Mat9d> s2;
  Vec9d reg = Vec9d::Zero();
  std::vector<float> val;       // validation samples, centred, sorted spatially
  // Results of the last iteration.
  double llSum = 0;
  int64_t llCount = 0;
  int64_t reseeded = 0;
};

void Center(std::vector<float>& y, const Vec3d& origin) {
  for (size_t i = 0; i + 9 <= y.size(); i += 9)
    for (int j = 0; j < 3; ++j) y[i + j] = static_cast<float>(y[i + j] - origin[j]);
}

Vec9d Scale(const ObjectFit& o, int K) {
  Vec9d s;
  const double sx = o.diag / std::sqrt(static_cast<double>(std::max(K, 1)));
  s << sx, sx, sx, 0.5, 0.5, 0.5, 0.1, 0.1, 0.1;
  return s;
}

// k-means++ seeding (Arthur & Vassilvitskii 2007) of k centres among n points (9 floats each)
// in the scaled space; returns point indices.
std::vector<int> KMeansPP(const std::vector<float>& y, int k, const Vec9d& scale, Rng& rng) {
  const int n = static_cast<int>(y.size() / 9);
  std::vector<int> centres;
  if (n == 0 || k <= 0) return centres;
  k = std::min(k, n);
  Vec9d inv = scale.cwiseInverse();
  auto dist2 = [&](int a, int b) {
    double s = 0;
    for (int j = 0; j < 9; ++j) {
      const double d = (static_cast<double>(y[9 * a + j]) - y[9 * b + j]) * inv[j];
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
                      const Vec9d& reg, std::vector<Kernel>& out, std::vector<double>& mass) {
  const int n = static_cast<int>(y.size() / 9), k = static_cast<int>(seeds.size());
  const Vec9d inv = scale.cwiseInverse();
  std::vector<Vec9d> sum(k, Vec9d::Zero());
  std::vector<Mat9d> sum2(k, Mat9d::Zero());
  std::vector<double> cnt(k, 0.0);
  for (int i = 0; i < n; ++i) {
    Vec9d p;
    for (int j = 0; j < 9; ++j) p[j] = y[9 * i + j];
    int bestK = 0;
    double bestD = std::numeric_limits<double>::infinity();
    for (int s = 0; s < k; ++s) {
      double d = 0;
      for (int j = 0; j < 9; ++j) {
        const double e = (p[j] - y[9 * seeds[s] + j]) * inv[j];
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
    for (int j = 0; j < 9; ++j) mu[j] = y[9 * seeds[s] + j];
    Mat9d scatter = Mat9d::Zero();
    if (cnt[s] > 0) {
      mu = sum[s] / cnt[s];
      scatter = sum2[s] / cnt[s] - mu * mu.transpose();
    }
    kn.mean = mu;
    kn.cov = (cnt[s] * scatter + kPseudo * S0) / (cnt[s] + kPseudo);
    kn.cov = 0.5 * (kn.cov + kn.cov.transpose());
    kn.cov.diagonal() += reg;
    out.push_back(kn);
    mass.push_back(cnt[s] + 1.0);
  }
}

// Largest-remainder split of k over weights.
std::vector<int> Split(const std::vector<int64_t>& w, int k) {
  std::vector<int> out(w.size(), 0);
  const double total = static_cast<double>(std::accumulate(w.begin(), w.end(), int64_t(0)));
  if (total <= 0) return out;
  std::vector<std::pair<double, size_t>> rem;
  int used = 0;
  for (size_t i = 0; i < w.size(); ++i) {
    const double q = k * static_cast<double>(w[i]) / total;
    out[i] = static_cast<int>(std::floor(q));
    used += out[i];
    rem.push_back({q - out[i], i});
  }
  std::stable_sort(rem.begin(), rem.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  for (size_t i = 0; used < k && i < rem.size(); ++i, ++used) ++out[rem[i].second];
  return out;
}

void InitStats(ObjectFit& o) {
  const size_t K = o.kernels.size();
  o.s0.assign(K, 0);
  o.s1.assign(K, Vec9d::Zero());
  o.s2.assign(K, Mat9d::Zero());
  for (size_t k = 0; k < K; ++k) {
    const Kernel& kn = o.kernels[k];
    o.s0[k] = kn.prior;
    o.s1[k] = kn.prior * kn.mean;
    o.s2[k] = kn.prior * (kn.cov + kn.mean * kn.mean.transpose());
  }
}

void Initialise(ObjectFit& o, int K, const SampleSource& src, const FitParams& p) {
  const Vec9d scale = Scale(o, K);
  std::vector<double> mass;
  o.kernels.clear();
  const int nb = static_cast<int>(o.blocks.size());
  if (K >= nb) {
    const std::vector<int> kb = Split(o.trainCount, K);
    for (int i = 0; i < nb; ++i) {
      if (kb[i] == 0) continue;
      std::vector<float> y;
      src.Read(o.blocks[i], 0, std::min<int64_t>(o.trainEnd[i], 16 * int64_t(kb[i]) + 64), y);
      Center(y, o.origin);
      Rng rng(p.seed, SeedFrom(0x1417, o.id, i));
      const std::vector<int> seeds = KMeansPP(y, kb[i], scale, rng);
      KernelsFromSeeds(y, seeds, scale, o.reg, o.kernels, mass);
    }
  } else {
    std::vector<float> y;
    const int64_t per = (16 * int64_t(K) + 64 + nb - 1) / nb;
    for (int i = 0; i < nb; ++i) src.Read(o.blocks[i], 0, std::min<int64_t>(o.trainEnd[i], per), y);
    Center(y, o.origin);
    Rng rng(p.seed, SeedFrom(0x1417, o.id, 1u << 30));
    const std::vector<int> seeds = KMeansPP(y, K, scale, rng);
    KernelsFromSeeds(y, seeds, scale, o.reg, o.kernels, mass);
  }
  const double total = std::accumulate(mass.begin(), mass.end(), 0.0);
  for (size_t k = 0; k < o.kernels.size(); ++k) o.kernels[k].prior = mass[k] / total;
  InitStats(o);
}

// E-step over n samples (9 floats each, centred): responsibilities grouped by kernel in sample
// order, and the summed log-likelihood.
struct Responsibilities {
  std::vector<int64_t> offset;   // per kernel (K + 1)
  std::vector<int32_t> sample;
  std::vector<double> r;
  std::vector<int32_t> best;     // per sample: the most responsible kernel (-1 none)
  double llSum = 0;
};

Responsibilities EStep(const EModel& em, const std::vector<float>& y, bool exact) {
  const int64_t n = static_cast<int64_t>(y.size() / 9);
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
        const float* ys = y.data() + 9 * s;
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

// Colour squared errors of the regression at n centred samples (groups of `group` consecutive
// samples evaluated together: callers sort them spatially first).
std::vector<double> ColourErrors(const PreparedObject& po, const std::vector<float>& y, int group) {
  const int64_t n = static_cast<int64_t>(y.size() / 9);
  std::vector<double> err(n, 0.0);
  const RegressionParams rp;
  ParallelFor((n + group - 1) / group, 16, [&](int64_t g0, int64_t g1) {
    std::vector<float> soa(6 * group);
    float rgb[3 * 64];
    for (int64_t g = g0; g < g1; ++g) {
      const int64_t a = g * group, b = std::min(n, a + group);
      const int m = static_cast<int>(b - a);
      for (int i = 0; i < m; ++i)
        for (int j = 0; j < 6; ++j) soa[j * m + i] = y[9 * (a + i) + j];
      EvaluateObject(po, PointsSoA{soa.data(), m, m}, rp, Vec3f::Zero(), rgb);
      for (int i = 0; i < m; ++i) {
        double e = 0;
        for (int c = 0; c < 3; ++c) {
          const double d = static_cast<double>(rgb[3 * i + c]) - y[9 * (a + i) + 6 + c];
          e += d * d;
        }
        err[a + i] = e;
      }
    }
  });
  return err;
}

// Sorts samples (9 floats each) along a Morton curve of their positions so that consecutive
// samples are close (coherent groups for the culled regression).
void SortSpatially(std::vector<float>& y, const Bounds3f& b) {
  const int64_t n = static_cast<int64_t>(y.size() / 9);
  auto spread = [](uint32_t v) {
    uint64_t x = v & 0x1fffff;
    x = (x | x << 32) & 0x1f00000000ffffULL;
    x = (x | x << 16) & 0x1f0000ff0000ffULL;
    x = (x | x << 8) & 0x100f00f00f00f00fULL;
    x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
    x = (x | x << 2) & 0x1249249249249249ULL;
    return x;
  };
  std::vector<std::pair<uint64_t, int64_t>> keys(n);
  const Vec3f ext = b.Extent().cwiseMax(1e-12f);
  for (int64_t i = 0; i < n; ++i) {
    uint64_t code = 0;
    for (int j = 0; j < 3; ++j) {
      const float t = std::clamp((y[9 * i + j] - b.min[j]) / ext[j], 0.f, 1.f);
      code |= spread(static_cast<uint32_t>(t * 2097151.f)) << j;
    }
    keys[i] = {code, i};
  }
  std::sort(keys.begin(), keys.end());
  std::vector<float> out(y.size());
  for (int64_t i = 0; i < n; ++i) std::copy_n(y.begin() + 9 * keys[i].second, 9, out.begin() + 9 * i);
  y.swap(out);
}

Kernel KernelFromStats(double s0, const Vec9d& s1, const Mat9d& s2, const Vec9d& reg) {
  Kernel k;
  k.mean = s1 / s0;
  Mat9d c = s2 / s0 - k.mean * k.mean.transpose();
  k.cov = 0.5 * (c + c.transpose());
  k.cov.diagonal() += reg;
  return k;
}

// One EM iteration of one object (t = 0-based global iteration).
void Step(ObjectFit& o, int t, const SampleSource& src, const FitParams& p) {
  const int K = static_cast<int>(o.kernels.size());
  o.llSum = 0, o.llCount = 0, o.reseeded = 0;
  if (K == 0) return;
  // Minibatch: a window of every block's training part (stored indices, cyclic).
  std::vector<float> y;
  for (size_t i = 0; i < o.blocks.size(); ++i) {
    const int64_t end = o.trainEnd[i];
    if (end <= 0) continue;
    if (p.fullBatch) {
      src.Read(o.blocks[i], 0, end, y);
      continue;
    }
    const int64_t m = std::min<int64_t>(p.microbatch, end);
    const int64_t a = (static_cast<int64_t>(t) * m) % end;
    const int64_t b = a + m;
    src.Read(o.blocks[i], a, std::min(b, end), y);
    if (b > end) src.Read(o.blocks[i], 0, b - end, y);
  }
  Center(y, o.origin);
  const int64_t n = static_cast<int64_t>(y.size() / 9);
  if (n == 0) return;
  const EModel em = BuildEModel(o.kernels, p.truncation);
  const Responsibilities res = EStep(em, y, p.exactEStep);
  o.llSum = res.llSum;
  o.llCount = n;
  // Minibatch statistics per kernel (in sample order) and the stepwise update.
  const double eta = p.fullBatch ? 1.0 : std::pow(static_cast<double>(t) + p.stepOffset, -p.stepPower);
  const double invN = 1.0 / static_cast<double>(n);
  ParallelFor(K, 64, [&](int64_t k0, int64_t k1) {
    for (int64_t k = k0; k < k1; ++k) {
      double h0 = 0;
      Vec9d h1 = Vec9d::Zero();
      Mat9d h2 = Mat9d::Zero();
      for (int64_t e = res.offset[k]; e < res.offset[k + 1]; ++e) {
        const float* ys = y.data() + 9 * static_cast<int64_t>(res.sample[e]);
        Vec9d v;
        for (int j = 0; j < 9; ++j) v[j] = ys[j];
        const double r = res.r[e];
        h0 += r;
        h1 += r * v;
        h2.selfadjointView<Eigen::Upper>().rankUpdate(v, r);
      }
      h2.triangularView<Eigen::StrictlyLower>() = h2.transpose();
      o.s0[k] = (1 - eta) * o.s0[k] + eta * h0 * invN;
      o.s1[k] = (1 - eta) * o.s1[k] + eta * h1 * invN;
      o.s2[k] = (1 - eta) * o.s2[k] + eta * h2 * invN;
    }
  });
  // M-step.
  const Vec9d reg = p.regularize ? o.reg : Vec9d::Zero();
  std::vector<char> dead(K, 0);
  for (int k = 0; k < K; ++k) {
    const bool starved = o.s0[k] * static_cast<double>(o.nTrain) < p.minSupport || !(o.s0[k] > 1e-300);
    if (starved && p.reseed) {
      dead[k] = 1;
      continue;
    }
    if (!(o.s0[k] > 1e-300)) continue;  // no support and no re-seeding: keep the kernel as it was
    Kernel nk = KernelFromStats(o.s0[k], o.s1[k], o.s2[k], reg);
    Eigen::LLT<Mat9d> llt(nk.cov);
    if (llt.info() != Eigen::Success) {
      if (p.reseed) dead[k] = 1;
      continue;
    }
    nk.prior = o.kernels[k].prior;
    o.kernels[k] = nk;
  }
  // Re-seed starved kernels where the current model's colour error is largest.
  const int nDead = static_cast<int>(std::count(dead.begin(), dead.end(), 1));
  if (nDead > 0 && nDead < K) {
    std::vector<Kernel> alive;
    double aliveMass = 0;
    for (int k = 0; k < K; ++k)
      if (!dead[k]) aliveMass += o.s0[k];
    for (int k = 0; k < K; ++k)
      if (!dead[k]) {
        Kernel a = o.kernels[k];
        a.prior = std::max(o.s0[k] / aliveMass, 1e-300);
        alive.push_back(a);
      }
    const int64_t m = std::min<int64_t>(n, 4096);
    std::vector<float> sub(y.begin(), y.begin() + 9 * m);
    const PreparedObject po = PrepareObject(alive, RegressionParams(), o.name);
    const std::vector<double> err = ColourErrors(po, sub, 1);
    std::vector<int64_t> rank(m);
    std::iota(rank.begin(), rank.end(), 0);
    std::stable_sort(rank.begin(), rank.end(), [&](int64_t a, int64_t b) { return err[a] > err[b]; });
    size_t next = 0;
    for (int k = 0; k < K && next < rank.size(); ++k) {
      if (!dead[k]) continue;
      const int64_t s = rank[next++];
      const int j = res.best[s];
      Vec9d mu;
      for (int d = 0; d < 9; ++d) mu[d] = y[9 * s + d];
      Mat9d cov;
      double mass;
      if (j >= 0 && j != k && !dead[j]) {
        Vec9d sc = Vec9d::Ones();
        sc.head<6>().setConstant(0.5);
        cov = sc.asDiagonal() * o.kernels[j].cov * sc.asDiagonal();
        mass = 0.5 * o.s0[j];
        o.s0[j] *= 0.5, o.s1[j] *= 0.5, o.s2[j] *= 0.5;
      } else {
        cov = Mat9d::Zero();
        const Vec9d sc = Scale(o, K);
        for (int d = 0; d < 9; ++d) cov(d, d) = 0.25 * sc[d] * sc[d];
        mass = 2.0 * p.minSupport / static_cast<double>(std::max<int64_t>(o.nTrain, 1));
      }
      cov.diagonal() += reg;
      o.kernels[k].mean = mu;
      o.kernels[k].cov = cov;
      o.s0[k] = mass;
      o.s1[k] = mass * mu;
      o.s2[k] = mass * (cov + mu * mu.transpose());
      dead[k] = 0;
      ++o.reseeded;
    }
  }
  // Priors renormalised per object (kernels still dead keep a tiny prior and their old shape).
  double total = 0;
  for (int k = 0; k < K; ++k) total += std::max(o.s0[k], 0.0);
  for (int k = 0; k < K; ++k) o.kernels[k].prior = std::max(std::max(o.s0[k], 0.0) / total, 1e-30);
}

int64_t Alive(const ObjectFit& o, const FitParams& p) {
  int64_t a = 0;
  for (double s : o.s0) a += s * static_cast<double>(o.nTrain) >= p.minSupport;
  return a;
}

// Validation SSE summed over fixed groups in order.
double ValidationSse(const ObjectFit& o) {
  if (o.val.empty() || o.kernels.empty()) return 0;
  const PreparedObject po = PrepareObject(o.kernels, RegressionParams(), o.name);
  const std::vector<double> err = ColourErrors(po, o.val, 16);
  double sse = 0;
  for (double e : err) sse += e;
  return sse;
}

Model ToModel(const std::vector<ObjectFit>& objs, const SamplesIndex& index, const FitParams& p) {
  Model m;
  m.background = index.background;
  m.trainingPixels = index.stats.trainingPixels;
  for (const auto& b : index.blocks) m.bounds.Extend(b.bounds);
  m.objects.resize(index.objects.size());
  for (size_t i = 0; i < index.objects.size(); ++i) m.objects[i].name = index.objects[i];
  for (const ObjectFit& o : objs) {
    ModelObject& mo = m.objects[o.id];
    mo.samples = o.id < static_cast<int>(index.stats.samplesPerObject.size()) ? index.stats.samplesPerObject[o.id] : 0;
    mo.bounds = o.bounds;
    mo.kernels = o.kernels;
    for (Kernel& k : mo.kernels) k.mean.head<3>() += o.origin;
  }
  m.fitParams = p.ToJson();
  return m;
}

}  // namespace

FitResult FitSamples(const std::string& folder, const FitParams& p,
                     const std::function<void(const FitIteration&)>& onIteration) {
  p.Validate();
  const auto start = Clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  ThreadLimit limit(p.threads);
  const SamplesIndex index = ReadSamplesIndex(folder);
  if (index.blocks.empty()) throw Error("{}: SAMPLES holds no blocks; nothing to fit", folder);

  // Validation windows: the last fraction of every block (stored indices).
  const int64_t stored = index.StoredSamples();
  const double frac = std::min(p.validationFraction,
                               stored > 0 ? static_cast<double>(p.validationMax) / static_cast<double>(stored) : 0.0);
  const int64_t nonRepeat = stored - index.PaddingSamples();
  const bool cache = nonRepeat * (9 * 4 + 8) <= p.memory;
  SampleSource src(folder, index, cache);

  std::vector<ObjectFit> objs;
  std::vector<int> objOf(index.objects.size(), -1);
  for (size_t b = 0; b < index.blocks.size(); ++b) {
    const BlockInfo& bi = index.blocks[b];
    if (objOf[bi.objectId] < 0) {
      objOf[bi.objectId] = static_cast<int>(objs.size());
      ObjectFit o;
      o.id = bi.objectId;
      o.name = index.objects[bi.objectId];
      objs.push_back(std::move(o));
    }
    ObjectFit& o = objs[objOf[bi.objectId]];
    o.blocks.push_back(static_cast<int>(b));
    const int64_t nval = static_cast<int64_t>(std::floor(frac * static_cast<double>(bi.count)));
    o.trainEnd.push_back(bi.count - nval);
    const double keep = bi.count > 0 ? 1.0 - static_cast<double>(bi.paddingCount) / static_cast<double>(bi.count) : 0;
    o.trainCount.push_back(static_cast<int64_t>(std::llround(keep * static_cast<double>(bi.count - nval))));
    o.bounds.Extend(bi.bounds);
  }
  std::sort(objs.begin(), objs.end(), [](const ObjectFit& a, const ObjectFit& b) { return a.id < b.id; });
  std::vector<int64_t> perObject(index.objects.size(), 0);
  for (ObjectFit& o : objs) {
    o.nTrain = std::accumulate(o.trainCount.begin(), o.trainCount.end(), int64_t(0));
    o.origin = o.bounds.Center().cast<double>();
    o.diag = std::max(static_cast<double>(o.bounds.Diagonal()), 1e-6);
    o.reg.head<3>().setConstant(std::pow(p.posFloor * o.diag, 2));
    o.reg.segment<3>(3).setConstant(p.dirFloor * p.dirFloor);
    o.reg.tail<3>().setConstant(p.colorFloor * p.colorFloor);
    perObject[o.id] = o.nTrain;
  }

  // Initial kernels: from a resumed model (matched by object name) or seeded.
  int iterOffset = 0;
  if (!p.resume.empty()) {
    const Model prev = ReadModel(p.resume);
    iterOffset = prev.fitParams.value("iterations", 0);
    for (ObjectFit& o : objs) {
      const auto it = std::find_if(prev.objects.begin(), prev.objects.end(),
                                   [&](const ModelObject& mo) { return mo.name == o.name; });
      if (it == prev.objects.end() || it->kernels.empty())
        throw Error("{}: has no kernels for object '{}' of {}", p.resume, o.name, folder);
      o.kernels = it->kernels;
      for (Kernel& k : o.kernels) k.mean.head<3>() -= o.origin;
      InitStats(o);
    }
  } else {
    const std::vector<int64_t> share = ShareKernels(perObject, p.kernels, p.kernelsPerObject);
    std::vector<std::string> errors(objs.size());
    ParallelFor(static_cast<int64_t>(objs.size()), 1, [&](int64_t a, int64_t b) {
      for (int64_t i = a; i < b; ++i) {
        try {
          Initialise(objs[i], static_cast<int>(share[objs[i].id]), src, p);
        } catch (const Error& e) {
          errors[i] = e.what();
        }
      }
    });
    for (const auto& e : errors)
      if (!e.empty()) throw Error(e);
  }
  // Validation samples.
  int64_t nVal = 0;
  for (ObjectFit& o : objs) {
    for (size_t i = 0; i < o.blocks.size(); ++i)
      src.Read(o.blocks[i], o.trainEnd[i], index.blocks[o.blocks[i]].count, o.val);
    Center(o.val, o.origin);
    Bounds3f cb;
    for (size_t i = 0; i + 2 < o.val.size(); i += 9) cb.Extend(Vec3f(o.val[i], o.val[i + 1], o.val[i + 2]));
    SortSpatially(o.val, cb);
    nVal += static_cast<int64_t>(o.val.size() / 9);
  }
  auto psnr = [&]() {
    std::vector<double> sse(objs.size(), 0.0);
    ParallelFor(static_cast<int64_t>(objs.size()), 1, [&](int64_t a, int64_t b) {
      for (int64_t i = a; i < b; ++i) sse[i] = ValidationSse(objs[i]);
    });
    double total = 0;
    for (double s : sse) total += s;
    if (nVal == 0) return 0.0;
    const double mse = total / (3.0 * static_cast<double>(nVal));
    return mse > 0 ? std::min(100.0, 10.0 * std::log10(1.0 / mse)) : 100.0;
  };

  FitResult result;
  result.validationSamples = nVal;
  result.initialPsnr = psnr();
  result.stop = "max-iters";
  for (int it = 0; it < p.maxIters; ++it) {
    ThrowIfInterrupted();
    if (p.timeLimit > 0 && elapsed() >= p.timeLimit) {
      result.stop = "time-limit";
      break;
    }
    const int t = iterOffset + it;
    std::vector<std::string> errors(objs.size());
    ParallelFor(static_cast<int64_t>(objs.size()), 1, [&](int64_t a, int64_t b) {
      for (int64_t i = a; i < b; ++i) {
        try {
          Step(objs[i], t, src, p);
        } catch (const Error& e) {
          errors[i] = fmt::format("object '{}': {}", objs[i].name, e.what());
        }
      }
    });
    for (const auto& e : errors)
      if (!e.empty()) throw Error(e);
    FitIteration fi;
    fi.iteration = t + 1;
    double ll = 0;
    int64_t cnt = 0;
    for (const ObjectFit& o : objs) {
      ll += o.llSum, cnt += o.llCount;
      fi.alive += Alive(o, p);
      fi.reseeded += o.reseeded;
    }
    fi.logLikelihood = cnt > 0 ? ll / static_cast<double>(cnt) : 0;
    fi.validationPsnr = psnr();
    fi.seconds = elapsed();
    result.log.push_back(fi);
    if (onIteration) onIteration(fi);
    const size_t L = result.log.size();
    if (L > static_cast<size_t>(p.patience) &&
        result.log[L - 1].validationPsnr - result.log[L - 1 - p.patience].validationPsnr < p.tol) {
      result.stop = "converged";
      break;
    }
  }
  if (p.refine > 0) {
    // Refinement on a prefix of every block's training part (uniform: blocks are shuffled).
    result.refinePsnrBefore = result.log.empty() ? result.initialPsnr : result.log.back().validationPsnr;
    const double frac = std::min(1.0, static_cast<double>(p.refineSamples) /
                                          static_cast<double>(std::max<int64_t>(1, nonRepeat)));
    RefineParams rp;
    rp.epochs = p.refine;
    rp.learningRate = p.refineRate;
    result.refineEpochMse.assign(p.refine, 0.0);
    double weightSum = 0;
    for (ObjectFit& o : objs) {
      if (o.kernels.empty()) continue;
      std::vector<float> y;
      for (size_t i = 0; i < o.blocks.size(); ++i)
        src.Read(o.blocks[i], 0, static_cast<int64_t>(std::ceil(frac * static_cast<double>(o.trainEnd[i]))), y);
      Center(y, o.origin);
      const RefineResult rr = RefineObject(o.kernels, y, rp);
      const double w = static_cast<double>(y.size() / 9);
      weightSum += w;
      result.refineInitialMse += w * rr.initialMse;
      for (int e = 0; e < p.refine; ++e) result.refineEpochMse[e] += w * rr.epochMse[e];
    }
    if (weightSum > 0) {
      result.refineInitialMse /= weightSum;
      for (double& m : result.refineEpochMse) m /= weightSum;
    }
    result.refinePsnrAfter = psnr();
  }
  result.model = ToModel(objs, index, p);
  result.model.fitParams["iterations"] = iterOffset + static_cast<int>(result.log.size());
  result.model.fitParams["validation_psnr"] =
      p.refine > 0 ? result.refinePsnrAfter : (result.log.empty() ? result.initialPsnr : result.log.back().validationPsnr);
  result.model.fitParams["stop"] = result.stop;
  // What is stored is float32: make sure the stored kernels are valid as read back.
  result.model = RoundTripFloat(result.model);
  result.seconds = elapsed();
  return result;
}

}  // namespace smoe
