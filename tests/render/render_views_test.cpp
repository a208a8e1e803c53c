// The render stage's library entry (render/render_views.h): one frame from a ViewRenderer is the
// image RenderViews writes, timing.json has its fields, and bad parameters name the setting.
#include "smoe/render/render_views.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "smoe/capture/capture.h"
#include "smoe/capture/rig.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/io/image.h"
#include "smoe/scene/builtin.h"
#include "test_util.h"

namespace smoe {
namespace {
using test::ErrorOf;

TEST(RenderViews, AFrameOfTheRendererIsTheImageWritten) {
  // A small captured data set of the built-in tiny scene, its own proxy.
  const std::string dir = test::TempDir();
  RigParams rig;
  rig.type = RigType::Sphere;
  rig.count = 8;
  rig.holdout = 2;
  rig.inward = true;
  rig.width = 32, rig.height_px = 24;
  const Scene scene = MakeBuiltinScene("tiny");
  CaptureParams cp;
  cp.spp = 1;
  CaptureViews(scene, MakeRig(rig, scene.Bounds()), cp, dir + "/ds");
  const Dataset ds = ReadDataset(dir + "/ds");
  std::vector<NamedCamera> views;
  for (int f : ds.Split("test")) views.push_back({ds.frames[size_t(f)].name, ds.frames[size_t(f)].camera});
  ASSERT_EQ(views.size(), 2u);
  for (RenderMethod m : {RenderMethod::Ulr, RenderMethod::Nearest}) {
    RenderViewsParams p;
    p.method = m;
    p.proxy = "tiny";
    p.dataset = dir + "/ds";
    const std::string out = dir + "/" + RenderMethodName(m);
    const RenderViewsResult r = RenderViews(p, views, out);
    const auto timing = nlohmann::json::parse(ReadFile(out + "/timing.json"));
    EXPECT_EQ(timing, r.timing);
    EXPECT_EQ(timing["method"], RenderMethodName(m));
    ASSERT_EQ(timing["views"].size(), 2u);
    for (const char* k : {"name", "raycast_ms", "shade_ms", "total_ms", "kernels_per_pixel", "hit_pixels"})
      EXPECT_TRUE(timing["views"][1].contains(k)) << k;
    EXPECT_EQ(timing["size"]["what"], "training images (PNG)");
    EXPECT_NE(r.summary.find("2 views (32x24, " + RenderMethodName(m)), std::string::npos) << r.summary;
    // The viewer's path: one renderer, one camera at a time, the same bytes.
    const std::unique_ptr<ViewRenderer> vr = MakeViewRenderer(p, views);
    for (size_t v = 0; v < views.size(); ++v) {
      const RenderedImage img = vr->Render(views[v].camera, v);
      const ImageF written = ReadImage(out + "/" + views[v].name + ".png");
      ASSERT_EQ(written.pixels.size(), img.rgb.size());
      for (size_t k = 0; k < img.rgb.size(); ++k)
        ASSERT_EQ(uint8_t(std::lround(written.pixels[k] * 255)), img.rgb[k]) << RenderMethodName(m) << " view " << v;
    }
  }
}

TEST(RenderViews, CamerasOfASplitAndOutputsThatWouldOverwriteInputs) {
  // A rig written as a data set, one image file present (only its folder matters).
  const std::string dir = test::TempDir();
  RigParams rig;
  rig.type = RigType::Orbit, rig.count = 5, rig.holdout = 2, rig.width = 16, rig.height_px = 12;
  WriteTransforms(MakeRig(rig), dir + "/ds/transforms.json");
  MakeDirectories(dir + "/ds/images");
  WriteFileAtomically(dir + "/ds/images/0000.png", "");
  const Dataset ds = ReadDataset(dir + "/ds", false);
  const std::vector<NamedCamera> test = SplitViews(ds, "DS", "test", std::pair<int, int>{8, 6});
  ASSERT_EQ(test.size(), 2u);
  EXPECT_EQ(test[1].name, ds.frames[size_t(ds.Split("test")[1])].name);
  EXPECT_EQ(test[1].camera.width, 8);
  EXPECT_EQ(test[1].camera.height, 6);
  EXPECT_NE(ErrorOf([] { SplitViews(Dataset{}, "DS", "test"); }).find("DS: the test split has no cameras"),
            std::string::npos);

  RenderViewsParams p;
  p.method = RenderMethod::Ulr;
  p.training = dir + "/ds";
  EXPECT_EQ(ErrorOf([&] { RefuseOutOverInputs(p, dir + "/renders"); }), "(no error)");
  EXPECT_NE(ErrorOf([&] { RefuseOutOverInputs(p, dir + "/ds/images/"); }).find("is the folder of the images of"),
            std::string::npos);
  p.method = RenderMethod::Points, p.input = dir + "/ds";
  EXPECT_NE(ErrorOf([&] { RefuseOutOverInputs(p, dir + "/./ds"); }).find("is the folder of the input"), std::string::npos);

  for (const char* ours : {"r_0.png", "timing.json", ".tmp-r_0.png"}) EXPECT_TRUE(IsRendersEntry(ours, false)) << ours;
  EXPECT_FALSE(IsRendersEntry("images", true));
  EXPECT_FALSE(IsRendersEntry("notes.txt", false));
}

TEST(RenderViews, ParametersNameWhatIsWrong) {
  const auto errorOf = [](const std::function<void(RenderViewsParams&)>& edit) {
    RenderViewsParams p;
    p.input = "m.smoe";
    p.proxy = "proxy.glb";
    edit(p);
    return ErrorOf([&] { p.Validate(); });
  };
  EXPECT_EQ(errorOf([](RenderViewsParams&) {}), "(no error)");
  EXPECT_NE(errorOf([](RenderViewsParams& p) { p.input.clear(); }).find("needs a MODEL.smoe as INPUT"), std::string::npos);
  EXPECT_NE(errorOf([](RenderViewsParams& p) { p.proxy.clear(); }).find("needs --proxy"), std::string::npos);
  EXPECT_NE(errorOf([](RenderViewsParams& p) { p.method = RenderMethod::Ulr; }).find("takes no INPUT"), std::string::npos);
  EXPECT_NE(errorOf([](RenderViewsParams& p) { p.repeat = 0; }).find("--repeat 0"), std::string::npos);
  EXPECT_NE(errorOf([](RenderViewsParams& p) { p.jpeg = 50; }).find("--jpeg is for"), std::string::npos);
  EXPECT_NE(errorOf([](RenderViewsParams& p) { p.depthOracle = true; }).find("--geometry depth is for"), std::string::npos);
  EXPECT_NE(errorOf([](RenderViewsParams& p) {
              p.method = RenderMethod::Nearest;
              p.input.clear();
            }).find("needs --training"),
            std::string::npos);
  for (RenderMethod m : {RenderMethod::Smoe, RenderMethod::Points, RenderMethod::Ulr, RenderMethod::Nearest})
    EXPECT_EQ(ParseRenderMethod(RenderMethodName(m)), m);
  EXPECT_NE(ErrorOf([] { ParseRenderMethod("splat"); }).find("expected smoe, points, ulr or nearest"), std::string::npos);
}

}  // namespace
}  // namespace smoe
