// glTF 2.0 reader: a .gltf (external or data: URI buffers) or .glb file in, a Scene flattened
// to world space out (PIPELINE.md "Objects"). tinygltf 2.7 parses the JSON, loads buffers and
// decodes images; everything it leaves unchecked is validated here before it is read: accessor
// and bufferView ranges, index ranges, transforms, finiteness. Sparse accessors and morph
// targets are applied here (tinygltf only parses them). References are to the glTF 2.0
// specification (Khronos, version 2.0.1) by section name.
//
// Choices the spec leaves open:
// - Triangle strips and fans are converted to triangle lists (spec "Meshes": strip triangle i
//   is {v_i, v_{i+1+i%2}, v_{i+2-i%2}}, fan triangle i is {v_{i+1}, v_{i+2}, v_0}); points and
//   lines are errors.
// - Consecutive primitives of one mesh that use the very same attribute accessors share their
//   vertices (the writer emits one primitive per material run over shared vertex accessors).
// - Skins are ignored (warning): a skinned mesh is placed by its node transform, its bind pose.
// - MIRRORED_REPEAT maps to wrapRepeat = true and mirror = true.
// - A vertex normal that is absent, zero or not finite becomes the area-weighted mean of the
//   normals of the faces around the vertex (+Z for a vertex on no face of non-zero area).
#include "smoe/scene/gltf.h"

#include <tiny_gltf.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <utility>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"

namespace smoe {
namespace {

namespace tg = tinygltf;

// Extensions whose effect this reader implements, so that files requiring them load.
const std::set<std::string> kSupportedRequired = {"KHR_lights_punctual", "KHR_mesh_quantization",
                                                  "KHR_materials_emissive_strength"};

// tinygltf's multi-line messages as one line.
std::string OneLine(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '\n' || c == '\r') {
      if (!out.empty() && out.back() != ' ') out += "; ";
    } else {
      out += c;
    }
  }
  while (!out.empty() && (out.back() == ' ' || out.back() == ';')) out.pop_back();
  return out;
}

// "mesh 2 'Body'" or "mesh 2" when unnamed: the element part of every error message.
std::string Label(const char* kind, size_t index, const std::string& name) {
  return name.empty() ? fmt::format("{} {}", kind, index) : fmt::format("{} {} '{}'", kind, index, name);
}

// ---------------------------------------------------------------------------------------------
// Parsing with tinygltf

// Image decoding goes through this callback so that an image that cannot be decoded (a missing
// file, an unknown format, a bufferView outside its buffer) is recorded instead of failing the
// whole file: it is an error only when a material uses it.
struct ImageLoadState {
  const tg::Model* model = nullptr;
  std::vector<std::string> problems;  // per image index, empty = decoded
};

bool DecodeImageCallback(tg::Image* image, const int imageIndex, std::string* /*err*/, std::string* /*warn*/,
                         int /*reqWidth*/, int /*reqHeight*/, const unsigned char* bytes, int size, void* user) {
  auto* state = static_cast<ImageLoadState*>(user);
  if (imageIndex < 0) return true;
  if (state->problems.size() <= size_t(imageIndex)) state->problems.resize(size_t(imageIndex) + 1);
  std::string& problem = state->problems[size_t(imageIndex)];
  // tinygltf passes bufferView bytes without checking them against the buffer; only the
  // pointer was formed, nothing was read yet.
  if (image->bufferView >= 0) {
    const tg::BufferView& view = state->model->bufferViews[size_t(image->bufferView)];
    const tg::Buffer& buffer = state->model->buffers[size_t(view.buffer)];
    if (view.byteOffset > buffer.data.size() || view.byteLength > buffer.data.size() - view.byteOffset) {
      problem = fmt::format("bufferView {} (offset {}, {} bytes) exceeds buffer {} ({} bytes)", image->bufferView,
                            view.byteOffset, view.byteLength, view.buffer, buffer.data.size());
      return true;
    }
  }
  if (size <= 0 || bytes == nullptr) {
    problem = "no image data";
    return true;
  }
  std::string err, warn;
  // A null user pointer selects tinygltf's defaults: stb_image, expanded to 4 channels.
  if (!tg::LoadImageData(image, imageIndex, &err, &warn, 0, 0, bytes, size, nullptr)) {
    problem = err.empty() ? "cannot decode image" : OneLine(err);
    image->image.clear();
  }
  return true;
}

// The JSON chunk of a GLB (spec "GLB File Format Specification": a 12-byte header, then chunks
// of uint32 length, uint32 type, data; the first is JSON, type 0x4E4F534A); empty when the
// header is malformed (tinygltf then says why).
std::string GlbJson(const std::string& bytes) {
  if (bytes.size() < 20) return {};
  uint32_t length = 0, type = 0;
  std::memcpy(&length, bytes.data() + 12, 4);
  std::memcpy(&type, bytes.data() + 16, 4);
  if (type != 0x4E4F534Au || length > bytes.size() - 20) return {};
  return bytes.substr(20, length);
}

// What tinygltf would accept with another meaning, or could not parse at all, is refused here
// naming the element: JSON nested deeper than kMaxJsonDepth (its recursive parser would
// overflow the stack), and indices and offsets that are not non-negative integers (tinygltf
// reads a string "0" as absent and a negative offset as 0).
constexpr int kMaxJsonDepth = 128;

void CheckGltfJson(const std::string& text, const std::string& path) {
  int depth = 0;
  bool inString = false, escaped = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (inString) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') inString = false;
    } else if (c == '"') {
      inString = true;
    } else if (c == '[' || c == '{') {
      if (++depth > kMaxJsonDepth)
        throw Error("{}: the glTF JSON nests deeper than {} levels (at byte {}); refused", path, kMaxJsonDepth, i);
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return;  // tinygltf reports the syntax error
  const auto index = [&](const nlohmann::json& v, const std::string& where, int64_t min) {
    if (!v.is_number_integer() || v.get<int64_t>() < min)
      throw Error("{}: {} is {}, not an integer >= {}", path, where, v.dump().substr(0, 40), min);
  };
  const auto each = [&](const char* array, const auto& check) {
    const auto it = j.find(array);
    if (it == j.end()) return;
    if (!it->is_array()) throw Error("{}: '{}' is not an array", path, array);
    for (size_t i = 0; i < it->size(); ++i)
      if ((*it)[i].is_object()) check((*it)[i], fmt::format("{}[{}]", array, i));
  };
  const auto field = [&](const nlohmann::json& o, const std::string& where, const char* key, int64_t min) {
    if (const auto f = o.find(key); f != o.end()) index(*f, where + "." + key, min);
  };
  const auto list = [&](const nlohmann::json& o, const std::string& where, const char* key) {
    const auto f = o.find(key);
    if (f == o.end()) return;
    if (!f->is_array()) throw Error("{}: {}.{} is not an array", path, where, key);
    for (size_t i = 0; i < f->size(); ++i) index((*f)[i], fmt::format("{}.{}[{}]", where, key, i), 0);
  };
  if (const auto sc = j.find("scene"); sc != j.end()) index(*sc, "scene", 0);
  each("scenes", [&](const nlohmann::json& o, const std::string& w) { list(o, w, "nodes"); });
  each("nodes", [&](const nlohmann::json& o, const std::string& w) {
    field(o, w, "mesh", 0), field(o, w, "camera", 0), field(o, w, "skin", 0);
    list(o, w, "children");
  });
  each("bufferViews", [&](const nlohmann::json& o, const std::string& w) {
    field(o, w, "buffer", 0), field(o, w, "byteOffset", 0), field(o, w, "byteLength", 1), field(o, w, "byteStride", 4);
  });
  each("accessors", [&](const nlohmann::json& o, const std::string& w) {
    field(o, w, "bufferView", 0), field(o, w, "byteOffset", 0), field(o, w, "count", 1);
  });
  each("meshes", [&](const nlohmann::json& o, const std::string& w) {
    const auto prims = o.find("primitives");
    if (prims == o.end() || !prims->is_array()) return;
    for (size_t i = 0; i < prims->size(); ++i)
      if ((*prims)[i].is_object()) {
        const std::string pw = fmt::format("{}.primitives[{}]", w, i);
        field((*prims)[i], pw, "indices", 0), field((*prims)[i], pw, "material", 0), field((*prims)[i], pw, "mode", 0);
      }
  });
}

