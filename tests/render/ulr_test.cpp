#include "smoe/render/ulr.h"

#include <gtest/gtest.h>

#include <cmath>

#include "smoe/capture/capture.h"
#include "smoe/core/error.h"
#include "smoe/core/rng.h"
#include "smoe/io/image.h"
#include "smoe/scene/builtin.h"
#include "smoe/scene/mesh_gen.h"

namespace smoe {
namespace {

TrainingView Tv(const Camera& c, std::vector<float> rgb) {
  TrainingView t;
  t.camera = c;
  t.rgb = std::move(rgb);
  return t;
}

Camera Around(const Scene& s, double angle, int w, int h) {
  const Bounds3f b = s.Bounds();
  const Vec3d c = b.Center().cast<double>();
  const Vec3d eye = c + 1.3 * b.Diagonal() * Vec3d(std::sin(angle), 0.6, std::cos(angle)).normalized();
  return LookAtCamera(eye, c, Vec3d(0, 1, 0), 0.8, w, h);
}

std::vector<TrainingView> Capture(const Scene& s, const RayCaster& rc, const std::vector<Camera>& cams) {
  std::vector<TrainingView> v;
  CaptureParams cp;
  cp.spp = 1;
  for (size_t i = 0; i < cams.size(); ++i) {
    const CaptureImage img = RenderView(s, rc, cams[i], cp, i);
    v.push_back(Tv(cams[i], img.rgb));
  }
  return v;
}

TEST(Ulr, ViewAtATrainingCameraReproducesItsImage) {
  const Scene scene = MakeBuiltinScene("tiny");
  const RayCaster rc(scene);
  const std::vector<Camera> cams = {Around(scene, 0.0, 48, 40), Around(scene, 0.5, 48, 40), Around(scene, -0.6, 48, 40)};
  const auto train = Capture(scene, rc, cams);
  for (bool nearest : {false, true}) {
    UlrParams p;
    p.nearest = nearest;
    const RenderedImage img = RenderUlr(train, rc, cams[1], p);
    int hits = 0, close = 0;
    for (int i = 0; i < 48 * 40; ++i) {
      const auto ray = GenerateRay(cams[1], Vec2d(i % 48 + 0.5, i / 48 + 0.5));
      if (!rc.Intersect(*ray)) continue;
      ++hits;
      bool ok = true;
      for (int c = 0; c < 3; ++c) ok = ok && std::abs(int(img.rgb[3 * i + c]) - int(ToByte(train[1].rgb[3 * i + c]))) <= 1;
      close += ok;
    }
    EXPECT_GT(hits, 300);
    EXPECT_GE(close, 0.99 * hits) << "nearest " << nearest;
  }
}

// The baselines' background is what preprocess estimates: the median of the training pixels
// whose rays miss the proxy (here a uniform colour around the tiny scene, with noise on the
// object's pixels that must not move it).
TEST(Ulr, BackgroundIsTheMedianOfTheTrainingMisses) {
  const Scene scene = MakeBuiltinScene("tiny");
  const RayCaster rc(scene);
  const Vec3f background(0.2f, 0.4f, 0.6f);
  std::vector<TrainingView> train;
  int misses = 0;
  Rng rng(3);
  for (int i = 0; i < 3; ++i) {
    const Camera cam = Around(scene, 0.7 * i, 24, 20);
    std::vector<float> rgb(24 * 20 * 3);
    for (int p = 0; p < 24 * 20; ++p) {
      const bool hit = rc.Intersect(*GenerateRay(cam, Vec2d(p % 24 + 0.5, p / 24 + 0.5))).has_value();
      misses += !hit;
      for (int c = 0; c < 3; ++c) rgb[3 * size_t(p) + size_t(c)] = hit ? rng.Uniform() : background[c];
    }
    train.push_back(Tv(cam, rgb));
  }
  ASSERT_GT(misses, 24 * 20);
  const Vec3f b = EstimateBackground(train, rc, false);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(b[c], background[c], 0.5 / 65535 + 1e-7) << c;
  // Rendered misses take it (not black), and so do hits that no camera sees.
  UlrParams p;
  p.background = b;
  const RenderedImage img = RenderUlr(train, rc, Around(scene, 2.5, 24, 20), p);
  int bg = 0;
  for (int px = 0; px < 24 * 20; ++px)
    bg += img.rgb[3 * size_t(px)] == ToByte(b[0]) && img.rgb[3 * size_t(px) + 2] == ToByte(b[2]);
  EXPECT_GT(bg, 24 * 20 / 4);
  // No miss at all: black.
  const RayCaster none(Scene{});
  std::vector<TrainingView> one = {train[0]};
  one[0].depthMeters.assign(24 * 20, 1.f);
  EXPECT_EQ(EstimateBackground(one, none, true), Vec3f::Zero());
}

TEST(Ulr, WeightsSumToOneAndAreAtMostK) {
  const Scene scene = MakeBuiltinScene("tiny");
  const RayCaster rc(scene);
  std::vector<Camera> cams;
  for (int i = 0; i < 8; ++i) cams.push_back(Around(scene, 0.4 * i, 16, 16));
  std::vector<TrainingView> train;
  for (const Camera& c : cams) train.push_back(Tv(c, std::vector<float>(16 * 16 * 3, 0.5f)));
  const Camera view = Around(scene, 0.9, 32, 32);
  UlrParams p;
  p.k = 3;
  int tested = 0;
  for (int i = 0; i < 32 * 32; i += 7) {
    const auto ray = GenerateRay(view, Vec2d(i % 32 + 0.5, i / 32 + 0.5));
    const auto hit = rc.Intersect(*ray);
    if (!hit) continue;
    const auto w = UlrWeights(train, rc, hit->position.cast<double>(), view.Center(), p);
    if (w.empty()) continue;
    double sum = 0;
    for (const auto& [v, wi] : w) {
      EXPECT_GE(wi, 0.0);
      sum += wi;
    }
    EXPECT_NEAR(sum, 1.0, 1e-12);
    EXPECT_LE(w.size(), 3u);
    ++tested;
  }
  EXPECT_GT(tested, 20);
}

// A floor and a box above it.
Scene FloorAndBox() {
  Scene s;
  Object floor, box;
  floor.path = "floor";
  floor.mesh = MakePlane(4.f, 4.f, 2, 2);
  box.path = "box";
  box.mesh = MakeBox(Vec3f(0.4f, 0.4f, 0.4f));
  TransformMesh(box.mesh, TranslationMatrix(Vec3d(0, 1, 0)));
  s.objects = {floor, box};
  return s;
}

TEST(Ulr, OccludedCameraGetsNoWeight) {
  // A floor and a box above it; camera A sees the floor point x only through the box.
  const Scene s = FloorAndBox();
  const RayCaster rc(s);
  const Vec3d x(0, 0, 0);
  const Camera a = LookAtCamera(Vec3d(0, 3, 0.01), x, Vec3d(0, 0, -1), 0.6, 32, 32);    // straight above: blocked
  const Camera b = LookAtCamera(Vec3d(2, 2, 0), x, Vec3d(0, 1, 0), 0.6, 32, 32);        // from the side: clear
  std::vector<TrainingView> train = {Tv(a, std::vector<float>(32 * 32 * 3, 1.f)), Tv(b, std::vector<float>(32 * 32 * 3, 0.f))};
  UlrParams p;
  const auto w = UlrWeights(train, rc, x, Vec3d(0, 3, 0.5), p);  // the viewer is near camera A
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].first, 1);
  EXPECT_DOUBLE_EQ(w[0].second, 1.0);
}

