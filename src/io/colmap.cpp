// Reader of COLMAP sparse models (Schoenberger and Frahm 2016, "Structure-from-Motion
// Revisited"; the layout 3DGS, nerfstudio and Mip-NeRF 360 read for real captures): a folder that
// holds images/ (and optionally images_N/, masks/) beside sparse/0/ (or sparse/) with cameras,
// images and points3D, in text (.txt) or binary (.bin; chosen when both exist).
// In: the folder; out: a Dataset in the reconstruction's own world frame (no up axis is fixed).
// Facts used (COLMAP documentation, "Output format", and src/colmap/scene/reconstruction_io.cc):
// - cameras.txt: "CAMERA_ID MODEL WIDTH HEIGHT PARAMS..." per line ('#' comments).
//   cameras.bin: uint64 count, then per camera int32 id, int32 model id, uint64 width, uint64
//   height, float64 params[n(model)]. All binary values are little-endian.
// - Models (id, name, parameters): 0 SIMPLE_PINHOLE f cx cy; 1 PINHOLE fx fy cx cy;
//   2 SIMPLE_RADIAL f cx cy k; 3 RADIAL f cx cy k1 k2; 4 OPENCV fx fy cx cy k1 k2 p1 p2;
//   5 OPENCV_FISHEYE fx fy cx cy k1 k2 k3 k4; 6 FULL_OPENCV (12), 7 FOV (5),
//   8 SIMPLE_RADIAL_FISHEYE (4), 9 RADIAL_FISHEYE (5), 10 THIN_PRISM_FISHEYE (12).
// - images.txt: two lines per image, "IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME" and its 2-D
//   points "X Y POINT3D_ID ..." (possibly empty). images.bin: uint64 count, then per image int32
//   id, float64 qw qx qy qz tx ty tz, int32 camera id, the name NUL-terminated, uint64 point
//   count, then per point float64 x y and int64 point3D id.
// - The pose is world-to-camera: X_cam = R(q) X_world + t with q = (qw, qx, qy, qz) a unit
//   Hamilton quaternion, camera axes OpenCV's (+X right, +Y down, +Z forwards); the centre is
//   -R^T t. smoe's camera space (OpenGL's) is OpenCV's with Y and Z negated.
// - Pixel coordinates: the upper-left pixel's centre is (0.5, 0.5), as in smoe.
// - points3D.txt: "POINT3D_ID X Y Z R G B ERROR TRACK..."; points3D.bin: uint64 count, then per
//   point uint64 id, float64 x y z, uint8 r g b, float64 error, uint64 track length, then per
//   track element int32 image id and int32 point2D index.
// - No split is given: 3DGS's rule holds out every 8th image in name order (as for LLFF).
#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>

#include "dataset_internal.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/io/image.h"

namespace smoe::io_detail {
namespace {
namespace fs = std::filesystem;

struct ColmapCamera {
  std::string model;
  int64_t width = 0, height = 0;
  std::vector<double> params;
};
struct ColmapImage {
  int64_t id = 0, camera = 0;
  Eigen::Quaterniond q;
  Vec3d t;
  std::string name;
};

// Parameter counts by model id (COLMAP's model list, in id order).
struct ModelInfo {
  const char* name;
  int params;
};
constexpr ModelInfo kModels[] = {{"SIMPLE_PINHOLE", 3}, {"PINHOLE", 4},       {"SIMPLE_RADIAL", 4},
                                 {"RADIAL", 5},         {"OPENCV", 8},        {"OPENCV_FISHEYE", 8},
                                 {"FULL_OPENCV", 12},   {"FOV", 5},           {"SIMPLE_RADIAL_FISHEYE", 4},
                                 {"RADIAL_FISHEYE", 5}, {"THIN_PRISM_FISHEYE", 12}};

int ParamCount(const std::string& model) {
  for (const auto& m : kModels)
    if (model == m.name) return m.params;
  return -1;
}

// Little-endian reader over a whole binary file with bounds checks naming the file.
class Binary {
 public:
  Binary(std::string path) : path_(std::move(path)), bytes_(ReadFile(path_)) {}
  template <typename T>
  T Get(const char* what) {
    if (bytes_.size() - pos_ < sizeof(T)) throw Error("{}: truncated at byte {} (reading {})", path_, pos_, what);
    T v;
    std::memcpy(&v, bytes_.data() + pos_, sizeof(T));  // x86-64 is little-endian, as the files are
    pos_ += sizeof(T);
    return v;
  }
  std::string Name(const char* what) {
    const size_t end = bytes_.find('\0', pos_);
    if (end == std::string::npos) throw Error("{}: truncated at byte {} (reading {})", path_, pos_, what);
    std::string s = bytes_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return s;
  }
  // A count read from the file, checked against the bytes left (each item takes at least
  // minBytes), so that a corrupt count cannot make us allocate for nothing.
  uint64_t Count(size_t minBytes, const char* what) {
    const uint64_t n = Get<uint64_t>(what);
    if (minBytes > 0 && n > (bytes_.size() - pos_) / minBytes)
      throw Error("{}: {} count {} at byte {} exceeds what the file holds", path_, what, n, pos_ - 8);
    return n;
  }
  void Skip(uint64_t n, const char* what) {
    if (bytes_.size() - pos_ < n) throw Error("{}: truncated at byte {} (reading {})", path_, pos_, what);
    pos_ += size_t(n);
  }
  bool AtEnd() const { return pos_ == bytes_.size(); }
  const std::string& Path() const { return path_; }

