// COLMAP sparse models (src/io/colmap.cpp): a fixture written here in COLMAP's text and binary
// forms, from world-to-camera poses and a 3-D point whose pixel is computed the way COLMAP
// defines it (X_cam = R(q) X + t, u = fx X_cam.x / X_cam.z + cx); smoe's camera must project
// the point to the same pixel. Also the split rule, --downscale, the fisheye model and errors.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/io/dataset.h"
#include "smoe/io/image.h"
#include "test_util.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;
using test::ErrorOf;

struct View {
  std::string name;
  Eigen::Quaterniond q;
  Vec3d t;
  int camera;
};
struct Cam {
  int id;
  std::string model;
  int modelId;
  int width, height;
  std::vector<double> params;
};

const std::vector<Cam>& Cameras() {
  static const std::vector<Cam> c = {{1, "PINHOLE", 1, 16, 12, {14.0, 15.0, 8.2, 5.9}},
                                     {2, "SIMPLE_PINHOLE", 0, 16, 12, {13.0, 7.5, 6.5}}};
  return c;
}
std::vector<View> Views() {
  std::vector<View> v;
  for (int i = 0; i < 10; ++i) {
    const Eigen::Quaterniond q = Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * i, Vec3d(0.2, 1, 0.1).normalized())) *
                                 Eigen::Quaterniond(Eigen::AngleAxisd(0.05 * i, Vec3d::UnitX()));
    // Listed out of name order (COLMAP lists by id), with the camera alternating.
    v.push_back({fmt::format("img_{:02d}.png", 9 - i), q, Vec3d(0.1 * i, -0.05 * i, 4.0 + 0.1 * i), 1 + i % 2});
  }
  return v;
}

// COLMAP's pixel of world point x in a view (OpenCV camera axes, pinhole).
Vec2d ColmapPixel(const View& v, const Cam& c, const Vec3d& x) {
  const Vec3d xc = v.q.toRotationMatrix() * x + v.t;
  const double fx = c.params[0], fy = c.model == "PINHOLE" ? c.params[1] : c.params[0];
  const double cx = c.model == "PINHOLE" ? c.params[2] : c.params[1], cy = c.model == "PINHOLE" ? c.params[3] : c.params[2];
  return Vec2d(fx * xc.x() / xc.z() + cx, fy * xc.y() / xc.z() + cy);
}

void WriteText(const std::string& dir, const std::vector<Cam>& cams, const std::vector<View>& views) {
  fs::create_directories(dir + "/sparse/0");
  std::ofstream c(dir + "/sparse/0/cameras.txt");
  c << "# Camera list with one line of data per camera:\n";
  for (const Cam& k : cams) {
    c << k.id << " " << k.model << " " << k.width << " " << k.height;
    for (double p : k.params) c << " " << fmt::format("{:.17g}", p);
    c << "\n";
  }
  std::ofstream im(dir + "/sparse/0/images.txt");
  im << "# Image list with two lines of data per image:\n";
  int id = 1;
  for (const View& v : views) {
    im << fmt::format("{} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {} {}\n", id++, v.q.w(), v.q.x(), v.q.y(),
                      v.q.z(), v.t.x(), v.t.y(), v.t.z(), v.camera, v.name);
    im << "1.5 2.5 -1\n";
  }
  std::ofstream p(dir + "/sparse/0/points3D.txt");
  p << "1 0.1 0.2 0.3 255 0 0 0.5 1 0\n2 -0.1 0 0.05 0 255 0 0.5\n";
}

template <typename T>
void Put(std::string& out, T v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof(T));
}

void WriteBinary(const std::string& dir, const std::vector<Cam>& cams, const std::vector<View>& views) {
  fs::create_directories(dir + "/sparse/0");
  std::string c;
  Put<uint64_t>(c, cams.size());
  for (const Cam& k : cams) {
    Put<int32_t>(c, k.id), Put<int32_t>(c, k.modelId), Put<uint64_t>(c, k.width), Put<uint64_t>(c, k.height);
    for (double p : k.params) Put<double>(c, p);
  }
  WriteFileAtomically(dir + "/sparse/0/cameras.bin", c);
  std::string im;
  Put<uint64_t>(im, views.size());
  int id = 1;
  for (const View& v : views) {
    Put<int32_t>(im, id++);
    for (double x : {v.q.w(), v.q.x(), v.q.y(), v.q.z(), v.t.x(), v.t.y(), v.t.z()}) Put<double>(im, x);
    Put<int32_t>(im, v.camera);
    im += v.name;
    im += '\0';
    Put<uint64_t>(im, 1);
    Put<double>(im, 1.5), Put<double>(im, 2.5), Put<int64_t>(im, -1);
  }
  WriteFileAtomically(dir + "/sparse/0/images.bin", im);
  std::string p;
  Put<uint64_t>(p, 1);
  Put<uint64_t>(p, 7);
  Put<double>(p, 0.1), Put<double>(p, 0.2), Put<double>(p, 0.3);
  p += std::string("\xff\x00\x00", 3);
  Put<double>(p, 0.5);
  Put<uint64_t>(p, 1);
  Put<int32_t>(p, 1), Put<int32_t>(p, 0);
  WriteFileAtomically(dir + "/sparse/0/points3D.bin", p);
}

