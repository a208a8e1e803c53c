#include "smoe/preprocess/preprocess.h"

#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <numeric>
#include <tuple>

#include "smoe/capture/capture.h"
#include "smoe/capture/rig.h"
#include "smoe/core/error.h"
#include "smoe/core/interrupt.h"
#include "smoe/core/memory.h"
#include "smoe/core/parallel.h"
#include "smoe/core/rng.h"
#include "smoe/io/image.h"
#include "smoe/scene/mesh_gen.h"
#include "test_util.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;
using test::ErrorOf;

constexpr float kSphereRadius = 0.3f;
const Vec3f kSphereCenter(0.f, 0.3f, 0.f);

// A matte plane (y = 0) and a matte sphere resting on it: analytic surfaces to check against.
Scene PlaneAndSphere() {
  Scene s;
  Material plane;
  plane.name = "plane";
  plane.baseColorFactor = Vec4f(0.7f, 0.5f, 0.3f, 1.f);
  plane.metallicFactor = 0.f;
  plane.roughnessFactor = 1.f;
  Material sphere = plane;
  sphere.name = "sphere";
  sphere.baseColorFactor = Vec4f(0.2f, 0.4f, 0.8f, 1.f);
  s.materials = {plane, sphere};
  Object p;
  p.path = "plane";
  p.mesh = MakePlane(2.f, 2.f, 4, 4);
  SetMaterial(p.mesh, 0);
  Object b;
  b.path = "group/sphere";
  b.mesh = MakeIcosphere(kSphereRadius, 5);
  TransformMesh(b.mesh, TranslationMatrix(kSphereCenter.cast<double>()));
  SetMaterial(b.mesh, 1);
  s.objects = {p, b};
  return s;
}

// A small captured data set of the scene (cached per camera model for the whole test run).
// An inward sphere rig around the plane-and-sphere scene.
RigParams InwardSphere(int count, int width, int height) {
  RigParams rig;
  rig.type = RigType::Sphere;
  rig.count = count;
  rig.inward = true;
  rig.radius = 1.6;
  rig.center = Vec3d(0, 0.2, 0);
  rig.width = width, rig.height_px = height;
  return rig;
}

const Dataset& Captured(CameraModel model) {
  static std::map<CameraModel, Dataset> cache;
  auto it = cache.find(model);
  if (it != cache.end()) return it->second;
  static const Scene scene = PlaneAndSphere();
  RigParams rig = InwardSphere(8, 48, 48);
  rig.camera = model;
  rig.rotationDeg = Vec3d(20, 0, 0);
  const Dataset r = MakeRig(rig, scene.Bounds());
  CaptureParams cp;
  cp.spp = 1;
  cp.background = Vec3f(0.1f, 0.2f, 0.3f);
  // No environment light: its Monte Carlo noise would make colours differ between views.
  cp.environmentTop = cp.environmentBottom = Vec3f::Zero();
  const std::string dir = test::TempDir() + "/captured";
  CaptureViews(scene, r, cp, dir);
  return cache[model] = ReadDataset(dir);
}

std::vector<std::tuple<int, Sample>> AllSamples(const std::string& folder) {
  const SamplesIndex index = ReadSamplesIndex(folder);
  std::vector<std::tuple<int, Sample>> out;
  for (size_t b = 0; b < index.blocks.size(); ++b)
    for (const Sample& s : ReadBlock(folder, index, int(b)).samples)
      if (!s.repeat) out.push_back({index.blocks[b].objectId, s});
  return out;
}

// Sorted multiset key of samples per object.
std::vector<std::array<float, 10>> Multiset(const std::vector<std::tuple<int, Sample>>& samples) {
  std::vector<std::array<float, 10>> keys;
  for (const auto& [o, s] : samples)
    keys.push_back({float(o), s.position.x(), s.position.y(), s.position.z(), s.direction.x(), s.direction.y(),
                    s.direction.z(), s.color.x(), s.color.y(), s.color.z()});
  std::sort(keys.begin(), keys.end());
  return keys;
}

