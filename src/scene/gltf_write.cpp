// glTF 2.0 writer: a Scene in, one self-contained .gltf (buffers and images as data: URIs) or
// .glb out, written atomically through tinygltf 2.7. Object paths become a node hierarchy (one
// node per path component, named by it, identity transforms), so that the reader gives the
// same paths back; meshes are already in world space. Each object's vertices are written once
// and shared by one primitive per run of equal triangle materials; the reader shares them
// again, so vertex data round-trip unchanged. Textures are encoded as PNG (stb_image_write
// through tinygltf::WriteImageData) into bufferViews. Lights (KHR_lights_punctual) and cameras
// become extra root nodes. Emissive factors above 1 are split into a factor in [0, 1] and
// KHR_materials_emissive_strength, as that extension specifies.
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/scene/gltf.h"

namespace smoe {
namespace {

namespace tg = tinygltf;

// Appends bytes to buffer 0 (4-byte aligned, as accessors require) as a new bufferView.
int AddView(tg::Model& model, const void* bytes, size_t size, int target) {
  std::vector<unsigned char>& data = model.buffers[0].data;
  data.resize((data.size() + 3) / 4 * 4, 0);
  tg::BufferView view;
  view.buffer = 0;
  view.byteOffset = data.size();
  view.byteLength = size;
  view.target = target;
  const auto* p = static_cast<const unsigned char*>(bytes);
  data.insert(data.end(), p, p + size);
  model.bufferViews.push_back(view);
  return int(model.bufferViews.size()) - 1;
}

template <typename T>
int AddAccessor(tg::Model& model, const std::vector<T>& values, int componentType, int type, int target,
                bool withBounds) {
  constexpr int kComponents = sizeof(T) / 4;  // Vec2f, Vec3f, uint32_t: 4-byte components
  tg::Accessor acc;
  acc.bufferView = AddView(model, values.data(), values.size() * sizeof(T), target);
  acc.componentType = componentType;
  acc.type = type;
  acc.count = values.size();
  if (withBounds && !values.empty()) {
    // POSITION accessors must carry min and max (spec "Meshes").
    acc.minValues.assign(kComponents, std::numeric_limits<double>::infinity());
    acc.maxValues.assign(kComponents, -std::numeric_limits<double>::infinity());
    for (const T& v : values) {
      float c[kComponents];
      std::memcpy(c, &v, sizeof(T));
      for (int k = 0; k < kComponents; ++k) {
        acc.minValues[size_t(k)] = std::min(acc.minValues[size_t(k)], double(c[k]));
        acc.maxValues[size_t(k)] = std::max(acc.maxValues[size_t(k)], double(c[k]));
      }
    }
  }
  model.accessors.push_back(acc);
  return int(model.accessors.size()) - 1;
}

// PNG bytes of an RGBA8 texture, encoded by tinygltf's image writer (stb_image_write).
std::vector<unsigned char> EncodePng(const Texture& tex, const std::string& where) {
  tg::Image img;
  img.width = tex.width;
  img.height = tex.height;
  img.component = 4;
  img.bits = 8;
  img.pixel_type = TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;
  img.image = tex.rgba;
  const std::string base, name = "texture.png";
  std::string uri;
  if (!tg::WriteImageData(&base, &name, &img, /*embedImages=*/true, &uri, nullptr) || uri.empty())
    throw Error("{}: PNG encoding failed", where);
  std::vector<unsigned char> png;
  std::string mime;
  if (!tg::DecodeDataURI(&png, mime, uri, 0, false) || png.empty())
    throw Error("{}: PNG encoding gave no data", where);
  return png;
}

int WrapMode(bool repeat, bool mirror) {
  if (!repeat) return TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
  return mirror ? TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT : TINYGLTF_TEXTURE_WRAP_REPEAT;
}

void AddTextures(tg::Model& model, const Scene& scene, const std::string& path) {
  for (size_t i = 0; i < scene.textures.size(); ++i) {
    const Texture& tex = scene.textures[i];
    const std::string where = fmt::format("{}: texture {} '{}'", path, i, tex.name);
    if (tex.width <= 0 || tex.height <= 0 || tex.rgba.size() != size_t(tex.width) * size_t(tex.height) * 4)
      throw Error("{}: {} bytes for {}x{} RGBA", where, tex.rgba.size(), tex.width, tex.height);
    const std::vector<unsigned char> png = EncodePng(tex, where);
    tg::Image img;
    img.name = tex.name;
    img.mimeType = "image/png";
    img.bufferView = AddView(model, png.data(), png.size(), 0);
    model.images.push_back(img);

    tg::Sampler sampler;
    sampler.wrapS = WrapMode(tex.wrapRepeatS, tex.mirrorS);
    sampler.wrapT = WrapMode(tex.wrapRepeatT, tex.mirrorT);
    sampler.magFilter = tex.nearest ? TINYGLTF_TEXTURE_FILTER_NEAREST : TINYGLTF_TEXTURE_FILTER_LINEAR;
    sampler.minFilter = tex.nearest ? TINYGLTF_TEXTURE_FILTER_NEAREST_MIPMAP_NEAREST
                                    : TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR;
    model.samplers.push_back(sampler);

    tg::Texture t;
    t.name = tex.name;
    t.sampler = int(i);
    t.source = int(i);
    model.textures.push_back(t);
  }
}

tg::TextureInfo TextureRef(int index, int texCoord, size_t nTextures, const std::string& where) {
  tg::TextureInfo info;
  if (index < 0) return info;
  if (size_t(index) >= nTextures) throw Error("{}: texture {} does not exist ({} textures)", where, index, nTextures);
  info.index = index;
  info.texCoord = texCoord;
  return info;
}

void AddMaterials(tg::Model& model, const Scene& scene, const std::string& path) {
  for (size_t i = 0; i < scene.materials.size(); ++i) {
    const Material& src = scene.materials[i];
    const std::string where = fmt::format("{}: material {} '{}'", path, i, src.name);
    tg::Material mat;
    mat.name = src.name;
    tg::PbrMetallicRoughness& pbr = mat.pbrMetallicRoughness;
    pbr.baseColorFactor.assign(src.baseColorFactor.data(), src.baseColorFactor.data() + 4);
    pbr.metallicFactor = src.metallicFactor;
    pbr.roughnessFactor = src.roughnessFactor;
    pbr.baseColorTexture = TextureRef(src.baseColorTexture, src.baseColorTexCoord, scene.textures.size(), where);
    pbr.metallicRoughnessTexture =
        TextureRef(src.metallicRoughnessTexture, src.metallicRoughnessTexCoord, scene.textures.size(), where);
    mat.emissiveTexture = TextureRef(src.emissiveTexture, src.emissiveTexCoord, scene.textures.size(), where);
    const float strength = src.emissiveFactor.maxCoeff();
    const Vec3f emissive = strength > 1 ? Vec3f(src.emissiveFactor / strength) : src.emissiveFactor;
    mat.emissiveFactor = {emissive.x(), emissive.y(), emissive.z()};
    if (strength > 1) {
      tg::Value::Object ext;
      ext["emissiveStrength"] = tg::Value(double(strength));
      mat.extensions["KHR_materials_emissive_strength"] = tg::Value(std::move(ext));
      if (std::find(model.extensionsUsed.begin(), model.extensionsUsed.end(), "KHR_materials_emissive_strength") ==
          model.extensionsUsed.end())
        model.extensionsUsed.push_back("KHR_materials_emissive_strength");
    }
    mat.alphaMode = src.alphaMode == AlphaMode::Mask ? "MASK" : src.alphaMode == AlphaMode::Blend ? "BLEND" : "OPAQUE";
    mat.alphaCutoff = src.alphaCutoff;
    mat.doubleSided = src.doubleSided;
    model.materials.push_back(mat);
  }
}

// The mesh of one object: shared vertex accessors, one primitive per run of equal materials.
int AddMesh(tg::Model& model, const Object& obj, size_t nMaterials, const std::string& path) {
  const TriangleMesh& m = obj.mesh;
  const std::string where = fmt::format("{}: object '{}'", path, obj.path);
  const size_t n = m.positions.size(), nTris = m.TriangleCount();
  if (m.indices.size() % 3 != 0) throw Error("{}: {} indices is not a multiple of 3", where, m.indices.size());
  if (!m.normals.empty() && m.normals.size() != n)
    throw Error("{}: {} normals for {} vertices", where, m.normals.size(), n);
  if (!m.uv0.empty() && m.uv0.size() != n) throw Error("{}: {} uv0 for {} vertices", where, m.uv0.size(), n);
  if (!m.uv1.empty() && m.uv1.size() != n) throw Error("{}: {} uv1 for {} vertices", where, m.uv1.size(), n);
  if (!m.triangleMaterial.empty() && m.triangleMaterial.size() != nTris)
    throw Error("{}: {} triangle materials for {} triangles", where, m.triangleMaterial.size(), nTris);
  for (size_t i = 0; i < m.indices.size(); ++i)
    if (m.indices[i] >= n) throw Error("{}: index {} (element {}) >= vertex count {}", where, m.indices[i], i, n);
  for (size_t i = 0; i < n; ++i)
    if (!m.positions[i].allFinite()) throw Error("{}: position {} is not finite", where, i);

  std::map<std::string, int> attributes;
  attributes["POSITION"] =
      AddAccessor(model, m.positions, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER, true);
  if (!m.normals.empty())
    attributes["NORMAL"] =
        AddAccessor(model, m.normals, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER, false);
  if (!m.uv0.empty())
    attributes["TEXCOORD_0"] =
        AddAccessor(model, m.uv0, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC2, TINYGLTF_TARGET_ARRAY_BUFFER, false);
  if (!m.uv1.empty())
    attributes["TEXCOORD_1"] =
        AddAccessor(model, m.uv1, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC2, TINYGLTF_TARGET_ARRAY_BUFFER, false);

  tg::Mesh mesh;
  mesh.name = obj.path;
  auto materialOf = [&](size_t t) { return m.triangleMaterial.empty() ? -1 : m.triangleMaterial[t]; };
  for (size_t begin = 0; begin < nTris;) {
    const int material = materialOf(begin);
    if (material < -1 || (material >= 0 && size_t(material) >= nMaterials))
      throw Error("{}: triangle {} material {} does not exist ({} materials)", where, begin, material, nMaterials);
    size_t end = begin + 1;
    while (end < nTris && materialOf(end) == material) ++end;
    const std::vector<uint32_t> run(m.indices.begin() + std::ptrdiff_t(3 * begin),
                                    m.indices.begin() + std::ptrdiff_t(3 * end));
    tg::Primitive prim;
    prim.attributes = attributes;
    prim.indices = AddAccessor(model, run, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR,
                               TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER, false);
    prim.material = material;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    mesh.primitives.push_back(prim);
    begin = end;
  }
  model.meshes.push_back(mesh);
  return int(model.meshes.size()) - 1;
}

std::vector<std::string> SplitPath(const std::string& objectPath, const std::string& where) {
  std::vector<std::string> parts;
  size_t start = 0;
  while (true) {
    const size_t slash = objectPath.find('/', start);
    parts.push_back(objectPath.substr(start, slash == std::string::npos ? std::string::npos : slash - start));
    if (parts.back().empty()) throw Error("{}: object path '{}' has an empty component", where, objectPath);
    if (slash == std::string::npos) return parts;
    start = slash + 1;
  }
}

int AddNode(tg::Model& model, const std::string& name, int parent, std::vector<int>& roots) {
  tg::Node node;
  node.name = name;
  model.nodes.push_back(node);
  const int index = int(model.nodes.size()) - 1;
  if (parent < 0) roots.push_back(index);
  else model.nodes[size_t(parent)].children.push_back(index);
  return index;
}

// One node per path component, shared between objects with a common prefix.
void AddObjects(tg::Model& model, const Scene& scene, const std::string& path, std::vector<int>& roots) {
  // Keyed by (parent node, name), not by the whole prefix: memory linear in the path length.
  std::map<std::pair<int, std::string>, int> childOf;
  for (const Object& obj : scene.objects) {
    const std::vector<std::string> parts = SplitPath(obj.path, path);
    int parent = -1;
    for (const std::string& part : parts) {
      auto it = childOf.find({parent, part});
      if (it == childOf.end()) it = childOf.emplace(std::make_pair(parent, part), AddNode(model, part, parent, roots)).first;
      parent = it->second;
    }
    tg::Node& node = model.nodes[size_t(parent)];
    if (node.mesh >= 0) throw Error("{}: object path '{}' appears twice", path, obj.path);
    if (obj.mesh.TriangleCount() == 0) {
      // glTF meshes need at least one primitive with a non-empty accessor.
      Warn("{}: object '{}' has no triangles; written as a node without mesh", path, obj.path);
      continue;
    }
    const int mesh = AddMesh(model, obj, scene.materials.size(), path);
    model.nodes[size_t(parent)].mesh = mesh;
  }
}

void AddLights(tg::Model& model, const Scene& scene, const std::string& path, std::vector<int>& roots) {
  for (size_t i = 0; i < scene.lights.size(); ++i) {
    const Light& src = scene.lights[i];
    const std::string where = fmt::format("{}: light {} '{}'", path, i, src.name);
    tg::Light light;
    light.name = src.name;
    light.color = {src.color.x(), src.color.y(), src.color.z()};
    light.intensity = src.intensity;
    light.range = src.range;
    light.type = src.type == LightType::Point ? "point" : src.type == LightType::Spot ? "spot" : "directional";
    light.spot.innerConeAngle = src.innerConeAngle;
    light.spot.outerConeAngle = src.outerConeAngle;
    model.lights.push_back(light);

    const Vec3d dir = src.direction.cast<double>();
    if (!(dir.norm() > 0) || !dir.allFinite() || !src.position.allFinite())
      throw Error("{}: position or direction is not finite or the direction is zero", where);
    // The node's -Z axis is the direction the light travels (KHR_lights_punctual).
    const Eigen::Quaterniond q = Eigen::Quaterniond::FromTwoVectors(Vec3d(0, 0, -1), dir.normalized());
    const int index = AddNode(model, src.name.empty() ? fmt::format("light{}", i) : src.name, -1, roots);
    tg::Node& node = model.nodes[size_t(index)];
    node.translation = {src.position.x(), src.position.y(), src.position.z()};
    node.rotation = {q.x(), q.y(), q.z(), q.w()};
    tg::Value::Object ext;
    ext["light"] = tg::Value(int(i));
    node.extensions["KHR_lights_punctual"] = tg::Value(std::move(ext));
  }
}

void AddCameras(tg::Model& model, const Scene& scene, const std::string& path, std::vector<int>& roots) {
  for (size_t i = 0; i < scene.cameras.size(); ++i) {
    const SceneCamera& src = scene.cameras[i];
    if (!src.worldFromCamera.allFinite()) throw Error("{}: camera {} '{}': transform is not finite", path, i, src.name);
    tg::Camera cam;
    cam.name = src.name;
    if (src.perspective) {
      cam.type = "perspective";
      cam.perspective.yfov = src.yfov;
      cam.perspective.aspectRatio = src.aspectRatio;
      cam.perspective.znear = src.znear;
      cam.perspective.zfar = src.zfar;
    } else {
      cam.type = "orthographic";
      cam.orthographic.xmag = src.xmag;
      cam.orthographic.ymag = src.ymag;
      cam.orthographic.znear = src.znear;
      cam.orthographic.zfar = src.zfar;
    }
    model.cameras.push_back(cam);
    const int index = AddNode(model, src.name.empty() ? fmt::format("camera{}", i) : src.name, -1, roots);
    tg::Node& node = model.nodes[size_t(index)];
    node.camera = int(i);
    node.matrix.assign(src.worldFromCamera.data(), src.worldFromCamera.data() + 16);  // column-major, as glTF
  }
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  return std::equal(suffix.rbegin(), suffix.rend(), s.rbegin(),
                    [](char a, char b) { return std::tolower(uint8_t(a)) == std::tolower(uint8_t(b)); });
}

}  // namespace

void SaveGltf(const Scene& scene, const std::string& path) {
  tg::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "smoe";
  model.buffers.resize(1);
  std::vector<int> roots;
  AddTextures(model, scene, path);
  AddMaterials(model, scene, path);
  AddObjects(model, scene, path, roots);
  AddLights(model, scene, path, roots);
  AddCameras(model, scene, path, roots);
  tg::Scene root;
  root.nodes = roots;
  model.scenes.push_back(root);
  model.defaultScene = 0;
  if (model.buffers[0].data.empty()) model.buffers.clear();  // a buffer needs byteLength >= 1

  const bool binary = EndsWith(path, ".glb");
  // Serialised in memory, then written through the atomic writer, which checks every byte
  // (a full disk or a file-size limit is an error, never a truncated file under the final name).
  std::ostringstream bytes;
  tg::TinyGLTF writer;
  bool ok = false;
  try {
    ok = writer.WriteGltfSceneToStream(&model, bytes, /*prettyPrint=*/!binary, binary);
  } catch (const std::exception& e) {
    throw Error("{}: glTF writing failed: {}", path, e.what());
  }
  if (!ok || !bytes) throw Error("{}: glTF serialisation failed", path);
  WriteFileAtomically(path, bytes.str());
}

}  // namespace smoe
