#include "smoe/scene/gltf.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <set>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/io/image.h"
#include "test_util.h"

namespace smoe {
namespace {

using json = nlohmann::json;
using ::testing::HasSubstr;
using ::testing::Not;

constexpr int kByte = 5120, kUByte = 5121, kShort = 5122, kUShort = 5123, kUInt = 5125, kFloat = 5126;

std::string Base64(const std::string& in) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const uint32_t v = uint32_t(uint8_t(in[i])) << 16 | uint32_t(uint8_t(in[i + 1])) << 8 | uint8_t(in[i + 2]);
    for (int k = 3; k >= 0; --k) out += kAlphabet[(v >> (6 * k)) & 63];
  }
  if (i < in.size()) {
    uint32_t v = uint32_t(uint8_t(in[i])) << 16;
    if (i + 1 < in.size()) v |= uint32_t(uint8_t(in[i + 1])) << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < in.size() ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

template <typename T>
std::string Bytes(const std::vector<T>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
}

int ComponentsOf(const std::string& type) { return type == "SCALAR" ? 1 : type == "VEC2" ? 2 : type == "VEC3" ? 3 : 4; }

// Builds glTF JSON and its binary buffer by hand, then writes .gltf (external .bin or data:
// URI) or .glb.
struct GltfBuilder {
  json doc = {{"asset", {{"version", "2.0"}}}};
  std::string bin;

  int Push(const char* key, json value) {
    doc[key].push_back(std::move(value));
    return int(doc[key].size()) - 1;
  }
  int View(const std::string& bytes, int stride = 0) {
    while (bin.size() % 4) bin.push_back('\0');
    json v = {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", bytes.size()}};
    if (stride) v["byteStride"] = stride;
    bin += bytes;
    return Push("bufferViews", v);
  }
  int Accessor(int view, int componentType, const std::string& type, size_t count, json extra = json::object()) {
    json a = {{"componentType", componentType}, {"type", type}, {"count", count}};
    if (view >= 0) a["bufferView"] = view;
    a.update(extra);
    return Push("accessors", a);
  }
  int Floats(const std::vector<float>& v, const std::string& type) {
    return Accessor(View(Bytes(v)), kFloat, type, v.size() / size_t(ComponentsOf(type)));
  }
  int Indices(const std::vector<uint32_t>& idx, int componentType = kUShort) {
    std::string bytes;
    for (uint32_t i : idx) {
      if (componentType == kUByte) bytes.push_back(char(uint8_t(i)));
      if (componentType == kUShort) bytes += Bytes(std::vector<uint16_t>{uint16_t(i)});
      if (componentType == kUInt) bytes += Bytes(std::vector<uint32_t>{i});
    }
    return Accessor(View(bytes), componentType, "SCALAR", idx.size());
  }
  int Mesh(json primitives, const std::string& name = "") {
    json m = {{"primitives", primitives}};
    if (!name.empty()) m["name"] = name;
    return Push("meshes", m);
  }
  int Node(json node) { return Push("nodes", node); }
  void Scene(std::vector<int> roots) {
    doc["scenes"] = json::array({{{"nodes", roots}}});
    doc["scene"] = 0;
  }
  // One triangle (0,0,0), (1,0,0), (0,1,0) with normal +Z; returns the mesh index.
  int Triangle(const std::string& name = "", int material = -1) {
    const int pos = Floats({0, 0, 0, 1, 0, 0, 0, 1, 0}, "VEC3");
    const int nrm = Floats({0, 0, 1, 0, 0, 1, 0, 0, 1}, "VEC3");
    json prim = {{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}}}, {"indices", Indices({0, 1, 2})}};
    if (material >= 0) prim["material"] = material;
    return Mesh(json::array({prim}), name);
  }

  enum class Storage { ExternalBin, DataUri, Glb };
  std::string Write(const std::string& dir, const std::string& stem, Storage storage = Storage::ExternalBin) {
    json d = doc;
    if (!bin.empty()) {
      json buffer = {{"byteLength", bin.size()}};
      if (storage == Storage::ExternalBin) {
        buffer["uri"] = stem + ".bin";
        std::ofstream(dir + "/" + stem + ".bin", std::ios::binary) << bin;
      } else if (storage == Storage::DataUri) {
        buffer["uri"] = "data:application/octet-stream;base64," + Base64(bin);
      }
      d["buffers"] = json::array({buffer});
    }
    const std::string path = dir + "/" + stem + (storage == Storage::Glb ? ".glb" : ".gltf");
    std::ofstream out(path, std::ios::binary);
    if (storage != Storage::Glb) {
      out << d.dump(1);
      return path;
    }
    std::string text = d.dump();
    while (text.size() % 4) text.push_back(' ');
    std::string payload = bin;
    while (payload.size() % 4) payload.push_back('\0');
    auto u32 = [](uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
    const uint32_t total = uint32_t(12 + 8 + text.size() + (payload.empty() ? 0 : 8 + payload.size()));
    out << "glTF" << u32(2) << u32(total) << u32(uint32_t(text.size())) << u32(0x4E4F534A) << text;
    if (!payload.empty()) out << u32(uint32_t(payload.size())) << u32(0x004E4942) << payload;
    return path;
  }
};

std::string LoadError(const std::string& path) {
  try {
    LoadGltf(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

// The message names the file and the element, on one line.
void ExpectError(const std::string& path, const std::vector<std::string>& parts) {
  const std::string msg = LoadError(path);
  EXPECT_THAT(msg, HasSubstr(path));
  for (const std::string& p : parts) EXPECT_THAT(msg, HasSubstr(p));
  EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
}

void ExpectNear(const Vec3f& a, const Vec3f& b, float tol = 1e-5f) {
  EXPECT_LT((a - b).norm(), tol) << "got (" << a.transpose() << ") expected (" << b.transpose() << ")";
}

const float kS = float(std::sqrt(0.5));

// ---------------------------------------------------------------------------------------------

TEST(Gltf, ParentTrsTimesChildMatrixComposesRootToLeaf) {
  GltfBuilder b;
  const int mesh = b.Triangle("Tri");
  // Child: column-major matrix, scale x by 3, translate (0, 1, 0).
  const int child = b.Node({{"name", "Child"}, {"mesh", mesh},
                            {"matrix", {3, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 1, 0, 1}}});
  // Parent: T (1,2,3) * R (+90 deg about Y) * S (2).
  b.Node({{"name", "Parent"}, {"children", {child}}, {"translation", {1, 2, 3}},
          {"rotation", {0, kS, 0, kS}}, {"scale", {2, 2, 2}}});
  b.Scene({1});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "compose"));
  ASSERT_EQ(s.objects.size(), 1u);
  EXPECT_EQ(s.objects[0].path, "Parent/Child");
  EXPECT_EQ(s.objects[0].nodeIndex, 0);
  const TriangleMesh& m = s.objects[0].mesh;
  ASSERT_EQ(m.positions.size(), 3u);
  // (1,0,0): child -> (3,1,0); S -> (6,2,0); R_y(90): (x,y,z) -> (z,y,-x) = (0,2,-6); T -> (1,4,-3).
  ExpectNear(m.positions[1], Vec3f(1, 4, -3));
  // (0,0,0): child -> (0,1,0); S -> (0,2,0); R keeps it; T -> (1,4,3).
  ExpectNear(m.positions[0], Vec3f(1, 4, 3));
  // (0,1,0): child -> (0,2,0); S -> (0,4,0); T -> (1,6,3).
  ExpectNear(m.positions[2], Vec3f(1, 6, 3));
  // Normal +Z: child scale x leaves it, R_y(90) maps it to +X.
  for (const Vec3f& n : m.normals) ExpectNear(n, Vec3f(1, 0, 0));
}

TEST(Gltf, NonUniformScaleTransformsNormalsByInverseTranspose) {
  GltfBuilder b;
  // Triangle in the plane x + y = 1 with normal (1,1,0)/sqrt2; scale x by 2.
  const int pos = b.Floats({1, 0, 0, 0, 1, 0, 0, 1, 1}, "VEC3");
  const int nrm = b.Floats({kS, kS, 0, kS, kS, 0, kS, kS, 0}, "VEC3");
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}}}}}));
  b.Node({{"mesh", 0}, {"scale", {2, 1, 1}}});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "scale"));
  // Transformed plane x/2 + y = 1 has normal (0.5, 1, 0) normalised.
  const Vec3f expected = Vec3f(0.5f, 1, 0).normalized();
  for (const Vec3f& n : s.objects[0].mesh.normals) ExpectNear(n, expected);
}

