#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "smoe/core/camera.h"
#include "smoe/io/dataset.h"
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

}  // namespace
}  // namespace smoe
