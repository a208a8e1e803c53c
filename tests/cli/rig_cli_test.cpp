// `smoe rig` end to end: flags -> RIG.json -> ReadDataset.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "smoe/core/fs.h"
#include "smoe/io/dataset.h"
#include "test_util.h"

namespace smoe {
namespace {

nlohmann::json ReadJson(const std::string& path) { return nlohmann::json::parse(ReadFile(path)); }

TEST(RigCli, SphereRigRoundTrips) {
  const std::string out = test::TempDir() + "/rig.json";
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " rig sphere --subdiv 1 --inward --holdout 3 --res 40x30 --out " + out, &log), 0)
      << log;
  EXPECT_NE(log.find("42 cameras + 3 holdout"), std::string::npos) << log;
  EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1) << log;  // one-line summary

  const nlohmann::json j = ReadJson(out);
  ASSERT_EQ(j["frames"].size(), 45u);
  EXPECT_EQ(j["frames"][0]["file_path"], "images/0000.png");
  EXPECT_EQ(j["train_filenames"].size(), 42u);
  EXPECT_EQ(j["test_filenames"].size(), 3u);
  EXPECT_EQ(j["val_filenames"], j["test_filenames"]);
  EXPECT_EQ(j["w"], 40);
  EXPECT_EQ(j["h"], 30);
  EXPECT_EQ(j["rig"]["type"], "sphere");
  EXPECT_EQ(j["rig"]["subdiv"], 1);

  const Dataset ds = ReadDataset(out, false);
  ASSERT_EQ(ds.frames.size(), 45u);
  EXPECT_EQ(ds.Split("test").size(), 3u);
  for (const Frame& f : ds.frames) {
    EXPECT_NEAR(f.camera.Center().norm(), 1.0, 1e-9) << f.filePath;
    EXPECT_GT(f.camera.Forward().dot(-f.camera.Center().normalized()), 1 - 1e-9) << f.filePath;
  }
}

TEST(RigCli, FlagsReachTheRig) {
  const std::string out = test::TempDir() + "/plane.json";
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() +
                          " rig plane --grid 3x2 --baseline 0.5 --radius 2 --center 1,2,3 --rotate 0,90,0 --scale 2"
                          " --fov 40 --camera pinhole --inward --out " + out,
                      &log),
            0)
      << log;
  const nlohmann::json r = ReadJson(out)["rig"];
  EXPECT_EQ(r["grid"], nlohmann::json::array({3, 2}));
  EXPECT_EQ(r["baseline"], 0.5);
  EXPECT_EQ(r["radius"], 2.0);
  EXPECT_EQ(r["center"], nlohmann::json::array({1.0, 2.0, 3.0}));
  EXPECT_EQ(r["rotation_deg"], nlohmann::json::array({0.0, 90.0, 0.0}));
  EXPECT_EQ(r["scale"], 2.0);
  EXPECT_EQ(r["fov_deg"], 40.0);
  const Dataset ds = ReadDataset(out, false);
  ASSERT_EQ(ds.frames.size(), 6u);
  // Rotated 90 degrees about Y, the plane's +Z offset becomes +X: cameras at x = 1 + 2 * 2.
  for (const Frame& f : ds.frames) {
    EXPECT_NEAR(f.camera.Center().x(), 5.0, 1e-9);
    EXPECT_GT(f.camera.Forward().dot(Vec3d(-1, 0, 0)), 1 - 1e-12);
  }
  EXPECT_NEAR(ds.frames[0].camera.fy, 128 / std::tan(20 * kPi / 180), 1e-6);

  ASSERT_EQ(test::Run(test::SmoeBinary() + " rig random --count 5 --seed 3 --holdout 2 --jitter 1 --shell 0.9,1.1 --out " + out,
                      &log),
            0)
      << log;
  EXPECT_EQ(ReadJson(out)["rig"]["seed"], 3);
  EXPECT_EQ(ReadJson(out)["frames"].size(), 7u);
  // A built-in scene frames the defaults too.
  ASSERT_EQ(test::Run(test::SmoeBinary() +
                          " rig cylinder --rings 2 --per-ring 5 --height 0.5 --camera equisolid --scene tiny --out " + out,
                      &log),
            0)
      << log;
  const nlohmann::json c = ReadJson(out);
  EXPECT_EQ(c["camera_model"], "OPENCV_FISHEYE");  // nerfstudio's name, with the series of the projection
  EXPECT_EQ(c["smoe_camera_model"], "FISHEYE_EQUISOLID");
  EXPECT_EQ(c["frames"].size(), 10u);
  EXPECT_EQ(c["scene"], "tiny");
  EXPECT_TRUE(c["rig"].contains("scene_bounds"));
  EXPECT_EQ(c["rig"]["fisheye_fov_deg"], 180.0);
}

