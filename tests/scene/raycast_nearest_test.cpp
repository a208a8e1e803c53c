#include <gtest/gtest.h>

#include <cmath>

#include "smoe/core/rng.h"
#include "smoe/scene/mesh_gen.h"
#include "smoe/scene/raycast.h"

namespace smoe {

TEST(RayCasterNearest, FindsClosestObjectWithinRadius) {
  Scene s;
  Object a, b;
  a.path = "a";
  a.mesh = MakeBox(Vec3f(1, 1, 1));
  b.path = "b";
  b.mesh = MakeBox(Vec3f(1, 1, 1));
  TransformMesh(b.mesh, TranslationMatrix(Vec3d(3, 0, 0)));
  s.objects = {a, b};
  const RayCaster rc(s);
  EXPECT_EQ(rc.NearestObject(Vec3f(0.6f, 0, 0), 0.2f), 0);    // 0.1 outside a's face
  EXPECT_EQ(rc.NearestObject(Vec3f(2.45f, 0, 0), 0.1f), 1);   // 0.05 outside b's face
  EXPECT_FALSE(rc.NearestObject(Vec3f(1.5f, 0, 0), 0.5f));    // 1.0 from both
  EXPECT_EQ(rc.NearestObject(Vec3f(1.4f, 0, 0), 1.0f), 0);    // 0.9 vs 1.1
  EXPECT_EQ(rc.NearestObject(Vec3f(0.0f, 0.0f, 0.0f), 0.6f), 0);  // inside: 0.5 to every face
  EXPECT_FALSE(rc.NearestObject(Vec3f(NAN, 0, 0), 1.f));
}

namespace {
// Distance from p to the surface of the axis-aligned cube of half size h centred at c.
double CubeSurfaceDistance(const Vec3d& p, const Vec3d& c, double h) {
  const Vec3d d = (p - c).cwiseAbs() - Vec3d::Constant(h);
  if (d.maxCoeff() > 0) return d.cwiseMax(0.0).norm();
  return -d.maxCoeff();  // inside: to the nearest face
}
}  // namespace

TEST(RayCasterClosestPoint, IsTheExactDistanceToTheNearestTriangle) {
  Scene s;
  Object a, b;
  a.mesh = MakeBox(Vec3f(1, 1, 1));
  b.mesh = MakeBox(Vec3f(1, 1, 1));
  TransformMesh(b.mesh, TranslationMatrix(Vec3d(3, 0, 0)));
  s.objects = {a, b};
  const RayCaster rc(s);
  Rng rng(7);
  for (int i = 0; i < 2000; ++i) {
    // Near the boxes and, every tenth, far away (the search radius must hold at any distance).
    const double scale = i % 10 == 0 ? 1000.0 : 2.0;
    const Vec3d p(1.5 + scale * (2 * rng.UniformDouble() - 1), scale * (2 * rng.UniformDouble() - 1),
                  scale * (2 * rng.UniformDouble() - 1));
    const double da = CubeSurfaceDistance(p, Vec3d::Zero(), 0.5), db = CubeSurfaceDistance(p, Vec3d(3, 0, 0), 0.5);
    const std::optional<SurfacePoint> q = rc.ClosestPoint(p);
    ASSERT_TRUE(q);
    const double d = std::min(da, db);
    EXPECT_NEAR(std::sqrt(q->squaredDistance), d, 1e-12 * (1 + p.norm())) << p.transpose();
    EXPECT_NEAR((q->position - p).squaredNorm(), q->squaredDistance, 1e-12 * (1 + p.squaredNorm()));
    if (std::abs(da - db) > 1e-9) {
      EXPECT_EQ(q->objectId, da < db ? 0 : 1) << p.transpose();
    }
    ASSERT_GE(q->triangle, 0);
    ASSERT_LT(size_t(q->triangle), s.objects[size_t(q->objectId)].mesh.TriangleCount());
  }
  // Equally near both boxes: the lower object.
  EXPECT_EQ(rc.ClosestPoint(Vec3d(1.5, 0, 0))->objectId, 0);
  EXPECT_FALSE(rc.ClosestPoint(Vec3d(NAN, 0, 0)));
  EXPECT_FALSE(rc.ClosestPoint(Vec3d(1e300, 0, 0)));  // not a float
  const Scene empty;
  EXPECT_FALSE(RayCaster(empty).ClosestPoint(Vec3d::Zero()));
}

}  // namespace smoe
