#include "smoe/capture/capture.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/io/dataset.h"
#include "smoe/io/image.h"
#include "test_util.h"

namespace smoe {
namespace {

// ---- scenes built in code --------------------------------------------------------------------

// Plane y = y0 facing +Y, x, z in [-h, h].
TriangleMesh Floor(float h, float y0 = 0.f) {
  TriangleMesh m;
  m.positions = {{-h, y0, -h}, {-h, y0, h}, {h, y0, h}, {h, y0, -h}};
  m.normals.assign(4, Vec3f(0, 1, 0));
  m.uv0 = {{0, 0}, {0, 1}, {1, 1}, {1, 0}};
  m.indices = {0, 1, 2, 0, 2, 3};
  m.triangleMaterial = {0, 0};
  return m;
}

// Square [-h, h]^2 in the plane z = z0 facing +Z.
TriangleMesh Wall(float h, float z0) {
  TriangleMesh m;
  m.positions = {{-h, -h, z0}, {h, -h, z0}, {h, h, z0}, {-h, h, z0}};
  m.normals.assign(4, Vec3f(0, 0, 1));
  m.uv0 = {{0, 1}, {1, 1}, {1, 0}, {0, 0}};
  m.indices = {0, 1, 2, 0, 2, 3};
  m.triangleMaterial = {0, 0};
  return m;
}

TriangleMesh Sphere(const Vec3f& c, float r, int nSeg, int nRing, int material) {
  TriangleMesh m;
  for (int i = 0; i <= nRing; ++i) {
    const double theta = kPi * i / nRing;
    for (int j = 0; j <= nSeg; ++j) {
      const double phi = 2 * kPi * j / nSeg;
      const Vec3f n(float(std::sin(theta) * std::cos(phi)), float(std::cos(theta)), float(-std::sin(theta) * std::sin(phi)));
      m.positions.push_back(c + r * n);
      m.normals.push_back(n);
    }
  }
  auto idx = [&](int i, int j) { return uint32_t(i * (nSeg + 1) + j); };
  for (int i = 0; i < nRing; ++i)
    for (int j = 0; j < nSeg; ++j) {
      if (i > 0) m.indices.insert(m.indices.end(), {idx(i, j), idx(i + 1, j), idx(i, j + 1)});
      if (i < nRing - 1) m.indices.insert(m.indices.end(), {idx(i, j + 1), idx(i + 1, j), idx(i + 1, j + 1)});
    }
  m.triangleMaterial.assign(m.TriangleCount(), material);
  return m;
}

Material Lambert(const Vec3f& color) {
  Material m;
  m.baseColorFactor = Vec4f(color.x(), color.y(), color.z(), 1.f);
  m.metallicFactor = 0.f;
  m.roughnessFactor = 1.f;
  return m;
}

Light Sun(const Vec3f& towardsLight, float lux) {
  Light l;
  l.type = LightType::Directional;
  l.direction = -towardsLight.normalized();
  l.intensity = lux;
  return l;
}

// Floor + a red sphere standing on it, one sun: the small two-object scene of several tests.
Scene TwoObjects() {
  Scene s;
  s.sourcePath = "two-objects";
  s.materials = {Lambert(Vec3f(0.6f, 0.6f, 0.6f)), Lambert(Vec3f(0.8f, 0.1f, 0.1f))};
  s.materials[1].roughnessFactor = 0.3f;
  s.objects.push_back({"floor", 0, Floor(2.f)});
  s.objects.push_back({"group/ball", 1, Sphere(Vec3f(0, 0.5f, 0), 0.5f, 24, 12, 1)});
  s.lights.push_back(Sun(Vec3f(1, 2, 1), 2.f));
  return s;
}

CaptureParams Quick() {
  CaptureParams p;
  p.spp = 4;
  p.environmentSamples = 2;
  return p;
}

// IEC 61966-2-1 sRGB encoding, written out here so the test does not trust the library's.
double Srgb(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x <= 0.0031308 ? 12.92 * x : 1.055 * std::pow(x, 1 / 2.4) - 0.055;
}

Camera Fisheye(const Vec3d& eye, const Vec3d& target, int size, double fov) {
  Camera c;
  c.model = CameraModel::Equidistant;
  c.width = c.height = size;
  c.fx = c.fy = (size / 2.0) / (fov / 2);  // r = f theta reaches the image edge at fov / 2
  c.cx = c.cy = size / 2.0;
  c.fisheyeFov = fov;
  c.worldFromCamera = LookAt(eye, target, Vec3d(0, 1, 0));
  return c;
}

// True when the centre rays of the pixel's 3x3 neighbourhood all miss (or leave the image circle).
bool NeighboursMiss(const RayCaster& caster, const Camera& cam, int x, int y) {
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      const auto ray = GenerateRay(cam, Vec2d(x + dx + 0.5, y + dy + 0.5));
      if (ray && caster.Intersect(*ray)) return false;
    }
  return true;
}

// ---- tests -----------------------------------------------------------------------------------

TEST(Capture, ValidateNamesFieldAndValue) {
  auto expectError = [](CaptureParams p, const std::string& field) {
    try {
      p.Validate();
      FAIL() << "no error for " << field;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  CaptureParams p;
  EXPECT_NO_THROW(p.Validate());
  p.spp = 0;
  expectError(p, "spp");
  p = CaptureParams();
  p.exposure = 0;
  expectError(p, "exposure");
  p = CaptureParams();
  p.exposure = std::numeric_limits<float>::quiet_NaN();
  expectError(p, "exposure");
  p = CaptureParams();
  p.tileSize = 0;
  expectError(p, "tileSize");
  p = CaptureParams();
  p.background = Vec3f(0.5f, 1.5f, 0.f);
  expectError(p, "background");
  p = CaptureParams();
  p.background = Vec3f(-0.1f, 0.f, 0.f);
  expectError(p, "background");
  p = CaptureParams();
  p.environmentSamples = -1;
  expectError(p, "environmentSamples");
}

TEST(Capture, DefaultLightsOnlyWhenTheSceneHasNone) {
  Scene s = TwoObjects();
  CaptureParams p;
  EXPECT_EQ(EffectiveLights(s, p).size(), 1u);
  s.lights.clear();
  const auto lights = EffectiveLights(s, p);
  ASSERT_EQ(lights.size(), 2u);
  for (const Light& l : lights) {
    EXPECT_EQ(l.type, LightType::Directional);
    EXPECT_GT(l.intensity, 0.f);
    EXPECT_NEAR(l.direction.norm(), 1.f, 1e-5f);
    EXPECT_LT(l.direction.y(), 0.f);  // shining downwards
  }
  p.defaultLights = false;
  EXPECT_TRUE(EffectiveLights(s, p).empty());
}

TEST(Capture, DeterministicForSeedThreadsAndTiles) {
  const Scene scene = TwoObjects();
  const RayCaster caster(scene);
  const Camera cam = LookAtCamera(Vec3d(1.5, 1.5, 2.5), Vec3d(0, 0.4, 0), Vec3d(0, 1, 0), 50 * kPi / 180, 24, 20);
  CaptureParams p = Quick();
  p.seed = 7;
  const CaptureImage a = RenderView(scene, caster, cam, p, 3);
  const CaptureImage b = RenderView(scene, caster, cam, p, 3);
  EXPECT_EQ(a.rgb, b.rgb);
  EXPECT_EQ(a.depth, b.depth);
  EXPECT_EQ(a.ids, b.ids);
  {
    ThreadLimit one(1);
    EXPECT_EQ(RenderView(scene, caster, cam, p, 3).rgb, a.rgb);
  }
  {
    ThreadLimit two(2);
    p.tileSize = 5;
    EXPECT_EQ(RenderView(scene, caster, cam, p, 3).rgb, a.rgb);
    p.tileSize = 16;
  }
  // Another seed or view index draws other samples (the environment rays are noisy).
  p.seed = 8;
  EXPECT_NE(RenderView(scene, caster, cam, p, 3).rgb, a.rgb);
  p.seed = 7;
  EXPECT_NE(RenderView(scene, caster, cam, p, 4).rgb, a.rgb);
}

// A Lambertian-looking plane (metallic 0, roughness 1) under one sun, no environment: the
// expectation includes the glTF BRDF's specular lobe at this geometry, computed by hand:
// with alpha = 1, D = 1/pi and V = 0.5 / (N.L + N.V).
TEST(Capture, LambertianPlaneUnderSunHasAnalyticColour) {
  Scene scene;
  const Vec3f base(0.5f, 0.4f, 0.3f);
  scene.materials = {Lambert(base)};
  scene.objects.push_back({"floor", 0, Floor(50.f)});
  const double sunAngle = 60 * kPi / 180;
  const Vec3d towardsSun(std::sin(sunAngle), std::cos(sunAngle), 0);
  const float lux = 2.f;
  scene.lights.push_back(Sun(towardsSun.cast<float>(), lux));
  const RayCaster caster(scene);
  const Camera cam = LookAtCamera(Vec3d(0, 2, 0), Vec3d(0, 0, 0), Vec3d(0, 0, -1), 10 * kPi / 180, 12, 12);
  CaptureParams p = Quick();
  p.environmentTop = p.environmentBottom = Vec3f::Zero();
  p.background = Vec3f(1, 0, 1);
  const CaptureImage img = RenderView(scene, caster, cam, p, 0);

  const Vec3d n(0, 1, 0), l = towardsSun;
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const Vec3d v = -GenerateRay(cam, Vec2d(x + 0.5, y + 0.5))->direction;
      const Vec3d h = (l + v).normalized();
      const double nl = n.dot(l), nv = n.dot(v), vh = v.dot(h);
      const double fresnel = 0.04 + 0.96 * std::pow(1 - vh, 5);
      const double specular = fresnel * (1 / kPi) * 0.5 / (nl + nv);
      for (int c = 0; c < 3; ++c) {
        const double f = (1 - fresnel) * base[c] / kPi + specular;
        const double expected = Srgb(f * lux * nl);
        EXPECT_NEAR(img.rgb[(size_t(y) * cam.width + x) * 3 + c], expected, 1e-3) << x << "," << y << " channel " << c;
      }
      EXPECT_EQ(img.ids[size_t(y) * cam.width + x], 1);
      EXPECT_NEAR(img.depth[size_t(y) * cam.width + x], 2.f, 1e-4f);
    }
  // Near the centre, by hand: F = 0.04 + 0.96 (1 - cos 30)^5 = 0.04004, E N.L = 1 lux,
  // red = 0.95996 * 0.5 / pi + 0.04004 / pi * 0.5 / 1.5 = 0.1570 linear -> sRGB 0.4328 -> 110.
  const size_t centre = (size_t(6) * cam.width + 6) * 3;
  EXPECT_EQ(ToByte(img.rgb[centre + 0]), 110);
  EXPECT_EQ(ToByte(img.rgb[centre + 1]), 100);  // 0.1265 linear
  EXPECT_EQ(ToByte(img.rgb[centre + 2]), 87);   // 0.0959 linear
}

// A point light with a range: irradiance I / d^2 * clamp(1 - (d / range)^4, 0, 1)^2. The
// radiance varies across a pixel here, so the expectation is the pixel's mean (midpoint rule).
TEST(Capture, PointLightFollowsInverseSquareAndRangeWindow) {
  Scene scene;
  scene.materials = {Lambert(Vec3f(0.9f, 0.9f, 0.9f))};
  scene.objects.push_back({"floor", 0, Floor(50.f)});
  Light point;
  point.type = LightType::Point;
  point.position = Vec3f(0, 1, 0);
  point.intensity = 3.f;
  point.range = 1.5f;
  scene.lights.push_back(point);
  const RayCaster caster(scene);
  const Camera cam = LookAtCamera(Vec3d(0, 2, 0), Vec3d(0, 0, 0), Vec3d(0, 0, -1), 12 * kPi / 180, 8, 8);
  CaptureParams p = Quick();
  p.spp = 16;
  p.environmentTop = p.environmentBottom = Vec3f::Zero();
  const CaptureImage img = RenderView(scene, caster, cam, p, 0);
  auto radiance = [&](const Vec2d& pixel) {
    const Ray ray = *GenerateRay(cam, pixel);
    const Vec3d hitPoint = ray.origin + (2.0 / -ray.direction.y()) * ray.direction;
    const Vec3d toLight = point.position.cast<double>() - hitPoint;
    const double d = toLight.norm();
    const Vec3d l = toLight / d, v = -ray.direction, h = (l + v).normalized();
    const double window = std::pow(std::clamp(1 - std::pow(d / point.range, 4), 0.0, 1.0), 2);
    const double nl = l.y(), nv = v.y();
    const double fresnel = 0.04 + 0.96 * std::pow(1 - v.dot(h), 5);
    const double f = (1 - fresnel) * 0.9 / kPi + fresnel / kPi * 0.5 / (nl + nv);
    return f * point.intensity / (d * d) * window * nl;
  };
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      double mean = 0;
      const int m = 16;
      for (int i = 0; i < m; ++i)
        for (int j = 0; j < m; ++j) mean += radiance(Vec2d(x + (i + 0.5) / m, y + (j + 0.5) / m)) / (m * m);
      EXPECT_NEAR(img.rgb[(size_t(y) * cam.width + x) * 3], Srgb(mean), 1e-3) << x << "," << y;
    }
  // The window really acts: below the light the irradiance is 3 cd / 1 m^2 * (1 - 1.5^-4)^2
  // = 1.93 lux, not 3 lux; the centre pixel must be darker than 70 % of the unwindowed value.
  EXPECT_LT(img.rgb[(size_t(4) * cam.width + 4) * 3], Srgb((0.96 * 0.9 / kPi + 0.04 / kPi / 4) * 3.0 * 0.7));
}

// A near-mirror metal sphere under one sun shows its highlight where the half vector between
// the light and view directions equals the normal.
TEST(Capture, MirrorSphereHighlightAtHalfVectorPoint) {
  Scene scene;
  Material metal;
  metal.baseColorFactor = Vec4f(0.9f, 0.9f, 0.9f, 1.f);
  metal.metallicFactor = 1.f;
  metal.roughnessFactor = 0.05f;
  scene.materials = {metal};
  scene.objects.push_back({"ball", 0, Sphere(Vec3f::Zero(), 1.f, 128, 64, 0)});
  const Vec3d towardsSun = Vec3d(0.6, 0.5, 0.7).normalized();
  scene.lights.push_back(Sun(towardsSun.cast<float>(), 0.02f));
  const RayCaster caster(scene);
  const Vec3d eye(0, 0, 4);
  const Camera cam = LookAtCamera(eye, Vec3d::Zero(), Vec3d(0, 1, 0), 35 * kPi / 180, 48, 48);
  CaptureParams p = Quick();
  p.environmentTop = p.environmentBottom = Vec3f::Zero();
  const CaptureImage img = RenderView(scene, caster, cam, p, 0);

  // Fixed point of n = normalize(l + v(n)) on the unit sphere, v = normalize(eye - n).
  Vec3d n = (towardsSun + (eye).normalized()).normalized();
  for (int it = 0; it < 100; ++it) n = (towardsSun + (eye - n).normalized()).normalized();
  const Vec2d expected = *Project(cam, n);

  int best = -1;
  float bestValue = -1;
  for (int k = 0; k < cam.width * cam.height; ++k) {
    const float v = img.rgb[size_t(k) * 3] + img.rgb[size_t(k) * 3 + 1] + img.rgb[size_t(k) * 3 + 2];
    if (v > bestValue) bestValue = v, best = k;
  }
  const Vec2d bestCentre(best % cam.width + 0.5, best / cam.width + 0.5);
  EXPECT_LT((bestCentre - expected).norm(), 2.0) << "brightest pixel " << bestCentre.transpose() << ", expected "
                                                 << expected.transpose();
  EXPECT_GT(bestValue, 0.3f);
  // Away from the highlight the metal under a black environment stays dark.
  const Vec2d opposite = *Project(cam, Vec3d(-0.5, -0.5, std::sqrt(0.5)));
  const size_t o = size_t(int(opposite.y())) * cam.width + size_t(int(opposite.x()));
  EXPECT_EQ(img.ids[o], 1);
  EXPECT_LT(img.rgb[o * 3], 0.05f);
}

TEST(Capture, DepthAndIdsMatchCentreRaysPinhole) {
  const Scene scene = TwoObjects();
  const RayCaster caster(scene);
  const Camera cam = LookAtCamera(Vec3d(1.2, 1.6, 2.2), Vec3d(0, 0.3, 0), Vec3d(0, 1, 0), 70 * kPi / 180, 20, 16);
  CaptureParams p = Quick();
  p.spp = 1;
  p.background = Vec3f(0.2f, 0.5f, 0.9f);
  const CaptureImage img = RenderView(scene, caster, cam, p, 0);
  ASSERT_EQ(img.width, 20);
  ASSERT_EQ(img.height, 16);
  int counts[3] = {0, 0, 0};
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const size_t k = size_t(y) * cam.width + x;
      const Ray ray = *GenerateRay(cam, Vec2d(x + 0.5, y + 0.5));
      const auto hit = caster.Intersect(ray);
      const int id = hit ? hit->objectId + 1 : 0;
      EXPECT_EQ(img.ids[k], id) << x << "," << y;
      ++counts[id];
      if (!hit) {
        EXPECT_EQ(img.depth[k], 0.f);
        // Colour is anti-aliased: a pixel sees no geometry when its neighbours' centres miss too.
        if (NeighboursMiss(caster, cam, x, y)) {
          for (int c = 0; c < 3; ++c) EXPECT_EQ(img.rgb[k * 3 + c], p.background[c]) << x << "," << y;
        }
        continue;
      }
      // Planar depth: -z of the hit point in camera space.
      const Vec3d local = cam.worldFromCamera.inverse().topLeftCorner<3, 4>() * hit->position.cast<double>().homogeneous();
      EXPECT_NEAR(img.depth[k], -local.z(), 1e-4) << x << "," << y;
      EXPECT_LT(img.depth[k], hit->distance + 1e-5f);
    }
  EXPECT_GT(counts[0], 0);
  EXPECT_GT(counts[1], 0);
  EXPECT_GT(counts[2], 0);
}

