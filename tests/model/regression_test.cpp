#include "smoe/model/regression.h"

#include <gtest/gtest.h>

#include <limits>

#include <cmath>

#include "smoe/core/error.h"
#include "smoe/core/rng.h"
#include "smoe/model/kernel_bvh.h"

namespace smoe {
namespace {

// A kernel whose colour is exactly linear in u: c = A u + c0 (joint covariance of an affine map
// plus a small independent colour noise).
Kernel LinearKernel(const Vec6d& mu, const Mat6d& Suu, const Eigen::Matrix<double, 3, 6>& A, const Vec3d& c0,
                    double prior = 1.0) {
  Kernel k;
  k.prior = prior;
  k.mean.head<6>() = mu;
  k.mean.tail<3>() = A * mu + c0;
  k.cov.setZero();
  k.cov.topLeftCorner<6, 6>() = Suu;
  k.cov.block<3, 6>(6, 0) = A * Suu;
  k.cov.block<6, 3>(0, 6) = (A * Suu).transpose();
  k.cov.bottomRightCorner<3, 3>() = A * Suu * A.transpose() + 1e-4 * Mat3d::Identity();
  return k;
}

Kernel RandomKernel(Rng& rng, double spread) {
  Vec6d mu;
  for (int i = 0; i < 3; ++i) mu[i] = spread * (rng.UniformDouble() - 0.5);
  Vec3d d(rng.Normal(), rng.Normal(), rng.Normal());
  mu.tail<3>() = d.normalized();
  Mat6d B;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) B(r, c) = 0.3 * rng.Normal();
  Vec6d scale;
  scale << 0.1, 0.1, 0.1, 1, 1, 1;
  Mat6d S = scale.asDiagonal() * (B * B.transpose() / 6.0) * scale.asDiagonal();
  S.diagonal().head<3>().array() += 1e-4;
  S.diagonal().tail<3>().array() += 0.02;
  Eigen::Matrix<double, 3, 6> A;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 6; ++c) A(r, c) = 0.5 * rng.Normal();
  Vec3d c0(rng.UniformDouble(), rng.UniformDouble(), rng.UniformDouble());
  return LinearKernel(mu, S, A, c0 - A * mu, 0.1 + rng.UniformDouble());
}

std::vector<Kernel> RandomKernels(int K, uint64_t seed, double spread = 1.0) {
  Rng rng(seed);
  std::vector<Kernel> ks;
  double total = 0;
  for (int k = 0; k < K; ++k) ks.push_back(RandomKernel(rng, spread)), total += ks.back().prior;
  for (auto& k : ks) k.prior /= total;
  return ks;
}

Vec6f RandomPoint(Rng& rng, double spread) {
  Vec6f u;
  for (int i = 0; i < 3; ++i) u[i] = static_cast<float>(spread * (rng.UniformDouble() - 0.5));
  Vec3d d(rng.Normal(), rng.Normal(), rng.Normal());
  u.tail<3>() = d.normalized().cast<float>();
  return u;
}

TEST(Regression, SingleKernelReproducesLinearField) {
  Mat6d S = Mat6d::Identity() * 0.04;
  S(0, 1) = S(1, 0) = 0.01;
  Eigen::Matrix<double, 3, 6> A;
  A << 0.1, 0.2, 0.0, 0.05, 0.0, 0.1, -0.1, 0.0, 0.1, 0.0, 0.1, 0.0, 0.0, 0.05, -0.05, 0.1, 0.1, -0.1;
  const Vec6d mu = (Vec6d() << 0.1, 0.2, 0.3, 0, 0, 1).finished();
  const Vec3d c0(0.5, 0.4, 0.3);
  RegressionParams p;
  p.lambertianFallback = false;
  const PreparedObject obj = PrepareObject({LinearKernel(mu, S, A, c0)}, p);
  Rng rng(3);
  for (int i = 0; i < 200; ++i) {
    Vec6f u = mu.cast<float>();
    for (int j = 0; j < 6; ++j) u[j] += static_cast<float>(0.3 * (rng.UniformDouble() - 0.5));
    const Vec3d want = A * u.cast<double>() + c0;
    const Vec3f got = EvaluateObjectAt(obj, u, p);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(got[c], std::clamp(want[c], 0.0, 1.0), 2e-6);
  }
}

