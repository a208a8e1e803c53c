#include "smoe/scene/raycast.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "smoe/core/error.h"

namespace smoe {
namespace {

// Square [x0,x1] x [y0,y1] in the plane z = z0, facing +Z; uv = ((x - x0) / w, (y1 - y) / h)
// (image convention), uv1 = 2 * uv.
TriangleMesh Quad(float x0, float x1, float y0, float y1, float z0) {
  TriangleMesh m;
  m.positions = {{x0, y0, z0}, {x1, y0, z0}, {x1, y1, z0}, {x0, y1, z0}};
  m.normals.assign(4, Vec3f(0, 0, 1));
  m.uv0 = {{0, 1}, {1, 1}, {1, 0}, {0, 0}};
  for (const Vec2f& t : m.uv0) m.uv1.push_back(2.f * t);
  m.indices = {0, 1, 2, 0, 2, 3};
  m.triangleMaterial = {-1, -1};
  return m;
}

// UV sphere of radius r about c with radial normals.
TriangleMesh Sphere(const Vec3f& c, float r, int nSeg, int nRing) {
  TriangleMesh m;
  for (int i = 0; i <= nRing; ++i) {
    const double theta = kPi * i / nRing;
    for (int j = 0; j <= nSeg; ++j) {
      const double phi = 2 * kPi * j / nSeg;
      const Vec3f n(float(std::sin(theta) * std::cos(phi)), float(std::cos(theta)), float(-std::sin(theta) * std::sin(phi)));
      m.positions.push_back(c + r * n);
      m.normals.push_back(n);
    }
  }
  auto idx = [&](int i, int j) { return uint32_t(i * (nSeg + 1) + j); };
  for (int i = 0; i < nRing; ++i)
    for (int j = 0; j < nSeg; ++j) {
      if (i > 0) m.indices.insert(m.indices.end(), {idx(i, j), idx(i + 1, j), idx(i, j + 1)});
      if (i < nRing - 1) m.indices.insert(m.indices.end(), {idx(i, j + 1), idx(i + 1, j), idx(i + 1, j + 1)});
    }
  m.triangleMaterial.assign(m.TriangleCount(), -1);
  return m;
}

Scene OneObject(TriangleMesh mesh) {
  Scene s;
  s.objects.push_back({"obj", 0, std::move(mesh)});
  return s;
}

void ExpectNear(const Vec3f& a, const Vec3f& b, float tol) {
  EXPECT_NEAR((a - b).norm(), 0.f, tol) << "got (" << a.transpose() << ") expected (" << b.transpose() << ")";
}

TEST(RayCast, PlaneHitAtAnalyticDistanceAndNormal) {
  const Scene scene = OneObject(Quad(-1, 1, -1, 1, 0));
  const RayCaster caster(scene);
  auto hit = caster.Intersect({Vec3d(0.3, -0.2, 5), Vec3d(0, 0, -1)});
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->distance, 5.f, 1e-5f);
  ExpectNear(hit->position, Vec3f(0.3f, -0.2f, 0.f), 1e-5f);
  ExpectNear(hit->geometricNormal, Vec3f(0, 0, 1), 1e-6f);
  ExpectNear(hit->shadingNormal, Vec3f(0, 0, 1), 1e-6f);
  EXPECT_EQ(hit->objectId, 0);
  EXPECT_EQ(hit->material, -1);

  // From behind: both normals flip to face the ray.
  hit = caster.Intersect({Vec3d(0.5, 0.5, -3), Vec3d(0, 0, 1)});
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->distance, 3.f, 1e-5f);
  ExpectNear(hit->geometricNormal, Vec3f(0, 0, -1), 1e-6f);
  ExpectNear(hit->shadingNormal, Vec3f(0, 0, -1), 1e-6f);

  // Oblique: distance = height / cos.
  const Vec3d dir = Vec3d(1, 0, -1).normalized();
  hit = caster.Intersect({Vec3d(-0.5, 0, 1), dir});
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->distance, float(std::sqrt(2.0)), 1e-5f);
  ExpectNear(hit->position, Vec3f(0.5f, 0, 0), 1e-5f);

  // Misses: beside the quad, pointing away, and outside (tMin, tMax).
  EXPECT_FALSE(caster.Intersect({Vec3d(1.5, 0, 5), Vec3d(0, 0, -1)}));
  EXPECT_FALSE(caster.Intersect({Vec3d(0, 0, 5), Vec3d(0, 0, 1)}));
  EXPECT_FALSE(caster.Intersect({Vec3d(0, 0, 5), Vec3d(0, 0, -1)}, 0.f, 4.9f));
  EXPECT_FALSE(caster.Intersect({Vec3d(0, 0, 5), Vec3d(0, 0, -1)}, 5.1f));
  EXPECT_TRUE(caster.Intersect({Vec3d(0, 0, 5), Vec3d(0, 0, -1)}, 4.9f, 5.1f));
}