TEST(Gltf, PrimitivesConcatenateWithPerTriangleMaterials) {
  GltfBuilder b;
  b.Push("materials", {{"name", "Red"}, {"pbrMetallicRoughness", {{"baseColorFactor", {1, 0, 0, 1}}}}});
  b.Push("materials", {{"name", "Blue"}});
  const int pos0 = b.Floats({0, 0, 0, 1, 0, 0, 0, 1, 0}, "VEC3");
  const int pos1 = b.Floats({0, 0, 1, 1, 0, 1, 0, 1, 1, 1, 1, 1}, "VEC3");
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos0}}}, {"indices", b.Indices({0, 1, 2})}, {"material", 0}},
                      {{"attributes", {{"POSITION", pos1}}}, {"indices", b.Indices({0, 1, 2, 2, 1, 3})}, {"material", 1}},
                      {{"attributes", {{"POSITION", pos0}}}, {"indices", b.Indices({0, 2, 1})}}}),
         "Body");
  b.Node({{"name", "Obj"}, {"mesh", 0}});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "prims"));
  ASSERT_EQ(s.objects.size(), 1u);
  const TriangleMesh& m = s.objects[0].mesh;
  EXPECT_EQ(m.TriangleCount(), 4u);
  EXPECT_EQ(m.triangleMaterial, (std::vector<int32_t>{0, 1, 1, -1}));
  // The third primitive reuses the first one's vertices (same accessors): 3 + 4 vertices.
  EXPECT_EQ(m.positions.size(), 7u);
  EXPECT_EQ(m.indices, (std::vector<uint32_t>{0, 1, 2, 3, 4, 5, 5, 4, 6, 0, 2, 1}));
  ASSERT_EQ(s.materials.size(), 2u);
  EXPECT_EQ(s.materials[0].name, "Red");
  EXPECT_EQ(s.materials[0].baseColorFactor, Vec4f(1, 0, 0, 1));
  EXPECT_EQ(s.materials[1].baseColorFactor, Vec4f::Ones());
}

TEST(Gltf, NonIndexedPrimitiveUsesVerticesInOrder) {
  GltfBuilder b;
  const int pos = b.Floats({0, 0, 0, 1, 0, 0, 0, 1, 0, 5, 0, 0, 6, 0, 0, 5, 1, 0}, "VEC3");
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}}}, {"mode", 4}}}));
  b.Node({{"name", "N"}, {"mesh", 0}});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "nonindexed"));
  EXPECT_EQ(s.objects[0].mesh.indices, (std::vector<uint32_t>{0, 1, 2, 3, 4, 5}));
}

TEST(Gltf, EveryIndexComponentTypeGivesTheSameTriangles) {
  for (int type : {kUByte, kUShort, kUInt}) {
    GltfBuilder b;
    const int pos = b.Floats({0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0}, "VEC3");
    b.Mesh(json::array({{{"attributes", {{"POSITION", pos}}}, {"indices", b.Indices({0, 1, 2, 2, 1, 3}, type)}}}));
    b.Node({{"mesh", 0}});
    const Scene s = LoadGltf(b.Write(test::TempDir(), "idx"));
    EXPECT_EQ(s.objects[0].mesh.indices, (std::vector<uint32_t>{0, 1, 2, 2, 1, 3})) << "component type " << type;
  }
}

TEST(Gltf, StripsAndFansBecomeTriangleLists) {
  GltfBuilder b;
  const int pos = b.Floats({0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0}, "VEC3");
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}}}, {"mode", 5}},
                      {{"attributes", {{"POSITION", pos}}}, {"mode", 6}, {"indices", b.Indices({0, 1, 3, 2})}}}));
  b.Node({{"mesh", 0}});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "strip"));
  // Strip: {0,1,2}, {1,3,2}; fan over 0,1,3,2: {1,3,0}, {3,2,0}. All face +Z.
  EXPECT_EQ(s.objects[0].mesh.indices, (std::vector<uint32_t>{0, 1, 2, 1, 3, 2, 1, 3, 0, 3, 2, 0}));
  for (const Vec3f& n : s.objects[0].mesh.normals) ExpectNear(n, Vec3f(0, 0, 1));
}

TEST(Gltf, ByteStrideInterleavedAttributes) {
  GltfBuilder b;
  // Interleaved position (3 floats) + normal (3 floats) + 4 bytes padding: stride 28.
  std::vector<float> data;
  const float pos[3][3] = {{0, 0, 0}, {2, 0, 0}, {0, 2, 0}};
  for (auto& p : pos) data.insert(data.end(), {p[0], p[1], p[2], 0, 0, 1, -99});
  const int view = b.View(Bytes(data), 28);
  const int posAcc = b.Accessor(view, kFloat, "VEC3", 3);
  const int nrmAcc = b.Accessor(view, kFloat, "VEC3", 3, {{"byteOffset", 12}});
  b.Mesh(json::array({{{"attributes", {{"POSITION", posAcc}, {"NORMAL", nrmAcc}}}}}));
  b.Node({{"mesh", 0}});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "stride"));
  ExpectNear(s.objects[0].mesh.positions[1], Vec3f(2, 0, 0));
  ExpectNear(s.objects[0].mesh.positions[2], Vec3f(0, 2, 0));
  for (const Vec3f& n : s.objects[0].mesh.normals) ExpectNear(n, Vec3f(0, 0, 1));
}

TEST(Gltf, SparseAccessorsSubstituteValues) {
  GltfBuilder b;
  const int base = b.View(Bytes(std::vector<float>{0, 0, 0, 9, 9, 9, 0, 1, 0}));
  const int sparseIdx = b.View(Bytes(std::vector<uint16_t>{1}));
  const int sparseVal = b.View(Bytes(std::vector<float>{1, 0, 0}));
  const int pos = b.Accessor(base, kFloat, "VEC3", 3,
                             {{"sparse", {{"count", 1},
                                          {"indices", {{"bufferView", sparseIdx}, {"componentType", kUShort}}},
                                          {"values", {{"bufferView", sparseVal}}}}}});
  // Without bufferView the accessor starts as zeros.
  const int zIdx = b.View(std::string{char(1), char(2)});
  const int zVal = b.View(Bytes(std::vector<float>{1, 0, 0, 0, 1, 0}));
  const int pos2 = b.Accessor(-1, kFloat, "VEC3", 3,
                              {{"sparse", {{"count", 2},
                                           {"indices", {{"bufferView", zIdx}, {"componentType", kUByte}}},
                                           {"values", {{"bufferView", zVal}}}}}});
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}}}}, {{"attributes", {{"POSITION", pos2}}}}}));
  b.Node({{"mesh", 0}});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "sparse"));
  const TriangleMesh& m = s.objects[0].mesh;
  ASSERT_EQ(m.positions.size(), 6u);
  ExpectNear(m.positions[0], Vec3f(0, 0, 0));
  ExpectNear(m.positions[1], Vec3f(1, 0, 0));
  ExpectNear(m.positions[2], Vec3f(0, 1, 0));
  ExpectNear(m.positions[3], Vec3f(0, 0, 0));
  ExpectNear(m.positions[4], Vec3f(1, 0, 0));
  ExpectNear(m.positions[5], Vec3f(0, 1, 0));
}

TEST(Gltf, NormalizedIntegerTexcoordsAndTwoUvSets) {
  GltfBuilder b;
  const int pos = b.Floats({0, 0, 0, 1, 0, 0, 0, 1, 0}, "VEC3");
  const int uv0 = b.Accessor(b.View(std::string{char(0), char(255), char(51), char(0), char(255), char(102)}), kUByte,
                             "VEC2", 3, {{"normalized", true}});
  const int uv1 = b.Accessor(b.View(Bytes(std::vector<uint16_t>{0, 65535, 13107, 0, 65535, 65535})), kUShort, "VEC2",
                             3, {{"normalized", true}});
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}, {"TEXCOORD_0", uv0}, {"TEXCOORD_1", uv1}}}}}));
  b.Node({{"mesh", 0}});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "uv"));
  const TriangleMesh& m = s.objects[0].mesh;
  ASSERT_EQ(m.uv0.size(), 3u);
  ASSERT_EQ(m.uv1.size(), 3u);
  EXPECT_NEAR(m.uv0[0].y(), 1.f, 1e-6f);
  EXPECT_NEAR(m.uv0[1].x(), 0.2f, 1e-6f);
  EXPECT_NEAR(m.uv0[2].y(), 0.4f, 1e-6f);
  EXPECT_NEAR(m.uv1[1].x(), 0.2f, 1e-6f);
  EXPECT_NEAR(m.uv1[2].y(), 1.f, 1e-6f);
}

