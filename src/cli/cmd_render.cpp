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
#include "smoe/render/render_views.h"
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
};
static Opts o;

// --video: RENDERS.mp4 beside the (complete) RENDERS folder, the views in camera order.
void EncodeVideo(const std::vector<NamedCamera>& views) {
  std::string folder = fs::path(o.out).lexically_normal().string();
  while (folder.size() > 1 && folder.back() == '/') folder.pop_back();
  const std::string mp4 = folder + ".mp4";
  if (!HaveFfmpeg()) {
    fmt::print("  ffmpeg is not installed (scripts/install-deps.sh installs it): the frames are in {}\n", o.out);
    return;
  }
  std::vector<std::string> frames;
  for (const NamedCamera& v : views) frames.push_back((fs::path(folder) / (v.name + ".png")).string());
  EncodeMp4(frames, mp4);
  fmt::print("  video: {} ({} frames at 30 per second, H.264)\n", mp4, frames.size());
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
    if (o.threads < 0) throw Error("--threads {} must be >= 0", o.threads);
    if (o.tile < 0 || o.tile > 64) throw Error("--tile {} must be in [1, 64] (0 = the method's default)", o.tile);
    RenderViewsParams rp;
    rp.method = ParseRenderMethod(o.method);
    rp.input = o.input, rp.proxy = o.proxy, rp.training = o.training, rp.dataset = o.dataset, rp.split = o.split;
    rp.datasetOptions = o.datasetOptions;
    rp.smoe.regression.cull = ParseCullMode(o.cull);
    rp.smoe.regression.lambertianFallback = !o.noLambertian;
    rp.smoe.raycastOnly = o.raycastOnly;
    rp.repeat = o.repeat;
    rp.ulr.k = o.ulrK;
    if (o.tile > 0) rp.smoe.tileSize = rp.ulr.tileSize = o.tile;
    rp.depthOracle = o.geometry == "depth";
    rp.jpeg = o.jpeg;
    rp.points.angleDeg = o.angle;
    rp.points.splatRadius = o.splat;
    rp.points.showBlocks = o.showBlocks;
    rp.points.flattenAxis = o.flatten.empty() ? -1 : o.flatten[0] - 'x';
    rp.points.flattenValue = o.flattenValue;
    rp.Validate();
    const bool single = !o.eye.empty() || !o.lookAt.empty();
    if (single == !o.dataset.empty())
      throw Error("give either --dataset DATASET (with --split) or a single camera (--eye and --look-at)");
    if (single && (o.eye.empty() || o.lookAt.empty())) throw Error("a single camera needs both --eye and --look-at");
    if (!(o.fov > 0 && o.fov < 180)) throw Error("--fov {} must be in (0, 180) degrees", o.fov);
    std::optional<std::pair<int, int>> res;
    if (!o.res.empty()) res = ParseResolution(o.res, "--res");

    if (rp.depthOracle && (single || res))
      throw Error("--geometry depth needs --dataset views at their own resolution (their depth maps), not --eye or --res");
    RefuseOutOverInputs();

    // Background: --background, else the data set's (for ulr / nearest, the training set's),
    // else the model's / SAMPLES' / training views' estimate (RenderViewsParams::background).
    std::optional<Vec3f> declared;
    if (baseline) {
      const Dataset tr = ReadDataset(o.training.empty() ? o.dataset : o.training, /*requireImages=*/false, o.datasetOptions);
      if (tr.background) declared = *tr.background;
    }
    if (!o.background.empty()) declared = ParseVec3(o.background, "--background").cast<float>();

    // Cameras and output names.
    std::vector<NamedCamera> views;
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
    rp.background = declared;
    ThreadLimit limit(o.threads);
    // Into a fresh folder swapped in whole at the end: an interrupted or failed render leaves the
    // previous RENDERS as it was, never a mix of old and new views.
    const auto ours = [](const std::string& name, bool folder) {
      return !folder && (name == "timing.json" || name[0] == '.' ||
                         (name.size() > 4 && name.compare(name.size() - 4, 4, ".png") == 0));
    };
    RenderViewsResult result;
    BuildFolderAtomically(o.out, "RENDERS", ours, [&](const std::string& tmp) { result = RenderViews(rp, views, tmp); });
    fmt::print("render: {} -> {}\n", result.summary, o.out);
    for (const std::string& note : result.notes) fmt::print("  {}\n", note);
    if (o.video) EncodeVideo(views);
  });
}

}  // namespace smoe::cli