TEST(RayCast, InterpolatesUvAndBarycentrics) {
  const Scene scene = OneObject(Quad(-1, 1, -1, 1, 0));
  const RayCaster caster(scene);
  for (const Vec2f& p : {Vec2f(0.3f, -0.2f), Vec2f(-0.7f, 0.6f), Vec2f(0.9f, 0.95f)}) {
    const auto hit = caster.Intersect({Vec3d(p.x(), p.y(), 2), Vec3d(0, 0, -1)});
    ASSERT_TRUE(hit);
    const Vec2f uv((p.x() + 1) / 2, (1 - p.y()) / 2);
    EXPECT_NEAR(hit->uv.x(), uv.x(), 1e-5f);
    EXPECT_NEAR(hit->uv.y(), uv.y(), 1e-5f);
    EXPECT_NEAR(hit->uv1.x(), 2 * uv.x(), 1e-5f);
    EXPECT_NEAR(hit->uv1.y(), 2 * uv.y(), 1e-5f);
    // The barycentrics reproduce the hit point from the triangle's vertices.
    const TriangleMesh& m = scene.objects[0].mesh;
    const uint32_t* t = &m.indices[size_t(hit->triangle) * 3];
    const float u = hit->barycentric.x(), v = hit->barycentric.y();
    ExpectNear((1 - u - v) * m.positions[t[0]] + u * m.positions[t[1]] + v * m.positions[t[2]], hit->position, 1e-5f);
  }
}

TEST(RayCast, SphereHitsMatchAnalyticSphere) {
  const float r = 1.f;
  const Scene scene = OneObject(Sphere(Vec3f::Zero(), r, 96, 48));
  const RayCaster caster(scene);
  // Chord sag of the tessellation bounds the distance error; normals interpolate radially.
  const float sag = r * float(1 - std::cos(kPi / 48));
  for (const Vec3d& target : {Vec3d(0, 0, 0), Vec3d(0.3, 0.2, 0), Vec3d(-0.5, -0.4, 0.1)}) {
    const Vec3d origin(0.1, 0.05, 4);
    const Vec3d dir = (target - origin).normalized();
    const auto hit = caster.Intersect({origin, dir});
    ASSERT_TRUE(hit);
    // Analytic ray-sphere intersection: t = -b - sqrt(b^2 - c), b = o.d, c = o.o - r^2.
    const double b = origin.dot(dir), c = origin.squaredNorm() - r * r;
    const double t = -b - std::sqrt(b * b - c);
    EXPECT_NEAR(hit->distance, t, 2 * sag);
    const Vec3f analyticNormal = (origin + t * dir).normalized().cast<float>();
    ExpectNear(hit->shadingNormal, analyticNormal, 2e-3f);
    ExpectNear(hit->geometricNormal, analyticNormal, float(2 * kPi / 48));
    EXPECT_NEAR(hit->geometricNormal.norm(), 1.f, 1e-5f);
    EXPECT_NEAR(hit->shadingNormal.norm(), 1.f, 1e-5f);
    EXPECT_LT(hit->geometricNormal.dot(dir.cast<float>()), 0.f);
  }
  // From inside, the normals face inwards (against the ray).
  const auto hit = caster.Intersect({Vec3d(0, 0, 0), Vec3d(0, 0, 1)});
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->distance, r, 2 * sag);
  ExpectNear(hit->shadingNormal, Vec3f(0, 0, -1), 2e-3f);
}

