#include "fuzz_util.h"

#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;

namespace smoe::fuzz {

const std::string& WorkDir() {
  // Never destroyed: the exit handler below runs after the destructors of statics constructed
  // before it was registered, this one included.
  static const std::string& dir = *new std::string([] {
    const char* tmp = std::getenv("TMPDIR");
    std::string pattern = std::string(tmp && *tmp ? tmp : "/tmp") + "/smoe-fuzz-XXXXXX";
    if (!mkdtemp(pattern.data())) {
      std::perror("smoe fuzz: mkdtemp");
      std::abort();
    }
    SetQuiet(true);  // readers warn about odd but valid input; thousands of lines help no one
    return pattern;
  }());
  static const bool removeAtExit = [] {
    return std::atexit([] {
      std::error_code ec;
      fs::remove_all(WorkDir(), ec);
    }) == 0;
  }();
  (void)removeAtExit;
  return dir;
}

std::string WriteInput(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = WorkDir() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  if (!out.flush()) Finding("cannot write the input file " + path);
  return path;
}

std::string FreshFolder(const std::string& name) {
  const fs::path dir = fs::path(WorkDir()) / name;
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir);
  return dir.string();
}

bool Verbose() {
  static const bool v = [] {
    const char* e = std::getenv("SMOE_FUZZ_VERBOSE");
    return e && *e && *e != '0';
  }();
  return v;
}

void Finding(const std::string& what) {
  std::fprintf(stderr, "smoe fuzz finding: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}

}  // namespace smoe::fuzz

#include <set>

#include "smoe/core/camera.h"
#include "smoe/io/dataset.h"
#include "smoe/io/image.h"
#include "smoe/scene/scene.h"

namespace smoe::fuzz {

void CheckScene(const Scene& s) {
  for (const Object& o : s.objects) {
    const TriangleMesh& m = o.mesh;
    Expect(m.indices.size() % 3 == 0, "index count is not a multiple of 3");
    Expect(m.normals.size() == m.positions.size(), "normals and positions differ in count");
    Expect(m.uv0.empty() || m.uv0.size() == m.positions.size(), "TEXCOORD_0 and positions differ in count");
    Expect(m.uv1.empty() || m.uv1.size() == m.positions.size(), "TEXCOORD_1 and positions differ in count");
    Expect(m.triangleMaterial.empty() || m.triangleMaterial.size() == m.TriangleCount(),
           "per-triangle materials and triangles differ in count");
    for (const Vec3f& p : m.positions) Expect(p.allFinite(), "a vertex is not finite");
    for (const Vec3f& n : m.normals) Expect(n.allFinite(), "a normal is not finite");
    for (uint32_t i : m.indices) Expect(i < m.positions.size(), "an index is out of range");
    for (int32_t t : m.triangleMaterial)
      Expect(t >= -1 && t < int32_t(s.materials.size()), "a triangle's material is out of range");
  }
  for (const Material& mat : s.materials)
    for (int t : {mat.baseColorTexture, mat.metallicRoughnessTexture, mat.emissiveTexture})
      Expect(t >= -1 && t < int(s.textures.size()), "a material's texture is out of range");
  for (const Texture& t : s.textures)
    Expect(t.width > 0 && t.height > 0 && t.rgba.size() == size_t(t.width) * size_t(t.height) * 4,
           "a texture's pixels do not match its size");
}

void CheckDataset(const Dataset& d) {
  Expect(!d.frames.empty(), "a data set without frames was returned");
  std::set<std::string> names;
  for (const Frame& f : d.frames) {
    names.insert(f.filePath);
    try {
      f.camera.Validate("frame");
    } catch (const smoe::Error& e) {
      Finding(std::string("a frame's camera fails its own validation: ") + e.what());
    }
    const auto ray = GenerateRay(f.camera, Vec2d(f.camera.width / 2.0, f.camera.height / 2.0));
    if (ray) Expect(ray->origin.allFinite() && ray->direction.allFinite(), "a frame's centre ray is not finite");
  }
  for (const auto* list : {&d.trainFiles, &d.valFiles, &d.testFiles})
    for (const std::string& n : *list) Expect(names.count(n) == 1, "a split list names no frame");
}

void WriteTinyViews(const std::string& folder, int count, int width, int height) {
  fs::create_directories(folder);
  const std::vector<uint8_t> grey(size_t(width) * size_t(height) * 3, 128);
  for (int i = 0; i < count; ++i) {
    const std::string path = folder + "/view" + std::to_string(i) + ".png";
    if (!fs::exists(path)) WritePng8(path, width, height, 3, grey);
  }
}

}  // namespace smoe::fuzz