// Loads the file with tinygltf (binary when it starts with the GLB magic, whatever its name),
// from memory: smoe reads the file itself (a regular file only, at most 4 GiB, tinygltf's
// limit) so that the JSON is checked before tinygltf parses it.
void ParseFile(const std::string& path, tg::Model& model, ImageLoadState& images) {
  RequireRegularFile(path);
  std::error_code ec;
  const uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) throw Error("{}: cannot open file", path);
  if (size >= (uintmax_t(1) << 32)) throw Error("{}: {} bytes; glTF files of 4 GiB or more are not read", path, size);
  const std::string bytes = ReadFile(path);
  const bool binary = bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0;
  CheckGltfJson(binary ? GlbJson(bytes) : bytes, path);
  tg::TinyGLTF loader;
  images.model = &model;
  loader.SetImageLoader(&DecodeImageCallback, &images);
  std::string err, warn;
  bool ok = false;
  const std::string baseDir = std::filesystem::path(path).parent_path().string();
  try {
    ok = binary ? loader.LoadBinaryFromMemory(&model, &err, &warn, reinterpret_cast<const unsigned char*>(bytes.data()),
                                              unsigned(bytes.size()), baseDir)
                : loader.LoadASCIIFromString(&model, &err, &warn, bytes.data(), unsigned(bytes.size()), baseDir);
  } catch (const std::exception& e) {
    // tinygltf indexes with .at() in places; malformed files surface as exceptions.
    throw Error("{}: cannot load as glTF 2.0 {}: {}", path, binary ? "binary (.glb)" : "JSON (.gltf)", e.what());
  }
  if (!ok) {
    throw Error("{}: cannot load as glTF 2.0 {}: {}", path, binary ? "binary (.glb)" : "JSON (.gltf)",
                err.empty() ? "unknown error" : OneLine(err));
  }
  if (!err.empty()) Warn("{}: {}", path, OneLine(err));
  if (!warn.empty()) Warn("{}: {}", path, OneLine(warn));
  if (model.asset.version.rfind("2.", 0) != 0)
    throw Error("{}: asset.version '{}' is not glTF 2.x", path, model.asset.version);
}

void CheckExtensions(const std::string& path, const tg::Model& model) {
  for (const std::string& ext : model.extensionsRequired) {
    if (kSupportedRequired.count(ext)) continue;
    std::string supported;
    for (const std::string& s : kSupportedRequired) supported += (supported.empty() ? "" : ", ") + s;
    throw Error("{}: extensionsRequired '{}' is not supported (supported: {})", path, ext, supported);
  }
}

// What every conversion step reads and where errors point.
struct Loader {
  std::string path;
  const tg::Model& model;
  const ImageLoadState& images;
  Scene& scene;
  std::vector<int> sceneTexture;  // glTF texture index -> Scene::textures index, -2 = not converted
  bool warnedSkin = false;
  bool warnedTexCoord = false;
  bool warnedTextureTransform = false;

  template <typename... Args>
  [[noreturn]] void Fail(const std::string& where, fmt::format_string<Args...> f, Args&&... args) const {
    throw Error("{}: {}: {}", path, where, fmt::format(f, std::forward<Args>(args)...));
  }
};

// ---------------------------------------------------------------------------------------------
// Accessors (spec "Accessors", "Sparse Accessors")

// Elements of an accessor converted to double (exact for every glTF component type).
struct AccessorData {
  size_t count = 0;
  int nComponents = 0;
  std::vector<double> values;  // count * nComponents
  double at(size_t i, int c) const { return values[i * size_t(nComponents) + size_t(c)]; }
};

int ComponentSize(int componentType) {
  switch (componentType) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
    default: return 0;  // INT and DOUBLE are not glTF 2.0 accessor component types
  }
}

int ComponentCount(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return 1;
    case TINYGLTF_TYPE_VEC2: return 2;
    case TINYGLTF_TYPE_VEC3: return 3;
    case TINYGLTF_TYPE_VEC4: return 4;
    case TINYGLTF_TYPE_MAT2: return 4;
    case TINYGLTF_TYPE_MAT3: return 9;
    case TINYGLTF_TYPE_MAT4: return 16;
    default: return 0;
  }
}

const char* TypeName(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return "SCALAR";
    case TINYGLTF_TYPE_VEC2: return "VEC2";
    case TINYGLTF_TYPE_VEC3: return "VEC3";
    case TINYGLTF_TYPE_VEC4: return "VEC4";
    default: return "matrix";
  }
}

// One component, with the spec's normalized-integer conversion (f = max(c / 127, -1) for
// signed bytes, c / 255 for unsigned bytes, and likewise with 32767 / 65535 for shorts).
double ReadComponent(const unsigned char* p, int componentType, bool normalized) {
  switch (componentType) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      int8_t v;
      std::memcpy(&v, p, 1);
      return normalized ? std::max(v / 127.0, -1.0) : double(v);
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return normalized ? p[0] / 255.0 : double(p[0]);
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      int16_t v;
      std::memcpy(&v, p, 2);
      return normalized ? std::max(v / 32767.0, -1.0) : double(v);
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      uint16_t v;
      std::memcpy(&v, p, 2);
      return normalized ? v / 65535.0 : double(v);
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      uint32_t v;
      std::memcpy(&v, p, 4);
      return double(v);
    }
    default: {
      float v;
      std::memcpy(&v, p, 4);
      return double(v);
    }
  }
}

