// Data sets of PIPELINE.md "Data sets": reads our / nerfstudio transforms.json and the
// NeRF-synthetic layout (transforms_{train,val,test}.json), dispatches lightfield.json to
// lightfield.cpp, validates every frame (pose, images present and of the declared size), writes
// our transforms.json, and loads a frame's colour (display sRGB), depth (metres), mask and
// object IDs.
// Conventions: nerfstudio's transforms.json (docs.nerf.studio, "Data conventions"): intrinsics at
// the top level or per frame, camera-to-world matrices with OpenGL camera axes. NeRF-synthetic
// (Mildenhall et al. 2020): fl = 0.5 w / tan(camera_angle_x / 2), principal point at the centre,
// RGBA composited onto white.
// Splits of a transforms.json without train/val/test_filenames: every frame is a training frame
// and val = test = empty (nerfstudio would instead split 90/10 by itself; we never guess a
// held-out set). Lists that are present must name existing frames.
#include "smoe/io/dataset.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <functional>
#include <map>
#include <set>
#include <tuple>

#include "dataset_internal.h"
#include "json_fields.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/io/image.h"

namespace smoe {
namespace io_detail {
namespace fs = std::filesystem;
using nlohmann::json;

json ReadJsonObject(const std::string& path) {
  const std::string text = ReadFile(path);
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw Error("'{}': malformed JSON: {}", path, e.what());
  }
  if (!j.is_object()) throw Error("'{}': expected a JSON object at the top level", path);
  return j;
}

Mat4d RigidPose(const Mat4d& m, const std::string& where, bool* scaled) {
  if (!m.allFinite()) throw Error("{}: transform_matrix is not finite", where);
  if (m.row(3).head<3>().cwiseAbs().maxCoeff() > 1e-6 || std::abs(m(3, 3) - 1) > 1e-6)
    throw Error("{}: transform_matrix last row is ({}, {}, {}, {}), expected (0, 0, 0, 1)", where, m(3, 0), m(3, 1),
                m(3, 2), m(3, 3));
  const Mat3d a = m.topLeftCorner<3, 3>();
  Eigen::JacobiSVD<Mat3d> svd(a, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Vec3d s = svd.singularValues();  // descending
  if (!(s(0) > 0) || !(s(2) > 1e-9 * s(0)))
    throw Error("{}: transform_matrix is not invertible (singular values {:.3g}, {:.3g}, {:.3g})", where, s(0), s(1),
                s(2));
  if (a.determinant() < 0) throw Error("{}: transform_matrix mirrors (negative determinant), not a camera pose", where);
  // Polar decomposition A = (U V^T)(V S V^T): U V^T is the rotation nearest to A (Higham 1986),
  // exact for a rotation with scaled columns.
  const Mat3d r = svd.matrixU() * svd.matrixV().transpose();
  if (scaled) *scaled = (a - r).cwiseAbs().maxCoeff() > 1e-6;
  Mat4d out = Mat4d::Identity();
  out.topLeftCorner<3, 3>() = r;
  out.topRightCorner<3, 1>() = m.topRightCorner<3, 1>();
  return out;
}

std::string FrameWhere(const std::string& file, int index, const std::string& filePath) {
  return fmt::format("'{}' frame {} ('{}')", file, index, filePath);
}

}  // namespace io_detail

namespace {
namespace fs = std::filesystem;
using nlohmann::json;
using namespace io_detail;

// Key of a file_path for matching split lists against frames ("./a/b.png" == "a/b.png").
std::string PathKey(const std::string& p) { return fs::path(p).lexically_normal().generic_string(); }

bool Exists(const std::string& p) {
  std::error_code ec;
  return fs::exists(p, ec);
}

// Resolves a data-set relative path against the data-set root.
std::string Resolve(const std::string& root, const std::string& rel) {
  if (rel.empty()) return {};
  const fs::path p(rel);
  return (p.is_absolute() ? p : fs::path(root) / p).lexically_normal().string();
}

// Colour images may be named without extension (NeRF-synthetic): try ".png".
std::string ResolveImage(const std::string& root, const std::string& rel) {
  const std::string p = Resolve(root, rel);
  if (fs::path(rel).has_extension() || Exists(p)) return p;
  return p + ".png";
}

// Reruns f, prefixing any smoe::Error with the frame it concerns.
template <typename F>
auto InFrame(const std::string& where, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const Error& e) {
    throw Error("{}: {}", where, e.what());
  }
}

// Camera intrinsics of nerfstudio's transforms.json: top-level values, overridden per frame.
struct Intrinsics {
  std::optional<double> w, h, flX, flY, cx, cy, angleX, angleY, fov;
  std::optional<double> k[4], p[2];
  std::optional<std::string> model, smoeModel;
};

void ReadIntrinsics(const json& obj, Intrinsics& in, const std::string& where) {
  auto num = [&](const char* key, std::optional<double>& dst) {
    if (auto v = JsonOptNumber(obj, key, where)) dst = v;
  };
  num("w", in.w);
  num("h", in.h);
  num("fl_x", in.flX);
  num("fl_y", in.flY);
  num("cx", in.cx);
  num("cy", in.cy);
  num("camera_angle_x", in.angleX);
  num("camera_angle_y", in.angleY);
  num("fisheye_fov", in.fov);
  num("k1", in.k[0]);
  num("k2", in.k[1]);
  num("k3", in.k[2]);
  num("k4", in.k[3]);
  num("p1", in.p[0]);
  num("p2", in.p[1]);
  if (auto model = JsonOptString(obj, "camera_model", where)) in.model = model;
  // smoe's own name where nerfstudio's differs (WriteIntrinsics: an equisolid fisheye is written
  // as nerfstudio's OPENCV_FISHEYE with the series of its projection as k1..k4).
  if (auto own = JsonOptString(obj, "smoe_camera_model", where)) in.smoeModel = own;
}

int ImageDimension(double v, const char* key, const std::string& where) {
  if (v < 1 || v > 1e6 || v != std::floor(v)) throw Error("{}: '{}' = {} is not a valid image size", where, key, v);
  return int(v);
}

// Builds the camera of one frame. `probe` gives (w, h) from the image when the file declares none.
Camera MakeCamera(const Intrinsics& in, const Mat4d& pose, const std::string& where,
                  const std::function<std::pair<int, int>()>& probe) {
  Camera cam;
  const std::string modelName = in.smoeModel ? *in.smoeModel : in.model.value_or("PINHOLE");
  try {
    cam.model = ParseCameraModel(modelName);
  } catch (const Error& e) {
    throw Error("{}: camera_model: {}", where, e.what());
  }
  if (in.w && in.h) {
    cam.width = ImageDimension(*in.w, "w", where);
    cam.height = ImageDimension(*in.h, "h", where);
  } else {
    std::tie(cam.width, cam.height) = probe();
  }
  if (in.flX) {
    cam.fx = *in.flX;
  } else if (in.angleX) {
    cam.fx = 0.5 * cam.width / std::tan(0.5 * *in.angleX);
  } else {
    throw Error("{}: missing 'fl_x' (or 'camera_angle_x')", where);
  }
  if (in.flY)
    cam.fy = *in.flY;
  else if (in.angleY)
    cam.fy = 0.5 * cam.height / std::tan(0.5 * *in.angleY);
  else
    cam.fy = cam.fx;
  cam.cx = in.cx.value_or(0.5 * cam.width);
  cam.cy = in.cy.value_or(0.5 * cam.height);

  // Distortion: the equidistant fisheye (k1..k4) and OPENCV (k1 k2 k3, p1 p2: a pinhole with
  // non-zero distortion becomes CameraModel::OpenCv); rays are cast through the distortion, the
  // images are never resampled.
  auto nonZero = [](const std::optional<double>& v) { return v && *v != 0; };
  const bool anyP = nonZero(in.p[0]) || nonZero(in.p[1]);
  const bool anyK = nonZero(in.k[0]) || nonZero(in.k[1]) || nonZero(in.k[2]) || nonZero(in.k[3]);
  if (in.smoeModel && cam.model == CameraModel::Equisolid) {
    // k1..k4 are the series nerfstudio reads (WriteIntrinsics), not a distortion of smoe's model.
    if (anyP) throw Error("{}: FISHEYE_EQUISOLID has no tangential distortion, but p1/p2 are non-zero", where);
  } else if (cam.model == CameraModel::Equidistant) {
    if (anyP) throw Error("{}: OPENCV_FISHEYE has no tangential distortion, but p1/p2 are non-zero", where);
    for (int i = 0; i < 4; ++i) cam.k[size_t(i)] = in.k[i].value_or(0.0);
  } else if (cam.model == CameraModel::Pinhole && (anyP || anyK)) {
    if (nonZero(in.k[3])) throw Error("{}: OPENCV has radial k1 k2 k3 only; k4 must be zero", where);
    cam.model = CameraModel::OpenCv;
    for (int i = 0; i < 3; ++i) cam.k[size_t(i)] = in.k[i].value_or(0.0);
    for (int i = 0; i < 2; ++i) cam.p[size_t(i)] = in.p[i].value_or(0.0);
  } else if (anyP || anyK) {
    throw Error("{}: camera_model {} with non-zero distortion (k1..k4, p1, p2) is not supported", where, modelName);
  }
  if (IsFisheye(cam.model)) {
    // 0 = not declared: the camera model then assumes a hemisphere.
    cam.fisheyeFov = in.fov.value_or(0.0);
  }
  cam.worldFromCamera = pose;
  cam.Validate(where);
  return cam;
}

// Data-set wide extensions of our transforms.json (PIPELINE.md).
void ReadExtensions(const json& j, Dataset& d, const std::string& where) {
  if (const json* it = JsonFind(j, "background", where)) {
    const Vec3d bg = JsonVec3(j, "background", where);
    if (!(bg.minCoeff() >= 0 && bg.maxCoeff() <= 1))
      throw Error("{}: field 'background' must hold display sRGB values in [0, 1], got {}", where, JsonAbbrev(*it));
    d.background = bg.cast<float>();
  }
  if (const auto type = JsonOptString(j, "depth_type", where)) {
    const std::string& t = *type;
    if (t == "planar")
      d.depthType = DepthType::Planar;
    else if (t == "euclidean")
      d.depthType = DepthType::Euclidean;
    else
      throw Error("{}: depth_type '{}' must be 'planar' or 'euclidean'", where, t);
  }
  if (auto u = JsonOptNumber(j, "depth_unit", where)) {
    if (!(*u > 0)) throw Error("{}: depth_unit {} must be positive", where, *u);
    d.depthUnit = *u;
    d.depthUnitGiven = true;
  }
  if (JsonFind(j, "objects", where)) d.objects = JsonStringArray(j, "objects", where);
  if (auto scene = JsonOptString(j, "scene", where)) d.scene = *scene;
  if (auto ply = JsonOptString(j, "ply_file_path", where); ply && !ply->empty()) d.plyFilePath = Resolve(d.root, *ply);
  if (auto it = j.find("rig"); it != j.end()) d.rig = *it;
}

std::optional<std::string> OptPath(const json& fr, const char* key, const std::string& where) {
  std::optional<std::string> s = JsonOptString(fr, key, where);
  if (s && s->empty()) return std::nullopt;
  return s;
}

// Appends the frames of one transforms file (ours, nerfstudio or one NeRF-synthetic split)
// and returns their file_path values in order.
std::vector<std::string> ReadFrames(const json& j, const std::string& file, const std::string& root, Dataset& d) {
  const std::string fileWhere = fmt::format("'{}'", file);
  Intrinsics top;
  ReadIntrinsics(j, top, fileWhere);
  const auto it = j.find("frames");
  if (it == j.end() || !it->is_array()) throw Error("'{}': missing 'frames' list", file);
  // (w, h) of the first image, when the file declares none (NeRF-synthetic).
  std::optional<std::pair<int, int>> probed;
  std::string firstImage;
  std::vector<std::string> paths;
  for (size_t i = 0; i < it->size(); ++i) {
    const json& fr = (*it)[i];
    const int index = int(d.frames.size());
    if (!fr.is_object()) throw Error("'{}': frames[{}] is not an object", file, i);
    Frame f;
    f.filePath = JsonString(fr, "file_path", fmt::format("'{}' frames[{}]", file, i));
    const std::string where = FrameWhere(file, index, f.filePath);
    if (f.filePath.empty()) throw Error("{}: empty file_path", where);
    f.name = fs::path(f.filePath).stem().string();
    f.imagePath = ResolveImage(root, f.filePath);
    // smoe's captures give the exact EXR as depth_exr_file_path and nerfstudio's millimetre PNG as
    // depth_file_path; smoe reads the EXR.
    if (auto p = OptPath(fr, "depth_exr_file_path", where)) {
      f.depthPath = Resolve(root, *p);
      if (auto q = OptPath(fr, "depth_file_path", where)) f.depthPngPath = Resolve(root, *q);
    } else if (auto p = OptPath(fr, "depth_file_path", where)) {
      f.depthPath = Resolve(root, *p);
    }
    if (auto p = OptPath(fr, "mask_path", where)) f.maskPath = Resolve(root, *p);
    if (auto p = OptPath(fr, "object_id_file_path", where)) f.objectIdPath = Resolve(root, *p);

    bool scaled = false;
    const Mat4d pose =
        RigidPose(JsonMatrix4(JsonField(fr, "transform_matrix", where), where + ": transform_matrix"), where, &scaled);
    if (scaled) Warn("{}: transform_matrix carries scale or shear; using its nearest rotation", where);

    Intrinsics in = top;
    ReadIntrinsics(fr, in, where);
    if (i == 0) firstImage = f.imagePath;
    auto probe = [&]() -> std::pair<int, int> {
      if (!probed) {
        if (!Exists(firstImage))
          throw Error("{}: no 'w'/'h' declared and the first image '{}' to read them from is missing", where,
                      firstImage);
        const ImageInfo info = InFrame(where, [&] { return ReadImageInfo(firstImage); });
        probed = std::make_pair(info.width, info.height);
      }
      return *probed;
    };
    f.camera = MakeCamera(in, pose, where, probe);
    paths.push_back(f.filePath);
    d.frames.push_back(std::move(f));
  }
  return paths;
}

// Matches a split list of file_path values against the frames; throws for unknown entries.
std::vector<std::string> ReadSplitList(const json& j, const char* key, const std::string& file,
                                       const std::map<std::string, int>& byKey, const Dataset& d) {
  std::vector<std::string> out;
  const json& list = j.at(key);
  if (!list.is_array()) throw Error("'{}': '{}' must be a list of file paths", file, key);
  std::set<int> seen;
  for (size_t i = 0; i < list.size(); ++i) {
    if (!list[i].is_string()) throw Error("'{}': {}[{}] is not a string", file, key, i);
    const std::string entry = list[i].get<std::string>();
    auto found = byKey.find(PathKey(entry));
    if (found == byKey.end()) throw Error("'{}': {}[{}] '{}' matches no frame's file_path", file, key, i, entry);
    if (seen.insert(found->second).second) out.push_back(d.frames[size_t(found->second)].filePath);
  }
  return out;
}

std::map<std::string, int> IndexByPath(const Dataset& d) {
  std::map<std::string, int> byKey;
  for (size_t i = 0; i < d.frames.size(); ++i) {
    const std::string key = PathKey(d.frames[i].filePath);
    auto [pos, inserted] = byKey.emplace(key, int(i));
    if (!inserted)
      throw Error("{}: duplicate file_path (also used by frame {})",
                  FrameWhere(d.sourceFile, int(i), d.frames[i].filePath), pos->second);
  }
  return byKey;
}

Dataset ReadTransforms(const std::string& file) {
  Dataset d;
  d.sourceFile = file;
  d.root = fs::path(file).parent_path().string();
  d.format = DatasetFormat::Transforms;
  const json j = ReadJsonObject(file);
  ReadFrames(j, file, d.root, d);
  ReadExtensions(j, d, fmt::format("'{}'", file));
  const auto byKey = IndexByPath(d);
  const bool anyList = j.contains("train_filenames") || j.contains("val_filenames") || j.contains("test_filenames");
  if (!anyList) {
    for (const auto& f : d.frames) d.trainFiles.push_back(f.filePath);
  } else {
    if (j.contains("train_filenames")) d.trainFiles = ReadSplitList(j, "train_filenames", file, byKey, d);
    if (j.contains("val_filenames")) d.valFiles = ReadSplitList(j, "val_filenames", file, byKey, d);
    if (j.contains("test_filenames")) d.testFiles = ReadSplitList(j, "test_filenames", file, byKey, d);
  }
  // Fisheye depth is necessarily a distance along the ray (planar z is undefined beyond 90
  // degrees), so the default follows the camera models.
  const bool anyFisheye = std::any_of(d.frames.begin(), d.frames.end(),
                                      [](const Frame& f) { return IsFisheye(f.camera.model); });
  if (!j.contains("depth_type")) d.depthType = anyFisheye ? DepthType::Euclidean : DepthType::Planar;
  if (d.depthType == DepthType::Planar)
    for (size_t i = 0; i < d.frames.size(); ++i)
      if (IsFisheye(d.frames[i].camera.model))
        throw Error("{}: depth_type 'planar' is not allowed for fisheye cameras (use 'euclidean')",
                    FrameWhere(file, int(i), d.frames[i].filePath));
  return d;
}

Dataset ReadNerfSynthetic(const std::string& folder) {
  Dataset d;
  d.root = folder;
  d.format = DatasetFormat::NerfSynthetic;
  d.sourceFile = (fs::path(folder) / "transforms_train.json").string();
  struct Part {
    const char* name;
    std::vector<std::string>* list;
  };
  const Part parts[] = {{"transforms_train.json", &d.trainFiles},
                        {"transforms_val.json", &d.valFiles},
                        {"transforms_test.json", &d.testFiles}};
  for (const Part& part : parts) {
    const std::string file = (fs::path(folder) / part.name).string();
    if (part.list != &d.trainFiles && !Exists(file)) continue;
    const json j = ReadJsonObject(file);
    *part.list = ReadFrames(j, file, folder, d);
    if (part.list == &d.trainFiles) ReadExtensions(j, d, fmt::format("'{}'", file));
  }
  IndexByPath(d);
  for (size_t i = 0; i < d.frames.size(); ++i)
    if (d.frames[i].camera.model != CameraModel::Pinhole && d.depthType == DepthType::Planar)
      d.depthType = DepthType::Euclidean;
  return d;
}

// Which file in the frame's record refers to which resolved path, for messages.
void CheckImageFile(const std::string& where, const char* what, const std::string& path, const Camera& cam,
                    const std::vector<std::string>& needChannels) {
  const ImageInfo info = InFrame(where, [&] { return ReadImageInfo(path); });
  if (info.width != cam.width || info.height != cam.height)
    throw Error("{}: {} '{}' is {}x{}, the camera declares {}x{}", where, what, path, info.width, info.height,
                cam.width, cam.height);
  for (const auto& c : needChannels)
    if (std::find(info.channelNames.begin(), info.channelNames.end(), c) == info.channelNames.end())
      throw Error("{}: {} '{}' has no channel '{}'", where, what, path, c);
}

void ValidateImages(const Dataset& d, const DatasetFileChecks& checks) {
  for (size_t i = 0; i < d.frames.size(); ++i) {
    const Frame& f = d.frames[i];
    const std::string where = FrameWhere(d.sourceFile, int(i), f.filePath);
    if (d.format == DatasetFormat::Lightfield) {
      // Colour and depth share one EXR.
      if (checks.images || checks.depth)
        CheckImageFile(where, "image", f.imagePath, f.camera,
                       checks.depth ? std::vector<std::string>{"R", "G", "B", "Z"} : std::vector<std::string>{"R", "G", "B"});
      continue;
    }
    if (checks.images) CheckImageFile(where, "image", f.imagePath, f.camera, {});
    if (checks.depth && !f.depthPath.empty()) CheckImageFile(where, "depth", f.depthPath, f.camera, {});
    if (checks.masks && !f.maskPath.empty()) CheckImageFile(where, "mask", f.maskPath, f.camera, {});
    if (checks.objectIds && !f.objectIdPath.empty()) CheckImageFile(where, "object IDs", f.objectIdPath, f.camera, {});
  }
}

// Path written into transforms.json: relative to the data-set root when the file lies below it.
std::string RelativeToRoot(const std::string& path, const std::string& root) {
  if (path.empty()) return {};
  const fs::path p(path);
  if (root.empty()) return p.generic_string();
  std::error_code ec;
  const fs::path absP = fs::absolute(p, ec), absRoot = fs::absolute(fs::path(root), ec);
  const fs::path rel = absP.lexically_normal().lexically_relative(absRoot.lexically_normal());
  if (rel.empty() || *rel.begin() == "..") return absP.lexically_normal().generic_string();
  return rel.generic_string();
}

json MatrixJson(const Mat4d& m) {
  json rows = json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return rows;
}

void WriteIntrinsics(const Camera& c, json& out) {
  out["camera_model"] = CameraModelName(c.model);
  if (c.model == CameraModel::Equisolid) {
    // nerfstudio has no equisolid model: it reads this camera as OPENCV_FISHEYE (Kannala-Brandt,
    // theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8), r = f theta_d)
    // with the Taylor series of the equisolid r = 2 f sin(theta / 2) = f (theta - theta^3 / 24 +
    // theta^5 / 1920 - theta^7 / 322560 + theta^9 / 92897280 - ...), whose first omitted term is
    // below 4e-9 f at theta = 90 degrees. smoe reads smoe_camera_model and stays exact.
    out["camera_model"] = "OPENCV_FISHEYE";
    out["smoe_camera_model"] = CameraModelName(c.model);
    out["k1"] = -1.0 / 24, out["k2"] = 1.0 / 1920, out["k3"] = -1.0 / 322560, out["k4"] = 1.0 / 92897280;
  }
  out["w"] = c.width;
  out["h"] = c.height;
  out["fl_x"] = c.fx;
  out["fl_y"] = c.fy;
  out["cx"] = c.cx;
  out["cy"] = c.cy;
  if (c.model == CameraModel::Equidistant || c.model == CameraModel::OpenCv) {
    out["k1"] = c.k[0];
    out["k2"] = c.k[1];
    out["k3"] = c.k[2];
    if (c.model == CameraModel::Equidistant) out["k4"] = c.k[3];
  }
  if (c.model == CameraModel::OpenCv) {
    out["p1"] = c.p[0];
    out["p2"] = c.p[1];
  }
  if (IsFisheye(c.model) && c.fisheyeFov > 0) out["fisheye_fov"] = c.fisheyeFov;
}

bool SameIntrinsics(const Camera& a, const Camera& b) {
  return a.model == b.model && a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy &&
         a.cx == b.cx && a.cy == b.cy && a.k == b.k && a.p == b.p && a.fisheyeFov == b.fisheyeFov;
}

// Selected colour channels of an image: R, G, B (or grey) and alpha (-1 when none).
struct ColourChannels {
  int r, g, b, a;
};

ColourChannels PickColour(const ImageF& img) {
  auto find = [&](const char* n) {
    for (int c = 0; c < img.channels; ++c)
      if (c < int(img.channelNames.size()) && img.channelNames[size_t(c)] == n) return c;
    return -1;
  };
  ColourChannels ch{find("R"), find("G"), find("B"), find("A")};
  if (ch.r >= 0 && ch.g >= 0 && ch.b >= 0) return ch;
  if (img.channels >= 3) return {0, 1, 2, ch.a >= 0 ? ch.a : (img.channels == 4 ? 3 : -1)};
  const int y = find("Y") >= 0 ? find("Y") : 0;
  return {y, y, y, ch.a >= 0 ? ch.a : (img.channels == 2 ? 1 : -1)};
}

void CheckFrameSize(const std::string& where, const char* what, const std::string& path, int w, int h,
                    const Camera& cam) {
  if (w != cam.width || h != cam.height)
    throw Error("{}: {} '{}' is {}x{}, the camera declares {}x{}", where, what, path, w, h, cam.width, cam.height);
}

// Stored depth values (EXR float, PNG uint16 as float) to metres; errors name the pixel.
std::vector<float> DepthToMeters(const std::vector<float>& stored, int width, double unit, const std::string& where,
                                 const std::string& path, bool strict) {
  std::vector<float> m(stored.size());
  for (size_t i = 0; i < stored.size(); ++i) {
    const float v = stored[i];
    if (!strict && !(std::isfinite(v) && v >= 0)) {
      m[i] = v;  // the caller skips and counts it
      continue;
    }
    if (!std::isfinite(v) || v < 0)
      throw Error("{}: depth '{}' has invalid value {} at pixel ({}, {})", where, path, v, i % size_t(width),
                  i / size_t(width));
    // Blender writes 1e10 where a ray sees only the world background.
    m[i] = v >= 1e9f ? 0.f : float(double(v) * unit);
  }
  return m;
}

}  // namespace

