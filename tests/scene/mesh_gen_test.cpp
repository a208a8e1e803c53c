#include "smoe/scene/mesh_gen.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <tuple>

#include "smoe/core/error.h"

namespace smoe {
namespace {

// Structural checks every generated mesh must pass.
void ExpectValid(const TriangleMesh& m) {
  ASSERT_EQ(m.indices.size() % 3, 0u);
  ASSERT_EQ(m.normals.size(), m.positions.size());
  ASSERT_EQ(m.triangleMaterial.size(), m.TriangleCount());
  if (!m.uv0.empty()) {
    ASSERT_EQ(m.uv0.size(), m.positions.size());
  }
  for (uint32_t i : m.indices) ASSERT_LT(i, m.positions.size());
  for (size_t v = 0; v < m.positions.size(); ++v) {
    ASSERT_TRUE(m.positions[v].allFinite());
    ASSERT_NEAR(m.normals[v].norm(), 1.f, 1e-5f) << "vertex " << v;
  }
}

Vec3d FaceNormal(const TriangleMesh& m, size_t t) {
  const Vec3d a = m.positions[m.indices[3 * t]].cast<double>(), b = m.positions[m.indices[3 * t + 1]].cast<double>(),
              c = m.positions[m.indices[3 * t + 2]].cast<double>();
  return (b - a).cross(c - a);
}

// Every triangle is non-degenerate and its winding faces the same side as its vertex normals.
void ExpectWindingMatchesNormals(const TriangleMesh& m) {
  for (size_t t = 0; t < m.TriangleCount(); ++t) {
    const Vec3d fn = FaceNormal(m, t);
    ASSERT_GT(fn.norm(), 1e-12) << "degenerate triangle " << t;
    for (int k = 0; k < 3; ++k)
      ASSERT_GT(fn.normalized().dot(m.normals[m.indices[3 * t + k]].cast<double>()), 0.0) << "triangle " << t;
  }
}

// Divergence theorem: V = 1/6 sum p0 . (p1 x p2) over outward-wound triangles of a closed mesh.
double SignedVolume(const TriangleMesh& m) {
  double v = 0;
  for (size_t t = 0; t < m.TriangleCount(); ++t) {
    const Vec3d a = m.positions[m.indices[3 * t]].cast<double>(), b = m.positions[m.indices[3 * t + 1]].cast<double>(),
                c = m.positions[m.indices[3 * t + 2]].cast<double>();
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

// Closed and consistently oriented once seam vertices are welded by position: every directed
// edge appears exactly once and its reverse exactly once.
void ExpectClosedManifold(const TriangleMesh& m) {
  std::map<std::tuple<long, long, long>, int> weld;
  std::vector<int> id(m.positions.size());
  for (size_t v = 0; v < m.positions.size(); ++v) {
    const Vec3f& p = m.positions[v];
    const auto key = std::make_tuple(std::lround(p.x() * 1e5), std::lround(p.y() * 1e5), std::lround(p.z() * 1e5));
    id[v] = weld.emplace(key, int(weld.size())).first->second;
  }
  std::map<std::pair<int, int>, int> edges;
  for (size_t t = 0; t < m.TriangleCount(); ++t)
    for (int k = 0; k < 3; ++k) ++edges[{id[m.indices[3 * t + k]], id[m.indices[3 * t + (k + 1) % 3]]}];
  for (const auto& [e, count] : edges) {
    ASSERT_EQ(count, 1) << "edge " << e.first << "-" << e.second;
    auto it = edges.find({e.second, e.first});
    ASSERT_TRUE(it != edges.end()) << "open edge " << e.first << "-" << e.second;
  }
}

TEST(MeshGen, UvSphereIsAClosedOutwardSphere) {
  const TriangleMesh m = MakeUvSphere(0.5f, 32, 16);
  ExpectValid(m);
  EXPECT_EQ(m.TriangleCount(), size_t(2 * 32 * 15));
  for (size_t v = 0; v < m.positions.size(); ++v) {
    EXPECT_NEAR(m.positions[v].norm(), 0.5f, 1e-6f);
    EXPECT_LT((m.normals[v] - m.positions[v] / 0.5f).norm(), 1e-5f);
    EXPECT_GE(m.uv0[v].minCoeff(), 0.f);
    EXPECT_LE(m.uv0[v].maxCoeff(), 1.f);
  }
  ExpectWindingMatchesNormals(m);
  ExpectClosedManifold(m);
  // An inscribed polyhedron: slightly smaller than the sphere.
  const double sphere = 4.0 / 3.0 * kPi * 0.125;
  EXPECT_LT(SignedVolume(m), sphere);
  EXPECT_GT(SignedVolume(m), 0.95 * sphere);
}

TEST(MeshGen, IcosphereCountsAndOrientation) {
  for (int level = 0; level <= 3; ++level) {
    const TriangleMesh m = MakeIcosphere(2.f, level);
    ExpectValid(m);
    const size_t p = size_t(1) << (2 * level);  // 4^level
    EXPECT_EQ(m.TriangleCount(), 20 * p);
    EXPECT_EQ(m.positions.size(), 10 * p + 2);
    EXPECT_TRUE(m.uv0.empty());
    for (const Vec3f& q : m.positions) EXPECT_NEAR(q.norm(), 2.f, 1e-5f);
    ExpectWindingMatchesNormals(m);
    ExpectClosedManifold(m);
    EXPECT_GT(SignedVolume(m), 0);
  }
}

TEST(MeshGen, BoxVolumeFacesAndUv) {
  const TriangleMesh m = MakeBox(Vec3f(1.f, 2.f, 3.f), 3);
  ExpectValid(m);
  EXPECT_EQ(m.TriangleCount(), size_t(12 * 9));
  ExpectWindingMatchesNormals(m);
  ExpectClosedManifold(m);
  EXPECT_NEAR(SignedVolume(m), 6.0, 1e-5);
  // The +Y face: u along +X, v along +Z.
  for (size_t v = 0; v < m.positions.size(); ++v)
    if (m.normals[v].y() > 0.5f) {
      EXPECT_NEAR(m.uv0[v].x(), m.positions[v].x() + 0.5f, 1e-6f);
      EXPECT_NEAR(m.uv0[v].y(), m.positions[v].z() / 3.f + 0.5f, 1e-6f);
    }
}

TEST(MeshGen, PlaneFacesUpWithScaledUv) {
  const TriangleMesh m = MakePlane(2.f, 4.f, 4, 8, Vec2f(1.f, 2.f));
  ExpectValid(m);
  EXPECT_EQ(m.TriangleCount(), size_t(2 * 4 * 8));
  EXPECT_EQ(m.positions.size(), size_t(5 * 9));
  for (size_t t = 0; t < m.TriangleCount(); ++t) EXPECT_GT(FaceNormal(m, t).y(), 0);
  for (size_t v = 0; v < m.positions.size(); ++v) {
    EXPECT_EQ(m.positions[v].y(), 0.f);
    EXPECT_NEAR(m.uv0[v].x(), (m.positions[v].x() + 1.f) / 2.f, 1e-6f);
    EXPECT_NEAR(m.uv0[v].y(), 2.f * (m.positions[v].z() + 2.f) / 4.f, 1e-6f);
  }
}

TEST(MeshGen, CylinderAndTorusVolumes) {
  const TriangleMesh c = MakeCylinder(0.5f, 2.f, 64, 3, true);
  ExpectValid(c);
  EXPECT_EQ(c.TriangleCount(), size_t(2 * 64 * 3 + 2 * 64));
  ExpectWindingMatchesNormals(c);
  ExpectClosedManifold(c);
  // Inscribed 64-gon prism: (n/2) r^2 sin(2pi/n) h.
  EXPECT_NEAR(SignedVolume(c), 32 * 0.25 * std::sin(2 * kPi / 64) * 2.0, 1e-5);

  const TriangleMesh open = MakeCylinder(0.5f, 2.f, 16, 1, false);
  EXPECT_EQ(open.TriangleCount(), size_t(32));
  ExpectWindingMatchesNormals(open);

  const TriangleMesh t = MakeTorus(1.f, 0.25f, 96, 32);
  ExpectValid(t);
  EXPECT_EQ(t.TriangleCount(), size_t(2 * 96 * 32));
  ExpectWindingMatchesNormals(t);
  ExpectClosedManifold(t);
  const double torus = 2 * kPi * kPi * 1.0 * 0.0625;  // 2 pi^2 R r^2
  EXPECT_NEAR(SignedVolume(t), torus, 0.01 * torus);
}

TEST(MeshGen, TubeFollowsAHelixAndIsClosed) {
  std::vector<Vec3f> path;
  double length = 0;
  for (int k = 0; k <= 120; ++k) {
    const double a = 3 * 2 * kPi * k / 120.0;
    path.push_back(Vec3f(float(0.3 * std::cos(a)), float(0.4 * k / 120.0), float(-0.3 * std::sin(a))));
    if (k > 0) length += (path[k] - path[k - 1]).cast<double>().norm();
  }
  const float r = 0.02f;
  const TriangleMesh m = MakeTube(path, r, 12, true);
  ExpectValid(m);
  EXPECT_EQ(m.TriangleCount(), size_t(2 * 12 * 120 + 2 * 12));
  ExpectWindingMatchesNormals(m);
  ExpectClosedManifold(m);
  // Cross-section: the inscribed 12-gon, area (12 / 2) r^2 sin(2pi / 12) = 3 r^2.
  const double volume = 3.0 * r * r * length;
  EXPECT_NEAR(SignedVolume(m), volume, 0.02 * volume);
  // Side vertex k*13+j lies on the circle of radius r about path point k, orthogonal to the path.
  for (int k = 1; k < 120; ++k) {
    const Vec3f tangent = (path[k + 1] - path[k - 1]).normalized();
    for (int j = 0; j <= 12; ++j) {
      const Vec3f d = m.positions[size_t(k) * 13 + j] - path[k];
      EXPECT_NEAR(d.norm(), r, 1e-5f);
      EXPECT_NEAR(d.dot(tangent), 0.f, 2e-3f * r);
    }
  }
}

TEST(MeshGen, RodIsAStraightCappedCylinder) {
  const Vec3f a(0.1f, -0.2f, 0.3f), b(0.4f, 0.5f, -0.1f);
  const TriangleMesh m = MakeRod(a, b, 0.01f, 8, 5);
  ExpectValid(m);
  EXPECT_EQ(m.TriangleCount(), size_t(2 * 8 * 5 + 2 * 8));
  ExpectWindingMatchesNormals(m);
  ExpectClosedManifold(m);
  const Vec3f axis = (b - a).normalized();
  for (const Vec3f& p : m.positions) {
    const Vec3f d = p - a;
    const float along = d.dot(axis);
    EXPECT_GE(along, -1e-5f);
    EXPECT_LE(along, (b - a).norm() + 1e-5f);
    EXPECT_LE((d - along * axis).norm(), 0.01f + 1e-6f);
  }
}

TEST(MeshGen, CylindricalSheetFacesItsAxis) {
  const TriangleMesh m = MakeCylindricalSheet(0.5f, float(kPi / 2), 0.4f, 16, 4);
  ExpectValid(m);
  EXPECT_EQ(m.TriangleCount(), size_t(2 * 16 * 4));
  ExpectWindingMatchesNormals(m);
  for (size_t v = 0; v < m.positions.size(); ++v) {
    const Vec3f& p = m.positions[v];
    EXPECT_NEAR(std::hypot(p.x(), p.z()), 0.5f, 1e-6f);
    EXPECT_GT(p.z(), 0.f);  // centred on +Z
    const Vec3f towardsAxis = -Vec3f(p.x(), 0, p.z()).normalized();
    EXPECT_NEAR(m.normals[v].dot(towardsAxis), 1.f, 1e-5f);
  }
}

TEST(MeshGen, TransformKeepsOrientationUnderMirrors) {
  TriangleMesh m = MakeTorus(0.5f, 0.1f, 24, 8);
  TransformMesh(m, TranslationMatrix(Vec3d(1, 2, 3)) * RotationMatrix(Vec3d(1, 1, 0), 0.7) * ScaleMatrix(Vec3d(-1, 2, 1)));
  ExpectValid(m);
  ExpectWindingMatchesNormals(m);
  ExpectClosedManifold(m);
  // |det| = 2 times the faceted torus, which is smaller than the smooth one (8-gon cross-section).
  const double smooth = 2.0 * 2 * kPi * kPi * 0.5 * 0.01;
  EXPECT_LT(SignedVolume(m), smooth);
  EXPECT_GT(SignedVolume(m), 0.85 * smooth);

  TriangleMesh flipped = MakeBox(Vec3f::Ones());
  FlipMesh(flipped);
  ExpectWindingMatchesNormals(flipped);
  EXPECT_NEAR(SignedVolume(flipped), -1.0, 1e-6);

  EXPECT_THROW(TransformMesh(m, ScaleMatrix(Vec3d(1, 0, 1))), Error);
}

TEST(MeshGen, AppendOffsetsIndicesAndFillsMissingUv) {
  TriangleMesh a = MakeIcosphere(1.f, 0);  // no uv
  SetMaterial(a, 3);
  TriangleMesh b = MakeBox(Vec3f::Ones());
  SetMaterial(b, 5);
  TriangleMesh dst = a;
  AppendMesh(dst, b);
  ExpectValid(dst);
  EXPECT_EQ(dst.positions.size(), a.positions.size() + b.positions.size());
  EXPECT_EQ(dst.TriangleCount(), a.TriangleCount() + b.TriangleCount());
  EXPECT_EQ(dst.uv0.size(), dst.positions.size());
  EXPECT_EQ(dst.uv0.front(), Vec2f::Zero());
  EXPECT_EQ(dst.uv0.back(), b.uv0.back());
  EXPECT_EQ(dst.indices[a.indices.size()], b.indices[0] + uint32_t(a.positions.size()));
  EXPECT_EQ(dst.triangleMaterial.front(), 3);
  EXPECT_EQ(dst.triangleMaterial.back(), 5);
}

TEST(MeshGen, BadParametersNameTheParameter) {
  auto message = [](const auto& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([] { MakeUvSphere(1.f, 2, 8); }).find("nSegments"), std::string::npos);
  EXPECT_NE(message([] { MakeUvSphere(-1.f, 8, 8); }).find("radius"), std::string::npos);
  EXPECT_NE(message([] { MakeIcosphere(1.f, 9); }).find("level"), std::string::npos);
  EXPECT_NE(message([] { MakeBox(Vec3f(1, 0, 1)); }).find("size.y"), std::string::npos);
  EXPECT_NE(message([] { MakeTorus(0.1f, 0.2f, 8, 8); }).find("minorRadius"), std::string::npos);
  EXPECT_NE(message([] { MakeTube({Vec3f::Zero()}, 0.1f, 8); }).find("path"), std::string::npos);
  EXPECT_NE(message([] { MakeTube({Vec3f::Zero(), Vec3f::Zero()}, 0.1f, 8); }).find("segment 0"), std::string::npos);
  EXPECT_NE(message([] { MakeTube({Vec3f::Zero(), Vec3f::UnitX(), Vec3f::Zero()}, 0.1f, 8); }).find("reverses"),
            std::string::npos);
  EXPECT_NE(message([] { MakeRod(Vec3f::Ones(), Vec3f::Ones(), 0.1f, 8); }).find("coincide"), std::string::npos);
  EXPECT_NE(message([] { MakeCylindricalSheet(1.f, 7.f, 1.f, 4, 4); }).find("angleRad"), std::string::npos);
  EXPECT_NE(message([] { MakePlane(1.f, 1.f, 0, 1); }).find("nx"), std::string::npos);
}

}  // namespace
}  // namespace smoe