// True when count elements of elemSize bytes, stride bytes apart from offset, end by limit.
bool RangeFits(size_t offset, size_t count, size_t elemSize, size_t stride, size_t limit) {
  if (count == 0) return offset <= limit;
  if (offset > limit || elemSize > limit - offset) return false;
  return count - 1 <= (limit - offset - elemSize) / stride;
}

// Bytes of bufferView `viewIndex` after checking that count elements lie inside it and that the
// view lies inside its buffer, BEFORE anything is read.
const unsigned char* ViewBytes(const Loader& ld, int viewIndex, size_t byteOffset, size_t count, size_t elemSize,
                               size_t stride, const std::string& where) {
  const tg::Model& m = ld.model;
  if (viewIndex < 0 || size_t(viewIndex) >= m.bufferViews.size())
    ld.Fail(where, "bufferView {} does not exist ({} bufferViews)", viewIndex, m.bufferViews.size());
  const tg::BufferView& view = m.bufferViews[size_t(viewIndex)];
  if (view.buffer < 0 || size_t(view.buffer) >= m.buffers.size())
    ld.Fail(where, "bufferView {} names buffer {} which does not exist", viewIndex, view.buffer);
  const tg::Buffer& buffer = m.buffers[size_t(view.buffer)];
  if (view.byteOffset > buffer.data.size() || view.byteLength > buffer.data.size() - view.byteOffset)
    ld.Fail(where, "bufferView {} (offset {}, {} bytes) exceeds buffer {} ({} bytes)", viewIndex, view.byteOffset,
            view.byteLength, view.buffer, buffer.data.size());
  if (!RangeFits(byteOffset, count, elemSize, stride, view.byteLength))
    ld.Fail(where, "{} elements of {} bytes with stride {} from offset {} exceed bufferView {} ({} bytes)", count,
            elemSize, stride, byteOffset, viewIndex, view.byteLength);
  return buffer.data.data() + view.byteOffset;
}

