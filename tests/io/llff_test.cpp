// LLFF folders (src/io/llff.cpp): a fixture written here from a known rig, read back camera for
// camera; the .npy reader; the split rule; --downscale; and the errors.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>

#include "smoe/capture/rig.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/io/dataset.h"
#include "smoe/io/image.h"
#include "test_util.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;
using test::ErrorOf;

// A .npy file (format 1.0) of a C-order float64 array.
std::string Npy(const std::vector<double>& values, const std::string& shape, const std::string& descr = "'<f8'") {
  std::string header = "{'descr': " + descr + ", 'fortran_order': False, 'shape': " + shape + ", }";
  while ((10 + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::string out("\x93NUMPY\x01\x00", 8);
  out += char(header.size() & 255);
  out += char(header.size() >> 8);
  out += header;
  if (descr == "'<f4'") {
    for (double v : values) {
      const float f = float(v);
      out.append(reinterpret_cast<const char*>(&f), 4);
    }
  } else {
    out.append(reinterpret_cast<const char*>(values.data()), values.size() * 8);
  }
  return out;
}

struct Fixture {
  std::string dir;
  std::vector<Camera> cameras;  // as the images_2 folder holds them
};

// An inward rig of n cameras at 40x30, written as an LLFF folder whose poses describe
// 80x60 images (hwf of the full resolution) with images_2/ and masks_2/ at 40x30.
Fixture MakeLlff(int n, bool masks = true, bool fullImages = false) {
  RigParams rig;
  rig.type = RigType::Sphere;
  rig.count = n;
  rig.inward = true;
  rig.radius = 2.0;
  rig.width = 40, rig.height_px = 30;
  const Dataset r = MakeRig(rig);
  Fixture f;
  f.dir = test::TempDir() + "/llff";
  fs::create_directories(f.dir + "/images_2");
  if (masks) fs::create_directories(f.dir + "/masks_2");
  if (fullImages) fs::create_directories(f.dir + "/images");
  std::vector<double> rows;
  for (int i = 0; i < n; ++i) {
    Camera c = r.frames[size_t(i)].camera;
    c.cx = 20, c.cy = 15;  // LLFF: the principal point is the image centre
    f.cameras.push_back(c);
    const Mat4d& m = c.worldFromCamera;
    // [R | t | hwf] with R's columns (down, right, backwards) = (-Y, X, Z) of the OpenGL camera.
    const Vec3d right = m.block<3, 1>(0, 0), up = m.block<3, 1>(0, 1), back = m.block<3, 1>(0, 2), t = m.block<3, 1>(0, 3);
    const double hwf[3] = {60, 80, 2 * c.fx};
    for (int row = 0; row < 3; ++row) {
      rows.push_back(-up[row]);
      rows.push_back(right[row]);
      rows.push_back(back[row]);
      rows.push_back(t[row]);
      rows.push_back(hwf[row]);
    }
    rows.push_back(0.5), rows.push_back(4.0);
    const std::string name = fmt::format("IMG_{:03d}", i);
    WritePng8(f.dir + "/images_2/" + name + ".png", 40, 30, 3, std::vector<uint8_t>(40 * 30 * 3, uint8_t(10 * i)));
    if (fullImages) WritePng8(f.dir + "/images/" + name + ".png", 80, 60, 3, std::vector<uint8_t>(80 * 60 * 3, 7));
    if (masks) WritePng8(f.dir + "/masks_2/" + name + ".png", 40, 30, 1, std::vector<uint8_t>(40 * 30, 255));
  }
  WriteFileAtomically(f.dir + "/poses_bounds.npy", Npy(rows, fmt::format("({}, 17)", n)));
  return f;
}

TEST(Llff, ReadsTheCamerasOfAKnownRig) {
  const Fixture fx = MakeLlff(17);
  for (const std::string& path : {fx.dir, fx.dir + "/poses_bounds.npy"}) {
    const Dataset d = ReadDataset(path);
    EXPECT_EQ(d.format, DatasetFormat::Llff);
    ASSERT_EQ(d.frames.size(), 17u);
    for (size_t i = 0; i < d.frames.size(); ++i) {
      const Camera& got = d.frames[i].camera;
      const Camera& want = fx.cameras[i];
      EXPECT_EQ(got.width, 40);
      EXPECT_EQ(got.height, 30);
      EXPECT_NEAR(got.fx, want.fx, 1e-9);  // the full-resolution focal / 2
      EXPECT_NEAR(got.cx, 20, 1e-12);
      EXPECT_NEAR(got.cy, 15, 1e-12);
      EXPECT_LT((got.worldFromCamera - want.worldFromCamera).cwiseAbs().maxCoeff(), 1e-9) << "frame " << i;
      EXPECT_EQ(d.frames[i].name, fmt::format("IMG_{:03d}", i));
      EXPECT_EQ(d.frames[i].filePath, fmt::format("images_2/IMG_{:03d}.png", i));
      EXPECT_EQ(fs::path(d.frames[i].maskPath).filename().string(), fmt::format("IMG_{:03d}.png", i));
    }
    // NeRF's and 3DGS's rule: every 8th image, from the first, is a test view.
    EXPECT_EQ(d.Split("test"), (std::vector<int>{0, 8, 16}));
    EXPECT_EQ(d.Split("val"), (std::vector<int>{0, 8, 16}));
    EXPECT_EQ(d.Split("train").size(), 14u);
  }
  DatasetOptions o;
  o.holdoutEvery = 5;
  EXPECT_EQ(ReadDataset(fx.dir, true, o).Split("test"), (std::vector<int>{0, 5, 10, 15}));
  o.holdoutEvery = 0;
  EXPECT_TRUE(ReadDataset(fx.dir, true, o).Split("test").empty());
  // The masks are the evaluation's foreground (255 = object).
  const FrameImages img = LoadFrame(ReadDataset(fx.dir), 3, false, false, true);
  ASSERT_EQ(img.mask.size(), 40u * 30u);
  EXPECT_EQ(img.mask[0], 1);
}

TEST(Llff, DownscaleChoosesTheFolder) {
  const Fixture fx = MakeLlff(3, /*masks=*/false, /*fullImages=*/true);
  // images/ is preferred; its focal is the full resolution's.
  Dataset d = ReadDataset(fx.dir);
  EXPECT_EQ(d.frames[0].camera.width, 80);
  EXPECT_NEAR(d.frames[0].camera.fx, 2 * fx.cameras[0].fx, 1e-9);
  EXPECT_TRUE(d.frames[0].maskPath.empty());
  DatasetOptions o;
  o.downscale = 2;
  d = ReadDataset(fx.dir, true, o);
  EXPECT_EQ(d.frames[0].camera.width, 40);
  EXPECT_NEAR(d.frames[0].camera.fx, fx.cameras[0].fx, 1e-9);
  o.downscale = 4;
  EXPECT_NE(ErrorOf([&] { ReadDataset(fx.dir, true, o); }).find("no images_4/ folder for --downscale 4"), std::string::npos);
}

TEST(Llff, FloatNpyAndVersion2HeadersRead) {
  const Fixture fx = MakeLlff(3);
  // The same poses as float32 in a version 2.0 header (uint32 length).
  const std::string v1 = ReadFile(fx.dir + "/poses_bounds.npy");
  std::vector<double> values(3 * 17);
  std::memcpy(values.data(), v1.data() + v1.size() - values.size() * 8, values.size() * 8);
  std::string f4 = Npy(values, "(3, 17)", "'<f4'");
  std::string v2 = f4.substr(0, 6) + std::string("\x02\x00", 2);
  const uint32_t len = uint32_t(static_cast<unsigned char>(f4[8]) | (static_cast<unsigned char>(f4[9]) << 8));
  v2.append(reinterpret_cast<const char*>(&len), 4);
  v2 += f4.substr(10);
  WriteFileAtomically(fx.dir + "/poses_bounds.npy", v2);
  const Dataset d = ReadDataset(fx.dir);
  EXPECT_LT((d.frames[2].camera.worldFromCamera - fx.cameras[2].worldFromCamera).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(Llff, MalformedInputFailsNamingTheFile) {
  const Fixture fx = MakeLlff(4);
  const std::string npy = fx.dir + "/poses_bounds.npy";
  const std::string good = ReadFile(npy);
  const auto error = [&](const std::string& bytes) {
    WriteFileAtomically(npy, bytes);
    return ErrorOf([&] { ReadDataset(fx.dir); });
  };
  EXPECT_NE(error(good.substr(0, good.size() - 8)).find("poses_bounds.npy: .npy data is"), std::string::npos);
  EXPECT_NE(error("not a numpy file").find("not a .npy file"), std::string::npos);
  EXPECT_NE(error(Npy(std::vector<double>(4 * 15, 0.0), "(4, 15)")).find("is not (N, 17)"), std::string::npos);
  EXPECT_NE(error(Npy(std::vector<double>(4 * 17, 0.0), "(4, 17)", "'>f8'")).find("not little-endian"), std::string::npos);
  EXPECT_NE(error(Npy(std::vector<double>(3 * 17, 0.0), "(3, 17)")).find("3 poses but 4 images"), std::string::npos);
  std::string nan = good;
  const double q = std::nan("");
  std::memcpy(&nan[nan.size() - 17 * 8 + 3 * 8], &q, 8);
  EXPECT_NE(error(nan).find("row 3 ('IMG_003.png'): value 3 is not finite"), std::string::npos);
  WriteFileAtomically(npy, good);
  fs::remove(fx.dir + "/masks_2/IMG_002.png");
  EXPECT_NE(ErrorOf([&] { ReadDataset(fx.dir); }).find("masks_2/ has no mask IMG_002.png"), std::string::npos);
}

// --holdout-every makes a test split for a transforms.json without one.
TEST(Llff, HoldoutEveryAppliesToSetsWithoutASplit) {
  RigParams rig;
  rig.type = RigType::Sphere;
  rig.count = 10;
  rig.inward = true;
  rig.width = rig.height_px = 8;
  Dataset r = MakeRig(rig);
  r.trainFiles.clear(), r.valFiles.clear(), r.testFiles.clear();
  const std::string path = test::TempDir() + "/rig.json";
  WriteTransforms(r, path);
  EXPECT_TRUE(ReadDataset(path, false).Split("test").empty());
  DatasetOptions o;
  o.holdoutEvery = 4;
  const Dataset d = ReadDataset(path, false, o);
  EXPECT_EQ(d.Split("test"), (std::vector<int>{0, 4, 8}));
  EXPECT_EQ(d.Split("train").size(), 7u);
  o.holdoutEvery = 1;
  EXPECT_NE(ErrorOf([&] { ReadDataset(path, false, o); }).find("--holdout-every 1"), std::string::npos);
  // A test split that is the training views themselves (the add-on's folders) is no split.
  for (const Frame& f : r.frames) r.trainFiles.push_back(f.filePath);
  r.valFiles = r.testFiles = r.trainFiles;
  WriteTransforms(r, path);
  EXPECT_EQ(ReadDataset(path, false).Split("test").size(), 10u);
  o.holdoutEvery = 3;
  const Dataset e = ReadDataset(path, false, o);
  EXPECT_EQ(e.Split("test"), (std::vector<int>{0, 3, 6, 9}));
  EXPECT_EQ(e.Split("train"), (std::vector<int>{1, 2, 4, 5, 7, 8}));
  // --downscale needs images_N/ folders, which only LLFF has.
  o = DatasetOptions();
  o.downscale = 2;
  EXPECT_NE(ErrorOf([&] { ReadDataset(path, false, o); }).find("--downscale 2 is read from images_N/ folders of LLFF and COLMAP sets only"),
            std::string::npos);
}

}  // namespace
}  // namespace smoe
