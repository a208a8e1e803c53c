// Reader of LLFF folders (Mildenhall et al. 2019, "Local Light Field Fusion"; the layout NeRF,
// Mip-NeRF 360 and 3DGS read for real captures): poses_bounds.npy beside images/ and/or
// images_N/ (the images downscaled by N), and optional masks/ or masks_N/.
// In: the folder; out: a Dataset in the capture's own world frame (structure from motion fixes
// no up axis: PIPELINE.md's +Y up does not hold for such sets).
// Facts used:
// - .npy (numpy's format, versions 1.0-3.0): the magic "\x93NUMPY", major and minor version
//   bytes, the header length (uint16 little-endian in 1.0, uint32 in 2.0 and 3.0), an ASCII
//   Python dict literal {'descr': ..., 'fortran_order': ..., 'shape': (...)} padded with spaces
//   and a newline, then the raw array. poses_bounds.npy is (N, 17) '<f8' (or '<f4'), C order.
// - Row i: a 3x5 matrix, row-major, [R | t | hwf], then the near and far depth bounds. R's
//   columns are the camera's down, right and backwards axes in world coordinates, t its centre
//   (camera-to-world); hwf = (height, width, focal) in pixels of the full-resolution images.
//   OpenGL camera axes (+X right, +Y up, +Z backwards) are then (right, -down, backwards).
// - Rows follow the images in file-name order; the principal point is the image centre and the
//   focal scales with the image width actually read (images_8 of 4000-pixel photographs: / 8).
// - Masks: masks_N/<stem>.png for images_N/<stem>.<ext> (255 = object, 0 = background).
// - No split is given: NeRF's and 3DGS's rule for LLFF holds out every 8th image (indices 0, 8,
//   16, ...) for testing (DatasetOptions::holdoutEvery; val = test).
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>

#include "dataset_internal.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/io/image.h"

