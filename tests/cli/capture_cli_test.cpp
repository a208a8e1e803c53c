#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <set>
#include <nlohmann/json.hpp>
#include <filesystem>
#include <fstream>

#include "smoe/core/camera.h"
#include "smoe/core/fs.h"
#include "smoe/io/dataset.h"
#include "smoe/io/image.h"
#include "test_util.h"

namespace smoe {
namespace {

std::string Capture(const std::string& args, int* status) {
  std::string out;
  *status = test::Run(test::SmoeBinary() + " capture " + args, &out);
  return out;
}

TEST(CaptureCli, BuildsTheRigFromFlagsAndWritesADataSet) {
  const std::string dir = test::TempDir() + "/set";
  int status = 0;
  const std::string out = Capture("tiny --rig orbit --count 3 --holdout 1 --res 16x12 --spp 1 --out " + dir, &status);
  ASSERT_EQ(status, 0) << out;
  EXPECT_NE(out.find("4 views"), std::string::npos) << out;
  EXPECT_NE(out.find("16x12"), std::string::npos) << out;
  const Dataset d = ReadDataset(dir);
  ASSERT_EQ(d.frames.size(), 4u);
  EXPECT_EQ(d.trainFiles.size(), 3u);
  EXPECT_EQ(d.testFiles.size(), 1u);
  EXPECT_EQ(d.frames[0].camera.width, 16);
  EXPECT_EQ(d.frames[0].camera.height, 12);
  EXPECT_EQ(d.scene, "tiny");
  EXPECT_FALSE(d.objects.empty());
  EXPECT_TRUE(d.background.has_value());
}

TEST(CaptureCli, CapturesARigFileAtAnotherResolution) {
  const std::string dir = test::TempDir();
  Dataset rig;
  for (int i = 0; i < 2; ++i) {
    Frame f;
    f.filePath = "images/000" + std::to_string(i) + ".png";
    f.name = "000" + std::to_string(i);
    f.depthPath = "depth/000" + std::to_string(i) + ".exr";
    f.objectIdPath = "ids/000" + std::to_string(i) + ".png";
    f.camera = LookAtCamera(Vec3d(0.5 * i, 1, 2.5), Vec3d(0, 0, 0), Vec3d(0, 1, 0), 0.9, 32, 24);
    rig.frames.push_back(f);
  }
  rig.trainFiles = {"images/0000.png"};
  rig.valFiles = rig.testFiles = {"images/0001.png"};
  WriteTransforms(rig, dir + "/rig.json");
  int status = 0;
  const std::string out =
      Capture("tiny --rig " + dir + "/rig.json --res 8x6 --spp 1 --background 1,1,1 --out " + dir + "/set", &status);
  ASSERT_EQ(status, 0) << out;
  const Dataset d = ReadDataset(dir + "/set");
  ASSERT_EQ(d.frames.size(), 2u);
  EXPECT_EQ(d.frames[1].camera.width, 8);
  EXPECT_EQ(d.frames[1].camera.height, 6);
  EXPECT_EQ(d.testFiles, rig.testFiles);
  ASSERT_TRUE(d.background);
  EXPECT_EQ(*d.background, Vec3f(1, 1, 1));
}

TEST(CaptureCli, BadArgumentsFailBeforeAnyWork) {
  const std::string dir = test::TempDir();
  const std::string out = dir + "/set";
  struct Case {
    std::string args, message;
  };
  const Case cases[] = {
      {"tiny --rig orbit --spp 0 --out " + out, "spp"},
      {"tiny --rig orbit --background 2,0,0 --out " + out, "background"},
      {"tiny --rig orbit --background 1,0 --out " + out, "--background"},
      {"tiny --rig orbit --res 16 --out " + out, "--res"},
      {"tiny --rig nowhere.json --out " + out, "nowhere.json"},
      {"tiny --rig " + dir + " --count 3 --out " + out, "--count"},
      {"no-such-scene --rig orbit --res 8x8 --spp 1 --out " + out, "no-such-scene"},
  };
  for (const Case& c : cases) {
    int status = 0;
    const std::string text = Capture(c.args, &status);
    EXPECT_NE(status, 0) << c.args;
    EXPECT_NE(text.find(c.message), std::string::npos) << c.args << "\n" << text;
    EXPECT_FALSE(std::filesystem::exists(out + "/transforms.json")) << c.args;
  }
  int status = 0;
  const std::string help = Capture("--help", &status);
  EXPECT_EQ(status, 0);
  EXPECT_NE(help.find("--rig"), std::string::npos);
  EXPECT_NE(help.find("--spp"), std::string::npos);
}

// nerfstudio's camera_path.json works as a RIG.json: the capture has its cameras, named as
// ns-render names its frames.
TEST(CaptureCli, NerfstudioCameraPathIsARig) {
  const std::string dir = test::TempDir();
  const std::string path = dir + "/camera_path.json";
  std::ofstream(path) << R"({"camera_type": "perspective", "render_width": 40, "render_height": 30, "fps": 24,
    "camera_path": [
      {"camera_to_world": [1,0,0,0, 0,1,0,0, 0,0,1,2.5, 0,0,0,1], "fov": 50, "aspect": 1.333},
      {"camera_to_world": [0,0,1,2.5, 0,1,0,0, -1,0,0,0, 0,0,0,1], "fov": 50, "aspect": 1.333}]})";
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " capture tiny --rig " + path + " --spp 1 --out " + dir + "/ds", &log), 0) << log;
  const Dataset d = ReadDataset(dir + "/ds");
  ASSERT_EQ(d.frames.size(), 2u);
  EXPECT_EQ(d.frames[1].name, "00001");
  EXPECT_TRUE(std::filesystem::exists(dir + "/ds/images/00001.png"));
  EXPECT_EQ(d.frames[1].camera.width, 40);
  EXPECT_LT((d.frames[1].camera.Center() - Vec3d(2.5, 0, 0)).norm(), 1e-9);
  EXPECT_NEAR(d.frames[1].camera.fy, 15 / std::tan(25 * kPi / 180), 1e-6);
}