std::vector<int> Dataset::Split(const std::string& split) const {
  if (split != "train" && split != "val" && split != "test" && split != "all")
    throw Error("unknown split '{}' (expected train, val, test or all)", split);
  std::vector<int> out;
  if (split == "all" || (format == DatasetFormat::Lightfield && trainFiles.empty() && testFiles.empty())) {
    for (size_t i = 0; i < frames.size(); ++i) out.push_back(int(i));
    return out;
  }
  const auto& list = split == "train" ? trainFiles : split == "val" ? valFiles : testFiles;
  std::set<std::string> keys;
  for (const auto& p : list) keys.insert(PathKey(p));
  for (size_t i = 0; i < frames.size(); ++i)
    if (keys.count(PathKey(frames[i].filePath))) out.push_back(int(i));
  return out;
}

namespace io_detail {
void HoldOutEvery(Dataset& d, int every) {
  d.trainFiles.clear(), d.testFiles.clear();
  const size_t n = d.frames.size();
  for (size_t i = 0; i < n; ++i)
    (every > 0 && i % size_t(every) == 0 && n > 1 ? d.testFiles : d.trainFiles).push_back(d.frames[i].filePath);
  d.valFiles = d.testFiles;
}
}  // namespace io_detail

void DatasetOptions::Validate() const {
  if (downscale < 0) throw Error("--downscale {} must be >= 1 (0: the folder's default)", downscale);
  if (holdoutEvery < -1 || holdoutEvery == 1)
    throw Error("--holdout-every {} must be 0 (none) or at least 2 (one frame in N held out)", holdoutEvery);
}

