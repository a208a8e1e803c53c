// A proxy from depth maps (src/preprocess/depth_fusion.cpp): the exact depth maps of a sphere
// fuse into a mesh close to it, with the object's name from the data set's object IDs; one
// object without IDs; the same bytes for any thread count; bad input refused.
#include "smoe/preprocess/depth_fusion.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "smoe/capture/capture.h"
#include "smoe/capture/rig.h"
#include "smoe/core/parallel.h"
#include "smoe/scene/mesh_gen.h"
#include "test_util.h"

namespace smoe {
namespace {

constexpr float kRadius = 0.5f;

// A matte sphere, 24 inward views of 64x64 with depth and object IDs (smoe capture).
Dataset SphereSet(const std::string& dir) {
  Scene s;
  Material m;
  m.name = "matte";
  m.baseColorFactor = Vec4f(0.6f, 0.6f, 0.6f, 1);
  s.materials = {m};
  Object o;
  o.path = "ball";
  o.mesh = MakeUvSphere(kRadius, 64, 32);
  SetMaterial(o.mesh, 0);
  s.objects = {o};
  return test::CaptureInward(s, 24, 1.6, 64, dir);
}

TEST(DepthFusion, ExactDepthOfASphereFusesCloseToIt) {
  const Dataset ds = SphereSet(test::TempDir() + "/fuse");
  DepthFusionParams p;
  p.resolution = 96;
  p.faces = 4000;
  const DepthFusionResult r = FuseDepthMaps(ds, p);
  ASSERT_EQ(r.scene.objects.size(), 1u);
  EXPECT_EQ(r.scene.objects[0].path, "ball");  // from the object IDs
  EXPECT_EQ(r.views, 24);
  EXPECT_TRUE(r.planar);
  const TriangleMesh& mesh = r.scene.objects[0].mesh;
  EXPECT_LE(mesh.TriangleCount(), 4400u);
  EXPECT_GT(mesh.TriangleCount(), 1000u);
  // Every vertex within 1.5 voxels of the sphere (voxel: the trimmed box's side / 96, about
  // 0.0104; the sphere's own facets are within 0.0012 of it), nine in ten within half a voxel.
  const double voxel = double((r.objects[0].box.max - r.objects[0].box.min).maxCoeff()) / 96;
  EXPECT_NEAR(voxel, 2 * kRadius / 96, 0.1 * voxel);
  size_t close = 0;
  float worst = 0;
  for (const Vec3f& v : mesh.positions) {
    const float e = std::abs(v.norm() - kRadius);
    worst = std::max(worst, e);
    close += e < 0.5 * voxel;
  }
  EXPECT_LT(worst, 1.5 * voxel);
  EXPECT_GT(double(close), 0.9 * double(mesh.positions.size())) << close << " of " << mesh.positions.size();
  EXPECT_GT(r.objects[0].pixels, 24 * 64 * 64 / 10);  // the sphere fills a good part of every view

  // Without object IDs: one object with the given name, the same surface.
  Dataset noIds = ds;
  for (Frame& f : noIds.frames) f.objectIdPath.clear();
  p.objectName = "fused";
  const DepthFusionResult one = FuseDepthMaps(noIds, p);
  ASSERT_EQ(one.scene.objects.size(), 1u);
  EXPECT_EQ(one.scene.objects[0].path, "fused");
  EXPECT_EQ(one.scene.objects[0].mesh.positions, mesh.positions);

  // Byte-identical for one thread and for all.
  p.objectName = "object";
  DepthFusionResult single;
  {
    const ThreadLimit limit(1);
    single = FuseDepthMaps(ds, p);
  }
  EXPECT_EQ(single.scene.objects[0].mesh.positions, mesh.positions);
  EXPECT_EQ(single.scene.objects[0].mesh.indices, mesh.indices);
}

TEST(DepthFusion, BadInputIsRefused) {
  const Dataset ds = SphereSet(test::TempDir() + "/fuse-bad");
  const auto error = [&](const Dataset& d, const DepthFusionParams& p) {
    return test::ErrorOf([&] { FuseDepthMaps(d, p); });
  };
  DepthFusionParams p;
  p.resolution = 8;
  EXPECT_NE(error(ds, p).find("--resolution 8"), std::string::npos);
  p = DepthFusionParams();
  p.trim = 0.5;
  EXPECT_NE(error(ds, p).find("--trim 0.5"), std::string::npos);
  p = DepthFusionParams();
  p.truncation = 0.5;
  EXPECT_NE(error(ds, p).find("--truncation 0.5"), std::string::npos);
  p = DepthFusionParams();
  p.faces = 3;
  EXPECT_NE(error(ds, p).find("--faces 3"), std::string::npos);
  p = DepthFusionParams();
  p.split = "test";  // the rig has no held-out views
  EXPECT_NE(error(ds, p).find("no views"), std::string::npos);
  Dataset noDepth = ds;
  noDepth.frames[3].depthPath.clear();
  const std::string e = error(noDepth, DepthFusionParams());
  EXPECT_NE(e.find("has no depth map"), std::string::npos) << e;
  EXPECT_NE(e.find(ds.frames[3].filePath), std::string::npos) << e;
}

}  // namespace
}  // namespace smoe
