// Reader of the IDLab Blender light-field add-on's lightfield.json (IDLabMedia/
// blender-lightfield-addon; format notes in ../shared/assets/lightfield_addon_sample/README.md
// and PIPELINE.md "Readers also accept").
// In: lightfield.json with camera {type PERSP | PANO, ...}, resolution [W, H], sensor_size [w, h]
// mm, frames [{name, position, rotation, world_matrix}]; images in exr/<name>.exr (R, G, B half
// linear, Z float32). Out: a Dataset in glTF's Y-up world.
// Facts used:
// - Blender's world is Z-up; its glTF importer maps glTF (x, y, z) to Blender (x, -z, y), so
//   Blender (x, y, z) is glTF (x, z, -y). Blender cameras, like OpenGL ones, look down local -Z
//   with +Y up, so only the world side of the pose changes: worldFromCamera' = C worldFromCamera.
// - world_matrix is row-major and its 3x3 part carries the rig's (possibly non-uniform) scale;
//   Cycles ignores camera scale (it clears it before rendering), so its rotation is the
//   column-normalised 3x3 part. `rotation` is the XYZ Euler angle of that rotation,
//   R = Rz(g) Ry(b) Rx(a) (Blender's XYZ order applies X first); it only cross-checks the matrix.
// - Sensor fit AUTO (the add-on leaves Blender's default): the sensor width spans the larger
//   image dimension, so pixels per millimetre = max(W, H) / sensor_width.
// - Cycles fisheyes: equidistant maps the normalised image radius to theta linearly,
//   r / (W/2) = theta / (fov/2) per axis (u and v are normalised separately, so
//   fx = (W/2)/(fov/2), fy = (H/2)/(fov/2)); equisolid has r = 2 lens sin(theta/2) millimetres on
//   the sensor, so fx = fy = lens * pixels per millimetre.
// - Z is planar depth for PERSP and distance along the ray for PANO (Blender 2.90+ Cycles); the
//   world background has Z = 1e10 (LoadFrame maps it to "no depth"). The world colour is not
//   recorded, so no background is declared.
#include <cmath>
#include <filesystem>
#include <set>

#include "dataset_internal.h"
#include "json_fields.h"
#include "smoe/core/error.h"

namespace smoe::io_detail {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

// Blender Z-up world to glTF Y-up world: (x, y, z) -> (x, z, -y).
Mat3d BlenderToGltf() {
  Mat3d c;
  c << 1, 0, 0,  //
      0, 0, 1,   //
      0, -1, 0;
  return c;
}

Mat3d EulerXyz(const Vec3d& e) {
  return (Eigen::AngleAxisd(e.z(), Vec3d::UnitZ()) * Eigen::AngleAxisd(e.y(), Vec3d::UnitY()) *
          Eigen::AngleAxisd(e.x(), Vec3d::UnitX()))
      .toRotationMatrix();
}

std::pair<double, double> NumberPair(const json& j, const char* key, const std::string& where) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_array() || it->size() != 2 || !(*it)[0].is_number() || !(*it)[1].is_number())
    throw Error("{}: '{}' must be a list of 2 numbers", where, key);
  const double a = (*it)[0].get<double>(), b = (*it)[1].get<double>();
  if (!std::isfinite(a) || !std::isfinite(b)) throw Error("{}: '{}' is not finite", where, key);
  return {a, b};
}

std::optional<Vec3d> OptVec3(const json& j, const char* key, const std::string& where) {
  const auto it = j.find(key);
  if (it == j.end() || it->is_null()) return std::nullopt;
  if (!it->is_array() || it->size() != 3) throw Error("{}: '{}' must be a list of 3 numbers", where, key);
  Vec3d v;
  for (int i = 0; i < 3; ++i) {
    if (!(*it)[size_t(i)].is_number()) throw Error("{}: '{}' must be a list of 3 numbers", where, key);
    v[i] = (*it)[size_t(i)].get<double>();
  }
  if (!v.allFinite()) throw Error("{}: '{}' is not finite", where, key);
  return v;
}

