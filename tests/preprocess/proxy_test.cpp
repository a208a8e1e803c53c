#include "smoe/preprocess/proxy.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/scene/mesh_gen.h"
#include "test_util.h"

namespace smoe {
namespace {
using test::ErrorOf;

// 2 * 64 * 31 = 3968 triangles, with a uv seam whose duplicates differ by ~1e-16 (sin(2 pi)).
TriangleMesh TestSphere(float radius = 1.f) { return MakeUvSphere(radius, 64, 32); }
// 960 triangles, for tests that need a curved closed surface but not a particular size.
TriangleMesh SmallSphere() { return MakeUvSphere(1.f, 32, 16); }

Scene OneObjectScene(const std::string& path, TriangleMesh mesh) {
  Scene s;
  s.objects.push_back(Object{path, 0, std::move(mesh)});
  return s;
}

// Groups vertices whose positions agree within tol (what the proxy welds).
std::vector<int> PositionGroups(const std::vector<Vec3f>& p, float tol) {
  std::vector<int> group(p.size(), -1);
  int n = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    if (group[i] >= 0) continue;
    group[i] = n;
    for (size_t j = i + 1; j < p.size(); ++j)
      if (group[j] < 0 && (p[j] - p[i]).norm() <= tol) group[j] = n;
    ++n;
  }
  return group;
}

// Every edge of the welded mesh is shared by exactly two faces with opposite directions.
bool IsClosedManifold(const TriangleMesh& m) {
  const std::vector<int> g = PositionGroups(m.positions, 1e-5f);
  std::map<std::pair<int, int>, int> directed;
  for (size_t t = 0; t < m.TriangleCount(); ++t)
    for (int i = 0; i < 3; ++i) {
      const int a = g[m.indices[3 * t + i]], b = g[m.indices[3 * t + (i + 1) % 3]];
      if (a == b) return false;
      if (++directed[{a, b}] > 1) return false;
    }
  for (const auto& [e, n] : directed)
    if (directed.count({e.second, e.first}) == 0) return false;
  return true;
}

double BoxVolume(const TriangleMesh& box) {
  // Signed volume by the divergence theorem; positive for outward winding.
  double v = 0;
  for (size_t t = 0; t < box.TriangleCount(); ++t) {
    const Vec3d a = box.positions[box.indices[3 * t]].cast<double>();
    const Vec3d b = box.positions[box.indices[3 * t + 1]].cast<double>();
    const Vec3d c = box.positions[box.indices[3 * t + 2]].cast<double>();
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

void ExpectInsideBox(const TriangleMesh& box, const std::vector<Vec3f>& points, double eps) {
  for (size_t t = 0; t < box.TriangleCount(); ++t) {
    const Vec3d a = box.positions[box.indices[3 * t]].cast<double>();
    const Vec3d b = box.positions[box.indices[3 * t + 1]].cast<double>();
    const Vec3d c = box.positions[box.indices[3 * t + 2]].cast<double>();
    const Vec3d n = (b - a).cross(c - a).normalized();
    for (const Vec3f& p : points) ASSERT_LE((p.cast<double>() - a).dot(n), eps) << "triangle " << t;
  }
}

}  // namespace

TEST(ProxyParams, ValidateNamesTheField) {
  ProxyParams p;
  EXPECT_NO_THROW(p.Validate());
  p.ratio = 0;
  EXPECT_NE(ErrorOf([&] { p.Validate(); }).find("ratio"), std::string::npos);
  p.ratio = 1.5;
  EXPECT_NE(ErrorOf([&] { p.Validate(); }).find("1.5"), std::string::npos);
  p.ratio = std::nan("");
  EXPECT_THROW(p.Validate(), Error);
  p.ratio = 1;
  EXPECT_NO_THROW(p.Validate());
  p.noise = -0.1;
  EXPECT_NE(ErrorOf([&] { p.Validate(); }).find("noise"), std::string::npos);
  p.noise = INFINITY;
  EXPECT_THROW(p.Validate(), Error);
}

TEST(Proxy, TargetFaces) {
  EXPECT_EQ(ProxyTargetFaces(1000, 0.25), 250u);
  EXPECT_EQ(ProxyTargetFaces(1000, 0.001), kProxyMinFaces);
  EXPECT_EQ(ProxyTargetFaces(12, 0.05), 12u);  // Too small to decimate.
  EXPECT_EQ(ProxyTargetFaces(5, 0.05), 5u);
  EXPECT_EQ(ProxyTargetFaces(1000, 1.0), 1000u);
}

TEST(Proxy, KeepsPathsOrderAndMaterials) {
  Scene s;
  s.materials.resize(2);
  s.materials[1].name = "red";
  TriangleMesh box = MakeBox(Vec3f(1, 1, 1));
  SetMaterial(box, 1);
  s.objects.push_back(Object{"root/z_sphere", 3, MakeUvSphere(1.f, 16, 8)});
  s.objects.push_back(Object{"root/a_box", 1, box});
  s.objects.push_back(Object{"node7", 7, MakeUvSphere(0.5f, 16, 8)});
  for (bool boxes : {false, true}) {
    ProxyParams params;
    params.ratio = 0.1;
    params.boxes = boxes;
    const Scene p = MakeProxy(s, params);
    ASSERT_EQ(p.objects.size(), 3u);
    EXPECT_EQ(p.ObjectNames(), s.ObjectNames());
    EXPECT_EQ(p.objects[2].nodeIndex, 7);
    ASSERT_EQ(p.materials.size(), 2u);
    EXPECT_EQ(p.materials[1].name, "red");
    for (const Object& o : p.objects) {
      EXPECT_EQ(o.mesh.triangleMaterial.size(), o.mesh.TriangleCount()) << o.path;
      EXPECT_EQ(o.mesh.normals.size(), o.mesh.positions.size()) << o.path;
    }
    for (int32_t m : p.objects[1].mesh.triangleMaterial) EXPECT_EQ(m, 1);
  }
}

TEST(Proxy, RatioOneIsAnExactCopy) {
  const Scene s = OneObjectScene("ball", TestSphere());
  ProxyParams params;
  params.ratio = 1.0;
  const Scene p = MakeProxy(s, params);
  EXPECT_EQ(p.objects[0].mesh.positions, s.objects[0].mesh.positions);
  EXPECT_EQ(p.objects[0].mesh.indices, s.objects[0].mesh.indices);
  EXPECT_EQ(p.objects[0].mesh.uv0, s.objects[0].mesh.uv0);
}

TEST(Proxy, SmallObjectsStayAsTheyAre) {
  const Scene s = OneObjectScene("box", MakeBox(Vec3f(1, 2, 3)));
  ProxyParams params;
  params.ratio = 0.05;
  const Scene p = MakeProxy(s, params);
  EXPECT_EQ(p.objects[0].mesh.indices, s.objects[0].mesh.indices);
  EXPECT_EQ(p.objects[0].mesh.positions, s.objects[0].mesh.positions);
}

TEST(Proxy, FaceRatioAndClosenessOfDecimatedSphere) {
  const TriangleMesh sphere = TestSphere(1.f);
  const size_t before = sphere.TriangleCount();
  ASSERT_EQ(before, 3968u);
  double previous = 0.0;
  for (double ratio : {0.25, 0.05}) {
    ProxyParams params;
    params.ratio = ratio;
    const Scene p = MakeProxy(OneObjectScene("ball", sphere), params);
    const TriangleMesh& m = p.objects[0].mesh;
    const double expected = ratio * double(before);
    EXPECT_NEAR(double(m.TriangleCount()), expected, std::max(4.0, 0.1 * expected)) << "ratio " << ratio;
    // Welded at the seam and poles, decimated without cracks.
    EXPECT_TRUE(IsClosedManifold(m)) << "ratio " << ratio;
    const double h = HausdorffDistance(m, sphere, 4000, 1);
    EXPECT_GT(h, 0.0);
    EXPECT_LT(h, ratio > 0.1 ? 0.05 : 0.15) << "ratio " << ratio;
    EXPECT_GT(h, previous) << "coarser proxies are further away";
    previous = h;
    // Normals: unit and pointing outwards on a sphere about the origin.
    for (size_t v = 0; v < m.positions.size(); ++v) {
      EXPECT_NEAR(m.normals[v].norm(), 1.f, 1e-4f);
      EXPECT_GT(m.normals[v].dot(m.positions[v].normalized()), 0.9f) << v << " at " << m.positions[v].transpose() << " ratio " << ratio;
    }
  }
}

TEST(Proxy, DecimatedPlaneKeepsItsOutline) {
  // Planar faces decimate without error only if the boundary is constrained too: a free
  // boundary loses its corners at zero quadric cost.
  const TriangleMesh floor = MakePlane(4, 2, 16, 8);
  ProxyParams params;
  params.ratio = 0.05;
  const TriangleMesh m = MakeProxy(OneObjectScene("floor", floor), params).objects[0].mesh;
  EXPECT_LE(m.TriangleCount(), 16u);
  EXPECT_LT(HausdorffDistance(m, floor, 2000), 1e-5);
  // An open curved sheet keeps its outline close too.
  const TriangleMesh sheet = MakeCylindricalSheet(1.f, 2.f, 1.f, 32, 8);
  const TriangleMesh coarse = MakeProxy(OneObjectScene("sheet", sheet), params).objects[0].mesh;
  EXPECT_LT(HausdorffDistance(coarse, sheet, 2000), 0.05);
}

TEST(Proxy, DecimationKeepsTextureCoordinatesPerCorner) {
  const TriangleMesh sphere = SmallSphere();
  ProxyParams params;
  params.ratio = 0.25;
  const TriangleMesh m = MakeProxy(OneObjectScene("ball", sphere), params).objects[0].mesh;
  ASSERT_EQ(m.uv0.size(), m.positions.size());
  // Every output vertex carries a uv that an input vertex at that position had.
  for (size_t v = 0; v < m.positions.size(); ++v) {
    bool found = false;
    for (size_t i = 0; i < sphere.positions.size() && !found; ++i)
      found = (sphere.positions[i] - m.positions[v]).norm() < 1e-5f && sphere.uv0[i] == m.uv0[v];
    EXPECT_TRUE(found) << "vertex " << v;
  }
  // No triangle wraps across the seam (its u would span almost [0, 1]); the polar caps, where
  // every direction of u meets at one point, are left out.
  size_t checked = 0;
  for (size_t t = 0; t < m.TriangleCount(); ++t) {
    float uMin = 1e9f, uMax = -1e9f, yMax = 0.f;
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = m.indices[3 * t + k];
      uMin = std::min(uMin, m.uv0[v].x());
      uMax = std::max(uMax, m.uv0[v].x());
      yMax = std::max(yMax, std::abs(m.positions[v].y()));
    }
    if (yMax > 0.9f) continue;
    ++checked;
    EXPECT_LT(uMax - uMin, 0.5f) << "triangle " << t;
  }
  EXPECT_GT(checked, m.TriangleCount() / 2);
}

TEST(Proxy, DecimationKeepsPerFaceMaterials) {
  TriangleMesh sphere = SmallSphere();
  for (size_t t = 0; t < sphere.TriangleCount(); ++t)
    sphere.triangleMaterial[t] = sphere.positions[sphere.indices[3 * t]].y() > 0 ? 0 : 1;
  Scene s = OneObjectScene("ball", sphere);
  s.materials.resize(2);
  ProxyParams params;
  params.ratio = 0.1;
  const TriangleMesh m = MakeProxy(s, params).objects[0].mesh;
  std::set<int32_t> used(m.triangleMaterial.begin(), m.triangleMaterial.end());
  EXPECT_EQ(used, (std::set<int32_t>{0, 1}));
}

TEST(Proxy, DecimationIsDeterministicAndThreadIndependent) {
  Scene s = OneObjectScene("a", MakeUvSphere(1.f, 32, 16));
  s.objects.push_back(Object{"b", 1, MakeTorus(1.f, 0.3f, 24, 12)});
  ProxyParams params;
  params.ratio = 0.2;
  params.noise = 0.01;
  params.seed = 5;
  const Scene p1 = MakeProxy(s, params);
  Scene p2;
  {
    ThreadLimit one(1);
    p2 = MakeProxy(s, params);
  }
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(p1.objects[i].mesh.positions, p2.objects[i].mesh.positions);
    EXPECT_EQ(p1.objects[i].mesh.indices, p2.objects[i].mesh.indices);
  }
}

