// Built-in scenes (builtin.h): procedural meshes (mesh_gen.h), procedural 8-bit sRGB textures and
// KHR_lights_punctual lights, all in world space (metres, +Y up). Nothing here is random in the
// sense of varying between runs: texture noise is value noise whose lattice values come from
// smoe::Rng seeded by SeedFrom(texture seed, lattice x, lattice y), so every call produces the
// same scene (another libm may round sin/cos/pow differently in the last bit, which the
// committed-file test tolerates: 1e-5 on positions, one level on a few texels).
// scenes/NAME.glb are these scenes exported by `smoe scene export --all scenes`;
// tests/scene/builtin_test.cpp checks that they have not drifted.
//
// Light intensities follow KHR_lights_punctual: candela for point and spot lights (irradiance
// I / d^2 at distance d), lux for directional lights. They are chosen so that a white diffuse
// surface near the scene centre receives an irradiance of about 2-5, i.e. a reflected radiance
// (albedo / pi) E of order 1 before exposure.
#include "smoe/scene/builtin.h"

#include <array>
#include <cmath>
#include <filesystem>
#include <functional>

#include "smoe/core/error.h"
#include "smoe/core/rng.h"
#include "smoe/scene/gltf.h"
#include "smoe/scene/mesh_io.h"
#include "smoe/scene/mesh_gen.h"