// Intrinsics shared by every view (the add-on renders all views with one camera).
Camera AddonIntrinsics(const json& j, const std::string& file, DepthType& depthType) {
  const std::string where = fmt::format("'{}'", file);
  const auto [wd, hd] = NumberPair(j, "resolution", where);
  if (wd < 1 || hd < 1 || wd > 1e6 || hd > 1e6 || wd != std::floor(wd) || hd != std::floor(hd))
    throw Error("{}: resolution {}x{} is not a valid image size", where, wd, hd);
  const auto [sensorW, sensorH] = NumberPair(j, "sensor_size", where);
  if (!(sensorW > 0) || !(sensorH > 0)) throw Error("{}: sensor_size {} x {} mm must be positive", where, sensorW, sensorH);
  const auto camIt = j.find("camera");
  if (camIt == j.end() || !camIt->is_object()) throw Error("{}: missing 'camera' object", where);
  const json& cj = *camIt;
  const std::string cwhere = where + " camera";

  Camera cam;
  cam.width = int(wd);
  cam.height = int(hd);
  cam.cx = 0.5 * cam.width;
  cam.cy = 0.5 * cam.height;
  // Pixels per sensor millimetre under Blender's sensor fit (AUTO unless stated).
  std::string fit = "AUTO";
  if (auto given = JsonOptString(cj, "sensor_fit", cwhere)) fit = *given;
  double pxPerMm;
  if (fit == "AUTO")
    pxPerMm = std::max(cam.width, cam.height) / sensorW;
  else if (fit == "HORIZONTAL")
    pxPerMm = cam.width / sensorW;
  else if (fit == "VERTICAL")
    pxPerMm = cam.height / sensorH;
  else
    throw Error("{}: sensor_fit '{}' must be AUTO, HORIZONTAL or VERTICAL", cwhere, fit);

  const std::string type = JsonString(cj, "type", cwhere);
  if (type == "PERSP") {
    const double f = JsonNumber(cj, "focal_length", cwhere);
    if (!(f > 0)) throw Error("{}: focal_length {} mm must be positive", cwhere, f);
    cam.model = CameraModel::Pinhole;
    cam.fx = cam.fy = f * pxPerMm;
    depthType = DepthType::Planar;
    // Blender's projection matrix has P00 = 2 fx / W: a cheap check of the sensor-fit assumption.
    if (auto pm = cj.find("projection_matrix"); pm != cj.end() && pm->is_array() && pm->size() == 4) {
      const Mat4d p = JsonMatrix4(*pm, cwhere + " projection_matrix");
      const double fromMatrix = p(0, 0) * 0.5 * cam.width;
      if (std::abs(fromMatrix - cam.fx) > 1e-3 * cam.fx)
        Warn("{}: focal length {} px from focal_length/sensor_size disagrees with projection_matrix ({} px)", cwhere,
             cam.fx, fromMatrix);
    }
  } else if (type == "PANO") {
    const std::string pano = JsonString(cj, "panorama_type", cwhere);
    const double fov = JsonNumber(cj, "fisheye_fov", cwhere);
    if (!(fov > 0 && fov <= 2 * kPi)) throw Error("{}: fisheye_fov {} rad must be in (0, 2 pi]", cwhere, fov);
    cam.fisheyeFov = fov;
    if (pano == "FISHEYE_EQUIDISTANT") {
      cam.model = CameraModel::Equidistant;
      cam.fx = 0.5 * cam.width / (0.5 * fov);
      cam.fy = 0.5 * cam.height / (0.5 * fov);
    } else if (pano == "FISHEYE_EQUISOLID") {
      const double lens = JsonNumber(cj, "fisheye_lens", cwhere);
      if (!(lens > 0)) throw Error("{}: fisheye_lens {} mm must be positive", cwhere, lens);
      cam.model = CameraModel::Equisolid;
      cam.fx = cam.fy = lens * pxPerMm;
    } else {
      throw Error("{}: panorama_type '{}' is not supported (FISHEYE_EQUIDISTANT or FISHEYE_EQUISOLID)", cwhere, pano);
    }
    depthType = DepthType::Euclidean;
  } else {
    throw Error("{}: camera type '{}' is not supported (PERSP or PANO)", cwhere, type);
  }
  return cam;
}

}  // namespace