TEST(Proxy, NonManifoldInputDoesNotCrash) {
  TriangleMesh m = SmallSphere();
  // A fin: three extra triangles on one existing edge make it non-manifold; plus a triangle
  // welded to nothing (repeated vertex) and one with opposite winding sharing an edge.
  const uint32_t a = m.indices[0], b = m.indices[1];
  for (int k = 0; k < 3; ++k) {
    m.positions.push_back(Vec3f(2.f + k, 2.f, 0.f));
    m.normals.push_back(Vec3f(0, 0, 1));
    m.uv0.push_back(Vec2f(0, 0));
    m.indices.insert(m.indices.end(), {a, b, uint32_t(m.positions.size() - 1)});
    m.triangleMaterial.push_back(-1);
  }
  m.indices.insert(m.indices.end(), {a, a, b});
  m.triangleMaterial.push_back(-1);
  ProxyParams params;
  params.ratio = 0.1;
  const TriangleMesh out = MakeProxy(OneObjectScene("fin", m), params).objects[0].mesh;
  EXPECT_GT(out.TriangleCount(), kProxyMinFaces);
  EXPECT_LT(out.TriangleCount(), m.TriangleCount() / 4);
  for (const Vec3f& p : out.positions) EXPECT_TRUE(p.allFinite());
}

