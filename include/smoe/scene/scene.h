#pragma once
/// A scene flattened to world space: one Object per glTF node that carries a mesh, identified
/// by its path (PIPELINE.md "Objects"). Plain data; the glTF reader fills it, the writer and
/// the ray caster read it.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "smoe/core/math.h"

namespace smoe {

/// Decoded texture, 8-bit RGBA, rows top to bottom (as stored in the image file).
struct Texture {
  std::string name;
  int width = 0, height = 0;
  std::vector<uint8_t> rgba;  ///< width * height * 4.
  bool wrapRepeatS = true, wrapRepeatT = true;
  bool mirrorS = false, mirrorT = false;
  bool nearest = false;       ///< Magnification filter NEAREST (else bilinear).
};

enum class AlphaMode { Opaque, Mask, Blend };

/// glTF 2.0 pbrMetallicRoughness material. Texture indices index Scene::textures, -1 = none.
struct Material {
  std::string name;
  Vec4f baseColorFactor = Vec4f::Ones();  ///< Linear RGBA.
  int baseColorTexture = -1;              ///< sRGB-encoded.
  int baseColorTexCoord = 0;
  float metallicFactor = 1.f, roughnessFactor = 1.f;
  int metallicRoughnessTexture = -1;      ///< Linear; B = metallic, G = roughness.
  int metallicRoughnessTexCoord = 0;
  Vec3f emissiveFactor = Vec3f::Zero();
  int emissiveTexture = -1;               ///< sRGB-encoded.
  int emissiveTexCoord = 0;
  AlphaMode alphaMode = AlphaMode::Opaque;
  float alphaCutoff = 0.5f;
  bool doubleSided = false;
};

/// Triangles of one object in world space. Several glTF primitives are concatenated.
struct TriangleMesh {
  std::vector<Vec3f> positions;
  std::vector<Vec3f> normals;          ///< Per vertex, unit; generated (area weighted) when absent.
  std::vector<Vec2f> uv0, uv1;         ///< TEXCOORD_0/1 per vertex; empty when absent.
  std::vector<uint32_t> indices;       ///< 3 per triangle.
  std::vector<int32_t> triangleMaterial;  ///< Per triangle, index into Scene::materials (-1 = default).

  size_t TriangleCount() const { return indices.size() / 3; }
};

struct Object {
  std::string path;     ///< Node names from the root joined by '/', unnamed nodes "node<index>".
  int nodeIndex = -1;   ///< Index in the source glTF (informational only; identity is the path).
  TriangleMesh mesh;
};

enum class LightType { Point, Spot, Directional };

/// KHR_lights_punctual light in world space. Intensity in the extension's units
/// (candela for point/spot, lux for directional).
struct Light {
  std::string name;
  LightType type = LightType::Point;
  Vec3f color = Vec3f::Ones();
  float intensity = 1.f;
  float range = 0.f;                  ///< 0 = infinite.
  float innerConeAngle = 0.f, outerConeAngle = float(kPi / 4);
  Vec3f position = Vec3f::Zero();
  Vec3f direction = Vec3f(0, 0, -1);  ///< Direction the light travels (node -Z), unit.
};

/// glTF camera in world space.
struct SceneCamera {
  std::string name;
  bool perspective = true;
  double yfov = 0.8, aspectRatio = 0, znear = 0.01, zfar = 0;  ///< aspect 0 = unspecified.
  double xmag = 1, ymag = 1;                                   ///< Orthographic.
  Mat4d worldFromCamera = Mat4d::Identity();
};

struct Scene {
  std::string sourcePath;
  std::vector<Object> objects;
  std::vector<Material> materials;
  std::vector<Texture> textures;
  std::vector<Light> lights;
  std::vector<SceneCamera> cameras;

  Bounds3f Bounds() const;
  /// Index of the object with this path, -1 when none.
  int FindObject(const std::string& path) const;
  std::vector<std::string> ObjectNames() const;
  size_t TriangleCount() const;
};

}  // namespace smoe