Dataset ReadDataset(const std::string& path, bool requireImages, const DatasetOptions& options) {
  return ReadDataset(path, requireImages ? DatasetFileChecks{} : DatasetFileChecks{false, false, false, false}, options);
}

Dataset ReadDataset(const std::string& path, const DatasetFileChecks& checks, const DatasetOptions& options) {
  options.Validate();
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error("cannot read data set '{}': no such file or folder", path);
  Dataset d;
  if (fs::is_directory(path, ec)) {
    const fs::path dir(path);
    if (Exists((dir / "transforms.json").string()))
      d = ReadTransforms((dir / "transforms.json").string());
    else if (Exists((dir / "transforms_train.json").string()))
      d = ReadNerfSynthetic(dir.string());
    else if (Exists((dir / "lightfield.json").string()))
      d = ParseLightfield(ReadJsonObject((dir / "lightfield.json").string()), (dir / "lightfield.json").string());
    else if (Exists((dir / "poses_bounds.npy").string()))
      d = ReadLlff(dir.string(), options);
    else if (IsColmapFolder(dir.string()))
      d = ReadColmap(dir.string(), options);
    else
      throw Error("cannot read data set '{}': the folder holds no transforms.json, transforms_train.json, "
                  "lightfield.json, poses_bounds.npy or COLMAP model (sparse/0/)",
                  path);
  } else {
    const std::string name = fs::path(path).filename().string();
    if (name == "poses_bounds.npy") {
      d = ReadLlff(fs::path(path).parent_path().string(), options);
    } else if (name == "transforms_train.json" || name == "transforms_val.json" || name == "transforms_test.json") {
      d = ReadNerfSynthetic(fs::path(path).parent_path().string());
    } else {
      const json j = ReadJsonObject(path);
      // The add-on's file is recognised by its name or by its content (world_matrix poses).
      const bool lightfield = name == "lightfield.json" || (j.contains("lf_type") && j.contains("camera") &&
                                                           !j.contains("fl_x") && !j.contains("camera_angle_x"));
      if (IsCameraPath(j))
        d = ParseCameraPath(j, path);
      else
        d = lightfield ? ParseLightfield(j, path) : ReadTransforms(path);
    }
  }
  if (d.frames.empty()) throw Error("data set '{}' has no frames", d.sourceFile);
  if (options.downscale > 1 && d.format != DatasetFormat::Llff && d.format != DatasetFormat::Colmap)
    throw Error("{}: --downscale {} is read from images_N/ folders of LLFF and COLMAP sets only; this data set is neither",
                d.sourceFile, options.downscale);
  // --holdout-every for a set without an independent test split (none, or the training views
  // themselves, as the add-on's folders have); LLFF applies its rule itself.
  const bool noTest = d.testFiles.empty() || d.testFiles == d.trainFiles;
  if (options.holdoutEvery > 0 && noTest && d.format != DatasetFormat::Llff && d.format != DatasetFormat::Colmap)
    HoldOutEvery(d, options.holdoutEvery);
  ValidateImages(d, checks);
  return d;
}