// Integer indices (spec: UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT) of a sparse accessor.
std::vector<size_t> ReadSparseIndices(const Loader& ld, const tg::Accessor& acc, const std::string& where) {
  const auto& s = acc.sparse.indices;
  const int size = ComponentSize(s.componentType);
  if (s.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
      s.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
      s.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
    ld.Fail(where, "sparse indices component type {} is not an unsigned integer type", s.componentType);
  if (s.byteOffset < 0) ld.Fail(where, "sparse indices byteOffset {} is negative", s.byteOffset);
  const size_t n = size_t(acc.sparse.count);
  const unsigned char* base = ViewBytes(ld, s.bufferView, size_t(s.byteOffset), n, size_t(size), size_t(size),
                                        where + " sparse indices");
  std::vector<size_t> out(n);
  for (size_t i = 0; i < n; ++i) {
    out[i] = size_t(ReadComponent(base + size_t(s.byteOffset) + i * size_t(size), s.componentType, false));
    if (out[i] >= acc.count)
      ld.Fail(where, "sparse index {} (element {}) >= accessor count {}", out[i], i, acc.count);
  }
  return out;
}

// Reads accessor `index` of `expectedType` as doubles: strided elements of its bufferView (or
// zeros without one), then the sparse substitution (spec "Sparse Accessors").
AccessorData ReadAccessor(const Loader& ld, int index, int expectedType, const std::string& where) {
  const tg::Model& m = ld.model;
  if (index < 0 || size_t(index) >= m.accessors.size())
    ld.Fail(where, "accessor {} does not exist ({} accessors)", index, m.accessors.size());
  const tg::Accessor& acc = m.accessors[size_t(index)];
  const std::string at = fmt::format("{} accessor {}", where, index);
  if (acc.type != expectedType)
    ld.Fail(at, "type {} where {} is required", TypeName(acc.type), TypeName(expectedType));
  const int compSize = ComponentSize(acc.componentType);
  if (compSize == 0) ld.Fail(at, "component type {} is not a glTF 2.0 accessor component type", acc.componentType);

  AccessorData out;
  out.count = acc.count;
  out.nComponents = ComponentCount(acc.type);
  const size_t elemSize = size_t(compSize) * size_t(out.nComponents);
  if (acc.bufferView < 0) {
    // Zero-initialised accessors have no bytes to bound their count; refuse absurd sizes.
    if (acc.count > (size_t(1) << 26)) ld.Fail(at, "count {} is too large for an accessor without bufferView", acc.count);
    out.values.assign(acc.count * size_t(out.nComponents), 0.0);
  } else {
    const tg::BufferView* view =
        size_t(acc.bufferView) < m.bufferViews.size() ? &m.bufferViews[size_t(acc.bufferView)] : nullptr;
    const size_t stride = view && view->byteStride ? view->byteStride : elemSize;
    if (stride < elemSize) ld.Fail(at, "byteStride {} is smaller than the element size {}", stride, elemSize);
    const unsigned char* base = ViewBytes(ld, acc.bufferView, acc.byteOffset, acc.count, elemSize, stride, at);
    out.values.resize(acc.count * size_t(out.nComponents));
    for (size_t i = 0; i < acc.count; ++i) {
      const unsigned char* e = base + acc.byteOffset + i * stride;
      for (int c = 0; c < out.nComponents; ++c)
        out.values[i * size_t(out.nComponents) + size_t(c)] =
            ReadComponent(e + size_t(c) * size_t(compSize), acc.componentType, acc.normalized);
    }
  }

  if (acc.sparse.isSparse) {
    if (acc.sparse.count < 1 || size_t(acc.sparse.count) > acc.count)
      ld.Fail(at, "sparse count {} is not in [1, {}]", acc.sparse.count, acc.count);
    const std::vector<size_t> targets = ReadSparseIndices(ld, acc, at);
    if (acc.sparse.values.byteOffset < 0) ld.Fail(at, "sparse values byteOffset {} is negative", acc.sparse.values.byteOffset);
    const size_t valuesOffset = size_t(acc.sparse.values.byteOffset);
    const unsigned char* base = ViewBytes(ld, acc.sparse.values.bufferView, valuesOffset, targets.size(), elemSize,
                                          elemSize, at + " sparse values");
    for (size_t i = 0; i < targets.size(); ++i)
      for (int c = 0; c < out.nComponents; ++c)
        out.values[targets[i] * size_t(out.nComponents) + size_t(c)] = ReadComponent(
            base + valuesOffset + i * elemSize + size_t(c) * size_t(compSize), acc.componentType, acc.normalized);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Primitives (spec "Meshes", "Morph Targets")

// Vertex attributes of one primitive in the mesh's local space.
struct Vertices {
  std::vector<Vec3d> positions, normals;  // normals empty when absent
  std::vector<Vec2f> uv0, uv1;            // empty when absent
};

int AttributeAccessor(const std::map<std::string, int>& attributes, const char* name) {
  auto it = attributes.find(name);
  return it == attributes.end() ? -1 : it->second;
}

std::vector<Vec3d> ToVec3(const AccessorData& a) {
  std::vector<Vec3d> v(a.count);
  for (size_t i = 0; i < a.count; ++i) v[i] = Vec3d(a.at(i, 0), a.at(i, 1), a.at(i, 2));
  return v;
}

std::vector<Vec2f> ToVec2(const Loader& ld, const AccessorData& a, const std::string& where) {
  std::vector<Vec2f> v(a.count);
  for (size_t i = 0; i < a.count; ++i) {
    v[i] = Vec2f(float(a.at(i, 0)), float(a.at(i, 1)));
    if (!v[i].allFinite()) ld.Fail(where, "texture coordinate {} is not finite", i);
  }
  return v;
}

// Reads POSITION, NORMAL, TEXCOORD_0/1 and adds the morph target displacements weighted by the
// node's (else the mesh's) default weights.
Vertices ReadVertices(const Loader& ld, const tg::Primitive& prim, const std::vector<double>& weights,
                      const std::string& where) {
  Vertices v;
  const int posIndex = AttributeAccessor(prim.attributes, "POSITION");
  if (posIndex < 0) ld.Fail(where, "has no POSITION attribute");
  v.positions = ToVec3(ReadAccessor(ld, posIndex, TINYGLTF_TYPE_VEC3, where + " POSITION"));
  const size_t n = v.positions.size();
  auto checkCount = [&](const AccessorData& a, const char* name) {
    if (a.count != n) ld.Fail(where, "{} has {} elements but POSITION has {}", name, a.count, n);
    return a;
  };
  if (int i = AttributeAccessor(prim.attributes, "NORMAL"); i >= 0)
    v.normals = ToVec3(checkCount(ReadAccessor(ld, i, TINYGLTF_TYPE_VEC3, where + " NORMAL"), "NORMAL"));
  if (int i = AttributeAccessor(prim.attributes, "TEXCOORD_0"); i >= 0)
    v.uv0 = ToVec2(ld, checkCount(ReadAccessor(ld, i, TINYGLTF_TYPE_VEC2, where + " TEXCOORD_0"), "TEXCOORD_0"),
                   where + " TEXCOORD_0");
  if (int i = AttributeAccessor(prim.attributes, "TEXCOORD_1"); i >= 0)
    v.uv1 = ToVec2(ld, checkCount(ReadAccessor(ld, i, TINYGLTF_TYPE_VEC2, where + " TEXCOORD_1"), "TEXCOORD_1"),
                   where + " TEXCOORD_1");

  if (!weights.empty() && weights.size() != prim.targets.size())
    ld.Fail(where, "{} morph weights for {} morph targets", weights.size(), prim.targets.size());
  for (size_t t = 0; t < prim.targets.size() && t < weights.size(); ++t) {
    const double w = weights[t];
    if (w == 0) continue;
    if (!std::isfinite(w)) ld.Fail(where, "morph weight {} is not finite", t);
    const std::string at = fmt::format("{} morph target {}", where, t);
    if (int i = AttributeAccessor(prim.targets[t], "POSITION"); i >= 0) {
      const AccessorData d = checkCount(ReadAccessor(ld, i, TINYGLTF_TYPE_VEC3, at + " POSITION"), "morph POSITION");
      for (size_t k = 0; k < n; ++k) v.positions[k] += w * Vec3d(d.at(k, 0), d.at(k, 1), d.at(k, 2));
    }
    if (int i = AttributeAccessor(prim.targets[t], "NORMAL"); i >= 0 && !v.normals.empty()) {
      const AccessorData d = checkCount(ReadAccessor(ld, i, TINYGLTF_TYPE_VEC3, at + " NORMAL"), "morph NORMAL");
      for (size_t k = 0; k < n; ++k) v.normals[k] += w * Vec3d(d.at(k, 0), d.at(k, 1), d.at(k, 2));
    }
    const char* uvNames[2] = {"TEXCOORD_0", "TEXCOORD_1"};
    std::vector<Vec2f>* uvs[2] = {&v.uv0, &v.uv1};
    for (int u = 0; u < 2; ++u) {
      if (int i = AttributeAccessor(prim.targets[t], uvNames[u]); i >= 0 && !uvs[u]->empty()) {
        const AccessorData d = checkCount(ReadAccessor(ld, i, TINYGLTF_TYPE_VEC2, at + " " + uvNames[u]), uvNames[u]);
        for (size_t k = 0; k < n; ++k) (*uvs[u])[k] += float(w) * Vec2f(float(d.at(k, 0)), float(d.at(k, 1)));
      }
    }
  }
  for (size_t k = 0; k < n; ++k)
    if (!v.positions[k].allFinite()) ld.Fail(where, "POSITION {} is not finite", k);
  return v;
}

const char* ModeName(int mode) {
  switch (mode) {
    case TINYGLTF_MODE_POINTS: return "points";
    case TINYGLTF_MODE_LINE: return "lines";
    case TINYGLTF_MODE_LINE_LOOP: return "line loop";
    case TINYGLTF_MODE_LINE_STRIP: return "line strip";
    default: return "unknown";
  }
}

// Triangle list (3 indices per triangle) of a primitive over vertexCount vertices, from its
// index accessor or, without one, the vertices in order; strips and fans are unrolled.
std::vector<uint32_t> ReadTriangles(const Loader& ld, const tg::Primitive& prim, size_t vertexCount,
                                    const std::string& where) {
  const int mode = prim.mode < 0 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
  if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP && mode != TINYGLTF_MODE_TRIANGLE_FAN)
    ld.Fail(where, "mode {} ({}) is not supported; only triangles (modes 4, 5, 6)", mode, ModeName(mode));

  std::vector<uint32_t> order;
  if (prim.indices >= 0) {
    const std::string at = where + " indices";
    if (size_t(prim.indices) < ld.model.accessors.size()) {
      const tg::Accessor& acc = ld.model.accessors[size_t(prim.indices)];
      if (acc.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
          acc.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
          acc.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
        ld.Fail(at + fmt::format(" accessor {}", prim.indices), "component type {} is not an unsigned integer type",
                acc.componentType);
    }
    const AccessorData idx = ReadAccessor(ld, prim.indices, TINYGLTF_TYPE_SCALAR, at);
    order.resize(idx.count);
    for (size_t i = 0; i < idx.count; ++i) {
      const double v = idx.values[i];
      if (v >= double(vertexCount))
        ld.Fail(at + fmt::format(" accessor {}", prim.indices), "index {} (element {}) >= vertex count {}", v, i,
                vertexCount);
      order[i] = uint32_t(v);
    }
  } else {
    if (vertexCount > size_t(UINT32_MAX)) ld.Fail(where, "{} vertices exceed 32-bit indices", vertexCount);
    order.resize(vertexCount);
    for (size_t i = 0; i < vertexCount; ++i) order[i] = uint32_t(i);
  }

  if (mode == TINYGLTF_MODE_TRIANGLES) {
    if (order.size() % 3 != 0)
      ld.Fail(where, "{} {} is not a multiple of 3 for triangles", prim.indices >= 0 ? "index count" : "vertex count",
              order.size());
    return order;
  }
  std::vector<uint32_t> tris;
  const size_t nTris = order.size() >= 3 ? order.size() - 2 : 0;
  tris.reserve(nTris * 3);
  for (size_t i = 0; i < nTris; ++i) {
    if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
      tris.insert(tris.end(), {order[i], order[i + 1 + i % 2], order[i + 2 - i % 2]});
    } else {
      tris.insert(tris.end(), {order[i + 1], order[i + 2], order[0]});
    }
  }
  return tris;
}

// ---------------------------------------------------------------------------------------------
// Objects: primitives concatenated in world space

// Normal matrix: the cofactor matrix det(M) M^-T (columns m1 x m2, m2 x m0, m0 x m1), signed by
// det so that it equals |det| M^-T: it is defined for singular M (giving zero normals, which
// are then regenerated) and only differs from the inverse transpose by a positive scale.
Mat3d NormalMatrix(const Mat3d& m) {
  Mat3d c;
  c.col(0) = m.col(1).cross(m.col(2));
  c.col(1) = m.col(2).cross(m.col(0));
  c.col(2) = m.col(0).cross(m.col(1));
  return m.determinant() < 0 ? Mat3d(-c) : c;
}

// Appends the primitive's vertices transformed to world space; marks those without a usable
// normal (1 = absent, 2 = zero or not finite).
void AppendVertices(const Loader& ld, TriangleMesh& mesh, std::vector<uint8_t>& needsNormal, const Vertices& v,
                    const Mat4d& world, const std::string& where) {
  const size_t base = mesh.positions.size();
  const size_t n = v.positions.size();
  const Mat3d normalMatrix = NormalMatrix(world.topLeftCorner<3, 3>());
  mesh.positions.resize(base + n);
  mesh.normals.resize(base + n, Vec3f::Zero());
  needsNormal.resize(base + n, 0);
  for (size_t i = 0; i < n; ++i) {
    mesh.positions[base + i] = TransformPoint(world, v.positions[i]).cast<float>();
    if (!mesh.positions[base + i].allFinite()) ld.Fail(where, "POSITION {} is not finite in world space (as float)", i);
    if (v.normals.empty()) {
      needsNormal[base + i] = 1;
    } else {
      const Vec3d nw = normalMatrix * v.normals[i];
      const double len = nw.norm();
      if (len > 0 && std::isfinite(len)) mesh.normals[base + i] = (nw / len).cast<float>();
      else needsNormal[base + i] = 2;
    }
  }
  // uv arrays exist for the whole mesh once any primitive has them; others get zeros.
  auto appendUv = [&](std::vector<Vec2f>& dst, const std::vector<Vec2f>& src) {
    if (src.empty() && dst.empty()) return;
    dst.resize(base, Vec2f::Zero());
    if (src.empty()) dst.resize(base + n, Vec2f::Zero());
    else dst.insert(dst.end(), src.begin(), src.end());
  };
  appendUv(mesh.uv0, v.uv0);
  appendUv(mesh.uv1, v.uv1);
}

// Area-weighted vertex normals (sum of unnormalised face normals) for the marked vertices;
// returns how many had a degenerate (not absent) normal.
size_t FillMissingNormals(TriangleMesh& mesh, const std::vector<uint8_t>& needsNormal) {
  size_t nMarked = 0, nDegenerate = 0;
  for (uint8_t f : needsNormal) nMarked += f != 0, nDegenerate += f == 2;
  if (nMarked == 0) return 0;
  std::vector<Vec3d> sum(mesh.positions.size(), Vec3d::Zero());
  for (size_t t = 0; t < mesh.TriangleCount(); ++t) {
    const uint32_t a = mesh.indices[3 * t], b = mesh.indices[3 * t + 1], c = mesh.indices[3 * t + 2];
    const Vec3d pa = mesh.positions[a].cast<double>();
    const Vec3d faceNormal = (mesh.positions[b].cast<double>() - pa).cross(mesh.positions[c].cast<double>() - pa);
    for (uint32_t v : {a, b, c})
      if (needsNormal[v]) sum[v] += faceNormal;
  }
  for (size_t v = 0; v < sum.size(); ++v) {
    if (!needsNormal[v]) continue;
    const double len = sum[v].norm();
    mesh.normals[v] = len > 0 && std::isfinite(len) ? (sum[v] / len).cast<float>() : Vec3f(0, 0, 1);
  }
  return nDegenerate;
}

// Object of one mesh node: every primitive in world space, concatenated.
Object BuildObject(Loader& ld, int nodeIndex, const Mat4d& world) {
  const tg::Model& m = ld.model;
  const tg::Node& node = m.nodes[size_t(nodeIndex)];
  const std::string nodeLabel = Label("node", size_t(nodeIndex), node.name);
  if (node.mesh < 0 || size_t(node.mesh) >= m.meshes.size())
    ld.Fail(nodeLabel, "mesh {} does not exist ({} meshes)", node.mesh, m.meshes.size());
  const tg::Mesh& mesh = m.meshes[size_t(node.mesh)];
  if (node.skin >= 0 && !ld.warnedSkin) {
    Warn("{}: {}: skin ignored; the mesh is placed by its node transform (bind pose)", ld.path, nodeLabel);
    ld.warnedSkin = true;
  }
  const std::vector<double>& weights = node.weights.empty() ? mesh.weights : node.weights;
  const bool flip = world.topLeftCorner<3, 3>().determinant() < 0;

  Object obj;
  obj.nodeIndex = nodeIndex;
  TriangleMesh& out = obj.mesh;
  std::vector<uint8_t> needsNormal;
  // Vertex blocks of earlier primitives, keyed by their attribute and morph target accessors.
  std::vector<std::pair<const tg::Primitive*, std::pair<size_t, size_t>>> blocks;
  for (size_t p = 0; p < mesh.primitives.size(); ++p) {
    const tg::Primitive& prim = mesh.primitives[p];
    const std::string where = fmt::format("{} primitive {}", Label("mesh", size_t(node.mesh), mesh.name), p);
    if (prim.material >= 0 && size_t(prim.material) >= m.materials.size())
      ld.Fail(where, "material {} does not exist ({} materials)", prim.material, m.materials.size());
    size_t base = 0, count = 0;
    bool shared = false;
    for (const auto& [other, range] : blocks) {
      if (other->attributes == prim.attributes && other->targets == prim.targets) {
        std::tie(base, count) = range;
        shared = true;
        break;
      }
    }
    if (!shared) {
      const Vertices v = ReadVertices(ld, prim, weights, where);
      base = out.positions.size();
      count = v.positions.size();
      if (base + count > size_t(UINT32_MAX)) ld.Fail(where, "object exceeds 2^32 vertices");
      AppendVertices(ld, out, needsNormal, v, world, where);
      blocks.push_back({&prim, {base, count}});
    }
    const std::vector<uint32_t> tris = ReadTriangles(ld, prim, count, where);
    for (size_t t = 0; t + 2 < tris.size(); t += 3) {
      // A mirroring transform reverses the winding; swapping two corners restores it.
      const uint32_t a = tris[t], b = tris[t + (flip ? 2 : 1)], c = tris[t + (flip ? 1 : 2)];
      out.indices.insert(out.indices.end(), {uint32_t(base + a), uint32_t(base + b), uint32_t(base + c)});
      out.triangleMaterial.push_back(prim.material);
    }
  }
  if (const size_t nDegenerate = FillMissingNormals(out, needsNormal); nDegenerate > 0)
    Warn("{}: {}: {} degenerate normals replaced by face normals", ld.path, nodeLabel, nDegenerate);
  return obj;
}

// ---------------------------------------------------------------------------------------------
// Materials and textures (spec "Materials", "Textures")

std::vector<uint8_t> ToRgba8(const Loader& ld, const tg::Image& img, const std::string& where) {
  const int comp = img.component, bytesPer = img.bits == 16 ? 2 : 1;
  if (img.width <= 0 || img.height <= 0 || comp < 1 || comp > 4 || (img.bits != 8 && img.bits != 16))
    ld.Fail(where, "unsupported decoded image ({}x{}, {} channels, {} bits)", img.width, img.height, comp, img.bits);
  const size_t nPixels = size_t(img.width) * size_t(img.height);
  if (img.image.size() != nPixels * size_t(comp) * size_t(bytesPer))
    ld.Fail(where, "decoded image has {} bytes, expected {}", img.image.size(), nPixels * size_t(comp) * bytesPer);
  std::vector<uint8_t> rgba(nPixels * 4);
  for (size_t i = 0; i < nPixels; ++i) {
    uint8_t c[4];
    for (int k = 0; k < comp; ++k) {
      const size_t at = (i * size_t(comp) + size_t(k)) * size_t(bytesPer);
      if (bytesPer == 1) {
        c[k] = img.image[at];
      } else {
        uint16_t v;
        std::memcpy(&v, &img.image[at], 2);  // stb returns native-endian 16-bit samples
        c[k] = uint8_t((uint32_t(v) * 255u + 32767u) / 65535u);
      }
    }
    uint8_t* o = &rgba[i * 4];
    if (comp <= 2) {  // grey or grey + alpha
      o[0] = o[1] = o[2] = c[0];
      o[3] = comp == 2 ? c[1] : 255;
    } else {
      o[0] = c[0], o[1] = c[1], o[2] = c[2];
      o[3] = comp == 4 ? c[3] : 255;
    }
  }
  return rgba;
}

Texture DecodeTexture(const Loader& ld, int textureIndex, const std::string& context) {
  const tg::Model& m = ld.model;
  const tg::Texture& tex = m.textures[size_t(textureIndex)];
  const std::string where = context + " " + Label("texture", size_t(textureIndex), tex.name);
  if (tex.source < 0 || size_t(tex.source) >= m.images.size())
    ld.Fail(where, "image {} does not exist ({} images)", tex.source, m.images.size());
  const tg::Image& img = m.images[size_t(tex.source)];
  const std::string imgWhere = fmt::format("{} {}{}", where, Label("image", size_t(tex.source), img.name),
                                           img.uri.empty() ? "" : " ('" + img.uri + "')");
  if (img.image.empty()) {
    const std::string problem =
        size_t(tex.source) < ld.images.problems.size() ? ld.images.problems[size_t(tex.source)] : std::string();
    ld.Fail(imgWhere, "was not loaded: {}",
            !problem.empty() ? problem : img.uri.empty() ? "no image data" : "file missing or unreadable");
  }
  Texture t;
  t.name = !tex.name.empty() ? tex.name : !img.name.empty() ? img.name : img.uri;
  t.width = img.width;
  t.height = img.height;
  t.rgba = ToRgba8(ld, img, imgWhere);
  if (tex.sampler >= 0) {
    if (size_t(tex.sampler) >= m.samplers.size())
      ld.Fail(where, "sampler {} does not exist ({} samplers)", tex.sampler, m.samplers.size());
    const tg::Sampler& s = m.samplers[size_t(tex.sampler)];
    t.wrapRepeatS = s.wrapS != TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
    t.wrapRepeatT = s.wrapT != TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
    t.mirrorS = s.wrapS == TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT;
    t.mirrorT = s.wrapT == TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT;
    t.nearest = s.magFilter == TINYGLTF_TEXTURE_FILTER_NEAREST;
  }
  return t;
}

// Scene::textures index of a material's texture reference (decoded once), -1 when none.
int TextureSlot(Loader& ld, const tg::TextureInfo& info, int& texCoord, const std::string& where) {
  if (info.index < 0) return -1;
  if (size_t(info.index) >= ld.model.textures.size())
    ld.Fail(where, "texture {} does not exist ({} textures)", info.index, ld.model.textures.size());
  texCoord = info.texCoord;
  if (info.extensions.count("KHR_texture_transform") && !ld.warnedTextureTransform) {
    Warn("{}: {}: KHR_texture_transform is ignored; the texture may be misplaced", ld.path, where);
    ld.warnedTextureTransform = true;
  }
  if (texCoord < 0 || texCoord > 1) {
    if (!ld.warnedTexCoord)
      Warn("{}: {}: texCoord {} is not loaded (only TEXCOORD_0/1); using TEXCOORD_0", ld.path, where, texCoord);
    ld.warnedTexCoord = true;
    texCoord = 0;
  }
  int& slot = ld.sceneTexture[size_t(info.index)];
  if (slot == -2) {
    ld.scene.textures.push_back(DecodeTexture(ld, info.index, where));
    slot = int(ld.scene.textures.size()) - 1;
  }
  return slot;
}

Material ConvertMaterial(Loader& ld, int index) {
  const tg::Material& src = ld.model.materials[size_t(index)];
  const std::string where = Label("material", size_t(index), src.name);
  const tg::PbrMetallicRoughness& pbr = src.pbrMetallicRoughness;
  Material mat;
  mat.name = src.name;
  if (pbr.baseColorFactor.size() != 4) ld.Fail(where, "baseColorFactor has {} values, not 4", pbr.baseColorFactor.size());
  mat.baseColorFactor = Vec4f(float(pbr.baseColorFactor[0]), float(pbr.baseColorFactor[1]),
                              float(pbr.baseColorFactor[2]), float(pbr.baseColorFactor[3]));
  mat.metallicFactor = float(pbr.metallicFactor);
  mat.roughnessFactor = float(pbr.roughnessFactor);
  if (src.emissiveFactor.size() != 3) ld.Fail(where, "emissiveFactor has {} values, not 3", src.emissiveFactor.size());
  mat.emissiveFactor = Vec3f(float(src.emissiveFactor[0]), float(src.emissiveFactor[1]), float(src.emissiveFactor[2]));
  // KHR_materials_emissive_strength scales the emissive factor beyond 1.
  if (auto it = src.extensions.find("KHR_materials_emissive_strength");
      it != src.extensions.end() && it->second.IsObject() && it->second.Get("emissiveStrength").IsNumber())
    mat.emissiveFactor *= float(it->second.Get("emissiveStrength").GetNumberAsDouble());
  if (!mat.baseColorFactor.allFinite() || !mat.emissiveFactor.allFinite() || !std::isfinite(mat.metallicFactor) ||
      !std::isfinite(mat.roughnessFactor))
    ld.Fail(where, "factors are not finite");
  if (src.alphaMode == "OPAQUE") mat.alphaMode = AlphaMode::Opaque;
  else if (src.alphaMode == "MASK") mat.alphaMode = AlphaMode::Mask;
  else if (src.alphaMode == "BLEND") mat.alphaMode = AlphaMode::Blend;
  else ld.Fail(where, "alphaMode '{}' is not OPAQUE, MASK or BLEND", src.alphaMode);
  mat.alphaCutoff = float(src.alphaCutoff);
  mat.doubleSided = src.doubleSided;
  mat.baseColorTexture = TextureSlot(ld, pbr.baseColorTexture, mat.baseColorTexCoord, where + " baseColorTexture");
  mat.metallicRoughnessTexture =
      TextureSlot(ld, pbr.metallicRoughnessTexture, mat.metallicRoughnessTexCoord, where + " metallicRoughnessTexture");
  mat.emissiveTexture = TextureSlot(ld, src.emissiveTexture, mat.emissiveTexCoord, where + " emissiveTexture");
  return mat;
}

// ---------------------------------------------------------------------------------------------
// Lights and cameras (KHR_lights_punctual, spec "Cameras")

Light ConvertLight(const Loader& ld, int lightIndex, const Mat4d& world, const std::string& nodeWhere) {
  const tg::Model& m = ld.model;
  if (lightIndex < 0 || size_t(lightIndex) >= m.lights.size())
    ld.Fail(nodeWhere, "KHR_lights_punctual light {} does not exist ({} lights)", lightIndex, m.lights.size());
  const tg::Light& src = m.lights[size_t(lightIndex)];
  const std::string where = Label("KHR_lights_punctual light", size_t(lightIndex), src.name);
  Light l;
  l.name = src.name;
  if (src.type == "point") l.type = LightType::Point;
  else if (src.type == "spot") l.type = LightType::Spot;
  else if (src.type == "directional") l.type = LightType::Directional;
  else ld.Fail(where, "type '{}' is not point, spot or directional", src.type);
  if (!src.color.empty()) {
    if (src.color.size() != 3) ld.Fail(where, "color has {} values, not 3", src.color.size());
    l.color = Vec3f(float(src.color[0]), float(src.color[1]), float(src.color[2]));
  }
  l.intensity = float(src.intensity);
  l.range = float(src.range);
  if (l.type == LightType::Spot) {
    l.innerConeAngle = float(src.spot.innerConeAngle);
    l.outerConeAngle = float(src.spot.outerConeAngle);
    if (!(l.innerConeAngle >= 0 && l.innerConeAngle < l.outerConeAngle && l.outerConeAngle <= float(kPi / 2) + 1e-6f))
      ld.Fail(where, "cone angles inner {} outer {} do not satisfy 0 <= inner < outer <= pi/2", l.innerConeAngle,
              l.outerConeAngle);
  }
  if (!l.color.allFinite() || !std::isfinite(l.intensity) || !std::isfinite(l.range))
    ld.Fail(where, "values are not finite");
  l.position = TransformPoint(world, Vec3d::Zero()).cast<float>();
  const Vec3d dir = TransformVector(world, Vec3d(0, 0, -1));
  if (!(dir.norm() > 0)) ld.Fail(nodeWhere, "transform is singular; the light has no direction");
  l.direction = dir.normalized().cast<float>();
  return l;
}

SceneCamera ConvertCamera(const Loader& ld, int cameraIndex, const Mat4d& world, const std::string& nodeWhere,
                          const std::string& nodeName) {
  const tg::Model& m = ld.model;
  if (cameraIndex < 0 || size_t(cameraIndex) >= m.cameras.size())
    ld.Fail(nodeWhere, "camera {} does not exist ({} cameras)", cameraIndex, m.cameras.size());
  const tg::Camera& src = m.cameras[size_t(cameraIndex)];
  const std::string where = Label("camera", size_t(cameraIndex), src.name);
  SceneCamera c;
  c.name = !src.name.empty() ? src.name : nodeName;
  c.worldFromCamera = world;
  if (src.type == "perspective") {
    c.perspective = true;
    c.yfov = src.perspective.yfov;
    c.aspectRatio = src.perspective.aspectRatio;
    c.znear = src.perspective.znear;
    c.zfar = src.perspective.zfar;
    if (!(c.yfov > 0 && c.yfov < kPi)) ld.Fail(where, "yfov {} is not in (0, pi)", c.yfov);
  } else if (src.type == "orthographic") {
    c.perspective = false;
    c.xmag = src.orthographic.xmag;
    c.ymag = src.orthographic.ymag;
    c.znear = src.orthographic.znear;
    c.zfar = src.orthographic.zfar;
  } else {
    ld.Fail(where, "type '{}' is not perspective or orthographic", src.type);
  }
  if (!std::isfinite(c.aspectRatio) || !std::isfinite(c.znear) || !std::isfinite(c.zfar) || !std::isfinite(c.xmag) ||
      !std::isfinite(c.ymag))
    ld.Fail(where, "values are not finite");
  return c;
}

// KHR_lights_punctual light index of a node (tinygltf 2.7 leaves it in node.extensions), -1.
int NodeLight(const Loader& ld, const tg::Node& node, const std::string& where) {
  auto it = node.extensions.find("KHR_lights_punctual");
  if (it == node.extensions.end()) return -1;
  if (!it->second.IsObject() || !it->second.Get("light").IsNumber())
    ld.Fail(where, "KHR_lights_punctual has no numeric 'light'");
  const double light = it->second.Get("light").GetNumberAsDouble();
  if (!(light >= 0 && light < 1e9) || light != std::floor(light))
    ld.Fail(where, "KHR_lights_punctual light {} is not a valid index", light);
  return int(light);
}

// ---------------------------------------------------------------------------------------------
// Node hierarchy (spec "Nodes and Hierarchy", "Transformations")

// Local transform: the matrix when given, else T * R * S (rotation a unit quaternion x,y,z,w).
Mat4d LocalTransform(const Loader& ld, const tg::Node& node, const std::string& where) {
  Mat4d local = Mat4d::Identity();
  if (!node.matrix.empty()) {
    if (node.matrix.size() != 16) ld.Fail(where, "matrix has {} values, not 16", node.matrix.size());
    for (int i = 0; i < 16; ++i) local(i % 4, i / 4) = node.matrix[size_t(i)];  // column-major
  } else {
    if (!node.translation.empty() && node.translation.size() != 3)
      ld.Fail(where, "translation has {} values, not 3", node.translation.size());
    if (!node.rotation.empty() && node.rotation.size() != 4)
      ld.Fail(where, "rotation has {} values, not 4", node.rotation.size());
    if (!node.scale.empty() && node.scale.size() != 3) ld.Fail(where, "scale has {} values, not 3", node.scale.size());
    Vec3d t = Vec3d::Zero(), s = Vec3d::Ones();
    Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
    if (!node.translation.empty()) t = Vec3d(node.translation[0], node.translation[1], node.translation[2]);
    if (!node.scale.empty()) s = Vec3d(node.scale[0], node.scale[1], node.scale[2]);
    if (!node.rotation.empty()) {
      q = Eigen::Quaterniond(node.rotation[3], node.rotation[0], node.rotation[1], node.rotation[2]);
      // Exporters write quaternions rounded to float; renormalising keeps R orthonormal.
      if (!(q.norm() > 0) || !std::isfinite(q.norm())) ld.Fail(where, "rotation quaternion is zero or not finite");
      q.normalize();
    }
    local.topLeftCorner<3, 3>() = q.toRotationMatrix() * s.asDiagonal();
    local.topRightCorner<3, 1>() = t;
  }
  if (!local.allFinite()) ld.Fail(where, "transform is not finite");
  return local;
}

// Root nodes of the default scene, else of scene 0, else every node without a parent.
std::vector<int> SceneRoots(const Loader& ld) {
  const tg::Model& m = ld.model;
  if (m.defaultScene >= 0 && size_t(m.defaultScene) >= m.scenes.size())
    ld.Fail("scene", "default scene {} does not exist ({} scenes)", m.defaultScene, m.scenes.size());
  if (!m.scenes.empty()) return m.scenes[size_t(std::max(m.defaultScene, 0))].nodes;
  std::vector<uint8_t> isChild(m.nodes.size(), 0);
  for (const tg::Node& n : m.nodes)
    for (int c : n.children)
      if (c >= 0 && size_t(c) < m.nodes.size()) isChild[size_t(c)] = 1;
  std::vector<int> roots;
  for (size_t i = 0; i < m.nodes.size(); ++i)
    if (!isChild[i]) roots.push_back(int(i));
  return roots;
}

// Makes the path unique by appending "#2", "#3", ... in traversal order.
std::string UniquePath(Loader& ld, std::set<std::string>& used, const std::string& path) {
  if (used.insert(path).second) return path;
  for (int k = 2;; ++k) {
    std::string candidate = fmt::format("{}#{}", path, k);
    if (used.insert(candidate).second) {
      Warn("{}: object path '{}' is not unique; renamed '{}'", ld.path, path, candidate);
      return candidate;
    }
  }
}

constexpr int kMaxNodeDepth = 1000;

// Depth-first, pre-order walk from the scene roots (explicit stack: deep hierarchies cannot
// overflow the call stack), composing world = parentWorld * local from root to leaf.
void TraverseNodes(Loader& ld) {
  const tg::Model& m = ld.model;
  struct Item {
    int node;
    Mat4d parentWorld;
    std::string parentPath;
    std::string parentLabel;
    int depth;
  };
  std::vector<Item> stack;
  const std::vector<int> roots = SceneRoots(ld);
  for (auto it = roots.rbegin(); it != roots.rend(); ++it) stack.push_back({*it, Mat4d::Identity(), "", "scene", 1});
  std::vector<uint8_t> visited(m.nodes.size(), 0);
  std::set<std::string> usedPaths;
  while (!stack.empty()) {
    Item item = std::move(stack.back());
    stack.pop_back();
    if (item.node < 0 || size_t(item.node) >= m.nodes.size())
      ld.Fail(item.parentLabel, "child node {} does not exist ({} nodes)", item.node, m.nodes.size());
    const tg::Node& node = m.nodes[size_t(item.node)];
    const std::string where = Label("node", size_t(item.node), node.name);
    if (visited[size_t(item.node)])
      ld.Fail(where, "is reached twice (from {}); a node must have one parent and no cycles", item.parentLabel);
    visited[size_t(item.node)] = 1;
    // Object paths hold every ancestor's name: a hierarchy this deep costs quadratic time and
    // memory and is no scene anyone made.
    if (item.depth > kMaxNodeDepth)
      ld.Fail(where, "lies {} levels deep; node hierarchies deeper than {} are refused", item.depth, kMaxNodeDepth);

    const Mat4d world = item.parentWorld * LocalTransform(ld, node, where);
    if (!world.allFinite()) ld.Fail(where, "world transform is not finite");
    const std::string name = node.name.empty() ? fmt::format("node{}", item.node) : node.name;
    const std::string path = item.parentPath.empty() ? name : item.parentPath + "/" + name;
    if (node.mesh >= 0) {
      Object obj = BuildObject(ld, item.node, world);
      obj.path = UniquePath(ld, usedPaths, path);
      ld.scene.objects.push_back(std::move(obj));
    }
    if (int light = NodeLight(ld, node, where); light >= 0) {
      ld.scene.lights.push_back(ConvertLight(ld, light, world, where));
      if (ld.scene.lights.back().name.empty()) ld.scene.lights.back().name = path;
    }
    if (node.camera >= 0) ld.scene.cameras.push_back(ConvertCamera(ld, node.camera, world, where, path));
    for (auto it = node.children.rbegin(); it != node.children.rend(); ++it)
      stack.push_back({*it, world, path, where, item.depth + 1});
  }
  // Without scenes every node belongs to the hierarchy: one that no root reaches is on a cycle.
  if (m.scenes.empty())
    for (size_t i = 0; i < m.nodes.size(); ++i)
      if (!visited[i])
        ld.Fail(Label("node", i, m.nodes[i].name), "is reached from no root: the node hierarchy has a cycle");
}

}  // namespace

Scene LoadGltf(const std::string& path) {
  tg::Model model;
  ImageLoadState images;
  ParseFile(path, model, images);
  CheckExtensions(path, model);
  Scene scene;
  scene.sourcePath = path;
  Loader ld{path, model, images, scene, std::vector<int>(model.textures.size(), -2)};
  for (size_t i = 0; i < model.materials.size(); ++i) scene.materials.push_back(ConvertMaterial(ld, int(i)));
  TraverseNodes(ld);
  return scene;
}

}  // namespace smoe