TEST(Capture, DepthAndIdsMatchCentreRaysFisheye) {
  const Scene scene = TwoObjects();
  const RayCaster caster(scene);
  const Camera cam = Fisheye(Vec3d(0, 1.2, 1.5), Vec3d(0, 0.3, 0), 24, kPi);
  CaptureParams p = Quick();
  p.spp = 1;
  p.background = Vec3f(0.25f, 0.75f, 0.5f);
  const CaptureImage img = RenderView(scene, caster, cam, p, 0);
  int outside = 0, hits = 0;
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const size_t k = size_t(y) * cam.width + x;
      const auto ray = GenerateRay(cam, Vec2d(x + 0.5, y + 0.5));
      const auto hit = ray ? caster.Intersect(*ray) : std::nullopt;
      outside += !ray;
      if (!hit) {
        EXPECT_EQ(img.ids[k], 0);
        EXPECT_EQ(img.depth[k], 0.f);
        // Beyond the image circle always; elsewhere when no geometry is near the pixel.
        if (!ray || NeighboursMiss(caster, cam, x, y)) {
          for (int c = 0; c < 3; ++c) EXPECT_EQ(img.rgb[k * 3 + c], p.background[c]) << x << "," << y;
        }
        continue;
      }
      ++hits;
      EXPECT_EQ(img.ids[k], hit->objectId + 1);
      // Euclidean depth: distance along the ray.
      EXPECT_NEAR(img.depth[k], (hit->position.cast<double>() - ray->origin).norm(), 1e-4) << x << "," << y;
    }
  EXPECT_GT(outside, 0);  // the image corners lie beyond the image circle
  EXPECT_GT(hits, 100);
}