TEST(Gltf, SignedNormalizedComponentsClampAtMinusOne) {
  GltfBuilder b;
  const int pos = b.Floats({0, 0, 0, 1, 0, 0, 0, 1, 0}, "VEC3");
  // KHR_mesh_quantization-style normals: signed bytes -128 and -127 both mean -1.
  const int nrm = b.Accessor(b.View(std::string{0, 0, char(-128), 0, 0, 0, char(-127), 0, 0, 0, char(127), 0}, 4),
                             kByte, "VEC3", 3, {{"normalized", true}});
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}}}}}));
  b.Node({{"mesh", 0}});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "snorm"));
  ExpectNear(s.objects[0].mesh.normals[0], Vec3f(0, 0, -1));
  ExpectNear(s.objects[0].mesh.normals[1], Vec3f(0, 0, -1));
  ExpectNear(s.objects[0].mesh.normals[2], Vec3f(0, 0, 1));
}

TEST(Gltf, MissingNormalsAreAreaWeighted) {
  GltfBuilder b;
  // Vertex 0 is shared by a big triangle facing +Z (area 2) and a small one facing +X (area 0.5).
  const int pos = b.Floats({0, 0, 0, 2, 0, 0, 0, 2, 0, 0, 1, 0, 0, 0, 1}, "VEC3");
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}}}, {"indices", b.Indices({0, 1, 2, 0, 3, 4})}}}));
  b.Node({{"mesh", 0}});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "gen"));
  const TriangleMesh& m = s.objects[0].mesh;
  ASSERT_EQ(m.normals.size(), 5u);
  ExpectNear(m.normals[0], Vec3f(0.5f, 0, 2).normalized());  // cross products: (0,0,4) and (1,0,0)
  ExpectNear(m.normals[1], Vec3f(0, 0, 1));
  ExpectNear(m.normals[3], Vec3f(1, 0, 0));
}

TEST(Gltf, DegenerateNormalsAreReplacedByFaceNormals) {
  GltfBuilder b;
  const int pos = b.Floats({0, 0, 0, 1, 0, 0, 0, 1, 0}, "VEC3");
  const int nrm = b.Floats({0, 0, 0, 0, 0, 5, NAN, 0, 0}, "VEC3");
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}}}}}));
  b.Node({{"mesh", 0}});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "degen"));
  for (const Vec3f& n : s.objects[0].mesh.normals) ExpectNear(n, Vec3f(0, 0, 1));  // also normalised
}

TEST(Gltf, NegativeScaleFlipsWindingAndKeepsNormalsOutward) {
  GltfBuilder b;
  b.Triangle();
  b.Node({{"name", "Mirror"}, {"mesh", 0}, {"scale", {-1, 1, 1}}});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "mirror"));
  const TriangleMesh& m = s.objects[0].mesh;
  EXPECT_EQ(m.indices, (std::vector<uint32_t>{0, 2, 1}));
  const Vec3f face = (m.positions[m.indices[1]] - m.positions[m.indices[0]])
                         .cross(m.positions[m.indices[2]] - m.positions[m.indices[0]]);
  ExpectNear(face.normalized(), Vec3f(0, 0, 1));
  for (const Vec3f& n : m.normals) ExpectNear(n, Vec3f(0, 0, 1));
}

TEST(Gltf, MorphTargetsWithDefaultWeights) {
  GltfBuilder b;
  const int pos = b.Floats({0, 0, 0, 1, 0, 0, 0, 1, 0}, "VEC3");
  const int delta = b.Floats({0, 0, 2, 0, 0, 0, 0, 0, 0}, "VEC3");
  json prim = {{"attributes", {{"POSITION", pos}}}, {"targets", json::array({{{"POSITION", delta}}})}};
  b.doc["meshes"] = json::array({{{"primitives", json::array({prim})}, {"weights", {0.25}}}});
  b.Node({{"mesh", 0}});
  b.Node({{"mesh", 0}, {"weights", {1.0}}, {"name", "Full"}});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "morph"));
  ASSERT_EQ(s.objects.size(), 2u);
  ExpectNear(s.objects[0].mesh.positions[0], Vec3f(0, 0, 0.5f));
  ExpectNear(s.objects[1].mesh.positions[0], Vec3f(0, 0, 2));
}

TEST(Gltf, UnnamedNodesAndDuplicatePathsGetDeterministicNames) {
  GltfBuilder b;
  b.Triangle();
  const int a = b.Node({{"name", "Dup"}, {"mesh", 0}});
  const int c = b.Node({{"name", "Dup"}, {"mesh", 0}});
  const int d = b.Node({{"name", "Dup"}, {"mesh", 0}});
  const int unnamed = b.Node({{"mesh", 0}});
  b.Node({{"children", {a, c, d, unnamed}}});
  b.Scene({4});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "dup"));
  EXPECT_EQ(s.ObjectNames(), (std::vector<std::string>{"node4/Dup", "node4/Dup#2", "node4/Dup#3", "node4/node3"}));
}

TEST(Gltf, WithoutScenesEveryRootNodeIsLoaded) {
  GltfBuilder b;
  b.Triangle();
  const int child = b.Node({{"name", "C"}, {"mesh", 0}});
  b.Node({{"name", "A"}, {"children", {child}}});
  b.Node({{"name", "B"}, {"mesh", 0}});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "noscene"));
  EXPECT_EQ(s.ObjectNames(), (std::vector<std::string>{"A/C", "B"}));
}

TEST(Gltf, OnlyTheDefaultSceneIsLoaded) {
  GltfBuilder b;
  b.Triangle();
  b.Node({{"name", "InScene0"}, {"mesh", 0}});
  b.Node({{"name", "InScene1"}, {"mesh", 0}});
  b.doc["scenes"] = json::array({{{"nodes", {0}}}, {{"nodes", {1}}}});
  b.doc["scene"] = 1;
  const Scene s = LoadGltf(b.Write(test::TempDir(), "scenes"));
  EXPECT_EQ(s.ObjectNames(), (std::vector<std::string>{"InScene1"}));
}

TEST(Gltf, PunctualLightsInWorldSpace) {
  GltfBuilder b;
  b.doc["extensionsUsed"] = {"KHR_lights_punctual"};
  b.doc["extensions"]["KHR_lights_punctual"]["lights"] = json::array(
      {{{"type", "point"}, {"name", "Bulb"}, {"color", {1, 0.5, 0.25}}, {"intensity", 20}, {"range", 7}},
       {{"type", "spot"}, {"name", "Spot"}, {"spot", {{"innerConeAngle", 0.2}, {"outerConeAngle", 0.6}}}},
       {{"type", "directional"}, {"name", "Sun"}, {"intensity", 3}}});
  auto lightExt = [](int i) { return json{{"KHR_lights_punctual", {{"light", i}}}}; };
  const int point = b.Node({{"translation", {2, 3, 4}}, {"extensions", lightExt(0)}});
  // Spot: R_x(-90 deg) turns -Z into -Y; under a parent translated by (0,5,0).
  const int spot = b.Node({{"translation", {1, 0, 0}}, {"rotation", {-kS, 0, 0, kS}}, {"extensions", lightExt(1)}});
  const int parent = b.Node({{"translation", {0, 5, 0}}, {"children", {spot}}});
  // Sun: R_y(90 deg) turns -Z into -X.
  const int sun = b.Node({{"rotation", {0, kS, 0, kS}}, {"extensions", lightExt(2)}});
  b.Scene({point, parent, sun});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "lights"));
  ASSERT_EQ(s.lights.size(), 3u);
  EXPECT_EQ(s.lights[0].name, "Bulb");
  EXPECT_EQ(s.lights[0].type, LightType::Point);
  ExpectNear(s.lights[0].position, Vec3f(2, 3, 4));
  ExpectNear(s.lights[0].color, Vec3f(1, 0.5f, 0.25f));
  EXPECT_FLOAT_EQ(s.lights[0].intensity, 20.f);
  EXPECT_FLOAT_EQ(s.lights[0].range, 7.f);
  EXPECT_EQ(s.lights[1].type, LightType::Spot);
  ExpectNear(s.lights[1].position, Vec3f(1, 5, 0));
  ExpectNear(s.lights[1].direction, Vec3f(0, -1, 0));
  EXPECT_FLOAT_EQ(s.lights[1].innerConeAngle, 0.2f);
  EXPECT_FLOAT_EQ(s.lights[1].outerConeAngle, 0.6f);
  EXPECT_EQ(s.lights[2].type, LightType::Directional);
  ExpectNear(s.lights[2].direction, Vec3f(-1, 0, 0));
  EXPECT_FLOAT_EQ(s.lights[2].intensity, 3.f);
}

