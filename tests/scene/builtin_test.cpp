#include "smoe/scene/builtin.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

#include "smoe/core/error.h"
#include "smoe/scene/gltf.h"
#include "test_util.h"

namespace smoe {
namespace {

std::vector<std::string> Names() {
  std::vector<std::string> names;
  for (const BuiltinSceneInfo& info : BuiltinScenes()) names.push_back(info.name);
  return names;
}

TEST(BuiltinScene, ListHasTheDefaultFirstAndOneLineDescriptions) {
  const std::vector<BuiltinSceneInfo> list = BuiltinScenes();
  ASSERT_GE(list.size(), 3u);
  EXPECT_EQ(list.front().name, "still-life");
  EXPECT_EQ(DefaultBuiltinScene(), "still-life");
  std::set<std::string> unique;
  for (const BuiltinSceneInfo& info : list) {
    EXPECT_TRUE(unique.insert(info.name).second) << info.name;
    EXPECT_TRUE(IsBuiltinScene(info.name));
    EXPECT_EQ(info.name.find_first_of(" \t\n/"), std::string::npos) << info.name;
    EXPECT_FALSE(info.description.empty());
    EXPECT_EQ(info.description.find_first_of("\t\n"), std::string::npos) << info.name;
  }
  for (const char* required : {"still-life", "checkerboard", "thin-curved"}) EXPECT_TRUE(IsBuiltinScene(required));
  EXPECT_FALSE(IsBuiltinScene("Still-Life"));
}

TEST(BuiltinScene, UnknownNameListsTheValidOnes) {
  try {
    MakeBuiltinScene("teapot");
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("'teapot'"), std::string::npos) << msg;
    for (const std::string& name : Names()) EXPECT_NE(msg.find(name), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos);
  }
}

// The contract of every scene: objects, bounds, view-dependent materials, textures, lights and
// meshes every later stage can rely on.
TEST(BuiltinScene, EveryScenesKeepsTheContract) {
  for (const std::string& name : Names()) {
    SCOPED_TRACE(name);
    const Scene s = MakeBuiltinScene(name);
    EXPECT_EQ(s.sourcePath, name);
    ASSERT_GE(s.objects.size(), 3u);
    std::set<std::string> paths;
    for (const Object& o : s.objects) {
      EXPECT_TRUE(paths.insert(o.path).second) << o.path;
      EXPECT_FALSE(o.path.empty());
      EXPECT_EQ(o.path.front() == '/' || o.path.back() == '/', false) << o.path;
    }

    const Bounds3f b = s.Bounds();
    ASSERT_FALSE(b.Empty());
    ASSERT_TRUE(b.min.allFinite() && b.max.allFinite());
    EXPECT_LT(b.Center().norm(), 0.1f * b.Diagonal()) << b.Center().transpose();
    EXPECT_LE(b.Extent().maxCoeff(), 2.1f);
    EXPECT_GE(b.Extent().maxCoeff(), 0.7f);

    bool viewDependent = false;
    for (const Material& m : s.materials) {
      viewDependent |= m.metallicFactor > 0.5f && m.roughnessFactor < 0.3f;
      EXPECT_GE(m.metallicFactor, 0.f);
      EXPECT_LE(m.metallicFactor, 1.f);
      EXPECT_GT(m.roughnessFactor, 0.f);
      EXPECT_LE(m.roughnessFactor, 1.f);
      EXPECT_TRUE((m.baseColorFactor.array() >= 0.f).all() && (m.baseColorFactor.array() <= 1.f).all()) << m.name;
      EXPECT_GE(m.baseColorTexture, -1);
      EXPECT_LT(m.baseColorTexture, int(s.textures.size())) << m.name;
    }
    EXPECT_TRUE(viewDependent) << "no material with metallic > 0.5 and roughness < 0.3";

    ASSERT_FALSE(s.textures.empty());
    for (const Texture& t : s.textures) {
      EXPECT_GT(t.width, 0);
      EXPECT_LE(t.width, 512);
      EXPECT_LE(t.height, 512);
      EXPECT_EQ(t.rgba.size(), size_t(t.width) * t.height * 4) << t.name;
      // Not a flat colour: procedural textures have structure.
      std::set<uint32_t> colours;
      for (size_t k = 0; k + 3 < t.rgba.size(); k += 4)
        colours.insert(uint32_t(t.rgba[k]) << 16 | uint32_t(t.rgba[k + 1]) << 8 | t.rgba[k + 2]);
      EXPECT_GE(colours.size(), 2u) << t.name;
    }
    std::set<int> usedTextures;
    for (const Material& m : s.materials)
      if (m.baseColorTexture >= 0) usedTextures.insert(m.baseColorTexture);
    EXPECT_EQ(usedTextures.size(), s.textures.size()) << "every texture is used";

    ASSERT_FALSE(s.lights.empty());
    for (const Light& l : s.lights) {
      EXPECT_GT(l.intensity, 0.f) << l.name;
      EXPECT_NEAR(l.direction.norm(), 1.f, 1e-5f) << l.name;
      if (l.type == LightType::Spot) {
        EXPECT_LT(l.innerConeAngle, l.outerConeAngle) << l.name;
      }
      if (l.type != LightType::Directional) {
        EXPECT_FALSE(b.Contains(l.position)) << l.name << " inside the scene";
      }
    }
    ASSERT_EQ(s.cameras.size(), 1u);
    const Vec3d eye = s.cameras[0].worldFromCamera.topRightCorner<3, 1>();
    EXPECT_GT(eye.z(), double(b.max.z()));

    size_t nTriangles = 0;
    for (const Object& o : s.objects) {
      SCOPED_TRACE(o.path);
      const TriangleMesh& m = o.mesh;
      ASSERT_GT(m.TriangleCount(), 0u);
      ASSERT_EQ(m.normals.size(), m.positions.size());
      ASSERT_EQ(m.triangleMaterial.size(), m.TriangleCount());
      for (uint32_t i : m.indices) ASSERT_LT(i, m.positions.size());
      for (int32_t mat : m.triangleMaterial) {
        ASSERT_GE(mat, 0);
        ASSERT_LT(mat, int(s.materials.size()));
        if (s.materials[mat].baseColorTexture >= 0) {
          ASSERT_EQ(m.uv0.size(), m.positions.size()) << "textured without uv";
        }
      }
      nTriangles += m.TriangleCount();
    }
    EXPECT_EQ(nTriangles, s.TriangleCount());
    if (name == "tiny") {
      EXPECT_LE(nTriangles, 1000u);
    } else {
      EXPECT_GE(nTriangles, 5000u);
      EXPECT_LE(nTriangles, 30000u);
    }
  }
}

void ExpectSameScene(const Scene& a, const Scene& b, float positionTolerance, int textureTolerance) {
  ASSERT_EQ(a.ObjectNames(), b.ObjectNames());
  for (size_t i = 0; i < a.objects.size(); ++i) {
    SCOPED_TRACE(a.objects[i].path);
    const TriangleMesh &ma = a.objects[i].mesh, &mb = b.objects[i].mesh;
    ASSERT_EQ(ma.TriangleCount(), mb.TriangleCount());
    ASSERT_EQ(ma.positions.size(), mb.positions.size());
    ASSERT_EQ(ma.indices, mb.indices);
    float worst = 0;
    for (size_t v = 0; v < ma.positions.size(); ++v)
      worst = std::max(worst, (ma.positions[v] - mb.positions[v]).cwiseAbs().maxCoeff());
    EXPECT_LE(worst, positionTolerance);
    ASSERT_EQ(ma.uv0.size(), mb.uv0.size());
    for (size_t t = 0; t < ma.TriangleCount(); ++t) {
      const int mata = ma.triangleMaterial[t], matb = mb.triangleMaterial[t];
      ASSERT_TRUE(mata >= 0 && matb >= 0);
      ASSERT_EQ(a.materials[mata].name, b.materials[matb].name) << "triangle " << t;
    }
  }
  ASSERT_EQ(a.materials.size(), b.materials.size());
  for (size_t i = 0; i < a.materials.size(); ++i) {
    const Material &x = a.materials[i], &y = b.materials[i];
    SCOPED_TRACE(x.name);
    EXPECT_EQ(x.name, y.name);
    EXPECT_LE((x.baseColorFactor - y.baseColorFactor).cwiseAbs().maxCoeff(), 1e-6f);
    EXPECT_NEAR(x.metallicFactor, y.metallicFactor, 1e-6f);
    EXPECT_NEAR(x.roughnessFactor, y.roughnessFactor, 1e-6f);
    EXPECT_EQ(x.doubleSided, y.doubleSided);
    ASSERT_EQ(x.baseColorTexture >= 0, y.baseColorTexture >= 0);
    if (x.baseColorTexture < 0) continue;
    const Texture &ta = a.textures[x.baseColorTexture], &tb = b.textures[y.baseColorTexture];
    ASSERT_EQ(ta.width, tb.width);
    ASSERT_EQ(ta.height, tb.height);
    ASSERT_EQ(ta.rgba.size(), tb.rgba.size());
    // Beyond the tolerance only at a few pixels (a different libm may move a sharp edge of a pattern).
    size_t beyond = 0;
    for (size_t k = 0; k < ta.rgba.size(); ++k) beyond += std::abs(int(ta.rgba[k]) - int(tb.rgba[k])) > textureTolerance;
    EXPECT_LE(beyond, textureTolerance == 0 ? 0 : ta.rgba.size() / 1000) << ta.name;
  }
  ASSERT_EQ(a.lights.size(), b.lights.size());
  for (size_t i = 0; i < a.lights.size(); ++i) {
    const Light &x = a.lights[i], &y = b.lights[i];
    EXPECT_EQ(x.type, y.type);
    EXPECT_NEAR(x.intensity, y.intensity, 1e-5f);
    EXPECT_LE((x.color - y.color).cwiseAbs().maxCoeff(), 1e-6f);
    if (x.type != LightType::Directional) {
      EXPECT_LE((x.position - y.position).cwiseAbs().maxCoeff(), 1e-5f);
    }
    if (x.type != LightType::Point) {
      EXPECT_LE((x.direction - y.direction).cwiseAbs().maxCoeff(), 1e-5f);
    }
  }
}

TEST(BuiltinScene, GenerationIsDeterministic) {
  for (const std::string& name : Names()) {
    SCOPED_TRACE(name);
    const Scene a = MakeBuiltinScene(name), b = MakeBuiltinScene(name);
    ExpectSameScene(a, b, 0.f, 0);
    for (size_t i = 0; i < a.objects.size(); ++i) {
      EXPECT_EQ(a.objects[i].mesh.normals, b.objects[i].mesh.normals);
      EXPECT_EQ(a.objects[i].mesh.uv0, b.objects[i].mesh.uv0);
    }
    for (size_t i = 0; i < a.textures.size(); ++i) EXPECT_EQ(a.textures[i].rgba, b.textures[i].rgba);
  }
}

TEST(BuiltinScene, StillLifeHasFiveSpheresOfIncreasingRoughness) {
  const Scene s = MakeBuiltinScene("still-life");
  EXPECT_EQ(s.ObjectNames(), (std::vector<std::string>{"table", "backdrop", "spheres/sphere_0", "spheres/sphere_1",
                                                       "spheres/sphere_2", "spheres/sphere_3", "spheres/sphere_4"}));
  float previous = 0;
  int metals = 0;
  for (int i = 0; i < 5; ++i) {
    const Object& o = s.objects[s.FindObject("spheres/sphere_" + std::to_string(i))];
    const Material& m = s.materials[o.mesh.triangleMaterial[0]];
    EXPECT_GT(m.roughnessFactor, previous);
    previous = m.roughnessFactor;
    metals += m.metallicFactor > 0.5f;
    // Resting on the table top (y = -0.40).
    Bounds3f b;
    for (const Vec3f& p : o.mesh.positions) b.Extend(p);
    EXPECT_NEAR(b.min.y(), -0.402f, 1e-4f);
  }
  EXPECT_NEAR(previous, 0.8f, 1e-6f);
  EXPECT_GE(metals, 2);
  EXPECT_LE(metals, 3);
}

TEST(BuiltinScene, CheckerboardFloorRunsAlongTheViewDirection) {
  const Scene s = MakeBuiltinScene("checkerboard");
  const int floor = s.FindObject("floor");
  ASSERT_GE(floor, 0);
  Bounds3f b;
  for (const Vec3f& p : s.objects[floor].mesh.positions) b.Extend(p);
  EXPECT_NEAR(b.Extent().y(), 0.f, 1e-6f);
  EXPECT_GT(b.Extent().z(), 1.5f * b.Extent().x());  // deeper than wide, along the cameras' -Z
  const Texture& t = s.textures[s.materials[s.objects[floor].mesh.triangleMaterial[0]].baseColorTexture];
  // Blue and black squares: the two colours alternate across a square of 32 pixels.
  const uint8_t* blue = &t.rgba[0];
  const uint8_t* black = &t.rgba[32 * 4];
  EXPECT_GT(blue[2], 150);
  EXPECT_LT(black[2], 30);
  EXPECT_EQ(t.rgba[(32 * size_t(t.width) + 32) * 4 + 2], blue[2]);
}

TEST(BuiltinScene, SceneArgumentResolvesFilesAndNames) {
  EXPECT_EQ(LoadSceneArgument("tiny").ObjectNames(), MakeBuiltinScene("tiny").ObjectNames());
  try {
    LoadSceneArgument("no-such-scene.glb");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no-such-scene.glb"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("still-life"), std::string::npos) << e.what();
  }
}

// Writer and reader keep everything the generator makes (a scene written and read back).
TEST(BuiltinScene, GltfRoundTripKeepsTheScene) {
  const Scene s = MakeBuiltinScene("tiny");
  const std::string path = test::TempDir() + "/tiny.glb";
  SaveGltf(s, path);
  const Scene back = LoadGltf(path);
  ExpectSameScene(s, back, 1e-6f, 0);
  const std::string file = LoadSceneArgument(path).sourcePath;
  EXPECT_NE(file.find("tiny.glb"), std::string::npos);
}

// scenes/NAME.glb are committed exports of the generator: they must not drift from it.
// Regenerate them with `smoe scene export --all scenes` after changing builtin.cpp.
TEST(BuiltinScene, CommittedGlbFilesMatchTheGenerator) {
  for (const std::string& name : Names()) {
    SCOPED_TRACE(name);
    const std::string path = test::SourcePath("scenes/" + name + ".glb");
    ASSERT_TRUE(std::filesystem::exists(path)) << path << " missing: run `smoe scene export --all scenes`";
    EXPECT_LT(std::filesystem::file_size(path), 1u << 20) << path;
    // Textures may differ by one level where libm rounds a transcendental differently.
    ExpectSameScene(MakeBuiltinScene(name), LoadGltf(path), 1e-5f, 1);
  }
}

}  // namespace
}  // namespace smoe