TEST(RayCast, MapsGeometriesToObjectsSkippingEmptyOnes) {
  Scene scene;
  scene.materials.resize(3);
  TriangleMesh a = Quad(-3, -1, -1, 1, 0);
  a.triangleMaterial = {2, 2};
  TriangleMesh c = Quad(1, 3, -1, 1, 0);
  c.triangleMaterial = {0, 1};
  scene.objects.push_back({"left", 0, a});
  scene.objects.push_back({"empty", 1, TriangleMesh{}});
  scene.objects.push_back({"right", 2, c});
  scene.objects.push_back({"ball", 3, Sphere(Vec3f(0, 0, 0), 0.5f, 16, 8)});
  const RayCaster caster(scene);

  auto hitAt = [&](double x, double y) { return caster.Intersect({Vec3d(x, y, 5), Vec3d(0, 0, -1)}); };
  auto h = hitAt(-2, 0);
  ASSERT_TRUE(h);
  EXPECT_EQ(h->objectId, 0);
  EXPECT_EQ(h->material, 2);
  h = hitAt(2, 0.9);  // upper-left triangle of the right quad (0, 2, 3) is its second
  ASSERT_TRUE(h);
  EXPECT_EQ(h->objectId, 2);
  EXPECT_EQ(h->triangle, 1);
  EXPECT_EQ(h->material, 1);
  h = hitAt(2.9, -0.9);
  ASSERT_TRUE(h);
  EXPECT_EQ(h->objectId, 2);
  EXPECT_EQ(h->triangle, 0);
  EXPECT_EQ(h->material, 0);
  h = hitAt(0, 0);
  ASSERT_TRUE(h);
  EXPECT_EQ(h->objectId, 3);
  EXPECT_NEAR(h->distance, 4.5f, 0.01f);
  EXPECT_FALSE(hitAt(0, 0.8));
}

TEST(RayCast, OcclusionOfSegments) {
  const Scene scene = OneObject(Quad(-1, 1, -1, 1, 0));
  const RayCaster caster(scene);
  const Vec3d o(0, 0, 2), down(0, 0, -1);
  EXPECT_TRUE(caster.Occluded(o, down, 0.f, 1e30f));
  EXPECT_TRUE(caster.Occluded(o, down, 0.f, 2.5f));
  EXPECT_FALSE(caster.Occluded(o, down, 0.f, 1.5f));  // segment ends before the plane
  EXPECT_FALSE(caster.Occluded(o, down, 2.5f, 10.f)); // starts behind it
  EXPECT_FALSE(caster.Occluded(o, -down, 0.f, 1e30f));
  EXPECT_FALSE(caster.Occluded(Vec3d(5, 0, 2), down, 0.f, 1e30f));
}

// A floor and a ball in front of it: rays that hit either, and rays that miss.
Scene FloorAndBall() {
  Scene scene;
  scene.objects.push_back({"floor", 0, Quad(-3, 3, -3, 3, -1)});
  scene.objects.push_back({"ball", 1, Sphere(Vec3f(0.2f, 0, 0), 0.8f, 24, 12)});
  return scene;
}

// The pixel-centre rays of a w x h pinhole camera looking at FloorAndBall.
std::vector<Ray> PixelRays(int w, int h) {
  const Camera cam = LookAtCamera(Vec3d(0.5, 0.3, 4), Vec3d(0, 0, 0), Vec3d(0, 1, 0), 60 * kPi / 180, w, h);
  std::vector<Ray> rays;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) rays.push_back(*GenerateRay(cam, Vec2d(x + 0.5, y + 0.5)));
  return rays;
}

TEST(RayCast, CoherentMatchesSingleRays) {
  const Scene scene = FloorAndBall();
  const RayCaster caster(scene);
  std::vector<Ray> rays = PixelRays(20, 18);
  std::vector<std::optional<Hit>> hits;
  caster.IntersectCoherent(rays, hits);
  ASSERT_EQ(hits.size(), rays.size());
  int nHit = 0, nBall = 0;
  for (size_t i = 0; i < rays.size(); ++i) {
    const auto single = caster.Intersect(rays[i]);
    ASSERT_EQ(bool(single), bool(hits[i])) << "ray " << i;
    if (!single) continue;
    ++nHit;
    nBall += single->objectId == 1;
    EXPECT_EQ(single->objectId, hits[i]->objectId);
    EXPECT_EQ(single->triangle, hits[i]->triangle);
    EXPECT_NEAR(single->distance, hits[i]->distance, 1e-5f);
    ExpectNear(single->position, hits[i]->position, 1e-5f);
    ExpectNear(single->shadingNormal, hits[i]->shadingNormal, 1e-5f);
  }
  EXPECT_GT(nBall, 20);
  EXPECT_GT(nHit, nBall);
  // Sizes other than the stream length, and the empty batch.
  rays.resize(3);
  caster.IntersectCoherent(rays, hits);
  EXPECT_EQ(hits.size(), 3u);
  caster.IntersectCoherent({}, hits);
  EXPECT_TRUE(hits.empty());
}

