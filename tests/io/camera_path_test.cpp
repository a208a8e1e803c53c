// nerfstudio's camera_path.json (src/io/camera_path.cpp) read as a rig.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "smoe/core/camera.h"
#include "smoe/core/error.h"
#include "smoe/io/dataset.h"
#include "test_util.h"

namespace smoe {
namespace {
using nlohmann::json;
using test::ErrorOf;

// The camera-to-world matrix nerfstudio writes for an eye looking at a target (OpenGL axes:
// columns right, up, back = -forward, eye), flattened row by row.
json LookAt(const Vec3d& eye, const Vec3d& target) {
  const Vec3d back = (eye - target).normalized();
  const Vec3d right = Vec3d(0, 1, 0).cross(back).normalized();
  const Vec3d up = back.cross(right);
  Mat4d m = Mat4d::Identity();
  m.block<3, 1>(0, 0) = right, m.block<3, 1>(0, 1) = up, m.block<3, 1>(0, 2) = back, m.block<3, 1>(0, 3) = eye;
  json flat = json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) flat.push_back(m(r, c));
  return flat;
}

// What nerfstudio's viewer exports: keyframes and timing beside the interpolated path.
json Path(int n) {
  json j = {{"keyframes", json::array()}, {"camera_type", "perspective"}, {"render_height", 90}, {"render_width", 160},
            {"fps", 24},                  {"seconds", 2.0},              {"smoothness_value", 0.5}, {"is_cycle", false},
            {"crop", nullptr}};
  j["camera_path"] = json::array();
  for (int i = 0; i < n; ++i) {
    const double a = 2 * kPi * i / n;
    j["camera_path"].push_back({{"camera_to_world", LookAt(Vec3d(3 * std::sin(a), 1, 3 * std::cos(a)), Vec3d(0, 0.5, 0))},
                                {"fov", 40.0 + i},
                                {"aspect", 160.0 / 90.0}});
  }
  return j;
}

std::string Write(const json& j) {
  const std::string path = test::TempDir() + "/camera_path.json";
  std::ofstream(path) << j.dump(1);
  return path;
}

TEST(CameraPath, GivesTheKeyframeCameras) {
  const Dataset d = ReadDataset(Write(Path(6)), /*requireImages=*/false);
  ASSERT_EQ(d.frames.size(), 6u);
  EXPECT_EQ(d.Split("test").size(), 6u);  // every camera in every split, as a rig's
  for (int i = 0; i < 6; ++i) {
    const Frame& f = d.frames[size_t(i)];
    EXPECT_EQ(f.name, fmt::format("{:05d}", i));  // ns-render's image names
    const Camera& c = f.camera;
    EXPECT_EQ(c.width, 160);
    EXPECT_EQ(c.height, 90);
    // three.js's focal length: the fov is vertical, the aspect does not enter.
    EXPECT_NEAR(c.fy, 45.0 / std::tan((40.0 + i) / 2 * kPi / 180), 1e-9);
    EXPECT_DOUBLE_EQ(c.fx, c.fy);
    const double a = 2 * kPi * i / 6;
    EXPECT_LT((c.Center() - Vec3d(3 * std::sin(a), 1, 3 * std::cos(a))).norm(), 1e-12);
    // The target projects to the image centre.
    const Vec3d target(0, 0.5, 0);
    const Vec3d inCamera = (c.worldFromCamera.inverse() * target.homogeneous()).head<3>();
    const auto px = ProjectDirection(c, inCamera);
    ASSERT_TRUE(px.has_value());
    EXPECT_NEAR(px->x(), 80, 1e-9);
    EXPECT_NEAR(px->y(), 45, 1e-9);
    // Up in the image is up in the world (nerfstudio's y up, as smoe's).
    EXPECT_GT(c.worldFromCamera(1, 1), 0.9);
  }
}

TEST(CameraPath, BadFieldsNameTheFileAndCamera) {
  const auto errorOf = [](const json& j) {
    return ErrorOf([&] { ReadDataset(Write(j), /*requireImages=*/false); });
  };
  json j = Path(2);
  j.erase("render_width");
  EXPECT_NE(errorOf(j).find("render_width"), std::string::npos);
  j = Path(2);
  j["render_height"] = 0;
  EXPECT_NE(errorOf(j).find("render_width x render_height"), std::string::npos);
  j = Path(2);
  j["camera_path"][1]["camera_to_world"].erase(15);
  std::string e = errorOf(j);
  EXPECT_NE(e.find("camera_path[1]: 'camera_to_world' must be a list of 16 numbers"), std::string::npos) << e;
  EXPECT_NE(e.find("camera_path.json"), std::string::npos) << e;
  j = Path(2);
  j["camera_path"][0]["camera_to_world"][3] = "nan";
  EXPECT_NE(errorOf(j).find("camera_to_world[3] is not a finite number"), std::string::npos);
  j = Path(2);
  j["camera_path"][0]["fov"] = 180;
  EXPECT_NE(errorOf(j).find("fov 180 must be in (0, 180)"), std::string::npos);
  j = Path(2);
  j["camera_type"] = "equirectangular";
  EXPECT_NE(errorOf(j).find("camera_type 'equirectangular' is not supported"), std::string::npos);
  j = Path(2);
  j["camera_path"] = json::array();
  EXPECT_NE(errorOf(j).find("non-empty list"), std::string::npos);
  j = Path(2);
  j["camera_path"][0]["camera_to_world"][0] = 0;  // a singular rotation
  EXPECT_NE(errorOf(j).find("camera_path[0]"), std::string::npos);
}

}  // namespace
}  // namespace smoe