namespace smoe {
namespace {

// ---------------------------------------------------------------------------------------------
// Procedural textures. Colours are display sRGB in [0, 1] (baseColorTexture is sRGB-encoded).

double Smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

double Fract(double x) { return x - std::floor(x); }

double Lattice(uint64_t seed, int64_t ix, int64_t iy) {
  Rng rng(SeedFrom(seed, uint64_t(ix), uint64_t(iy)));
  return rng.UniformDouble();
}

// Value noise in [0, 1): lattice values blended with the smoothstep fade.
double ValueNoise(uint64_t seed, double x, double y) {
  const double fx = std::floor(x), fy = std::floor(y);
  const int64_t ix = int64_t(fx), iy = int64_t(fy);
  const double tx = Smoothstep(0, 1, x - fx), ty = Smoothstep(0, 1, y - fy);
  const double a = Lattice(seed, ix, iy), b = Lattice(seed, ix + 1, iy);
  const double c = Lattice(seed, ix, iy + 1), d = Lattice(seed, ix + 1, iy + 1);
  return (a + (b - a) * tx) * (1 - ty) + (c + (d - c) * tx) * ty;
}

// Fractal sum of octaves (frequency x2, amplitude x0.5), normalised to [0, 1).
double Fbm(uint64_t seed, double x, double y, int octaves) {
  double sum = 0, norm = 0, amp = 1, freq = 1;
  for (int o = 0; o < octaves; ++o) {
    sum += amp * ValueNoise(SeedFrom(seed, uint64_t(o)), x * freq, y * freq);
    norm += amp;
    amp *= 0.5;
    freq *= 2.0;
  }
  return sum / norm;
}

Vec3d Mix(const Vec3d& a, const Vec3d& b, double t) { return a + (b - a) * t; }

// Samples srgb(u, v) at pixel centres; u to the right, v down (glTF texture coordinates).
Texture MakeTexture(const std::string& name, int width, int height, const std::function<Vec3d(double u, double v)>& srgb) {
  Texture tex;
  tex.name = name;
  tex.width = width;
  tex.height = height;
  tex.rgba.resize(size_t(width) * height * 4);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const Vec3d c = srgb((x + 0.5) / width, (y + 0.5) / height);
      uint8_t* p = &tex.rgba[(size_t(y) * width + x) * 4];
      for (int k = 0; k < 3; ++k) p[k] = uint8_t(std::lround(std::clamp(c[k], 0.0, 1.0) * 255.0));
      p[3] = 255;
    }
  return tex;
}

// Four planks along u with growth rings bent by noise, fine streaks, dark joints between planks
// and a staggered butt joint in every plank.
Texture WoodTexture() {
  const Vec3d light(0.80, 0.60, 0.38), dark(0.52, 0.32, 0.17);
  const int nPlanks = 4;
  return MakeTexture("wood", 256, 256, [&](double u, double v) -> Vec3d {
    const double pv = v * nPlanks;
    const int plank = std::min(nPlanks - 1, int(pv));
    const double g = pv - plank;  // across the plank, [0, 1)
    const uint64_t seed = SeedFrom(101, uint64_t(plank));
    const double offset = Lattice(seed, 0, 0), tone = 0.9 + 0.2 * Lattice(seed, 1, 0);
    const double warp = 0.45 * Fbm(seed, u * 3.0, g * 1.5, 3);
    const double ring = Fract((g * 1.6 + warp + offset) * 3.0 + u * 0.35);
    const double late = Smoothstep(0.55, 0.95, ring);  // dark latewood band at the end of every ring
    const double streak = Fbm(SeedFrom(seed, 7), u * 6.0, g * 48.0, 2);
    Vec3d c = Mix(light, dark, 0.75 * late) * (tone * (0.88 + 0.2 * streak));
    const double joint = std::min(g, 1.0 - g) * 256.0 / nPlanks;  // pixels to the plank edge
    const double butt = std::abs(u - Fract(0.27 + 0.41 * plank)) * 256.0;
    c *= 0.55 + 0.45 * Smoothstep(0.0, 1.5, std::min(joint, butt));
    return c;
  });
}

// A wallpaper: cream diamonds with rust dots on a muted teal ground, plaster-like mottling and a
// slight vertical gradient (lighter at the top).
Texture WallpaperTexture() {
  const Vec3d ground(0.33, 0.50, 0.53), motif(0.87, 0.81, 0.66), accent(0.72, 0.35, 0.21);
  const double cells = 6.0, pixelInCells = cells / 256.0;
  return MakeTexture("wallpaper", 256, 256, [&](double u, double v) -> Vec3d {
    const double fu = Fract(u * cells) - 0.5, fv = Fract(v * cells) - 0.5;
    // Anti-aliased coverage: 1 inside, 0 outside, blended over about one pixel.
    const double diamond = 1.0 - Smoothstep(-pixelInCells, pixelInCells, std::abs(fu) + std::abs(fv) - 0.3);
    const double dot = 1.0 - Smoothstep(-pixelInCells, pixelInCells, std::hypot(fu, fv) - 0.09);
    Vec3d c = Mix(Mix(ground, motif, diamond), accent, dot);
    const double mottle = Fbm(202, u * 8.0, v * 8.0, 4);
    return c * ((0.86 + 0.18 * mottle) * (1.05 - 0.15 * v));
  });
}

// nChecks x nChecks squares, colour a in the top-left one.
Texture CheckerTexture(const std::string& name, int size, int nChecks, const Vec3d& a, const Vec3d& b) {
  return MakeTexture(name, size, size, [&](double u, double v) -> Vec3d {
    const int i = int(u * nChecks), j = int(v * nChecks);
    return ((i + j) % 2 == 0) ? a : b;
  });
}

// White marble: veins along a noise-warped diagonal sine.
Texture MarbleTexture() {
  const Vec3d white(0.93, 0.92, 0.89), vein(0.42, 0.43, 0.48);
  return MakeTexture("marble", 256, 256, [&](double u, double v) -> Vec3d {
    const double w = 5.0 * Fbm(303, u * 3.0, v * 3.0, 5);
    const double s = std::abs(std::sin((u * 2.0 + v * 3.0) * kPi + w));
    const double veins = std::pow(1.0 - s, 6.0);
    return Mix(white, vein, 0.85 * veins) * (0.95 + 0.07 * Fbm(304, u * 20.0, v * 20.0, 2));
  });
}

// Eight colour bands along u with thin light lines between them and a faint weave along v.
Texture StripesTexture() {
  const std::array<Vec3d, 4> palette = {Vec3d(0.91, 0.49, 0.16), Vec3d(0.10, 0.52, 0.55), Vec3d(0.92, 0.86, 0.70),
                                        Vec3d(0.13, 0.19, 0.38)};
  const int nBands = 8;
  return MakeTexture("stripes", 256, 256, [&](double u, double v) -> Vec3d {
    const double b = u * nBands;
    const int band = std::min(nBands - 1, int(b));
    const double edge = std::min(b - band, band + 1 - b) * 256.0 / nBands;  // pixels to the band edge
    const Vec3d colour = Mix(Vec3d(0.97, 0.96, 0.93), palette[size_t(band) % palette.size()], Smoothstep(0.5, 1.5, edge));
    return colour * (0.93 + 0.07 * std::cos(v * 2.0 * kPi * 24.0));
  });
}

// ---------------------------------------------------------------------------------------------
// Scene assembly.

Material Pbr(const std::string& name, const Vec3f& linearBaseColor, float metallic, float roughness, int texture = -1) {
  Material m;
  m.name = name;
  m.baseColorFactor = Vec4f(linearBaseColor.x(), linearBaseColor.y(), linearBaseColor.z(), 1.f);
  m.baseColorTexture = texture;
  m.metallicFactor = metallic;
  m.roughnessFactor = roughness;
  return m;
}

struct Builder {
  Scene scene;