// 8-bit RGB views are read as bytes (colours by table, the misses' colours counted by runs of one
// colour); the same values as 16-bit PNGs take the float path (v * 257 / 65535 and v / 255 are
// the same real number, rounded once). Both must give the same blocks and background. Noise on
// every pixel makes the misses' colours vary, so their median is not one run's.
TEST(Preprocess, EightBitViewsGiveWhatTheirSixteenBitCopiesGive) {
  const Scene scene = PlaneAndSphere();
  const Dataset& ds = Captured(CameraModel::Pinhole);
  const std::string from = std::filesystem::path(ds.sourceFile).parent_path().string();
  const std::string tmp = test::TempDir();
  const std::string dir8 = tmp + "/noisy8", dir16 = tmp + "/noisy16";
  for (const std::string& d : {dir8, dir16}) {
    std::filesystem::remove_all(d);
    std::filesystem::copy(from, d, std::filesystem::copy_options::recursive);
  }
  Rng rng(7);
  for (const Frame& f : ds.frames) {
    const ImageF img = ReadImage(f.imagePath);
    std::vector<uint8_t> bytes(size_t(img.width) * img.height * 3);
    std::vector<uint16_t> words(bytes.size());
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x)
        for (int c = 0; c < 3; ++c) {
          const int v = int(ToByte(img.at(x, y, c))) + int(rng.UniformInt(61)) - 30;
          const size_t i = (size_t(y) * img.width + x) * 3 + size_t(c);
          bytes[i] = uint8_t(std::clamp(v, 0, 255));
          words[i] = uint16_t(bytes[i] * 257);
        }
    const std::string rel = std::filesystem::relative(f.imagePath, from).string();
    WritePng8(dir8 + "/" + rel, img.width, img.height, 3, bytes);
    WritePng16(dir16 + "/" + rel, img.width, img.height, 3, words);
  }
  PreprocessParams p;
  p.partition.blockSamples = 512;
  const SamplesIndex a = Preprocess(ReadDataset(dir8), scene, p, tmp + "/noisy8-samples");
  const SamplesIndex b = Preprocess(ReadDataset(dir16), scene, p, tmp + "/noisy16-samples");
  EXPECT_GT(a.stats.skippedMiss, 1000);
  EXPECT_EQ(a.stats.skippedMiss, b.stats.skippedMiss);
  // The noise moved the background off the capture's (0.1, 0.2, 0.3) only by rounding.
  EXPECT_NEAR(a.background.x(), 0.1f, 2.f / 255);
  EXPECT_EQ(a.background, b.background) << a.background.transpose() << " / " << b.background.transpose();
  ASSERT_EQ(a.blocks.size(), b.blocks.size());
  for (size_t k = 0; k < a.blocks.size(); ++k) ASSERT_EQ(a.blocks[k].checksum, b.blocks[k].checksum) << "block " << k;
}

// Preprocess returns the index SamplesWriter::Finish wrote, without reading it back: it must be
// what ReadSamplesIndex reads, field for field, in memory and out of core.
TEST(Preprocess, ReturnedIndexIsTheOneOnDisk) {
  const Scene scene = PlaneAndSphere();
  const Dataset& ds = Captured(CameraModel::Pinhole);
  for (bool outOfCore : {false, true}) {
    SCOPED_TRACE(outOfCore ? "out of core" : "in memory");
    PreprocessParams p;
    p.partition.blockSamples = 512;
    p.forceOutOfCore = outOfCore;
    const std::string out = test::TempDir() + "/returned";
    const SamplesIndex got = Preprocess(ds, scene, p, out);
    const SamplesIndex disk = ReadSamplesIndex(out);
    EXPECT_EQ(got.version, disk.version);
    EXPECT_EQ(got.objects, disk.objects);
    EXPECT_EQ(got.background, disk.background);
    EXPECT_EQ(got.params.dump(), disk.params.dump());
    EXPECT_EQ(got.stats.samplesPerObject, disk.stats.samplesPerObject);
    EXPECT_EQ(got.stats.trainingPixels, disk.stats.trainingPixels);
    EXPECT_EQ(got.stats.skippedMiss, disk.stats.skippedMiss);
    EXPECT_EQ(got.stats.directionsPerArea, disk.stats.directionsPerArea);
    ASSERT_EQ(got.blocks.size(), disk.blocks.size());
    for (size_t b = 0; b < got.blocks.size(); ++b) {
      const BlockInfo &x = got.blocks[b], &y = disk.blocks[b];
      ASSERT_TRUE(x.objectId == y.objectId && x.count == y.count && x.paddingCount == y.paddingCount && x.file == y.file &&
                  x.offset == y.offset && x.bytes == y.bytes && x.checksum == y.checksum && x.bounds.min == y.bounds.min &&
                  x.bounds.max == y.bounds.max)
          << "block " << b;
    }
  }
}

