// smoe info FILE: a human summary of any file smoe reads or writes (scene, rig, data set).
#include <filesystem>

#include <fmt/format.h>

#include "commands.h"
#include "smoe/core/error.h"
#include "smoe/io/dataset.h"
#include "smoe/scene/gltf.h"

namespace smoe::cli {
namespace fs = std::filesystem;
namespace {

std::string Lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

void PrintScene(const std::string& path) {
  const Scene scene = LoadGltf(path);
  const Bounds3f b = scene.Bounds();
  fmt::print("scene {}\n", path);
  fmt::print("  objects: {}, triangles: {}, materials: {}, textures: {}, lights: {}, cameras: {}\n",
             scene.objects.size(), scene.TriangleCount(), scene.materials.size(), scene.textures.size(),
             scene.lights.size(), scene.cameras.size());
  if (!b.Empty())
    fmt::print("  bounds: min ({:.4g}, {:.4g}, {:.4g}) max ({:.4g}, {:.4g}, {:.4g}), diagonal {:.4g}\n", b.min.x(),
               b.min.y(), b.min.z(), b.max.x(), b.max.y(), b.max.z(), b.Diagonal());
  for (size_t i = 0; i < scene.objects.size(); ++i)
    fmt::print("  object {:3d}  {:>8d} triangles  {}\n", i, scene.objects[i].mesh.TriangleCount(),
               scene.objects[i].path);
}

void PrintDataset(const std::string& path) {
  // A rig is a data set whose images do not exist yet: read without requiring them, then say which.
  const Dataset d = ReadDataset(path, /*requireImages=*/false);
  size_t present = 0;
  for (const Frame& f : d.frames) present += fs::exists(f.imagePath) ? 1 : 0;
  const char* kind = present == 0 ? "rig (no images)" : "data set";
  const char* format = d.format == DatasetFormat::Lightfield      ? "lightfield.json (IDLab Blender add-on)"
                       : d.format == DatasetFormat::NerfSynthetic ? "NeRF-synthetic"
                                                                  : "transforms.json";
  fmt::print("{} {} ({})\n", kind, d.sourceFile.empty() ? path : d.sourceFile, format);
  fmt::print("  views: {} ({} with images), train {}, val {}, test {}\n", d.frames.size(), present,
             d.Split("train").size(), d.Split("val").size(), d.Split("test").size());
  if (!d.frames.empty()) {
    const Camera& c = d.frames.front().camera;
    fmt::print("  resolution: {}x{}, camera model: {}", c.width, c.height, CameraModelName(c.model));
    if (c.model != CameraModel::Pinhole) fmt::print(", fisheye fov {:.1f} deg", c.fisheyeFov * 180 / kPi);
    fmt::print(", fl_x {:.2f} fl_y {:.2f}\n", c.fx, c.fy);
  }
  fmt::print("  depth: {}, unit {} m\n", d.depthType == DepthType::Planar ? "planar" : "euclidean", d.depthUnit);
  if (d.background)
    fmt::print("  background: ({:.3f}, {:.3f}, {:.3f})\n", d.background->x(), d.background->y(), d.background->z());
  if (!d.scene.empty()) fmt::print("  scene: {}\n", d.scene);
  fmt::print("  objects: {}\n", d.objects.size());
  for (size_t i = 0; i < d.objects.size(); ++i) fmt::print("    {:3d} {}\n", i + 1, d.objects[i]);
}

}  // namespace

void AddInfoCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("info", "Summarise a scene (.gltf/.glb), a rig (RIG.json) or a data set");
  static std::string path;
  cmd->add_option("FILE", path, "glTF scene, RIG.json, transforms.json, lightfield.json or a data-set folder")
      ->required();
  cmd->callback([] {
    if (!fs::exists(path)) throw Error("{}: no such file or folder", path);
    const std::string ext = Lower(fs::path(path).extension().string());
    if (ext == ".gltf" || ext == ".glb")
      PrintScene(path);
    else
      PrintDataset(path);
  });
}

}  // namespace smoe::cli
