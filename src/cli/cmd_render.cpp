// smoe render [INPUT] (--dataset DATASET [--split S] | --eye/--look-at) --out RENDERS: renders
// views of a representation: --method smoe (MODEL.smoe + proxy), points (SAMPLES), or the
// ulr / nearest baselines from the training views (proxy + --training).
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <set>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "options.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/parallel.h"
#include "smoe/core/progress.h"
#include "smoe/io/dataset.h"
#include "smoe/io/image.h"
#include "smoe/io/video.h"
#include "smoe/model/model_io.h"
#include "smoe/render/points.h"
#include "smoe/render/smoe_render.h"
#include "smoe/render/ulr.h"
#include "smoe/scene/builtin.h"
#include "smoe/scene/gltf.h"
#include "smoe/scene/raycast.h"

namespace smoe::cli {
namespace fs = std::filesystem;


namespace {

struct Opts {
  std::string input, dataset, split = "test", out, method = "smoe", res, eye, lookAt, up = "0,1,0", flatten,
              background, proxy, cull = "bvh", training, geometry = "proxy";
  double fov = 50, angle = 0, flattenValue = 0;  // angle 0: from the rig (points)
  int threads = 0, splat = 1;
  bool showBlocks = false, noLambertian = false, raycastOnly = false, video = false;
  int tile = 0, ulrK = 4;  // tile 0: the method's default
  int jpeg = 0;            // ulr/nearest: JPEG quality of the training images (0 = as stored)
  DatasetOptions datasetOptions;  // --downscale, --holdout-every (every data set read)
  int repeat = 1;          // smoe: renders per view, frame time = median
  std::string shownOut;    // --out as given, while the views go to a temporary folder beside it
};
static Opts o;

// The representation's size for timing.json (smoe eval reports it as rate, PIPELINE.md:
// bits per pixel = 8 x bytes / training pixels). The proxy is counted apart: every proxy-based
// method needs it.
nlohmann::json SizeJson(const std::string& what, int64_t bytes, int64_t trainingPixels) {
  nlohmann::json j = {{"what", what}, {"bytes", bytes}, {"training_pixels", trainingPixels},
                      {"bits_per_pixel", trainingPixels > 0 ? 8.0 * double(bytes) / double(trainingPixels) : 0.0}};
  if (!o.proxy.empty() && fs::exists(o.proxy)) j["proxy_bytes"] = int64_t(fs::file_size(o.proxy));
  return j;
}

double MsSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}


// Renders every view with the SMoE renderer and writes PNGs + timing.json (PIPELINE.md).
void RenderSmoeViews(const Model& model, const std::vector<std::pair<std::string, Camera>>& views,
                     const Vec3f& background, std::chrono::steady_clock::time_point t0) {
  const Scene proxy = LoadSceneArgument(o.proxy);
  SmoeRenderParams rp;
  rp.regression.cull = ParseCullMode(o.cull);
  rp.regression.lambertianFallback = !o.noLambertian;
  if (o.tile > 0) rp.tileSize = o.tile;
  rp.background = background;
  rp.raycastOnly = o.raycastOnly;
  rp.Validate();
  const double loadMs = MsSince(t0);
  const auto b0 = std::chrono::steady_clock::now();
  const PreparedModel pm = PrepareModel(model, rp.regression);
  const RayCaster caster(proxy);
  const std::vector<int> map = MatchObjects(proxy.ObjectNames(), [&] {
    std::vector<std::string> names;
    for (const auto& mo : model.objects) names.push_back(mo.name);
    return names;
  }());
  const double buildMs = MsSince(b0);
  MakeDirectories(o.out);
  nlohmann::json timing = {{"views", nlohmann::json::array()}, {"threads", MaxThreads()},
                           {"method", o.raycastOnly ? "raycast" : "smoe"}, {"cull", CullModeName(rp.regression.cull)},
                           {"load_ms", loadMs}, {"build_ms", buildMs}, {"repeat", o.repeat}};
  timing["size"] = SizeJson("MODEL.smoe", int64_t(fs::file_size(o.input)), model.trainingPixels);
  timing["size"]["kernels"] = model.KernelCount();
  double writeMs = 0, sumRay = 0, sumShade = 0, sumKpp = 0;
  RegressionStats total;
  Progress progress("render", int64_t(views.size()));
  for (const auto& [name, cam] : views) {
    // With --repeat N the view is rendered N times (identical images) and the render whose frame
    // time is the median is kept: a steadier measurement on a shared machine.
    std::vector<RenderedImage> runs;
    for (int r = 0; r < o.repeat; ++r) runs.push_back(RenderSmoe(pm, caster, map, cam, rp));
    std::sort(runs.begin(), runs.end(), [](const RenderedImage& a, const RenderedImage& b) {
      return a.raycastMs + a.shadeMs < b.raycastMs + b.shadeMs;
    });
    const RenderedImage img = std::move(runs[runs.size() / 2]);
    runs.clear();
    const auto w0 = std::chrono::steady_clock::now();
    WritePng8((fs::path(o.out) / (name + ".png")).string(), img.width, img.height, 3, img.rgb);
    writeMs += MsSince(w0);
    sumRay += img.raycastMs, sumShade += img.shadeMs, sumKpp += img.KernelsPerPixel();
    total.Add(img.stats);
    // Share of the kernel-pixel evaluations whose expert was skipped as negligible
    // (regression.h): only their log weights were computed.
    const double skippedPairs = double(RegressionStats::kBlockPoints) * double(img.stats.negligibleBlocks);
    const double expertsSkipped = img.stats.kernelEvals > 0 ? skippedPairs / double(img.stats.kernelEvals) : 0.0;
    timing["views"].push_back({{"name", name}, {"raycast_ms", img.raycastMs}, {"shade_ms", img.shadeMs},
                               {"total_ms", img.raycastMs + img.shadeMs}, {"kernels_per_pixel", img.KernelsPerPixel()},
                               {"hit_pixels", img.hitPixels}, {"exact_pixels", img.stats.exactPoints},
                               {"lambertian_pixels", img.stats.lambertianPoints}, {"experts_skipped", expertsSkipped}});
    progress.Add();
  }
  progress.Done();
  const double n = double(views.size());
  timing["mean"] = {{"raycast_ms", sumRay / n}, {"shade_ms", sumShade / n}, {"total_ms", (sumRay + sumShade) / n},
                    {"kernels_per_pixel", sumKpp / n}};
  timing["width"] = views.front().second.width;
  timing["height"] = views.front().second.height;
  timing["write_ms"] = writeMs;
  WriteFileAtomically((fs::path(o.out) / "timing.json").string(), timing.dump(2) + "\n");
  fmt::print("render: {} views ({}x{}, smoe, cull {}, {} threads): {:.1f} ms per frame (ray cast {:.1f} + shade {:.1f}), "
             "{:.1f} kernels per pixel -> {}\n",
             views.size(), views.front().second.width, views.front().second.height, CullModeName(rp.regression.cull),
             MaxThreads(), (sumRay + sumShade) / n, sumRay / n, sumShade / n, sumKpp / n, o.shownOut);
  if (total.exactPoints > 0)
    fmt::print("  {} pixels needed every kernel of their object (the culling bound did not hold)\n", total.exactPoints);
}

// --video: RENDERS.mp4 beside the (complete) RENDERS folder, the views in camera order.
void EncodeVideo(const std::vector<std::pair<std::string, Camera>>& views) {
  std::string folder = fs::path(o.out).lexically_normal().string();
  while (folder.size() > 1 && folder.back() == '/') folder.pop_back();
  const std::string mp4 = folder + ".mp4";
  if (!HaveFfmpeg()) {
    fmt::print("  ffmpeg is not installed (scripts/install-deps.sh installs it): the frames are in {}\n", o.out);
    return;
  }
  std::vector<std::string> frames;
  for (const auto& [name, cam] : views) frames.push_back((fs::path(folder) / (name + ".png")).string());
  EncodeMp4(frames, mp4);
  fmt::print("  video: {} ({} frames at 30 per second, H.264)\n", mp4, frames.size());
}

// Renders the ULR / nearest-view baselines from the training views (same proxy and cameras).
void RenderBaselineViews(const std::vector<std::pair<std::string, Camera>>& views, std::optional<Vec3f> background,
                         std::chrono::steady_clock::time_point t0) {
  const std::string trainingPath = o.training.empty() ? o.dataset : o.training;
  const Dataset tr = ReadDataset(trainingPath, true, o.datasetOptions);
  const bool oracle = o.geometry == "depth";
  std::vector<TrainingView> train = LoadTrainingViews(tr, "train", oracle);
  // --jpeg Q: the training images as a JPEG data set of quality Q would hold them, so that the
  // baseline is compared with SMoE at the rate of its images (their JPEG bytes are its size).
  int64_t jpegBytes = 0;
  if (o.jpeg > 0) {
    std::vector<int64_t> bytes(train.size(), 0);
    ParallelForEach(int64_t(train.size()), [&](int64_t i) {
      TrainingView& v = train[size_t(i)];
      bytes[size_t(i)] = JpegRoundTrip(v.camera.width, v.camera.height, v.rgb, o.jpeg);
    });
    for (int64_t b : bytes) jpegBytes += b;
  }
  // The depth oracle reads each rendered view's own depth map (same order as views).
  std::vector<FrameImages> viewDepth;
  bool viewPlanar = true;
  if (oracle) {
    const Dataset ds = ReadDataset(o.dataset, true, o.datasetOptions);
    viewPlanar = ds.depthType == DepthType::Planar;
    for (int f : ds.Split(o.split)) {
      if (ds.frames[size_t(f)].depthPath.empty())
        throw Error("{}: view '{}' has no depth map: --geometry depth needs the rendered views' depth", o.dataset,
                    ds.frames[size_t(f)].name);
      viewDepth.push_back(LoadFrame(ds, f, true, false, false));
    }
  }
  int64_t pngBytes = 0, rawBytes = 0;
  // The files' own format names the size (PNG for smoe's captures, JPEG for real photographs).
  std::string fileKind = train.empty() ? "PNG" : fs::path(tr.frames[0].imagePath).extension().string();
  if (!fileKind.empty() && fileKind[0] == '.') fileKind.erase(0, 1);
  for (char& c : fileKind) c = char(std::toupper(static_cast<unsigned char>(c)));
  if (fileKind == "JPG") fileKind = "JPEG";
  for (int f : tr.Split("train")) {
    const Frame& fr = tr.frames[size_t(f)];
    if (fs::exists(fr.imagePath)) pngBytes += int64_t(fs::file_size(fr.imagePath));
    rawBytes += int64_t(fr.camera.width) * fr.camera.height * 3;
  }
  const Scene proxy = o.proxy.empty() ? Scene{} : LoadSceneArgument(o.proxy);
  const double loadMs = MsSince(t0);
  const auto b0 = std::chrono::steady_clock::now();
  const RayCaster caster(proxy);
  const double buildMs = MsSince(b0);
  UlrParams up;
  up.depthGeometry = oracle;
  up.nearest = o.method == "nearest";
  up.k = o.ulrK;
  // PIPELINE.md's background rule for every method: --background, the data set's, else the
  // median of the training pixels that see nothing (as preprocess estimates it for SAMPLES).
  up.background = background ? *background : EstimateBackground(train, caster, oracle);
  if (!background)
    fmt::print("render: background ({:.3f}, {:.3f}, {:.3f}), the median of the training pixels that see nothing\n",
               up.background[0], up.background[1], up.background[2]);
  if (o.tile > 0) up.tileSize = o.tile;
  up.Validate();
  MakeDirectories(o.out);
  nlohmann::json timing = {{"views", nlohmann::json::array()}, {"threads", MaxThreads()}, {"method", o.method},
                           {"cull", "none"}, {"load_ms", loadMs}, {"build_ms", buildMs},
                           {"training_views", train.size()}, {"training_bytes_png", pngBytes},
                           {"training_bytes_raw", rawBytes}, {"geometry", oracle ? "depth-oracle" : "proxy"}};
  timing["size"] = o.jpeg > 0 ? SizeJson(fmt::format("training images (JPEG q{})", o.jpeg), jpegBytes, rawBytes / 3)
                              : SizeJson(fmt::format("training images ({})", fileKind), pngBytes, rawBytes / 3);
  timing["size"]["raw_bytes"] = rawBytes;
  if (o.jpeg > 0) timing["jpeg_quality"] = o.jpeg, timing["training_bytes_jpeg"] = jpegBytes;
  double writeMs = 0, sumRay = 0, sumShade = 0;
  Progress progress("render", int64_t(views.size()));
  for (size_t v = 0; v < views.size(); ++v) {
    const auto& [name, cam] = views[v];
    DepthGeometry dg;
    if (oracle) dg.depthMeters = &viewDepth[v].depthMeters, dg.planar = viewPlanar;
    const RenderedImage img = RenderUlr(train, caster, cam, up, dg);
    const auto w0 = std::chrono::steady_clock::now();
    WritePng8((fs::path(o.out) / (name + ".png")).string(), img.width, img.height, 3, img.rgb);
    writeMs += MsSince(w0);
    sumRay += img.raycastMs, sumShade += img.shadeMs;
    timing["views"].push_back({{"name", name}, {"raycast_ms", img.raycastMs}, {"shade_ms", img.shadeMs},
                               {"total_ms", img.raycastMs + img.shadeMs}, {"kernels_per_pixel", 0.0},
                               {"visibility_rays", img.stats.kernelEvals}, {"hit_pixels", img.hitPixels}});
    progress.Add();
  }
  progress.Done();
  const double n = double(views.size());
  timing["mean"] = {{"raycast_ms", sumRay / n}, {"shade_ms", sumShade / n}, {"total_ms", (sumRay + sumShade) / n},
                    {"kernels_per_pixel", 0.0}};
  timing["width"] = views.front().second.width;
  timing["height"] = views.front().second.height;
  timing["write_ms"] = writeMs;
  WriteFileAtomically((fs::path(o.out) / "timing.json").string(), timing.dump(2) + "\n");
  fmt::print("render: {} views ({}x{}, {}{}, {} training views: {} bytes as {}, {} raw): {:.1f} ms per frame -> {}\n",
             views.size(), views.front().second.width, views.front().second.height, o.method,
             oracle ? " with the depth ORACLE (the views' own depth maps, no proxy)" : "", train.size(),
             o.jpeg > 0 ? jpegBytes : pngBytes, o.jpeg > 0 ? fmt::format("JPEG of quality {}", o.jpeg) : fileKind, rawBytes,
             (sumRay + sumShade) / n, o.shownOut);
}

// Renders the samples as points (the point viewer), with the default angle from the rig.
void RenderPointsViews(const std::vector<std::pair<std::string, Camera>>& views, const SamplesIndex& index, PointsParams pp,
                       std::chrono::steady_clock::time_point t0) {
  if (o.angle == 0) {
    // A sample is drawn when its direction is within the angle of the direction to the viewer:
    // the angle must reach the training camera nearest to each rendered one, or a held-out
    // view between training cameras stays empty.
    Bounds3f b;
    for (const BlockInfo& bi : index.blocks) b.Extend(bi.bounds);
    std::vector<Vec3d> train;
    if (!o.dataset.empty()) {
      const Dataset ds = ReadDataset(o.dataset, /*requireImages=*/false, o.datasetOptions);
      for (int f : ds.Split("train")) train.push_back(ds.frames[size_t(f)].camera.Center());
    }
    double widest = 0;
    const Vec3d c = b.Empty() ? Vec3d(Vec3d::Zero()) : Vec3d(b.Center().cast<double>());
    for (const auto& [name, cam] : views) {
      double nearest = kPi;
      const Vec3d a = (cam.Center() - c).normalized();
      for (const Vec3d& t : train) nearest = std::min(nearest, std::acos(std::clamp(a.dot((t - c).normalized()), -1.0, 1.0)));
      widest = std::max(widest, nearest);
    }
    pp.angleDeg = train.empty() ? 4.0 : std::clamp(1.25 * widest * 180 / kPi, 2.0, 30.0);
    fmt::print("render: points drawn within {:.1f} degrees of the direction to the viewer{}\n", pp.angleDeg,
               train.empty() ? "" : " (1.25 x the widest gap between a rendered and a training camera)");
  }
  pp.Validate();
  const PointCloud cloud = LoadPointCloud(o.input, index, pp);
  const double loadMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  MakeDirectories(o.out);
  nlohmann::json timing = {{"views", nlohmann::json::array()}, {"threads", MaxThreads()}, {"method", "points"},
                           {"cull", "frustum"}, {"load_ms", loadMs}, {"build_ms", 0.0}};
  int64_t blockBytes = 0;
  for (const auto& e : fs::directory_iterator(o.input))
    if (e.is_regular_file() && e.path().extension() == ".bin") blockBytes += int64_t(e.file_size());
  timing["size"] = SizeJson("SAMPLES blocks", blockBytes, index.stats.trainingPixels);
  double writeMs = 0, sumMs = 0;
  Progress progress("render", int64_t(views.size()));
  for (const auto& [name, cam] : views) {
    const PointsImage img = RenderPoints(cloud, cam, pp);
    if (img.pointsDrawn == 0)
      Warn("view '{}': no sample lies within {:.1f} degrees of its viewing direction: the image is background only "
           "(a larger --angle draws more)", name, pp.angleDeg);
    const auto w0 = std::chrono::steady_clock::now();
    WritePng8((fs::path(o.out) / (name + ".png")).string(), img.width, img.height, 3, img.rgb);
    writeMs += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - w0).count();
    sumMs += img.splatMs;
    timing["views"].push_back({{"name", name}, {"raycast_ms", 0.0}, {"shade_ms", img.splatMs},
                               {"total_ms", img.splatMs}, {"kernels_per_pixel", 0.0},
                               {"points_drawn", img.pointsDrawn}, {"blocks_culled", img.blocksCulled}});
    progress.Add();
  }
  progress.Done();
  const double mean = sumMs / double(views.size());
  timing["mean"] = {{"raycast_ms", 0.0}, {"shade_ms", mean}, {"total_ms", mean}, {"kernels_per_pixel", 0.0}};
  timing["width"] = views.front().second.width;
  timing["height"] = views.front().second.height;
  timing["write_ms"] = writeMs;
  WriteFileAtomically((fs::path(o.out) / "timing.json").string(), timing.dump(2) + "\n");
  fmt::print("render: {} views ({}x{}, points) in {:.1f} ms per view -> {}\n", views.size(), views.front().second.width,
             views.front().second.height, mean, o.shownOut);
}