TEST(Preprocess, SamplesLieOnTheAnalyticSurfaces) {
  const Scene scene = PlaneAndSphere();
  const Dataset& ds = Captured(CameraModel::Pinhole);
  PreprocessParams p;
  p.partition.blockSamples = 512;
  const std::string out = test::TempDir() + "/samples";
  const SamplesIndex index = Preprocess(ds, scene, p, out);
  const float diag = scene.Bounds().Diagonal();
  // Sagitta of the icosphere's facets bounds how far the mesh lies inside the true sphere.
  const float sagitta = 0.0015f * kSphereRadius;
  int64_t plane = 0, sphere = 0;
  for (const auto& [o, s] : AllSamples(out)) {
    EXPECT_NEAR(s.direction.norm(), 1.f, 1e-4f);
    // The proxy's shading normal, on the side of the camera that saw the sample.
    EXPECT_NEAR(s.normal.norm(), 1.f, 1e-4f);
    EXPECT_GT(s.normal.dot(s.direction), 0.f);
    if (index.objects[size_t(o)] == "plane") {
      ASSERT_NEAR(s.position.y(), 0.f, 1e-4f * diag);
      ASSERT_NEAR(std::abs(s.normal.y()), 1.f, 1e-4f);
      ++plane;
    } else {
      ASSERT_EQ(index.objects[size_t(o)], "group/sphere");
      const float r = (s.position - kSphereCenter).norm();
      ASSERT_LE(r, kSphereRadius + 1e-4f * diag);
      ASSERT_GE(r, kSphereRadius - sagitta - 1e-4f * diag);
      // Interpolated vertex normals of the icosphere: within a facet's turn of the radius.
      ASSERT_GT(s.normal.dot((s.position - kSphereCenter).normalized()), std::cos(0.05f));
      ++sphere;
    }
  }
  EXPECT_GT(plane, 1000);
  EXPECT_GT(sphere, 100);
  EXPECT_EQ(index.stats.trainingPixels, int64_t(ds.Split("train").size()) * 48 * 48);
  // Every pixel is a sample, a miss or a pixel of a held-out view (every 8th by default).
  const int64_t heldOut = int64_t(index.validationViews.size()) * 48 * 48;
  EXPECT_GT(heldOut, 0);
  EXPECT_EQ(index.stats.heldOutPixels, heldOut);
  EXPECT_EQ(index.stats.samplesPerObject[0] + index.stats.samplesPerObject[1] + index.stats.skippedMiss + heldOut,
            index.stats.trainingPixels);
  // The background estimate is the median of the pixels that miss the proxy: the capture's.
  EXPECT_GT(index.stats.skippedMiss, 0);
  EXPECT_NEAR(index.background.x(), 0.1f, 1.f / 255);
  EXPECT_NEAR(index.background.y(), 0.2f, 1.f / 255);
  EXPECT_NEAR(index.background.z(), 0.3f, 1.f / 255);
}

// ReprojectView does not trace pixels outside the projected bounding boxes of the objects (the
// pinhole cull): with the sphere alone as the proxy, much of every view lies outside its box,
// and still every pixel whose own ray hits the sphere (one rtcIntersect1 per pixel) must give a
// sample there, in pixel order.
TEST(Preprocess, EveryPixelWhoseRayHitsGivesASample) {
  Scene sphereOnly = PlaneAndSphere();
  sphereOnly.objects.erase(sphereOnly.objects.begin());
  const Dataset& ds = Captured(CameraModel::Pinhole);
  const RayCaster caster(sphereOnly);
  PreprocessParams p;
  int64_t pixels = 0, outsideRect = 0;
  for (int f : ds.Split("train")) {
    const Camera& cam = ds.frames[size_t(f)].camera;
    const ViewSamples v = ReprojectView(ds, f, caster, p, true, {});
    std::vector<Vec3f> expected, expectedNormal;
    Bounds3f box;
    for (const Vec3f& q : sphereOnly.objects[0].mesh.positions) box.Extend(q);
    double u0 = 1e300, u1 = -1e300, v0 = 1e300, v1 = -1e300;
    for (int c = 0; c < 8; ++c) {
      const auto q = Project(cam, Vec3d(c & 1 ? box.max.x() : box.min.x(), c & 2 ? box.max.y() : box.min.y(),
                                        c & 4 ? box.max.z() : box.min.z()));
      ASSERT_TRUE(q.has_value());
      u0 = std::min(u0, q->x()), u1 = std::max(u1, q->x()), v0 = std::min(v0, q->y()), v1 = std::max(v1, q->y());
    }
    for (int y = 0; y < cam.height; ++y)
      for (int x = 0; x < cam.width; ++x) {
        ++pixels;
        if (x + 0.5 < u0 || x + 0.5 > u1 || y + 0.5 < v0 || y + 0.5 > v1) ++outsideRect;
        const auto ray = GenerateRay(cam, Vec2d(x + 0.5, y + 0.5));
        ASSERT_TRUE(ray.has_value());
        const auto hit = caster.Intersect(*ray);
        if (hit) expected.push_back((ray->origin + double(hit->distance) * ray->direction).cast<float>());
        if (hit) expectedNormal.push_back(hit->shadingNormal);
      }
    ASSERT_EQ(v.samples.size(), expected.size()) << "frame " << f;
    for (size_t i = 0; i < expected.size(); ++i) {
      ASSERT_LT((v.samples[i].position - expected[i]).norm(), 1e-5f) << "frame " << f << " sample " << i;
      // The lean stream query gives the normal of the full intersection.
      ASSERT_LT((v.samples[i].normal - expectedNormal[i]).norm(), 2e-4f) << "frame " << f << " sample " << i;
    }
  }
  EXPECT_GT(outsideRect, pixels / 5);  // the cull has pixels to skip
}

