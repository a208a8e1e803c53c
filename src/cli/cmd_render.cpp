// smoe render [INPUT] (--dataset DATASET [--split S] | --eye/--look-at) --out RENDERS: renders
// views of a representation: --method smoe (MODEL.smoe + proxy), points (SAMPLES), or the
// ulr / nearest baselines from the training views (proxy + --training).
#include <memory>

#include <fmt/format.h>

#include "commands.h"
#include "options.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/parallel.h"
#include "smoe/io/dataset.h"
#include "smoe/io/video.h"
#include "smoe/render/render_views.h"

namespace smoe::cli {
namespace {

// RenderViewsParams' own fields are bound to their flags; ToParams parses the others into it.
struct Opts {
  Opts() { params.points.angleDeg = 0; }  // --angle 0: from the training cameras
  RenderViewsParams params;
  std::string out, method = "smoe", res, eye, lookAt, up = "0,1,0", flatten, background, cull = "bvh";
  std::string geometry = "proxy";
  double fov = 50;
  int threads = 0, tile = 0;  // tile 0: the method's default
  bool noLambertian = false, video = false;
};

RenderViewsParams ToParams(const Opts& o) {
  RenderViewsParams rp = o.params;
  rp.method = ParseRenderMethod(o.method);
  rp.smoe.regression.cull = ParseCullMode(o.cull);
  rp.smoe.regression.lambertianFallback = !o.noLambertian;
  if (o.tile > 0) rp.smoe.tileSize = rp.ulr.tileSize = o.tile;
  rp.depthOracle = o.geometry == "depth";
  rp.points.flattenAxis = o.flatten.empty() ? -1 : o.flatten[0] - 'x';
  return rp;
}

void Run(const Opts& o) {
  if (o.threads < 0) throw Error("--threads {} must be >= 0", o.threads);
  if (o.tile < 0 || o.tile > 64) throw Error("--tile {} must be in [1, 64] (0 = the method's default)", o.tile);
  RenderViewsParams rp = ToParams(o);
  rp.Validate();
  const bool single = !o.eye.empty() || !o.lookAt.empty();
  if (single == !rp.dataset.empty())
    throw Error("give either --dataset DATASET (with --split) or a single camera (--eye and --look-at)");
  if (single && (o.eye.empty() || o.lookAt.empty())) throw Error("a single camera needs both --eye and --look-at");
  if (!(o.fov > 0 && o.fov < 180)) throw Error("--fov {} must be in (0, 180) degrees", o.fov);
  std::optional<std::pair<int, int>> res;
  if (!o.res.empty()) res = ParseResolution(o.res, "--res");
  if (rp.depthOracle && (single || res))
    throw Error("--geometry depth needs --dataset views at their own resolution (their depth maps), not --eye or --res");
  RefuseOutOverInputs(rp, o.out);

  // Background: --background, else the data set's (for ulr / nearest, the training set's),
  // else the model's / SAMPLES' / training views' estimate (RenderViewsParams::background).
  if (rp.method == RenderMethod::Ulr || rp.method == RenderMethod::Nearest)
    rp.background = ReadDataset(rp.training.empty() ? rp.dataset : rp.training, false, rp.datasetOptions).background;
  if (!o.background.empty()) rp.background = ParseVec3(o.background, "--background").cast<float>();
  std::vector<NamedCamera> views;
  if (single) {
    const auto [w, h] = res.value_or(std::pair<int, int>{512, 512});
    views.push_back({"camera", LookAtCamera(ParseVec3(o.eye, "--eye"), ParseVec3(o.lookAt, "--look-at"),
                                            ParseVec3(o.up, "--up"), o.fov * kPi / 180, w, h)});
  } else {
    const Dataset ds = ReadDataset(rp.dataset, /*requireImages=*/false, rp.datasetOptions);
    if (o.background.empty() && ds.background) rp.background = ds.background;
    views = SplitViews(ds, rp.dataset, rp.split, res);
  }
  ThreadLimit limit(o.threads);
  // Into a fresh folder swapped in whole at the end: an interrupted or failed render leaves the
  // previous RENDERS as it was, never a mix of old and new views.
  RenderViewsResult result;
  BuildFolderAtomically(o.out, "RENDERS", IsRendersEntry,
                        [&](const std::string& tmp) { result = RenderViews(rp, views, tmp); });
  fmt::print("render: {} -> {}\n", result.summary, o.out);
  for (const std::string& note : result.notes) fmt::print("  {}\n", note);
  if (o.video && !HaveFfmpeg()) {
    fmt::print("  ffmpeg is not installed (scripts/install-deps.sh installs it): the frames are in {}\n", o.out);
  } else if (o.video) {
    std::vector<std::string> stems;
    for (const NamedCamera& v : views) stems.push_back(v.name);
    fmt::print("  video: {} ({} frames at 30 per second, H.264)\n", EncodeFolderMp4(o.out, stems), stems.size());
  }
}

}  // namespace

void AddRenderCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("render", "Render views of a model (smoe), of samples (points) or of training views (ulr, nearest)");
  auto o = std::make_shared<Opts>();  // bound to the flags: lives as long as the callback
  cmd->add_option("INPUT", o->params.input, "MODEL.smoe (--method smoe) or SAMPLES folder (--method points)");
  cmd->add_option("--dataset", o->params.dataset, "cameras: a data set or RIG.json (e.g. an orbit)");
  cmd->add_option("--split", o->params.split, "train | val | test | all")
      ->check(CLI::IsMember({"train", "val", "test", "all"}))->capture_default_str();
  cmd->add_option("--out", o->out, "output folder RENDERS (PNGs + timing.json)")->required();
  cmd->add_option("--method", o->method, "smoe | points | ulr | nearest")
      ->check(CLI::IsMember({"smoe", "points", "ulr", "nearest"}))->capture_default_str();
  cmd->add_option("--res", o->res, "render at WxH (intrinsics scaled)");
  cmd->add_option("--eye", o->eye, "single camera: position x,y,z");
  cmd->add_option("--look-at", o->lookAt, "single camera: target x,y,z");
  cmd->add_option("--up", o->up, "single camera: up vector")->capture_default_str();
  cmd->add_option("--fov", o->fov, "single camera: vertical field of view (degrees)")->capture_default_str();
  cmd->add_option("--background", o->background, "colour r,g,b of pixels that see nothing (display sRGB)");
  cmd->add_option("--threads", o->threads, "worker threads (0 = all cores)")->capture_default_str();
  cmd->add_option("--angle", o->params.points.angleDeg,
                  "points: opening angle (degrees; default: 1.25 x the largest angle from a rendered camera to its "
                  "nearest training camera, seen from the samples' centre, in [2, 30]; 4 without training cameras)");
  cmd->add_option("--splat", o->params.points.splatRadius, "points: splat half size (pixels)")->capture_default_str();
  cmd->add_option("--flatten", o->flatten,
                  "points: move samples along their direction onto the plane x|y|z = --flatten-at")
      ->check(CLI::IsMember({"x", "y", "z"}));
  cmd->add_option("--flatten-at", o->params.points.flattenValue, "points: coordinate of the flattening plane")
      ->capture_default_str();
  cmd->add_flag("--show-blocks", o->params.points.showBlocks, "points: draw the partition's block bounds");
  cmd->add_option("--proxy", o->params.proxy, "smoe: proxy geometry (glTF) whose object paths match the model's");
  cmd->add_option("--cull", o->cull,
                  "smoe: bvh (safe culling) | object (every kernel of the hit object) | none (global SMoE)")
      ->check(CLI::IsMember({"bvh", "object", "none"}))->capture_default_str();
  cmd->add_flag("--no-lambertian", o->noLambertian, "smoe: no direction-marginalised fallback for unseen directions");
  cmd->add_option("--tile", o->tile, "smoe/ulr: tile size in pixels (default: smoe 16, ulr 8)");
  cmd->add_option("--repeat", o->params.repeat,
                  "smoe: render each view N times; timing.json keeps the median frame time (benchmarks)")
      ->capture_default_str();
  cmd->add_flag("--raycast-only", o->params.smoe.raycastOnly,
                "smoe: ray cast the proxy but shade nothing (the speed floor)");
  cmd->add_option("--training", o->params.training,
                  "ulr/nearest: the data set whose train split gives the images (default --dataset)");
  cmd->add_option("--ulr-k", o->params.ulr.k, "ulr: cameras blended per pixel")->capture_default_str();
  cmd->add_option("--geometry", o->geometry,
                  "ulr/nearest: proxy (default) | depth: an ORACLE that takes geometry and visibility from the data set's "
                  "depth maps of the rendered and the training views (shows what the proxy costs)")
      ->check(CLI::IsMember({"proxy", "depth"}))->capture_default_str();
  cmd->add_option("--jpeg", o->params.jpeg,
                  "ulr/nearest: code the training images as JPEG of this quality (1-100) first, and count their JPEG "
                  "bytes as the size (rate-distortion against SMoE)");
  AddDatasetOptions(cmd, o->params.datasetOptions);
  cmd->add_flag("--video", o->video, "also encode RENDERS.mp4 beside RENDERS with ffmpeg, when it is installed");
  cmd->callback([o] { Run(*o); });
}

}  // namespace smoe::cli
