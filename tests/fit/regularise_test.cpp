// The M-step's covariance floors (fit.h step 2, src/fit/mstep.cpp Regularise): the joint floor
// and the slanted floor, which keeps a kernel's position-direction slope (parallax).
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include <cmath>

#include "fit/fit_internal.h"
#include "smoe/core/rng.h"

namespace smoe::fit {
namespace {

// Scatter of n samples with x = x0 + depth * d + noise (a surface point seen through a proxy that
// is `depth` off: its texture slides over the proxy with the view direction) and a colour that
// depends on x and d.
Mat9d ParallaxScatter(double depth, double dirSpread, double posNoise, uint64_t seed) {
  Rng rng(seed);
  const int n = 4000;
  Vec9d sum = Vec9d::Zero();
  Mat9d sum2 = Mat9d::Zero();
  for (int i = 0; i < n; ++i) {
    Vec3d d(rng.Normal() * dirSpread, rng.Normal() * dirSpread, rng.Normal() * dirSpread * 0.3);
    Vec3d x = depth * d + posNoise * Vec3d(rng.Normal(), rng.Normal(), rng.Normal());
    Vec3d c(0.5 + 2 * x[0] + 0.1 * d[1], 0.4 - x[1], 0.3 + 0.2 * d[0]);
    c += 0.01 * Vec3d(rng.Normal(), rng.Normal(), rng.Normal());
    Vec9d v;
    v << x, d, c;
    sum += v;
    sum2 += v * v.transpose();
  }
  const Vec9d mu = sum / n;
  Mat9d s = sum2 / n - mu * mu.transpose();
  return 0.5 * (s + s.transpose());
}

Vec9d Floors(double fx, double fd, double fc) {
  Vec9d r;
  r << fx * fx, fx * fx, fx * fx, fd * fd, fd * fd, fd * fd, fc * fc, fc * fc, fc * fc;
  return r;
}

// Conditional covariance of x given d under S.
Eigen::Matrix3d PositionGivenDirection(const Mat9d& s) {
  return s.block<3, 3>(0, 0) - s.block<3, 3>(0, 3) * s.block<3, 3>(3, 3).inverse() * s.block<3, 3>(3, 0);
}

TEST(Regularise, SlantZeroIsTheJointDiagonalFloor) {
  const Mat9d c = ParallaxScatter(0.05, 0.1, 0.002, 1);
  const Vec9d reg = Floors(0.003, 0.3, 0.004);
  Mat9d expect = c;
  expect.diagonal() += reg;
  EXPECT_LT((Regularise(c, reg, 0) - expect).norm(), 1e-15);
  EXPECT_LT((Unregularise(expect, reg, 0) - c).norm(), 1e-15);
}

TEST(Regularise, SlantedFloorIsPositiveDefiniteAndInvertible) {
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    const Mat9d c = ParallaxScatter(0.02 * double(seed), 0.05 * double(seed), 0.001, seed);
    const Vec9d reg = Floors(0.003, 0.3, 0.004);
    const Mat9d s = Regularise(c, reg, 0.25);
    EXPECT_LT((s - s.transpose()).norm(), 1e-15);
    Eigen::SelfAdjointEigenSolver<Mat9d> es(s);
    // Every conditional variance is at least its floor, so the smallest eigenvalue is at least
    // of the order of the smallest floor.
    EXPECT_GT(es.eigenvalues().minCoeff(), 0.5 * 0.003 * 0.003 * 1e-2) << "seed " << seed;
    EXPECT_LT((Unregularise(s, reg, 0.25) - c).norm(), 1e-9 * c.norm()) << "seed " << seed;
  }
}

TEST(Regularise, SlantedFloorKeepsTheParallaxSharp) {
  // Views spread 0.2 (11 degrees) in direction, the surface 0.05 behind the proxy: the texture
  // slides 0.01 over the proxy, three times the position noise.
  const double fx = 0.001, fd = 0.3;
  const Mat9d c = ParallaxScatter(0.05, 0.2, 0.003, 7);
  const Vec9d reg = Floors(fx, fd, 0.004);
  Mat9d joint = c;
  joint.diagonal() += reg;
  const Mat9d slanted = Regularise(c, reg, 0.25);
  const double data = PositionGivenDirection(c)(0, 0);
  const double sharp = PositionGivenDirection(slanted)(0, 0);
  const double blurred = PositionGivenDirection(joint)(0, 0);
  // Along x (direction variance v = 0.04): the joint floor adds a share of the slide itself,
  // depth^2 v fd^2 / (v + fd^2) (7e-5, eight times the data's 9e-6); the slanted floor adds
  // f_x^2 and only what its ridge eps = (0.25 fd)^2 takes off the slope, depth^2 v eps / (v + eps).
  const double v = c(3, 3), eps = 0.25 * 0.25 * fd * fd, depth = 0.05;
  EXPECT_NEAR(blurred - data, fx * fx + depth * depth * v * fd * fd / (v + fd * fd), 0.15 * (blurred - data));
  EXPECT_NEAR(sharp - data, fx * fx + depth * depth * v * eps / (v + eps), 0.15 * (sharp - data));
  EXPECT_LT(sharp - data, 0.25 * (blurred - data));
  // The slope (the position a direction maps to) is kept, up to the ridge v / (v + eps).
  const Eigen::Matrix3d bData = c.block<3, 3>(0, 3) * c.block<3, 3>(3, 3).inverse();
  const Eigen::Matrix3d bSlanted = slanted.block<3, 3>(0, 3) * slanted.block<3, 3>(3, 3).inverse();
  EXPECT_NEAR(bData(0, 0), depth, 0.005);
  EXPECT_NEAR(bSlanted(0, 0), bData(0, 0) * v / (v + eps), 0.05 * bData(0, 0));
  // The direction marginal gets the floor as before.
  EXPECT_NEAR(slanted(3, 3), c(3, 3) + fd * fd, 1e-12);
  // The colour gain of the expert is the joint floor's.
  using M6 = Eigen::Matrix<double, 6, 6>;
  const Eigen::Matrix<double, 3, 6> gJoint = joint.block<3, 6>(6, 0) * M6(joint.block<6, 6>(0, 0)).inverse();
  const Eigen::Matrix<double, 3, 6> gSlanted = slanted.block<3, 6>(6, 0) * M6(slanted.block<6, 6>(0, 0)).inverse();
  EXPECT_LT((gJoint - gSlanted).norm(), 1e-8 * gJoint.norm());
}

}  // namespace
}  // namespace smoe::fit