// --holdout-views: the held-out views' samples are exactly the validation blocks' samples, and
// none of their pixels reaches the training blocks or the training statistics.
TEST(Preprocess, HeldOutViewsGoToValidationBlocksOnly) {
  const Scene scene = PlaneAndSphere();
  const Dataset& ds = Captured(CameraModel::Pinhole);
  const RayCaster caster(scene);
  PreprocessParams p;
  p.partition.blockSamples = 512;
  p.holdoutViews = 4;  // of the 8 training views, positions 2 and 6
  const std::string out = test::TempDir() + "/samples";
  const SamplesIndex index = Preprocess(ds, scene, p, out);
  const std::vector<int> train = ds.Split("train");
  ASSERT_EQ(train.size(), 8u);
  std::vector<std::tuple<int, Sample>> heldOut, kept;
  int64_t keptMisses = 0;
  for (size_t i = 0; i < train.size(); ++i) {
    const ViewSamples v = ReprojectView(ds, train[i], caster, p, true, {});
    auto& into = i == 2 || i == 6 ? heldOut : kept;
    for (size_t k = 0; k < v.samples.size(); ++k) into.push_back({v.objectIds[k], v.samples[k]});
    if (i != 2 && i != 6) keptMisses += v.skippedMiss;
  }
  ASSERT_FALSE(heldOut.empty());
  std::vector<std::tuple<int, Sample>> validation, training;
  for (size_t b = 0; b < index.blocks.size(); ++b)
    for (const Sample& s : ReadBlock(out, index, int(b)).samples)
      if (!s.repeat) (index.blocks[b].validation ? validation : training).push_back({index.blocks[b].objectId, s});
  EXPECT_EQ(Multiset(validation), Multiset(heldOut));
  EXPECT_EQ(Multiset(training), Multiset(kept));
  ASSERT_EQ(index.validationViews.size(), 2u);
  EXPECT_EQ(index.validationViews[0], ds.frames[size_t(train[2])].filePath);
  EXPECT_EQ(index.validationViews[1], ds.frames[size_t(train[6])].filePath);
  EXPECT_EQ(index.stats.samplesPerObject[0] + index.stats.samplesPerObject[1], int64_t(kept.size()));
  EXPECT_EQ(index.stats.skippedMiss, keptMisses);
  EXPECT_EQ(index.stats.heldOutPixels, 2 * 48 * 48);
  EXPECT_EQ(index.stats.trainingPixels, 8 * 48 * 48);
  EXPECT_EQ(index.params["holdout_views"], 4);
  // Read back from disk, the marks and the list are the same.
  const SamplesIndex back = ReadSamplesIndex(out);
  EXPECT_EQ(back.validationViews, index.validationViews);
  for (size_t b = 0; b < back.blocks.size(); ++b) EXPECT_EQ(back.blocks[b].validation, index.blocks[b].validation);
  // --holdout-views 0 keeps every view for training.
  p.holdoutViews = 0;
  const SamplesIndex none = Preprocess(ds, scene, p, test::TempDir() + "/none");
  EXPECT_TRUE(none.validationViews.empty());
  for (const BlockInfo& b : none.blocks) EXPECT_FALSE(b.validation);
  EXPECT_EQ(none.stats.heldOutPixels, 0);
}

