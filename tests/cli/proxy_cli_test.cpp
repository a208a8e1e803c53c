// `smoe proxy`, run as a user would.
#include <gtest/gtest.h>

#include <filesystem>

#include "smoe/preprocess/proxy.h"
#include "smoe/scene/gltf.h"
#include "smoe/scene/mesh_gen.h"
#include "test_util.h"

namespace smoe {
namespace {

// A sphere of 3968 faces in a group and a subdivided box of 192 faces, with a material.
std::string WriteTestScene(const std::string& dir) {
  Scene s;
  s.materials.resize(1);
  s.materials[0].name = "clay";
  TriangleMesh ball = MakeUvSphere(0.5f, 64, 32);
  SetMaterial(ball, 0);
  TriangleMesh crate = MakeBox(Vec3f(0.6f, 0.4f, 0.3f), 4);
  TransformMesh(crate, TranslationMatrix(Vec3d(1.2, 0, 0)) * RotationMatrix(Vec3d(0, 1, 0), 0.4));
  s.objects.push_back(Object{"group/ball", 0, ball});
  s.objects.push_back(Object{"crate", 1, crate});
  const std::string path = dir + "/in.glb";
  SaveGltf(s, path);
  return path;
}

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

}  // namespace

TEST(ProxyCli, DecimatesAndKeepsObjectPaths) {
  const std::string dir = test::TempDir();
  const std::string in = WriteTestScene(dir);
  const std::string out = dir + "/proxy.glb";
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " proxy " + in + " --ratio 0.25 --out " + out, &log), 0) << log;
  EXPECT_TRUE(Contains(log, "group/ball")) << log;
  EXPECT_TRUE(Contains(log, "3968")) << log;
  const Scene original = LoadGltf(in);
  const Scene proxy = LoadGltf(out);
  ASSERT_EQ(proxy.ObjectNames(), original.ObjectNames());
  EXPECT_NEAR(double(proxy.objects[0].mesh.TriangleCount()), 992.0, 99.0);
  EXPECT_NEAR(double(proxy.objects[1].mesh.TriangleCount()), 48.0, 5.0);
  ASSERT_EQ(proxy.materials.size(), 1u);
  EXPECT_EQ(proxy.materials[0].name, "clay");
  const std::vector<double> h = ObjectHausdorff(proxy, original, 2000);
  EXPECT_LT(h[0], 0.05 * 0.5);
  EXPECT_LT(h[1], 1e-4);  // Planar faces decimate without error.
}

TEST(ProxyCli, BoxesAndSeededNoise) {
  const std::string dir = test::TempDir();
  const std::string in = WriteTestScene(dir);
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " proxy " + in + " --boxes --out " + dir + "/boxes.gltf", &log), 0) << log;
  const Scene boxes = LoadGltf(dir + "/boxes.gltf");
  ASSERT_EQ(boxes.objects.size(), 2u);
  for (const Object& o : boxes.objects) EXPECT_EQ(o.mesh.TriangleCount(), 12u) << o.path;

  for (const char* seed : {"1", "2"})
    ASSERT_EQ(test::Run(test::SmoeBinary() + " proxy " + in + " --ratio 1 --noise 0.01 --seed " + seed + " --out " +
                            dir + "/noise" + seed + ".glb",
                        &log),
              0)
        << log;
  // The command gives what the library gives for the same seed, and another seed moves vertices elsewhere.
  ProxyParams params;
  params.ratio = 1;
  params.noise = 0.01;
  params.seed = 1;
  const Scene expected = MakeProxy(LoadGltf(in), params);
  const Scene one = LoadGltf(dir + "/noise1.glb"), two = LoadGltf(dir + "/noise2.glb");
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(one.objects[i].mesh.positions, expected.objects[i].mesh.positions);
    EXPECT_NE(two.objects[i].mesh.positions, expected.objects[i].mesh.positions);
  }
}

