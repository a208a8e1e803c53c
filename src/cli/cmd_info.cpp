// smoe info FILE: a human summary of any file smoe reads or writes: a scene or proxy (.gltf/.glb,
// or a built-in scene name), a rig (RIG.json), a data set, or a SAMPLES folder.
// `smoe info PROXY.glb --original SCENE` adds the per-object Hausdorff distance of the proxy
// to the scene it was made from.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <fmt/format.h>

#include "commands.h"
#include "smoe/core/error.h"
#include "smoe/io/dataset.h"
#include "smoe/io/pose_compare.h"
#include "smoe/preprocess/proxy.h"
#include "smoe/io/samples.h"
#include "smoe/scene/builtin.h"
#include "smoe/scene/gltf.h"
#include "smoe/scene/mesh_io.h"

namespace smoe::cli {
namespace fs = std::filesystem;
namespace {

struct InfoArgs {
  std::string path;
  std::string original;    ///< Scene a proxy was made from (file or built-in name); empty: none.
  std::string posesAgainst;  ///< Another data set of the same views; empty: none.
  int hausdorffSamples = 20000;
};

// smoe info A --poses-against B: B's cameras aligned to A's by a similarity, then compared.
void PrintPoseComparison(const std::string& a, const std::string& b) {
  const Dataset da = ReadDataset(a, /*requireImages=*/false), db = ReadDataset(b, /*requireImages=*/false);
  const PoseComparison c = ComparePoses(da, db);
  fmt::print("poses of {} against {}: {} views matched by name ({} only in the first, {} only in the second)\n", a, b,
             c.frames.size(), c.unmatchedA, c.unmatchedB);
  fmt::print("  alignment (second to first): scale {:.6g}, rotation {:.3f} degrees, translation ({:.4g}, {:.4g}, {:.4g})\n",
             c.scale, Eigen::AngleAxisd(c.rotation).angle() * 180 / kPi, c.translation.x(), c.translation.y(),
             c.translation.z());
  fmt::print("  camera centres: median {:.4g}, max {:.4g} ({:.3f} % and {:.3f} % of the cameras' spread {:.4g})\n",
             c.medianCentreError, c.maxCentreError, 100 * c.medianCentreError / c.spread,
             100 * c.maxCentreError / c.spread, c.spread);
  fmt::print("  rotations: median {:.3f} degrees, max {:.3f} degrees\n", c.medianAngleDeg, c.maxAngleDeg);
  const auto worst = std::max_element(c.frames.begin(), c.frames.end(),
                                      [](const PoseDifference& x, const PoseDifference& y) { return x.centreError < y.centreError; });
  fmt::print("  worst centre: view '{}' ({:.4g}, {:.3f} degrees)\n", worst->name, worst->centreError, worst->angleDeg);
}

std::string Lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool IsGltfPath(const std::string& path) {
  const std::string ext = Lower(fs::path(path).extension().string());
  return ext == ".gltf" || ext == ".glb" || IsMeshFile(path);
}

// "1.23 MiB" style size.
std::string HumanBytes(double bytes) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  int u = 0;
  while (bytes >= 1024 && u < 4) {
    bytes /= 1024;
    ++u;
  }
  return u == 0 ? fmt::format("{:.0f} B", bytes) : fmt::format("{:.2f} {}", bytes, units[u]);
}

void PrintScene(const Scene& scene, const std::string& path) {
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

// The proxy's objects against the original's: faces of both and the symmetric Hausdorff
// distance (absolute and as a fraction of the original's bounding-box diagonal).
void PrintHausdorff(const Scene& proxy, const Scene& original, const std::string& originalName, int samples) {
  const std::vector<double> h = ObjectHausdorff(proxy, original, samples);
  const double diag = original.Bounds().Diagonal();
  fmt::print("hausdorff distance to the original {} ({} samples per mesh, diagonal {:.4g}):\n", originalName,
             samples, diag);
  double worst = 0;
  size_t matched = 0;
  std::set<std::string> proxyPaths;
  for (size_t i = 0; i < proxy.objects.size(); ++i) {
    const Object& o = proxy.objects[i];
    proxyPaths.insert(o.path);
    const Object* orig = nullptr;
    for (const Object& c : original.objects)
      if (c.path == o.path) orig = &c;
    if (!orig) {
      fmt::print("  object {:3d}  {:>8d} faces  not in the original  {}\n", i, o.mesh.TriangleCount(), o.path);
      continue;
    }
    ++matched;
    worst = std::max(worst, h[i]);
    fmt::print("  object {:3d}  {:>8d} -> {:>7d} faces  hausdorff {:.4g} ({:.3f} % of the diagonal)  {}\n", i,
               orig->mesh.TriangleCount(), o.mesh.TriangleCount(), h[i], diag > 0 ? 100 * h[i] / diag : 0.0,
               o.path);
  }
  for (const Object& c : original.objects)
    if (!proxyPaths.count(c.path)) fmt::print("  missing from the proxy: {}\n", c.path);
  fmt::print("  max over {} matched objects: {:.4g} ({:.3f} % of the diagonal)\n", matched, worst,
             diag > 0 ? 100 * worst / diag : 0.0);
}

void PrintDataset(const std::string& path) {
  // A rig is a data set whose images do not exist yet: read without requiring them, then say which.
  const Dataset d = ReadDataset(path, /*requireImages=*/false);
  size_t present = 0;
  for (const Frame& f : d.frames) present += fs::exists(f.imagePath) ? 1 : 0;
  const char* kind = present == 0 ? "rig (no images)" : "data set";
  const char* format = d.format == DatasetFormat::Lightfield      ? "lightfield.json (IDLab Blender add-on)"
                       : d.format == DatasetFormat::NerfSynthetic ? "NeRF-synthetic"
                       : d.format == DatasetFormat::Llff          ? "LLFF poses_bounds.npy"
                       : d.format == DatasetFormat::Colmap        ? "COLMAP sparse model"
                       : d.format == DatasetFormat::CameraPath    ? "nerfstudio camera_path.json"
                                                                  : "transforms.json";
  fmt::print("{} {} ({})\n", kind, d.sourceFile.empty() ? path : d.sourceFile, format);
  fmt::print("  views: {} ({} with images), train {}, val {}, test {}\n", d.frames.size(), present,
             d.Split("train").size(), d.Split("val").size(), d.Split("test").size());
  if (!d.frames.empty()) {
    const Camera& c = d.frames.front().camera;
    fmt::print("  resolution: {}x{}, camera model: {}", c.width, c.height, CameraModelName(c.model));
    if (IsFisheye(c.model)) fmt::print(", fisheye fov {:.1f} deg", c.fisheyeFov * 180 / kPi);
    if (c.model == CameraModel::OpenCv)
      fmt::print(", k1 {:.4g} k2 {:.4g} k3 {:.4g} p1 {:.4g} p2 {:.4g}", c.k[0], c.k[1], c.k[2], c.p[0], c.p[1]);
    fmt::print(", fl_x {:.2f} fl_y {:.2f}\n", c.fx, c.fy);
  }
  fmt::print("  depth: {}, unit {} m\n", d.depthType == DepthType::Planar ? "planar" : "euclidean", d.depthUnit);
  if (d.background)
    fmt::print("  background: ({:.3f}, {:.3f}, {:.3f})\n", d.background->x(), d.background->y(), d.background->z());
  if (!d.scene.empty()) fmt::print("  scene: {}\n", d.scene);
  fmt::print("  objects: {}\n", d.objects.size());
  if (!d.sparsePoints.empty()) fmt::print("  sparse points: {}\n", d.sparsePoints.size());
  for (size_t i = 0; i < d.objects.size(); ++i) fmt::print("    {:3d} {}\n", i + 1, d.objects[i]);
}

// A SAMPLES folder (samples.h): counts, per-object statistics, background, training pixels,
// size on disk and bits per training pixel of the stored samples (8 x block bytes / pixels).
void PrintSamples(const std::string& folder) {
  const SamplesIndex idx = ReadSamplesIndex(folder);  // checks the index and the block files' sizes
  const int64_t stored = idx.StoredSamples(), padding = idx.PaddingSamples();
  const size_t nObjects = idx.objects.size();
  std::vector<int64_t> blocks(nObjects, 0), pad(nObjects, 0), stor(nObjects, 0);
  int64_t minBlock = 0, maxBlock = 0;
  for (size_t i = 0; i < idx.blocks.size(); ++i) {
    const BlockInfo& b = idx.blocks[i];
    blocks[size_t(b.objectId)] += 1;
    pad[size_t(b.objectId)] += b.paddingCount;
    stor[size_t(b.objectId)] += b.count;
    minBlock = i == 0 ? b.count : std::min(minBlock, b.count);
    maxBlock = std::max(maxBlock, b.count);
  }
  std::set<std::string> files;
  for (const BlockInfo& b : idx.blocks) files.insert(b.file);
  int64_t blockBytes = 0;
  for (const std::string& f : files) blockBytes += int64_t(fs::file_size(fs::path(folder) / f));
  const int64_t indexBytes = int64_t(fs::file_size(fs::path(folder) / "index.json"));
  const SampleStats& st = idx.stats;

  fmt::print("samples {} (format version {}, {} bytes per sample{})\n", folder, idx.version, idx.sampleBytes,
             idx.sampleBytes < kSampleBytes ? ", no normals: a fit gets no residual layer" : "");
  fmt::print("  blocks: {} (samples per block {}..{})\n", idx.blocks.size(), minBlock, maxBlock);
  fmt::print("  samples: {} stored = {} original + {} padding ({:.1f} % padding)\n", stored, stored - padding,
             padding, stored > 0 ? 100.0 * double(padding) / double(stored) : 0.0);
  fmt::print("  background: ({:.3f}, {:.3f}, {:.3f})\n", idx.background.x(), idx.background.y(),
             idx.background.z());
  fmt::print("  training pixels: {} (skipped: {} missed the proxy, {} masked, {} invalid depth, {} outside the fov)\n",
             st.trainingPixels, st.skippedMiss, st.skippedMasked, st.skippedInvalidDepth, st.skippedOutsideFov);
  if (!idx.validationViews.empty()) {
    int64_t valBlocks = 0, valSamples = 0;
    for (const BlockInfo& b : idx.blocks)
      if (b.validation) ++valBlocks, valSamples += b.count - b.paddingCount;
    fmt::print("  held-out views: {} ({} pixels; {} validation samples in {} blocks), e.g. {}\n", idx.validationViews.size(),
               st.heldOutPixels, valSamples, valBlocks, idx.validationViews.front());
  }
  fmt::print("  size on disk: {} ({} bytes: {} block file{} {} bytes, index {} bytes)\n",
             HumanBytes(double(blockBytes + indexBytes)), blockBytes + indexBytes, files.size(),
             files.size() == 1 ? "" : "s", blockBytes, indexBytes);
  if (st.trainingPixels > 0)
    fmt::print("  bits per training pixel: {:.2f} (8 x {} block bytes / {} training pixels)\n",
               8.0 * double(blockBytes) / double(st.trainingPixels), blockBytes, st.trainingPixels);
  else
    fmt::print("  bits per training pixel: n/a (no training pixels recorded)\n");
  if (idx.params.is_object() && !idx.params.empty()) {
    std::string line;
    for (const auto& [key, value] : idx.params.items())
      line += fmt::format("{}{}={}", line.empty() ? "" : ", ", key, value.is_string() ? value.get<std::string>() : value.dump());
    fmt::print("  params: {}\n", line);
  }
  fmt::print("  objects: {}\n", nObjects);
  fmt::print("    {:>3}  {:>10}  {:>6}  {:>10}  {:>12}  {}\n", "id", "samples", "blocks", "padding", "per area", "path");
  for (size_t i = 0; i < nObjects; ++i) {
    const int64_t original = i < st.samplesPerObject.size() ? st.samplesPerObject[i] : stor[i] - pad[i];
    const std::string perArea =
        i < st.directionsPerArea.size() ? fmt::format("{:.4g}", st.directionsPerArea[i]) : std::string("-");
    fmt::print("    {:>3}  {:>10}  {:>6}  {:>10}  {:>12}  {}\n", i, original, blocks[i], pad[i], perArea,
               idx.objects[i]);
  }
}

void RunInfo(const InfoArgs& a) {
  const std::string& path = a.path;
  const bool exists = fs::exists(path);
  if (!exists && !IsBuiltinScene(path)) throw Error("{}: no such file or folder (nor a built-in scene name)", path);
  const bool isScene = exists ? IsGltfPath(path) : true;
  if (!a.posesAgainst.empty() && isScene)
    throw Error("--poses-against '{}' goes with a data set FILE, not the scene '{}'", a.posesAgainst, path);
  if (!a.original.empty() && !isScene)
    throw Error("--original '{}' goes with a proxy scene FILE (.gltf/.glb), not '{}'", a.original, path);
  if (a.hausdorffSamples < 1) throw Error("--hausdorff-samples {} must be at least 1", a.hausdorffSamples);
  if (!a.original.empty() && !fs::is_regular_file(a.original) && !IsBuiltinScene(a.original))
    throw Error("--original '{}': no such scene file, nor a built-in scene (smoe scene list)", a.original);
  if (isScene) {  // both scenes are loaded before anything is printed
    const Scene scene = LoadSceneArgument(path);
    const Scene original = a.original.empty() ? Scene() : LoadSceneArgument(a.original);
    PrintScene(scene, path);
    if (!a.original.empty()) PrintHausdorff(scene, original, a.original, a.hausdorffSamples);
    return;
  }
  const fs::path p(path);
  if (!a.posesAgainst.empty()) {
    PrintPoseComparison(path, a.posesAgainst);
    return;
  }
  if (fs::is_regular_file(p) && p.extension() == ".smoe") {
    PrintModelInfo(path);
    return;
  }
  if (fs::is_directory(p) && fs::exists(p / "index.json") && !fs::exists(p / "transforms.json")) {
    PrintSamples(path);
    return;
  }
  if (fs::is_regular_file(p) && p.filename() == "index.json") {
    PrintSamples(p.parent_path().empty() ? "." : p.parent_path().string());
    return;
  }
  PrintDataset(path);
}

}  // namespace

void AddInfoCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "info",
      "Summarise a scene or proxy (.gltf/.glb, a mesh .obj/.ply/.stl/.off, or a built-in scene name), a rig (RIG.json), a data set, a "
      "SAMPLES folder or a MODEL.smoe: smoe info FILE [--original SCENE]");
  auto args = std::make_shared<InfoArgs>();
  cmd->add_option("FILE", args->path,
                  "glTF scene, built-in scene name, RIG.json, transforms.json, lightfield.json, a data-set folder, "
                  "a SAMPLES folder or a MODEL.smoe")
      ->required();
  cmd->add_option("--original", args->original,
                  "With a proxy FILE: the scene it was made from (file or built-in name); prints every object's "
                  "Hausdorff distance to the original");
  cmd->add_option("--poses-against", args->posesAgainst,
                  "With a data set FILE: another data set of the same views (by file name), e.g. a COLMAP run on its "
                  "images; prints the camera centre and rotation differences after a similarity alignment");
  cmd->add_option("--hausdorff-samples", args->hausdorffSamples,
                  "With --original: area-uniform samples per mesh of the Hausdorff estimate (default 20000)");
  cmd->callback([args] { RunInfo(*args); });
}

}  // namespace smoe::cli