void WriteTransforms(const Dataset& d, const std::string& path) {
  json j = json::object();
  // The written file_path must name the image: lightfield frames are named without their
  // exr/ folder and extension.
  std::map<std::string, std::string> written;
  for (const auto& f : d.frames)
    written[f.filePath] = d.format == DatasetFormat::Lightfield && !f.imagePath.empty()
                              ? RelativeToRoot(f.imagePath, d.root)
                              : f.filePath;
  if (!d.frames.empty()) WriteIntrinsics(d.frames[0].camera, j);
  json frames = json::array();
  for (const auto& f : d.frames) {
    json fr = json::object();
    fr["file_path"] = written[f.filePath];
    fr["transform_matrix"] = MatrixJson(f.camera.worldFromCamera);
    if (!f.depthPngPath.empty()) {
      fr["depth_file_path"] = RelativeToRoot(f.depthPngPath, d.root);
      if (!f.depthPath.empty()) fr["depth_exr_file_path"] = RelativeToRoot(f.depthPath, d.root);
    } else if (!f.depthPath.empty()) {
      fr["depth_file_path"] = RelativeToRoot(f.depthPath, d.root);
    }
    if (!f.maskPath.empty()) fr["mask_path"] = RelativeToRoot(f.maskPath, d.root);
    if (!f.objectIdPath.empty()) fr["object_id_file_path"] = RelativeToRoot(f.objectIdPath, d.root);
    if (!SameIntrinsics(f.camera, d.frames[0].camera)) WriteIntrinsics(f.camera, fr);
    frames.push_back(std::move(fr));
  }
  j["frames"] = std::move(frames);
  auto list = [&](const std::vector<std::string>& files) {
    json a = json::array();
    for (const auto& p : files) {
      auto it = written.find(p);
      a.push_back(it != written.end() ? it->second : p);
    }
    return a;
  };
  j["train_filenames"] = list(d.trainFiles);
  j["val_filenames"] = list(d.valFiles);
  j["test_filenames"] = list(d.testFiles);
  if (d.background) j["background"] = {(*d.background)[0], (*d.background)[1], (*d.background)[2]};
  j["depth_type"] = d.depthType == DepthType::Planar ? "planar" : "euclidean";
  if (d.depthUnitGiven) j["depth_unit"] = d.depthUnit;
  j["objects"] = d.objects;
  if (!d.scene.empty()) j["scene"] = d.scene;
  if (!d.plyFilePath.empty()) j["ply_file_path"] = RelativeToRoot(d.plyFilePath, d.root);
  if (!d.rig.is_null()) j["rig"] = d.rig;
  WriteFileAtomically(path, j.dump(2) + "\n");
}