TEST(ProxyCli, AcceptsABuiltinSceneName) {
  // Like `smoe capture`, SCENE may be a built-in scene name: the proxy equals that of its export.
  const std::string dir = test::TempDir();
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " scene export tiny " + dir + "/tiny.glb", &log), 0) << log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " proxy tiny --ratio 0.2 --out " + dir + "/by-name.glb", &log), 0) << log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " proxy " + dir + "/tiny.glb --ratio 0.2 --out " + dir + "/by-file.glb", &log), 0)
      << log;
  const Scene byName = LoadGltf(dir + "/by-name.glb"), byFile = LoadGltf(dir + "/by-file.glb");
  ASSERT_EQ(byName.ObjectNames(), byFile.ObjectNames());
  ASSERT_EQ(byName.ObjectNames().size(), 3u);
  for (size_t i = 0; i < byName.objects.size(); ++i)
    EXPECT_EQ(byName.objects[i].mesh.TriangleCount(), byFile.objects[i].mesh.TriangleCount()) << byName.objects[i].path;
  EXPECT_NE(test::Run(test::SmoeBinary() + " proxy no-such-scene --out " + dir + "/x.glb", &log), 0);
  EXPECT_TRUE(Contains(log, "no-such-scene")) << log;
  EXPECT_FALSE(std::filesystem::exists(dir + "/x.glb"));
}

TEST(ProxyCli, BadArgumentsFailBeforeWriting) {
  const std::string dir = test::TempDir();
  const std::string in = WriteTestScene(dir);
  const std::string out = dir + "/p.glb";
  struct Case {
    std::string args, expected;
  };
  for (const Case& c : std::vector<Case>{{in + " --ratio 0 --out " + out, "ratio"},
                                         {in + " --noise -0.1 --out " + out, "noise"},
                                         {in + " --out " + dir + "/p.obj", "p.obj"},
                                         {dir + "/missing.glb --out " + out, "missing.glb"}}) {
    std::string log;
    EXPECT_NE(test::Run(test::SmoeBinary() + " proxy " + c.args, &log), 0) << c.args;
    EXPECT_TRUE(Contains(log, c.expected)) << c.args << ": " << log;
    EXPECT_FALSE(std::filesystem::exists(out)) << c.args;
  }
}

}  // namespace smoe