 private:
  std::string path_, bytes_;
  size_t pos_ = 0;
};

// Non-comment, non-blank lines of a text file, with their line numbers. images.txt keeps blank
// lines (an image without 2-D points has an empty second line).
std::vector<std::pair<int, std::string>> TextLines(const std::string& path, bool keepBlank) {
  std::istringstream in(ReadFile(path));
  std::vector<std::pair<int, std::string>> out;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t first = line.find_first_not_of(" \t");
    if (first != std::string::npos && line[first] == '#') continue;
    if (first == std::string::npos && !keepBlank) continue;
    out.emplace_back(n, line);
  }
  return out;
}

double Number(const std::string& s, const std::string& where) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size() || !std::isfinite(v)) throw Error("{}: '{}' is not a finite number", where, s);
  return v;
}
int64_t Int(const std::string& s, const std::string& where) {
  const double v = Number(s, where);
  if (v != std::floor(v) || std::abs(v) > 9e15) throw Error("{}: '{}' is not an integer", where, s);
  return int64_t(v);
}

void CheckCamera(const ColmapCamera& c, const std::string& where) {
  const int n = ParamCount(c.model);
  if (n < 0) throw Error("{}: unknown camera model '{}'", where, c.model);
  if (int(c.params.size()) != n) throw Error("{}: {} takes {} parameters, not {}", where, c.model, n, c.params.size());
  if (c.width < 1 || c.height < 1 || c.width > 1 << 16 || c.height > 1 << 16)
    throw Error("{}: image size {}x{} is not in 1..65536", where, c.width, c.height);
  for (double p : c.params)
    if (!std::isfinite(p)) throw Error("{}: a parameter is not finite", where);
}

std::map<int64_t, ColmapCamera> ReadCamerasText(const std::string& path) {
  std::map<int64_t, ColmapCamera> out;
  for (const auto& [n, line] : TextLines(path, false)) {
    const std::string where = fmt::format("{}: line {}", path, n);
    std::istringstream in(line);
    std::vector<std::string> w;
    for (std::string s; in >> s;) w.push_back(s);
    if (w.size() < 4) throw Error("{}: expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS...", where);
    ColmapCamera c;
    const int64_t id = Int(w[0], where);
    c.model = w[1];
    c.width = Int(w[2], where), c.height = Int(w[3], where);
    for (size_t i = 4; i < w.size(); ++i) c.params.push_back(Number(w[i], where));
    CheckCamera(c, where);
    if (!out.emplace(id, c).second) throw Error("{}: camera {} is defined twice", where, id);
  }
  return out;
}

