#include "smoe/render/smoe_render.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "smoe/capture/capture.h"
#include "smoe/capture/rig.h"
#include "smoe/core/rng.h"
#include "smoe/io/dataset.h"
#include "smoe/io/image.h"
#include "smoe/scene/builtin.h"
#include "smoe/scene/mesh_gen.h"
#include "test_util.h"

namespace smoe {
namespace {

// A kernel at (x, d) with isotropic spreads and colour c0 + gain * (x - mu_x) in red.
Kernel MakeKernel(const Vec3d& x, const Vec3d& d, const Vec3d& c0, double sx, double sd, double gainR = 0,
                  double prior = 1) {
  Kernel k;
  k.prior = prior;
  k.mean << x, d, c0;
  k.cov.setZero();
  for (int i = 0; i < 3; ++i) k.cov(i, i) = sx * sx, k.cov(3 + i, 3 + i) = sd * sd;
  // Colour red = c0 + gainR * (x0 - mu0): cov(c_r, x0) = gainR sx^2, var(c_r) = gainR^2 sx^2 + eps.
  k.cov(6, 0) = k.cov(0, 6) = gainR * sx * sx;
  k.cov(6, 6) = gainR * gainR * sx * sx + 1e-6;
  k.cov(7, 7) = k.cov(8, 8) = 1e-6;
  return k;
}

Scene PlaneScene() {
  Scene s;
  Object o;
  o.path = "plane";
  o.mesh = MakePlane(2.f, 2.f, 4, 4);
  s.objects.push_back(o);
  return s;
}

// A camera that frames the whole scene from direction `from`.
Camera Framing(const Scene& scene, const Vec3d& from, int w, int h, double fov = 0.9) {
  const Bounds3f b = scene.Bounds();
  const Vec3d c = b.Center().cast<double>();
  return LookAtCamera(c + 1.2 * b.Diagonal() * from.normalized(), c, Vec3d(0, 1, 0), fov, w, h);
}

Camera TopCamera(int w, int h) { return LookAtCamera(Vec3d(0, 2, 0.001), Vec3d(0, 0, 0), Vec3d(0, 0, -1), 0.9, w, h); }

TEST(SmoeRender, SingleKernelRendersItsAnalyticColourOnAPlane) {
  const Scene scene = PlaneScene();
  const RayCaster caster(scene);
  Model m;
  m.objects.resize(1);
  m.objects[0].name = "plane";
  m.objects[0].samples = 1;
  m.objects[0].kernels.push_back(MakeKernel(Vec3d(0, 0, 0), Vec3d(0, 1, 0), Vec3d(0.5, 0.3, 0.2), 0.5, 0.5, 0.4));
  SmoeRenderParams p;
  p.regression.lambertianFallback = false;
  const PreparedModel pm = PrepareModel(m, p.regression);
  const Camera cam = TopCamera(64, 64);
  const RenderedImage img = RenderSmoe(pm, caster, MatchObjects({"plane"}, {"plane"}), cam, p);
  int checked = 0;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      const auto ray = GenerateRay(cam, Vec2d(x + 0.5, y + 0.5));
      const auto hit = caster.Intersect(*ray);
      if (!hit) continue;
      const double want = std::clamp(0.5 + 0.4 * hit->position[0], 0.0, 1.0);
      EXPECT_NEAR(img.rgb[3 * (y * 64 + x)], ToByte(float(want)), 1) << x << "," << y;
      EXPECT_NEAR(img.rgb[3 * (y * 64 + x) + 1], ToByte(0.3f), 1);
      ++checked;
    }
  EXPECT_GT(checked, 1000);
  EXPECT_EQ(img.hitPixels, checked);
}

Model SurfaceModel(const Scene& scene, const RayCaster& caster, int perObject, uint64_t seed) {
  Model m;
  m.objects.resize(scene.objects.size());
  for (size_t o = 0; o < scene.objects.size(); ++o) m.objects[o].name = scene.objects[o].path, m.objects[o].samples = 100;
  Rng rng(seed);
  const Bounds3f b = scene.Bounds();
  const Vec3d c = b.Center().cast<double>();
  const double r = 0.5 * b.Diagonal();
  int guard = 0;
  while (guard++ < 200000) {
    bool full = true;
    for (const auto& mo : m.objects) full = full && static_cast<int>(mo.kernels.size()) >= perObject;
    if (full) break;
    const Vec3d dir = Vec3d(rng.Normal(), rng.Normal(), rng.Normal()).normalized();
    const Vec3d origin = c - 3 * r * dir;
    const auto hit = caster.Intersect(Ray{origin, dir});
    if (!hit || static_cast<int>(m.objects[hit->objectId].kernels.size()) >= perObject) continue;
    const Vec3d col(rng.UniformDouble(), rng.UniformDouble(), rng.UniformDouble());
    m.objects[hit->objectId].kernels.push_back(MakeKernel(hit->position.cast<double>(), -dir, col, r * 0.05, 0.3,
                                                          rng.UniformDouble() - 0.5, 0.5 + rng.UniformDouble()));
  }
  for (auto& mo : m.objects) {
    double t = 0;
    for (auto& k : mo.kernels) t += k.prior;
    for (auto& k : mo.kernels) k.prior /= t;
  }
  return m;
}

TEST(SmoeRender, BvhEqualsObjectWithinOneLevelOnBuiltinScenes) {
  for (const std::string name : {"tiny", "still-life"}) {
    const Scene scene = MakeBuiltinScene(name);
    const RayCaster caster(scene);
    const Model m = SurfaceModel(scene, caster, 300, 3);
    RigParams rp;
    rp.type = RigType::Sphere;
    rp.count = 3;
    rp.inward = true;
    rp.width = rp.height_px = 48;
    const Bounds3f b = scene.Bounds();
    rp.center = b.Center().cast<double>();
    rp.radius = 1.3 * b.Diagonal();
    const std::vector<std::string> names = scene.ObjectNames();
    std::vector<std::string> mnames;
    for (const auto& mo : m.objects) mnames.push_back(mo.name);
    const std::vector<int> map = MatchObjects(names, mnames);
    for (bool lamb : {true, false}) {
      SmoeRenderParams pb, po;
      pb.regression.lambertianFallback = po.regression.lambertianFallback = lamb;
      po.regression.cull = CullMode::kObject;
      const PreparedModel pm = PrepareModel(m, pb.regression);
      int64_t evalsB = 0, evalsO = 0;
      for (const Frame& f : MakeRig(rp).frames) {
        const Camera& cam = f.camera;
        const RenderedImage a = RenderSmoe(pm, caster, map, cam, pb);
        const RenderedImage o = RenderSmoe(pm, caster, map, cam, po);
        evalsB += a.stats.kernelEvals, evalsO += o.stats.kernelEvals;
        ASSERT_GT(a.hitPixels, 100);
        for (size_t i = 0; i < a.rgb.size(); ++i) ASSERT_LE(std::abs(int(a.rgb[i]) - int(o.rgb[i])), 1) << name << " " << i;
      }
      EXPECT_LT(evalsB, evalsO) << name;
    }
  }
}

TEST(SmoeRender, KernelsOfOneObjectNeverChangePixelsOfAnother) {
  const Scene scene = MakeBuiltinScene("tiny");
  ASSERT_GE(scene.objects.size(), 2u);
  const RayCaster caster(scene);
  Model m = SurfaceModel(scene, caster, 40, 5);
  std::vector<std::string> mn;
  for (const auto& mo : m.objects) mn.push_back(mo.name);
  const std::vector<int> map = MatchObjects(scene.ObjectNames(), mn);
  const Camera cam = Framing(scene, Vec3d(0.3, 0.5, 1), 64, 64);
  SmoeRenderParams p;
  const RenderedImage a = RenderSmoe(PrepareModel(m, p.regression), caster, map, cam, p);
  for (auto& k : m.objects[0].kernels) k.mean.tail<3>() = Vec3d(1, 0, 1) - k.mean.tail<3>();  // recolour object 0
  const RenderedImage b = RenderSmoe(PrepareModel(m, p.regression), caster, map, cam, p);
  int other = 0, changed = 0;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      const auto hit = caster.Intersect(*GenerateRay(cam, Vec2d(x + 0.5, y + 0.5)));
      const size_t i = 3 * static_cast<size_t>(y * 64 + x);
      const bool same = a.rgb[i] == b.rgb[i] && a.rgb[i + 1] == b.rgb[i + 1] && a.rgb[i + 2] == b.rgb[i + 2];
      if (hit && hit->objectId != 0) {
        EXPECT_TRUE(same);
        ++other;
      }
      if (hit && hit->objectId == 0 && !same) ++changed;
    }
  EXPECT_GT(other, 50);
  EXPECT_GT(changed, 50);
}