  int AddTexture(Texture t) {
    scene.textures.push_back(std::move(t));
    return int(scene.textures.size()) - 1;
  }
  int AddMaterial(Material m) {
    scene.materials.push_back(std::move(m));
    return int(scene.materials.size()) - 1;
  }
  void AddObject(const std::string& path, TriangleMesh mesh, int material, const Mat4d& worldFromLocal = Mat4d::Identity()) {
    SMOE_CHECK(scene.FindObject(path) < 0);
    TransformMesh(mesh, worldFromLocal);
    SetMaterial(mesh, material);
    Object o;
    o.path = path;
    o.nodeIndex = -1;
    o.mesh = std::move(mesh);
    scene.objects.push_back(std::move(o));
  }
  void AddPoint(const std::string& name, const Vec3f& position, const Vec3f& color, float candela) {
    Light l;
    l.name = name;
    l.type = LightType::Point;
    l.position = position;
    l.color = color;
    l.intensity = candela;
    scene.lights.push_back(l);
  }
  void AddDirectional(const std::string& name, const Vec3f& direction, const Vec3f& color, float lux) {
    Light l;
    l.name = name;
    l.type = LightType::Directional;
    l.direction = direction.normalized();
    l.color = color;
    l.intensity = lux;
    scene.lights.push_back(l);
  }
  void AddSpot(const std::string& name, const Vec3f& position, const Vec3f& target, const Vec3f& color, float candela,
               float innerRad, float outerRad) {
    Light l;
    l.name = name;
    l.type = LightType::Spot;
    l.position = position;
    l.direction = (target - position).normalized();
    l.color = color;
    l.intensity = candela;
    l.innerConeAngle = innerRad;
    l.outerConeAngle = outerRad;
    scene.lights.push_back(l);
  }
  // A perspective camera at eye looking at target with +Y up (OpenGL axes: it looks down -Z).
  void AddViewCamera(const Vec3d& eye, const Vec3d& target, double yfov) {
    const Vec3d forward = (target - eye).normalized();
    const Vec3d right = forward.cross(Vec3d::UnitY()).normalized();
    const Vec3d up = right.cross(forward);
    SceneCamera cam;
    cam.name = "view";
    cam.perspective = true;
    cam.yfov = yfov;
    cam.aspectRatio = 1.0;
    cam.znear = 0.05;
    cam.zfar = 20.0;
    cam.worldFromCamera = Mat4d::Identity();
    cam.worldFromCamera.block<3, 1>(0, 0) = right;
    cam.worldFromCamera.block<3, 1>(0, 1) = up;
    cam.worldFromCamera.block<3, 1>(0, 2) = -forward;
    cam.worldFromCamera.block<3, 1>(0, 3) = eye;
    scene.cameras.push_back(cam);
  }
};

Mat4d At(double x, double y, double z) { return TranslationMatrix(Vec3d(x, y, z)); }
double Deg(double degrees) { return degrees * kPi / 180.0; }

// Table top y in [-0.46, -0.40], backdrop y in [-0.44, 0.51]: bounds centre (0, 0.025, 0).
Scene StillLife() {
  Builder b;
  const int wood = b.AddTexture(WoodTexture());
  const int wallpaper = b.AddTexture(WallpaperTexture());
  const int tableMat = b.AddMaterial(Pbr("table_wood", Vec3f::Ones(), 0.f, 0.65f, wood));
  const int backdropMat = b.AddMaterial(Pbr("backdrop_wallpaper", Vec3f::Ones(), 0.f, 0.9f, wallpaper));
  b.AddObject("table", MakeBox(Vec3f(1.6f, 0.06f, 0.9f), 4), tableMat, At(0, -0.43, 0));
  // The plane faces +Y; turning it +90 degrees about X makes it face the viewer (+Z), image upright.
  b.AddObject("backdrop", MakePlane(1.6f, 0.95f, 16, 10), backdropMat,
              At(0, 0.035, -0.44) * RotationMatrix(Vec3d::UnitX(), Deg(90)));
  struct SphereSpec {
    const char* material;
    Vec3f color;  // linear; for metals the specular colour F0
    float metallic, roughness;
    float x, z;
  };
  const std::array<SphereSpec, 5> spheres = {{{"chrome", Vec3f(0.95f, 0.95f, 0.95f), 1.f, 0.05f, -0.56f, 0.08f},
                                              {"red_plastic", Vec3f(0.80f, 0.06f, 0.05f), 0.f, 0.2f, -0.28f, -0.06f},
                                              {"gold", Vec3f(1.00f, 0.77f, 0.34f), 1.f, 0.35f, 0.0f, 0.10f},
                                              {"blue_plastic", Vec3f(0.08f, 0.20f, 0.70f), 0.f, 0.55f, 0.28f, -0.04f},
                                              {"copper", Vec3f(0.95f, 0.64f, 0.54f), 1.f, 0.8f, 0.56f, 0.06f}}};
  const float radius = 0.11f;
  for (size_t i = 0; i < spheres.size(); ++i) {
    const SphereSpec& s = spheres[i];
    const int mat = b.AddMaterial(Pbr(s.material, s.color, s.metallic, s.roughness));
    // Sunk 2 mm into the table so that no crack of background shows under a sphere.
    b.AddObject(fmt::format("spheres/sphere_{}", i), MakeUvSphere(radius, 48, 24), mat, At(s.x, -0.40 + radius - 0.002, s.z));
  }
  b.AddPoint("key", Vec3f(-0.7f, 0.9f, 0.9f), Vec3f(1.0f, 0.95f, 0.85f), 6.f);
  b.AddDirectional("fill", Vec3f(0.5f, -0.6f, -0.6f), Vec3f(0.85f, 0.9f, 1.0f), 1.f);
  b.AddViewCamera(Vec3d(0, 0.35, 2.2), Vec3d(0, -0.1, 0), 0.7);
  return std::move(b.scene);
}

// Floor y = -0.1, x in [-0.5, 0.5], z in [-1, 1]; objects up to y = 0.22: centre (0, 0.06, 0).
Scene Checkerboard() {
  Builder b;
  // Blue and black squares of 0.125 m, as in the thesis's Fig. 1.4; the texture holds 8 x 8 and
  // repeats twice along the 2 m depth.
  const int checker = b.AddTexture(CheckerTexture("checker", 256, 8, Vec3d(0.12, 0.27, 0.80), Vec3d(0.03, 0.03, 0.04)));
  const int floorMat = b.AddMaterial(Pbr("checker", Vec3f::Ones(), 0.f, 0.6f, checker));
  const int mirrorMat = b.AddMaterial(Pbr("mirror", Vec3f(0.95f, 0.95f, 0.95f), 1.f, 0.05f));
  const int redMat = b.AddMaterial(Pbr("red_gloss", Vec3f(0.75f, 0.05f, 0.04f), 0.f, 0.15f));
  const int goldMat = b.AddMaterial(Pbr("gold", Vec3f(1.00f, 0.77f, 0.34f), 1.f, 0.3f));
  b.AddObject("floor", MakePlane(1.0f, 2.0f, 16, 32, Vec2f(1.f, 2.f)), floorMat, At(0, -0.1, 0));
  b.AddObject("sphere", MakeUvSphere(0.14f, 64, 32), mirrorMat, At(-0.18, -0.1 + 0.14, 0.45));
  b.AddObject("cube", MakeBox(Vec3f(0.22f, 0.22f, 0.22f), 4), redMat,
              At(0.2, -0.1 + 0.11, 0.0) * RotationMatrix(Vec3d::UnitY(), Deg(30)));
  b.AddObject("cylinder", MakeCylinder(0.08f, 0.32f, 64, 8, true), goldMat, At(-0.02, -0.1 + 0.16, -0.55));
  b.AddDirectional("sun", Vec3f(0.35f, -1.f, -0.45f), Vec3f(1.0f, 0.97f, 0.9f), 2.5f);
  b.AddPoint("lamp", Vec3f(0.7f, 0.7f, 0.9f), Vec3f(0.9f, 0.95f, 1.0f), 3.f);
  b.AddViewCamera(Vec3d(0, 0.3, 2.0), Vec3d(0, -0.05, 0), 0.7);
  return std::move(b.scene);
}

// Base top at y = -0.3, rods up to y = 0.42, x and z within +-0.6: centre (0, 0.04, 0).
Scene ThinCurved() {
  Builder b;
  const int marble = b.AddTexture(MarbleTexture());
  const int stripes = b.AddTexture(StripesTexture());
  const int baseMat = b.AddMaterial(Pbr("marble", Vec3f::Ones(), 0.f, 0.55f, marble));
  const int goldMat = b.AddMaterial(Pbr("gold", Vec3f(1.00f, 0.77f, 0.34f), 1.f, 0.15f));
  const int copperMat = b.AddMaterial(Pbr("copper", Vec3f(0.95f, 0.64f, 0.54f), 1.f, 0.25f));
  Material sheetMat = Pbr("striped_gloss", Vec3f::Ones(), 0.f, 0.25f, stripes);
  sheetMat.doubleSided = true;
  const int sheet = b.AddMaterial(sheetMat);
  b.AddObject("base", MakeCylinder(0.6f, 0.04f, 96, 1, true), baseMat, At(0, -0.32, 0));
  // Standing ring (turned into the XY plane, then 25 degrees about Y) resting on the base.
  b.AddObject("torus", MakeTorus(0.22f, 0.03f, 96, 24), goldMat,
              At(-0.22, -0.3 + 0.22 + 0.03, 0.0) * RotationMatrix(Vec3d::UnitY(), Deg(-25)) *
                  RotationMatrix(Vec3d::UnitX(), Deg(90)));
  struct RodSpec {
    const char* material;
    Vec3f color;
    float metallic, roughness, radius;
    Vec3f a, b;
  };
  const std::array<RodSpec, 4> rods = {
      {{"chrome", Vec3f(0.95f, 0.95f, 0.95f), 1.f, 0.05f, 0.008f, Vec3f(0.12f, -0.30f, 0.22f), Vec3f(0.02f, 0.42f, 0.05f)},
       {"black_plastic", Vec3f(0.02f, 0.02f, 0.02f), 0.f, 0.1f, 0.008f, Vec3f(0.30f, -0.30f, 0.05f), Vec3f(0.42f, 0.36f, -0.12f)},
       {"red_plastic", Vec3f(0.70f, 0.04f, 0.03f), 0.f, 0.2f, 0.01f, Vec3f(0.40f, -0.30f, 0.30f), Vec3f(0.22f, 0.26f, 0.40f)},
       // Lying on the base.
       {"brushed_steel", Vec3f(0.80f, 0.80f, 0.82f), 1.f, 0.3f, 0.008f, Vec3f(-0.45f, -0.292f, 0.35f),
        Vec3f(0.10f, -0.292f, 0.45f)}}};
  for (size_t i = 0; i < rods.size(); ++i) {
    const RodSpec& r = rods[i];
    const int mat = b.AddMaterial(Pbr(r.material, r.color, r.metallic, r.roughness));
    b.AddObject(fmt::format("rods/rod_{}", i), MakeRod(r.a, r.b, r.radius, 12, 12), mat);
  }
  // 4.5 turns of radius 0.08 m rising from y = -0.28 to 0.22.
  std::vector<Vec3f> helix;
  const int nHelix = 181;
  for (int k = 0; k < nHelix; ++k) {
    const double s = double(k) / (nHelix - 1), angle = 4.5 * 2.0 * kPi * s;
    helix.push_back(Vec3d(0.22 + 0.08 * std::cos(angle), -0.28 + 0.5 * s, -0.28 - 0.08 * std::sin(angle)).cast<float>());
  }
  b.AddObject("helix", MakeTube(helix, 0.01f, 10, true), copperMat);
  // A curved screen behind the objects, concave side (its front) towards +Z, standing on the base.
  b.AddObject("sheet", MakeCylindricalSheet(0.5f, float(Deg(100)), 0.5f, 48, 8), sheet,
              At(0, -0.05, 0.05) * RotationMatrix(Vec3d::UnitY(), Deg(180)));
  b.AddPoint("key", Vec3f(0.7f, 0.9f, 0.9f), Vec3f(1.0f, 0.96f, 0.9f), 6.f);
  b.AddSpot("spot", Vec3f(-0.8f, 1.1f, 0.5f), Vec3f(0.f, -0.2f, 0.f), Vec3f(0.9f, 0.93f, 1.0f), 8.f, 0.3f, 0.45f);
  b.AddViewCamera(Vec3d(0, 0.45, 2.1), Vec3d(0, 0.02, 0), 0.7);
  return std::move(b.scene);
}

// About 250 triangles: floor y = -0.1, objects up to y = 0.14.
Scene Tiny() {
  Builder b;
  const int checker = b.AddTexture(CheckerTexture("grey_checker", 64, 4, Vec3d(0.85, 0.85, 0.85), Vec3d(0.35, 0.35, 0.35)));
  const int floorMat = b.AddMaterial(Pbr("grey_checker", Vec3f::Ones(), 0.f, 0.8f, checker));
  const int metalMat = b.AddMaterial(Pbr("polished_metal", Vec3f(0.90f, 0.90f, 0.92f), 1.f, 0.15f));
  const int plasticMat = b.AddMaterial(Pbr("blue_plastic", Vec3f(0.08f, 0.20f, 0.70f), 0.f, 0.4f));
  b.AddObject("floor", MakePlane(0.8f, 0.8f, 2, 2, Vec2f(2.f, 2.f)), floorMat, At(0, -0.1, 0));
  b.AddObject("ball", MakeUvSphere(0.12f, 16, 8), metalMat, At(-0.12, 0.02, 0.05));
  b.AddObject("block", MakeBox(Vec3f(0.16f, 0.16f, 0.16f), 1), plasticMat, At(0.16, -0.02, -0.06));
  b.AddPoint("key", Vec3f(0.5f, 0.8f, 0.6f), Vec3f::Ones(), 3.f);
  b.AddViewCamera(Vec3d(0, 0.3, 1.4), Vec3d(0, 0, 0), 0.7);
  return std::move(b.scene);
}

struct Entry {
  const char* name;
  const char* description;
  Scene (*make)();
};

// The first entry is the default scene.
const std::array<Entry, 4> kScenes = {{
    {"still-life",
     "five spheres of increasing roughness (0.05-0.8; chrome, plastic, gold, copper) on a wooden table before a "
     "patterned backdrop; point + directional light",
     StillLife},
    {"checkerboard",
     "blue-black checkerboard floor running along the view direction (-Z) with a chrome sphere, a glossy red cube "
     "and a gold cylinder; directional + point light",
     Checkerboard},
    {"thin-curved",
     "thin and curved shapes on a marble disc: gold torus, thin metal and plastic rods, copper helix, striped "
     "curved sheet; point + spot light",
     ThinCurved},
    {"tiny", "three objects, ~250 triangles, for quick tests: metal ball and plastic block on a grey checker floor",
     Tiny},
}};

std::string ValidNames() {
  std::string names;
  for (const Entry& e : kScenes) names += (names.empty() ? "" : ", ") + std::string(e.name);
  return names;
}

}  // namespace