TEST(Proxy, MalformedMeshNamesTheObject) {
  TriangleMesh m = MakeBox(Vec3f(1, 1, 1));
  m.indices[5] = 999;
  Scene s = OneObjectScene("shelf/bad", m);
  s.sourcePath = "scene.glb";
  const std::string msg = ErrorOf([&] { MakeProxy(s, ProxyParams{}); });
  EXPECT_NE(msg.find("shelf/bad"), std::string::npos) << msg;
  EXPECT_NE(msg.find("scene.glb"), std::string::npos) << msg;
  EXPECT_NE(msg.find("999"), std::string::npos) << msg;
  m = MakeBox(Vec3f(1, 1, 1));
  m.positions[2].x() = NAN;
  EXPECT_NE(ErrorOf([&] { MakeProxy(OneObjectScene("nan", m), ProxyParams{}); }).find("nan"), std::string::npos);
}

TEST(Proxy, NoiseHasTheRequestedSigmaAlongNormalsWithoutCracks) {
  const TriangleMesh sphere = TestSphere(1.f);
  const Scene s = OneObjectScene("ball", sphere);
  const double diagonal = s.Bounds().Diagonal();
  ProxyParams params;
  params.ratio = 1.0;
  params.noise = 0.01;
  params.seed = 42;
  const TriangleMesh m = MakeProxy(s, params).objects[0].mesh;
  ASSERT_EQ(m.positions.size(), sphere.positions.size());
  const std::vector<int> groups = PositionGroups(sphere.positions, 1e-5f);
  std::map<int, Vec3f> moved;
  double sum2 = 0;
  int n = 0;
  for (size_t v = 0; v < sphere.positions.size(); ++v) {
    auto [it, inserted] = moved.emplace(groups[v], m.positions[v]);
    if (!inserted) {
      EXPECT_EQ(it->second, m.positions[v]) << "vertex " << v << " cracked away from its twin";
      continue;
    }
    const Vec3d d = (m.positions[v] - sphere.positions[v]).cast<double>();
    // Along the (radial) normal.
    EXPECT_LT(d.cross(sphere.positions[v].cast<double>().normalized()).norm(), 1e-6 + 0.02 * d.norm());
    sum2 += d.squaredNorm();
    ++n;
  }
  const double rms = std::sqrt(sum2 / n);
  EXPECT_NEAR(rms, 0.01 * diagonal, 0.1 * 0.01 * diagonal);

  const TriangleMesh again = MakeProxy(s, params).objects[0].mesh;
  EXPECT_EQ(again.positions, m.positions);
  params.seed = 43;
  const TriangleMesh other = MakeProxy(s, params).objects[0].mesh;
  EXPECT_NE(other.positions, m.positions);
}