TEST(Regression, FarFromEveryKernelStaysFiniteAndBounded) {
  const std::vector<Kernel> ks = RandomKernels(20, 5);
  const PreparedObject obj = PrepareObject(ks, RegressionParams());
  for (float far : {10.f, 1e3f, 1e6f}) {
    for (CullMode m : {CullMode::kBvh, CullMode::kObject}) {
      RegressionParams p;
      p.cull = m;
      Vec6f u;
      u << far, -far, far, 0, 1, 0;
      const Vec3f c = EvaluateObjectAt(obj, u, p);
      for (int i = 0; i < 3; ++i) {
        EXPECT_TRUE(std::isfinite(c[i])) << far;
        EXPECT_GE(c[i], 0.f);
        EXPECT_LE(c[i], 1.f);
      }
    }
  }
}

// The bvh cull may move a colour by at most colorTolerance (regression.h's bound).
TEST(Regression, BvhMatchesObjectWithinTolerance) {
  for (bool lamb : {false, true}) {
    const std::vector<Kernel> ks = RandomKernels(600, 11, 4.0);
    RegressionParams po, pb;
    po.cull = CullMode::kObject;
    po.lambertianFallback = pb.lambertianFallback = lamb;
    const PreparedObject obj = PrepareObject(ks, pb);
    Rng rng(17);
    RegressionStats st;
    double worst = 0;
    // Groups of nearby points (like a tile) and isolated points.
    for (int g = 0; g < 60; ++g) {
      const Vec6f c = RandomPoint(rng, 4.0);
      const int n = 1 + static_cast<int>(rng.UniformInt(32));
      std::vector<float> soa(6 * n);
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < 6; ++j) soa[j * n + i] = c[j] + static_cast<float>(0.05 * (rng.UniformDouble() - 0.5));
      std::vector<float> a(3 * n), b(3 * n);
      EvaluateObject(obj, PointsSoA{soa.data(), n, n}, po, Vec3f::Zero(), a.data());
      EvaluateObject(obj, PointsSoA{soa.data(), n, n}, pb, Vec3f::Zero(), b.data(), &st);
      for (int i = 0; i < 3 * n; ++i) worst = std::max(worst, std::abs(double(a[i]) - b[i]));
    }
    // Lambertian blending weights come from the evaluated kernels, so allow the tolerance twice.
    EXPECT_LE(worst, (lamb ? 2 : 1) * pb.colorTolerance + 1e-5) << "lambertian " << lamb;
    EXPECT_LT(st.kernelEvals, st.points * 600) << "the bvh evaluated every kernel: no culling happened";
  }
}

