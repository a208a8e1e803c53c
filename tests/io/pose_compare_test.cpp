#include "smoe/io/pose_compare.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "smoe/core/error.h"
#include "smoe/core/rng.h"
#include "test_util.h"

namespace smoe {
namespace {
using test::ErrorOf;

Dataset Cameras(int n, uint64_t seed) {
  Rng rng(seed);
  Dataset d;
  d.sourceFile = "a/transforms.json";
  for (int i = 0; i < n; ++i) {
    Frame f;
    f.name = fmt::format("DSC_{:04d}", i);
    const double a = 2 * kPi * i / n;
    Mat4d m = Mat4d::Identity();
    const Vec3d axis = Vec3d(rng.Normal(), rng.Normal(), rng.Normal()).normalized();
    m.topLeftCorner<3, 3>() = Eigen::AngleAxisd(rng.UniformDouble() * kPi, axis).toRotationMatrix();
    m.topRightCorner<3, 1>() = Vec3d(3 * std::cos(a), 0.5 * std::sin(3 * a), 3 * std::sin(a));
    f.camera.worldFromCamera = m;
    d.frames.push_back(f);
  }
  return d;
}

// B = the same cameras in another frame: rotated, scaled by 0.4 and moved.
Dataset Transformed(const Dataset& a, const Mat3d& r, double s, const Vec3d& t) {
  Dataset b = a;
  b.sourceFile = "b/sparse/0";
  for (Frame& f : b.frames) {
    Mat4d& m = f.camera.worldFromCamera;
    m.topLeftCorner<3, 3>() = r * m.topLeftCorner<3, 3>().eval();
    m.topRightCorner<3, 1>() = s * r * m.topRightCorner<3, 1>().eval() + t;
  }
  return b;
}

TEST(ComparePoses, ASimilarityAwayIsNoDifference) {
  const Dataset a = Cameras(12, 1);
  const Mat3d r = Eigen::AngleAxisd(1.1, Vec3d(0.3, -0.8, 0.5).normalized()).toRotationMatrix();
  const Dataset b = Transformed(a, r, 0.4, Vec3d(5, -2, 7));
  const PoseComparison c = ComparePoses(a, b);
  ASSERT_EQ(c.frames.size(), 12u);
  EXPECT_NEAR(c.scale, 2.5, 1e-9);  // B to A
  EXPECT_LT((c.rotation - r.transpose()).norm(), 1e-9);
  EXPECT_LT(c.maxCentreError, 1e-9);
  EXPECT_LT(c.maxAngleDeg, 1e-6);
  EXPECT_NEAR(c.spread, 3.0, 0.5);
}

TEST(ComparePoses, OneDisplacedCameraIsFoundAndMeasured) {
  const Dataset a = Cameras(40, 2);
  Dataset b = Transformed(a, Mat3d::Identity(), 1.0, Vec3d::Zero());
  // Camera 7: moved by 0.05 and turned by 2 degrees; a view only in B and one only in A.
  b.frames[7].camera.worldFromCamera(0, 3) += 0.05;
  b.frames[7].camera.worldFromCamera.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(2 * kPi / 180, Vec3d::UnitY()).toRotationMatrix() * b.frames[7].camera.worldFromCamera.topLeftCorner<3, 3>();
  b.frames[8].name = "other";
  const PoseComparison c = ComparePoses(a, b);
  EXPECT_EQ(c.frames.size(), 39u);
  EXPECT_EQ(c.unmatchedA, 1);
  EXPECT_EQ(c.unmatchedB, 1);
  // The least-squares alignment spreads one outlier's pull over all: near, not exactly, zero.
  EXPECT_NEAR(c.maxCentreError, 0.05, 0.005);
  EXPECT_LT(c.medianCentreError, 0.005);
  const auto& d7 = c.frames[7];
  EXPECT_EQ(d7.name, "DSC_0007");
  EXPECT_NEAR(d7.angleDeg, 2.0, 0.1);
  EXPECT_LT(c.medianAngleDeg, 0.1);
}

TEST(ComparePoses, TooFewOrCollinearViewsAreRefused) {
  Dataset a = Cameras(5, 3), b = Cameras(5, 3);
  for (int i = 2; i < 5; ++i) b.frames[size_t(i)].name = "x" + std::to_string(i);
  std::string e = ErrorOf([&] { ComparePoses(a, b); });
  EXPECT_NE(e.find("share 2 frame names"), std::string::npos) << e;
  EXPECT_NE(e.find("a/transforms.json"), std::string::npos) << e;
  Dataset line = Cameras(5, 4);
  for (size_t i = 0; i < 5; ++i) line.frames[i].camera.worldFromCamera.topRightCorner<3, 1>() = Vec3d(double(i), 0, 0);
  e = ErrorOf([&] { ComparePoses(line, line); });
  EXPECT_NE(e.find("lie on a line"), std::string::npos) << e;
}

}  // namespace
}  // namespace smoe