TEST(Proxy, NoiseOnDecimatedMeshStaysClosed) {
  ProxyParams params;
  params.ratio = 0.25;
  params.noise = 0.005;
  const TriangleMesh m = MakeProxy(OneObjectScene("ball", SmallSphere()), params).objects[0].mesh;
  EXPECT_TRUE(IsClosedManifold(m));
}

TEST(Proxy, BoxesContainTheObjectsWithOutwardWinding) {
  Scene s = OneObjectScene("ball", TestSphere(0.7f));
  TriangleMesh torus = MakeTorus(1.f, 0.25f, 32, 12);
  TransformMesh(torus, TranslationMatrix(Vec3d(3, 0, 0)) * RotationMatrix(Vec3d(1, 1, 0), 0.6));
  s.objects.push_back(Object{"torus", 1, torus});
  ProxyParams params;
  params.boxes = true;
  const Scene p = MakeProxy(s, params);
  for (size_t i = 0; i < 2; ++i) {
    const TriangleMesh& box = p.objects[i].mesh;
    ASSERT_EQ(box.TriangleCount(), 12u);
    EXPECT_GT(BoxVolume(box), 0.0);
    ExpectInsideBox(box, s.objects[i].mesh.positions, 1e-5);
    // Per-face normals agree with the winding.
    for (size_t t = 0; t < 12; ++t) {
      const Vec3f a = box.positions[box.indices[3 * t]], b = box.positions[box.indices[3 * t + 1]],
                  c = box.positions[box.indices[3 * t + 2]];
      const Vec3f n = (b - a).cross(c - a).normalized();
      for (int k = 0; k < 3; ++k) EXPECT_GT(box.normals[box.indices[3 * t + k]].dot(n), 0.999f);
    }
  }
  // The sphere's box is the cube around it (a little smaller where the facets allow).
  EXPECT_NEAR(BoxVolume(p.objects[0].mesh), std::pow(1.4, 3), 0.01 * std::pow(1.4, 3));
  // The tilted torus gets a tight oriented box (2.5 x 2.5 x 0.5), far below its axis-aligned box.
  EXPECT_NEAR(BoxVolume(p.objects[1].mesh), 2.5 * 2.5 * 0.5, 0.05 * 2.5 * 2.5 * 0.5);
}