// Kernels negligible at a whole block of 16 points skip their experts only while all of them
// together stay within their share of the tolerance: 2000 weak kernels of colour 1, each e^-10
// of a dominant kernel of colour 0 at the same place, together move the colour by 0.08. Each
// alone is below tolerance / 16 (e^-9), so a threshold that ignored their count would drop
// them all.
TEST(Regression, NegligibleKernelsAreSkippedOnlyWithinTheirShare) {
  Mat6d S = Mat6d::Identity() * 0.01;
  const Vec6d mu = (Vec6d() << 0, 0, 0, 0, 0, 1).finished();
  const Eigen::Matrix<double, 3, 6> A = Eigen::Matrix<double, 3, 6>::Zero();
  std::vector<Kernel> ks{LinearKernel(mu, S, A, Vec3d::Zero(), 1.0)};
  for (int k = 0; k < 2000; ++k) ks.push_back(LinearKernel(mu, S, A, Vec3d::Ones(), std::exp(-10.0)));
  RegressionParams po, pb;
  po.cull = CullMode::kObject;
  const PreparedObject obj = PrepareObject(ks, pb);
  const int n = 32;
  std::vector<float> soa(6 * n);
  Rng rng(5);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < 6; ++j) soa[j * n + i] = static_cast<float>(mu[j] + 0.02 * (rng.UniformDouble() - 0.5));
  std::vector<float> a(3 * n), b(3 * n);
  EvaluateObject(obj, PointsSoA{soa.data(), n, n}, po, Vec3f::Zero(), a.data());
  EvaluateObject(obj, PointsSoA{soa.data(), n, n}, pb, Vec3f::Zero(), b.data());
  const double weak = 2000 * std::exp(-10.0) / (1 + 2000 * std::exp(-10.0));
  for (int i = 0; i < 3 * n; ++i) {
    EXPECT_NEAR(a[i], weak, 1e-3) << i;
    EXPECT_LE(std::abs(a[i] - b[i]), pb.colorTolerance) << i;
  }
}

// One group of two clusters of 16 points far apart: the kernels of each cluster are found for
// the whole group but are negligible at the other cluster's block, where they are skipped.
TEST(Regression, KernelsNegligibleAtABlockAreSkippedThere) {
  for (bool lamb : {false, true}) {
    Rng rng(9);
    std::vector<Kernel> ks;
    for (int c = 0; c < 2; ++c)
      for (int k = 0; k < 40; ++k) {
        Kernel kr = RandomKernel(rng, 0.3);
        kr.mean[0] += c == 0 ? -1.0 : 1.0;
        ks.push_back(kr);
      }
    for (Kernel& k : ks) k.prior /= 80;
    RegressionParams po, pb;
    po.cull = CullMode::kObject;
    po.lambertianFallback = pb.lambertianFallback = lamb;
    const PreparedObject obj = PrepareObject(ks, pb);
    const int n = 32;
    std::vector<float> soa(6 * n);
    for (int i = 0; i < n; ++i) {
      const Vec6f u = RandomPoint(rng, 0.2);
      for (int j = 0; j < 6; ++j) soa[j * n + i] = u[j] + (j == 0 ? (i < 16 ? -1.f : 1.f) : 0.f);
    }
    std::vector<float> a(3 * n), b(3 * n);
    RegressionStats st;
    EvaluateObject(obj, PointsSoA{soa.data(), n, n}, po, Vec3f::Zero(), a.data());
    EvaluateObject(obj, PointsSoA{soa.data(), n, n}, pb, Vec3f::Zero(), b.data(), &st);
    EXPECT_GT(st.negligibleBlocks, 0) << "lambertian " << lamb;
    for (int i = 0; i < 3 * n; ++i)
      EXPECT_LE(std::abs(a[i] - b[i]), (lamb ? 2 : 1) * pb.colorTolerance + 1e-5) << i << " lambertian " << lamb;
  }
}