TEST(Preprocess, ReprojectedSampleLandsOnPixelOfSameColour) {
  const Scene scene = PlaneAndSphere();
  const Dataset& ds = Captured(CameraModel::Pinhole);
  const RayCaster caster(scene);
  PreprocessParams p;
  const std::vector<int> train = ds.Split("train");
  const ViewSamples v = ReprojectView(ds, train[0], caster, p, true, {});
  const FrameImages other = LoadFrame(ds, train[1], false, false, false);
  const Camera& cam = ds.frames[size_t(train[1])].camera;
  int compared = 0;
  std::vector<float> diffs;
  for (const Sample& s : v.samples) {
    const auto px = Project(cam, s.position.cast<double>());
    if (!px || px->x() < 0 || px->y() < 0 || px->x() >= cam.width || px->y() >= cam.height) continue;
    // Visible from the other camera: its ray to the sample hits the sample first.
    const Vec3d toS = s.position.cast<double>() - cam.Center();
    const auto hit = caster.Intersect(Ray{cam.Center(), toS.normalized()});
    if (!hit || std::abs(hit->distance - toS.norm()) > 1e-3) continue;
    const size_t k = size_t(int(px->y())) * cam.width + int(px->x());
    const Vec3f c(other.rgb[3 * k], other.rgb[3 * k + 1], other.rgb[3 * k + 2]);
    ++compared;
    diffs.push_back((c - s.color).cwiseAbs().maxCoeff());
  }
  EXPECT_GT(compared, 100);
  // Matte surfaces under direct light: the same colour up to the weak dielectric specular lobe,
  // 8-bit rounding and the shading change across one pixel's footprint at grazing angles.
  std::sort(diffs.begin(), diffs.end());
  EXPECT_LT(diffs[diffs.size() / 2], 0.02f);
  EXPECT_LT(diffs[diffs.size() * 3 / 4], 0.06f);
}

class DatasetDepth : public ::testing::TestWithParam<CameraModel> {};

TEST_P(DatasetDepth, UnprojectedDepthMatchesProxyAndAutoFindsTheConvention) {
  const Scene scene = PlaneAndSphere();
  const Dataset& ds = Captured(GetParam());
  const RayCaster caster(scene);
  const bool truePlanar = GetParam() == CameraModel::Pinhole;
  EXPECT_EQ(ds.depthType == DepthType::Planar, truePlanar);
  PreprocessParams proxyP, depthP;
  depthP.depth = DepthSource::Dataset;
  const int f = ds.Split("train")[2];
  const ViewSamples a = ReprojectView(ds, f, caster, proxyP, truePlanar, {});
  const ViewSamples b = ReprojectView(ds, f, caster, depthP, truePlanar, {0, 1});
  ASSERT_EQ(a.samples.size(), b.samples.size());
  const float diag = scene.Bounds().Diagonal();
  for (size_t i = 0; i < a.samples.size(); ++i) {
    ASSERT_LT((a.samples[i].position - b.samples[i].position).norm(), 2e-4f * diag);
    ASSERT_EQ(a.objectIds[i], b.objectIds[i]);
  }
  // Auto decides from reprojection agreement, even when the declared convention is wrong.
  Dataset lying = ds;
  lying.depthType = truePlanar ? DepthType::Euclidean : DepthType::Planar;
  depthP.depthType = DepthTypeChoice::Auto;
  depthP.partition.blockSamples = 1024;
  const SamplesIndex index = Preprocess(lying, scene, depthP, test::TempDir() + "/auto");
  EXPECT_EQ(index.params["depth_type"], truePlanar ? "planar" : "euclidean")
      << index.params["depth_type_note"].get<std::string>();
}

INSTANTIATE_TEST_SUITE_P(Models, DatasetDepth, ::testing::Values(CameraModel::Pinhole, CameraModel::Equisolid));