Dataset ParseLightfield(const json& j, const std::string& file) {
  Dataset d;
  d.format = DatasetFormat::Lightfield;
  d.sourceFile = file;
  d.root = fs::path(file).parent_path().string();
  const Camera intrinsics = AddonIntrinsics(j, file, d.depthType);
  d.depthUnit = 1.0;  // Blender's Z is in scene units (metres).
  d.depthUnitGiven = true;

  const auto it = j.find("frames");
  if (it == j.end() || !it->is_array()) throw Error("'{}': missing 'frames' list", file);
  const Mat3d c = BlenderToGltf();
  std::set<std::string> names;
  for (size_t i = 0; i < it->size(); ++i) {
    const json& fr = (*it)[i];
    if (!fr.is_object()) throw Error("'{}': frames[{}] is not an object", file, i);
    Frame f;
    f.filePath = JsonString(fr, "name", fmt::format("'{}' frames[{}]", file, i));
    const std::string where = FrameWhere(file, int(i), f.filePath);
    if (f.filePath.empty() || f.filePath.find_first_of("/\\") != std::string::npos || f.filePath == "." ||
        f.filePath == "..")
      throw Error("{}: name must be a plain file stem", where);
    if (!names.insert(f.filePath).second) throw Error("{}: duplicate frame name", where);
    // The name is the stem (it may contain dots, which fs::path::stem would cut).
    f.name = f.filePath;
    f.imagePath = (fs::path(d.root) / "exr" / (f.filePath + ".exr")).string();
    f.depthPath = f.imagePath;

    const Mat4d blender = JsonMatrix4(JsonField(fr, "world_matrix", where), where + ": world_matrix");
    const Mat4d rigid = RigidPose(blender, where);
    // Column normalisation must agree with the nearest rotation, or the matrix has shear.
    Mat3d normalised = blender.topLeftCorner<3, 3>();
    for (int k = 0; k < 3; ++k) normalised.col(k).normalize();
    if ((normalised - rigid.topLeftCorner<3, 3>()).cwiseAbs().maxCoeff() > 1e-4)
      Warn("{}: world_matrix has shear; using its nearest rotation", where);
    if (auto e = OptVec3(fr, "rotation", where); e && (EulerXyz(*e) - normalised).cwiseAbs().maxCoeff() > 1e-3)
      Warn("{}: rotation (XYZ Euler) disagrees with world_matrix; using world_matrix", where);
    if (auto p = OptVec3(fr, "position", where);
        p && (*p - blender.topRightCorner<3, 1>()).norm() > 1e-4 * std::max(1.0, p->norm()))
      Warn("{}: position disagrees with world_matrix; using world_matrix", where);

    f.camera = intrinsics;
    f.camera.worldFromCamera = Mat4d::Identity();
    f.camera.worldFromCamera.topLeftCorner<3, 3>() = c * rigid.topLeftCorner<3, 3>();
    f.camera.worldFromCamera.topRightCorner<3, 1>() = c * rigid.topRightCorner<3, 1>();
    f.camera.Validate(where);
    d.trainFiles.push_back(f.filePath);
    d.frames.push_back(std::move(f));
  }
  // One split: every split name selects all views (Dataset::Split); the lists say the same for
  // writers of our transforms.json.
  d.valFiles = d.trainFiles;
  d.testFiles = d.trainFiles;
  return d;
}

}  // namespace smoe::io_detail
