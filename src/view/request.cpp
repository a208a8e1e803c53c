// Parsing and validation of the viewer's frame requests (request.h).
#include "smoe/view/request.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <set>

#include "smoe/core/error.h"

namespace smoe {
namespace {

double Number(const std::string& key, const std::string& text) {
  if (text.empty() || text.size() > 64) throw Error("{}: '{}' is not a number", key, text.substr(0, 64));
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(v))
    throw Error("{}: '{}' is not a finite number", key, text);
  return v;
}

Vec3d Vector(const std::string& key, const std::string& text) {
  Vec3d v;
  size_t start = 0;
  for (int i = 0; i < 3; ++i) {
    const size_t comma = text.find(',', start);
    if ((i < 2) != (comma != std::string::npos)) throw Error("{}: '{}' must be three numbers X,Y,Z", key, text.substr(0, 64));
    v[i] = Number(key, text.substr(start, i < 2 ? comma - start : std::string::npos));
    start = comma + 1;
  }
  return v;
}

int Integer(const std::string& key, const std::string& text, int lo, int hi) {
  const double v = Number(key, text);
  if (v != std::floor(v) || v < lo || v > hi) throw Error("{}: {} must be a whole number in [{}, {}]", key, text, lo, hi);
  return int(v);
}

}  // namespace

void ViewLimits::Validate() const {
  if (maxWidth < 16 || maxHeight < 16 || maxWidth > 16384 || maxHeight > 16384)
    throw Error("--max-res {}x{} must lie between 16x16 and 16384x16384", maxWidth, maxHeight);
}

CameraPose PoseOf(const Camera& c) {
  CameraPose p;
  p.eye = c.Center();
  p.lookAt = p.eye + c.Forward();
  p.up = c.worldFromCamera.block<3, 1>(0, 1).normalized();
  p.fovDeg = 2 * std::atan(0.5 * c.height / c.fy) * 180 / kPi;
  return p;
}

FrameRequest ParseFrameRequest(const std::vector<std::pair<std::string, std::string>>& query,
                               const std::vector<NamedCamera>& cameras, RenderMethod defaultMethod,
                               const ViewLimits& limits) {
  static const std::set<std::string> kKeys = {"eye", "look_at", "up", "fov", "res", "format", "quality",
                                              "method", "cull", "camera", "t"};
  std::map<std::string, std::string> q;
  for (const auto& [k, v] : query) {
    if (!kKeys.count(k))
      throw Error("unknown parameter '{}' (expected eye, look_at, up, fov, res, format, quality, method, cull, camera)",
                  k.substr(0, 64));
    if (!q.emplace(k, v).second) throw Error("{}: given twice", k);
  }
  FrameRequest r;
  r.method = defaultMethod;
  if (q.count("method")) {
    try {
      r.method = ParseRenderMethod(q["method"]);
    } catch (const Error& e) {
      throw Error("method: {}", e.what());
    }
  }
  if (q.count("cull")) {
    const std::string& c = q["cull"];
    if (c != "bvh" && c != "object" && c != "none") throw Error("cull: '{}' must be bvh, object or none", c.substr(0, 64));
    r.cull = ParseCullMode(c);
  }
  if (q.count("format")) {
    r.format = q["format"];
    if (r.format != "jpeg" && r.format != "png") throw Error("format: '{}' must be jpeg or png", r.format.substr(0, 64));
  }
  if (q.count("quality")) r.quality = Integer("quality", q["quality"], 1, 100);
  std::optional<std::pair<int, int>> res;
  if (q.count("res")) {
    const std::string& t = q["res"];
    const size_t x = t.find('x');
    if (x == std::string::npos) throw Error("res: '{}' must be WxH", t.substr(0, 64));
    res = {Integer("res", t.substr(0, x), 1, limits.maxWidth), Integer("res", t.substr(x + 1), 1, limits.maxHeight)};
  }
  if (q.count("camera")) {
    for (const char* k : {"eye", "look_at", "up", "fov"})
      if (q.count(k)) throw Error("{}: not with camera=NAME (a data-set camera has its own pose)", k);
    const std::string& name = q["camera"];
    const NamedCamera* found = nullptr;
    for (const NamedCamera& c : cameras)
      if (c.name == name) found = &c;
    if (!found) throw Error("camera: no camera named '{}' in the data set", name.substr(0, 64));
    r.cameraName = name;
    r.camera = found->camera;
    if (res) r.camera = Rescaled(r.camera, res->first, res->second);
    if (r.camera.width > limits.maxWidth || r.camera.height > limits.maxHeight)
      throw Error("camera: {} is {}x{}, larger than the server's limit {}x{} (ask for a smaller res)", name,
                  r.camera.width, r.camera.height, limits.maxWidth, limits.maxHeight);
    return r;
  }
  if (!q.count("eye") || !q.count("look_at")) throw Error("eye and look_at are needed (or camera=NAME)");
  const Vec3d eye = Vector("eye", q["eye"]), at = Vector("look_at", q["look_at"]);
  const Vec3d up = q.count("up") ? Vector("up", q["up"]) : Vec3d(0, 1, 0);
  const double fov = q.count("fov") ? Number("fov", q["fov"]) : 50.0;
  if (!(fov > 0.1 && fov < 179)) throw Error("fov: {} must be in (0.1, 179) degrees", fov);
  const Vec3d forward = at - eye;
  if (!(forward.norm() > 1e-9 * std::max(1.0, eye.norm()))) throw Error("look_at: the same point as eye");
  if (!(up.norm() > 0) || forward.normalized().cross(up.normalized()).norm() < 1e-6)
    throw Error("up: ({}, {}, {}) must not be zero or along the viewing direction", up.x(), up.y(), up.z());
  const auto [w, h] = res.value_or(std::pair<int, int>{512, 512});
  r.camera = LookAtCamera(eye, at, up, fov * kPi / 180, w, h);
  return r;
}

}  // namespace smoe