TEST(Preprocess, OutOfCoreHoldsTheSameSamplesAsInMemory) {
  const Scene scene = PlaneAndSphere();
  const Dataset& ds = Captured(CameraModel::Pinhole);
  PreprocessParams p;
  p.partition.blockSamples = 256;
  const std::string mem = test::TempDir() + "/mem", ooc = test::TempDir() + "/ooc", one = test::TempDir() + "/one";
  Preprocess(ds, scene, p, mem);
  PreprocessParams small = p;
  small.maxBucketSamples = 1500;  // forces many buckets
  const SamplesIndex oocIndex = Preprocess(ds, scene, small, ooc);
  EXPECT_TRUE(oocIndex.params["out_of_core"].get<bool>());
  EXPECT_GT(oocIndex.params["buckets"].get<int64_t>(), int64_t(scene.objects.size()));
  EXPECT_EQ(Multiset(AllSamples(mem)), Multiset(AllSamples(ooc)));
  // One bucket per object, far over the capacity: split into octants on disk, recursively.
  PreprocessParams split = small;
  split.estimateBuckets = false;
  const SamplesIndex splitIndex = Preprocess(ds, scene, split, ooc);
  EXPECT_EQ(splitIndex.params["buckets"].get<int64_t>(), int64_t(scene.objects.size()));
  int64_t over = 0;
  for (int64_t n : splitIndex.stats.samplesPerObject) over += n > split.maxBucketSamples ? 1 : 0;
  EXPECT_GE(over, 1);
  EXPECT_EQ(splitIndex.params["buckets_split"].get<int64_t>(), over);
  EXPECT_EQ(Multiset(AllSamples(mem)), Multiset(AllSamples(ooc)));
  // Everything in one bucket per object: identical blocks, byte for byte.
  PreprocessParams single = p;
  single.forceOutOfCore = true;
  single.maxBucketSamples = 1 << 30;
  Preprocess(ds, scene, single, one);
  const SamplesIndex a = ReadSamplesIndex(mem), b = ReadSamplesIndex(one);
  ASSERT_EQ(a.blocks.size(), b.blocks.size());
  for (size_t i = 0; i < a.blocks.size(); ++i) EXPECT_EQ(a.blocks[i].checksum, b.blocks[i].checksum);
}

// A run that fails part-way (here a view that is no PNG any more) reports the file, and leaves
// neither an index (which would make it look complete) nor its spill folder behind: out of
// core, .buckets could hold gigabytes.
TEST(Preprocess, FailedRunLeavesNoSpillAndNoIndex) {
  const Scene scene = PlaneAndSphere();
  Dataset ds = Captured(CameraModel::Pinhole);
  ASSERT_GE(ds.frames.size(), size_t(4));
  const std::string bad = test::TempDir() + "/bad.png";
  std::ofstream(bad, std::ios::binary) << "not a png";
  for (size_t f = 2; f < ds.frames.size(); ++f) ds.frames[f].imagePath = bad;
  const std::string out = test::TempDir() + "/failed";
  for (bool outOfCore : {true, false}) {
    SCOPED_TRACE(outOfCore ? "out of core" : "in memory");
    PreprocessParams p;
    p.partition.blockSamples = 256;
    p.forceOutOfCore = outOfCore;
    p.maxBucketSamples = 1500;
    const std::string e = ErrorOf([&] { Preprocess(ds, scene, p, out); });
    EXPECT_NE(e.find(bad), std::string::npos) << e;
    EXPECT_TRUE(fs::is_directory(out));
    EXPECT_FALSE(fs::exists(fs::path(out) / ".buckets"));
    EXPECT_FALSE(fs::exists(fs::path(out) / "index.json"));
  }
}

// Ctrl-C (a pending interruption request) stops preprocessing at its next view, with the same
// cleanup as a failure: no spill folder, no index.
TEST(Preprocess, InterruptedRunLeavesNoSpillAndNoIndex) {
  const Scene scene = PlaneAndSphere();
  const Dataset& ds = Captured(CameraModel::Pinhole);
  PreprocessParams p;
  p.partition.blockSamples = 256;
  p.forceOutOfCore = true;
  p.maxBucketSamples = 1500;
  const std::string out = test::TempDir() + "/interrupted";
  RequestInterrupt(SIGINT);
  EXPECT_THROW(Preprocess(ds, scene, p, out), Interrupted);
  ClearInterrupt();
  EXPECT_FALSE(fs::exists(fs::path(out) / ".buckets"));
  EXPECT_FALSE(fs::exists(fs::path(out) / "index.json"));
  // Without the request the same call completes.
  EXPECT_GT(Preprocess(ds, scene, p, out).blocks.size(), size_t(0));
  EXPECT_FALSE(fs::exists(fs::path(out) / ".buckets"));
}