// The per-kernel culling bounds are upper bounds of the log gate weight at every point of the
// box, and the interval bound is tighter than the isotropic one for anisotropic kernels.
TEST(Regression, LeafBoundsNeverUnderestimateTheLogWeight) {
  const std::vector<Kernel> ks = RandomKernels(64, 23, 2.0);
  const PreparedObject obj = PrepareObject(ks, RegressionParams());
  Rng rng(29);
  int checked = 0, informative = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const Vec6f centre = RandomPoint(rng, 2.0);
    float c[6], h[6];
    for (int j = 0; j < 6; ++j) c[j] = centre[j], h[j] = static_cast<float>((j < 3 ? 0.1 : 0.3) * rng.UniformDouble());
    // 64 kernels in median splits: 8 full leaves.
    ASSERT_EQ(obj.bvh.leafCount, 64 / KernelBvh::kLeafSize);
    const KernelBvhNode& leaf = obj.bvh.nodes[size_t(obj.bvh.leaves.node[rng.UniformInt(obj.bvh.leafCount)])];
    ASSERT_EQ(leaf.count, KernelBvh::kLeafSize);
    const int first = leaf.first;
    const PreparedObject::LeafBounds& lb = obj.bounds[size_t(leaf.leafBegin)];
    float b[KernelBvh::kLeafSize], bx[KernelBvh::kLeafSize];
    LeafLogWeightBounds(lb, c, h, b, bx);
    // The early exit (isotropic bounds when they are low enough) must give upper bounds too,
    // never below the interval ones.
    float ib[KernelBvh::kLeafSize], ibx[KernelBvh::kLeafSize];
    const float inf = std::numeric_limits<float>::infinity();
    LeafLogWeightBounds(lb, c, h, ib, ibx, inf, inf);
    for (int l = 0; l < KernelBvh::kLeafSize; ++l) {
      EXPECT_GE(ib[l], b[l] - 1e-4f) << "trial " << trial << " lane " << l;
      EXPECT_GE(ibx[l], bx[l] - 1e-4f) << "trial " << trial << " lane " << l;
    }
    for (int l = 0; l < KernelBvh::kLeafSize; ++l) {
      const KernelEval& k = obj.kernels[first + l];
      informative += b[l] < k.logNorm - 1.f;
      for (int s = 0; s < 20; ++s) {
        // Corners and random points of the box.
        double e[6], z[6];
        for (int j = 0; j < 6; ++j) {
          const double t = s < 4 ? (((s >> (j % 2)) & 1) ? 1.0 : -1.0) : 2 * rng.UniformDouble() - 1;
          e[j] = double(c[j]) + t * h[j] - k.mu[j];
        }
        double zx = 0, zz = 0;
        for (int r = 0, t = 0; r < 6; ++r) {
          z[r] = 0;
          for (int j = 0; j <= r; ++j) z[r] += double(k.P[t++]) * e[j];
          zz += z[r] * z[r];
          if (r < 3) zx += z[r] * z[r];
        }
        EXPECT_LE(double(k.logNorm) - 0.5 * zz, double(b[l]) + 1e-4) << "trial " << trial << " lane " << l;
        EXPECT_LE(double(k.logNorm) - 0.5 * zz, double(ib[l]) + 1e-4) << "isotropic, trial " << trial << " lane " << l;
        EXPECT_LE(double(k.logNormX) - 0.5 * zx, double(ibx[l]) + 1e-4) << "isotropic, trial " << trial << " lane " << l;
        EXPECT_LE(double(k.logNormX) - 0.5 * zx, double(bx[l]) + 1e-4) << "trial " << trial << " lane " << l;
        ++checked;
      }
    }
  }
  EXPECT_EQ(checked, 300 * KernelBvh::kLeafSize * 20);
  EXPECT_GT(informative, 300) << "the bounds should exclude far kernels, not just return the peaks";
}

TEST(Regression, KernelOfOneObjectNeverColoursAnother) {
  // Object A's kernels are red and object B's green: evaluating B gives green even at A's points.
  std::vector<Kernel> a = RandomKernels(10, 1), b = RandomKernels(10, 2);
  auto paint = [](std::vector<Kernel>& ks, const Vec3d& c) {
    for (auto& k : ks) {
      k.mean.tail<3>() = c;
      k.cov.block<3, 6>(6, 0).setZero();
      k.cov.block<6, 3>(0, 6).setZero();
    }
  };
  paint(a, Vec3d(1, 0, 0));
  paint(b, Vec3d(0, 1, 0));
  const PreparedObject pb = PrepareObject(b, RegressionParams());
  Vec6f u;
  u.head<6>() = a[0].mean.head<6>().cast<float>();
  const Vec3f c = EvaluateObjectAt(pb, u, RegressionParams());
  EXPECT_NEAR(c[0], 0.f, 1e-6);
  EXPECT_NEAR(c[1], 1.f, 1e-6);
}