TEST(Proxy, BoxOfAnAxisAlignedBoxIsItself) {
  TriangleMesh box = MakeBox(Vec3f(2, 1, 0.5f), 3);
  TransformMesh(box, TranslationMatrix(Vec3d(1, -2, 5)));
  ProxyParams params;
  params.boxes = true;
  const TriangleMesh out = MakeProxy(OneObjectScene("box", box), params).objects[0].mesh;
  Bounds3f in, got;
  for (const Vec3f& p : box.positions) in.Extend(p);
  for (const Vec3f& p : out.positions) got.Extend(p);
  EXPECT_LT((in.min - got.min).norm(), 1e-5f);
  EXPECT_LT((in.max - got.max).norm(), 1e-5f);
  EXPECT_NEAR(BoxVolume(out), 1.0, 1e-5);
  for (const Vec3f& p : out.positions)
    for (int k = 0; k < 3; ++k)
      EXPECT_TRUE(std::abs(p[k] - in.min[k]) < 1e-5f || std::abs(p[k] - in.max[k]) < 1e-5f);
}

TEST(Proxy, RotatedBoxesAreRecoveredAsOriented) {
  for (const Vec3f& size : {Vec3f(2, 1, 0.5f), Vec3f(1, 1, 1)}) {  // The cube has an isotropic covariance.
    TriangleMesh box = MakeBox(size, 2);
    TransformMesh(box, TranslationMatrix(Vec3d(0.3, 0.2, -1)) * RotationMatrix(Vec3d(1, 2, 3), 0.7));
    ProxyParams params;
    params.boxes = true;
    const TriangleMesh out = MakeProxy(OneObjectScene("box", box), params).objects[0].mesh;
    const double volume = double(size.x()) * size.y() * size.z();
    EXPECT_NEAR(BoxVolume(out), volume, 1e-3 * volume) << size.transpose();
    ExpectInsideBox(out, box.positions, 1e-5);
  }
}

TEST(Proxy, DegenerateObjectsGetThinFiniteBoxes) {
  Scene s = OneObjectScene("floor", MakePlane(4, 2, 3, 3));
  TriangleMesh point;
  point.positions.assign(3, Vec3f(1, 1, 1));
  point.normals.assign(3, Vec3f(0, 1, 0));
  point.indices = {0, 1, 2};
  point.triangleMaterial = {-1};
  s.objects.push_back(Object{"dot", 1, point});
  ProxyParams params;
  params.boxes = true;
  params.noise = 0.0;
  const Scene p = MakeProxy(s, params);
  const double diagonal = s.Bounds().Diagonal();
  for (const Object& o : p.objects) {
    ASSERT_EQ(o.mesh.TriangleCount(), 12u) << o.path;
    for (const Vec3f& q : o.mesh.positions) EXPECT_TRUE(q.allFinite()) << o.path;
    for (const Vec3f& n : o.mesh.normals) EXPECT_NEAR(n.norm(), 1.f, 1e-5f) << o.path;
    EXPECT_GT(BoxVolume(o.mesh), 0.0) << o.path;
    ExpectInsideBox(o.mesh, s.objects[size_t(&o - &p.objects[0])].mesh.positions, 1e-5);
  }
  EXPECT_NEAR(BoxVolume(p.objects[0].mesh), 8.0 * 1e-4 * diagonal, 1e-3 * 8.0 * 1e-4 * diagonal);
}