namespace smoe::io_detail {
namespace {
namespace fs = std::filesystem;

// The value after 'key': in a numpy header dict (a Python literal), up to the next top-level
// comma or closing brace; throws naming the file when absent.
std::string HeaderField(const std::string& header, const std::string& key, const std::string& file) {
  const size_t at = header.find("'" + key + "'");
  if (at == std::string::npos) throw Error("{}: .npy header has no '{}' ({})", file, key, header);
  size_t colon = header.find(':', at);
  if (colon == std::string::npos) throw Error("{}: .npy header field '{}' has no value", file, key);
  size_t end = colon + 1;
  int depth = 0;
  for (; end < header.size(); ++end) {
    const char c = header[end];
    if (c == '(' || c == '[') ++depth;
    if (c == ')' || c == ']') --depth;
    if (depth == 0 && (c == ',' || c == '}')) break;
    if (depth < 0) break;
  }
  std::string v = header.substr(colon + 1, end - colon - 1);
  v.erase(0, v.find_first_not_of(" \t"));
  v.erase(v.find_last_not_of(" \t") + 1);
  return v;
}

bool ImageExtension(const fs::path& p) {
  const std::string e = LowerExtension(p.string());
  return e == ".png" || e == ".jpg" || e == ".jpeg" || e == ".exr" || e == ".tif" || e == ".tiff";
}

std::vector<fs::path> ImagesIn(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_regular_file() && ImageExtension(e.path()) && e.path().filename().string()[0] != '.') out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

NpyArray ReadNpy(const std::string& path) {
  const std::string bytes = ReadFile(path);
  if (bytes.size() < 10 || std::memcmp(bytes.data(), "\x93NUMPY", 6) != 0)
    throw Error("{}: not a .npy file (no \\x93NUMPY magic)", path);
  const int major = static_cast<unsigned char>(bytes[6]);
  if (major < 1 || major > 3) throw Error("{}: .npy format version {} is not 1, 2 or 3", path, major);
  size_t headerLen = 0, at = 0;
  if (major == 1) {
    headerLen = static_cast<unsigned char>(bytes[8]) | (size_t(static_cast<unsigned char>(bytes[9])) << 8);
    at = 10;
  } else {
    if (bytes.size() < 12) throw Error("{}: truncated .npy header", path);
    for (int i = 0; i < 4; ++i) headerLen |= size_t(static_cast<unsigned char>(bytes[8 + size_t(i)])) << (8 * i);
    at = 12;
  }
  if (headerLen > bytes.size() - at) throw Error("{}: truncated .npy header ({} bytes announced)", path, headerLen);
  const std::string header = bytes.substr(at, headerLen);
  at += headerLen;
  const std::string descr = HeaderField(header, "descr", path);
  const std::string fortran = HeaderField(header, "fortran_order", path);
  const std::string shape = HeaderField(header, "shape", path);
  int itemBytes = 0;
  if (descr == "'<f8'") itemBytes = 8;
  else if (descr == "'<f4'") itemBytes = 4;
  else throw Error("{}: .npy dtype {} is not little-endian float64 or float32", path, descr);
  if (fortran != "False") throw Error("{}: .npy array in Fortran order is not supported", path);
  NpyArray a;
  // shape: "(66, 17)" (or "(17,)").
  if (shape.size() < 2 || shape.front() != '(' || shape.back() != ')') throw Error("{}: .npy shape {} is malformed", path, shape);
  size_t count = 1;
  for (size_t p = 1; p + 1 < shape.size();) {
    while (p + 1 < shape.size() && (shape[p] == ' ' || shape[p] == ',')) ++p;
    if (p + 1 >= shape.size()) break;
    size_t q = p;
    while (q + 1 < shape.size() && std::isdigit(static_cast<unsigned char>(shape[q]))) ++q;
    if (q == p) throw Error("{}: .npy shape {} is malformed", path, shape);
    if (q - p > 10) throw Error("{}: .npy dimension {} is too large", path, shape.substr(p, q - p));
    const uint64_t d = std::stoull(shape.substr(p, q - p));
    if (d > (uint64_t(1) << 31)) throw Error("{}: .npy dimension {} is too large", path, d);
    a.shape.push_back(int64_t(d));
    count *= size_t(d);
    if (count > (size_t(1) << 31)) throw Error("{}: .npy array of {} values is too large", path, shape);
    p = q;
  }
  if (bytes.size() - at != count * size_t(itemBytes))
    throw Error("{}: .npy data is {} bytes, the shape {} of {} needs {}", path, bytes.size() - at, shape, descr,
                count * size_t(itemBytes));
  a.values.resize(count);
  for (size_t i = 0; i < count; ++i) {
    if (itemBytes == 8) {
      double v;
      std::memcpy(&v, bytes.data() + at + 8 * i, 8);  // x86-64 and aarch64 are little-endian
      a.values[i] = v;
    } else {
      float v;
      std::memcpy(&v, bytes.data() + at + 4 * i, 4);
      a.values[i] = v;
    }
  }
  return a;
}

Dataset ReadLlff(const std::string& folder, const DatasetOptions& options) {
  const fs::path dir(folder);
  const std::string npy = (dir / "poses_bounds.npy").string();
  const NpyArray a = ReadNpy(npy);
  if (a.shape.size() != 2 || a.shape[1] != 17)
    throw Error("{}: shape ({}) is not (N, 17): 3x5 poses and two bounds per image", npy,
                a.shape.empty() ? std::string("scalar") : fmt::format("{}", fmt::join(a.shape, ", ")));
  const int64_t n = a.shape[0];
  if (n < 1) throw Error("{}: no poses", npy);
  // The images: images_N for --downscale N, else images/, else the smallest images_N there is.
  std::string sub;
  if (options.downscale > 1) {
    sub = fmt::format("images_{}", options.downscale);
    if (!fs::is_directory(dir / sub)) throw Error("{}: no {}/ folder for --downscale {}", folder, sub, options.downscale);
  } else if (fs::is_directory(dir / "images") && options.downscale <= 1) {
    sub = "images";
  } else {
    int best = 0;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
      const std::string name = e.path().filename().string();
      if (!e.is_directory() || name.rfind("images_", 0) != 0) continue;
      const std::string digits = name.substr(7);
      if (digits.empty() || digits.size() > 6 || !std::all_of(digits.begin(), digits.end(), [](unsigned char c) { return std::isdigit(c); }))
        continue;
      const int k = std::stoi(digits);
      if (k > 1 && (best == 0 || k < best)) best = k;
    }
    if (best == 0) throw Error("{}: an LLFF folder needs images/ or images_N/ beside poses_bounds.npy", folder);
    sub = fmt::format("images_{}", best);
  }
  const std::vector<fs::path> images = ImagesIn(dir / sub);
  if (int64_t(images.size()) != n)
    throw Error("{}: {} poses but {} images in {}/ (one pose per image, in file-name order)", npy, n, images.size(), sub);
  const std::string maskSub = sub == "images" ? "masks" : "masks" + sub.substr(6);
  const bool masks = fs::is_directory(dir / maskSub);

