#include <gtest/gtest.h>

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

}  // namespace smoe
