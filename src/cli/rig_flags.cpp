#include "rig_flags.h"

#include <cstdlib>
#include <tuple>
#include <utility>

#include "options.h"
#include "smoe/core/error.h"

namespace smoe::cli {
namespace {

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
  const std::string a = s.substr(0, comma), b = comma == std::string::npos ? "" : s.substr(comma + 1);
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

}  // namespace

bool IsRigType(const std::string& s) {
  for (RigType t : {RigType::Plane, RigType::Cuboid, RigType::Cylinder, RigType::Sphere, RigType::Random, RigType::Orbit})
    if (s == RigTypeName(t)) return true;
  return false;
}

void AddRigFlags(CLI::App* cmd, RigFlags& f) {
  auto add = [&](CLI::Option* o) {
    f.options.push_back(o);
    return o;
  };
  add(cmd->add_option("--count", f.count,
                      "Cameras: sphere (Fibonacci lattice instead of an icosphere; default icosphere level 1), "
                      "random (default 100), orbit (default 120)"));
  add(cmd->add_option("--grid", f.grid, "Plane (default 5x5) / cuboid per-face (default 3x3) grid, NXxNY or N"));
  add(cmd->add_option("--rings", f.rings, "Cylinder rings (default 3)"));
  add(cmd->add_option("--per-ring", f.perRing, "Cylinder cameras per ring (default 12)"));
  add(cmd->add_option("--subdiv", f.subdiv, "Sphere icosphere level: 12/42/162/642 cameras for 0..3 (default 1)"));
  add(cmd->add_flag("--inward", f.inward,
                    "Cameras look towards the rig centre (the add-on's 'inverted'). Default for every rig: "
                    "outward, away from the centre; a plane rig (grid at z = +radius) then looks along +Z and "
                    "--inward along -Z, at the scene. Random and orbit rigs always look at the centre"));
  f.radiusOpt = add(cmd->add_option("--radius", f.radius,
                                    "Rig radius (plane distance, cube half-size); default 2.5 x the scene's "
                                    "bounding-sphere radius, else 1"));
  f.centerOpt = add(
      cmd->add_option("--center", f.center, "Rig centre x,y,z; default the scene's bounding-box centre, else 0"));
  f.fovOpt = add(cmd->add_option("--fov", f.fov,
                                 "Vertical fov in degrees (fisheye: image-circle fov, default 180); default "
                                 "inward: frames the scene's bounding sphere with a 5 % margin, outward: 60"));
  add(cmd->add_option("--camera", f.camera, "Camera model: pinhole|equidistant|equisolid (default pinhole)"));
  add(cmd->add_option("--holdout", f.holdout,
                      "Extra test cameras between the training cameras (grid-cell centres, a twisted Fibonacci "
                      "lattice for spheres, new draws for random rigs, arc midpoints for orbits); default 0"));
  f.baselineOpt = add(cmd->add_option("--baseline", f.baseline,
                                      "Plane/cuboid grid spacing; default radius / max(NX, NY) (plane), "
                                      "2 radius / max(NX, NY) (cuboid)"));
  f.heightOpt = add(cmd->add_option("--height", f.height, "Cylinder height; default the radius"));
  add(cmd->add_option("--rotate", f.rotate, "Rig rotation rx,ry,rz in degrees (XYZ Euler, R = Rz Ry Rx)"));
  add(cmd->add_option("--scale", f.scale, "Rig scale about its centre (default 1)"));
  add(cmd->add_option("--jitter", f.jitter, "Random rig: look-direction jitter in degrees (default 2)"));
  add(cmd->add_option("--shell", f.shell,
                      "Random rig: shell radii as fractions of the radius, inner,outer (default 0.8,1.2)"));
  add(cmd->add_option("--elevation", f.elevation, "Orbit: elevation of the circle in degrees (default 0)"));
}

RigParams ToRigParams(const RigFlags& f, const std::string& type, const std::string& res, uint64_t seed) {
  RigParams p;
  p.type = ParseRigType(type);
  p.count = f.count;
  // 0 is the library's "not given" (an icosphere for spheres, the default count otherwise): a
  // user who types --count 0 means none, which is no rig.
  for (const CLI::Option* o : f.options)
    if (o->get_name() == "--count" && o->count() > 0 && f.count <= 0)
      throw Error("--count {} must be a positive number of cameras (a sphere without --count is an icosphere, --subdiv L)",
                  f.count);
  if (!f.grid.empty()) std::tie(p.gridX, p.gridY) = ParseGrid(f.grid);
  p.rings = f.rings;
  p.perRing = f.perRing;
  p.subdiv = f.subdiv;
  p.inward = f.inward;
  if (f.radiusOpt && f.radiusOpt->count()) p.radius = f.radius;
  if (f.centerOpt && f.centerOpt->count()) p.center = ParseVec3(f.center, "--center");
  if (f.fovOpt && f.fovOpt->count()) p.fovDeg = f.fov;
  if (f.baselineOpt && f.baselineOpt->count()) p.baseline = f.baseline;
  if (f.heightOpt && f.heightOpt->count()) p.height = f.height;
  if (!f.rotate.empty()) p.rotationDeg = ParseVec3(f.rotate, "--rotate");
  p.scale = f.scale;
  p.camera = ParseCameraFlag(f.camera);
  if (!res.empty()) std::tie(p.width, p.height_px) = ParseResolution(res, "--res");
  p.holdout = f.holdout;
  p.seed = seed;
  p.jitterDeg = f.jitter;
  if (!f.shell.empty()) std::tie(p.shellInner, p.shellOuter) = ParseShell(f.shell);
  p.elevationDeg = f.elevation;
  return p;
}

}  // namespace smoe::cli
