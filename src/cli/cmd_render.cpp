// smoe render [INPUT] (--dataset DATASET [--split S] | --eye/--look-at) --out RENDERS: renders
// views of a representation. Built: --method points (SAMPLES). The SMoE renderer and the ULR /
// nearest baselines are later stages and say so.
#include <chrono>
#include <filesystem>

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
#include "smoe/render/points.h"

namespace smoe::cli {
namespace fs = std::filesystem;

void AddRenderCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("render", "Render views of a model (smoe), of samples (points) or of training views (ulr, nearest)");
  struct Opts {
    std::string input, dataset, split = "test", out, method = "smoe", res, eye, lookAt, up = "0,1,0", flatten,
                background;
    double fov = 50, angle = 4, flattenValue = 0;
    int threads = 0, splat = 1;
    bool showBlocks = false;
  };
  static Opts o;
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
  cmd->add_option("--angle", o.angle, "points: opening angle (degrees)")->capture_default_str();
  cmd->add_option("--splat", o.splat, "points: splat half size (pixels)")->capture_default_str();
  cmd->add_option("--flatten", o.flatten, "points: move samples along their direction onto the plane x|y|z = --flatten-at")
      ->check(CLI::IsMember({"x", "y", "z"}));
  cmd->add_option("--flatten-at", o.flattenValue, "points: coordinate of the flattening plane")->capture_default_str();
  cmd->add_flag("--show-blocks", o.showBlocks, "points: draw the partition's block bounds");
  cmd->callback([] {
    if (o.method != "points")
      throw Error("render --method {} is not built yet (the SMoE renderer and baselines are later stages); "
                  "use --method points with a SAMPLES folder", o.method);
    if (o.input.empty()) throw Error("render --method points needs a SAMPLES folder as INPUT");
    if (o.threads < 0) throw Error("--threads {} must be >= 0", o.threads);
    const bool single = !o.eye.empty() || !o.lookAt.empty();
    if (single == !o.dataset.empty())
      throw Error("give either --dataset DATASET (with --split) or a single camera (--eye and --look-at)");
    if (single && (o.eye.empty() || o.lookAt.empty())) throw Error("a single camera needs both --eye and --look-at");
    if (!(o.fov > 0 && o.fov < 180)) throw Error("--fov {} must be in (0, 180) degrees", o.fov);
    std::optional<std::pair<int, int>> res;
    if (!o.res.empty()) res = ParseResolution(o.res, "--res");

    PointsParams pp;
    pp.angleDeg = o.angle;
    pp.splatRadius = o.splat;
    pp.showBlocks = o.showBlocks;
    pp.flattenAxis = o.flatten.empty() ? -1 : o.flatten[0] - 'x';
    pp.flattenValue = o.flattenValue;
    const SamplesIndex index = ReadSamplesIndex(o.input);
    pp.background = index.background;
    if (!o.background.empty()) pp.background = ParseVec3(o.background, "--background").cast<float>();

    // Cameras and output names.
    std::vector<std::pair<std::string, Camera>> views;
    if (single) {
      const auto [w, h] = res.value_or(std::pair<int, int>{512, 512});
      views.push_back({"camera", LookAtCamera(ParseVec3(o.eye, "--eye"), ParseVec3(o.lookAt, "--look-at"),
                                              ParseVec3(o.up, "--up"), o.fov * kPi / 180, w, h)});
    } else {
      const Dataset ds = ReadDataset(o.dataset, /*requireImages=*/false);
      if (!o.background.empty()) {
      } else if (ds.background) {
        pp.background = *ds.background;
      }
      for (int f : ds.Split(o.split)) {
        Camera c = ds.frames[size_t(f)].camera;
        if (res) c = Rescaled(c, res->first, res->second);
        views.push_back({ds.frames[size_t(f)].name, c});
      }
      if (views.empty()) throw Error("{}: the {} split has no cameras", o.dataset, o.split);
    }
    pp.Validate();
    ThreadLimit limit(o.threads);
    const auto t0 = std::chrono::steady_clock::now();
    const PointCloud cloud = LoadPointCloud(o.input, index, pp);
    const double loadMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    MakeDirectories(o.out);
    nlohmann::json timing = {{"views", nlohmann::json::array()}, {"threads", MaxThreads()}, {"method", "points"},
                             {"cull", "frustum"}, {"load_ms", loadMs}, {"build_ms", 0.0}};
    double writeMs = 0, sumMs = 0;
    Progress progress("render", int64_t(views.size()));
    for (const auto& [name, cam] : views) {
      const PointsImage img = RenderPoints(cloud, cam, pp);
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
               views.front().second.height, mean, o.out);
  });
}

}  // namespace smoe::cli