TEST(Capture, AlphaMaskHolesShowWhatIsBehind) {
  Scene scene;
  Material hole = Lambert(Vec3f(1, 1, 1));
  hole.alphaMode = AlphaMode::Mask;
  hole.baseColorFactor[3] = 0.2f;
  hole.alphaCutoff = 0.5f;
  scene.materials = {hole, Lambert(Vec3f(0.5f, 0.5f, 0.5f))};
  scene.objects.push_back({"front", 0, Wall(1.f, 0.5f)});
  TriangleMesh back = Wall(1.f, -0.5f);
  back.triangleMaterial = {1, 1};
  scene.objects.push_back({"back", 1, back});
  scene.lights.push_back(Sun(Vec3f(0, 0, 1), 2.f));
  const RayCaster caster(scene);
  const Camera cam = LookAtCamera(Vec3d(0, 0, 3), Vec3d(0, 0, 0), Vec3d(0, 1, 0), 10 * kPi / 180, 8, 8);
  CaptureParams p = Quick();
  p.environmentTop = p.environmentBottom = Vec3f::Zero();
  CaptureImage img = RenderView(scene, caster, cam, p, 0);
  for (size_t k = 0; k < img.ids.size(); ++k) {
    EXPECT_EQ(img.ids[k], 2);  // the back wall, through the masked front wall
    EXPECT_NEAR(img.depth[k], 3.5f, 1e-4f);
    EXPECT_GT(img.rgb[k * 3], 0.3f);  // and lit through it: the hole casts no shadow
  }
  // Above the cutoff the front wall is solid.
  scene.materials[0].baseColorFactor[3] = 0.8f;
  img = RenderView(scene, caster, cam, p, 0);
  for (size_t k = 0; k < img.ids.size(); ++k) EXPECT_EQ(img.ids[k], 1);
}