void WriteImages(const std::string& dir, const std::string& sub, const std::vector<View>& views, int w, int h) {
  fs::create_directories(dir + "/" + sub);
  for (const View& v : views) WritePng8(dir + "/" + sub + "/" + v.name, w, h, 3, std::vector<uint8_t>(size_t(w) * h * 3, 90));
}

TEST(Colmap, TextAndBinaryModelsProjectAsColmapDoes) {
  const std::vector<View> views = Views();
  const Vec3d point(0.15, -0.1, 0.2);
  for (bool binary : {false, true}) {
    const std::string dir = test::TempDir() + (binary ? "/bin" : "/txt");
    (binary ? WriteBinary : WriteText)(dir, Cameras(), views);
    WriteImages(dir, "images", views, 16, 12);
    const Dataset d = ReadDataset(dir);
    EXPECT_EQ(d.format, DatasetFormat::Colmap);
    ASSERT_EQ(d.frames.size(), views.size());
    for (size_t i = 0; i < d.frames.size(); ++i) {
      const Frame& f = d.frames[i];
      EXPECT_EQ(f.filePath, fmt::format("images/img_{:02d}.png", i)) << "name order";
      const View& v = views[9 - i];
      const Cam& c = Cameras()[size_t(v.camera - 1)];
      const auto px = Project(f.camera, point);
      ASSERT_TRUE(px.has_value()) << f.filePath;
      const Vec2d want = ColmapPixel(v, c, point);
      EXPECT_NEAR(px->x(), want.x(), 1e-9) << f.filePath << (binary ? " (binary)" : " (text)");
      EXPECT_NEAR(px->y(), want.y(), 1e-9) << f.filePath;
      // The centre: -R^T t.
      EXPECT_LT((f.camera.Center() + v.q.toRotationMatrix().transpose() * v.t).norm(), 1e-9);
    }
    // 3DGS's split: every 8th image in name order is held out (val = test).
    EXPECT_EQ(d.testFiles, (std::vector<std::string>{"images/img_00.png", "images/img_08.png"}));
    EXPECT_EQ(d.trainFiles.size(), 8u);
    EXPECT_EQ(d.sparsePoints.size(), binary ? 1u : 2u);
    EXPECT_NEAR(d.sparsePoints[0].z(), 0.3f, 1e-6f);
  }
}

TEST(Colmap, DownscaleReadsImagesNAndScalesTheIntrinsics) {
  const std::vector<View> views = Views();
  const std::string dir = test::TempDir();
  WriteText(dir, Cameras(), views);
  WriteImages(dir, "images", views, 16, 12);
  WriteImages(dir, "images_2", views, 8, 6);
  DatasetOptions o;
  o.downscale = 2;
  const Dataset d = ReadDataset(dir, true, o);
  const Vec3d point(0.15, -0.1, 0.2);
  const Frame& f = d.frames[3];
  EXPECT_EQ(f.filePath, "images_2/img_03.png");
  EXPECT_EQ(f.camera.width, 8);
  const Vec2d want = ColmapPixel(views[6], Cameras()[size_t(views[6].camera - 1)], point) / 2.0;
  const auto px = Project(f.camera, point);
  ASSERT_TRUE(px.has_value());
  EXPECT_NEAR(px->x(), want.x(), 1e-9);
  EXPECT_NEAR(px->y(), want.y(), 1e-9);
}

TEST(Colmap, FisheyeIsEquidistantWithItsDistortion) {
  std::vector<View> views = Views();
  views.resize(2);
  for (View& v : views) v.camera = 1;
  const std::string dir = test::TempDir();
  WriteText(dir, {{1, "OPENCV_FISHEYE", 5, 16, 12, {6.0, 6.0, 8.0, 6.0, 0.05, -0.01, 0.002, 0.0}}}, views);
  WriteImages(dir, "images", views, 16, 12);
  const Dataset d = ReadDataset(dir);
  EXPECT_EQ(d.frames[0].camera.model, CameraModel::Equidistant);
  EXPECT_DOUBLE_EQ(d.frames[0].camera.k[0], 0.05);
  EXPECT_DOUBLE_EQ(d.frames[0].camera.k[2], 0.002);
}