std::vector<BuiltinSceneInfo> BuiltinScenes() {
  std::vector<BuiltinSceneInfo> list;
  for (const Entry& e : kScenes) list.push_back({e.name, e.description});
  return list;
}

std::string DefaultBuiltinScene() { return kScenes.front().name; }

bool IsBuiltinScene(const std::string& name) {
  for (const Entry& e : kScenes)
    if (name == e.name) return true;
  return false;
}

Scene MakeBuiltinScene(const std::string& name) {
  for (const Entry& e : kScenes)
    if (name == e.name) {
      Scene scene = e.make();
      scene.sourcePath = name;
      return scene;
    }
  throw Error("unknown built-in scene '{}' (valid names: {})", name, ValidNames());
}

Scene LoadSceneArgument(const std::string& fileOrName) {
  std::error_code ec;
  if (std::filesystem::is_regular_file(fileOrName, ec)) return IsMeshFile(fileOrName) ? LoadMeshFile(fileOrName) : LoadGltf(fileOrName);
  if (IsBuiltinScene(fileOrName)) return MakeBuiltinScene(fileOrName);
  throw Error("scene '{}' is neither a glTF (or OBJ, PLY, STL, OFF) file nor a built-in scene (built-in: {})", fileOrName,
              ValidNames());
}

}  // namespace smoe