std::map<int64_t, ColmapCamera> ReadCamerasBinary(const std::string& path) {
  Binary b(path);
  std::map<int64_t, ColmapCamera> out;
  const uint64_t count = b.Count(24, "camera");
  for (uint64_t i = 0; i < count; ++i) {
    const std::string where = fmt::format("{}: camera {}", path, i);
    const int64_t id = b.Get<int32_t>("camera id");
    const int32_t model = b.Get<int32_t>("model id");
    if (model < 0 || model >= int32_t(std::size(kModels))) throw Error("{}: unknown camera model id {}", where, model);
    ColmapCamera c;
    c.model = kModels[model].name;
    c.width = int64_t(b.Get<uint64_t>("width") & 0x7fffffffffffffffull);
    c.height = int64_t(b.Get<uint64_t>("height") & 0x7fffffffffffffffull);
    for (int k = 0; k < kModels[model].params; ++k) c.params.push_back(b.Get<double>("parameter"));
    CheckCamera(c, where);
    if (!out.emplace(id, c).second) throw Error("{}: camera id {} is defined twice", where, id);
  }
  if (!b.AtEnd()) throw Error("{}: bytes left after {} cameras", path, count);
  return out;
}

ColmapImage CheckedImage(ColmapImage im, const std::string& where) {
  const double norm = im.q.coeffs().norm();
  if (!im.q.coeffs().allFinite() || !im.t.allFinite() || std::abs(norm - 1) > 1e-3)
    throw Error("{}: the pose (quaternion {} {} {} {}, translation) is not finite or not a unit quaternion", where, im.q.w(),
                im.q.x(), im.q.y(), im.q.z());
  im.q.normalize();
  if (im.name.empty()) throw Error("{}: the image has no name", where);
  return im;
}

std::vector<ColmapImage> ReadImagesText(const std::string& path) {
  std::vector<ColmapImage> out;
  const auto lines = TextLines(path, true);
  for (size_t i = 0; i < lines.size(); ++i) {
    const auto& [n, line] = lines[i];
    if (line.find_first_not_of(" \t") == std::string::npos) continue;  // a blank line between images
    const std::string where = fmt::format("{}: line {}", path, n);
    std::istringstream in(line);
    std::vector<std::string> w;
    for (std::string s; in >> s;) w.push_back(s);
    if (w.size() < 10) throw Error("{}: expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME", where);
    ColmapImage im;
    im.id = Int(w[0], where);
    im.q = Eigen::Quaterniond(Number(w[1], where), Number(w[2], where), Number(w[3], where), Number(w[4], where));
    im.t = Vec3d(Number(w[5], where), Number(w[6], where), Number(w[7], where));
    im.camera = Int(w[8], where);
    // The name is the rest of the line after nine words (it may hold spaces); words split on
    // what istringstream splits on.
    const auto space = [](char c) { return std::isspace(static_cast<unsigned char>(c)) != 0; };
    size_t at = 0;
    for (int k = 0; k < 9; ++k) {
      while (at < line.size() && space(line[at])) ++at;
      while (at < line.size() && !space(line[at])) ++at;
    }
    while (at < line.size() && space(line[at])) ++at;
    size_t end = line.size();
    while (end > at && space(line[end - 1])) --end;
    im.name = line.substr(at, end - at);
    out.push_back(CheckedImage(im, where));
    ++i;  // the 2-D points line (absent at the end of the file)
  }
  return out;
}

std::vector<ColmapImage> ReadImagesBinary(const std::string& path) {
  Binary b(path);
  std::vector<ColmapImage> out;
  const uint64_t count = b.Count(64 + 4 + 1 + 8, "image");
  for (uint64_t i = 0; i < count; ++i) {
    const std::string where = fmt::format("{}: image {}", path, i);
    ColmapImage im;
    im.id = b.Get<int32_t>("image id");
    const double qw = b.Get<double>("qw"), qx = b.Get<double>("qx"), qy = b.Get<double>("qy"), qz = b.Get<double>("qz");
    im.q = Eigen::Quaterniond(qw, qx, qy, qz);
    const double tx = b.Get<double>("tx"), ty = b.Get<double>("ty"), tz = b.Get<double>("tz");
    im.t = Vec3d(tx, ty, tz);
    im.camera = b.Get<int32_t>("camera id");
    im.name = b.Name("name");
    const uint64_t points = b.Count(24, "2-D point");
    b.Skip(points * 24, "2-D points");
    out.push_back(CheckedImage(im, where));
  }
  if (!b.AtEnd()) throw Error("{}: bytes left after {} images", path, count);
  return out;
}

