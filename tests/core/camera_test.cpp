#include "smoe/core/camera.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "smoe/core/error.h"
#include "smoe/core/rng.h"
#include "test_util.h"

namespace smoe {
namespace {

Camera MakeCamera(CameraModel model) {
  Camera c = LookAtCamera(Vec3d(0.3, 1.2, 2.5), Vec3d(0, 0, 0), Vec3d(0, 1, 0), 50 * kPi / 180, 64, 48);
  c.model = model;
  if (model != CameraModel::Pinhole) {
    c.fisheyeFov = kPi;  // 180 degrees
    c.fx = c.fy = model == CameraModel::Equisolid ? 24 / (2 * std::sin(kPi / 4)) : 24 / (kPi / 2);
    if (model == CameraModel::Equidistant) c.k = {0.02, -0.004, 0.0005, -0.00002};
  }
  return c;
}

class CameraModels : public ::testing::TestWithParam<CameraModel> {};

TEST_P(CameraModels, ProjectInvertsGenerateRay) {
  const Camera cam = MakeCamera(GetParam());
  cam.Validate("test camera");
  Rng rng(7);
  int checked = 0;
  for (int i = 0; i < 2000; ++i) {
    const Vec2d px(rng.UniformDouble() * cam.width, rng.UniformDouble() * cam.height);
    const auto ray = GenerateRay(cam, px);
    if (!ray) continue;  // outside the image circle
    ++checked;
    EXPECT_NEAR(ray->direction.norm(), 1.0, 1e-12);
    const Vec3d world = ray->origin + (0.1 + 5 * rng.UniformDouble()) * ray->direction;
    const auto back = Project(cam, world);
    ASSERT_TRUE(back.has_value());
    EXPECT_NEAR(back->x(), px.x(), 1e-8);
    EXPECT_NEAR(back->y(), px.y(), 1e-8);
  }
  EXPECT_GT(checked, 500);
}

TEST_P(CameraModels, GenerateRayInvertsProject) {
  const Camera cam = MakeCamera(GetParam());
  Rng rng(9);
  for (int i = 0; i < 2000; ++i) {
    const Vec3d p(rng.Normal(), rng.Normal(), rng.Normal());
    const auto px = Project(cam, p);
    if (!px) continue;
    const auto ray = GenerateRay(cam, *px);
    ASSERT_TRUE(ray.has_value());
    const Vec3d toP = (p - cam.Center()).normalized();
    EXPECT_NEAR((ray->direction - toP).norm(), 0.0, 1e-9);
  }
}

// The row generator of reprojection gives GenerateRay's rays (up to rounding), and marks the
// fisheye pixels outside the image circle exactly where GenerateRay has no ray.
TEST_P(CameraModels, RowDirectionsMatchGenerateRay) {
  const Camera cam = MakeCamera(GetParam());
  std::vector<Vec3d> dirs(size_t(cam.width));
  std::unique_ptr<bool[]> inside(new bool[size_t(cam.width)]);
  int outside = 0;
  for (int y = 0; y < cam.height; ++y) {
    GenerateRowDirections(cam, y, 0, cam.width, dirs.data(), inside.get());
    for (int x = 0; x < cam.width; ++x) {
      const auto ray = GenerateRay(cam, Vec2d(x + 0.5, y + 0.5));
      ASSERT_EQ(inside[size_t(x)], ray.has_value()) << "pixel " << x << ", " << y;
      if (!ray) { ++outside; continue; }
      EXPECT_NEAR((dirs[size_t(x)] - ray->direction).norm(), 0.0, 1e-14) << "pixel " << x << ", " << y;
    }
  }
  // The 180-degree fisheyes leave the image corners outside the circle.
  EXPECT_EQ(outside > 0, GetParam() != CameraModel::Pinhole);
}

INSTANTIATE_TEST_SUITE_P(All, CameraModels,
                         ::testing::Values(CameraModel::Pinhole, CameraModel::Equidistant, CameraModel::Equisolid));

TEST(Camera, PinholeConventions) {
  Camera c;
  c.width = 4;
  c.height = 2;
  c.fx = c.fy = 2;
  c.cx = 2;
  c.cy = 1;
  // Principal point looks down -Z; image up (smaller y) is camera +Y; pixel centres at +0.5.
  EXPECT_NEAR((*CameraDirection(c, Vec2d(2, 1)) - Vec3d(0, 0, -1)).norm(), 0, 1e-15);
  const Vec3d d = *CameraDirection(c, Vec2d(2.5, 0.5));
  EXPECT_GT(d.x(), 0);
  EXPECT_GT(d.y(), 0);
  EXPECT_FALSE(ProjectDirection(c, Vec3d(0, 0, 1)).has_value());  // behind the camera
}

TEST(Camera, FisheyeBeyondFovHasNoRay) {
  Camera c = MakeCamera(CameraModel::Equisolid);
  c.fisheyeFov = kPi / 2;  // 90 degrees: the 180-degree circle radius is now outside
  EXPECT_FALSE(GenerateRay(c, Vec2d(c.cx + 23.9, c.cy)).has_value());
  EXPECT_TRUE(GenerateRay(c, Vec2d(c.cx + 5, c.cy)).has_value());
  EXPECT_FALSE(ProjectDirection(c, Vec3d(1, 0, -0.5)).has_value());  // 63 degrees off axis
}

TEST(Camera, EquidistantRadiusIsProportionalToAngle) {
  Camera c = MakeCamera(CameraModel::Equidistant);
  c.k = {0, 0, 0, 0};
  c.worldFromCamera = Mat4d::Identity();
  for (double theta : {0.1, 0.5, 1.0, 1.5}) {
    const auto px = ProjectDirection(c, Vec3d(std::sin(theta), 0, -std::cos(theta)));
    ASSERT_TRUE(px);
    EXPECT_NEAR(px->x() - c.cx, c.fx * theta, 1e-9);
  }
  // A sideways ray at exactly 90 degrees is inside a 180-degree fisheye.
  EXPECT_TRUE(ProjectDirection(c, Vec3d(1, 0, 0)).has_value());
}

TEST(Camera, DepthToDistance) {
  Camera c = MakeCamera(CameraModel::Pinhole);
  const Vec2d px(3.5, 40.5);
  const Vec3d d = *CameraDirection(c, px);
  EXPECT_NEAR(DepthToDistance(c, px, 2.0, true), 2.0 / -d.z(), 1e-12);
  EXPECT_DOUBLE_EQ(DepthToDistance(c, px, 2.0, false), 2.0);
}

TEST(Camera, LookAtLooksAtTarget) {
  const Vec3d eye(1, 2, 3), target(-1, 0.5, 0);
  const Camera c = LookAtCamera(eye, target, Vec3d(0, 1, 0), 1.0, 10, 10);
  EXPECT_NEAR((c.Forward() - (target - eye).normalized()).norm(), 0, 1e-12);
  const Mat3d r = c.worldFromCamera.topLeftCorner<3, 3>();
  EXPECT_NEAR((r.transpose() * r - Mat3d::Identity()).norm(), 0, 1e-12);
  EXPECT_NEAR(r.determinant(), 1, 1e-12);
  const auto px = Project(c, target);
  EXPECT_NEAR(px->x(), 5, 1e-9);
  EXPECT_NEAR(px->y(), 5, 1e-9);
  // Straight down: up is parallel to the view and a fallback is used.
  const Camera down = LookAtCamera(Vec3d(0, 5, 0), Vec3d(0, 0, 0), Vec3d(0, 1, 0), 1.0, 10, 10);
  down.Validate("down");
  EXPECT_NEAR((down.Forward() - Vec3d(0, -1, 0)).norm(), 0, 1e-12);
}

TEST(Camera, ValidateNamesTheProblem) {
  Camera c = MakeCamera(CameraModel::Pinhole);
  c.fx = -1;
  try {
    c.Validate("frame 3");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("frame 3"), std::string::npos);
  }
  c = MakeCamera(CameraModel::Pinhole);
  c.worldFromCamera.topLeftCorner<3, 3>() *= 0.0;
  EXPECT_THROW(c.Validate("x"), Error);
  c = MakeCamera(CameraModel::Equidistant);
  c.k = {-0.5, 0, 0, 0};  // folds over before 90 degrees
  EXPECT_THROW(c.Validate("x"), Error);
  EXPECT_THROW(ParseCameraModel("SIMPLE_RADIAL"), Error);
  // Sizes no image of memory holds, and focal lengths no pixel ray could use (fl_x = 1e-300
  // once gave "0 samples" without a word).
  const auto message = [](const Camera& cam) {
    try {
      cam.Validate("frame 7");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  c = MakeCamera(CameraModel::Pinhole);
  c.width = c.height = 100000;
  EXPECT_NE(message(c).find("frame 7: image size 100000x100000 exceeds 2^28 pixels"), std::string::npos) << message(c);
  c = MakeCamera(CameraModel::Pinhole);
  c.fx = 1e-300;
  EXPECT_NE(message(c).find("implausibly small"), std::string::npos) << message(c);
}

TEST(Camera, RescaledKeepsRays) {
  const Camera c = MakeCamera(CameraModel::Equisolid);
  const Camera h = Rescaled(c, 128, 96);
  const auto a = GenerateRay(c, Vec2d(10, 20));
  const auto b = GenerateRay(h, Vec2d(20, 40));
  ASSERT_TRUE(a && b);
  EXPECT_NEAR((a->direction - b->direction).norm(), 0, 1e-12);
}

}  // namespace
}  // namespace smoe

namespace smoe {
namespace {

// OPENCV (Brown-Conrady) as OpenCV's calib3d writes it, in OpenCV camera axes (y down, z ahead).
Vec2d OpenCvPixel(const Camera& c, const Vec3d& xcv) {
  const double x = xcv.x() / xcv.z(), y = xcv.y() / xcv.z(), r2 = x * x + y * y;
  const double radial = 1 + c.k[0] * r2 + c.k[1] * r2 * r2 + c.k[2] * r2 * r2 * r2;
  const double xd = x * radial + 2 * c.p[0] * x * y + c.p[1] * (r2 + 2 * x * x);
  const double yd = y * radial + c.p[0] * (r2 + 2 * y * y) + 2 * c.p[1] * x * y;
  return Vec2d(c.fx * xd + c.cx, c.fy * yd + c.cy);
}

Camera OpenCvCamera() {
  Camera c;
  c.model = CameraModel::OpenCv;
  c.width = 640, c.height = 480;
  c.fx = 500, c.fy = 510, c.cx = 322.5, c.cy = 238.0;
  c.k = {-0.28, 0.09, -0.01, 0};
  c.p = {0.0012, -0.0007};
  c.worldFromCamera.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.4, Vec3d(1, 2, 0.5).normalized()).toRotationMatrix();
  c.worldFromCamera.topRightCorner<3, 1>() = Vec3d(0.3, -1, 2);
  return c;
}

TEST(CameraOpenCv, ProjectsAsOpenCvAndRaysAreItsInverse) {
  const Camera c = OpenCvCamera();
  ASSERT_NO_THROW(c.Validate("test"));
  const Mat3d r = c.worldFromCamera.topLeftCorner<3, 3>();
  for (int i = 0; i < 200; ++i) {
    // Points in front of the camera across (and a little beyond) the image.
    const Vec3d local(0.7 * std::sin(1.3 * i), 0.55 * std::cos(0.7 * i), -1.0 - 0.01 * i);
    const Vec3d world = c.Center() + r * local;
    const auto px = Project(c, world);
    ASSERT_TRUE(px.has_value());
    const Vec2d want = OpenCvPixel(c, Vec3d(local.x(), -local.y(), -local.z()));
    EXPECT_NEAR(px->x(), want.x(), 1e-9);
    EXPECT_NEAR(px->y(), want.y(), 1e-9);
  }
  // Every pixel's ray projects back onto the pixel; the row generator gives the same rays.
  std::vector<Vec3d> dirs(640);
  std::unique_ptr<bool[]> inside(new bool[640]);
  for (int y = 0; y < 480; y += 37) {
    GenerateRowDirections(c, y, 0, 640, dirs.data(), inside.get());
    for (int x = 0; x < 640; x += 13) {
      const auto ray = GenerateRay(c, Vec2d(x + 0.5, y + 0.5));
      ASSERT_TRUE(ray.has_value());
      ASSERT_TRUE(inside[size_t(x)]);
      EXPECT_LT((dirs[size_t(x)] - ray->direction).norm(), 1e-12);
      const auto back = Project(c, ray->origin + 3.0 * ray->direction);
      ASSERT_TRUE(back.has_value());
      EXPECT_LT((*back - Vec2d(x + 0.5, y + 0.5)).norm(), 1e-8) << x << "," << y;
    }
  }
  // Rescaling keeps the distortion (it acts on normalised coordinates).
  const Camera half = Rescaled(c, 320, 240);
  const Vec3d world = c.Center() + r * Vec3d(0.2, -0.1, -1);
  EXPECT_LT((*Project(half, world) * 2.0 - *Project(c, world)).norm(), 1e-9);
}

TEST(CameraOpenCv, NonInvertibleDistortionIsRefused) {
  Camera c = OpenCvCamera();
  c.k = {-2.0, 0, 0, 0};  // folds back on itself inside the image
  EXPECT_NE(test::ErrorOf([&] { c.Validate("cam"); }).find("cannot be inverted"), std::string::npos);
  c = OpenCvCamera();
  c.k[3] = 0.1;
  EXPECT_NE(test::ErrorOf([&] { c.Validate("cam"); }).find("k4"), std::string::npos);
  Camera pin = OpenCvCamera();
  pin.model = CameraModel::Pinhole;
  EXPECT_NE(test::ErrorOf([&] { pin.Validate("cam"); }).find("OPENCV model only"), std::string::npos);
}

}  // namespace
}  // namespace smoe