// The bucket layout's cut of cells into runs: the margin of BucketPaddingCost, the exact least
// cost (against every way of cutting short sequences), and far less padding than merging
// cells greedily while they fit, which the layout did before.
TEST(Preprocess, BucketCutIsTheLeastPaddingWithinTheTarget) {
  // 120 samples with 6 % more still fit one block of 128; 125 do not (two blocks).
  EXPECT_EQ(BucketPaddingCost(120, 128), 128 - 120 + 32);
  EXPECT_EQ(BucketPaddingCost(125, 128), 256 - 125 + 32);
  const int64_t target = 1000, B = 128;
  auto runSums = [](const std::vector<int64_t>& e, const std::vector<size_t>& starts) {
    std::vector<int64_t> sums;
    for (size_t r = 0; r < starts.size(); ++r) {
      const size_t end = r + 1 < starts.size() ? starts[r + 1] : e.size();
      int64_t s = 0;
      for (size_t i = starts[r]; i < end; ++i) s += e[i];
      sums.push_back(s);
    }
    return sums;
  };
  auto costOf = [&](const std::vector<int64_t>& sums) {
    int64_t c = 0;
    for (int64_t s : sums) c += BucketPaddingCost(s, B);
    return c;
  };
  Rng rng(11);
  for (int trial = 0; trial < 300; ++trial) {
    const size_t n = 1 + rng.UniformInt(11);
    std::vector<int64_t> e(n);
    for (int64_t& x : e) x = 1 + int64_t(rng.UniformInt(trial % 10 == 0 ? 1200 : 500));
    const std::vector<size_t> starts = CutIntoBuckets(e, target, B);
    ASSERT_FALSE(starts.empty());
    EXPECT_EQ(starts[0], 0u);
    for (size_t r = 1; r < starts.size(); ++r) ASSERT_LT(starts[r - 1], starts[r]);
    ASSERT_LT(starts.back(), n);
    const std::vector<int64_t> sums = runSums(e, starts);
    for (size_t r = 0; r < sums.size(); ++r) {
      const size_t end = r + 1 < starts.size() ? starts[r + 1] : n;
      if (end - starts[r] > 1) {
        EXPECT_LE(sums[r], target);
      }
    }
    // Every cut set (bit i: a run starts at cell i + 1) that keeps runs within the target.
    int64_t least = std::numeric_limits<int64_t>::max();
    for (uint32_t mask = 0; mask < (1u << (n - 1)); ++mask) {
      std::vector<size_t> s{0};
      for (size_t i = 0; i + 1 < n; ++i)
        if (mask & (1u << i)) s.push_back(i + 1);
      const std::vector<int64_t> sm = runSums(e, s);
      bool ok = true;
      for (size_t r = 0; r < sm.size(); ++r) {
        const size_t end = r + 1 < s.size() ? s[r + 1] : n;
        ok = ok && (sm[r] <= target || end - s[r] == 1);
      }
      if (ok) least = std::min(least, costOf(sm));
    }
    EXPECT_EQ(costOf(sums), least) << "trial " << trial;
  }
  // A long object: the padding (of exact counts) against greedy merging within a target that is
  // no power-of-two number of blocks (here 11.7 blocks: greedy runs of ~1450 samples make 16
  // leaves of ~90).
  const int64_t longTarget = 1500;
  std::vector<int64_t> cells(3000);
  for (int64_t& x : cells) x = 20 + int64_t(rng.UniformInt(200));
  auto padding = [&](const std::vector<int64_t>& sums) {
    int64_t p = 0;
    for (int64_t s : sums) p += (int64_t(1) << MedianCutDepth(s, B)) * B - s;
    return p;
  };
  std::vector<size_t> greedy{0};
  int64_t run = 0;
  for (size_t i = 0; i < cells.size(); ++i) {
    if (run + cells[i] > longTarget && i > 0) {
      greedy.push_back(i);
      run = 0;
    }
    run += cells[i];
  }
  const int64_t total = std::accumulate(cells.begin(), cells.end(), int64_t(0));
  const double cut = double(padding(runSums(cells, CutIntoBuckets(cells, longTarget, B)))) / double(total);
  const double merged = double(padding(runSums(cells, greedy))) / double(total);
  // The cut aims at runs of at most 1 / 1.06 of a power-of-two number of blocks, and cells of
  // ~120 samples make runs end up to a cell short of that: ~10 % (greedy: 43 %).
  EXPECT_LT(cut, 0.15) << "greedy " << merged;
  EXPECT_LT(cut, merged / 3) << "greedy " << merged;
}

TEST(Preprocess, SameBytesForAnyThreadCount) {
  const Scene scene = PlaneAndSphere();
  const Dataset& ds = Captured(CameraModel::Pinhole);
  PreprocessParams p;
  p.partition.blockSamples = 300;
  p.partition.space = PartitionSpace::Space6D;
  // In memory, and out of core with the bucket layout estimated by a parallel first pass.
  PreprocessParams ooc = p;
  ooc.maxBucketSamples = 1500;
  for (const PreprocessParams& q : {p, ooc}) {
    std::vector<uint64_t> sums[2];
    for (int t : {1, 2}) {
      ThreadLimit limit(t);
      const SamplesIndex idx = Preprocess(ds, scene, q, test::TempDir() + "/t");
      for (const BlockInfo& b : idx.blocks) sums[t - 1].push_back(b.checksum);
    }
    EXPECT_EQ(sums[0], sums[1]) << "max bucket samples " << q.maxBucketSamples;
  }
}