// OPENCV, RADIAL and SIMPLE_RADIAL: rays are cast through the distortion; a point projects where
// COLMAP's OPENCV model puts it (radial k1 k2, tangential p1 p2 of the normalised point).
TEST(Colmap, DistortedModelsProjectAsColmapDoes) {
  std::vector<View> views = Views();
  const std::vector<Cam> cams = {{1, "OPENCV", 4, 16, 12, {14.0, 15.0, 8.2, 5.9, -0.12, 0.03, 0.001, -0.002}},
                                 {2, "RADIAL", 3, 16, 12, {13.0, 7.5, 6.5, 0.05, -0.01}}};
  const std::string dir = test::TempDir();
  WriteBinary(dir, cams, views);
  WriteImages(dir, "images", views, 16, 12);
  const Dataset d = ReadDataset(dir);
  const Vec3d point(0.15, -0.1, 0.2);
  for (size_t i = 0; i < d.frames.size(); ++i) {
    const View& v = views[9 - i];
    const Cam& c = cams[size_t(v.camera - 1)];
    EXPECT_EQ(d.frames[i].camera.model, CameraModel::OpenCv);
    const Vec3d xc = v.q.toRotationMatrix() * point + v.t;
    const double x = xc.x() / xc.z(), y = xc.y() / xc.z(), r2 = x * x + y * y;
    const bool opencv = c.model == "OPENCV";
    const double k1 = c.params[opencv ? 4 : 3], k2 = c.params[opencv ? 5 : 4];
    const double p1 = opencv ? c.params[6] : 0, p2 = opencv ? c.params[7] : 0;
    const double radial = 1 + k1 * r2 + k2 * r2 * r2;
    const double xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x), yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
    const double fx = c.params[0], fy = opencv ? c.params[1] : c.params[0];
    const double cx = c.params[opencv ? 2 : 1], cy = c.params[opencv ? 3 : 2];
    const auto px = Project(d.frames[i].camera, point);
    ASSERT_TRUE(px.has_value());
    EXPECT_NEAR(px->x(), fx * xd + cx, 1e-9);
    EXPECT_NEAR(px->y(), fy * yd + cy, 1e-9);
  }
}

TEST(Colmap, BadModelsNameTheFileAndElement) {
  std::vector<View> views = Views();
  const std::string base = test::TempDir();
  int n = 0;
  const auto folder = [&](const std::vector<Cam>& cams, bool binary) {
    const std::string dir = base + "/" + std::to_string(n++);
    (binary ? WriteBinary : WriteText)(dir, cams, views);
    WriteImages(dir, "images", views, 16, 12);
    return dir;
  };
  EXPECT_NE(ErrorOf([&] { ReadDataset(folder({{1, "OPENCV", 4, 16, 12, {14, 15, 8, 6, -3.0, 0, 0, 0}}, {2, "PINHOLE", 1, 16, 12, {14, 14, 8, 6}}}, false)); })
                .find("cannot be inverted"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadDataset(folder({{1, "FOV", 7, 16, 12, {14, 8, 6, 0.1, 0}}, {2, "PINHOLE", 1, 16, 12, {1, 1, 8, 6}}}, false)); })
                .find("camera model FOV is not supported"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadDataset(folder({{1, "PINHOLE", 1, 16, 12, {14, 8, 6}}}, false)); }).find("PINHOLE takes 4 parameters, not 3"),
            std::string::npos);
  // A view whose camera is missing.
  EXPECT_NE(ErrorOf([&] { ReadDataset(folder({Cameras()[0]}, false)); }).find("camera 2 is not in"), std::string::npos);
  // Truncated binary files name the file and byte (the last image's points no longer fit).
  const std::string dir = folder(Cameras(), true);
  const std::string bytes = ReadFile(dir + "/sparse/0/images.bin");
  WriteFileAtomically(dir + "/sparse/0/images.bin", bytes.substr(0, bytes.size() - 5));
  const std::string e = ErrorOf([&] { ReadDataset(dir); });
  EXPECT_TRUE(e.find("images.bin: truncated at byte") != std::string::npos ||
              e.find("images.bin: 2-D point count 1 at byte") != std::string::npos)
      << e;
  // A count beyond the file is refused before any allocation.
  std::string huge = ReadFile(dir + "/sparse/0/cameras.bin");
  const uint64_t lots = uint64_t(1) << 60;
  std::memcpy(huge.data(), &lots, 8);
  WriteFileAtomically(dir + "/sparse/0/cameras.bin", huge);
  EXPECT_NE(ErrorOf([&] { ReadDataset(dir); }).find("exceeds what the file holds"), std::string::npos);
  // A quaternion that is not unit.
  views[0].q.coeffs() *= 2;
  EXPECT_NE(ErrorOf([&] { ReadDataset(folder(Cameras(), false)); }).find("not a unit quaternion"), std::string::npos);
}

}  // namespace
}  // namespace smoe