TEST(SmoeRender, NoEmptyPixelOnAHitObjectFarFromItsKernels) {
  // Kernels only near one corner of the plane; every hit pixel still gets their (red) colour.
  const Scene scene = PlaneScene();
  const RayCaster caster(scene);
  Model m;
  m.objects.resize(1);
  m.objects[0].name = "plane";
  m.objects[0].samples = 1;
  for (int i = 0; i < 20; ++i)
    m.objects[0].kernels.push_back(
        MakeKernel(Vec3d(-0.9 + 0.01 * i, 0, -0.9), Vec3d(0, 1, 0), Vec3d(0.9, 0.1, 0.1), 0.01, 0.2, 0, 0.05));
  SmoeRenderParams p;
  p.background = Vec3f(0, 0, 1);
  const RenderedImage img = RenderSmoe(PrepareModel(m, p.regression), caster, {0}, TopCamera(48, 48), p);
  int hits = 0;
  for (size_t i = 0; i < img.rgb.size(); i += 3)
    if (img.rgb[i + 2] != 255) {
      ++hits;
      EXPECT_NEAR(img.rgb[i], ToByte(0.9f), 1);
    }
  EXPECT_EQ(hits, img.hitPixels);
  EXPECT_GT(hits, 1000);
}

TEST(SmoeRender, FisheyeCoverageMatchesTheCaptureCamera) {
  const Scene scene = MakeBuiltinScene("tiny");
  const RayCaster caster(scene);
  const Model m = SurfaceModel(scene, caster, 20, 7);
  Camera cam = Framing(scene, Vec3d(0.2, 0.4, 1), 64, 64, 1.0);
  cam.model = CameraModel::Equidistant;
  cam.fisheyeFov = 2.0;
  cam.fx = cam.fy = 32.0;  // r = fx theta: the image circle (theta = 1) touches the borders
  SmoeRenderParams p;
  p.background = Vec3f(0, 0, 1);
  std::vector<std::string> mn;
  for (const auto& mo : m.objects) mn.push_back(mo.name);
  const RenderedImage img = RenderSmoe(PrepareModel(m, p.regression), caster, MatchObjects(scene.ObjectNames(), mn), cam, p);
  CaptureParams cp;
  cp.spp = 1;
  const CaptureImage ref = RenderView(scene, caster, cam, cp, 0);
  int hits = 0;
  for (int i = 0; i < 64 * 64; ++i) {
    const bool rendered = !(img.rgb[3 * i] == 0 && img.rgb[3 * i + 1] == 0 && img.rgb[3 * i + 2] == 255);
    EXPECT_EQ(rendered, ref.ids[i] > 0) << i;
    hits += ref.ids[i] > 0;
  }
  EXPECT_EQ(hits, img.hitPixels);
  EXPECT_GT(hits, 100);
}