std::vector<TrainingView> CaptureWithDepth(const Scene& s, const RayCaster& rc, const std::vector<Camera>& cams,
                                           std::vector<std::vector<float>>* depths = nullptr) {
  std::vector<TrainingView> v;
  CaptureParams cp;
  cp.spp = 1;
  for (size_t i = 0; i < cams.size(); ++i) {
    CaptureImage img = RenderView(s, rc, cams[i], cp, i);
    if (depths) depths->push_back(img.depth);
    TrainingView t = Tv(cams[i], img.rgb);
    t.depthMeters = img.depth;
    v.push_back(std::move(t));
  }
  return v;
}

TEST(Ulr, DepthOracleAtATrainingCameraReproducesItsImageWithoutTheProxy) {
  const Scene scene = MakeBuiltinScene("tiny");
  const RayCaster rc(scene);
  const Scene none;
  const RayCaster empty(none);  // the oracle never looks at the proxy
  const std::vector<Camera> cams = {Around(scene, 0.0, 48, 40), Around(scene, 0.5, 48, 40), Around(scene, -0.6, 48, 40)};
  std::vector<std::vector<float>> depths;
  const auto train = CaptureWithDepth(scene, rc, cams, &depths);
  UlrParams p;
  p.depthGeometry = true;
  DepthGeometry dg;
  dg.depthMeters = &depths[1];
  const RenderedImage img = RenderUlr(train, empty, cams[1], p, dg);
  int hits = 0, close = 0;
  for (int i = 0; i < 48 * 40; ++i) {
    if (!(depths[1][i] > 0)) continue;
    ++hits;
    bool ok = true;
    for (int c = 0; c < 3; ++c) ok = ok && std::abs(int(img.rgb[3 * i + c]) - int(ToByte(train[1].rgb[3 * i + c]))) <= 1;
    close += ok;
  }
  EXPECT_GT(hits, 300);
  EXPECT_GE(close, 0.99 * hits);
  EXPECT_EQ(img.hitPixels, hits) << "every pixel with depth is shaded, the others are background";
  // Without the view's depth map the oracle refuses.
  EXPECT_THROW(RenderUlr(train, empty, cams[1], p, DepthGeometry{}), Error);
}

TEST(Ulr, DepthOracleGivesAnOccludedCameraNoWeight) {
  const Scene s = FloorAndBox();
  const RayCaster rc(s);
  const Scene none;
  const RayCaster empty(none);
  const Vec3d x(0, 0, 0);
  const Camera a = LookAtCamera(Vec3d(0, 3, 0.01), x, Vec3d(0, 0, -1), 0.6, 32, 32);
  const Camera b = LookAtCamera(Vec3d(2, 2, 0), x, Vec3d(0, 1, 0), 0.6, 32, 32);
  const auto train = CaptureWithDepth(s, rc, {a, b});
  UlrParams p;
  p.depthGeometry = true;
  const auto w = UlrWeights(train, empty, x, Vec3d(0, 3, 0.5), p);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0].first, 1);
}

}  // namespace
}  // namespace smoe