TEST(Gltf, PerspectiveAndOrthographicCameras) {
  GltfBuilder b;
  b.doc["cameras"] = json::array(
      {{{"type", "perspective"}, {"name", "Persp"},
        {"perspective", {{"yfov", 0.5}, {"aspectRatio", 1.5}, {"znear", 0.1}, {"zfar", 100}}}},
       {{"type", "orthographic"}, {"orthographic", {{"xmag", 2}, {"ymag", 1}, {"znear", 0.01}, {"zfar", 50}}}}});
  const int c0 = b.Node({{"camera", 0}, {"translation", {0, 0, 5}}});
  const int c1 = b.Node({{"camera", 1}, {"name", "OrthoNode"}, {"rotation", {0, kS, 0, kS}}});
  b.Node({{"translation", {1, 0, 0}}, {"children", {c0, c1}}});
  b.Scene({2});
  const Scene s = LoadGltf(b.Write(test::TempDir(), "cams"));
  ASSERT_EQ(s.cameras.size(), 2u);
  EXPECT_EQ(s.cameras[0].name, "Persp");
  EXPECT_TRUE(s.cameras[0].perspective);
  EXPECT_DOUBLE_EQ(s.cameras[0].yfov, 0.5);
  EXPECT_DOUBLE_EQ(s.cameras[0].aspectRatio, 1.5);
  EXPECT_DOUBLE_EQ(s.cameras[0].znear, 0.1);
  EXPECT_DOUBLE_EQ(s.cameras[0].zfar, 100);
  Mat4d expected0 = Mat4d::Identity();
  expected0.topRightCorner<3, 1>() = Vec3d(1, 0, 5);
  EXPECT_LT((s.cameras[0].worldFromCamera - expected0).norm(), 1e-12);
  EXPECT_EQ(s.cameras[1].name, "node2/OrthoNode");
  EXPECT_FALSE(s.cameras[1].perspective);
  EXPECT_DOUBLE_EQ(s.cameras[1].xmag, 2);
  EXPECT_DOUBLE_EQ(s.cameras[1].ymag, 1);
  // Camera looks down its -Z: after R_y(90) that is world -X.
  const Vec3d view = TransformVector(s.cameras[1].worldFromCamera, Vec3d(0, 0, -1));
  EXPECT_LT((view - Vec3d(-1, 0, 0)).norm(), 1e-6);
  EXPECT_LT((TransformPoint(s.cameras[1].worldFromCamera, Vec3d::Zero()) - Vec3d(1, 0, 0)).norm(), 1e-12);
}

TEST(Gltf, EmbeddedDataUriAndGlbBuffersLoad) {
  for (auto storage : {GltfBuilder::Storage::DataUri, GltfBuilder::Storage::Glb}) {
    GltfBuilder b;
    b.Triangle("Tri");
    b.Node({{"name", "T"}, {"mesh", 0}, {"translation", {0, 0, 1}}});
    const Scene s = LoadGltf(b.Write(test::TempDir(), "embedded", storage));
    ASSERT_EQ(s.objects.size(), 1u);
    ExpectNear(s.objects[0].mesh.positions[2], Vec3f(0, 1, 1));
  }
}

TEST(Gltf, MaterialsTexturesAndSamplers) {
  const std::string dir = test::TempDir();
  // A grey 1-channel 8-bit PNG and a 16-bit RGB PNG.
  WritePng8(dir + "/grey.png", 2, 1, 1, {10, 200});
  WritePng16(dir + "/deep.png", 1, 1, 3, {0, 32896, 65535});
  GltfBuilder b;
  b.doc["images"] = json::array({{{"uri", "grey.png"}}, {{"uri", "deep.png"}}});
  b.doc["samplers"] = json::array({{{"wrapS", 33071}, {"wrapT", 33648}, {"magFilter", 9728}}});
  b.doc["textures"] = json::array({{{"source", 0}, {"sampler", 0}, {"name", "Grey"}}, {{"source", 1}}});
  b.Push("materials", {{"name", "M"},
                       {"pbrMetallicRoughness",
                        {{"baseColorFactor", {0.5, 0.25, 1, 0.75}},
                         {"baseColorTexture", {{"index", 0}}},
                         {"metallicFactor", 0.3},
                         {"roughnessFactor", 0.6},
                         {"metallicRoughnessTexture", {{"index", 1}, {"texCoord", 1}}}}},
                       {"emissiveFactor", {0.1, 0.2, 0.3}},
                       {"emissiveTexture", {{"index", 0}}},
                       {"alphaMode", "MASK"},
                       {"alphaCutoff", 0.3},
                       {"doubleSided", true}});
  b.Triangle("Tri", 0);
  b.Node({{"mesh", 0}});
  const Scene s = LoadGltf(b.Write(dir, "mat"));
  ASSERT_EQ(s.materials.size(), 1u);
  const Material& m = s.materials[0];
  EXPECT_EQ(m.baseColorFactor, Vec4f(0.5f, 0.25f, 1, 0.75f));
  EXPECT_FLOAT_EQ(m.metallicFactor, 0.3f);
  EXPECT_FLOAT_EQ(m.roughnessFactor, 0.6f);
  EXPECT_EQ(m.emissiveFactor, Vec3f(0.1f, 0.2f, 0.3f));
  EXPECT_EQ(m.alphaMode, AlphaMode::Mask);
  EXPECT_FLOAT_EQ(m.alphaCutoff, 0.3f);
  EXPECT_TRUE(m.doubleSided);
  EXPECT_EQ(m.metallicRoughnessTexCoord, 1);
  ASSERT_EQ(s.textures.size(), 2u);  // texture 0 is shared by base colour and emission
  EXPECT_EQ(m.emissiveTexture, m.baseColorTexture);
  const Texture& grey = s.textures[size_t(m.baseColorTexture)];
  EXPECT_EQ(grey.name, "Grey");
  EXPECT_EQ(grey.rgba, (std::vector<uint8_t>{10, 10, 10, 255, 200, 200, 200, 255}));
  EXPECT_FALSE(grey.wrapRepeatS);
  EXPECT_TRUE(grey.wrapRepeatT);
  EXPECT_TRUE(grey.mirrorT);
  EXPECT_TRUE(grey.nearest);
  const Texture& deep = s.textures[size_t(m.metallicRoughnessTexture)];
  EXPECT_EQ(deep.rgba, (std::vector<uint8_t>{0, 128, 255, 255}));
  EXPECT_TRUE(deep.wrapRepeatS);
  EXPECT_FALSE(deep.nearest);
}

// ---------------------------------------------------------------------------------------------
// Writer round trips