TEST(Proxy, NoisyBoxesStayClosed) {
  ProxyParams params;
  params.boxes = true;
  params.noise = 0.02;
  const TriangleMesh m = MakeProxy(OneObjectScene("ball", SmallSphere()), params).objects[0].mesh;
  ASSERT_EQ(m.TriangleCount(), 12u);
  EXPECT_TRUE(IsClosedManifold(m));
}

TEST(Hausdorff, ZeroForIdenticalMeshes) {
  const TriangleMesh sphere = SmallSphere();
  EXPECT_LT(HausdorffDistance(sphere, sphere, 2000), 1e-6);
}

TEST(Hausdorff, ParallelSquaresAtDistanceD) {
  TriangleMesh a = MakePlane(1, 1, 1, 1), b = MakePlane(1, 1, 4, 4);
  const double d = 0.3;
  TransformMesh(b, TranslationMatrix(Vec3d(0, d, 0)));
  EXPECT_NEAR(HausdorffDistance(a, b, 2000), d, 1e-6);
  // Shifted sideways by 0.5 in the same plane: the far edge is 0.5 away.
  TriangleMesh c = MakePlane(1, 1, 1, 1);
  TransformMesh(c, TranslationMatrix(Vec3d(0.5, 0, 0)));
  EXPECT_NEAR(HausdorffDistance(a, c, 2000), 0.5, 1e-6);
}

TEST(Hausdorff, SymmetricAndDeterministic) {
  const TriangleMesh sphere = MakeUvSphere(1.f, 32, 16);
  ProxyParams params;
  params.ratio = 0.1;
  const TriangleMesh coarse = MakeProxy(OneObjectScene("ball", sphere), params).objects[0].mesh;
  const double ab = HausdorffDistance(sphere, coarse, 1000, 9);
  EXPECT_GT(ab, 0.0);
  EXPECT_EQ(ab, HausdorffDistance(coarse, sphere, 1000, 9));
  EXPECT_EQ(ab, HausdorffDistance(sphere, coarse, 1000, 9));
  // A sphere against a point-like mesh at its centre: the radius.
  TriangleMesh tiny = MakeIcosphere(1e-4f, 0);
  EXPECT_NEAR(HausdorffDistance(sphere, tiny, 1000), 1.0, 1e-3);
}

TEST(Hausdorff, TranslatedSphereIsTheOffset) {
  // Two unit spheres whose centres are t apart are |t| apart (the point opposite to t).
  const TriangleMesh a = TestSphere();
  TriangleMesh b = a;
  TransformMesh(b, TranslationMatrix(Vec3d(0.06, 0.08, 0)));
  EXPECT_NEAR(HausdorffDistance(a, b, 4000), 0.1, 0.005);
}

TEST(Hausdorff, EmptyMeshes) {
  const TriangleMesh empty;
  EXPECT_EQ(HausdorffDistance(empty, empty), 0.0);
  EXPECT_TRUE(std::isinf(HausdorffDistance(empty, TestSphere(), 100)));
  EXPECT_THROW(HausdorffDistance(empty, empty, -1), Error);
}

TEST(Hausdorff, ObjectsMatchedByPath) {
  Scene original;
  original.objects.push_back(Object{"a", 0, SmallSphere()});
  original.objects.push_back(Object{"b", 1, MakeBox(Vec3f(1, 1, 1))});
  Scene proxy;
  TriangleMesh shifted = MakeBox(Vec3f(1, 1, 1));
  TransformMesh(shifted, TranslationMatrix(Vec3d(0, 0.25, 0)));
  proxy.objects.push_back(Object{"b", 0, shifted});
  proxy.objects.push_back(Object{"a", 1, SmallSphere()});
  proxy.objects.push_back(Object{"missing", 2, SmallSphere()});
  const std::vector<double> h = ObjectHausdorff(proxy, original, 2000);
  ASSERT_EQ(h.size(), 3u);
  EXPECT_NEAR(h[0], 0.25, 1e-6);
  EXPECT_LT(h[1], 1e-6);
  EXPECT_TRUE(std::isnan(h[2]));
}

}  // namespace smoe