// The lean query of reprojection finds the same objects and distances as the full hits.
TEST(RayCast, FromOriginMatchesSingleRays) {
  const Scene scene = FloorAndBall();
  const RayCaster caster(scene);
  const std::vector<Ray> rays = PixelRays(30, 24);
  const Vec3d origin = rays[0].origin;
  std::vector<Vec3d> dirs;
  for (const Ray& r : rays) dirs.push_back(r.direction);
  dirs.push_back(Vec3d(std::nan(""), 0, 1));  // invalid: a miss, not a crash
  std::vector<float> dist(dirs.size(), -7.f);
  std::vector<int> obj(dirs.size(), -7);
  caster.IntersectFromOrigin(origin, dirs.data(), dirs.size(), dist.data(), obj.data());
  int nHit = 0, nBall = 0;
  for (size_t i = 0; i + 1 < dirs.size(); ++i) {
    const auto single = caster.Intersect(Ray{origin, dirs[i]});
    ASSERT_EQ(single ? single->objectId : -1, obj[i]) << "ray " << i;
    if (!single) continue;
    ++nHit;
    nBall += obj[i] == 1;
    EXPECT_NEAR(single->distance, dist[i], 1e-5f);
  }
  EXPECT_EQ(obj.back(), -1);
  EXPECT_GT(nBall, 50);
  EXPECT_GT(nHit, nBall);
  caster.IntersectFromOrigin(origin, dirs.data(), 0, dist.data(), obj.data());  // empty batch
}

TEST(RayCast, DegenerateInputDoesNotCrash) {
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  TriangleMesh m = Quad(-1, 1, -1, 1, 0);
  // A triangle with a NaN vertex, one with an infinite vertex, and a zero-area one.
  m.positions.push_back({nan, 0, 0});
  m.positions.push_back({inf, 0, 0});
  m.positions.push_back({0.5f, 0.5f, 0.f});
  m.normals.resize(m.positions.size(), Vec3f(0, 0, 1));
  m.uv0.resize(m.positions.size(), Vec2f::Zero());
  m.uv1.resize(m.positions.size(), Vec2f::Zero());
  m.indices.insert(m.indices.end(), {4, 1, 2, 5, 1, 2, 6, 6, 6});
  m.triangleMaterial.resize(m.TriangleCount(), -1);
  const Scene scene = OneObject(m);
  const RayCaster caster(scene);
  const auto hit = caster.Intersect({Vec3d(0.3, -0.25, 1), Vec3d(0, 0, -1)});
  ASSERT_TRUE(hit);
  EXPECT_TRUE(hit->position.allFinite());
  EXPECT_NEAR(hit->distance, 1.f, 1e-5f);
  // Non-finite rays and empty intervals are misses, not errors.
  EXPECT_FALSE(caster.Intersect({Vec3d(nan, 0, 1), Vec3d(0, 0, -1)}));
  EXPECT_FALSE(caster.Intersect({Vec3d(0, 0, 1), Vec3d(0, 0, -1)}, 2.f, 1.f));
  EXPECT_FALSE(caster.Occluded(Vec3d(0, 0, 1), Vec3d(nan, 0, -1), 0.f, 1e30f));
  std::vector<std::optional<Hit>> hits;
  caster.IntersectCoherent({{Vec3d(0, 0, 1), Vec3d(0, 0, -1)}, {Vec3d(inf, 0, 1), Vec3d(0, 0, -1)}}, hits);
  ASSERT_EQ(hits.size(), 2u);
  EXPECT_TRUE(hits[0]);
  EXPECT_FALSE(hits[1]);

  // An empty scene is valid and never hit.
  const Scene empty;
  const RayCaster none(empty);
  EXPECT_FALSE(none.Intersect({Vec3d(0, 0, 1), Vec3d(0, 0, -1)}));
  EXPECT_FALSE(none.Occluded(Vec3d(0, 0, 1), Vec3d(0, 0, -1), 0.f, 1e30f));
}

TEST(RayCast, RejectsInconsistentMeshesNamingTheObject) {
  auto expectError = [](TriangleMesh m, const std::string& part) {
    Scene s;
    s.objects.push_back({"table/leg", 0, std::move(m)});
    try {
      RayCaster caster(s);
      FAIL() << "no error for " << part;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("table/leg"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  TriangleMesh m = Quad(-1, 1, -1, 1, 0);
  m.indices[4] = 7;
  expectError(m, "vertex 7");
  m = Quad(-1, 1, -1, 1, 0);
  m.indices.pop_back();
  expectError(m, "indices");
  m = Quad(-1, 1, -1, 1, 0);
  m.normals.pop_back();
  expectError(m, "normals");
  m = Quad(-1, 1, -1, 1, 0);
  m.uv0.pop_back();
  expectError(m, "TEXCOORD_0");
  m = Quad(-1, 1, -1, 1, 0);
  m.triangleMaterial = {0, -1};  // the scene has no materials
  expectError(m, "material 0");
}

}  // namespace
}  // namespace smoe