namespace smoe {

TEST(ProxyCli, VisualHullFromTheMasksOfACapture) {
  // A capture's object IDs are its masks: the hull of the tiny scene is one object that covers
  // every foreground pixel of the training views' rays it was carved from.
  const std::string dir = test::TempDir();
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " rig sphere --scene tiny --inward --count 16 --out " + dir + "/rig.json", &log), 0)
      << log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " capture tiny --rig " + dir + "/rig.json --res 48x48 --spp 1 --out " + dir +
                          "/set",
                      &log),
            0)
      << log;
  const std::string out = dir + "/hull.glb";
  ASSERT_EQ(test::Run(test::SmoeBinary() + " proxy --from-masks " + dir + "/set --resolution 48 --faces 1000 --out " + out,
                      &log),
            0)
      << log;
  EXPECT_TRUE(Contains(log, "visual hull of the masks of 16 train views")) << log;
  const Scene hull = LoadGltf(out);
  ASSERT_EQ(hull.objects.size(), 1u);
  EXPECT_EQ(hull.objects[0].path, "object");
  EXPECT_GT(hull.objects[0].mesh.TriangleCount(), 100u);
  EXPECT_LE(hull.objects[0].mesh.TriangleCount(), 1100u);
  // The hull contains the scene (within a few voxels).
  ASSERT_EQ(test::Run(test::SmoeBinary() + " scene export tiny " + dir + "/tiny.glb", &log), 0) << log;
  const Bounds3f scene = LoadGltf(dir + "/tiny.glb").Bounds();
  ASSERT_FALSE(scene.Empty());
  const Bounds3f box = hull.Bounds();
  const float pad = 0.1f * (scene.max - scene.min).maxCoeff();
  EXPECT_TRUE(((box.min.array() <= scene.min.array() + pad) && (box.max.array() >= scene.max.array() - pad)).all())
      << box.min.transpose() << " / " << box.max.transpose() << " vs " << scene.min.transpose() << " / "
      << scene.max.transpose();
  // --from-box: the box every view sees, around the scene's centre, as 768 triangles.
  ASSERT_EQ(test::Run(test::SmoeBinary() + " proxy --from-box " + dir + "/set --out " + dir + "/box.glb", &log), 0) << log;
  const Scene boxed = LoadGltf(dir + "/box.glb");
  ASSERT_EQ(boxed.objects.size(), 1u);
  EXPECT_EQ(boxed.objects[0].mesh.TriangleCount(), 768u);
  const Bounds3f b = boxed.Bounds();
  const Vec3f c = scene.Center();
  EXPECT_TRUE((b.min.array() < c.array()).all() && (b.max.array() > c.array()).all()) << b.min.transpose() << " / "
                                                                                       << b.max.transpose();
  // --from-depth: the capture's depth maps fused, an object per object ID with the scene's names.
  ASSERT_EQ(test::Run(test::SmoeBinary() + " proxy --from-depth " + dir + "/set --resolution 48 --faces 1000 --out " + dir +
                          "/depth.glb",
                      &log),
            0)
      << log;
  EXPECT_TRUE(Contains(log, "the depth maps of 16 train views")) << log;
  const Scene fused = LoadGltf(dir + "/depth.glb");
  const Scene tiny = LoadGltf(dir + "/tiny.glb");
  EXPECT_EQ(fused.ObjectNames(), tiny.ObjectNames());
  EXPECT_LE(fused.TriangleCount(), 1100u);
  const Bounds3f fb = fused.Bounds();
  EXPECT_TRUE(((fb.min.array() >= scene.min.array() - pad) && (fb.max.array() <= scene.max.array() + pad)).all())
      << fb.min.transpose() << " / " << fb.max.transpose();
  // Two sources together, and none, are refused.
  EXPECT_NE(test::Run(test::SmoeBinary() + " proxy tiny --from-masks " + dir + "/set --out " + dir + "/x.glb", &log), 0);
  EXPECT_TRUE(Contains(log, "only one of")) << log;
  EXPECT_NE(test::Run(test::SmoeBinary() + " proxy --from-depth " + dir + "/set --from-box " + dir + "/set --out " + dir +
                          "/x.glb",
                      &log),
            0);
  EXPECT_TRUE(Contains(log, "only one of")) << log;
  EXPECT_NE(test::Run(test::SmoeBinary() + " proxy --out " + dir + "/x.glb", &log), 0);
  EXPECT_TRUE(Contains(log, "--from-masks DATASET")) << log;
  EXPECT_FALSE(std::filesystem::exists(dir + "/x.glb"));
}

}  // namespace smoe

namespace smoe {

TEST(ProxyCli, RefineKeepsTheObjectsAndReportsThem) {
  const std::string dir = test::TempDir();
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " capture tiny --rig sphere --inward --count 12 --res 48x48 --spp 1 --out " + dir +
                          "/set",
                      &log),
            0)
      << log;
  const std::string out = dir + "/refined.glb";
  ASSERT_EQ(test::Run(test::SmoeBinary() + " proxy tiny --refine " + dir + "/set --fusion-resolution 48 --faces 600 --original tiny --out " +
                          out,
                      &log),
            0)
      << log;
  EXPECT_TRUE(Contains(log, "refined against 12 train views")) << log;
  EXPECT_TRUE(Contains(log, "hausdorff to the input")) << log;
  EXPECT_TRUE(Contains(log, "to the original")) << log;
  const Scene tiny = LoadGltf(out);
  EXPECT_EQ(tiny.ObjectNames().size(), 3u);
  // The budget holds, or a warning says where decimation stopped (surface nets leave a few
  // non-manifold vertices, which decimation keeps).
  EXPECT_TRUE(tiny.TriangleCount() <= 660u || Contains(log, "decimation stopped")) << tiny.TriangleCount() << log;
  EXPECT_LT(tiny.TriangleCount(), 2000u);
  EXPECT_NE(test::Run(test::SmoeBinary() + " proxy tiny --refine " + dir + "/set --steps 1 --out " + dir + "/x.glb", &log), 0);
  EXPECT_TRUE(Contains(log, "--steps 1")) << log;
  EXPECT_FALSE(std::filesystem::exists(dir + "/x.glb"));
}

}  // namespace smoe