Scene MakeScene() {
  Scene s;
  Texture tex;
  tex.name = "Checker";
  tex.width = 3;
  tex.height = 2;
  for (int i = 0; i < 6; ++i) tex.rgba.insert(tex.rgba.end(), {uint8_t(40 * i), uint8_t(255 - 40 * i), 7, uint8_t(100 + i)});
  tex.wrapRepeatS = false;
  tex.mirrorT = true;
  tex.nearest = true;
  s.textures.push_back(tex);
  Material a;
  a.name = "A";
  a.baseColorFactor = Vec4f(0.2f, 0.4f, 0.6f, 0.8f);
  a.baseColorTexture = 0;
  a.metallicFactor = 0.1f;
  a.roughnessFactor = 0.7f;
  a.emissiveFactor = Vec3f(3, 1.5f, 0);  // above 1: written with KHR_materials_emissive_strength
  a.emissiveTexture = 0;
  a.emissiveTexCoord = 1;
  a.alphaMode = AlphaMode::Blend;
  a.doubleSided = true;
  Material b;
  b.name = "B";
  b.alphaMode = AlphaMode::Mask;
  b.alphaCutoff = 0.25f;
  s.materials = {a, b};

  Object o1;
  o1.path = "Root/Left";
  TriangleMesh& m = o1.mesh;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0.5f}};
  m.normals = {{0, 0, 1}, {0, 0, 1}, Vec3f(0, 0.6f, 0.8f), Vec3f(0.6f, 0, 0.8f)};
  m.uv0 = {{0, 0}, {1, 0}, {0, 1}, {1, 1}};
  m.uv1 = {{0.5f, 0}, {1, 0.25f}, {0, 1}, {0.125f, 1}};
  m.indices = {0, 1, 2, 2, 1, 3, 0, 3, 2};
  m.triangleMaterial = {0, 1, 0};  // non-contiguous runs over shared vertices
  Object o2;
  o2.path = "Solo";
  o2.mesh.positions = {{5, 5, 5}, {6, 5, 5}, {5, 6, 5}};
  o2.mesh.normals = {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}};
  o2.mesh.indices = {0, 1, 2};
  o2.mesh.triangleMaterial = {-1};
  Object o3 = o2;
  o3.path = "Root/Right#2";
  for (Vec3f& p : o3.mesh.positions) p.x() += 10;
  Object o4 = o2;
  o4.path = "Root";  // a mesh on an inner node of the hierarchy
  o4.mesh.triangleMaterial = {1};
  s.objects = {o1, o2, o3, o4};

  Light point;
  point.name = "Bulb";
  point.position = Vec3f(1, 2, 3);
  point.intensity = 5;
  point.color = Vec3f(1, 0.9f, 0.8f);
  point.range = 10;
  Light spot;
  spot.name = "Spot";
  spot.type = LightType::Spot;
  spot.position = Vec3f(0, 4, 0);
  spot.direction = Vec3f(0.3f, -1, 0.2f).normalized();
  spot.innerConeAngle = 0.1f;
  spot.outerConeAngle = 0.5f;
  Light sun;
  sun.name = "Sun";
  sun.type = LightType::Directional;
  sun.direction = Vec3f(0, 0, 1);  // exactly opposite the node's -Z
  s.lights = {point, spot, sun};

  SceneCamera cam;
  cam.name = "Cam";
  cam.yfov = 0.7;
  cam.aspectRatio = 1.25;
  cam.znear = 0.05;
  cam.zfar = 200;
  cam.worldFromCamera.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.3, Vec3d(1, 2, 3).normalized()).toRotationMatrix();
  cam.worldFromCamera.topRightCorner<3, 1>() = Vec3d(1, -2, 7);
  SceneCamera ortho;
  ortho.name = "Ortho";
  ortho.perspective = false;
  ortho.xmag = 3;
  ortho.ymag = 2;
  ortho.znear = 0.1;
  ortho.zfar = 30;
  s.cameras = {cam, ortho};
  return s;
}

void ExpectSameScene(const Scene& a, const Scene& b) {
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (const Object& oa : a.objects) {
    const int i = b.FindObject(oa.path);
    ASSERT_GE(i, 0) << oa.path;
    const TriangleMesh& ma = oa.mesh;
    const TriangleMesh& mb = b.objects[size_t(i)].mesh;
    EXPECT_EQ(ma.positions, mb.positions) << oa.path;
    ASSERT_EQ(ma.normals.size(), mb.normals.size());
    for (size_t k = 0; k < ma.normals.size(); ++k) ExpectNear(ma.normals[k], mb.normals[k], 1e-6f);
    EXPECT_EQ(ma.uv0, mb.uv0) << oa.path;
    EXPECT_EQ(ma.uv1, mb.uv1) << oa.path;
    EXPECT_EQ(ma.indices, mb.indices) << oa.path;
    EXPECT_EQ(ma.triangleMaterial, mb.triangleMaterial) << oa.path;
  }
  ASSERT_EQ(a.materials.size(), b.materials.size());
  for (size_t i = 0; i < a.materials.size(); ++i) {
    const Material &x = a.materials[i], &y = b.materials[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.baseColorFactor, y.baseColorFactor);
    EXPECT_EQ(x.baseColorTexture, y.baseColorTexture);
    EXPECT_EQ(x.baseColorTexCoord, y.baseColorTexCoord);
    EXPECT_EQ(x.metallicFactor, y.metallicFactor);
    EXPECT_EQ(x.roughnessFactor, y.roughnessFactor);
    EXPECT_EQ(x.metallicRoughnessTexture, y.metallicRoughnessTexture);
    ExpectNear(x.emissiveFactor, y.emissiveFactor, 1e-6f);
    EXPECT_EQ(x.emissiveTexture, y.emissiveTexture);
    EXPECT_EQ(x.emissiveTexCoord, y.emissiveTexCoord);
    EXPECT_EQ(x.alphaMode, y.alphaMode);
    EXPECT_EQ(x.alphaCutoff, y.alphaCutoff);
    EXPECT_EQ(x.doubleSided, y.doubleSided);
  }
  ASSERT_EQ(a.textures.size(), b.textures.size());
  for (size_t i = 0; i < a.textures.size(); ++i) {
    const Texture &x = a.textures[i], &y = b.textures[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.width, y.width);
    EXPECT_EQ(x.height, y.height);
    EXPECT_TRUE(x.rgba == y.rgba) << "texture " << i << " pixels differ";
    EXPECT_EQ(x.wrapRepeatS, y.wrapRepeatS);
    EXPECT_EQ(x.wrapRepeatT, y.wrapRepeatT);
    EXPECT_EQ(x.mirrorS, y.mirrorS);
    EXPECT_EQ(x.mirrorT, y.mirrorT);
    EXPECT_EQ(x.nearest, y.nearest);
  }
  ASSERT_EQ(a.lights.size(), b.lights.size());
  for (size_t i = 0; i < a.lights.size(); ++i) {
    const Light &x = a.lights[i], &y = b.lights[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.type, y.type);
    EXPECT_EQ(x.color, y.color);
    EXPECT_EQ(x.intensity, y.intensity);
    EXPECT_EQ(x.range, y.range);
    if (x.type == LightType::Spot) {
      EXPECT_EQ(x.innerConeAngle, y.innerConeAngle);
      EXPECT_EQ(x.outerConeAngle, y.outerConeAngle);
    }
    ExpectNear(x.position, y.position, 1e-5f);
    ExpectNear(x.direction, y.direction, 1e-5f);
  }
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (size_t i = 0; i < a.cameras.size(); ++i) {
    const SceneCamera &x = a.cameras[i], &y = b.cameras[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.perspective, y.perspective);
    if (x.perspective) {
      EXPECT_EQ(x.yfov, y.yfov);
      EXPECT_EQ(x.aspectRatio, y.aspectRatio);
    } else {
      EXPECT_EQ(x.xmag, y.xmag);
      EXPECT_EQ(x.ymag, y.ymag);
    }
    EXPECT_EQ(x.znear, y.znear);
    EXPECT_EQ(x.zfar, y.zfar);
    EXPECT_LT((x.worldFromCamera - y.worldFromCamera).norm(), 1e-12);
  }
}

TEST(GltfWrite, GlbRoundTripKeepsPathsVerticesMaterialsLightsAndCameras) {
  const std::string dir = test::TempDir();
  const Scene s = MakeScene();
  SaveGltf(s, dir + "/scene.glb");
  const Scene back = LoadGltf(dir + "/scene.glb");
  ExpectSameScene(s, back);
  // Written atomically: nothing but the file itself in the folder.
  int nFiles = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) nFiles += e.is_regular_file();
  EXPECT_EQ(nFiles, 1);
  std::ifstream in(dir + "/scene.glb", std::ios::binary);
  char magic[4];
  in.read(magic, 4);
  EXPECT_EQ(std::string(magic, 4), "glTF");
}

TEST(GltfWrite, GltfRoundTripIsSelfContained) {
  const std::string dir = test::TempDir();
  const Scene s = MakeScene();
  SaveGltf(s, dir + "/sub/scene.gltf");
  ExpectSameScene(s, LoadGltf(dir + "/sub/scene.gltf"));
  int nFiles = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/sub")) nFiles += e.is_regular_file();
  EXPECT_EQ(nFiles, 1);  // buffers and images embedded
  const json j = json::parse(ReadFile(dir + "/sub/scene.gltf"));
  EXPECT_EQ(j["asset"]["version"], "2.0");
  EXPECT_EQ(j["nodes"][0]["name"], "Root");  // a node per path component
}

