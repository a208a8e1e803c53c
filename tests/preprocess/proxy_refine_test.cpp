// Photo-consistent proxy refinement (src/preprocess/proxy_refine.cpp): a proxy 8 % too large
// around a textured sphere moves onto the sphere, an untextured one stays where the proxy is,
// the result is the same for any thread count, and bad parameters are refused.
#include "smoe/preprocess/proxy_refine.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>

#include "smoe/capture/capture.h"
#include "smoe/capture/rig.h"
#include "smoe/core/parallel.h"
#include "smoe/core/rng.h"
#include "smoe/scene/mesh_gen.h"
#include "test_util.h"

namespace smoe {
namespace {

constexpr float kRadius = 0.5f;

// A matte sphere with a random grey texture (textured = true) or a flat emitting one, 48 inward views.
Dataset SphereSet(bool textured, const std::string& dir) {
  Scene s;
  Material m;
  m.name = "matte";
  m.metallicFactor = 0.f;
  m.roughnessFactor = 1.f;
  if (textured) {
    Texture t;
    t.name = "noise";
    t.width = 48, t.height = 24;
    Rng rng(7);
    for (int i = 0; i < t.width * t.height; ++i) {
      const uint8_t g = uint8_t(40 + 200 * rng.Uniform());
      t.rgba.insert(t.rgba.end(), {g, g, g, 255});
    }
    s.textures = {t};
    m.baseColorTexture = 0;
  } else {
    // Flat: emission only, the same colour from everywhere (shading would be texture too).
    m.baseColorFactor = Vec4f(0, 0, 0, 1);
    m.emissiveFactor = Vec3f(0.5f, 0.5f, 0.5f);
  }
  s.materials = {m};
  Object o;
  o.path = "ball";
  o.mesh = MakeUvSphere(kRadius, 48, 24);
  SetMaterial(o.mesh, 0);
  s.objects = {o};
  return test::CaptureInward(s, 48, 1.6, 96, dir, 4);
}

Scene Coarse(float radius) {
  Scene s;
  s.materials.resize(1);
  Object o;
  o.path = "ball";
  o.mesh = MakeUvSphere(radius, 24, 12);
  SetMaterial(o.mesh, 0);
  s.objects = {o};
  return s;
}

// Distances of the vertices from the sphere's centre, sorted.
std::vector<float> Radii(const TriangleMesh& m) {
  std::vector<float> r;
  for (const Vec3f& v : m.positions) r.push_back(v.norm());
  std::sort(r.begin(), r.end());
  return r;
}

TEST(ProxyRefine, TexturedSurfacePullsTheProxyOntoIt) {
  const Dataset ds = SphereSet(true, test::TempDir() + "/textured");
  ProxyRefineParams p;
  p.band = 0.1;
  p.resolution = 96;
  p.faces = 3000;
  const Scene coarse = Coarse(kRadius * 1.08f);  // 0.04 too far out
  const ProxyRefineResult r = RefineProxy(coarse, ds, p);
  ASSERT_EQ(r.scene.objects.size(), 1u);
  EXPECT_EQ(r.scene.objects[0].path, "ball");
  EXPECT_LE(r.scene.objects[0].mesh.TriangleCount(), 3300u);
  EXPECT_GT(r.scene.objects[0].mesh.TriangleCount(), 500u);
  const ProxyRefineObject& o = r.objects[0];
  EXPECT_GT(double(o.refinedPixels), 0.5 * double(o.pixels)) << o.refinedPixels << " of " << o.pixels;
  EXPECT_NEAR(o.meanShift, 0.04, 0.015);
  const std::vector<float> radii = Radii(r.scene.objects[0].mesh);
  const float median = radii[radii.size() / 2];
  EXPECT_NEAR(median, kRadius, 0.01f);
  // Nine in ten vertices within 0.02 of the sphere (the coarse proxy: all at 0.04).
  size_t close = 0;
  for (float x : radii) close += std::abs(x - kRadius) < 0.02f;
  EXPECT_GT(double(close), 0.9 * double(radii.size())) << close << " of " << radii.size();

  // Byte-identical for one thread and for all.
  ProxyRefineResult one;
  {
    const ThreadLimit limit(1);
    one = RefineProxy(coarse, ds, p);
  }
  EXPECT_EQ(one.scene.objects[0].mesh.positions, r.scene.objects[0].mesh.positions);
  EXPECT_EQ(one.scene.objects[0].mesh.indices, r.scene.objects[0].mesh.indices);
}

TEST(ProxyRefine, UntexturedSurfaceKeepsTheProxy) {
  const Dataset ds = SphereSet(false, test::TempDir() + "/plain");
  ProxyRefineParams p;
  p.band = 0.1;
  p.resolution = 96;
  p.faces = 3000;
  const float coarseRadius = kRadius * 1.08f;
  const ProxyRefineResult r = RefineProxy(Coarse(coarseRadius), ds, p);
  EXPECT_LT(double(r.objects[0].refinedPixels), 0.05 * double(r.objects[0].pixels));
  const std::vector<float> radii = Radii(r.scene.objects[0].mesh);
  // The coarse sphere's faces are chords: its surface lies between 0.99 and 1 of its radius.
  EXPECT_NEAR(radii[radii.size() / 2], 0.995f * coarseRadius, 0.01f);
}

TEST(ProxyRefine, BadInputIsRefused) {
  const Dataset ds = SphereSet(false, test::TempDir() + "/bad");
  const Scene coarse = Coarse(kRadius);
  const auto error = [&](const ProxyRefineParams& p) { return test::ErrorOf([&] { RefineProxy(coarse, ds, p); }); };
  ProxyRefineParams p;
  p.steps = 2;
  EXPECT_NE(error(p).find("--steps 2"), std::string::npos);
  p = ProxyRefineParams();
  p.band = -1;
  EXPECT_NE(error(p).find("--band -1"), std::string::npos);
  p = ProxyRefineParams();
  p.resolution = 8;
  EXPECT_NE(error(p).find("--resolution 8"), std::string::npos);
  p = ProxyRefineParams();
  p.split = "test";  // the rig has no held-out views
  EXPECT_NE(error(p).find("needs at least 2"), std::string::npos);
  EXPECT_NE(test::ErrorOf([&] { RefineProxy(Scene(), ds, ProxyRefineParams()); }).find("no triangles"), std::string::npos);
}

}  // namespace
}  // namespace smoe