FrameImages LoadFrame(const Dataset& d, int index, bool depth, bool ids, bool mask, bool strictDepth, bool bytes) {
  if (index < 0 || size_t(index) >= d.frames.size())
    throw Error("'{}': frame {} does not exist ({} frames)", d.sourceFile, index, d.frames.size());
  const Frame& f = d.frames[size_t(index)];
  const Camera& cam = f.camera;
  const std::string where = FrameWhere(d.sourceFile, index, f.filePath);
  if (f.imagePath.empty()) throw Error("{}: no image file", where);
  FrameImages out;
  out.width = cam.width;
  out.height = cam.height;
  const size_t nPix = size_t(cam.width) * cam.height;

  // An 8-bit RGB PNG, for a caller that takes bytes: the samples as stored, without the float
  // copy (the same colours: an opaque image in [0, 1] is used as read, below).
  ImageF img;
  int w8 = 0, h8 = 0;
  const bool linear = LowerExtension(f.imagePath) == ".exr" || LowerExtension(f.imagePath) == ".hdr";
  const bool asBytes = bytes && !linear && f.depthPath != f.imagePath &&
                       InFrame(where, [&] { return ReadPngRgb8(f.imagePath, w8, h8, out.rgb8); });
  if (asBytes) {
    CheckFrameSize(where, "image", f.imagePath, w8, h8, cam);
  } else {
    img = InFrame(where, [&] { return ReadImage(f.imagePath); });
    CheckFrameSize(where, "image", f.imagePath, img.width, img.height, cam);
    const ColourChannels ch = PickColour(img);
    const Vec3f bg = d.background.value_or(Vec3f(1, 1, 1));
    // Opaque display-space RGB (every PNG a capture writes): the composite below would give
    // clamp(c * 1 + bg * 0) = c for c in [0, 1], so the pixels are the colours as read.
    // (The range test is one branch-free pass, which the compiler vectorises; std::all_of's early
    // exit kept it scalar, 2 % of preprocessing's time.)
    const auto inUnitRange = [](const std::vector<float>& v) {
      int outside = 0;
      for (float x : v) outside |= int(!(x >= 0.f)) | int(!(x <= 1.f));
      return outside == 0;
    };
    const bool asRead = !linear && ch.a < 0 && img.channels == 3 && ch.r == 0 && ch.g == 1 && ch.b == 2 &&
                        f.depthPath != f.imagePath && inUnitRange(img.pixels);
    if (asRead)
      out.rgb = std::move(img.pixels);
    else
      out.rgb.resize(nPix * 3);
    for (size_t p = 0; !asRead && p < nPix; ++p) {
      const float* px = &img.pixels[p * size_t(img.channels)];
      const float a = ch.a >= 0 ? std::clamp(px[ch.a], 0.f, 1.f) : 1.f;
      const float c[3] = {px[ch.r], px[ch.g], px[ch.b]};
      for (int k = 0; k < 3; ++k) {
        float v;
        if (linear) {
          // EXR colours are premultiplied by alpha (OpenEXR convention): composite in linear light.
          v = LinearToSrgb(c[k] + SrgbToLinear(bg[k]) * (1 - a));
        } else {
          // PNG stores straight alpha; NeRF-synthetic composites in display space (rgb a + bg (1 - a)).
          v = std::clamp(c[k] * a + bg[k] * (1 - a), 0.f, 1.f);
        }
        out.rgb[p * 3 + size_t(k)] = v;
      }
    }
  }

  if (depth && !f.depthPath.empty()) {
    const bool png = LowerExtension(f.depthPath) == ".png";
    const double unit = d.depthUnitGiven ? d.depthUnit : (png ? 0.001 : 1.0);
    std::vector<float> stored;
    if (png) {
      int w = 0, h = 0;
      const auto raw = InFrame(where, [&] { return ReadImageU16(f.depthPath, w, h); });
      CheckFrameSize(where, "depth", f.depthPath, w, h, cam);
      stored.assign(raw.begin(), raw.end());
    } else {
      std::optional<ImageF> own;
      if (f.depthPath != f.imagePath) own = InFrame(where, [&] { return ReadImage(f.depthPath); });
      const ImageF& z = own ? *own : img;
      CheckFrameSize(where, "depth", f.depthPath, z.width, z.height, cam);
      int zc = -1;
      for (int c = 0; c < z.channels; ++c)
        if (z.channelNames[size_t(c)] == "Z") zc = c;
      if (zc < 0 && z.channels == 1) zc = 0;
      if (zc < 0) throw Error("{}: depth '{}' has no Z channel and more than one channel", where, f.depthPath);
      stored.resize(nPix);
      for (size_t p = 0; p < nPix; ++p) stored[p] = z.pixels[p * size_t(z.channels) + size_t(zc)];
    }
    out.depthMeters = DepthToMeters(stored, cam.width, unit, where, f.depthPath, strictDepth);
  }

  if (ids && !f.objectIdPath.empty()) {
    int w = 0, h = 0;
    out.objectIds = InFrame(where, [&] { return ReadImageU16(f.objectIdPath, w, h); });
    CheckFrameSize(where, "object IDs", f.objectIdPath, w, h, cam);
    if (!d.objects.empty())
      for (size_t p = 0; p < nPix; ++p)
        if (out.objectIds[p] > d.objects.size())
          throw Error("{}: object IDs '{}' has ID {} at pixel ({}, {}) but the data set names {} objects", where,
                      f.objectIdPath, out.objectIds[p] - 1, p % size_t(cam.width), p / size_t(cam.width),
                      d.objects.size());
  }

  if (mask && !f.maskPath.empty()) {
    const ImageF m = InFrame(where, [&] { return ReadImage(f.maskPath); });
    CheckFrameSize(where, "mask", f.maskPath, m.width, m.height, cam);
    // Black = ignore; alpha (2nd of 2 or 4th of 4 channels) does not count as colour.
    const int nColour = (m.channels == 2 || m.channels == 4) ? m.channels - 1 : m.channels;
    out.mask.resize(nPix);
    for (size_t p = 0; p < nPix; ++p) {
      bool use = false;
      for (int c = 0; c < nColour; ++c) use = use || m.pixels[p * size_t(m.channels) + size_t(c)] > 0;
      out.mask[p] = use ? 1 : 0;
    }
  }
  return out;
}

}  // namespace smoe