TEST(GltfWrite, RejectsBadScenes) {
  const std::string dir = test::TempDir();
  Scene dup = MakeScene();
  dup.objects[1].path = "Root/Left";
  try {
    SaveGltf(dup, dir + "/dup.glb");
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("'Root/Left' appears twice"));
  }
  Scene empty = MakeScene();
  empty.objects[0].path = "Root//Left";
  try {
    SaveGltf(empty, dir + "/empty.glb");
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("empty component"));
  }
  Scene badIndex = MakeScene();
  badIndex.objects[0].mesh.indices[4] = 99;
  try {
    SaveGltf(badIndex, dir + "/bad.glb");
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("object 'Root/Left': index 99"));
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/bad.glb"));
}

// ---------------------------------------------------------------------------------------------
// Bad input: every error names the file and the element

TEST(GltfBad, LinesArePrimitiveErrors) {
  GltfBuilder b;
  const int pos = b.Floats({0, 0, 0, 1, 0, 0, 0, 1, 0}, "VEC3");
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}}}}, {{"attributes", {{"POSITION", pos}}}, {"mode", 1}}}),
         "Body");
  b.Node({{"mesh", 0}});
  ExpectError(b.Write(test::TempDir(), "Foo"), {"mesh 0 'Body' primitive 1", "mode 1 (lines) is not supported"});
}

TEST(GltfBad, PointsArePrimitiveErrors) {
  GltfBuilder b;
  const int pos = b.Floats({0, 0, 0, 1, 0, 0, 0, 1, 0}, "VEC3");
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}}}, {"mode", 0}}}));
  b.Node({{"mesh", 0}});
  ExpectError(b.Write(test::TempDir(), "pts"), {"mesh 0 primitive 0", "mode 0 (points)"});
}

TEST(GltfBad, MissingBufferFile) {
  const std::string dir = test::TempDir();
  GltfBuilder b;
  b.Triangle();
  b.Node({{"mesh", 0}});
  const std::string path = b.Write(dir, "nobin");
  std::filesystem::remove(dir + "/nobin.bin");
  ExpectError(path, {"nobin.bin"});
}

TEST(GltfBad, MissingImageFile) {
  GltfBuilder b;
  b.doc["images"] = json::array({{{"uri", "nothere.png"}}});
  b.doc["textures"] = json::array({{{"source", 0}}});
  b.Push("materials", {{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}}});
  b.Triangle("", 0);
  b.Node({{"mesh", 0}});
  ExpectError(b.Write(test::TempDir(), "noimg"), {"material 0 baseColorTexture texture 0 image 0", "nothere.png", "not loaded"});
}

TEST(GltfBad, UndecodableEmbeddedImage) {
  GltfBuilder b;
  const int view = b.View("this is not a png");
  b.doc["images"] = json::array({{{"bufferView", view}, {"mimeType", "image/png"}}});
  b.doc["textures"] = json::array({{{"source", 0}}});
  b.Push("materials", {{"emissiveTexture", {{"index", 0}}}});
  b.Triangle("", 0);
  b.Node({{"mesh", 0}});
  ExpectError(b.Write(test::TempDir(), "badimg", GltfBuilder::Storage::Glb), {"texture 0", "image 0", "not loaded"});
}

TEST(GltfBad, AccessorBeyondBufferView) {
  GltfBuilder b;
  const int pos = b.Floats({0, 0, 0, 1, 0, 0, 0, 1, 0}, "VEC3");
  b.doc["accessors"][size_t(pos)]["count"] = 4;
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}}}}}), "M");
  b.Node({{"mesh", 0}});
  ExpectError(b.Write(test::TempDir(), "acc"), {"mesh 0 'M' primitive 0 POSITION accessor 0", "exceed bufferView 0"});
}

TEST(GltfBad, HugeAccessorCountDoesNotOverflow) {
  GltfBuilder b;
  const int pos = b.Floats({0, 0, 0, 1, 0, 0, 0, 1, 0}, "VEC3");
  b.doc["accessors"][size_t(pos)]["count"] = 4611686018427387904ull;  // 2^62: count * stride overflows
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}}}}}));
  b.Node({{"mesh", 0}});
  ExpectError(b.Write(test::TempDir(), "huge"), {"accessor 0", "exceed bufferView"});
}

TEST(GltfBad, BufferViewBeyondBuffer) {
  GltfBuilder b;
  b.Triangle();
  b.doc["bufferViews"][0]["byteLength"] = 4000;
  b.Node({{"mesh", 0}});
  ExpectError(b.Write(test::TempDir(), "view", GltfBuilder::Storage::Glb), {"bufferView 0", "exceeds buffer 0"});
}

TEST(GltfBad, StrideSmallerThanElement) {
  GltfBuilder b;
  b.Triangle();
  b.doc["bufferViews"][0]["byteStride"] = 8;
  b.Node({{"mesh", 0}});
  ExpectError(b.Write(test::TempDir(), "stride"), {"accessor 0", "byteStride 8"});
}

TEST(GltfBad, IndexBeyondVertexCount) {
  GltfBuilder b;
  const int pos = b.Floats({0, 0, 0, 1, 0, 0, 0, 1, 0}, "VEC3");
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}}}, {"indices", b.Indices({0, 1, 7})}}}), "Body");
  b.Node({{"mesh", 0}});
  ExpectError(b.Write(test::TempDir(), "index"), {"mesh 0 'Body' primitive 0 indices accessor 1", "index 7", ">= vertex count 3"});
}

TEST(GltfBad, SparseIndexBeyondCount) {
  GltfBuilder b;
  const int base = b.View(Bytes(std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0}));
  const int idx = b.View(Bytes(std::vector<uint16_t>{3}));
  const int val = b.View(Bytes(std::vector<float>{1, 1, 1}));
  const int pos = b.Accessor(base, kFloat, "VEC3", 3,
                             {{"sparse", {{"count", 1},
                                          {"indices", {{"bufferView", idx}, {"componentType", kUShort}}},
                                          {"values", {{"bufferView", val}}}}}});
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}}}}}));
  b.Node({{"mesh", 0}});
  ExpectError(b.Write(test::TempDir(), "sparsebad"), {"accessor 0", "sparse index 3"});
}

TEST(GltfBad, NonFinitePosition) {
  GltfBuilder b;
  const int pos = b.Floats({0, 0, 0, INFINITY, 0, 0, 0, 1, 0}, "VEC3");
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}}}}}), "Body");
  b.Node({{"mesh", 0}});
  ExpectError(b.Write(test::TempDir(), "inf"), {"mesh 0 'Body' primitive 0", "POSITION 1 is not finite"});
}

TEST(GltfBad, UnknownRequiredExtension) {
  GltfBuilder b;
  b.Triangle();
  b.Node({{"mesh", 0}});
  b.doc["extensionsUsed"] = {"KHR_draco_mesh_compression", "KHR_materials_clearcoat"};
  b.doc["extensionsRequired"] = {"KHR_draco_mesh_compression"};
  ExpectError(b.Write(test::TempDir(), "ext"), {"extensionsRequired 'KHR_draco_mesh_compression' is not supported"});
}

TEST(GltfBad, UsedOrSupportedExtensionsAreFine) {
  GltfBuilder b;
  b.Triangle();
  b.Node({{"mesh", 0}});
  b.doc["extensionsUsed"] = {"KHR_materials_clearcoat", "KHR_texture_transform", "KHR_lights_punctual"};
  b.doc["extensionsRequired"] = {"KHR_lights_punctual"};
  EXPECT_EQ(LoadGltf(b.Write(test::TempDir(), "used")).objects.size(), 1u);
}

TEST(GltfBad, NotGltf) {
  const std::string dir = test::TempDir();
  std::ofstream(dir + "/text.gltf") << "hello, I am not JSON";
  ExpectError(dir + "/text.gltf", {"cannot load as glTF 2.0 JSON"});
  std::ofstream(dir + "/other.gltf") << R"({"foo": 1})";
  ExpectError(dir + "/other.gltf", {"cannot load as glTF 2.0 JSON"});
  std::ofstream(dir + "/v1.gltf") << R"({"asset": {"version": "1.0"}})";
  ExpectError(dir + "/v1.gltf", {"asset.version '1.0'"});
  std::ofstream(dir + "/short.glb") << "glTF\x02";
  ExpectError(dir + "/short.glb", {"cannot load as glTF 2.0 binary"});
  ExpectError(dir + "/missing.glb", {"cannot open"});
}

