// smoe capture: renders a glTF scene (or a built-in scene) from the cameras of a rig into a
// data set. The rig is either built here from the rig flags (the same flags as `smoe rig`,
// framed by the scene's bounds) or read from a RIG.json.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "commands.h"
#include "options.h"
#include "rig_flags.h"
#include "smoe/capture/capture.h"
#include "smoe/capture/rig.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/parallel.h"
#include "smoe/io/dataset.h"
#include "smoe/scene/builtin.h"

namespace smoe::cli {
namespace {

struct CaptureFlags {
  std::string scene, rig, out, res;
  RigFlags rigFlags;  // PIPELINE.md "Rig flags", as in `smoe rig`; meaningless with a RIG.json
  // Capture.
  int spp = 16, threads = 0;
  uint64_t seed = 0;
  float exposure = 1.f;
  int64_t plyPoints = CaptureParams{}.plyPoints;
  std::string background;
};

CaptureParams ToCaptureParams(const CaptureFlags& f) {
  CaptureParams p;
  p.spp = f.spp;
  p.seed = f.seed;
  p.exposure = f.exposure;
  p.plyPoints = f.plyPoints;
  if (!f.background.empty()) p.background = ParseVec3(f.background, "--background").cast<float>();
  return p;
}

void Run(const CaptureFlags& f) {
  // Everything is validated before the scene is loaded or anything is rendered.
  const CaptureParams params = ToCaptureParams(f);
  params.Validate();
  const bool fromType = IsRigType(f.rig);
  std::optional<RigParams> rigParams;
  if (fromType) {
    rigParams = ToRigParams(f.rigFlags, f.rig, f.res, f.seed);
    rigParams->Validate();
  } else {
    for (const CLI::Option* o : f.rigFlags.options)
      if (o->count())
        throw Error("{} is a rig flag: it needs --rig TYPE (plane|cuboid|cylinder|sphere|random|orbit), not the "
                    "rig file '{}'", o->get_name(), f.rig);
    if (!std::filesystem::exists(f.rig))
      throw Error("--rig '{}' is neither a rig type (plane|cuboid|cylinder|sphere|random|orbit) nor an existing "
                  "RIG.json", f.rig);
  }
  std::optional<std::pair<int, int>> res;
  if (!fromType && !f.res.empty()) res = ParseResolution(f.res, "--res");
  ThreadLimit limit(f.threads);

  const auto start = std::chrono::steady_clock::now();
  Dataset rig;
  if (!fromType) {  // a bad rig file fails before the (possibly large) scene is loaded
    rig = ReadDataset(f.rig, /*requireImages=*/false);
    if (res)
      for (Frame& fr : rig.frames) fr.camera = Rescaled(fr.camera, res->first, res->second);
  }
  const Scene scene = LoadSceneArgument(f.scene);
  if (fromType) {
    const Bounds3f bounds = scene.Bounds();
    rig = MakeRig(*rigParams, bounds.Empty() ? std::nullopt : std::optional<Bounds3f>(bounds));
  }
  // Into a fresh folder swapped in whole at the end: an interrupted capture over an existing
  // data set leaves it intact, and no stale view of an earlier capture survives.
  const auto ours = [](const std::string& name, bool folder) {
    return name[0] == '.' || (!folder && (name == "transforms.json" || name == "sparse_pc.ply")) ||
           (folder && (name == "images" || name == "depth" || name == "ids"));
  };
  Dataset out;
  BuildFolderAtomically(f.out, "data set", ours, [&](const std::string& tmp) { out = CaptureViews(scene, rig, params, tmp); });
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  const Camera& cam0 = out.frames.front().camera;
  bool sameSize = true;
  for (const Frame& fr : out.frames) sameSize &= fr.camera.width == cam0.width && fr.camera.height == cam0.height;
  const std::string size = sameSize ? fmt::format("{}x{}", cam0.width, cam0.height) : std::string("mixed sizes");
  std::printf("capture: %zu views (%zu train, %zu test) at %s, %d spp, %zu objects in %.1f s -> %s\n",
              out.frames.size(), out.trainFiles.size(), out.testFiles.size(), size.c_str(), params.spp,
              out.objects.size(), seconds, f.out.c_str());
}

}  // namespace

void AddCaptureCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "capture",
      "Render ground-truth views of a scene into a data set (colour, depth, object IDs, poses, splits): "
      "smoe capture SCENE (--rig TYPE [rig flags] | --rig RIG.json) [--holdout N] [--res WxH] [--spp S] "
      "[--seed S] [--background r,g,b] --out DATASET");
  auto f = std::make_shared<CaptureFlags>();
  cmd->add_option("scene", f->scene, "glTF scene (.gltf / .glb) or built-in scene name (smoe scene list)")->required();
  cmd->add_option("--rig", f->rig, "Rig type (plane|cuboid|cylinder|sphere|random|orbit) or a RIG.json")->required();
  cmd->add_option("--out", f->out, "Output data set folder")->required();
  cmd->add_option("--spp", f->spp, "Samples per pixel, stratified (rounded up to a square; default 16)");
  cmd->add_option("--seed", f->seed, "Seed of the anti-aliasing / lighting samples and of random rigs (default 0)");
  cmd->add_option("--background", f->background, "Display sRGB r,g,b in [0,1] of pixels that see no geometry (default 0,0,0)");
  cmd->add_option("--exposure", f->exposure, "Multiplies linear radiance before the sRGB transfer (default 1)");
  cmd->add_option("--ply-points", f->plyPoints,
                  "Points of sparse_pc.ply (nerfstudio's ply_file_path): training pixels at their depth (0 = none)")
      ->capture_default_str();
  cmd->add_option("--threads", f->threads, "Worker threads (default 0: all cores)");
  cmd->add_option("--res", f->res, "Image size WxH (default 256x256; with a RIG.json: rescales its cameras)");
  AddRigFlags(cmd, f->rigFlags);  // the rig flags of `smoe rig`
  cmd->callback([f] { Run(*f); });
}

}  // namespace smoe::cli
