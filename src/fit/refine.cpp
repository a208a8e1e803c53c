// Gradient refinement of a fitted model: Adam on the colour mean-squared error
// of the SMoE regression itself. EM maximises the likelihood of the joint density, not the
// reconstruction error, so a few epochs of gradient descent on the error usually gain PSNR.
//
// Per kernel the free parameters are theta = (a, mu_u, P, W, b) with
//   l_k(u) = a_k - |P_k (u - mu_k)|^2 / 2     (a_k = log pi_k + log det P_k - 3 log 2 pi)
//   m_k(u) = clamp(b_k + W_k (u - o_k), 0, 1),  g = softmax(l),  c(u) = sum_k g_k m_k(u),
// o_k the kernel's mean before refinement, held fixed: the expert is centred on the kernel, so
// b_k is its colour there and a step in W_k does not also shift that colour by W_k o_k (with
// u in object coordinates, |o_k| is a hundred kernel widths, and uncentred steps on W only
// moved the offset, raising the training error on ethiopian_head). W's steps are scaled by the
// inverse kernel spread, so one step changes the colour one standard deviation away by the rate.
// P lower triangular (the inverse Cholesky factor of Sigma_uu). For a sample (u, y) with
// r = c - y and loss |r|^2 the gradients are (chain rule through the softmax):
//   dL/dl_k = 2 g_k (m_k - c) . r,            dL/da_k = dL/dl_k,
//   dL/dmu_k = dL/dl_k P_k^T z_k,             dL/dP_k = -dL/dl_k (z_k e_k^T) (lower part),
//   dL/dW_k = 2 g_k (r o s_k) (u - o_k)^T,    dL/db_k = 2 g_k (r o s_k),
// with e_k = u - mu_k, z_k = P_k e_k and s_k the 0/1 mask of unclamped expert channels.
// With a fixed other layer (the residual), c(u) + offset is the prediction, offset = 2 res - 1
// per sample (regression.h, "Layers"), so the base layer is refined for the model's colour.
// Sums run over the kernels whose position extent (truncation standard deviations) contains the
// sample, like the E-step. Gradients are summed over fixed chunks of the minibatch in chunk
// order, so the result does not depend on the thread count. Adam (Kingma & Ba 2015) with
// per-parameter step scales (kernel spread for means, |P_ii| for the rows of P, 1 for the rest).
// Back to a Gaussian: Sigma_uu = (P^T P)^-1, Sigma_cu = W Sigma_uu, mu_c = b + W (mu_u - o), the
// conditional colour covariance is kept, and pi_k ∝ exp(a_k) / det P_k.
#include "smoe/fit/refine.h"

#include <Eigen/Cholesky>
#include <array>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "smoe/core/error.h"
#include "smoe/core/interrupt.h"
#include "smoe/core/parallel.h"
#include "smoe/core/rng.h"
#include "smoe/model/kernel_bvh.h"