// Refused before tinygltf parses: deep JSON (its recursive parser would overflow the stack),
// and values tinygltf would read with another meaning.
TEST(GltfBad, DeepJsonAndMistypedIndicesAreRefusedByName) {
  const std::string dir = test::TempDir();
  {
    GltfBuilder b;
    b.Triangle();
    b.Node({{"mesh", 0}});
    std::string text = b.doc.dump();
    const std::string deep = std::string(20000, '[') + std::string(20000, ']');
    text.insert(text.size() - 1, ", \"extras\": " + deep);
    std::ofstream(dir + "/deep.gltf") << text;
    ExpectError(dir + "/deep.gltf", {"nests deeper than 128 levels"});
    // A GLB's JSON chunk is checked too; shallow extras load.
    b.doc["extras"] = json::array({json::array({1})});
    EXPECT_EQ(LoadError(b.Write(dir, "ok", GltfBuilder::Storage::Glb)), "(no error)");
  }
  struct Case {
    std::function<void(GltfBuilder&)> edit;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {[](GltfBuilder& b) { b.doc["nodes"][0]["mesh"] = "0"; }, "nodes[0].mesh is \"0\", not an integer >= 0"},
      {[](GltfBuilder& b) { b.doc["bufferViews"][0]["byteOffset"] = -8; }, "bufferViews[0].byteOffset is -8"},
      {[](GltfBuilder& b) { b.doc["accessors"][1]["count"] = 0; }, "accessors[1].count is 0, not an integer >= 1"},
      {[](GltfBuilder& b) { b.doc["nodes"][0]["children"] = {1.5}; }, "nodes[0].children[0] is 1.5"},
      {[](GltfBuilder& b) { b.doc["meshes"][0]["primitives"][0]["indices"] = -1; }, "meshes[0].primitives[0].indices is -1"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    GltfBuilder b;
    b.Triangle();
    b.Node({{"mesh", 0}});
    cases[i].edit(b);
    ExpectError(b.Write(dir, "case" + std::to_string(i)), {cases[i].expected});
  }
}

TEST(GltfBad, NodeCyclesWithoutScenesAndAbsurdDepthAreRefused) {
  const std::string dir = test::TempDir();
  {
    // Two nodes that are each other's child: no root, so nothing would load.
    GltfBuilder b;
    b.Triangle();
    b.Node({{"name", "A"}, {"mesh", 0}, {"children", {1}}});
    b.Node({{"name", "B"}, {"children", {0}}});
    ExpectError(b.Write(dir, "cycle"), {"node 0 'A'", "the node hierarchy has a cycle"});
  }
  {
    // A chain of 1001 nodes, the mesh at its end.
    GltfBuilder b;
    b.Triangle();
    for (int i = 0; i < 1000; ++i) b.Node({{"name", "n"}, {"children", {i + 1}}});
    b.Node({{"name", "leaf"}, {"mesh", 0}});
    b.Scene({0});
    ExpectError(b.Write(dir, "chain"), {"1001 levels deep", "deeper than 1000"});
  }
}

TEST(GltfBad, OnlyRegularFilesAreRead) {
  const std::string dir = test::TempDir();
  const std::string fifo = dir + "/pipe.glb";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  ExpectError(fifo, {"not a regular file (a FIFO)"});
  EXPECT_THAT(LoadError("/dev/zero"), HasSubstr("not a regular file (a character device)"));
  EXPECT_THAT(LoadError(dir), HasSubstr("not a regular file (a folder)"));
}

TEST(GltfBad, TruncatedGlbNeverCrashes) {
  const std::string dir = test::TempDir();
  GltfBuilder b;
  b.Triangle();
  b.Node({{"mesh", 0}});
  const std::string full = ReadFile(b.Write(dir, "full", GltfBuilder::Storage::Glb));
  // Every prefix either loads or throws smoe::Error; none crashes (ASan checks the reads).
  for (size_t n = 0; n < full.size(); n += 7) {
    const std::string path = dir + "/cut.glb";
    std::ofstream(path, std::ios::binary) << full.substr(0, n);
    EXPECT_THAT(LoadError(path), Not(HasSubstr("(no error)"))) << "prefix " << n;
  }
}

// Sets every number of a rich file in turn to hostile values: each variant loads or throws
// smoe::Error, never another exception or a crash (run under ASan/UBSan in check-sanitize).
TEST(GltfBad, HostileNumbersNeverCrash) {
  const std::string dir = test::TempDir();
  GltfBuilder b;
  const int base = b.View(Bytes(std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0}));
  const int sIdx = b.View(Bytes(std::vector<uint16_t>{1, 0}));
  const int sVal = b.View(Bytes(std::vector<float>{2, 0, 0}));
  const int pos = b.Accessor(base, kFloat, "VEC3", 4,
                             {{"sparse", {{"count", 1},
                                          {"indices", {{"bufferView", sIdx}, {"componentType", kUShort}}},
                                          {"values", {{"bufferView", sVal}}}}}});
  const int uv = b.Floats({0, 0, 1, 0, 0, 1, 1, 1}, "VEC2");
  b.doc["images"] = json::array({{{"bufferView", b.View("not an image")}, {"mimeType", "image/png"}}});
  b.doc["samplers"] = json::array({{{"wrapS", 33071}}});
  b.doc["textures"] = json::array({{{"source", 0}, {"sampler", 0}}});
  b.Push("materials", {{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}, {"texCoord", 0}}}}}});
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}, {"TEXCOORD_0", uv}}}, {"indices", b.Indices({0, 1, 2, 2, 1, 3})},
                       {"mode", 4}}}));
  b.doc["extensions"]["KHR_lights_punctual"]["lights"] = json::array({{{"type", "spot"}, {"spot", {{"outerConeAngle", 0.5}}}}});
  b.doc["cameras"] = json::array({{{"type", "perspective"}, {"perspective", {{"yfov", 0.5}, {"znear", 0.1}}}}});
  const int child = b.Node({{"mesh", 0}, {"camera", 0}, {"extensions", {{"KHR_lights_punctual", {{"light", 0}}}}}});
  b.Node({{"children", {child}}, {"translation", {0, 0, 1}}});
  b.Scene({1});

  std::vector<json::json_pointer> numbers;
  std::function<void(const json&, const json::json_pointer&)> collect = [&](const json& j, const json::json_pointer& at) {
    if (j.is_number()) numbers.push_back(at);
    if (j.is_object())
      for (auto it = j.begin(); it != j.end(); ++it) collect(it.value(), at / it.key());
    if (j.is_array())
      for (size_t i = 0; i < j.size(); ++i) collect(j[i], at / i);
  };
  collect(b.doc, json::json_pointer());
  ASSERT_GT(numbers.size(), 40u);
  const json original = b.doc;
  int nLoaded = 0, nErrors = 0;
  for (const auto& at : numbers) {
    for (const json& value : {json(-1), json(0), json(3), json(1000000), json(4294967295ull), json(1e300)}) {
      b.doc = original;
      b.doc[at] = value;
      for (auto storage : {GltfBuilder::Storage::DataUri, GltfBuilder::Storage::Glb}) {
        const std::string path = b.Write(dir, "hostile", storage);
        try {
          LoadGltf(path);
          ++nLoaded;
        } catch (const Error&) {
          ++nErrors;
        } catch (const std::exception& e) {
          ADD_FAILURE() << at.to_string() << " = " << value.dump() << ": not a smoe::Error: " << e.what();
        }
      }
    }
  }
  EXPECT_GT(nLoaded, 0);
  EXPECT_GT(nErrors, 0);
}

TEST(GltfBad, NodeCycle) {
  GltfBuilder b;
  b.Triangle();
  b.Node({{"name", "A"}, {"children", {1}}, {"mesh", 0}});
  b.Node({{"name", "B"}, {"children", {0}}});
  b.Scene({0});
  ExpectError(b.Write(test::TempDir(), "cycle"), {"node 0 'A'", "reached twice"});
}

TEST(GltfBad, MissingChildNode) {
  GltfBuilder b;
  b.Node({{"name", "A"}, {"children", {5}}});
  b.Scene({0});
  ExpectError(b.Write(test::TempDir(), "child"), {"node 0 'A'", "child node 5 does not exist"});
}

TEST(GltfBad, NonFiniteTransform) {
  GltfBuilder b;
  b.Triangle();
  b.Node({{"name", "N"}, {"mesh", 0}, {"scale", {1, 1e308, 1e308}}, {"rotation", {kS, 0, 0, kS}}});
  b.doc["nodes"][0]["translation"] = {1e308, 1e308, 1e308};
  b.Node({{"name", "P"}, {"children", {0}}, {"scale", {1e308, 1e308, 1e308}}});
  b.Scene({1});
  ExpectError(b.Write(test::TempDir(), "inf"), {"node 0 'N'", "not finite"});
}