// An emissive texture on a black wall that fills the image, no lights, no environment: the
// output reproduces the texels (sRGB decoded, then encoded again), which checks the decoding,
// the uv orientation (v = 0 at the top row), nearest / bilinear filtering and the wrap modes.
// Texel boundaries fall on pixel boundaries, so anti-aliasing does not blur them.
struct TextureWall {
  Scene scene;
  Camera cam = LookAtCamera(Vec3d(0, 0, 3), Vec3d(0, 0, 0), Vec3d(0, 1, 0), 2 * std::atan(1.0 / 3), 16, 16);
  CaptureParams params = Quick();
  TextureWall(Texture tex, float uvScale) {
    Material m = Lambert(Vec3f::Zero());
    m.emissiveFactor = Vec3f::Ones();
    m.emissiveTexture = 0;
    scene.materials = {m};
    scene.textures = {std::move(tex)};
    TriangleMesh wall = Wall(1.f, 0.f);
    for (Vec2f& t : wall.uv0) t *= uvScale;
    scene.objects.push_back({"wall", 0, wall});
    params.defaultLights = false;
    params.environmentTop = params.environmentBottom = Vec3f::Zero();
  }
  CaptureImage Render() const {
    const RayCaster caster(scene);
    return RenderView(scene, caster, cam, params, 0);
  }
};