TEST(SmoeRender, MissingObjectsGetTheBackgroundAndAWarning) {
  // Proxy has plane + box; the model has plane + "gone": box pixels are background.
  Scene scene = PlaneScene();
  Object box;
  box.path = "box";
  box.mesh = MakeBox(Vec3f(0.5f, 0.5f, 0.5f));
  TransformMesh(box.mesh, TranslationMatrix(Vec3d(0, 0.3, 0)));
  scene.objects.push_back(box);
  const RayCaster caster(scene);
  Model m;
  m.objects.resize(2);
  m.objects[0].name = "plane";
  m.objects[1].name = "gone";
  m.objects[0].samples = m.objects[1].samples = 1;
  m.objects[0].kernels.push_back(MakeKernel(Vec3d(0, 0, 0), Vec3d(0, 1, 0), Vec3d(0.2, 0.9, 0.2), 1, 1));
  m.objects[1].kernels.push_back(MakeKernel(Vec3d(0, 0, 0), Vec3d(0, 1, 0), Vec3d(0.9, 0.2, 0.2), 1, 1));
  const std::vector<int> map = MatchObjects(scene.ObjectNames(), {"plane", "gone"}, false);
  EXPECT_EQ(map, (std::vector<int>{0, -1}));
  SmoeRenderParams p;
  p.background = Vec3f(0, 0, 1);
  const Camera cam = TopCamera(32, 32);
  const RenderedImage img = RenderSmoe(PrepareModel(m, p.regression), caster, map, cam, p);
  const size_t centre = 3 * (16 * 32 + 16);  // looks at the box top
  EXPECT_EQ(img.rgb[centre + 2], 255);
  EXPECT_EQ(img.rgb[centre], 0);
  EXPECT_EQ(img.rgb[0 + 1], ToByte(0.9f));  // a corner sees the plane
}

// Golden render: a fixed synthetic model on the tiny scene against scenes/golden/.
TEST(SmoeRender, GoldenRenderOfTinyScene) {
  const Scene scene = MakeBuiltinScene("tiny");
  const RayCaster caster(scene);
  const Model m = SurfaceModel(scene, caster, 60, 11);
  std::vector<std::string> mn;
  for (const auto& mo : m.objects) mn.push_back(mo.name);
  const Camera cam = Framing(scene, Vec3d(0.5, 0.6, 1), 96, 96);
  SmoeRenderParams p;
  const RenderedImage img = RenderSmoe(PrepareModel(m, p.regression), caster, MatchObjects(scene.ObjectNames(), mn), cam, p);
  const std::string golden = test::SourcePath("scenes/golden/tiny-synthetic-model.png");
  if (std::getenv("SMOE_UPDATE_GOLDEN")) WritePng8(golden, 96, 96, 3, img.rgb);
  ASSERT_TRUE(std::filesystem::exists(golden)) << golden << " missing: run with SMOE_UPDATE_GOLDEN=1";
  const ImageF ref = ReadImage(golden);
  ASSERT_EQ(ref.width, 96);
  double se = 0;
  for (size_t i = 0; i < img.rgb.size(); ++i) {
    const double d = double(img.rgb[i]) - std::round(ref.pixels[i] * 255.0);
    se += d * d;
  }
  const double mse = se / double(img.rgb.size());
  const double psnr = mse > 0 ? 10 * std::log10(255.0 * 255.0 / mse) : 100.0;
  EXPECT_GT(psnr, 45.0);
}

}  // namespace
}  // namespace smoe