namespace smoe {
namespace {

constexpr int kParams = 1 + 6 + 21 + 18 + 3;  // a, mu, P (packed rows), W, b
constexpr int kChunk = 256;

struct Theta {
  double a;
  Vec6d mu;
  double P[21];
  Eigen::Matrix<double, 3, 6> W;
  Vec3d b;
};

inline double& At(Theta& t, int j) {
  if (j == 0) return t.a;
  if (j < 7) return t.mu[j - 1];
  if (j < 28) return t.P[j - 7];
  if (j < 46) return t.W((j - 28) / 6, (j - 28) % 6);
  return t.b[j - 46];
}

struct Local {
  Vec6d origin; // o_k: the expert's fixed centre
  Mat3d condC;  // conditional colour covariance, kept
  double scale[kParams];
};

}  // namespace

void RefineParams::Validate() const {
  if (epochs < 0) throw Error("refine: epochs {} must be >= 0", epochs);
  if (!(learningRate > 0 && learningRate < 1)) throw Error("refine: learning rate {} must be in (0, 1)", learningRate);
  if (!(endRate > 0 && endRate <= 1)) throw Error("refine: end rate {} must be in (0, 1]", endRate);
  if (batch < 1) throw Error("refine: batch {} must be >= 1 sample", batch);
  if (!(truncation > 0 && std::isfinite(truncation)))
    throw Error("refine: truncation {} must be a positive number of standard deviations", truncation);
}

double RefineRate(const RefineParams& p, double phase) {
  // Loshchilov & Hutter 2017 (SGDR), eq. 5 with one cycle over the planned minibatches.
  const double c = 0.5 * (1 + std::cos(3.14159265358979323846 * std::clamp(phase, 0.0, 1.0)));
  return p.learningRate * (p.endRate + (1 - p.endRate) * c);
}

RefineResult RefineObject(std::vector<Kernel>& kernels, const std::vector<float>& y, const RefineParams& p,
                          const std::vector<float>* offset) {
  p.Validate();
  if (offset && offset->size() != y.size() / 9 * 3)
    throw Error("refine: {} offsets for {} samples", offset->size() / 3, y.size() / 9);
  RefineResult res;
  const int K = static_cast<int>(kernels.size());
  const int64_t n = static_cast<int64_t>(y.size() / 9);
  if (K == 0 || n == 0) return res;
  // Parameters from the kernels.
  std::vector<Theta> th(K);
  std::vector<Local> loc(K);
  for (int k = 0; k < K; ++k) {
    const Kernel& kn = kernels[k];
    const Mat6d Suu = kn.cov.topLeftCorner<6, 6>();
    Eigen::LLT<Mat6d> llt(Suu);
    if (llt.info() != Eigen::Success) throw Error("refine: kernel {}: input covariance is not positive definite", k);
    const Mat6d L = llt.matrixL();
    const Mat6d P = L.triangularView<Eigen::Lower>().solve(Mat6d::Identity());
    Theta& t = th[k];
    double logDetP = 0;
    for (int r = 0, o = 0; r < 6; ++r) {
      logDetP += std::log(P(r, r));
      for (int c = 0; c <= r; ++c) t.P[o++] = P(r, c);
    }
    t.a = std::log(kn.prior) + logDetP - 3.0 * 1.8378770664093454836;
    t.mu = kn.mean.head<6>();
    t.W = llt.solve(kn.cov.block<6, 3>(0, 6)).transpose();
    t.b = kn.mean.tail<3>();
    loc[k].origin = t.mu;
    loc[k].condC = kn.cov.bottomRightCorner<3, 3>() - t.W * kn.cov.block<6, 3>(0, 6);
    Local& l = loc[k];
    l.scale[0] = 1;
    for (int j = 0; j < 6; ++j) l.scale[1 + j] = std::sqrt(Suu(j, j));
    for (int r = 0, o = 0; r < 6; ++r)
      for (int c = 0; c <= r; ++c) l.scale[7 + o++] = std::abs(P(r, r));
    for (int j = 28; j < 46; ++j) l.scale[j] = 1.0 / std::sqrt(Suu((j - 28) % 6, (j - 28) % 6));
    for (int j = 46; j < kParams; ++j) l.scale[j] = 1;
  }
  std::vector<double> m1(static_cast<size_t>(K) * kParams, 0.0), m2(m1.size(), 0.0);
  const double beta1 = 0.9, beta2 = 0.999, eps = 1e-8;

  // Loss and (optionally) gradient over samples [s0, s1); returns the summed squared error.
  // Minibatches are drawn from a seeded permutation of the samples: y comes block by block, and
  // batches of neighbouring samples gave each kernel one burst of gradient per epoch, which
  // Adam's momentum then carried on for tens of steps without data (overshooting).
  std::vector<int64_t> perm(static_cast<size_t>(n));
  std::iota(perm.begin(), perm.end(), int64_t(0));
  {
    Rng rng(p.seed, 0x726566696e65ULL);  // "refine"
    for (int64_t i = n - 1; i > 0; --i) {
      const int64_t j = static_cast<int64_t>(rng.UniformDouble() * static_cast<double>(i + 1));
      std::swap(perm[size_t(i)], perm[size_t(std::min(j, i))]);
    }
  }
  std::vector<char> touched(static_cast<size_t>(K), 0);
  std::vector<int64_t> steps(static_cast<size_t>(K), 0);
  // Loss and (optionally) gradient over samples [s0, s1) of the permutation (the identity when
  // shuffled is false); returns the summed squared error.
  auto pass = [&](int64_t s0, int64_t s1, std::vector<double>* grad, bool shuffled) {
    // Position extents and a BVH over them (rebuilt: the kernels move).
    std::vector<KernelExtent> ext(K);
    std::vector<Mat6d> Pm(K);
    for (int k = 0; k < K; ++k) {
      Mat6d P = Mat6d::Zero();
      for (int r = 0, o = 0; r < 6; ++r)
        for (int c = 0; c <= r; ++c) P(r, c) = th[k].P[o++];
      Pm[k] = P;
      // Sigma_xx = top-left of (P^T P)^-1; its diagonal from the inverse's columns.
      const Mat6d Lk = P.triangularView<Eigen::Lower>().solve(Mat6d::Identity());
      const Mat3d Sxx = (Lk * Lk.transpose()).topLeftCorner<3, 3>();
      ext[k].mean = th[k].mu.head<3>().cast<float>();
      ext[k].dir = th[k].mu.tail<3>().cast<float>();
      const Vec3f half = (p.truncation * Sxx.diagonal().cwiseSqrt()).cast<float>();
      ext[k].box.Extend(Vec3f(ext[k].mean - half));
      ext[k].box.Extend(Vec3f(ext[k].mean + half));
    }
    std::vector<int> order;
    const KernelBvh bvh = KernelBvh::Build(ext, &order);
    const int64_t chunks = (s1 - s0 + kChunk - 1) / kChunk;
    std::vector<double> sse(chunks, 0.0);
    std::vector<std::vector<std::pair<int, std::array<double, kParams>>>> parts(grad ? chunks : 0);
    ParallelFor(chunks, 1, [&](int64_t c0, int64_t c1) {
      std::vector<int> cand;
      std::vector<double> l, g;
      std::vector<Vec6d> z, e;
      std::vector<Vec3d> mc;
      std::vector<Eigen::Array3d> mask;
      std::vector<int> slot(K, -1);
      for (int64_t c = c0; c < c1; ++c) {
        auto* part = grad ? &parts[c] : nullptr;
        const int64_t a = s0 + c * kChunk, b = std::min(s1, a + kChunk);
        for (int64_t s = a; s < b; ++s) {
          const int64_t at = shuffled ? perm[size_t(s)] : s;
          const float* ys = y.data() + 9 * at;
          Vec6d u;
          for (int j = 0; j < 6; ++j) u[j] = ys[j];
          const Vec3d target(ys[6], ys[7], ys[8]);
          cand.clear();
          const Vec3f x(ys[0], ys[1], ys[2]);
          Bounds3f q;
          q.Extend(x);
          bvh.ForEachLeafOverlapping(q, [&](int first, int count) {
            for (int i = first; i < first + count; ++i)
              if (ext[order[i]].box.Contains(x)) cand.push_back(order[i]);
          });
          if (cand.empty())
            for (int k = 0; k < K; ++k) cand.push_back(k);
          const size_t m = cand.size();
          l.resize(m), g.resize(m), z.resize(m), e.resize(m), mc.resize(m), mask.resize(m);
          double mx = -1e300;
          for (size_t i = 0; i < m; ++i) {
            const Theta& t = th[cand[i]];
            e[i] = u - t.mu;
            z[i] = Pm[cand[i]].triangularView<Eigen::Lower>() * e[i];
            l[i] = t.a - 0.5 * z[i].squaredNorm();
            mx = std::max(mx, l[i]);
            const Vec3d raw = t.b + t.W * (u - loc[cand[i]].origin);
            mc[i] = raw.cwiseMax(0.0).cwiseMin(1.0);
            mask[i] = (raw.array() > 0.0 && raw.array() < 1.0).cast<double>();
          }
          double sum = 0;
          for (size_t i = 0; i < m; ++i) sum += (g[i] = std::exp(l[i] - mx));
          Vec3d col = Vec3d::Zero();
          for (size_t i = 0; i < m; ++i) col += (g[i] /= sum) * mc[i];
          Vec3d pred = col;
          if (offset) pred += Vec3d((*offset)[3 * at], (*offset)[3 * at + 1], (*offset)[3 * at + 2]);
          const Vec3d r = pred.cwiseMax(0.0).cwiseMin(1.0) - target;
          sse[c] += r.squaredNorm();
          if (!part) continue;
          for (size_t i = 0; i < m; ++i) {
            const int k = cand[i];
            const double dl = 2.0 * g[i] * (mc[i] - col).dot(r);
            if (std::abs(dl) < 1e-14 && g[i] < 1e-12) continue;
            if (slot[k] < 0) {
              slot[k] = static_cast<int>(part->size());
              part->push_back({k, {}});
              part->back().second.fill(0.0);
            }
            double* gk = part->at(slot[k]).second.data();
            gk[0] += dl;
            const Vec6d dmu = dl * (Pm[k].transpose() * z[i]);
            for (int j = 0; j < 6; ++j) gk[1 + j] += dmu[j];
            for (int rr = 0, o = 0; rr < 6; ++rr)
              for (int cc = 0; cc <= rr; ++cc) gk[7 + o++] -= dl * z[i][rr] * e[i][cc];
            const Vec3d dm = 2.0 * g[i] * (r.array() * mask[i]).matrix();
            const Vec6d uo = u - loc[k].origin;
            for (int rr = 0; rr < 3; ++rr) {
              for (int cc = 0; cc < 6; ++cc) gk[28 + rr * 6 + cc] += dm[rr] * uo[cc];
              gk[46 + rr] += dm[rr];
            }
          }
        }
        if (part)
          for (const auto& [k, _] : *part) slot[k] = -1;
      }
    });
    double total = 0;
    for (double v : sse) total += v;
    if (grad) {
      std::fill(grad->begin(), grad->end(), 0.0);
      std::fill(touched.begin(), touched.end(), 0);
      for (const auto& part : parts)
        for (const auto& [k, gk] : part) {
          touched[size_t(k)] = 1;
          for (int j = 0; j < kParams; ++j) (*grad)[static_cast<size_t>(k) * kParams + j] += gk[j];
        }
    }
    return total;
  };

  res.initialMse = pass(0, n, nullptr, false) / (3.0 * static_cast<double>(n));
  std::vector<double> grad(static_cast<size_t>(K) * kParams);
  bool stopped = false;
  const int64_t batchesPerEpoch = (n + p.batch - 1) / p.batch;
  const double totalBatches = static_cast<double>(batchesPerEpoch) * p.epochs;
  int64_t batchIndex = 0;
  for (int ep = 0; ep < p.epochs && !stopped; ++ep) {
    ThrowIfInterrupted();
    for (int64_t s0 = 0; s0 < n; s0 += p.batch) {
      if (p.timeUp && p.timeUp()) {
        stopped = true;
        break;
      }
      const int64_t s1 = std::min(n, s0 + p.batch);
      pass(s0, s1, &grad, true);
      if (p.progress) p.progress->Add(s1 - s0);
      const double inv = 1.0 / static_cast<double>(s1 - s0);
      const double rate = RefineRate(p, static_cast<double>(batchIndex++) / std::max(1.0, totalBatches - 1));
      // Sparse Adam: only kernels that saw samples in this batch step, with their own step count
      // in the bias correction (Kingma & Ba 2015, Alg. 1, per parameter block).
      ParallelFor(K, 256, [&](int64_t k0, int64_t k1) {
        for (int64_t k = k0; k < k1; ++k) {
          if (!touched[size_t(k)]) continue;
          const double t = static_cast<double>(++steps[size_t(k)]);
          const double c1 = 1.0 - std::pow(beta1, t), c2 = 1.0 - std::pow(beta2, t);
          for (int j = 0; j < kParams; ++j) {
            const size_t i = static_cast<size_t>(k) * kParams + j;
            const double gj = grad[i] * inv;
            m1[i] = beta1 * m1[i] + (1 - beta1) * gj;
            m2[i] = beta2 * m2[i] + (1 - beta2) * gj * gj;
            At(th[k], j) -= rate * loc[k].scale[j] * (m1[i] / c1) / (std::sqrt(m2[i] / c2) + eps);
          }
          // Keep P a valid inverse Cholesky factor: positive diagonal.
          for (int r = 0; r < 6; ++r) {
            double& d = th[k].P[r * (r + 1) / 2 + r];
            d = std::max(d, 0.05 * loc[k].scale[7 + r * (r + 1) / 2 + r]);
          }
        }
      });
    }
    res.epochMse.push_back(pass(0, n, nullptr, false) / (3.0 * static_cast<double>(n)));
  }
  res.finalMse = res.epochMse.empty() ? res.initialMse : res.epochMse.back();
  if (p.epochs == 0) return res;
  // Back to kernels.
  double total = 0;
  std::vector<double> w(K);
  for (int k = 0; k < K; ++k) {
    double logDetP = 0;
    for (int r = 0; r < 6; ++r) logDetP += std::log(th[k].P[r * (r + 1) / 2 + r]);
    w[k] = th[k].a - logDetP;
  }
  const double wmax = *std::max_element(w.begin(), w.end());
  for (int k = 0; k < K; ++k) total += (w[k] = std::exp(w[k] - wmax));
  for (int k = 0; k < K; ++k) {
    Mat6d P = Mat6d::Zero();
    for (int r = 0, o = 0; r < 6; ++r)
      for (int c = 0; c <= r; ++c) P(r, c) = th[k].P[o++];
    const Mat6d Lk = P.triangularView<Eigen::Lower>().solve(Mat6d::Identity());
    const Mat6d Suu = Lk * Lk.transpose();
    Kernel& kn = kernels[k];
    kn.prior = std::max(w[k] / total, 1e-30);
    kn.mean.head<6>() = th[k].mu;
    kn.mean.tail<3>() = th[k].b + th[k].W * (th[k].mu - loc[k].origin);
    kn.cov.topLeftCorner<6, 6>() = 0.5 * (Suu + Suu.transpose());
    const Eigen::Matrix<double, 3, 6> Scu = th[k].W * Suu;
    kn.cov.block<3, 6>(6, 0) = Scu;
    kn.cov.block<6, 3>(0, 6) = Scu.transpose();
    kn.cov.bottomRightCorner<3, 3>() = loc[k].condC + Scu * th[k].W.transpose();
  }
  return res;
}

}  // namespace smoe