// A capture's transforms.json, field by field, against nerfstudio's documented data format
// (docs.nerf.studio, "Data conventions" and nerfstudio_dataparser): camera_model one of its
// names, intrinsics as numbers, frames with a file_path that exists and a 4x4 transform_matrix,
// depth_file_path a 16-bit PNG in millimetres (its default depth_unit_scale_factor 1e-3), and a
// ply_file_path it can open.
TEST(CaptureCli, TransformsJsonIsWhatNerfstudioReads) {
  for (const std::string camera : {"pinhole", "equidistant", "equisolid"}) {
    const std::string dir = test::TempDir() + "/ns-" + camera;
    int status = 0;
    const std::string out = Capture("tiny --rig sphere --inward --count 6 --holdout 1 --res 32x24 --spp 1 --camera " +
                                        camera + " --ply-points 300 --out " + dir,
                                    &status);
    ASSERT_EQ(status, 0) << out;
    const nlohmann::json j = nlohmann::json::parse(ReadFile(dir + "/transforms.json"));
    const std::set<std::string> models = {"OPENCV", "OPENCV_FISHEYE", "EQUIRECTANGULAR", "PINHOLE", "SIMPLE_PINHOLE"};
    ASSERT_TRUE(j["camera_model"].is_string());
    EXPECT_TRUE(models.count(j["camera_model"].get<std::string>())) << j["camera_model"];
    for (const char* k : {"fl_x", "fl_y", "cx", "cy", "w", "h"}) EXPECT_TRUE(j[k].is_number()) << camera << " " << k;
    if (camera != "pinhole") {
      for (const char* k : {"k1", "k2", "k3", "k4"}) EXPECT_TRUE(j[k].is_number()) << camera << " " << k;
    }
    EXPECT_FALSE(j.contains("depth_unit"));  // nerfstudio scales depth itself (1e-3)
    ASSERT_TRUE(j["frames"].is_array());
    ASSERT_EQ(j["frames"].size(), 7u);
    const Dataset d = ReadDataset(dir);
    const std::vector<int> train = d.Split("train");
    int64_t trainHits = 0;
    for (size_t i = 0; i < j["frames"].size(); ++i) {
      const nlohmann::json& f = j["frames"][i];
      EXPECT_TRUE(std::filesystem::exists(dir + "/" + f["file_path"].get<std::string>()));
      ASSERT_EQ(f["transform_matrix"].size(), 4u);
      for (int r = 0; r < 4; ++r) ASSERT_EQ(f["transform_matrix"][size_t(r)].size(), 4u);
      EXPECT_EQ(f["transform_matrix"][3], nlohmann::json({0.0, 0.0, 0.0, 1.0}));
      // nerfstudio's depth: the millimetre PNG; smoe reads the exact EXR beside it.
      const std::string png = dir + "/" + f["depth_file_path"].get<std::string>();
      EXPECT_EQ(std::filesystem::path(png).extension(), ".png");
      EXPECT_EQ(d.frames[i].depthPath, dir + "/" + f["depth_exr_file_path"].get<std::string>());
      const ImageF mm = ReadImage(png);
      const FrameImages exr = LoadFrame(d, int(i), /*depth=*/true, false, false);
      ASSERT_EQ(mm.pixels.size(), exr.depthMeters.size());
      int hits = 0;
      for (size_t k = 0; k < mm.pixels.size(); ++k) {
        const double metres = exr.depthMeters[k] < 1e9f ? exr.depthMeters[k] : 0.0;
        EXPECT_NEAR(mm.pixels[k] * 65535.0 / 1000.0, metres, 0.0005 + 1e-6) << camera << " frame " << i << " pixel " << k;
        hits += metres > 0;
      }
      EXPECT_GT(hits, 0);
      if (std::find(train.begin(), train.end(), int(i)) != train.end()) trainHits += hits;
    }
    // The point cloud: a PLY header nerfstudio (Open3D) reads, at most --ply-points points, each
    // on the scene (within its bounds).
    ASSERT_TRUE(j["ply_file_path"].is_string());
    const std::string ply = ReadFile(dir + "/" + j["ply_file_path"].get<std::string>());
    ASSERT_EQ(ply.rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u);
    const size_t at = ply.find("element vertex ");
    ASSERT_NE(at, std::string::npos);
    const int64_t n = std::stoll(ply.substr(at + 15));
    EXPECT_EQ(n, std::min<int64_t>(300, trainHits)) << camera;  // fisheyes see the tiny scene in few pixels
    const size_t body = ply.find("end_header\n") + 11;
    ASSERT_EQ(ply.size() - body, size_t(n) * 15);
    for (int64_t v = 0; v < n; ++v) {
      float xyz[3];
      std::memcpy(xyz, ply.data() + body + size_t(v) * 15, 12);
      for (float c : xyz) EXPECT_LT(std::abs(c), 2.0f) << camera << " point " << v;  // tiny fits in a 2 m box
    }
  }
}

}  // namespace
}  // namespace smoe