TEST(RigCli, SameFlagsGiveTheSameCamerasAsCapture) {
  // `smoe rig` and `smoe capture` share their rig flags; a built-in scene frames both the same way.
  const std::string dir = test::TempDir();
  const std::string flags = " --rig sphere --inward --count 5 --holdout 2 --radius 3 --fov 35 --rotate 0,30,0 --res 8x6";
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " capture still-life" + flags + " --spp 1 --out " + dir + "/set", &log), 0)
      << log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " rig sphere --inward --count 5 --holdout 2 --radius 3 --fov 35 --rotate 0,30,0 "
                          "--res 8x6 --scene still-life --out " + dir + "/rig.json",
                      &log),
            0)
      << log;
  const Dataset captured = ReadDataset(dir + "/set"), rig = ReadDataset(dir + "/rig.json", false);
  ASSERT_EQ(captured.frames.size(), 7u);
  ASSERT_EQ(rig.frames.size(), captured.frames.size());
  for (size_t i = 0; i < rig.frames.size(); ++i) {
    EXPECT_TRUE(rig.frames[i].camera.worldFromCamera.isApprox(captured.frames[i].camera.worldFromCamera, 1e-12)) << i;
    EXPECT_EQ(rig.frames[i].camera.width, 8);
    EXPECT_NEAR(rig.frames[i].camera.fy, captured.frames[i].camera.fy, 1e-9) << i;
  }
  EXPECT_EQ(rig.testFiles, captured.testFiles);
  const nlohmann::json r = ReadJson(dir + "/rig.json")["rig"], c = ReadJson(dir + "/set/transforms.json")["rig"];
  EXPECT_EQ(r["center"], c["center"]);  // framed by the same built-in scene's bounds
  EXPECT_EQ(r["scene_bounds"], c["scene_bounds"]);
  // The built-in name frames like the exported file.
  ASSERT_EQ(test::Run(test::SmoeBinary() + " scene export still-life " + dir + "/still-life.glb", &log), 0) << log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " rig sphere --inward --count 5 --scene " + dir + "/still-life.glb --out " +
                          dir + "/file.json",
                      &log),
            0)
      << log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " rig sphere --inward --count 5 --scene still-life --out " + dir + "/name.json",
                      &log),
            0)
      << log;
  EXPECT_EQ(ReadJson(dir + "/file.json")["rig"], ReadJson(dir + "/name.json")["rig"]);
}

TEST(RigCli, BadFlagsFailNamingTheFlag) {
  const std::string dir = test::TempDir();
  struct Case {
    std::string args, expect;
  };
  for (const Case& c : std::vector<Case>{
           // Parsing in the CLI; the library's own checks (tests/capture/rig_test.cpp) once.
           {"plane --grid 3y4", "--grid"},
           {"sphere --center 1,2", "--center"},
           {"donut", "donut"},
           {"orbit --count 4 --holdout 9", "--holdout"},
           // 0 used to mean the default silently (42 cameras for a sphere).
           {"sphere --count 0", "--count 0 must be a positive number of cameras"},
           {"random --count -2", "--count -2 must be a positive number of cameras"},
       }) {
    std::string log;
    const std::string out = dir + "/bad.json";
    EXPECT_NE(test::Run(test::SmoeBinary() + " rig " + c.args + " --out " + out, &log), 0) << c.args;
    EXPECT_NE(log.find(c.expect), std::string::npos) << c.args << ": " << log;
    EXPECT_FALSE(std::filesystem::exists(out)) << c.args;
  }
  std::string log;
  EXPECT_NE(test::Run(test::SmoeBinary() + " rig sphere --scene " + dir + "/missing.glb --out " + dir + "/x.json", &log), 0);
  EXPECT_NE(log.find("missing.glb"), std::string::npos) << log;
}

TEST(RigCli, HelpDocumentsTheDirections) {
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " rig --help", &log), 0);
  EXPECT_NE(log.find("--inward"), std::string::npos);
  EXPECT_NE(log.find("outward"), std::string::npos);
  EXPECT_NE(log.find("--holdout"), std::string::npos);
}

TEST(RigCliAsset, SceneFramesTheDefaults) {
  const std::string out = test::TempDir() + "/duck.json";
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " rig sphere --inward --scene " + test::AssetPath("Duck/Duck.glb") +
                          " --out " + out,
                      &log),
            0)
      << log;
  const nlohmann::json j = ReadJson(out);
  const auto& b = j["rig"]["scene_bounds"];
  double diag2 = 0;
  for (int k = 0; k < 3; ++k) diag2 += std::pow(b["max"][k].get<double>() - b["min"][k].get<double>(), 2);
  EXPECT_NEAR(j["rig"]["radius"].get<double>(), 2.5 * 0.5 * std::sqrt(diag2), 1e-4);
  EXPECT_NEAR(j["rig"]["center"][1].get<double>(), 0.5 * (b["max"][1].get<double>() + b["min"][1].get<double>()), 1e-4);
  EXPECT_NE(j["scene"].get<std::string>().find("Duck.glb"), std::string::npos);
}

}  // namespace
}  // namespace smoe