// --out must not be a folder of the inputs: renders named like the views would overwrite a data
// set's images (and eval would then score the ground truth against itself), or mix with a
// SAMPLES folder.
void RefuseOutOverInputs() {
  std::error_code ec;
  const fs::path out = fs::weakly_canonical(o.out, ec);
  if (ec) return;
  const auto refuse = [&](const fs::path& folder, const std::string& what) {
    std::error_code e;
    if (fs::weakly_canonical(folder, e) == out && !e)
      throw Error("--out {} is the folder of {}: rendering there would overwrite or mix with it; choose another folder",
                  o.out, what);
  };
  for (const std::string& path : {o.dataset, o.training}) {
    if (path.empty() || !fs::exists(path, ec)) continue;
    const Dataset ds = ReadDataset(path, false, o.datasetOptions);
    std::set<std::string> folders;
    for (const Frame& f : ds.frames)
      if (!f.imagePath.empty() && fs::exists(f.imagePath, ec)) folders.insert(fs::path(f.imagePath).parent_path().string());
    for (const std::string& folder : folders) refuse(folder, "the images of the data set " + path);
  }
  if (!o.input.empty() && fs::is_directory(o.input, ec)) refuse(o.input, "the input " + o.input);
}

}  // namespace

void AddRenderCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("render", "Render views of a model (smoe), of samples (points) or of training views (ulr, nearest)");
  cmd->add_option("INPUT", o.input, "MODEL.smoe (--method smoe) or SAMPLES folder (--method points)");
  cmd->add_option("--dataset", o.dataset, "cameras: a data set or RIG.json (e.g. an orbit)");
  cmd->add_option("--split", o.split, "train | val | test | all")->check(CLI::IsMember({"train", "val", "test", "all"}))->capture_default_str();
  cmd->add_option("--out", o.out, "output folder RENDERS (PNGs + timing.json)")->required();
  cmd->add_option("--method", o.method, "smoe | points | ulr | nearest")
      ->check(CLI::IsMember({"smoe", "points", "ulr", "nearest"}))->capture_default_str();
  cmd->add_option("--res", o.res, "render at WxH (intrinsics scaled)");
  cmd->add_option("--eye", o.eye, "single camera: position x,y,z");
  cmd->add_option("--look-at", o.lookAt, "single camera: target x,y,z");
  cmd->add_option("--up", o.up, "single camera: up vector")->capture_default_str();
  cmd->add_option("--fov", o.fov, "single camera: vertical field of view (degrees)")->capture_default_str();
  cmd->add_option("--background", o.background, "colour r,g,b of pixels that see nothing (display sRGB)");
  cmd->add_option("--threads", o.threads, "worker threads (0 = all cores)")->capture_default_str();
  cmd->add_option("--angle", o.angle,
                  "points: opening angle (degrees; default: 1.25 x the largest angle from a rendered camera to its "
                  "nearest training camera, seen from the samples' centre, in [2, 30]; 4 without training cameras)");
  cmd->add_option("--splat", o.splat, "points: splat half size (pixels)")->capture_default_str();
  cmd->add_option("--flatten", o.flatten, "points: move samples along their direction onto the plane x|y|z = --flatten-at")
      ->check(CLI::IsMember({"x", "y", "z"}));
  cmd->add_option("--flatten-at", o.flattenValue, "points: coordinate of the flattening plane")->capture_default_str();
  cmd->add_flag("--show-blocks", o.showBlocks, "points: draw the partition's block bounds");
  cmd->add_option("--proxy", o.proxy, "smoe: proxy geometry (glTF) whose object paths match the model's");
  cmd->add_option("--cull", o.cull, "smoe: bvh (safe culling) | object (every kernel of the hit object) | none (global SMoE)")
      ->check(CLI::IsMember({"bvh", "object", "none"}))->capture_default_str();
  cmd->add_flag("--no-lambertian", o.noLambertian, "smoe: no direction-marginalised fallback for unseen directions");
  cmd->add_option("--tile", o.tile, "smoe/ulr: tile size in pixels (default: smoe 16, ulr 8)");
  cmd->add_option("--repeat", o.repeat, "smoe: render each view N times; timing.json keeps the median frame time (benchmarks)")
      ->capture_default_str();
  cmd->add_flag("--raycast-only", o.raycastOnly, "smoe: ray cast the proxy but shade nothing (the speed floor)");
  cmd->add_option("--training", o.training, "ulr/nearest: the data set whose train split gives the images (default --dataset)");
  cmd->add_option("--ulr-k", o.ulrK, "ulr: cameras blended per pixel")->capture_default_str();
  cmd->add_option("--geometry", o.geometry,
                  "ulr/nearest: proxy (default) | depth: an ORACLE that takes geometry and visibility from the data set's "
                  "depth maps of the rendered and the training views (shows what the proxy costs)")
      ->check(CLI::IsMember({"proxy", "depth"}))->capture_default_str();
  cmd->add_option("--jpeg", o.jpeg,
                  "ulr/nearest: code the training images as JPEG of this quality (1-100) first, and count their JPEG "
                  "bytes as the size (rate-distortion against SMoE)");
  AddDatasetOptions(cmd, o.datasetOptions);
  cmd->add_flag("--video", o.video, "also encode RENDERS.mp4 beside RENDERS with ffmpeg, when it is installed");
  cmd->callback([] {
    const bool baseline = o.method == "ulr" || o.method == "nearest";
    if (o.input.empty() && !baseline)
      throw Error("render --method {} needs {} as INPUT", o.method, o.method == "points" ? "a SAMPLES folder" : "a MODEL.smoe");
    if (!o.input.empty() && baseline)
      throw Error("render --method {} takes no INPUT: it renders from the training views (--training DATASET)", o.method);
    if (o.geometry == "depth" && !baseline) throw Error("--geometry depth is for --method ulr or nearest");
    if (o.geometry == "depth" && (o.dataset.empty() || !o.res.empty()))
      throw Error("--geometry depth needs --dataset views at their own resolution (their depth maps), not --eye or --res");
    if ((o.method == "smoe" || (baseline && o.geometry == "proxy")) && o.proxy.empty())
      throw Error("render --method {} needs --proxy PROXY.glb", o.method);
    if (baseline && o.training.empty() && o.dataset.empty())
      throw Error("render --method {} needs --training DATASET (or --dataset, whose train split is used)", o.method);
    if (o.threads < 0) throw Error("--threads {} must be >= 0", o.threads);
    if (o.tile < 0 || o.tile > 64) throw Error("--tile {} must be in [1, 64] (0 = the method's default)", o.tile);
    if (o.repeat < 1 || o.repeat > 1000) throw Error("--repeat {} must be in [1, 1000]", o.repeat);
    if (o.repeat > 1 && o.method != "smoe") throw Error("--repeat is for --method smoe, not {}", o.method);
    if (o.jpeg != 0 && !baseline) throw Error("--jpeg is for --method ulr or nearest, not {}", o.method);
    if (o.jpeg < 0 || o.jpeg > 100) throw Error("--jpeg {} must be a JPEG quality in [1, 100]", o.jpeg);
    const bool single = !o.eye.empty() || !o.lookAt.empty();
    if (single == !o.dataset.empty())
      throw Error("give either --dataset DATASET (with --split) or a single camera (--eye and --look-at)");
    if (single && (o.eye.empty() || o.lookAt.empty())) throw Error("a single camera needs both --eye and --look-at");
    if (!(o.fov > 0 && o.fov < 180)) throw Error("--fov {} must be in (0, 180) degrees", o.fov);
    std::optional<std::pair<int, int>> res;
    if (!o.res.empty()) res = ParseResolution(o.res, "--res");
    RefuseOutOverInputs();

    PointsParams pp;
    pp.angleDeg = o.angle;
    pp.splatRadius = o.splat;
    pp.showBlocks = o.showBlocks;
    pp.flattenAxis = o.flatten.empty() ? -1 : o.flatten[0] - 'x';
    pp.flattenValue = o.flattenValue;
    // Background: --background, else the data set's, else the model's / SAMPLES' estimate (the
    // baselines estimate it from their training views the same way).
    std::optional<Vec3f> declared;
    const auto t0 = std::chrono::steady_clock::now();
    SamplesIndex index;
    Model model;
    if (o.method == "points") {
      index = ReadSamplesIndex(o.input);
      pp.background = index.background;
    } else if (baseline) {
      const Dataset tr = ReadDataset(o.training.empty() ? o.dataset : o.training, /*requireImages=*/false, o.datasetOptions);
      if (tr.background) declared = *tr.background;
    } else {
      model = ReadModel(o.input);
      pp.background = model.background;
    }
    if (!o.background.empty()) declared = ParseVec3(o.background, "--background").cast<float>();

    // Cameras and output names.
    std::vector<std::pair<std::string, Camera>> views;
    if (single) {
      const auto [w, h] = res.value_or(std::pair<int, int>{512, 512});
      views.push_back({"camera", LookAtCamera(ParseVec3(o.eye, "--eye"), ParseVec3(o.lookAt, "--look-at"),
                                              ParseVec3(o.up, "--up"), o.fov * kPi / 180, w, h)});
    } else {
      const Dataset ds = ReadDataset(o.dataset, /*requireImages=*/false, o.datasetOptions);
      if (o.background.empty() && ds.background) declared = *ds.background;
      for (int f : ds.Split(o.split)) {
        Camera c = ds.frames[size_t(f)].camera;
        if (res) c = Rescaled(c, res->first, res->second);
        views.push_back({ds.frames[size_t(f)].name, c});
      }
      if (views.empty()) throw Error("{}: the {} split has no cameras", o.dataset, o.split);
    }
    if (declared) pp.background = *declared;
    ThreadLimit limit(o.threads);
    // Into a fresh folder swapped in whole at the end: an interrupted or failed render leaves the
    // previous RENDERS as it was, never a mix of old and new views.
    const std::string out = o.out;
    const auto ours = [](const std::string& name, bool folder) {
      return !folder && (name == "timing.json" || name[0] == '.' ||
                         (name.size() > 4 && name.compare(name.size() - 4, 4, ".png") == 0));
    };
    BuildFolderAtomically(out, "RENDERS", ours, [&](const std::string& tmp) {
      o.out = tmp;
      o.shownOut = out;
      try {
        if (o.method == "smoe")
          RenderSmoeViews(model, views, pp.background, t0);
        else if (baseline)
          RenderBaselineViews(views, declared, t0);
        else
          RenderPointsViews(views, index, pp, t0);
      } catch (...) {
        o.out = out;
        throw;
      }
      o.out = out;
    });
    if (o.video) EncodeVideo(views);
  });
}

}  // namespace smoe::cli