// The partition plan (in memory or not, bucket layout, leaf sizes) shapes the blocks, so it may
// depend on --memory but not on what the process happens to hold when the run starts: here the
// second run starts with 64 MiB more resident memory. --memory is set from the measured resident
// memory so that a plan taken from it would change between the runs (about 300k and 460k samples
// of capacity for the 380k pixels), which is how the bug this guards against was found.
TEST(Preprocess, SameBytesWhateverTheResidentMemoryAtStart) {
  const Scene scene = PlaneAndSphere();
  const RigParams rig = InwardSphere(6, 256, 248);
  CaptureParams cp;
  cp.spp = 1;
  cp.environmentTop = cp.environmentBottom = Vec3f::Zero();
  const std::string dir = test::TempDir() + "/rss";
  CaptureViews(scene, MakeRig(rig, scene.Bounds()), cp, dir);
  const Dataset ds = ReadDataset(dir);
  PreprocessParams p;
  p.partition.blockSamples = 1024;
  p.memoryBytes = ResidentBytes() + (int64_t(128) << 20);
  const SamplesIndex a = Preprocess(ds, scene, p, test::TempDir() + "/rss-a");
  std::vector<char> ballast(size_t(64) << 20);
  for (size_t i = 0; i < ballast.size(); i += 4096) ballast[i] = char(i);  // resident, not just reserved
  const SamplesIndex b = Preprocess(ds, scene, p, test::TempDir() + "/rss-b");
  EXPECT_GT(int(ballast[4096]), -129);
  EXPECT_EQ(a.params["out_of_core"], b.params["out_of_core"]);
  ASSERT_EQ(a.blocks.size(), b.blocks.size());
  for (size_t i = 0; i < a.blocks.size(); ++i) EXPECT_EQ(a.blocks[i].checksum, b.blocks[i].checksum) << "block " << i;
}

TEST(Preprocess, MaskedAndInvalidDepthPixelsAreSkippedAndCounted) {
  const Scene scene = PlaneAndSphere();
  Dataset ds = Captured(CameraModel::Pinhole);
  const std::string dir = test::TempDir();
  const int f = ds.Split("train")[0];
  const Camera& cam = ds.frames[size_t(f)].camera;
  const int w = cam.width, h = cam.height;
  // Mask out the left half; poison depth in the top rows with NaN, negative, inf and 1e10.
  std::vector<uint8_t> mask(size_t(w) * h, 255);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w / 2; ++x) mask[size_t(y) * w + x] = 0;
  WritePng8(dir + "/mask.png", w, h, 1, mask);
  FrameImages img = LoadFrame(ds, f, true, false, false);
  std::vector<float> depth = img.depthMeters;
  const float bad[] = {std::numeric_limits<float>::quiet_NaN(), -1.f, std::numeric_limits<float>::infinity(), 1e10f, 0.f};
  for (int x = w / 2; x < w; ++x) depth[size_t(x % 5) * w + x] = bad[x % 5];
  WriteExr(dir + "/depth.exr", w, h, {"Z"}, depth);
  ds.frames[size_t(f)].maskPath = dir + "/mask.png";
  ds.frames[size_t(f)].depthPath = dir + "/depth.exr";
  const RayCaster caster(scene);
  PreprocessParams p;
  p.depth = DepthSource::Dataset;
  const ViewSamples v = ReprojectView(ds, f, caster, p, true, {0, 1});
  EXPECT_EQ(v.skippedMasked, int64_t(h) * (w / 2));
  int64_t expectedInvalid = 0;
  for (int y = 0; y < h; ++y)
    for (int x = w / 2; x < w; ++x) {
      const float d = depth[size_t(y) * w + x];
      expectedInvalid += !(std::isfinite(d) && d > 0 && d < 1e9f);
    }
  EXPECT_EQ(v.skippedInvalidDepth, expectedInvalid);
  EXPECT_EQ(int64_t(v.samples.size()) + v.skippedMasked + v.skippedInvalidDepth + v.skippedMiss + v.skippedOutsideFov,
            v.pixels);
}

TEST(Preprocess, RejectsImpossibleParameters) {
  PreprocessParams p;
  p.memoryBytes = 1000;
  EXPECT_THROW(p.Validate(), Error);
  p = PreprocessParams();
  p.partition.blockSamples = 0;
  EXPECT_THROW(p.Validate(), Error);
  p = PreprocessParams();
  p.split = "everything";
  EXPECT_THROW(p.Validate(), Error);
}

}  // namespace
}  // namespace smoe
