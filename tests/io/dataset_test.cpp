#include "smoe/io/dataset.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "smoe/core/camera.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/io/image.h"
#include "test_util.h"

namespace smoe {
namespace {
using test::ErrorOf;
namespace fs = std::filesystem;
using nlohmann::json;

#define EXPECT_CONTAINS(text, part) \
  EXPECT_NE(std::string(text).find(part), std::string::npos) << "'" << (text) << "' lacks '" << (part) << "'"

void WriteJson(const std::string& path, const json& j) { std::ofstream(path) << j.dump(2); }

json MatrixJson(const Mat4d& m) {
  json rows = json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return rows;
}

void ExpectSameCamera(const Camera& a, const Camera& b, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(a.model, b.model);
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_NEAR(a.fx, b.fx, 1e-9);
  EXPECT_NEAR(a.fy, b.fy, 1e-9);
  EXPECT_NEAR(a.cx, b.cx, 1e-9);
  EXPECT_NEAR(a.cy, b.cy, 1e-9);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(a.k[size_t(i)], b.k[size_t(i)], 1e-9);
  for (int i = 0; i < 2; ++i) EXPECT_NEAR(a.p[size_t(i)], b.p[size_t(i)], 1e-12);
  EXPECT_NEAR(a.fisheyeFov, b.fisheyeFov, 1e-9);
  EXPECT_LT((a.worldFromCamera - b.worldFromCamera).cwiseAbs().maxCoeff(), 1e-9);
}

// A small data set built in code: cameras on a circle looking at the origin.
Dataset MakeDataset(CameraModel model, const std::string& root) {
  Dataset d;
  d.root = root;
  const int n = 4;
  for (int i = 0; i < n; ++i) {
    Frame f;
    f.filePath = fmt::format("images/{:04d}.png", i);
    f.name = fmt::format("{:04d}", i);
    const double a = 2 * kPi * i / n + 0.3;
    f.camera = LookAtCamera(Vec3d(2 * std::cos(a), 0.5 + 0.1 * i, 2 * std::sin(a)), Vec3d(0.1, 0.2, -0.1),
                            Vec3d(0, 1, 0), 0.8, 8, 6);
    f.camera.model = model;
    f.camera.cx = 4.25;
    f.camera.fy = f.camera.fx * 1.01;
    if (model == CameraModel::Equidistant) f.camera.k = {{0.02, -0.003, 0.0004, -0.00002}};
    if (model == CameraModel::OpenCv) f.camera.k = {{-0.05, 0.01, -0.001, 0}}, f.camera.p = {{0.0005, -0.0003}};
    if (IsFisheye(model)) f.camera.fisheyeFov = model == CameraModel::Equidistant ? 3.0 : 2.5;
    f.imagePath = (fs::path(root) / f.filePath).string();
    f.depthPath = (fs::path(root) / fmt::format("depth/{:04d}.exr", i)).string();
    f.objectIdPath = (fs::path(root) / fmt::format("ids/{:04d}.png", i)).string();
    if (i == 1) f.maskPath = (fs::path(root) / "masks/0001.png").string();
    d.frames.push_back(f);
  }
  d.trainFiles = {d.frames[0].filePath, d.frames[2].filePath, d.frames[3].filePath};
  d.testFiles = {d.frames[1].filePath};
  d.valFiles = d.testFiles;
  d.background = Vec3f(0.25f, 0.5f, 1.0f);
  d.depthType = !IsFisheye(model) ? DepthType::Planar : DepthType::Euclidean;
  d.depthUnit = 0.5;
  d.depthUnitGiven = true;
  d.objects = {"Duck/node2", "floor"};
  d.scene = "scenes/duck.glb";
  d.rig = json{{"type", "sphere"}, {"count", 4}, {"radius", 2.0}};
  return d;
}

void ExpectRoundTrip(const Dataset& d, const Dataset& r) {
  ASSERT_EQ(r.frames.size(), d.frames.size());
  EXPECT_EQ(r.format, DatasetFormat::Transforms);
  for (size_t i = 0; i < d.frames.size(); ++i) {
    EXPECT_EQ(r.frames[i].filePath, d.frames[i].filePath);
    EXPECT_EQ(r.frames[i].name, d.frames[i].name);
    EXPECT_EQ(fs::path(r.frames[i].imagePath), fs::path(d.frames[i].imagePath).lexically_normal());
    EXPECT_EQ(fs::path(r.frames[i].depthPath), fs::path(d.frames[i].depthPath).lexically_normal());
    EXPECT_EQ(fs::path(r.frames[i].maskPath), fs::path(d.frames[i].maskPath).lexically_normal());
    EXPECT_EQ(fs::path(r.frames[i].objectIdPath), fs::path(d.frames[i].objectIdPath).lexically_normal());
    ExpectSameCamera(r.frames[i].camera, d.frames[i].camera, "frame " + std::to_string(i));
  }
  EXPECT_EQ(r.trainFiles, d.trainFiles);
  EXPECT_EQ(r.valFiles, d.valFiles);
  EXPECT_EQ(r.testFiles, d.testFiles);
  ASSERT_EQ(r.background.has_value(), d.background.has_value());
  if (d.background) {
    EXPECT_EQ(*r.background, *d.background);
  }
  EXPECT_EQ(r.depthType, d.depthType);
  EXPECT_EQ(r.depthUnitGiven, d.depthUnitGiven);
  EXPECT_EQ(r.depthUnit, d.depthUnit);
  EXPECT_EQ(r.objects, d.objects);
  EXPECT_EQ(r.scene, d.scene);
  EXPECT_EQ(r.rig, d.rig);
}

TEST(Dataset, TransformsRoundTripPinhole) {
  const std::string dir = test::TempDir();
  const Dataset d = MakeDataset(CameraModel::Pinhole, dir);
  WriteTransforms(d, dir + "/transforms.json");
  const Dataset r = ReadDataset(dir, /*requireImages=*/false);
  ExpectRoundTrip(d, r);
  EXPECT_EQ(r.Split("train"), (std::vector<int>{0, 2, 3}));
  EXPECT_EQ(r.Split("test"), (std::vector<int>{1}));
  EXPECT_EQ(r.Split("val"), (std::vector<int>{1}));
  EXPECT_EQ(r.Split("all").size(), 4u);
  EXPECT_CONTAINS(ErrorOf([&] { r.Split("training"); }), "training");

  // The file holds relative paths, 4x4 matrices and all three split lists.
  const json j = json::parse(ReadFile(dir + "/transforms.json"));
  EXPECT_EQ(j["frames"][0]["depth_file_path"], "depth/0000.exr");
  EXPECT_EQ(j["frames"][0]["object_id_file_path"], "ids/0000.png");
  EXPECT_EQ(j["frames"][1]["mask_path"], "masks/0001.png");
  EXPECT_EQ(j["frames"][0]["transform_matrix"].size(), 4u);
  EXPECT_EQ(j["frames"][0]["transform_matrix"][3].size(), 4u);
  EXPECT_TRUE(j.contains("val_filenames"));
  EXPECT_EQ(j["camera_model"], "PINHOLE");

  // Reading the file itself gives the same.
  ExpectRoundTrip(d, ReadDataset(dir + "/transforms.json", false));
  // No temporary file is left beside it.
  int nFiles = 0;
  for (const auto& e : fs::directory_iterator(dir)) nFiles += e.is_regular_file();
  EXPECT_EQ(nFiles, 1);
}

// OPENCV with non-zero distortion (nerfstudio's k1 k2 k3 p1 p2) is read as CameraModel::OpenCv
// and written back as OPENCV with the same coefficients.
TEST(Dataset, OpenCvDistortionIsReadAndWritten) {
  const std::string dir = test::TempDir();
  const Dataset d = MakeDataset(CameraModel::OpenCv, dir);
  WriteTransforms(d, dir + "/transforms.json");
  const Dataset r = ReadDataset(dir, false);
  ExpectRoundTrip(d, r);
  EXPECT_EQ(r.frames[0].camera.model, CameraModel::OpenCv);
  const json j = json::parse(ReadFile(dir + "/transforms.json"));
  EXPECT_EQ(j["camera_model"], "OPENCV");
  EXPECT_DOUBLE_EQ(j["p1"].get<double>(), 0.0005);
  EXPECT_EQ(j["depth_type"], "planar");
}

TEST(Dataset, TransformsRoundTripFisheye) {
  for (CameraModel model : {CameraModel::Equidistant, CameraModel::Equisolid}) {
    const std::string dir = test::TempDir();
    const Dataset d = MakeDataset(model, dir);
    WriteTransforms(d, dir + "/transforms.json");
    const Dataset r = ReadDataset(dir, false);
    ExpectRoundTrip(d, r);
    const json j = json::parse(ReadFile(dir + "/transforms.json"));
    EXPECT_EQ(j["camera_model"], "OPENCV_FISHEYE");  // what nerfstudio reads, for both
    EXPECT_EQ(j.contains("smoe_camera_model"), model == CameraModel::Equisolid);
    EXPECT_EQ(j["depth_type"], "euclidean");
    if (model != CameraModel::Equisolid) continue;
    EXPECT_EQ(j["smoe_camera_model"], "FISHEYE_EQUISOLID");
    // nerfstudio's reading, OPENCV_FISHEYE with the written k1..k4, projects as the equisolid
    // camera does, to a millionth of a pixel out to 90 degrees off axis.
    Camera eq = d.frames[0].camera;
    eq.fisheyeFov = kPi;  // the whole hemisphere
    Camera kb = eq;
    kb.model = CameraModel::Equidistant;
    for (int i = 0; i < 4; ++i) kb.k[size_t(i)] = j[fmt::format("k{}", i + 1)].get<double>();
    for (double theta = 0.05; theta < kPi / 2 + 1e-9; theta += kPi / 2 / 30) {
      const Vec3d dir(std::sin(theta) * 0.6, std::sin(theta) * 0.8, -std::cos(theta));
      const auto a = ProjectDirection(eq, dir), b = ProjectDirection(kb, dir);
      ASSERT_TRUE(a && b) << theta;
      EXPECT_LT((*a - *b).norm(), 1e-6) << "theta " << theta;
    }
  }
}

TEST(Dataset, PerFrameIntrinsicsRoundTrip) {
  const std::string dir = test::TempDir();
  Dataset d = MakeDataset(CameraModel::Pinhole, dir);
  d.frames[2].camera = Rescaled(d.frames[2].camera, 16, 12);
  d.frames[3].camera.model = CameraModel::Equisolid;
  d.frames[3].camera.fisheyeFov = 2.0;
  d.depthType = DepthType::Euclidean;
  d.background.reset();
  d.depthUnitGiven = false;
  d.depthUnit = 1;
  d.rig = nullptr;
  d.scene.clear();
  WriteTransforms(d, dir + "/transforms.json");
  ExpectRoundTrip(d, ReadDataset(dir, false));
}

TEST(Dataset, LightfieldInputWritesReadableTransforms) {
  // A lightfield frame is named without folder and extension: the written file_path names its EXR.
  const std::string dir = test::TempDir();
  Dataset d = MakeDataset(CameraModel::Pinhole, dir);
  d.format = DatasetFormat::Lightfield;
  for (size_t i = 0; i < d.frames.size(); ++i) {
    Frame& f = d.frames[i];
    f.filePath = f.name = fmt::format("view_{:04d}f", i);
    f.imagePath = f.depthPath = dir + "/exr/" + f.filePath + ".exr";
    f.maskPath.clear();
    f.objectIdPath.clear();
  }
  d.trainFiles = d.valFiles = d.testFiles = {d.frames[0].filePath, d.frames[1].filePath, d.frames[2].filePath,
                                             d.frames[3].filePath};
  WriteTransforms(d, dir + "/transforms.json");
  const Dataset r = ReadDataset(dir, false);
  ASSERT_EQ(r.frames.size(), 4u);
  EXPECT_EQ(r.frames[2].filePath, "exr/view_0002f.exr");
  EXPECT_EQ(r.frames[2].name, "view_0002f");
  EXPECT_EQ(r.frames[2].imagePath, d.frames[2].imagePath);
  EXPECT_EQ(r.Split("test").size(), 4u);
}

// A transforms.json written by hand, nerfstudio style.
json MinimalTransforms(int nFrames = 2) {
  json j = {{"w", 4}, {"h", 3}, {"fl_x", 5.0}, {"fl_y", 5.0}, {"cx", 2.0}, {"cy", 1.5}, {"camera_model", "OPENCV"},
            {"k1", 0.0}, {"k2", 0.0}, {"p1", 0.0}, {"p2", 0.0}};
  json frames = json::array();
  for (int i = 0; i < nFrames; ++i) {
    Mat4d m = LookAt(Vec3d(i, 1, 3), Vec3d(0, 0, 0), Vec3d(0, 1, 0));
    frames.push_back({{"file_path", fmt::format("images/frame_{:05d}.png", i)}, {"transform_matrix", MatrixJson(m)}});
  }
  j["frames"] = frames;
  return j;
}

std::string ReadError(const std::string& dir, const json& j, bool requireImages = false) {
  WriteJson(dir + "/transforms.json", j);
  return ErrorOf([&] { ReadDataset(dir, requireImages); });
}

TEST(Dataset, NerfstudioDefaults) {
  const std::string dir = test::TempDir();
  WriteJson(dir + "/transforms.json", MinimalTransforms(3));
  const Dataset d = ReadDataset(dir, false);
  ASSERT_EQ(d.frames.size(), 3u);
  EXPECT_EQ(d.frames[1].name, "frame_00001");
  EXPECT_EQ(d.frames[1].camera.model, CameraModel::Pinhole);  // OPENCV with zero distortion
  EXPECT_TRUE(d.frames[1].depthPath.empty());
  // No split lists: everything trains, nothing is held out.
  EXPECT_EQ(d.Split("train").size(), 3u);
  EXPECT_TRUE(d.Split("test").empty());
  EXPECT_TRUE(d.Split("val").empty());
  EXPECT_EQ(d.depthType, DepthType::Planar);
  EXPECT_FALSE(d.depthUnitGiven);
  EXPECT_FALSE(d.background.has_value());
  EXPECT_TRUE(d.rig.is_null());

  // Per-frame intrinsics override the top level; cx, cy default to the centre; split lists
  // match "./"-prefixed names.
  json j = MinimalTransforms(2);
  j.erase("cx");
  j.erase("cy");
  j["frames"][1]["w"] = 8;
  j["frames"][1]["h"] = 6;
  j["frames"][1]["fl_x"] = 10.0;
  j["frames"][1]["fl_y"] = 11.0;
  j["train_filenames"] = {"./images/frame_00000.png"};
  j["val_filenames"] = json::array();
  j["test_filenames"] = {"images/frame_00001.png"};
  WriteJson(dir + "/transforms.json", j);
  const Dataset e = ReadDataset(dir, false);
  EXPECT_EQ(e.frames[0].camera.width, 4);
  EXPECT_DOUBLE_EQ(e.frames[0].camera.cx, 2.0);
  EXPECT_EQ(e.frames[1].camera.width, 8);
  EXPECT_DOUBLE_EQ(e.frames[1].camera.fy, 11.0);
  EXPECT_DOUBLE_EQ(e.frames[1].camera.cy, 3.0);
  EXPECT_EQ(e.Split("train"), std::vector<int>{0});
  EXPECT_EQ(e.Split("test"), std::vector<int>{1});
}

TEST(Dataset, PoseIsOrthonormalised) {
  const std::string dir = test::TempDir();
  json j = MinimalTransforms(1);
  const Mat4d pose = LookAt(Vec3d(1, 2, 3), Vec3d(0, 0, 0), Vec3d(0, 1, 0));
  Mat4d scaled = pose;
  scaled.block<3, 1>(0, 0) *= 2.0;
  scaled.block<3, 1>(0, 1) *= 0.5;
  scaled.block<3, 1>(0, 2) *= 3.0;
  j["frames"][0]["transform_matrix"] = MatrixJson(scaled);
  WriteJson(dir + "/transforms.json", j);
  const Dataset d = ReadDataset(dir, false);
  EXPECT_LT((d.frames[0].camera.worldFromCamera - pose).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Dataset, BadTransformsNameFileAndFrame) {
  const std::string dir = test::TempDir();
  {
    json j = MinimalTransforms();
    Mat4d singular = Mat4d::Identity();
    singular.topLeftCorner<3, 3>().setZero();
    j["frames"][1]["transform_matrix"] = MatrixJson(singular);
    const std::string e = ReadError(dir, j);
    EXPECT_CONTAINS(e, "transforms.json");
    EXPECT_CONTAINS(e, "frame 1");
    EXPECT_CONTAINS(e, "images/frame_00001.png");
    EXPECT_CONTAINS(e, "not invertible");
  }
  {
    json j = MinimalTransforms();
    Mat4d m = Mat4d::Identity();
    m(0, 0) = -1;  // a mirror
    j["frames"][0]["transform_matrix"] = MatrixJson(m);
    EXPECT_CONTAINS(ReadError(dir, j), "frame 0");
  }
  {
    json j = MinimalTransforms();
    j["frames"][0]["transform_matrix"] = {{1, 0, 0}, {0, 1, 0}};
    EXPECT_CONTAINS(ReadError(dir, j), "4x4");
  }
  {
    json j = MinimalTransforms();
    j["camera_model"] = "SIMPLE_RADIAL";
    const std::string e = ReadError(dir, j);
    EXPECT_CONTAINS(e, "transforms.json");
    EXPECT_CONTAINS(e, "SIMPLE_RADIAL");
  }
  {
    // OPENCV has radial k1 k2 k3 only (k1..k3, p1, p2 are read: OpenCvDistortionIsReadAndWritten).
    json j = MinimalTransforms();
    j["k4"] = 0.1;
    const std::string e = ReadError(dir, j);
    EXPECT_CONTAINS(e, "transforms.json");
    EXPECT_CONTAINS(e, "k4");
  }
  {
    json j = MinimalTransforms();
    j["camera_model"] = "OPENCV_FISHEYE";
    j["depth_type"] = "planar";
    EXPECT_CONTAINS(ReadError(dir, j), "planar");
  }
  {
    json j = MinimalTransforms();
    j["frames"][1]["file_path"] = "./images/frame_00000.png";
    EXPECT_CONTAINS(ReadError(dir, j), "duplicate");
  }
  {
    json j = MinimalTransforms();
    j["test_filenames"] = {"images/nope.png"};
    EXPECT_CONTAINS(ReadError(dir, j), "images/nope.png");
  }
  {
    json j = MinimalTransforms();
    j.erase("fl_x");
    j.erase("fl_y");
    EXPECT_CONTAINS(ReadError(dir, j), "fl_x");
  }
  {
    json j = MinimalTransforms();
    j["frames"][0]["fl_x"] = "five";
    const std::string e = ReadError(dir, j);
    EXPECT_CONTAINS(e, "frame 0");
    EXPECT_CONTAINS(e, "fl_x");
  }
  {
    json j = MinimalTransforms();
    j["depth_unit"] = -1;
    EXPECT_CONTAINS(ReadError(dir, j), "depth_unit");
  }
  {
    std::ofstream(dir + "/transforms.json") << "{\"frames\": [ {\"file_path\": ";
    const std::string e = ErrorOf([&] { ReadDataset(dir, false); });
    EXPECT_CONTAINS(e, "transforms.json");
    EXPECT_CONTAINS(e, "malformed");
  }
  {
    // JSON has no infinity: an overflowing number is malformed.
    std::ofstream(dir + "/transforms.json")
        << "{\"w\":4,\"h\":3,\"fl_x\":5,\"frames\":[{\"file_path\":\"a.png\",\"transform_matrix\":"
           "[[1e999,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}]}";
    const std::string e = ErrorOf([&] { ReadDataset(dir, false); });
    EXPECT_CONTAINS(e, "transforms.json");
    EXPECT_CONTAINS(e, "1e999");
  }
  {
    json j = MinimalTransforms();
    Mat4d m = Mat4d::Identity();
    m(3, 0) = 0.5;  // projective, not a pose
    j["frames"][0]["transform_matrix"] = MatrixJson(m);
    EXPECT_CONTAINS(ReadError(dir, j), "last row");
  }
  const std::string empty = test::TempDir();
  EXPECT_CONTAINS(ErrorOf([&] { ReadDataset(empty); }), empty);
  EXPECT_CONTAINS(ErrorOf([&] { ReadDataset(empty + "/missing"); }), "missing");
}

// Writes a data set of 4x3 frames with PNG colour, EXR / PNG depth, IDs and a mask.
struct SmallSet {
  std::string dir;
  json j;
};

SmallSet MakeSmallSet() {
  SmallSet s;
  s.dir = test::TempDir();
  s.j = MinimalTransforms(2);
  s.j["background"] = {0.0, 0.5, 1.0};
  s.j["objects"] = {"a", "b"};
  const int w = 4, h = 3;
  // frame 0: RGBA, PNG16 depth in default millimetres, IDs, mask.
  std::vector<uint8_t> rgba(size_t(w) * h * 4, 255);
  rgba[3] = 0;        // pixel (0,0) transparent
  rgba[4 + 3] = 128;  // pixel (1,0) half
  rgba[4 + 0] = 200;
  WritePng8(s.dir + "/images/frame_00000.png", w, h, 4, rgba);
  std::vector<uint16_t> depthMm(size_t(w) * h, 1500);
  depthMm[2] = 0;
  WritePng16(s.dir + "/depth/frame_00000.png", w, h, 1, depthMm);
  std::vector<uint16_t> ids(size_t(w) * h, 2);
  ids[0] = 0;
  WritePng16(s.dir + "/ids/frame_00000.png", w, h, 1, ids);
  std::vector<uint8_t> mask(size_t(w) * h, 255);
  mask[5] = 0;
  WritePng8(s.dir + "/masks/frame_00000.png", w, h, 1, mask);
  s.j["frames"][0]["depth_file_path"] = "depth/frame_00000.png";
  s.j["frames"][0]["object_id_file_path"] = "ids/frame_00000.png";
  s.j["frames"][0]["mask_path"] = "masks/frame_00000.png";
  // frame 1: linear EXR colour, EXR depth with Blender's background value.
  std::vector<float> lin(size_t(w) * h * 3, 0.5f);
  WriteExr(s.dir + "/images/frame_00001.exr", w, h, {"R", "G", "B"}, lin);
  std::vector<float> z(size_t(w) * h, 2.25f);
  z[7] = 1e10f;
  WriteExr(s.dir + "/depth/frame_00001.exr", w, h, {"Z"}, z);
  s.j["frames"][1]["file_path"] = "images/frame_00001.exr";
  s.j["frames"][1]["depth_file_path"] = "depth/frame_00001.exr";
  WriteJson(s.dir + "/transforms.json", s.j);
  return s;
}

TEST(Dataset, LoadFrameConvertsEverything) {
  const SmallSet s = MakeSmallSet();
  const Dataset d = ReadDataset(s.dir, true);
  const FrameImages f0 = LoadFrame(d, 0);
  ASSERT_EQ(f0.width, 4);
  ASSERT_EQ(f0.rgb.size(), 36u);
  // Transparent pixel = declared background; half alpha blends in display space.
  EXPECT_FLOAT_EQ(f0.rgb[0], 0.0f);
  EXPECT_FLOAT_EQ(f0.rgb[1], 0.5f);
  EXPECT_FLOAT_EQ(f0.rgb[2], 1.0f);
  const float a = 128 / 255.f;
  EXPECT_NEAR(f0.rgb[3], 200 / 255.f * a + 0.0f * (1 - a), 1e-6);
  EXPECT_NEAR(f0.rgb[4], 1.0f * a + 0.5f * (1 - a), 1e-6);
  EXPECT_FLOAT_EQ(f0.rgb[6 * 3 + 1], 1.0f);
  // PNG depth in millimetres (depth_unit default 0.001), 0 stays "no depth".
  ASSERT_EQ(f0.depthMeters.size(), 12u);
  EXPECT_FLOAT_EQ(f0.depthMeters[0], 1.5f);
  EXPECT_EQ(f0.depthMeters[2], 0.f);
  EXPECT_EQ(f0.objectIds[0], 0);
  EXPECT_EQ(f0.objectIds[1], 2);
  EXPECT_EQ(f0.mask[5], 0);
  EXPECT_EQ(f0.mask[4], 1);

  const FrameImages f1 = LoadFrame(d, 1);
  EXPECT_NEAR(f1.rgb[0], LinearToSrgb(0.5f), 1e-6);  // linear EXR to display sRGB
  EXPECT_FLOAT_EQ(f1.depthMeters[0], 2.25f);        // EXR depth in metres
  EXPECT_EQ(f1.depthMeters[7], 0.f);                // 1e10 background
  EXPECT_TRUE(f1.objectIds.empty());
  EXPECT_TRUE(f1.mask.empty());

  const FrameImages colourOnly = LoadFrame(d, 0, false, false, false);
  EXPECT_TRUE(colourOnly.depthMeters.empty());
  EXPECT_TRUE(colourOnly.objectIds.empty());
  EXPECT_TRUE(colourOnly.mask.empty());
  EXPECT_CONTAINS(ErrorOf([&] { LoadFrame(d, 2); }), "frame 2");
}

// LoadFrame's bytes = true (preprocessing): an 8-bit RGB PNG comes as its stored bytes, whose
// ByteToFloat values are exactly the floats LoadFrame gives otherwise; RGBA (composited) and
// 16-bit images still come as floats.
TEST(Dataset, LoadFrameGivesBytesOfAnEightBitRgbImage) {
  const std::string dir = test::TempDir();
  const int w = 4, h = 3;
  std::vector<uint8_t> rgb(size_t(w) * h * 3), rgba(size_t(w) * h * 4, 255);
  std::vector<uint16_t> rgb16(size_t(w) * h * 3);
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = uint8_t(i * 23 + 7);
  for (size_t i = 0; i < rgb16.size(); ++i) rgb16[i] = uint16_t(i * 5003);
  rgba[3] = 100;
  WritePng8(dir + "/images/frame_00000.png", w, h, 3, rgb);
  WritePng8(dir + "/images/frame_00001.png", w, h, 4, rgba);
  WritePng16(dir + "/images/frame_00002.png", w, h, 3, rgb16);
  WriteJson(dir + "/transforms.json", MinimalTransforms(3));
  const Dataset d = ReadDataset(dir, true);
  const FrameImages bytes = LoadFrame(d, 0, false, false, false, true, true);
  const FrameImages floats = LoadFrame(d, 0, false, false, false);
  EXPECT_TRUE(bytes.rgb.empty());
  ASSERT_EQ(bytes.rgb8.size(), rgb.size());
  ASSERT_EQ(floats.rgb.size(), rgb.size());
  for (size_t i = 0; i < rgb.size(); ++i) {
    EXPECT_EQ(bytes.rgb8[i], rgb[i]) << i;
    EXPECT_EQ(ByteToFloat()[bytes.rgb8[i]], floats.rgb[i]) << i;
  }
  for (int f : {1, 2}) {
    const FrameImages a = LoadFrame(d, f, false, false, false, true, true), b = LoadFrame(d, f, false, false, false);
    EXPECT_TRUE(a.rgb8.empty()) << f;
    EXPECT_EQ(a.rgb, b.rgb) << f;
    EXPECT_EQ(a.rgb.size(), size_t(w) * h * 3) << f;
  }
}

TEST(Dataset, DepthUnitApplies) {
  SmallSet s = MakeSmallSet();
  s.j["depth_unit"] = 0.01;
  WriteJson(s.dir + "/transforms.json", s.j);
  const Dataset d = ReadDataset(s.dir);
  EXPECT_FLOAT_EQ(LoadFrame(d, 0).depthMeters[0], 15.f);
  EXPECT_FLOAT_EQ(LoadFrame(d, 1).depthMeters[0], 0.0225f);
}

// A command checks only the files it reads: a broken depth map or ID map stops a full check
// but not one that leaves depth and IDs out (preprocessing with proxy depth).
TEST(Dataset, FileChecksCoverOnlyTheChosenKinds) {
  SmallSet s = MakeSmallSet();
  fs::remove(s.dir + "/depth/frame_00001.exr");
  WritePng16(s.dir + "/ids/frame_00000.png", 2, 2, 1, std::vector<uint16_t>(4, 1));
  const std::string all = ErrorOf([&] { ReadDataset(s.dir, DatasetFileChecks{}); });
  EXPECT_CONTAINS(all, "ids/frame_00000.png");  // frame 0's IDs come first
  EXPECT_CONTAINS(all, "2x2");
  const std::string depth = ErrorOf([&] { ReadDataset(s.dir, DatasetFileChecks{true, true, true, false}); });
  EXPECT_CONTAINS(depth, "depth/frame_00001.exr");
  EXPECT_CONTAINS(depth, "no such file");
  EXPECT_NO_THROW(ReadDataset(s.dir, DatasetFileChecks{true, false, true, false}));
  const std::string ids = ErrorOf([&] { ReadDataset(s.dir, DatasetFileChecks{true, false, true, true}); });
  EXPECT_CONTAINS(ids, "ids/frame_00000.png");
  // Images are still checked.
  WritePng8(s.dir + "/images/frame_00000.png", 5, 3, 3, std::vector<uint8_t>(45, 7));
  EXPECT_CONTAINS(ErrorOf([&] { ReadDataset(s.dir, DatasetFileChecks{true, false, false, false}); }), "5x3");
}

TEST(Dataset, BadImagesNameFileAndFrame) {
  {
    // Missing image.
    SmallSet s = MakeSmallSet();
    fs::remove(s.dir + "/images/frame_00001.exr");
    EXPECT_NO_THROW(ReadDataset(s.dir, false));
    const std::string e = ErrorOf([&] { ReadDataset(s.dir, true); });
    EXPECT_CONTAINS(e, "frame 1");
    EXPECT_CONTAINS(e, "frame_00001.exr");
    EXPECT_CONTAINS(e, "no such file");
  }
  {
    // Image of the wrong size.
    SmallSet s = MakeSmallSet();
    WritePng8(s.dir + "/images/frame_00000.png", 5, 3, 3, std::vector<uint8_t>(45, 7));
    const std::string e = ErrorOf([&] { ReadDataset(s.dir, true); });
    EXPECT_CONTAINS(e, "frame 0");
    EXPECT_CONTAINS(e, "frame_00000.png");
    EXPECT_CONTAINS(e, "5x3");
    EXPECT_CONTAINS(e, "4x3");
  }
  {
    // Depth of the wrong size, found at load time when the set was read without checks.
    SmallSet s = MakeSmallSet();
    const Dataset d = ReadDataset(s.dir, false);
    WriteExr(s.dir + "/depth/frame_00001.exr", 2, 2, {"Z"}, std::vector<float>(4, 1.f));
    const std::string e = ErrorOf([&] { LoadFrame(d, 1); });
    EXPECT_CONTAINS(e, "frame 1");
    EXPECT_CONTAINS(e, "depth/frame_00001.exr");
    EXPECT_CONTAINS(e, "2x2");
  }
  for (float bad : {std::nanf(""), -0.5f, std::numeric_limits<float>::infinity()}) {
    SmallSet s = MakeSmallSet();
    std::vector<float> z(12, 1.f);
    z[6] = bad;  // pixel (2, 1)
    WriteExr(s.dir + "/depth/frame_00001.exr", 4, 3, {"Z"}, z);
    const Dataset d = ReadDataset(s.dir);
    const std::string e = ErrorOf([&] { LoadFrame(d, 1); });
    EXPECT_CONTAINS(e, "frame 1");
    EXPECT_CONTAINS(e, "depth/frame_00001.exr");
    EXPECT_CONTAINS(e, "(2, 1)");
  }
  {
    // A FIFO (or a device) named as an image: refused at once, never read (it would block).
    SmallSet s = MakeSmallSet();
    const std::string image = s.dir + "/images/frame_00000.png";
    fs::remove(image);
    ASSERT_EQ(mkfifo(image.c_str(), 0600), 0);
    const std::string e = ErrorOf([&] { ReadDataset(s.dir, true); });
    EXPECT_CONTAINS(e, "frame_00000.png");
    EXPECT_CONTAINS(e, "not a regular file (a FIFO)");
  }
  {
    // Object ID beyond the name table.
    SmallSet s = MakeSmallSet();
    std::vector<uint16_t> ids(12, 3);
    WritePng16(s.dir + "/ids/frame_00000.png", 4, 3, 1, ids);
    const std::string e = ErrorOf([&] { LoadFrame(ReadDataset(s.dir), 0); });
    EXPECT_CONTAINS(e, "ids/frame_00000.png");
    EXPECT_CONTAINS(e, "frame 0");
  }
}

// NeRF-synthetic layout in a temporary folder: 4x4 RGBA PNGs named without extension.
TEST(Dataset, NerfSyntheticLayout) {
  const std::string dir = test::TempDir();
  const double angle = 0.69;
  auto writeSplit = [&](const std::string& split, int n) {
    json j = {{"camera_angle_x", angle}};
    json frames = json::array();
    for (int i = 0; i < n; ++i) {
      std::vector<uint8_t> rgba(4 * 4 * 4, 40);
      for (int p = 0; p < 16; ++p) rgba[size_t(p) * 4 + 3] = p < 8 ? 0 : 255;  // top half transparent
      WritePng8(fmt::format("{}/{}/r_{}.png", dir, split, i), 4, 4, 4, rgba);
      frames.push_back({{"file_path", fmt::format("./{}/r_{}", split, i)},
                        {"rotation", 0.01},
                        {"transform_matrix", MatrixJson(LookAt(Vec3d(0, -4, 1 + i), Vec3d(0, 0, 0), Vec3d(0, 0, 1)))}});
    }
    j["frames"] = frames;
    WriteJson(dir + "/transforms_" + split + ".json", j);
  };
  writeSplit("train", 3);
  writeSplit("test", 2);
  for (const std::string& path : {dir, dir + "/transforms_train.json"}) {
    const Dataset d = ReadDataset(path);
    EXPECT_EQ(d.format, DatasetFormat::NerfSynthetic);
    ASSERT_EQ(d.frames.size(), 5u);
    EXPECT_EQ(d.Split("train"), (std::vector<int>{0, 1, 2}));
    EXPECT_EQ(d.Split("test"), (std::vector<int>{3, 4}));
    EXPECT_TRUE(d.Split("val").empty());
    const Frame& f = d.frames[3];
    EXPECT_EQ(f.name, "r_0");
    EXPECT_EQ(f.filePath, "./test/r_0");
    EXPECT_EQ(fs::path(f.imagePath), fs::path(dir + "/test/r_0.png").lexically_normal());
    EXPECT_EQ(f.camera.width, 4);
    EXPECT_NEAR(f.camera.fx, 0.5 * 4 / std::tan(0.5 * angle), 1e-12);
    EXPECT_NEAR(f.camera.fy, f.camera.fx, 1e-12);
    EXPECT_DOUBLE_EQ(f.camera.cx, 2.0);
    EXPECT_DOUBLE_EQ(f.camera.cy, 2.0);
    EXPECT_FALSE(d.background.has_value());
    const FrameImages img = LoadFrame(d, 3);
    EXPECT_FLOAT_EQ(img.rgb[0], 1.f);                 // transparent -> white
    EXPECT_FLOAT_EQ(img.rgb[15 * 3], 40 / 255.f);    // opaque keeps its colour
    EXPECT_TRUE(img.depthMeters.empty());
  }
  // Without images the size is unknown.
  fs::remove(dir + "/train/r_0.png");
  EXPECT_CONTAINS(ErrorOf([&] { ReadDataset(dir, false); }), "r_0");
}

TEST(DatasetAsset, NerfSyntheticLegoSubset) {
  const std::string dir = test::AssetPath("nerf_synthetic_lego_subset");
  const Dataset d = ReadDataset(dir);
  EXPECT_EQ(d.format, DatasetFormat::NerfSynthetic);
  ASSERT_EQ(d.frames.size(), 12u);
  EXPECT_EQ(d.Split("train").size(), 12u);
  EXPECT_TRUE(d.Split("test").empty());
  const double fl = 0.5 * 800 / std::tan(0.5 * 0.6911112070083618);
  for (const Frame& f : d.frames) {
    EXPECT_EQ(f.camera.width, 800);
    EXPECT_EQ(f.camera.height, 800);
    EXPECT_NEAR(f.camera.fx, fl, 1e-6);
    EXPECT_NEAR(f.camera.fy, fl, 1e-6);
    EXPECT_DOUBLE_EQ(f.camera.cx, 400.0);
  }
  EXPECT_EQ(d.frames[0].name, "r_0");
  // Transparent pixels become white, opaque ones keep their stored colour.
  const ImageF raw = ReadImage(d.frames[0].imagePath);
  ASSERT_EQ(raw.channels, 4);
  const FrameImages img = LoadFrame(d, 0);
  int nTransparent = 0, nOpaque = 0;
  for (int y = 0; y < 800; y += 7)
    for (int x = 0; x < 800; x += 7) {
      const size_t p = size_t(y) * 800 + x;
      const float a = raw.at(x, y, 3);
      for (int c = 0; c < 3; ++c) {
        const float want = raw.at(x, y, c) * a + (1 - a);
        ASSERT_NEAR(img.rgb[p * 3 + size_t(c)], want, 1e-6) << x << "," << y;
      }
      if (a == 0) {
        ++nTransparent;
        ASSERT_EQ(img.rgb[p * 3], 1.f);
      }
      nOpaque += a == 1;
    }
  EXPECT_GT(nTransparent, 1000);
  EXPECT_GT(nOpaque, 100);
}

// --- IDLab Blender add-on output (real files) ---

// Duck.glb's bounding box in glTF world: POSITION min/max of its mesh times the root node's
// scale of 0.01.
const Vec3d kDuckMin(-0.6930, 0.0993, -0.6133), kDuckMax(0.9618, 1.6397, 0.5392);

struct LightfieldCase {
  const char* folder;
  int frames;
  CameraModel model;
  bool sphere;
};
const LightfieldCase kLightfieldCases[] = {{"sphere_persp", 12, CameraModel::Pinhole, true},
                                           {"cylinder_persp", 16, CameraModel::Pinhole, false},
                                           {"sphere_fisheye", 12, CameraModel::Equisolid, true}};

TEST(LightfieldAsset, ReadsAllSamples) {
  for (const auto& c : kLightfieldCases) {
    SCOPED_TRACE(c.folder);
    const Dataset d = ReadDataset(test::AssetPath(std::string("lightfield_addon_sample/") + c.folder));
    EXPECT_EQ(d.format, DatasetFormat::Lightfield);
    ASSERT_EQ(int(d.frames.size()), c.frames);
    EXPECT_EQ(int(d.Split("train").size()), c.frames);
    EXPECT_EQ(int(d.Split("test").size()), c.frames);
    EXPECT_EQ(int(d.Split("val").size()), c.frames);
    EXPECT_EQ(d.frames[3].name, "view_0003f");
    EXPECT_EQ(fs::path(d.frames[3].imagePath).filename(), "view_0003f.exr");
    EXPECT_FALSE(d.background.has_value());
    EXPECT_EQ(d.depthType, c.model == CameraModel::Pinhole ? DepthType::Planar : DepthType::Euclidean);
    for (const Frame& f : d.frames) {
      EXPECT_EQ(f.camera.model, c.model);
      EXPECT_EQ(f.camera.width, 48);
      EXPECT_EQ(f.camera.height, 48);
      EXPECT_DOUBLE_EQ(f.camera.cx, 24.0);
      // PERSP: 40.472 mm on a 36 mm sensor over 48 px; equisolid: 10.5 mm lens.
      const double fx = c.model == CameraModel::Pinhole ? 40.47200012207031 * 48 / 36 : 10.5 * 48 / 36;
      EXPECT_NEAR(f.camera.fx, fx, 1e-9);
      EXPECT_NEAR(f.camera.fy, fx, 1e-9);
      if (c.model != CameraModel::Pinhole) {
        EXPECT_NEAR(f.camera.fisheyeFov, 2.094395160675049, 1e-12);
      }
    }
  }
}

TEST(LightfieldAsset, InwardRigsLookAtTheDuckInYUpSpace) {
  const Vec3d duckCenter = 0.5 * (kDuckMin + kDuckMax);
  for (const auto& c : kLightfieldCases) {
    SCOPED_TRACE(c.folder);
    const Dataset d = ReadDataset(test::AssetPath(std::string("lightfield_addon_sample/") + c.folder), false);
    if (c.sphere) {
      // Least-squares point nearest to every optical axis: sum (I - f f^T) (p - c_i) = 0.
      Mat3d a = Mat3d::Zero();
      Vec3d b = Vec3d::Zero();
      for (const Frame& f : d.frames) {
        const Vec3d fw = f.camera.Forward();
        const Mat3d proj = Mat3d::Identity() - fw * fw.transpose();
        a += proj;
        b += proj * f.camera.Center();
      }
      const Vec3d center = a.ldlt().solve(b);
      EXPECT_LT((center - duckCenter).norm(), 0.05) << center.transpose();
      for (const Frame& f : d.frames) {
        const Vec3d toCenter = (center - f.camera.Center()).normalized();
        EXPECT_GT(f.camera.Forward().dot(toCenter), std::cos(0.5 * kPi / 180)) << f.name;
        // The rig's "up" is glTF +Y: no camera is upside down relative to it unless it looks
        // straight up or down.
      }
    } else {
      // Cylinder: horizontal views (glTF +Y up) towards the vertical axis through the Duck.
      for (const Frame& f : d.frames) {
        const Vec3d fw = f.camera.Forward();
        EXPECT_LT(std::abs(fw.y()), 1e-3) << f.name;
        const Vec3d up = TransformVector(f.camera.worldFromCamera, Vec3d(0, 1, 0));
        EXPECT_GT(up.y(), 0.999) << f.name;
        // Horizontal distance from the axis line (x, z) = duck centre to the viewing ray.
        const Vec2d p(f.camera.Center().x(), f.camera.Center().z()), dir(fw.x(), fw.z());
        const Vec2d q(duckCenter.x(), duckCenter.z());
        const Vec2d rel = q - p;
        const double miss = std::abs(rel.x() * dir.y() - rel.y() * dir.x()) / dir.norm();
        EXPECT_LT(miss, 0.05) << f.name;
        EXPECT_GT(f.camera.Center().y(), kDuckMin.y());
        EXPECT_LT(f.camera.Center().y(), kDuckMax.y());
      }
    }
  }
}

// Relative depth errors of view a's depth reprojected into view b: a's pixels are back-projected
// through smoe's camera model and a's depth convention, projected into b and compared with b's
// depth, converted to the same convention, at the nearest pixel (or the best of its 3x3
// neighbourhood, which tolerates the slopes of a 48x48 image).
std::vector<double> ReprojectionErrors(const Camera& camA, const FrameImages& a, bool planarA, const Camera& camB,
                                       const FrameImages& b, bool planarB, bool neighbourhood) {
  std::vector<double> errors;
  const Mat3d bFromWorld = camB.worldFromCamera.topLeftCorner<3, 3>().transpose();
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x) {
      const float depth = a.depthMeters[size_t(y) * a.width + x];
      if (depth == 0) continue;
      const Vec2d pix(x + 0.5, y + 0.5);
      const auto ray = GenerateRay(camA, pix);
      if (!ray) continue;
      const Vec3d world = ray->origin + DepthToDistance(camA, pix, depth, planarA) * ray->direction;
      const auto q = Project(camB, world);
      if (!q || q->x() < 0 || q->y() < 0 || q->x() >= b.width || q->y() >= b.height) continue;
      const int qx = int(q->x()), qy = int(q->y());
      // Without the neighbourhood, only points that land near a pixel centre count.
      if (!neighbourhood && (std::abs(q->x() - qx - 0.5) > 0.15 || std::abs(q->y() - qy - 0.5) > 0.15)) continue;
      const Vec3d local = bFromWorld * (world - camB.Center());
      const double expected = planarB ? -local.z() : local.norm();
      double best = std::numeric_limits<double>::infinity();
      const int r = neighbourhood ? 1 : 0;
      for (int dy = -r; dy <= r; ++dy)
        for (int dx = -r; dx <= r; ++dx) {
          const int xx = qx + dx, yy = qy + dy;
          if (xx < 0 || yy < 0 || xx >= b.width || yy >= b.height) continue;
          const float depthB = b.depthMeters[size_t(yy) * b.width + xx];
          if (depthB > 0) best = std::min(best, std::abs(depthB - expected) / expected);
        }
      if (std::isfinite(best)) errors.push_back(best);
    }
  return errors;
}

double Median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::infinity();
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

std::vector<FrameImages> LoadAll(const Dataset& d) {
  std::vector<FrameImages> views;
  for (size_t i = 0; i < d.frames.size(); ++i) views.push_back(LoadFrame(d, int(i)));
  return views;
}

// Back-projected depth lands on the Duck in glTF's Y-up world (checks the axis conversion and
// the depth convention together), and agrees with the nearest other view's depth (checks
// intrinsics, image orientation and depth convention; it is blind to a global rotation).
TEST(LightfieldAsset, DepthReprojectsConsistently) {
  for (const auto& c : kLightfieldCases) {
    SCOPED_TRACE(c.folder);
    const Dataset d = ReadDataset(test::AssetPath(std::string("lightfield_addon_sample/") + c.folder));
    const bool planar = d.depthType == DepthType::Planar;
    const std::vector<FrameImages> views = LoadAll(d);
    int nInBox = 0, nPoints = 0, nBackground = 0;
    std::vector<double> errors;
    for (size_t ia = 0; ia < d.frames.size(); ++ia) {
      const Camera& camA = d.frames[ia].camera;
      for (int y = 0; y < 48; ++y)
        for (int x = 0; x < 48; ++x) {
          const float depth = views[ia].depthMeters[size_t(y) * 48 + x];
          const Vec2d pix(x + 0.5, y + 0.5);
          const auto ray = GenerateRay(camA, pix);
          if (!ray) continue;
          if (depth == 0) {
            ++nBackground;
            continue;
          }
          const Vec3d world = ray->origin + DepthToDistance(camA, pix, depth, planar) * ray->direction;
          ++nPoints;
          const Vec3d margin = Vec3d::Constant(0.02);
          nInBox += ((world.array() >= (kDuckMin - margin).array()).all() &&
                     (world.array() <= (kDuckMax + margin).array()).all());
        }
      size_t ib = ia == 0 ? 1 : 0;
      for (size_t k = 0; k < d.frames.size(); ++k)
        if (k != ia && (d.frames[k].camera.Center() - camA.Center()).norm() <
                           (d.frames[ib].camera.Center() - camA.Center()).norm())
          ib = k;
      const auto e = ReprojectionErrors(camA, views[ia], planar, d.frames[ib].camera, views[ib], planar, true);
      errors.insert(errors.end(), e.begin(), e.end());
    }
    EXPECT_GT(nBackground, 1000);
    EXPECT_GT(nPoints, c.model == CameraModel::Pinhole ? 5000 : 500);
    EXPECT_GT(nInBox, 0.995 * nPoints) << nInBox << " of " << nPoints;
    EXPECT_GT(errors.size(), c.model == CameraModel::Pinhole ? 5000u : 400u);
    // A fisheye pixel spans about 4 degrees, so its test is coarser; occlusions between views
    // 60 degrees apart keep the medians above zero.
    EXPECT_LT(Median(errors), c.model == CameraModel::Pinhole ? 0.02 : 0.05);
  }
}

// sphere_persp and sphere_fisheye were rendered from the same poses: perspective (planar) depth
// projected into the fisheye view of the same pose must match its Z as a distance along the
// ray, not as planar z. No occlusion can differ between two views from one centre.
TEST(LightfieldAsset, PanoramicDepthIsDistanceAlongTheRay) {
  const Dataset persp = ReadDataset(test::AssetPath("lightfield_addon_sample/sphere_persp"));
  const Dataset fish = ReadDataset(test::AssetPath("lightfield_addon_sample/sphere_fisheye"));
  ASSERT_EQ(persp.frames.size(), fish.frames.size());
  const auto pv = LoadAll(persp), fv = LoadAll(fish);
  std::vector<double> asEuclidean, asPlanar;
  for (size_t i = 0; i < persp.frames.size(); ++i) {
    ASSERT_LT((persp.frames[i].camera.Center() - fish.frames[i].camera.Center()).norm(), 1e-9);
    const auto e = ReprojectionErrors(persp.frames[i].camera, pv[i], true, fish.frames[i].camera, fv[i], false, false);
    const auto p = ReprojectionErrors(persp.frames[i].camera, pv[i], true, fish.frames[i].camera, fv[i], true, false);
    asEuclidean.insert(asEuclidean.end(), e.begin(), e.end());
    asPlanar.insert(asPlanar.end(), p.begin(), p.end());
  }
  ASSERT_GT(asEuclidean.size(), 500u);
  EXPECT_LT(Median(asEuclidean), 0.01);
  EXPECT_GT(Median(asPlanar), 2 * Median(asEuclidean));
}

TEST(LightfieldAsset, ColourIsDisplaySrgb) {
  const Dataset d = ReadDataset(test::AssetPath("lightfield_addon_sample/sphere_persp"));
  const ImageF raw = ReadImageChannels(d.frames[0].imagePath, {"R", "G", "B"});
  const FrameImages img = LoadFrame(d, 0);
  for (size_t i = 0; i < raw.pixels.size(); ++i) ASSERT_NEAR(img.rgb[i], LinearToSrgb(raw.pixels[i]), 1e-6);
  EXPECT_TRUE(img.objectIds.empty());
}

TEST(LightfieldAsset, BadInputNamesFileAndFrame) {
  const std::string src = test::AssetPath("lightfield_addon_sample/sphere_persp/lightfield.json");
  if (!fs::exists(src)) GTEST_SKIP() << "needs the add-on sample";
  const json base = json::parse(ReadFile(src));
  const std::string dir = test::TempDir();
  auto errorWith = [&](const json& j, bool requireImages = false) {
    WriteJson(dir + "/lightfield.json", j);
    return ErrorOf([&] { ReadDataset(dir, requireImages); });
  };
  {
    // Images missing.
    const std::string e = errorWith(base, true);
    EXPECT_CONTAINS(e, "frame 0");
    EXPECT_CONTAINS(e, "view_0000f.exr");
  }
  {
    json j = base;
    j["camera"]["type"] = "ORTHO";
    EXPECT_CONTAINS(errorWith(j), "ORTHO");
  }
  {
    json j = base;
    j["frames"][2]["world_matrix"] = MatrixJson(Mat4d::Zero());
    const std::string e = errorWith(j);
    EXPECT_CONTAINS(e, "frame 2");
    EXPECT_CONTAINS(e, "view_0002f");
  }
  {
    json j = base;
    j["frames"][1]["name"] = "view_0000f";
    EXPECT_CONTAINS(errorWith(j), "duplicate");
  }
  {
    // A 16x16 EXR where 48x48 is declared; one with NaN depth.
    json j = base;
    j["frames"] = {base["frames"][0], base["frames"][1]};
    WriteExr(dir + "/exr/view_0000f.exr", 16, 16, {"R", "G", "B", "Z"}, std::vector<float>(16 * 16 * 4, 1.f));
    std::vector<float> px(48 * 48 * 4, 1.f);
    px[(size_t(3) * 48 + 5) * 4 + 3] = std::nanf("");
    WriteExr(dir + "/exr/view_0001f.exr", 48, 48, {"R", "G", "B", "Z"}, px);
    const std::string e = errorWith(j, true);
    EXPECT_CONTAINS(e, "frame 0");
    EXPECT_CONTAINS(e, "16x16");
    const Dataset d = ReadDataset(dir, false);
    const std::string z = ErrorOf([&] { LoadFrame(d, 1); });
    EXPECT_CONTAINS(z, "frame 1");
    EXPECT_CONTAINS(z, "view_0001f.exr");
    EXPECT_CONTAINS(z, "(5, 3)");
  }
}

}  // namespace
}  // namespace smoe
