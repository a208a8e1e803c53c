// Reader of nerfstudio's camera_path.json (what its viewer's "render" panel exports and
// `ns-render camera-path --camera-path-filename` reads), accepted wherever a RIG.json is.
// Facts used (nerfstudio, nerfstudio/cameras/camera_paths.py, get_path_from_json):
// - top level: render_width, render_height (pixels), camera_type ("perspective" when absent;
//   also fisheye, equirectangular, omnidirectional, vr180), camera_path: a list of
//   {camera_to_world: 16 numbers, a row-major 4x4, fov: degrees, aspect}; keyframes, fps,
//   seconds and smoothness_value describe how the path was made and are not needed to render it.
// - the focal length is three.js's: fx = fy = (render_height / 2) / tan(fov / 2), so fov is the
//   vertical field of view and `aspect` does not change the intrinsics; the principal point is
//   the image centre.
// - camera axes are nerfstudio's (OpenGL's: x right, y up, looking down -z), as in
//   transforms.json and as smoe's worldFromCamera: the matrix is used as it is.
// - the path lives in the world of the poses it was drawn against. nerfstudio's viewer works in
//   its data parser's normalised frame (dataparser_transforms.json: a transform and a scale
//   applied to the data set's poses), so a path exported there matches the original data set
//   only after undoing that transform; smoe does not read dataparser_transforms.json.
// Out: frames "images/NNNNN.png" (5 digits, ns-render's image names), every one in every split,
// as the add-on's folders have (train = test: --holdout-every can make a split).
#include <cmath>
#include <filesystem>

#include <fmt/format.h>

#include "dataset_internal.h"
#include "json_fields.h"
#include "smoe/core/error.h"

namespace smoe::io_detail {

bool IsCameraPath(const nlohmann::json& j) {
  return j.is_object() && j.contains("camera_path") && !j.contains("frames");
}

Dataset ParseCameraPath(const nlohmann::json& j, const std::string& file) {
  namespace fs = std::filesystem;
  const std::string where = fmt::format("'{}'", file);
  const double w = JsonNumber(j, "render_width", where), h = JsonNumber(j, "render_height", where);
  if (w < 1 || h < 1 || w > 65536 || h > 65536 || w != std::floor(w) || h != std::floor(h))
    throw Error("{}: render_width x render_height {}x{} must be whole numbers in [1, 65536]", where, w, h);
  if (const auto type = JsonOptString(j, "camera_type", where)) {
    if (*type != "perspective")
      throw Error("{}: camera_type '{}' is not supported (only perspective camera paths are read)", where, *type);
  }
  const auto it = j.find("camera_path");
  if (!it->is_array() || it->empty()) throw Error("{}: 'camera_path' must be a non-empty list of cameras", where);
  Dataset d;
  d.sourceFile = file;
  d.root = fs::path(file).parent_path().string();
  d.format = DatasetFormat::CameraPath;
  for (size_t i = 0; i < it->size(); ++i) {
    const nlohmann::json& c = (*it)[i];
    const std::string cw = fmt::format("{} camera_path[{}]", where, i);
    if (!c.is_object()) throw Error("{}: not an object", cw);
    const auto m = c.find("camera_to_world");
    if (m == c.end() || !m->is_array() || m->size() != 16)
      throw Error("{}: 'camera_to_world' must be a list of 16 numbers (a row-major 4x4 matrix)", cw);
    Mat4d pose;
    for (int k = 0; k < 16; ++k) {
      const nlohmann::json& v = (*m)[size_t(k)];
      if (!v.is_number() || !std::isfinite(v.get<double>()))
        throw Error("{}: camera_to_world[{}] is not a finite number", cw, k);
      pose(k / 4, k % 4) = v.get<double>();
    }
    const double fov = JsonNumber(c, "fov", cw);
    if (!(fov > 0 && fov < 180)) throw Error("{}: fov {} must be in (0, 180) degrees", cw, fov);
    Frame f;
    f.name = fmt::format("{:05d}", i);
    f.filePath = "images/" + f.name + ".png";  // where `smoe capture --rig` puts its image
    f.imagePath = (fs::path(d.root) / f.filePath).string();
    Camera& cam = f.camera;
    cam.width = int(w), cam.height = int(h);
    cam.fy = cam.fx = 0.5 * h / std::tan(0.5 * fov * kPi / 180);
    cam.cx = 0.5 * w, cam.cy = 0.5 * h;
    cam.worldFromCamera = RigidPose(pose, cw + ": camera_to_world");
    cam.Validate(cw);
    d.frames.push_back(f);
    d.trainFiles.push_back(f.filePath);
  }
  d.valFiles = d.trainFiles;
  d.testFiles = d.trainFiles;
  return d;
}

}  // namespace smoe::io_detail