std::vector<Vec3f> ReadPointsText(const std::string& path) {
  std::vector<Vec3f> out;
  for (const auto& [n, line] : TextLines(path, false)) {
    const std::string where = fmt::format("{}: line {}", path, n);
    std::istringstream in(line);
    std::vector<std::string> w;
    for (std::string s; in >> s && w.size() < 4;) w.push_back(s);
    if (w.size() < 4) throw Error("{}: expected POINT3D_ID X Y Z R G B ERROR TRACK...", where);
    out.emplace_back(float(Number(w[1], where)), float(Number(w[2], where)), float(Number(w[3], where)));
  }
  return out;
}

std::vector<Vec3f> ReadPointsBinary(const std::string& path) {
  Binary b(path);
  std::vector<Vec3f> out;
  const uint64_t count = b.Count(8 + 24 + 3 + 8 + 8, "3-D point");
  out.reserve(size_t(count));
  for (uint64_t i = 0; i < count; ++i) {
    (void)b.Get<uint64_t>("point id");
    const double x = b.Get<double>("x"), y = b.Get<double>("y"), z = b.Get<double>("z");
    b.Skip(3 + 8, "colour and error");
    const uint64_t track = b.Count(8, "track");
    b.Skip(track * 8, "track");
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z))
      throw Error("{}: point {}: position is not finite", path, i);
    out.emplace_back(float(x), float(y), float(z));
  }
  if (!b.AtEnd()) throw Error("{}: bytes left after {} points", path, count);
  return out;
}

// The model's folder (sparse/0, else sparse) and its extension (.bin preferred), or "".
std::pair<fs::path, std::string> ModelFolder(const fs::path& dir) {
  for (const fs::path& sub : {dir / "sparse" / "0", dir / "sparse"})
    for (const char* ext : {".bin", ".txt"})
      if (fs::is_regular_file(sub / (std::string("cameras") + ext))) return {sub, ext};
  return {{}, ""};
}

}  // namespace

bool IsColmapFolder(const std::string& folder) { return !ModelFolder(fs::path(folder)).second.empty(); }