TEST(Capture, EmissiveTextureNearestWithRepeatAndClamp) {
  Texture tex;
  tex.width = tex.height = 2;
  // Row-major from the top-left texel: red, green / blue, grey 128.
  tex.rgba = {255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 128, 128, 128, 255};
  tex.nearest = true;
  for (bool repeat : {true, false}) {
    tex.wrapRepeatS = tex.wrapRepeatT = repeat;
    const CaptureImage img = TextureWall(tex, 2.f).Render();
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; ++x) {
        // Pixel centre -> wall point -> uv in [0, 2]^2 -> texel (u * 2, v * 2), wrapped or clamped.
        const double u = (x + 0.5) / 8, v = (y + 0.5) / 8;
        int tx = int(std::floor(u * 2)), ty = int(std::floor(v * 2));
        tx = repeat ? tx % 2 : std::min(tx, 1);
        ty = repeat ? ty % 2 : std::min(ty, 1);
        for (int c = 0; c < 3; ++c)
          EXPECT_EQ(ToByte(img.rgb[(size_t(y) * 16 + x) * 3 + c]), tex.rgba[size_t(ty * 2 + tx) * 4 + c])
              << x << "," << y << " repeat " << repeat;
      }
  }
}

TEST(Capture, BilinearTextureFiltersDecodedTexels) {
  Texture tex;
  tex.width = 2;
  tex.height = 1;
  tex.rgba = {0, 0, 0, 255, 255, 255, 255, 255};  // black, white
  tex.wrapRepeatS = tex.wrapRepeatT = false;
  TextureWall wall(tex, 1.f);
  wall.params.spp = 64;  // the ramp is steep: 8 x 8 strata keep the jitter's error < 1e-3
  const CaptureImage img = wall.Render();
  for (int x = 0; x < 16; ++x) {
    // Texel centres at u = 0.25 and 0.75; in between the *linear* value ramps 0 -> 1 (filtering
    // the sRGB bytes instead would give 0.21 at the midpoint). The ramp is linear within every
    // pixel, so the pixel mean is the value at its centre.
    const double u = (x + 0.5) / 16;
    const double linear = std::clamp(2 * u - 0.5, 0.0, 1.0);
    EXPECT_NEAR(SrgbToLinear(img.rgb[(size_t(7) * 16 + x) * 3]), linear, 3e-3) << x;
  }
}