TEST(GltfBad, BadLightIndexAndType) {
  GltfBuilder b;
  b.doc["extensions"]["KHR_lights_punctual"]["lights"] = json::array({{{"type", "area"}, {"name", "L"}}});
  b.Node({{"name", "Lamp"}, {"extensions", {{"KHR_lights_punctual", {{"light", 3}}}}}});
  ExpectError(b.Write(test::TempDir(), "light"), {"node 0 'Lamp'", "light 3 does not exist"});
  b.doc["nodes"][0]["extensions"]["KHR_lights_punctual"]["light"] = 0;
  ExpectError(b.Write(test::TempDir(), "light"), {"light 0 'L'", "type 'area'"});
}

TEST(GltfBad, MaterialIndexOutOfRange) {
  GltfBuilder b;
  b.Triangle("Body", 4);
  b.Node({{"mesh", 0}});
  ExpectError(b.Write(test::TempDir(), "mat"), {"mesh 0 'Body' primitive 0", "material 4 does not exist"});
}

TEST(GltfBad, AttributeCountMismatch) {
  GltfBuilder b;
  const int pos = b.Floats({0, 0, 0, 1, 0, 0, 0, 1, 0}, "VEC3");
  const int nrm = b.Floats({0, 0, 1, 0, 0, 1}, "VEC3");
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}}}}}));
  b.Node({{"mesh", 0}});
  ExpectError(b.Write(test::TempDir(), "count"), {"mesh 0 primitive 0", "NORMAL has 2 elements but POSITION has 3"});
}

TEST(GltfBad, WrongAccessorType) {
  GltfBuilder b;
  const int pos = b.Floats({0, 0, 0, 1, 0, 0}, "VEC2");
  b.Mesh(json::array({{{"attributes", {{"POSITION", pos}}}}}));
  b.Node({{"mesh", 0}});
  ExpectError(b.Write(test::TempDir(), "type"), {"POSITION accessor 0", "type VEC2 where VEC3 is required"});
}

// ---------------------------------------------------------------------------------------------
// Real files (../shared/assets)

struct AssetCase {
  const char* file;
  size_t objects;
  size_t triangles;
  size_t textures;
};

TEST(GltfAsset, EveryAssetLoadsWithSaneContents) {
  // Triangle counts: the index counts / 3 of every mesh node of the default scene; textures:
  // those referenced as base colour, metallic-roughness or emissive (normal and occlusion
  // maps are not loaded).
  const AssetCase cases[] = {
      {"MetalRoughSpheresNoTextures/MetalRoughSpheresNoTextures.glb", 102, 1040409, 0},
      {"DamagedHelmet/DamagedHelmet.glb", 1, 15452, 3},  // base, metal-rough, emissive are kept
      {"SpecularTest/SpecularTest.glb", 24, 44828, 1},
      {"ClearCoatTest/ClearCoatTest.glb", 27, 37116, 3},
      {"Suzanne/Suzanne.gltf", 1, 3936, 2},
      {"Mixer/Mixer.glb", 1, 46963, 2},
      {"Duck/Duck.glb", 1, 4212, 1},
      {"StanfordBunny/bunny.glb", 1, 144046, 0},
  };
  for (const AssetCase& c : cases) {
    SCOPED_TRACE(c.file);
    const Scene s = LoadGltf(test::AssetPath(c.file));
    EXPECT_EQ(s.objects.size(), c.objects);
    EXPECT_EQ(s.TriangleCount(), c.triangles);
    const Bounds3f bounds = s.Bounds();
    EXPECT_FALSE(bounds.Empty());
    EXPECT_TRUE(bounds.min.allFinite() && bounds.max.allFinite());
    EXPECT_GT(bounds.Diagonal(), 0.f);
    EXPECT_EQ(s.textures.size(), c.textures);
    for (const Texture& t : s.textures) {
      EXPECT_GT(t.width, 0);
      EXPECT_EQ(t.rgba.size(), size_t(t.width) * size_t(t.height) * 4);
    }
    for (const Object& o : s.objects) {
      const TriangleMesh& m = o.mesh;
      EXPECT_EQ(m.normals.size(), m.positions.size()) << o.path;
      EXPECT_EQ(m.triangleMaterial.size(), m.TriangleCount()) << o.path;
      for (uint32_t i : m.indices) ASSERT_LT(i, m.positions.size()) << o.path;
      for (int32_t mat : m.triangleMaterial) ASSERT_LT(mat, int(s.materials.size())) << o.path;
      for (const Vec3f& n : m.normals) ASSERT_NEAR(n.norm(), 1.f, 1e-4f) << o.path;
      if (!m.uv0.empty()) {
        EXPECT_EQ(m.uv0.size(), m.positions.size()) << o.path;
      }
    }
  }
}

TEST(GltfAsset, DuckHierarchyCameraAndTexture) {
  const Scene s = LoadGltf(test::AssetPath("Duck/Duck.glb"));
  EXPECT_EQ(s.ObjectNames(), (std::vector<std::string>{"node0/node2"}));
  ASSERT_EQ(s.cameras.size(), 1u);
  EXPECT_TRUE(s.cameras[0].perspective);
  EXPECT_NEAR(s.cameras[0].yfov, 0.6605925559997559, 1e-12);
  // The root scales by 0.01: the camera sits at 0.01 * (400.113, 463.264, -431.078).
  const Vec3d eye = TransformPoint(s.cameras[0].worldFromCamera, Vec3d::Zero());
  EXPECT_LT((eye - Vec3d(4.00113, 4.63264, -4.31078)).norm(), 1e-4);
  // The duck is about 1.6 m wide after the root's 0.01 scale (its mesh spans ~160 units).
  EXPECT_LT(s.Bounds().Diagonal(), 5.f);
  EXPECT_GT(s.Bounds().Diagonal(), 0.5f);
  ASSERT_EQ(s.textures.size(), 1u);
  EXPECT_GT(s.textures[0].width, 0);
  ASSERT_EQ(s.materials.size(), 1u);
  EXPECT_EQ(s.materials[0].baseColorTexture, 0);
  EXPECT_EQ(s.objects[0].mesh.uv0.size(), s.objects[0].mesh.positions.size());
}

TEST(GltfAsset, SuzanneExternalBuffersAndTextures) {
  const Scene s = LoadGltf(test::AssetPath("Suzanne/Suzanne.gltf"));
  EXPECT_EQ(s.ObjectNames(), (std::vector<std::string>{"Suzanne"}));
  ASSERT_EQ(s.materials.size(), 1u);
  EXPECT_GE(s.materials[0].baseColorTexture, 0);
  EXPECT_GE(s.materials[0].metallicRoughnessTexture, 0);
  for (const Texture& t : s.textures) {
    EXPECT_GT(t.width, 100);
    EXPECT_EQ(t.rgba.size(), size_t(t.width) * size_t(t.height) * 4);
  }
}

TEST(GltfAsset, MetalRoughSpheresPaths) {
  const Scene s = LoadGltf(test::AssetPath("MetalRoughSpheresNoTextures/MetalRoughSpheresNoTextures.glb"));
  EXPECT_GE(s.FindObject("Gray Spheres/m0%/m0%_r0%"), 0);
  const std::vector<std::string> names = s.ObjectNames();
  const std::set<std::string> unique(names.begin(), names.end());
  EXPECT_EQ(unique.size(), 102u);
  EXPECT_LT(s.Bounds().Diagonal(), 0.1f);  // millimetre scale
}

TEST(GltfAsset, MixerCamerasAndDuckRoundTrip) {
  const Scene mixer = LoadGltf(test::AssetPath("Mixer/Mixer.glb"));
  EXPECT_EQ(mixer.ObjectNames(), (std::vector<std::string>{"Mixer02"}));
  ASSERT_EQ(mixer.cameras.size(), 3u);
  EXPECT_EQ(mixer.cameras[0].name, "camera0");
  const Vec3d eye = TransformPoint(mixer.cameras[0].worldFromCamera, Vec3d::Zero());
  EXPECT_LT((eye - Vec3d(-0.36, 0.22, 0.26)).norm(), 1e-12);

  const std::string dir = test::TempDir();
  const Scene duck = LoadGltf(test::AssetPath("Duck/Duck.glb"));
  SaveGltf(duck, dir + "/duck.glb");
  ExpectSameScene(duck, LoadGltf(dir + "/duck.glb"));
}

}  // namespace
}  // namespace smoe