TEST(Regression, UnseenDirectionFallsBackToDirectionMarginalColour) {
  // One kernel seen only from +z with a colour that depends strongly on direction; viewed from
  // -z (far out in direction) the colour is the direction-marginalised one, mu_c at x = mu_x.
  Mat6d S = Mat6d::Identity() * 0.01;
  Eigen::Matrix<double, 3, 6> A = Eigen::Matrix<double, 3, 6>::Zero();
  A(0, 5) = 2.0;  // red rises steeply with d_z
  const Vec6d mu = (Vec6d() << 0, 0, 0, 0, 0, 1).finished();
  const Kernel k = LinearKernel(mu, S, A, Vec3d(-1.5, 0.3, 0.3));  // mu_c = (0.5, 0.3, 0.3)
  Vec6f u;
  u << 0, 0, 0, 0, 0, -1;
  RegressionParams on, off;
  off.lambertianFallback = false;
  const PreparedObject obj = PrepareObject({k}, on);
  const Vec3f fall = EvaluateObjectAt(obj, u, on);
  EXPECT_NEAR(fall[0], 0.5f, 1e-5);
  EXPECT_NEAR(fall[1], 0.3f, 1e-5);
  const Vec3f raw = EvaluateObjectAt(obj, u, off);
  EXPECT_NEAR(raw[0], 0.f, 1e-6);  // the expert extrapolates to 2 * -1 - 1.5, clamped to 0
  // Near the seen direction both agree.
  u << 0, 0, 0, 0, 0.05f, 0.9987f;
  EXPECT_NEAR(EvaluateObjectAt(obj, u, on)[0], EvaluateObjectAt(obj, u, off)[0], 1e-6);
}

TEST(Regression, GlobalModeMixesObjects) {
  Model m;
  m.objects.resize(2);
  m.objects[0].kernels = RandomKernels(5, 1);
  m.objects[1].kernels = RandomKernels(5, 2);
  m.objects[0].samples = m.objects[1].samples = 10;
  const PreparedModel pm = PrepareModel(m, RegressionParams());
  Vec6f u = m.objects[0].kernels[0].mean.head<6>().cast<float>();
  float rgb[3];
  EvaluateGlobal(pm.objects, PointsSoA{u.data(), 1, 1}, RegressionParams(), Vec3f::Zero(), rgb);
  for (float c : rgb) EXPECT_TRUE(c >= 0 && c <= 1);
}

TEST(Regression, RejectsNonPositiveDefiniteWithIndex) {
  std::vector<Kernel> ks = RandomKernels(4, 9);
  ks[2].cov(0, 0) = -1;
  try {
    PrepareObject(ks, RegressionParams(), "object 'a'");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("kernel 2"), std::string::npos) << e.what();
  }
}

TEST(Regression, ParamsValidate) {
  RegressionParams p;
  p.colorTolerance = 0;
  EXPECT_THROW(p.Validate(), Error);
  p = RegressionParams();
  p.lambertianFull = 1;
  EXPECT_THROW(p.Validate(), Error);
  for (double r : {0.0, -1.0, std::numeric_limits<double>::infinity(), std::nan("")}) {
    p = RegressionParams();
    p.firstPassRadius = r;
    EXPECT_THROW(p.Validate(), Error) << r;
    p = RegressionParams();
    p.extentRadius = r;
    EXPECT_THROW(p.Validate(), Error) << r;
  }
  EXPECT_NO_THROW(RegressionParams().Validate());
  EXPECT_THROW(ParseCullMode("fast"), Error);
  EXPECT_EQ(ParseCullMode("object"), CullMode::kObject);
}

}  // namespace
}  // namespace smoe
