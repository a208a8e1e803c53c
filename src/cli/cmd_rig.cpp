// smoe rig: parses the rig flags (PIPELINE.md "Rig flags") into RigParams, frames the defaults
// from a scene's bounds when --scene is given, and writes RIG.json (a data set without images).
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "commands.h"
#include "options.h"
#include "smoe/capture/rig.h"
#include "smoe/core/error.h"
#include "smoe/io/dataset.h"
#include "smoe/scene/builtin.h"

namespace smoe::cli {
namespace {

struct RigFlags {
  std::string type;
  int count = 0, rings = 0, perRing = 0, subdiv = -1, holdout = 0;
  std::string grid, res = "256x256", center, rotate, camera = "pinhole", shell;
  bool inward = false;
  double radius = 0, fov = 0, baseline = 0, height = 0, scale = 1, jitter = 2, elevation = 0;
  uint64_t seed = 0;
  std::string scene, out;
  CLI::Option *radiusOpt = nullptr, *fovOpt = nullptr, *baselineOpt = nullptr, *heightOpt = nullptr,
              *centerOpt = nullptr;
};

// "NXxNY" or "N" (square grid).
std::pair<int, int> ParseGrid(const std::string& s) {
  if (s.find_first_of("xX") != std::string::npos) return ParseResolution(s, "--grid");
  char* end = nullptr;
  const long n = std::strtol(s.c_str(), &end, 10);
  if (s.empty() || *end || n < 1 || n > 65536) throw Error("--grid '{}' must be NXxNY or N", s);
  return {int(n), int(n)};
}

// "inner,outer".
std::pair<double, double> ParseShell(const std::string& s) {
  const size_t comma = s.find(',');
  if (comma == std::string::npos) throw Error("--shell '{}' must be inner,outer", s);
  const std::string a = s.substr(0, comma), b = s.substr(comma + 1);
  char* e1 = nullptr;
  char* e2 = nullptr;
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

void AddFlags(CLI::App* cmd, RigFlags& f) {
  cmd->add_option("type", f.type, "Rig type: plane|cuboid|cylinder|sphere|random|orbit")->required();
  cmd->add_option("--count", f.count,
                  "Cameras: sphere (Fibonacci lattice instead of an icosphere; default icosphere level 1), "
                  "random (default 100), orbit (default 120)");
  cmd->add_option("--grid", f.grid, "Plane (default 5x5) / cuboid per-face (default 3x3) grid, NXxNY or N");
  cmd->add_option("--rings", f.rings, "Cylinder rings (default 3)");
  cmd->add_option("--per-ring", f.perRing, "Cylinder cameras per ring (default 12)");
  cmd->add_option("--subdiv", f.subdiv, "Sphere icosphere level: 12/42/162/642 cameras for 0..3 (default 1)");
  cmd->add_flag("--inward", f.inward,
                "Cameras look towards the rig centre (the add-on's 'inverted'). Default for every rig: "
                "outward, away from the centre; a plane rig (grid at z = +radius) then looks along +Z and "
                "--inward along -Z, at the scene. Random and orbit rigs always look at the centre");
  f.radiusOpt = cmd->add_option("--radius", f.radius,
                                "Rig radius (plane distance, cube half-size); default 2.5 x the scene's "
                                "bounding-sphere radius, else 1");
  f.centerOpt = cmd->add_option("--center", f.center, "Rig centre x,y,z; default the scene's bounding-box centre, else 0");
  f.fovOpt = cmd->add_option("--fov", f.fov,
                             "Vertical fov in degrees (fisheye: image-circle fov, default 180); default inward: "
                             "frames the scene's bounding sphere with a 5 % margin, outward: 60");
  cmd->add_option("--camera", f.camera, "Camera model: pinhole|equidistant|equisolid (default pinhole)");
  cmd->add_option("--seed", f.seed, "Random rig seed (default 0)");
  cmd->add_option("--holdout", f.holdout,
                  "Extra test cameras between the training cameras (grid-cell centres, a twisted Fibonacci "
                  "lattice for spheres, new draws for random rigs, arc midpoints for orbits); default 0");
  cmd->add_option("--res", f.res, "Image size WxH (default 256x256)");
  f.baselineOpt = cmd->add_option("--baseline", f.baseline,
                                  "Plane/cuboid grid spacing; default radius / max(NX, NY) (plane), "
                                  "2 radius / max(NX, NY) (cuboid)");
  f.heightOpt = cmd->add_option("--height", f.height, "Cylinder height; default the radius");
  cmd->add_option("--rotate", f.rotate, "Rig rotation rx,ry,rz in degrees (XYZ Euler, R = Rz Ry Rx)");
  cmd->add_option("--scale", f.scale, "Rig scale about its centre (default 1)");
  cmd->add_option("--jitter", f.jitter, "Random rig: look-direction jitter in degrees (default 2)");
  cmd->add_option("--shell", f.shell, "Random rig: shell radii as fractions of the radius, inner,outer (default 0.8,1.2)");
  cmd->add_option("--elevation", f.elevation, "Orbit: elevation of the circle in degrees (default 0)");
  cmd->add_option("--scene", f.scene,
                  "glTF file or built-in scene name whose bounds frame the defaults (radius, centre, fov)");
  cmd->add_option("--out", f.out, "Output RIG.json")->required();
}

RigParams ToParams(const RigFlags& f) {
  RigParams p;
  p.type = ParseRigType(f.type);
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
  std::tie(p.width, p.height_px) = ParseResolution(f.res, "--res");
  p.holdout = f.holdout;
  p.seed = f.seed;
  p.jitterDeg = f.jitter;
  if (!f.shell.empty()) std::tie(p.shellInner, p.shellOuter) = ParseShell(f.shell);
  p.elevationDeg = f.elevation;
  return p;
}

void Run(const RigFlags& f) {
  const RigParams params = ToParams(f);
  params.Validate();  // before loading anything
  std::optional<Bounds3f> bounds;
  if (!f.scene.empty()) bounds = LoadSceneArgument(f.scene).Bounds();
  Dataset rig = MakeRig(params, bounds);
  rig.scene = f.scene;
  WriteTransforms(rig, f.out);

  const auto& j = rig.rig;
  const int64_t nTrain = int64_t(rig.trainFiles.size()), nTest = int64_t(rig.testFiles.size());
  const auto& c = j["center"];
  const bool pinhole = params.camera == CameraModel::Pinhole;
  std::printf("rig: %s, %lld cameras + %lld holdout, %s, radius %g at (%g, %g, %g), %s %.4g deg, %dx%d %s -> %s\n",
              RigTypeName(params.type).c_str(), static_cast<long long>(nTrain), static_cast<long long>(nTest),
              j["inward"].get<bool>() ? "inward" : "outward", j["radius"].get<double>(), c[0].get<double>(),
              c[1].get<double>(), c[2].get<double>(), pinhole ? "vertical fov" : "fisheye fov",
              j[pinhole ? "fov_deg" : "fisheye_fov_deg"].get<double>(), params.width, params.height_px,
              j["camera"].get<std::string>().c_str(), f.out.c_str());
}

}  // namespace

void AddRigCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "rig",
      "Create a capture rig (RIG.json: a data set without images): "
      "smoe rig plane|cuboid|cylinder|sphere|random|orbit [flags] [--scene SCENE] --out RIG.json");
  auto flags = std::make_shared<RigFlags>();
  AddFlags(cmd, *flags);
  cmd->callback([flags] { Run(*flags); });
}

}  // namespace smoe::cli