Dataset ReadColmap(const std::string& folder, const DatasetOptions& options) {
  const fs::path dir(folder);
  const auto [model, ext] = ModelFolder(dir);
  if (ext.empty()) throw Error("{}: no COLMAP model (sparse/0/cameras.bin or .txt)", folder);
  const auto file = [&, m = model, e = ext](const char* stem) {
    const fs::path p = m / (std::string(stem) + e);
    if (!fs::is_regular_file(p)) throw Error("{}: missing beside {}", p.string(), (m / ("cameras" + e)).string());
    return p.string();
  };
  const bool binary = ext == ".bin";
  const std::string camerasPath = file("cameras"), imagesPath = file("images");
  const auto cameras = binary ? ReadCamerasBinary(camerasPath) : ReadCamerasText(camerasPath);
  std::vector<ColmapImage> images = binary ? ReadImagesBinary(imagesPath) : ReadImagesText(imagesPath);
  if (images.empty()) throw Error("{}: no registered images", imagesPath);
  // The images in name order (COLMAP lists them by id), which the split rule counts in.
  std::sort(images.begin(), images.end(), [](const ColmapImage& a, const ColmapImage& b) { return a.name < b.name; });

  std::string sub = "images";
  if (options.downscale > 1) {
    sub = fmt::format("images_{}", options.downscale);
    if (!fs::is_directory(dir / sub)) throw Error("{}: no {}/ folder for --downscale {}", folder, sub, options.downscale);
  }
  const std::string maskSub = sub == "images" ? "masks" : "masks" + sub.substr(6);
  const bool masks = fs::is_directory(dir / maskSub);

  Dataset d;
  d.root = dir.string();
  d.sourceFile = imagesPath;
  d.format = DatasetFormat::Colmap;
  std::map<std::string, int> seen;
  for (const ColmapImage& im : images) {
    const std::string where = fmt::format("{}: image {} ('{}')", imagesPath, im.id, im.name);
    if (seen[im.name]++) throw Error("{}: the name appears twice", where);
    const auto cam = cameras.find(im.camera);
    if (cam == cameras.end()) throw Error("{}: camera {} is not in {}", where, im.camera, camerasPath);
    const ColmapCamera& cc = cam->second;
    const std::vector<double>& p = cc.params;
    Frame f;
    f.filePath = (fs::path(sub) / im.name).generic_string();
    f.name = fs::path(im.name).stem().string();
    f.imagePath = (dir / sub / im.name).string();
    Camera& c = f.camera;
    // Intrinsics of the model at its own size, scaled to the image as stored (images_N).
    double fx = 0, fy = 0, cx = 0, cy = 0;
    std::vector<double> distortion;
    if (cc.model == "SIMPLE_PINHOLE" || cc.model == "SIMPLE_RADIAL" || cc.model == "RADIAL") {
      fx = fy = p[0], cx = p[1], cy = p[2];
      distortion.assign(p.begin() + 3, p.end());
    } else if (cc.model == "PINHOLE" || cc.model == "OPENCV" || cc.model == "OPENCV_FISHEYE") {
      fx = p[0], fy = p[1], cx = p[2], cy = p[3];
      distortion.assign(p.begin() + 4, p.end());
    } else {
      throw Error("{}: camera model {} is not supported (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV and "
                  "OPENCV_FISHEYE are)",
                  where, cc.model);
    }
    if (cc.model == "OPENCV_FISHEYE") {
      c.model = CameraModel::Equidistant;
      for (int k = 0; k < 4; ++k) c.k[size_t(k)] = distortion[size_t(k)];
    } else {
      // SIMPLE_RADIAL k, RADIAL k1 k2 and OPENCV k1 k2 p1 p2 are OPENCV's k1 k2 (k3 = 0), p1 p2.
      const bool any = std::any_of(distortion.begin(), distortion.end(), [](double k) { return k != 0; });
      c.model = any ? CameraModel::OpenCv : CameraModel::Pinhole;
      if (!distortion.empty()) c.k[0] = distortion[0];
      if (distortion.size() >= 2) c.k[1] = distortion[1];
      if (distortion.size() == 4) c.p = {distortion[2], distortion[3]};
    }
    int w = int(cc.width), h = int(cc.height);
    double scale = 1;
    std::error_code ec;  // names from the file may be anything (too long, say): no throwing checks
    if (options.downscale > 1 || fs::exists(f.imagePath, ec)) {
      const ImageInfo info = ReadImageInfo(f.imagePath);
      scale = double(info.width) / double(cc.width);
      if (std::abs(double(info.height) / double(cc.height) - scale) > 0.01 * scale)
        throw Error("{}: the image is {}x{}, which is not the camera's {}x{} scaled alike", where, info.width, info.height,
                    cc.width, cc.height);
      w = info.width, h = info.height;
    }
    c.width = w, c.height = h;
    c.fx = fx * scale, c.fy = fy * scale, c.cx = cx * scale, c.cy = cy * scale;
    // Camera-to-world in OpenCV axes is [R^T | -R^T t]; OpenGL axes negate camera Y and Z.
    const Eigen::Matrix3d r = im.q.toRotationMatrix();
    Mat4d m = Mat4d::Identity();
    m.block<3, 3>(0, 0) = r.transpose() * Vec3d(1, -1, -1).asDiagonal();
    m.block<3, 1>(0, 3) = -r.transpose() * im.t;
    c.worldFromCamera = RigidPose(m, where);
    c.Validate(where);
    if (masks) {
      const fs::path mp = dir / maskSub / (f.name + ".png");
      if (fs::exists(mp, ec)) f.maskPath = mp.string();
    }
    d.frames.push_back(std::move(f));
  }
  // 3DGS's rule: every holdoutEvery-th image in name order (from the first) is a test view.
  HoldOutEvery(d, options.holdoutEvery < 0 ? 8 : options.holdoutEvery);
  d.depthType = DepthType::Planar;
  // The sparse points, for the proxy tools (optional: a model without points3D still poses).
  const fs::path pointsPath = model / ("points3D" + ext);
  if (fs::is_regular_file(pointsPath))
    d.sparsePoints = binary ? ReadPointsBinary(pointsPath.string()) : ReadPointsText(pointsPath.string());
  return d;
}

}  // namespace smoe::io_detail
