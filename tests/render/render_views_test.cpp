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
