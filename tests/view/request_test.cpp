#include "smoe/view/request.h"

#include <gtest/gtest.h>

#include <cmath>

#include "smoe/core/error.h"
#include "test_util.h"

namespace smoe {
namespace {
using test::ErrorOf;
using Query = std::vector<std::pair<std::string, std::string>>;

std::vector<NamedCamera> Cameras() {
  return {{"0007", LookAtCamera(Vec3d(0, 0, 3), Vec3d(0, 0, 0), Vec3d(0, 1, 0), 0.7, 64, 48)}};
}

std::string ErrorFor(const Query& q) {
  return ErrorOf([&] { ParseFrameRequest(q, Cameras(), RenderMethod::Smoe, ViewLimits{}); });
}

TEST(FrameRequest, AFreeCameraAsTheFlagsWouldMakeIt) {
  const FrameRequest r = ParseFrameRequest({{"eye", "1,2,3"}, {"look_at", "0,0.5,0"}, {"up", "0,1,0"}, {"fov", "40"},
                                            {"res", "320x200"}, {"format", "png"}, {"method", "ulr"}, {"cull", "object"},
                                            {"quality", "70"}},
                                           Cameras(), RenderMethod::Smoe, ViewLimits{});
  const Camera want = LookAtCamera(Vec3d(1, 2, 3), Vec3d(0, 0.5, 0), Vec3d(0, 1, 0), 40 * kPi / 180, 320, 200);
  EXPECT_EQ(r.camera.width, 320);
  EXPECT_EQ(r.camera.height, 200);
  EXPECT_DOUBLE_EQ(r.camera.fy, want.fy);
  EXPECT_LT((r.camera.worldFromCamera - want.worldFromCamera).norm(), 1e-15);
  EXPECT_EQ(r.format, "png");
  EXPECT_EQ(r.quality, 70);
  EXPECT_EQ(r.method, RenderMethod::Ulr);
  EXPECT_EQ(r.cull, CullMode::kObject);
  // Defaults: up +Y, 50 degrees, 512x512, JPEG, the server's method.
  const FrameRequest d = ParseFrameRequest({{"eye", "1,2,3"}, {"look_at", "0,0,0"}}, Cameras(), RenderMethod::Points, ViewLimits{});
  EXPECT_EQ(d.camera.width, 512);
  EXPECT_EQ(d.format, "jpeg");
  EXPECT_EQ(d.method, RenderMethod::Points);
  EXPECT_NEAR(PoseOf(d.camera).fovDeg, 50, 1e-9);
}

TEST(FrameRequest, ADataSetCameraKeepsItsPoseAndScalesToRes) {
  FrameRequest r = ParseFrameRequest({{"camera", "0007"}}, Cameras(), RenderMethod::Smoe, ViewLimits{});
  EXPECT_EQ(r.cameraName, "0007");
  EXPECT_EQ(r.camera.width, 64);
  r = ParseFrameRequest({{"camera", "0007"}, {"res", "128x96"}}, Cameras(), RenderMethod::Smoe, ViewLimits{});
  EXPECT_EQ(r.camera.width, 128);
  EXPECT_DOUBLE_EQ(r.camera.fy, 2 * Cameras()[0].camera.fy);
  const CameraPose p = PoseOf(Cameras()[0].camera);
  EXPECT_LT((p.eye - Vec3d(0, 0, 3)).norm(), 1e-12);
  EXPECT_LT((p.lookAt - Vec3d(0, 0, 2)).norm(), 1e-12);
  EXPECT_NEAR(p.fovDeg, 0.7 * 180 / kPi, 1e-9);
}

TEST(FrameRequest, BadValuesAreRefusedWithTheirName) {
  const Query cam = {{"eye", "1,1,1"}, {"look_at", "0,0,0"}};
  const auto with = [&](const std::string& k, const std::string& v) {
    Query q = cam;
    for (auto& kv : q)
      if (kv.first == k) kv.second = v;
    if (k != "eye" && k != "look_at") q.push_back({k, v});
    return ErrorFor(q);
  };
  EXPECT_NE(with("eye", "nan,0,0").find("eye: 'nan' is not a finite number"), std::string::npos);
  EXPECT_NE(with("eye", "1e999,0,0").find("eye"), std::string::npos);
  EXPECT_NE(with("eye", "1,2").find("three numbers"), std::string::npos);
  EXPECT_NE(with("eye", "1,2,3,4").find("three numbers"), std::string::npos);
  EXPECT_NE(with("look_at", "1,1,1").find("the same point as eye"), std::string::npos);
  EXPECT_NE(with("up", "1,1,1").find("along the viewing direction"), std::string::npos);
  EXPECT_NE(with("up", "0,0,0").find("must not be zero"), std::string::npos);
  EXPECT_NE(with("fov", "180").find("fov"), std::string::npos);
  EXPECT_NE(with("res", "99999x100").find("res: 99999 must be a whole number in [1, 3840]"), std::string::npos);
  EXPECT_NE(with("res", "0x100").find("res"), std::string::npos);
  EXPECT_NE(with("res", "512").find("WxH"), std::string::npos);
  EXPECT_NE(with("res", "51.5x100").find("whole number"), std::string::npos);
  EXPECT_NE(with("format", "gif").find("format: 'gif' must be jpeg or png"), std::string::npos);
  EXPECT_NE(with("quality", "0").find("quality"), std::string::npos);
  EXPECT_NE(with("method", "splat").find("method: unknown render method 'splat'"), std::string::npos);
  EXPECT_NE(with("cull", "all").find("cull"), std::string::npos);
  EXPECT_NE(with("path", "/etc/passwd").find("unknown parameter 'path'"), std::string::npos);
  Query twice = cam;
  twice.push_back({"eye", "2,2,2"});
  EXPECT_NE(ErrorFor(twice).find("eye: given twice"), std::string::npos);
  EXPECT_NE(ErrorFor({{"eye", "1,1,1"}}).find("eye and look_at are needed"), std::string::npos);
  EXPECT_NE(ErrorFor({{"camera", "nope"}}).find("no camera named 'nope'"), std::string::npos);
  EXPECT_NE(ErrorFor({{"camera", "0007"}, {"eye", "1,1,1"}}).find("not with camera=NAME"), std::string::npos);
  ViewLimits small;
  small.maxWidth = 32;
  EXPECT_NE(ErrorOf([&] { ParseFrameRequest({{"camera", "0007"}}, Cameras(), RenderMethod::Smoe, small); })
                .find("larger than the server's limit"),
            std::string::npos);
}

}  // namespace
}  // namespace smoe
