// The visual hull of foreground masks (src/preprocess/visual_hull.cpp): it contains the object,
// stays close to a convex one, is a closed surface facing outwards, and bad input is refused.
#include "smoe/preprocess/visual_hull.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <map>

#include "smoe/capture/capture.h"
#include "smoe/capture/rig.h"
#include "smoe/scene/mesh_gen.h"
#include "test_util.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;

const Vec3f kCentre(0.1f, -0.05f, 0.2f);
constexpr float kRadius = 0.4f;

// A sphere seen by 24 inward cameras; object IDs give the masks.
const Dataset& SphereSet() {
  static const Dataset d = [] {
    Scene s;
    Material m;
    m.name = "grey";
    s.materials = {m};
    Object o;
    o.path = "ball";
    o.mesh = MakeIcosphere(kRadius, 4);
    TransformMesh(o.mesh, TranslationMatrix(kCentre.cast<double>()));
    SetMaterial(o.mesh, 0);
    s.objects = {o};
    return test::CaptureInward(s, 24, 2.0, 64, test::TempDir() + "/sphere");
  }();
  return d;
}

TEST(VisualHull, ContainsTheSphereAndStaysCloseToIt) {
  VisualHullParams p;
  p.resolution = 64;
  p.faces = 0;  // the surface nets' mesh itself
  const VisualHullResult r = VisualHullFromMasks(SphereSet(), p);
  ASSERT_EQ(r.scene.objects.size(), 1u);
  const TriangleMesh& m = r.scene.objects[0].mesh;
  ASSERT_GT(m.TriangleCount(), 500u);
  EXPECT_EQ(r.views, 24);
  // Every vertex lies outside the sphere (less a voxel: the 0.5 level of the smoothed
  // occupancy) and within the hull of 24 silhouettes (a few voxels out).
  for (const Vec3f& v : m.positions) {
    const float d = (v - kCentre).norm();
    ASSERT_GT(d, kRadius - 1.0f * float(r.voxel)) << v.transpose();
    ASSERT_LT(d, kRadius * 1.25f) << v.transpose();
  }
  // Closed and consistently oriented: every directed edge appears once and its reverse once.
  std::map<std::pair<uint32_t, uint32_t>, int> edges;
  for (size_t t = 0; t < m.TriangleCount(); ++t)
    for (int e = 0; e < 3; ++e) ++edges[{m.indices[3 * t + size_t(e)], m.indices[3 * t + size_t((e + 1) % 3)]}];
  for (const auto& [e, n] : edges) {
    ASSERT_EQ(n, 1) << "edge " << e.first << "-" << e.second;
    ASSERT_EQ(edges.count({e.second, e.first}), 1u) << "edge " << e.first << "-" << e.second << " has no twin";
  }
  // Facing outwards: a positive volume (divergence theorem), near the sphere's.
  double volume = 0;
  for (size_t t = 0; t < m.TriangleCount(); ++t) {
    const Vec3d a = m.positions[m.indices[3 * t]].cast<double>(), b = m.positions[m.indices[3 * t + 1]].cast<double>(),
                c = m.positions[m.indices[3 * t + 2]].cast<double>();
    volume += a.dot(b.cross(c)) / 6;
  }
  const double sphere = 4.0 / 3.0 * kPi * std::pow(double(kRadius), 3);
  EXPECT_GT(volume, sphere);
  EXPECT_LT(volume, 1.6 * sphere);
  // Decimated to a budget, the object keeps its name.
  p.faces = 2000;
  const VisualHullResult d = VisualHullFromMasks(SphereSet(), p);
  EXPECT_LE(d.scene.objects[0].mesh.TriangleCount(), 2100u);
  EXPECT_EQ(d.scene.objects[0].path, "object");
}

TEST(VisualHull, BadInputIsRefused) {
  Dataset d = SphereSet();
  VisualHullParams p;
  p.resolution = 32;
  // A frame without mask, IDs or alpha (the captures' colour images are RGB).
  d.frames[3].objectIdPath.clear();
  EXPECT_NE(test::ErrorOf([&] { VisualHullFromMasks(d, p); }).find("has no mask, object IDs or alpha channel"),
            std::string::npos);
  p.resolution = 4;
  EXPECT_NE(test::ErrorOf([&] { VisualHullFromMasks(SphereSet(), p); }).find("--resolution 4"), std::string::npos);
  p = VisualHullParams();
  p.tolerance = 0.7;
  EXPECT_NE(test::ErrorOf([&] { VisualHullFromMasks(SphereSet(), p); }).find("--tolerance 0.7"), std::string::npos);
}

}  // namespace
}  // namespace smoe