TEST(Capture, CaptureViewsWritesADataSetThatReadsBack) {
  const Scene scene = TwoObjects();
  Dataset rig;
  rig.rig = {{"type", "hand-made"}};
  const Vec3d eyes[3] = {{0, 1.5, 2.5}, {2.0, 1.2, 1.5}, {-1.5, 2.0, 1.5}};
  for (int i = 0; i < 3; ++i) {
    Frame f;
    f.filePath = fmt::format("images/{:04d}.png", i);
    f.name = fmt::format("{:04d}", i);
    f.depthPath = fmt::format("depth/{:04d}.exr", i);
    f.objectIdPath = fmt::format("ids/{:04d}.png", i);
    f.camera = LookAtCamera(eyes[i], Vec3d(0, 0.3, 0), Vec3d(0, 1, 0), 60 * kPi / 180, 16, 12);
    rig.frames.push_back(f);
  }
  rig.trainFiles = {"images/0000.png", "images/0001.png"};
  rig.valFiles = rig.testFiles = {"images/0002.png"};
  const std::string dir = test::TempDir() + "/set";
  CaptureParams p = Quick();
  p.spp = 1;
  p.background = Vec3f(1, 1, 1);
  const Dataset out = CaptureViews(scene, rig, p, dir);
  ASSERT_EQ(out.frames.size(), 3u);

  for (int i = 0; i < 3; ++i)
    for (const char* f : {"images/{:04d}.png", "depth/{:04d}.exr", "ids/{:04d}.png"})
      EXPECT_TRUE(std::filesystem::exists(dir + "/" + fmt::format(fmt::runtime(f), i))) << f << " " << i;
  ASSERT_TRUE(std::filesystem::exists(dir + "/transforms.json"));

  const Dataset back = ReadDataset(dir);
  ASSERT_EQ(back.frames.size(), 3u);
  EXPECT_EQ(back.trainFiles, rig.trainFiles);
  EXPECT_EQ(back.testFiles, rig.testFiles);
  EXPECT_EQ(back.valFiles, rig.valFiles);
  ASSERT_TRUE(back.background);
  EXPECT_EQ(*back.background, Vec3f(1, 1, 1));
  EXPECT_EQ(back.depthType, DepthType::Planar);
  EXPECT_DOUBLE_EQ(back.depthUnit, 1.0);
  EXPECT_EQ(back.objects, (std::vector<std::string>{"floor", "group/ball"}));
  EXPECT_EQ(back.scene, "two-objects");
  EXPECT_EQ(back.rig, rig.rig);

  // The stored images are the renders of the same views.
  const RayCaster caster(scene);
  for (int i = 0; i < 3; ++i) {
    const CaptureImage img = RenderView(scene, caster, rig.frames[size_t(i)].camera, p, uint64_t(i));
    const FrameImages stored = LoadFrame(back, i);
    ASSERT_EQ(stored.rgb.size(), img.rgb.size());
    for (size_t k = 0; k < img.rgb.size(); ++k) ASSERT_EQ(ToByte(stored.rgb[k]), ToByte(img.rgb[k])) << k;
    ASSERT_EQ(stored.objectIds, img.ids);
    ASSERT_EQ(stored.depthMeters.size(), img.depth.size());
    for (size_t k = 0; k < img.depth.size(); ++k) ASSERT_FLOAT_EQ(stored.depthMeters[k], img.depth[k]);
  }
}