  Dataset d;
  d.root = dir.string();
  d.sourceFile = npy;
  d.format = DatasetFormat::Llff;
  for (int64_t i = 0; i < n; ++i) {
    const double* row = a.values.data() + 17 * i;
    const std::string where = fmt::format("{}: row {} ('{}')", npy, i, images[size_t(i)].filename().string());
    for (int k = 0; k < 17; ++k)
      if (!std::isfinite(row[k])) throw Error("{}: value {} is not finite", where, k);
    // row-major 3x5: element (r, c) at 5 r + c.
    const auto at = [&](int r, int c) { return row[5 * r + c]; };
    const Vec3d down(at(0, 0), at(1, 0), at(2, 0)), right(at(0, 1), at(1, 1), at(2, 1)),
        back(at(0, 2), at(1, 2), at(2, 2)), centre(at(0, 3), at(1, 3), at(2, 3));
    const double hFull = at(0, 4), wFull = at(1, 4), focal = at(2, 4);
    if (!(hFull > 0 && wFull > 0 && focal > 0)) throw Error("{}: height, width and focal ({}, {}, {}) must be positive", where, hFull, wFull, focal);
    Mat4d m = Mat4d::Identity();
    m.block<3, 1>(0, 0) = right;
    m.block<3, 1>(0, 1) = -down;
    m.block<3, 1>(0, 2) = back;
    m.block<3, 1>(0, 3) = centre;
    Frame f;
    f.filePath = (fs::path(sub) / images[size_t(i)].filename()).generic_string();
    f.name = images[size_t(i)].stem().string();
    f.imagePath = images[size_t(i)].string();
    const ImageInfo info = ReadImageInfo(f.imagePath);
    Camera& c = f.camera;
    c.model = CameraModel::Pinhole;
    c.width = info.width, c.height = info.height;
    const double scale = double(info.width) / wFull;
    if (std::abs(double(info.height) / hFull - scale) > 0.01 * scale)
      throw Error("{}: the image is {}x{}, which is not the {}x{} of the poses scaled alike", where, info.width, info.height,
                  wFull, hFull);
    c.fx = c.fy = focal * scale;
    c.cx = 0.5 * info.width, c.cy = 0.5 * info.height;
    c.worldFromCamera = RigidPose(m, where);
    c.Validate(where);
    if (masks) {
      const fs::path mp = dir / maskSub / (f.name + ".png");
      if (!fs::exists(mp)) throw Error("{}: {}/ has no mask {}.png for this image", where, maskSub, f.name);
      f.maskPath = mp.string();
    }
    d.frames.push_back(std::move(f));
  }
  // The LLFF rule: every holdoutEvery-th image (from the first) is a test view.
  HoldOutEvery(d, options.holdoutEvery < 0 ? 8 : options.holdoutEvery);
  d.depthType = DepthType::Planar;
  return d;
}

}  // namespace smoe::io_detail
