// smoe capture: renders a glTF scene (or a built-in scene) from the cameras of a rig into a
// data set. The rig is either built here from the rig flags (the same flags as `smoe rig`,
// framed by the scene's bounds) or read from a RIG.json.
#include <chrono>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "commands.h"
#include "options.h"
#include "smoe/capture/capture.h"
#include "smoe/capture/rig.h"
#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/io/dataset.h"
#include "smoe/scene/builtin.h"

namespace smoe::cli {
namespace {

struct CaptureFlags {
  std::string scene, rig, out;
  // Rig flags (PIPELINE.md "Rig flags"), as in `smoe rig`.
  int count = 0, rings = 0, perRing = 0, subdiv = -1, holdout = 0;
  std::string grid, res, center, rotate, camera = "pinhole", shell;
  bool inward = false;
  double radius = 0, fov = 0, baseline = 0, height = 0, scale = 1, jitter = 2, elevation = 0;
  // Capture.
  int spp = 16, threads = 0;
  uint64_t seed = 0;
  float exposure = 1.f;
  std::string background;
  std::vector<CLI::Option*> rigOnly;  // meaningless with a RIG.json
  CLI::Option *radiusOpt = nullptr, *fovOpt = nullptr, *baselineOpt = nullptr, *heightOpt = nullptr,
              *centerOpt = nullptr, *resOpt = nullptr, *holdoutOpt = nullptr;
};

bool IsRigType(const std::string& s) {
  for (RigType t : {RigType::Plane, RigType::Cuboid, RigType::Cylinder, RigType::Sphere, RigType::Random, RigType::Orbit})
    if (s == RigTypeName(t)) return true;
  return false;
}

std::pair<int, int> ParseGrid(const std::string& s) {
  if (s.find_first_of("xX") != std::string::npos) return ParseResolution(s, "--grid");
  char* end = nullptr;
  const long n = std::strtol(s.c_str(), &end, 10);
  if (s.empty() || *end || n < 1 || n > 100000) throw Error("--grid '{}' must be NXxNY or N", s);
  return {int(n), int(n)};
}

std::pair<double, double> ParseShell(const std::string& s) {
  const size_t comma = s.find(',');
  char* e1 = nullptr;
  char* e2 = nullptr;
  const std::string a = s.substr(0, comma), b = comma == std::string::npos ? "" : s.substr(comma + 1);
  const double inner = std::strtod(a.c_str(), &e1), outer = std::strtod(b.c_str(), &e2);
  if (a.empty() || b.empty() || *e1 || *e2) throw Error("--shell '{}' must be inner,outer", s);
  return {inner, outer};
}

CameraModel ParseCameraFlag(const std::string& s) {
  if (s == "pinhole") return CameraModel::Pinhole;
  if (s == "equidistant") return CameraModel::Equidistant;
  if (s == "equisolid") return CameraModel::Equisolid;
  throw Error("--camera '{}' is not one of pinhole, equidistant, equisolid", s);
}

RigParams ToRigParams(const CaptureFlags& f) {
  RigParams p;
  p.type = ParseRigType(f.rig);
  p.count = f.count;
  if (!f.grid.empty()) std::tie(p.gridX, p.gridY) = ParseGrid(f.grid);
  p.rings = f.rings;
  p.perRing = f.perRing;
  p.subdiv = f.subdiv;
  p.inward = f.inward;
  if (f.radiusOpt->count()) p.radius = f.radius;
  if (f.centerOpt->count()) p.center = ParseVec3(f.center, "--center");
  if (f.fovOpt->count()) p.fovDeg = f.fov;
  if (f.baselineOpt->count()) p.baseline = f.baseline;
  if (f.heightOpt->count()) p.height = f.height;
  if (!f.rotate.empty()) p.rotationDeg = ParseVec3(f.rotate, "--rotate");
  p.scale = f.scale;
  p.camera = ParseCameraFlag(f.camera);
  if (!f.res.empty()) std::tie(p.width, p.height_px) = ParseResolution(f.res, "--res");
  p.holdout = f.holdout;
  p.seed = f.seed;
  p.jitterDeg = f.jitter;
  if (!f.shell.empty()) std::tie(p.shellInner, p.shellOuter) = ParseShell(f.shell);
  p.elevationDeg = f.elevation;
  return p;
}

CaptureParams ToCaptureParams(const CaptureFlags& f) {
  CaptureParams p;
  p.spp = f.spp;
  p.seed = f.seed;
  p.exposure = f.exposure;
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
    rigParams = ToRigParams(f);
    rigParams->Validate();
  } else {
    for (const CLI::Option* o : f.rigOnly)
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
  const Dataset out = CaptureViews(scene, rig, params, f.out);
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
  cmd->add_option("--threads", f->threads, "Worker threads (default 0: all cores)");
  f->resOpt = cmd->add_option("--res", f->res, "Image size WxH (default 256x256; with a RIG.json: rescales its cameras)");
  // The rig flags of `smoe rig`.
  auto rigOnly = [&](CLI::Option* o) {
    f->rigOnly.push_back(o);
    return o;
  };
  rigOnly(cmd->add_option("--count", f->count, "Cameras: sphere (Fibonacci lattice), random (default 100), orbit (default 120)"));
  rigOnly(cmd->add_option("--grid", f->grid, "Plane (default 5x5) / cuboid per-face (default 3x3) grid, NXxNY or N"));
  rigOnly(cmd->add_option("--rings", f->rings, "Cylinder rings (default 3)"));
  rigOnly(cmd->add_option("--per-ring", f->perRing, "Cylinder cameras per ring (default 12)"));
  rigOnly(cmd->add_option("--subdiv", f->subdiv, "Sphere icosphere level: 12/42/162/642 cameras for 0..3 (default 1)"));
  rigOnly(cmd->add_flag("--inward", f->inward, "Cameras look towards the rig centre (default outward)"));
  f->radiusOpt = rigOnly(cmd->add_option("--radius", f->radius, "Rig radius; default 2.5 x the scene's bounding-sphere radius"));
  f->centerOpt = rigOnly(cmd->add_option("--center", f->center, "Rig centre x,y,z; default the scene's bounding-box centre"));
  f->fovOpt = rigOnly(cmd->add_option("--fov", f->fov,
                                      "Vertical fov in degrees (fisheye: image-circle fov, default 180); default "
                                      "inward: frames the scene's bounding sphere with a 5 % margin, outward: 60"));
  rigOnly(cmd->add_option("--camera", f->camera, "Camera model: pinhole|equidistant|equisolid (default pinhole)"));
  f->holdoutOpt = rigOnly(cmd->add_option("--holdout", f->holdout, "Extra test cameras between the training cameras (default 0)"));
  f->baselineOpt = rigOnly(cmd->add_option("--baseline", f->baseline, "Plane/cuboid grid spacing"));
  f->heightOpt = rigOnly(cmd->add_option("--height", f->height, "Cylinder height; default the radius"));
  rigOnly(cmd->add_option("--rotate", f->rotate, "Rig rotation rx,ry,rz in degrees (XYZ Euler)"));
  rigOnly(cmd->add_option("--scale", f->scale, "Rig scale about its centre (default 1)"));
  rigOnly(cmd->add_option("--jitter", f->jitter, "Random rig: look-direction jitter in degrees (default 2)"));
  rigOnly(cmd->add_option("--shell", f->shell, "Random rig: shell radii as fractions of the radius, inner,outer (default 0.8,1.2)"));
  rigOnly(cmd->add_option("--elevation", f->elevation, "Orbit: elevation of the circle in degrees (default 0)"));
  cmd->callback([f] { Run(*f); });
}

}  // namespace smoe::cli
