// End-to-end quality floor (issue 21): capture a tiny glossy scene, preprocess, fit with smoe
// fit's defaults, render the held-out views with SMoE and with ULR from the same training views
// and proxy, and compare their foreground PSNR by the evaluation protocol. A quality floor, not a
// timing: it fails when SMoE is not at least kLead above ULR.
#include <gtest/gtest.h>

#include <cmath>

#include "smoe/capture/capture.h"
#include "smoe/capture/rig.h"
#include "smoe/eval/metrics.h"
#include "smoe/fit/fit.h"
#include "smoe/io/image.h"
#include "smoe/preprocess/preprocess.h"
#include "smoe/render/smoe_render.h"
#include "smoe/render/ulr.h"
#include "smoe/scene/mesh_gen.h"
#include "test_util.h"

namespace smoe {
namespace {

// A glossy gold sphere (its highlight moves across it as the viewer moves) and a matte blue one on
// a grey floor, under a point light and the default environment.
Scene GlossyScene() {
  Scene s;
  Material floor, gold, blue;
  floor.name = "floor", floor.baseColorFactor = Vec4f(0.5f, 0.5f, 0.5f, 1), floor.metallicFactor = 0, floor.roughnessFactor = 0.9f;
  gold.name = "gold", gold.baseColorFactor = Vec4f(1.0f, 0.75f, 0.3f, 1), gold.metallicFactor = 1, gold.roughnessFactor = 0.15f;
  blue.name = "blue", blue.baseColorFactor = Vec4f(0.1f, 0.2f, 0.7f, 1), blue.metallicFactor = 0, blue.roughnessFactor = 0.6f;
  s.materials = {floor, gold, blue};
  Object f, a, b;
  f.path = "floor", f.mesh = MakePlane(1.6f, 1.6f, 4, 4);
  SetMaterial(f.mesh, 0);
  a.path = "gold", a.mesh = MakeIcosphere(0.3f, 4);
  TransformMesh(a.mesh, TranslationMatrix(Vec3d(-0.2, 0.3, 0)));
  SetMaterial(a.mesh, 1);
  b.path = "blue", b.mesh = MakeIcosphere(0.15f, 3);
  TransformMesh(b.mesh, TranslationMatrix(Vec3d(0.35, 0.15, 0.25)));
  SetMaterial(b.mesh, 2);
  s.objects = {f, a, b};
  Light l;
  l.name = "key", l.type = LightType::Point, l.position = Vec3f(1.0f, 1.5f, 0.8f), l.intensity = 12.f;
  s.lights = {l};
  return s;
}

// Mean over views of the foreground PSNR (ground truth object ID > 0).
double MeanForegroundPsnr(const Dataset& ds, const std::vector<int>& frames, const std::vector<RenderedImage>& renders) {
  double sum = 0;
  for (size_t i = 0; i < frames.size(); ++i) {
    const FrameImages gt = LoadFrame(ds, frames[i], false, true, false);
    std::vector<uint8_t> a(gt.rgb.size()), fg(gt.objectIds.size());
    for (size_t k = 0; k < a.size(); ++k) a[k] = ToByte(gt.rgb[k]);
    for (size_t k = 0; k < fg.size(); ++k) fg[k] = gt.objectIds[k] > 0;
    sum += Psnr(a.data(), renders[i].rgb.data(), gt.width, gt.height, fg.data());
  }
  return sum / double(frames.size());
}

TEST(Fidelity, SmoeStaysAtUlrOnATinyGlossyScene) {
  // Measured on 2026-12-24: SMoE (2000 kernels, both layers) 27.68 dB, ULR 26.33 dB (+1.35 dB;
  // the base layer alone: 27.49 dB). The floor keeps SMoE at least half a dB above ULR, which
  // leaves room for float differences between CPUs but not for a broken fit or representation.
  constexpr double kLead = 0.5;
  const Scene scene = GlossyScene();
  RigParams rig;
  rig.type = RigType::Sphere;
  rig.count = 48;
  rig.holdout = 6;
  rig.inward = true;
  rig.radius = 2.0;
  rig.center = Vec3d(0, 0.2, 0);
  rig.width = rig.height_px = 64;
  CaptureParams cp;
  cp.spp = 4;
  const std::string dir = test::TempDir();
  const Dataset ds = ReadDataset(CaptureViews(scene, MakeRig(rig, scene.Bounds()), cp, dir + "/ds").root);
  PreprocessParams pp;
  Preprocess(ds, scene, pp, dir + "/samples");
  FitParams fp;
  fp.kernels = 2000;
  const FitResult fit = FitSamples(dir + "/samples", fp);
  const Model model = RoundTrip(fit.model, fp.storage);  // as stored

  const RayCaster caster(scene);
  const std::vector<int> test = ds.Split("test");
  ASSERT_EQ(test.size(), 6u);
  SmoeRenderParams sp;
  sp.background = model.background;
  const PreparedModel pm = PrepareModel(model, sp.regression);
  const std::vector<int> map = MatchObjects(scene.ObjectNames(), [&] {
    std::vector<std::string> names;
    for (const ModelObject& o : model.objects) names.push_back(o.name);
    return names;
  }());
  const std::vector<TrainingView> train = LoadTrainingViews(ds, "train");
  UlrParams up;
  up.background = EstimateBackground(train, caster, false);
  std::vector<RenderedImage> smoe, ulr;
  for (int f : test) {
    smoe.push_back(RenderSmoe(pm, caster, map, ds.frames[size_t(f)].camera, sp));
    ulr.push_back(RenderUlr(train, caster, ds.frames[size_t(f)].camera, up));
  }
  const double ps = MeanForegroundPsnr(ds, test, smoe), pu = MeanForegroundPsnr(ds, test, ulr);
  EXPECT_GT(ps, pu + kLead) << "SMoE " << ps << " dB, ULR " << pu << " dB (foreground, 6 held-out views)";
  EXPECT_GT(model.ResidualKernelCount(), 0);
}

}  // namespace
}  // namespace smoe