TEST(Capture, CaptureViewsRejectsBadRigsBeforeRendering) {
  const Scene scene = TwoObjects();
  Dataset rig;
  Frame f;
  f.filePath = "images/0000.png";
  f.camera = LookAtCamera(Vec3d(0, 1, 3), Vec3d(0, 0, 0), Vec3d(0, 1, 0), 1.0, 8, 8);
  auto expectError = [&](const Dataset& r, const std::string& part) {
    const std::string dir = test::TempDir();
    try {
      CaptureViews(scene, r, Quick(), dir);
      FAIL() << "no error for " << part;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
    EXPECT_FALSE(std::filesystem::exists(dir + "/transforms.json"));
    EXPECT_FALSE(std::filesystem::exists(dir + "/images"));
  };
  expectError(rig, "no frames");
  Dataset bad = rig;
  bad.frames = {f, f};
  expectError(bad, "written by another frame");
  bad.frames = {f};
  bad.frames[0].filePath = "../escape.png";
  expectError(bad, "file_path");
  bad.frames = {f, f};
  bad.frames[1].filePath = "images/0000.JPG";  // captured as images/0000.png, like frame 0
  expectError(bad, "written by another frame");
  bad.frames = {f, f};
  bad.frames[1].filePath = "images/0001.png";
  bad.frames[1].camera = Fisheye(Vec3d(0, 1, 3), Vec3d(0, 0, 0), 8, kPi);
  expectError(bad, "mixes pinhole and fisheye");
  bad.frames = {f};
  bad.frames[0].camera.width = 0;
  expectError(bad, "frame 0");
}

// A rig read from photographs names JPEGs (LLFF: images_8/DSC_0007.JPG), NeRF-synthetic no
// extension: the capture writes PNGs of the same names, and the frames and splits name them.
TEST(Capture, RigImageNamesBecomePngs) {
  const Scene scene = TwoObjects();
  Dataset rig;
  for (int i = 0; i < 3; ++i) {
    Frame f;
    f.filePath = i == 2 ? "train/r_2" : fmt::format("images_8/DSC_000{}.JPG", i);
    f.camera = LookAtCamera(Vec3d(i, 1, 3), Vec3d(0, 0, 0), Vec3d(0, 1, 0), 1.0, 8, 8);
    rig.frames.push_back(f);
  }
  rig.trainFiles = {"images_8/DSC_0000.JPG", "train/r_2"};
  rig.testFiles = {"images_8/DSC_0001.JPG"};
  const std::string dir = test::TempDir();
  const Dataset out = CaptureViews(scene, rig, Quick(), dir);
  const Dataset back = ReadDataset(dir);
  ASSERT_EQ(back.frames.size(), 3u);
  EXPECT_EQ(back.frames[0].filePath, "images_8/DSC_0000.png");
  EXPECT_EQ(back.frames[2].filePath, "train/r_2.png");
  EXPECT_TRUE(std::filesystem::exists(dir + "/images_8/DSC_0001.png"));
  EXPECT_EQ(back.Split("train"), (std::vector<int>{0, 2}));
  EXPECT_EQ(back.Split("test"), (std::vector<int>{1}));
}

}  // namespace
}  // namespace smoe
