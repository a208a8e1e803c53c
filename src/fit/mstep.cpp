// The stepwise M-step (fit.h, steps 2 and 4): minibatch statistics per kernel, summed in sample
// order, the stepwise update of Sato & Ishii 2000 / Cappe & Moulines 2009 with the schedule of
// Liang & Klein 2009, the regularised M-step, and the re-seeding of starved kernels where the
// current regression's colour error is largest.
#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "fit_internal.h"
#include "smoe/core/parallel.h"

namespace smoe::fit {
namespace {

Kernel KernelFromStats(double s0, const Vec9d& s1, const Mat9d& s2, const Vec9d& reg, double slant) {
  Kernel k;
  k.mean = s1 / s0;
  Mat9d c = s2 / s0 - k.mean * k.mean.transpose();
  k.cov = Regularise(0.5 * (c + c.transpose()), reg, slant);
  return k;
}

using Mat3 = Eigen::Matrix3d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat36 = Eigen::Matrix<double, 3, 6>;

}  // namespace

// fit.h, step 2 ("slant"). Blocks of a 9x9 covariance: x = [0, 3), d = [3, 6), c = [6, 9), z = (x, d).
// Forward, from the scatter C:
//   B = C_xd (C_dd + eps I)^-1                        position's slope on direction (ridge eps)
//   S_dd = C_dd + f_d^2 I,   S_xd = B S_dd,   S_xx = (C_xx - B C_dx + f_x^2 I) + B S_dd B^T
//   A = C_cz (C_zz + R_z)^-1                           the colour gain of the joint floor
//   S_cz = A S_zz,           S_cc = (C_cc + f_c^2 I - A C_zc) + A S_zz A^T
// i.e. d ~ N(S_dd), x | d ~ N(B d, C_x|d + f_x^2), c | z ~ N(A z, C_c|z + f_c^2): a chain of
// conditionals whose conditional covariances are positive definite, so S is.
Mat9d Regularise(const Mat9d& scatter, const Vec9d& reg, double slant) {
  Mat9d s = scatter;
  if (!(slant > 0) || !(reg[3] > 0)) {
    s.diagonal() += reg;
    return s;
  }
  const Mat3 I = Mat3::Identity();
  const Mat3 cxx = scatter.block<3, 3>(0, 0), cxd = scatter.block<3, 3>(0, 3), cdd = scatter.block<3, 3>(3, 3);
  const double eps = slant * slant * reg[3];
  const Mat3 b = (cdd + eps * I).ldlt().solve(cxd.transpose()).transpose();
  const Mat3 sdd = cdd + reg[3] * I;
  Mat6 szz;
  szz.block<3, 3>(3, 3) = sdd;
  szz.block<3, 3>(0, 3) = b * sdd;
  szz.block<3, 3>(3, 0) = szz.block<3, 3>(0, 3).transpose();
  szz.block<3, 3>(0, 0) = cxx - b * cxd.transpose() + reg[0] * I + b * sdd * b.transpose();
  Mat6 czzR = scatter.block<6, 6>(0, 0);
  czzR.diagonal() += reg.head<6>();
  const Mat36 ccz = scatter.block<3, 6>(6, 0);
  const Mat36 a = czzR.ldlt().solve(ccz.transpose()).transpose();
  s.block<6, 6>(0, 0) = szz;
  s.block<3, 6>(6, 0) = a * szz;
  s.block<6, 3>(0, 6) = s.block<3, 6>(6, 0).transpose();
  s.block<3, 3>(6, 6) = scatter.block<3, 3>(6, 6) + reg[6] * I - a * ccz.transpose() + a * szz * a.transpose();
  return 0.5 * (s + s.transpose());
}

// The inverse of Regularise: C_dd = S_dd - f_d^2, B = S_xd S_dd^-1, C_xd = B (C_dd + eps I),
// C_xx = S_xx - f_x^2 - B S_dd B^T + B C_dx, A = S_cz S_zz^-1, C_cz = A (C_zz + R_z),
// C_cc = S_cc - f_c^2 + A C_zc - A S_zz A^T.
Mat9d Unregularise(const Mat9d& cov, const Vec9d& reg, double slant) {
  Mat9d c = cov;
  if (!(slant > 0) || !(reg[3] > 0)) {
    c.diagonal() -= reg;
    return c;
  }
  const Mat3 I = Mat3::Identity();
  const double eps = slant * slant * reg[3];
  const Mat3 sdd = cov.block<3, 3>(3, 3);
  const Mat3 cdd = sdd - reg[3] * I;
  const Mat3 b = sdd.ldlt().solve(cov.block<3, 3>(3, 0)).transpose();
  const Mat3 cxd = b * (cdd + eps * I);
  c.block<3, 3>(3, 3) = cdd;
  c.block<3, 3>(0, 3) = cxd;
  c.block<3, 3>(3, 0) = cxd.transpose();
  c.block<3, 3>(0, 0) = cov.block<3, 3>(0, 0) - reg[0] * I - b * sdd * b.transpose() + b * cxd.transpose();
  const Mat6 szz = cov.block<6, 6>(0, 0);
  const Mat36 a = szz.ldlt().solve(cov.block<6, 3>(0, 6)).transpose();
  Mat6 czzR = c.block<6, 6>(0, 0);
  czzR.diagonal() += reg.head<6>();
  const Mat36 ccz = a * czzR;
  c.block<3, 6>(6, 0) = ccz;
  c.block<6, 3>(0, 6) = ccz.transpose();
  c.block<3, 3>(6, 6) = cov.block<3, 3>(6, 6) - reg[6] * I + a * ccz.transpose() - a * szz * a.transpose();
  return 0.5 * (c + c.transpose());
}

std::vector<double> ColourErrors(const PreparedObject& po, const std::vector<float>& y, int group) {
  const int64_t n = static_cast<int64_t>(y.size() / kY);
  std::vector<double> err(n, 0.0);
  const RegressionParams rp;
  ThreadLocal<RegressionScratch> scratch;
  ParallelFor((n + group - 1) / group, 16, [&](int64_t g0, int64_t g1) {
    RegressionScratch& rs = scratch.Get();
    std::vector<float> soa(6 * group);
    std::vector<float> rgb(3 * group);
    for (int64_t g = g0; g < g1; ++g) {
      const int64_t a = g * group, b = std::min(n, a + group);
      const int m = static_cast<int>(b - a);
      for (int i = 0; i < m; ++i)
        for (int j = 0; j < 6; ++j) soa[j * m + i] = y[kY * (a + i) + j];
      EvaluateObject(po, PointsSoA{soa.data(), m, m}, rp, Vec3f::Zero(), rgb.data(), nullptr, &rs);
      for (int i = 0; i < m; ++i) {
        double e = 0;
        for (int c = 0; c < 3; ++c) {
          const double d = static_cast<double>(rgb[3 * i + c]) - y[kY * (a + i) + 6 + c];
          e += d * d;
        }
        err[a + i] = e;
      }
    }
  });
  return err;
}

void SortSpatially(std::vector<float>& y, std::vector<float>* side, int extra) {
  const int64_t n = static_cast<int64_t>(y.size() / kY);
  Bounds3f b;
  for (int64_t i = 0; i < n; ++i) b.Extend(Vec3f(y[kY * i], y[kY * i + 1], y[kY * i + 2]));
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
      const float t = std::clamp((y[kY * i + j] - b.min[j]) / ext[j], 0.f, 1.f);
      code |= spread(static_cast<uint32_t>(t * 2097151.f)) << j;
    }
    keys[i] = {code, i};
  }
  std::sort(keys.begin(), keys.end());
  std::vector<float> out(y.size());
  for (int64_t i = 0; i < n; ++i) std::copy_n(y.begin() + kY * keys[i].second, kY, out.begin() + kY * i);
  y.swap(out);
  if (!side) return;
  std::vector<float> s(side->size());
  for (int64_t i = 0; i < n; ++i)
    std::copy_n(side->begin() + extra * keys[i].second, extra, s.begin() + extra * i);
  side->swap(s);
}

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
  const int64_t n = static_cast<int64_t>(y.size() / kY);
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
        const float* ys = y.data() + kY * static_cast<int64_t>(res.sample[e]);
        Vec9d v;
        for (int j = 0; j < kY; ++j) v[j] = ys[j];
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
    Kernel nk = KernelFromStats(o.s0[k], o.s1[k], o.s2[k], reg, p.regularize ? p.slant : 0);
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
    std::vector<float> sub(y.begin(), y.begin() + kY * m);
    const PreparedObject po = PrepareObject(alive, RegressionParams(), o.name);
    const std::vector<double> err = ColourErrors(po, sub, 1);
    std::vector<int64_t> rank(m);
    std::iota(rank.begin(), rank.end(), 0);
    std::stable_sort(rank.begin(), rank.end(), [&](int64_t a, int64_t b) { return err[a] > err[b]; });
    // A re-seeded kernel starts at a sample with the default spread of the layer's scale.
    const double sx = o.diag / std::sqrt(static_cast<double>(std::max(K, 1)));
    Vec9d scale;
    scale << sx, sx, sx, 0.5, 0.5, 0.5, 0.1, 0.1, 0.1;
    size_t next = 0;
    for (int k = 0; k < K && next < rank.size(); ++k) {
      if (!dead[k]) continue;
      const int64_t s = rank[next++];
      const int j = res.best[s];
      Vec9d mu;
      for (int d = 0; d < kY; ++d) mu[d] = y[kY * s + d];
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
        for (int d = 0; d < kY; ++d) cov(d, d) = 0.25 * scale[d] * scale[d];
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

}  // namespace smoe::fit
