#include "smoe/render/points.h"

#include <gtest/gtest.h>

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "test_util.h"

namespace smoe {
namespace {

// Samples on the plane z = 0 (x, y in [-1, 1]) seen from directions on a cone around +Z:
// red where the direction leans to +X, blue where it leans to -X.
std::string WritePlaneSamples(const std::string& dir) {
  Block block;
  block.objectId = 0;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 60; ++j)
      for (int k = -1; k <= 1; k += 2) {
        Sample s;
        s.position = Vec3f(-1 + 2 * (i + 0.5f) / 60, -1 + 2 * (j + 0.5f) / 60, 0);
        s.direction = Vec3f(0.5f * k, 0, 1).normalized();
        s.color = k > 0 ? Vec3f(1, 0, 0) : Vec3f(0, 0, 1);
        block.samples.push_back(s);
      }
  SamplesIndex index;
  index.objects = {"plane"};
  WriteSamples(dir, {block}, index);
  return dir;
}

TEST(Points, HighlightFollowsTheViewer) {
  const std::string dir = WritePlaneSamples(test::TempDir() + "/s");
  const SamplesIndex index = ReadSamplesIndex(dir);
  PointsParams p;
  p.angleDeg = 10;
  const PointCloud cloud = LoadPointCloud(dir, index, p);
  // A viewer at +X (in the direction (0.5, 0, 1)) sees red at the image centre; at -X blue.
  for (int side : {1, -1}) {
    const Vec3d eye = 3.0 * Vec3d(0.5 * side, 0, 1).normalized();
    const Camera cam = LookAtCamera(eye, Vec3d::Zero(), Vec3d(0, 1, 0), 0.5, 32, 32);
    const PointsImage img = RenderPoints(cloud, cam, p);
    const size_t c = 3 * (16 * 32 + 16);
    EXPECT_EQ(img.rgb[c + 0], side > 0 ? 255 : 0);
    EXPECT_EQ(img.rgb[c + 2], side > 0 ? 0 : 255);
    EXPECT_GT(img.pointsDrawn, 100);
  }
  // Head on, no sample's direction is within 10 degrees of the viewer: only background.
  const Camera front = LookAtCamera(Vec3d(0, 0, 3), Vec3d::Zero(), Vec3d(0, 1, 0), 0.5, 32, 32);
  EXPECT_EQ(RenderPoints(cloud, front, p).pointsDrawn, 0);
}

TEST(Points, FlattenMovesSamplesAlongTheirDirection) {
  const std::string dir = WritePlaneSamples(test::TempDir() + "/s");
  PointsParams p;
  p.flattenAxis = 2;
  p.flattenValue = 1.0;
  const PointCloud cloud = LoadPointCloud(dir, ReadSamplesIndex(dir), p);
  ASSERT_EQ(cloud.samples.size(), 1u);
  for (const Sample& s : cloud.samples[0]) {
    EXPECT_FLOAT_EQ(s.position.z(), 1.0f);
    // Moved by t along d: x shifted by 0.5 per unit of z.
  }
  EXPECT_NEAR(cloud.blocks[0].bounds.max.x(), 1.0 - 1.0 / 60 + 0.5, 1e-3);
}

TEST(Points, DeterministicForAnyThreadCountAndCullsBlocksBehind) {
  const std::string dir = WritePlaneSamples(test::TempDir() + "/s");
  PointsParams p;
  p.showBlocks = true;
  const PointCloud cloud = LoadPointCloud(dir, ReadSamplesIndex(dir), p);
  const Camera cam = LookAtCamera(Vec3d(1.5, 0.2, 2.6), Vec3d::Zero(), Vec3d(0, 1, 0), 0.8, 48, 40);
  std::vector<uint8_t> a, b;
  {
    ThreadLimit one(1);
    a = RenderPoints(cloud, cam, p).rgb;
  }
  {
    ThreadLimit two(2);
    b = RenderPoints(cloud, cam, p).rgb;
  }
  EXPECT_EQ(a, b);
  const Camera away = LookAtCamera(Vec3d(0, 0, 3), Vec3d(0, 0, 6), Vec3d(0, 1, 0), 0.8, 16, 16);
  EXPECT_EQ(RenderPoints(cloud, away, p).blocksCulled, 1);
  p.angleDeg = 0;
  EXPECT_THROW(p.Validate(), Error);
}

}  // namespace
}  // namespace smoe
