// smoe capture: ground-truth renders of a glTF scene from the cameras of a rig.
// In: a Scene, a rig Dataset (cameras, no images), CaptureParams. Out: per view an 8-bit sRGB
// colour PNG, a float32 EXR depth map ("Z"), a 16-bit object-ID PNG, and transforms.json.
//
// Radiance at a camera-ray hit = emission + direct light of the punctual lights (hard shadows)
// + environment light on the diffuse lobe (cosine-weighted rays with visibility) + one specular
// bounce (a ray mirrored about a GGX-sampled microfacet normal, weighted by the specular lobe's
// directional albedo). The BRDF is glTF 2.0's
// metallic-roughness model (glTF 2.0 specification, Appendix B "BRDF Implementation"):
//   f = (1 - F) (1 - metallic) baseColor / pi + F D V,
//   F = F0 + (1 - F0) (1 - |V.H|)^5, F0 = mix(0.04, baseColor, metallic)   (Schlick 1994),
//   D = a^2 / (pi ((N.H)^2 (a^2 - 1) + 1)^2), a = roughness^2          (Trowbridge-Reitz / GGX),
//   V = 0.5 / (N.L sqrt((N.V)^2 (1 - a^2) + a^2) + N.V sqrt((N.L)^2 (1 - a^2) + a^2))
//                                                        (height-correlated Smith, Heitz 2014).
// Lights follow KHR_lights_punctual: point/spot intensity in candela with inverse-square falloff
// and the recommended range window clamp(1 - (d/range)^4, 0, 1)^2, spot cone falloff
// t = saturate(cos(angle) * scale + offset), scale = 1 / max(0.001, cos(inner) - cos(outer)),
// offset = -cos(outer) * scale, attenuation t^2; directional intensity in lux.
// The specular bounce uses the split-sum idea (Karis 2013, "Real Shading in Unreal Engine 4"):
// the reflected radiance is weighted by the lobe's directional albedo F0 A + B, with A, B from
// Karis's analytic fit ("Physically Based Shading on Mobile", 2014).
// Determinism: every random number of a pixel comes from its own Rng(SeedFrom(seed, view, pixel));
// tiles only group work, so the result does not depend on thread count or tile size.
#include "smoe/capture/capture.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/core/progress.h"
#include "smoe/core/rng.h"
#include "smoe/io/image.h"
#include "smoe/io/point_cloud.h"

namespace smoe {

void CaptureParams::Validate() const {
  if (spp < 1) throw Error("capture: spp must be >= 1, got {}", spp);
  if (!(exposure > 0.f) || !std::isfinite(exposure)) throw Error("capture: exposure must be > 0, got {}", exposure);
  if (tileSize < 1) throw Error("capture: tileSize must be >= 1, got {}", tileSize);
  if (environmentSamples < 0) throw Error("capture: environmentSamples must be >= 0, got {}", environmentSamples);
  if (plyPoints < 0 || plyPoints > 100000000)
    throw Error("capture: --ply-points must be in [0, 1e8] (0 = no point cloud), got {}", plyPoints);
  for (int c = 0; c < 3; ++c) {
    if (!(background[c] >= 0.f && background[c] <= 1.f))
      throw Error("capture: background must be in [0,1], got {},{},{}", background[0], background[1], background[2]);
    if (!(environmentTop[c] >= 0.f) || !std::isfinite(environmentTop[c]))
      throw Error("capture: environmentTop must be finite and >= 0, got {},{},{}", environmentTop[0], environmentTop[1],
                  environmentTop[2]);
    if (!(environmentBottom[c] >= 0.f) || !std::isfinite(environmentBottom[c]))
      throw Error("capture: environmentBottom must be finite and >= 0, got {},{},{}", environmentBottom[0],
                  environmentBottom[1], environmentBottom[2]);
  }
}

std::vector<Light> EffectiveLights(const Scene& scene, const CaptureParams& params) {
  if (!scene.lights.empty() || !params.defaultLights) return scene.lights;
  // The default rig documented in capture.h: directional, so independent of the scene's scale.
  Light key;
  key.name = "default key";
  key.type = LightType::Directional;
  key.intensity = 1.5f;
  key.direction = -Vec3f(1.f, 2.f, 1.5f).normalized();
  Light fill;
  fill.name = "default fill";
  fill.type = LightType::Directional;
  fill.intensity = 0.5f;
  fill.direction = -Vec3f(-1.5f, 0.5f, -1.f).normalized();
  return {key, fill};
}

namespace {

constexpr float kInvPi = float(1.0 / kPi);
constexpr int kMaxSurfaceSkips = 64;    // Alpha holes crossed before a ray counts as blocked.
constexpr float kMinRoughness = 0.02f;  // Keeps D finite for point lights on perfect mirrors.
// Path regularisation (Kaplanyan & Dachsbacher 2013, "Path Space Regularization for Holistic
// and Robust Light Transport"): surfaces seen in the mirror bounce are shaded at least this
// rough, so a point light's pin-point highlight on a chrome ball does not turn into fireflies
// on every dull surface that reflects the ball at a 4 % weight.
constexpr float kSecondaryMinRoughness = 0.35f;

// Neutral grey dielectric for triangles without a material (glTF's own default is a white
// rough metal, which renders nearly black under the default environment).
Material DefaultMaterial() {
  Material m;
  m.name = "default";
  m.baseColorFactor = Vec4f(0.8f, 0.8f, 0.8f, 1.f);
  m.metallicFactor = 0.f;
  m.roughnessFactor = 0.5f;
  return m;
}

struct Context {
  const Scene& scene;
  const RayCaster& caster;
  const CaptureParams& params;
  std::vector<Light> lights;
  Material defaultMaterial = DefaultMaterial();
  std::array<float, 256> srgbToLinear{};
  float eps = 1e-5f;        // Ray origin offset along the geometric normal (scene-scale aware).
  bool anyAlpha = false;    // Some material is MASK or BLEND: shadow rays must test alpha.
  Vec3f backgroundLinear = Vec3f::Zero();
};

/// Throws for materials/textures/lights the renderer cannot use faithfully.
void ValidateScene(const Scene& scene, const std::vector<Light>& lights) {
  for (size_t t = 0; t < scene.textures.size(); ++t) {
    const Texture& tex = scene.textures[t];
    if (tex.width <= 0 || tex.height <= 0 || tex.rgba.size() != size_t(tex.width) * size_t(tex.height) * 4)
      throw Error("capture: texture {} ('{}') is {}x{} with {} bytes of RGBA", t, tex.name, tex.width, tex.height,
                  tex.rgba.size());
  }
  for (size_t m = 0; m < scene.materials.size(); ++m) {
    const Material& mat = scene.materials[m];
    for (int tex : {mat.baseColorTexture, mat.metallicRoughnessTexture, mat.emissiveTexture})
      if (tex < -1 || tex >= int(scene.textures.size()))
        throw Error("capture: material {} ('{}') uses texture {} of {}", m, mat.name, tex, scene.textures.size());
    if (!mat.baseColorFactor.allFinite() || !mat.emissiveFactor.allFinite() || !std::isfinite(mat.metallicFactor) ||
        !std::isfinite(mat.roughnessFactor) || !std::isfinite(mat.alphaCutoff))
      throw Error("capture: material {} ('{}') has non-finite factors", m, mat.name);
  }
  for (size_t l = 0; l < lights.size(); ++l) {
    const Light& light = lights[l];
    if (!std::isfinite(light.intensity) || light.intensity < 0.f || !light.color.allFinite() ||
        (light.color.array() < 0.f).any())
      throw Error("capture: light {} ('{}') has an invalid intensity {} or colour", l, light.name, light.intensity);
    if (light.type != LightType::Directional && !light.position.allFinite())
      throw Error("capture: light {} ('{}') has a non-finite position", l, light.name);
    if (light.type != LightType::Point && (!light.direction.allFinite() || light.direction.squaredNorm() < 1e-12f))
      throw Error("capture: light {} ('{}') has no valid direction", l, light.name);
    if (!std::isfinite(light.range) || light.range < 0.f)
      throw Error("capture: light {} ('{}') has an invalid range {}", l, light.name, light.range);
  }
}

Context MakeContext(const Scene& scene, const RayCaster& caster, const CaptureParams& params) {
  Context c{scene, caster, params, EffectiveLights(scene, params)};
  ValidateScene(scene, c.lights);
  for (Light& l : c.lights)
    if (l.type != LightType::Point) l.direction.normalize();
  for (int i = 0; i < 256; ++i) c.srgbToLinear[size_t(i)] = SrgbToLinear(float(i) / 255.f);
  for (const Material& m : scene.materials)
    if (m.alphaMode != AlphaMode::Opaque) c.anyAlpha = true;
  // Hit points carry float rounding relative to their magnitude and the scene's extent.
  const Bounds3f b = scene.Bounds();
  float scale = 1e-3f;
  if (!b.Empty() && b.min.allFinite() && b.max.allFinite())
    scale = std::max({scale, b.Diagonal(), b.min.cwiseAbs().maxCoeff(), b.max.cwiseAbs().maxCoeff()});
  c.eps = 2e-5f * scale;
  for (int k = 0; k < 3; ++k) c.backgroundLinear[k] = SrgbToLinear(params.background[k]);
  return c;
}

// ---- textures -------------------------------------------------------------------------------

int WrapTexel(int64_t i, int n, bool repeat, bool mirror) {
  if (mirror) {
    const int64_t period = 2 * int64_t(n);
    int64_t m = i % period;
    if (m < 0) m += period;
    return int(m < n ? m : period - 1 - m);
  }
  if (repeat) {
    int64_t m = i % n;
    return int(m < 0 ? m + n : m);
  }
  return int(std::clamp<int64_t>(i, 0, n - 1));
}

Vec4f Texel(const Context& c, const Texture& t, int x, int y, bool srgb) {
  const uint8_t* p = &t.rgba[(size_t(y) * size_t(t.width) + size_t(x)) * 4];
  if (srgb) return Vec4f(c.srgbToLinear[p[0]], c.srgbToLinear[p[1]], c.srgbToLinear[p[2]], p[3] / 255.f);
  return Vec4f(p[0] / 255.f, p[1] / 255.f, p[2] / 255.f, p[3] / 255.f);
}

/// Texture lookup at uv (glTF: origin at the image's top-left). sRGB texels are decoded before
/// filtering so bilinear weights mix linear values; alpha is always linear.
Vec4f SampleTexture(const Context& c, const Texture& t, Vec2f uv, bool srgb) {
  if (!uv.allFinite()) uv = Vec2f::Zero();
  // Bounded coordinates keep the integer conversion defined for absurd uvs.
  const double x = std::clamp(double(uv.x()) * t.width, -1e9, 1e9);
  const double y = std::clamp(double(uv.y()) * t.height, -1e9, 1e9);
  const bool repS = t.wrapRepeatS || t.mirrorS, repT = t.wrapRepeatT || t.mirrorT;
  if (t.nearest) {
    const int ix = WrapTexel(int64_t(std::floor(x)), t.width, repS, t.mirrorS);
    const int iy = WrapTexel(int64_t(std::floor(y)), t.height, repT, t.mirrorT);
    return Texel(c, t, ix, iy, srgb);
  }
  const double fx = x - 0.5, fy = y - 0.5;  // texel centres at integer + 0.5
  const double x0 = std::floor(fx), y0 = std::floor(fy);
  const float tx = float(fx - x0), ty = float(fy - y0);
  const int xa = WrapTexel(int64_t(x0), t.width, repS, t.mirrorS), xb = WrapTexel(int64_t(x0) + 1, t.width, repS, t.mirrorS);
  const int ya = WrapTexel(int64_t(y0), t.height, repT, t.mirrorT), yb = WrapTexel(int64_t(y0) + 1, t.height, repT, t.mirrorT);
  const Vec4f top = (1.f - tx) * Texel(c, t, xa, ya, srgb) + tx * Texel(c, t, xb, ya, srgb);
  const Vec4f bottom = (1.f - tx) * Texel(c, t, xa, yb, srgb) + tx * Texel(c, t, xb, yb, srgb);
  return (1.f - ty) * top + ty * bottom;
}

// ---- materials ------------------------------------------------------------------------------

struct SurfaceSample {
  Vec3f baseColor = Vec3f::Ones();
  float metallic = 0.f, roughness = 1.f;
  Vec3f emissive = Vec3f::Zero();
};

const Material& MaterialOf(const Context& c, const Hit& hit) {
  return hit.material >= 0 && hit.material < int(c.scene.materials.size()) ? c.scene.materials[size_t(hit.material)]
                                                                             : c.defaultMaterial;
}

Vec2f TexCoord(const Hit& hit, int set) { return set == 1 ? hit.uv1 : hit.uv; }

float Alpha(const Context& c, const Material& m, const Hit& hit) {
  float a = m.baseColorFactor[3];
  if (m.baseColorTexture >= 0)
    a *= SampleTexture(c, c.scene.textures[size_t(m.baseColorTexture)], TexCoord(hit, m.baseColorTexCoord), true)[3];
  return a;
}

SurfaceSample EvalMaterial(const Context& c, const Hit& hit) {
  const Material& m = MaterialOf(c, hit);
  SurfaceSample s;
  Vec4f base = m.baseColorFactor;
  if (m.baseColorTexture >= 0)
    base = base.cwiseProduct(
        SampleTexture(c, c.scene.textures[size_t(m.baseColorTexture)], TexCoord(hit, m.baseColorTexCoord), true));
  s.baseColor = base.head<3>().cwiseMax(0.f).cwiseMin(1.f);
  s.metallic = m.metallicFactor;
  s.roughness = m.roughnessFactor;
  if (m.metallicRoughnessTexture >= 0) {
    const Vec4f mr = SampleTexture(c, c.scene.textures[size_t(m.metallicRoughnessTexture)],
                                   TexCoord(hit, m.metallicRoughnessTexCoord), false);
    s.roughness *= mr[1];
    s.metallic *= mr[2];
  }
  s.metallic = std::clamp(s.metallic, 0.f, 1.f);
  s.roughness = std::clamp(s.roughness, kMinRoughness, 1.f);
  s.emissive = m.emissiveFactor.cwiseMax(0.f);
  if (m.emissiveTexture >= 0 && s.emissive.squaredNorm() > 0.f)
    s.emissive = s.emissive.cwiseProduct(
        SampleTexture(c, c.scene.textures[size_t(m.emissiveTexture)], TexCoord(hit, m.emissiveTexCoord), true)
            .head<3>());
  return s;
}

// ---- BRDF (glTF 2.0 Appendix B) ---------------------------------------------------------------

Vec3f F0Of(const SurfaceSample& s) { return Vec3f::Constant(0.04f) * (1.f - s.metallic) + s.baseColor * s.metallic; }

Vec3f Schlick(const Vec3f& f0, float vDotH) {
  const float m = std::clamp(1.f - vDotH, 0.f, 1.f);
  const float m2 = m * m;
  return f0 + (Vec3f::Ones() - f0) * (m2 * m2 * m);
}

/// f(l, v) of the glTF metallic-roughness BRDF (without the cosine); n, l, v unit, n.l > 0.
/// diffuseOnly drops the specular lobe (the environment's diffuse estimator).
Vec3f EvalBrdf(const SurfaceSample& s, const Vec3f& n, const Vec3f& v, const Vec3f& l, bool diffuseOnly) {
  const float nDotL = std::max(n.dot(l), 1e-4f);
  const float nDotV = std::max(n.dot(v), 1e-4f);
  Vec3f h = l + v;
  h = h.squaredNorm() > 1e-20f ? Vec3f(h.normalized()) : n;
  const float vDotH = std::clamp(std::abs(v.dot(h)), 0.f, 1.f);
  const Vec3f f = Schlick(F0Of(s), vDotH);
  const Vec3f diffuse = (Vec3f::Ones() - f).cwiseProduct(s.baseColor) * ((1.f - s.metallic) * kInvPi);
  if (diffuseOnly) return diffuse;
  const float a = s.roughness * s.roughness, a2 = a * a;
  // (N.H)^2 (a^2 - 1) + 1 = |N x H|^2 + (N.H)^2 a^2 for unit vectors: no cancellation near N = H.
  const float nDotH = n.dot(h);
  const float denom = n.cross(h).squaredNorm() + nDotH * nDotH * a2;
  const float d = a2 / (float(kPi) * std::max(denom * denom, 1e-30f));
  const float vis = 0.5f / (nDotL * std::sqrt(nDotV * nDotV * (1.f - a2) + a2) +
                            nDotV * std::sqrt(nDotL * nDotL * (1.f - a2) + a2));
  return diffuse + f * (d * vis);
}

/// Directional albedo of the specular lobe, F0 A + B (Karis 2014 analytic fit of the split-sum
/// environment BRDF), weighting the mirror bounce.
Vec3f SpecularAlbedo(const SurfaceSample& s, float nDotV) {
  const Vec4f c0(-1.f, -0.0275f, -0.572f, 0.022f), c1(1.f, 0.0425f, 1.04f, -0.04f);
  const Vec4f r = s.roughness * c0 + c1;
  const float a004 = std::min(r[0] * r[0], std::exp2(-9.28f * nDotV)) * r[0] + r[1];
  const float a = -1.04f * a004 + r[2], b = 1.04f * a004 + r[3];
  return (F0Of(s) * a + Vec3f::Constant(b)).cwiseMax(0.f).cwiseMin(1.f);
}

// ---- rays -----------------------------------------------------------------------------------

Vec3f EnvironmentRadiance(const Context& c, const Vec3f& dir) {
  const float t = std::clamp(0.5f * (dir.y() + 1.f), 0.f, 1.f);
  return c.params.environmentBottom + t * (c.params.environmentTop - c.params.environmentBottom);
}

/// Whether a hit surface stops the ray: opaque always, MASK when alpha >= cutoff, BLEND with
/// probability alpha (rng) or when alpha >= 0.5 (no rng: the depth / ID ray).
bool Stops(const Context& c, const Hit& hit, Rng* rng) {
  const Material& m = MaterialOf(c, hit);
  if (m.alphaMode == AlphaMode::Opaque) return true;
  const float a = Alpha(c, m, hit);
  if (m.alphaMode == AlphaMode::Mask) return a >= m.alphaCutoff;
  if (!rng) return a >= 0.5f;
  return rng->Uniform() < a;
}

/// First surface along ray that stops it, starting from a known first hit (or none).
std::optional<Hit> ResolveSurface(const Context& c, const Ray& ray, std::optional<Hit> hit, Rng* rng) {
  for (int skip = 0; hit && skip < kMaxSurfaceSkips; ++skip) {
    if (!c.anyAlpha || Stops(c, *hit, rng)) return hit;
    hit = c.caster.Intersect(ray, hit->distance + c.eps);
  }
  return c.anyAlpha ? std::nullopt : hit;
}

std::optional<Hit> TraceSurface(const Context& c, const Ray& ray, Rng* rng) {
  return ResolveSurface(c, ray, c.caster.Intersect(ray), rng);
}

/// True when nothing stops the segment origin + t dir, t in (0, tMax).
bool Visible(const Context& c, const Vec3d& origin, const Vec3f& dir, float tMax, Rng& rng) {
  const Vec3d d = dir.cast<double>();
  if (!c.anyAlpha) return !c.caster.Occluded(origin, d, 0.f, tMax);
  const Ray ray{origin, d};
  float tMin = 0.f;
  for (int skip = 0; skip < kMaxSurfaceSkips; ++skip) {
    const std::optional<Hit> hit = c.caster.Intersect(ray, tMin, tMax);
    if (!hit) return true;
    if (Stops(c, *hit, &rng)) return false;
    tMin = hit->distance + c.eps;
  }
  return false;
}

/// Orthonormal basis around unit n (Duff et al. 2017, "Building an Orthonormal Basis, Revisited").
void Basis(const Vec3f& n, Vec3f& t, Vec3f& b) {
  const float sign = std::copysign(1.f, n.z());
  const float a = -1.f / (sign + n.z());
  const float bb = n.x() * n.y() * a;
  t = Vec3f(1.f + sign * n.x() * n.x() * a, sign * bb, -sign * n.x());
  b = Vec3f(bb, sign + n.y() * n.y() * a, -n.y());
}

/// Cosine-weighted direction about n (Malley's method: uniform disk point lifted to the hemisphere).
Vec3f CosineSample(const Vec3f& n, Rng& rng) {
  const float u1 = rng.Uniform(), u2 = rng.Uniform();
  const float r = std::sqrt(u1), phi = float(2.0 * kPi) * u2;
  Vec3f t, b;
  Basis(n, t, b);
  return (r * std::cos(phi) * t + r * std::sin(phi) * b + std::sqrt(std::max(0.f, 1.f - u1)) * n).normalized();
}

// ---- shading --------------------------------------------------------------------------------

/// Irradiance-at-normal-incidence of a light at p, its direction wi (towards the light) and the
/// distance to it (infinity for directional lights). False when the light cannot reach p.
bool LightIncidence(const Light& light, const Vec3f& p, Vec3f& wi, Vec3f& irradiance, float& distance) {
  if (light.type == LightType::Directional) {
    wi = -light.direction;
    distance = std::numeric_limits<float>::infinity();
    irradiance = light.color * light.intensity;
    return true;
  }
  const Vec3f toLight = light.position - p;
  distance = toLight.norm();
  if (!(distance > 0.f)) return false;
  wi = toLight / distance;
  float attenuation = 1.f / (distance * distance);
  if (light.range > 0.f) {
    const float q = distance / light.range;
    const float w = std::clamp(1.f - q * q * q * q, 0.f, 1.f);
    attenuation *= w * w;
  }
  if (light.type == LightType::Spot) {
    const float cosOuter = std::cos(light.outerConeAngle), cosInner = std::cos(light.innerConeAngle);
    const float scale = 1.f / std::max(0.001f, cosInner - cosOuter);
    const float offset = -cosOuter * scale;
    const float t = std::clamp(light.direction.dot(-wi) * scale + offset, 0.f, 1.f);
    attenuation *= t * t;
  }
  irradiance = light.color * (light.intensity * attenuation);
  return attenuation > 0.f;
}

struct ShadingPoint {
  Vec3f position, ng, ns, v;  // v: unit, towards the viewer
  Vec3d origin;               // offset above the surface for secondary rays
};

ShadingPoint MakeShadingPoint(const Context& c, const Hit& hit, const Vec3f& rayDir) {
  ShadingPoint sp;
  sp.position = hit.position;
  sp.ng = hit.geometricNormal;
  sp.ns = hit.shadingNormal;
  sp.v = -rayDir;
  sp.origin = (hit.position + c.eps * hit.geometricNormal).cast<double>();
  return sp;
}

Vec3f DirectLight(const Context& c, const ShadingPoint& sp, const SurfaceSample& s, Rng& rng) {
  Vec3f sum = Vec3f::Zero();
  for (const Light& light : c.lights) {
    Vec3f wi, e;
    float dist;
    if (!LightIncidence(light, sp.position, wi, e, dist)) continue;
    const float nDotL = sp.ns.dot(wi);
    // Light below the geometric surface would leak through shading-normal interpolation.
    if (nDotL <= 0.f || sp.ng.dot(wi) <= 0.f) continue;
    if (!Visible(c, sp.origin, wi, std::isinf(dist) ? 1e30f : dist * (1.f - 1e-4f), rng)) continue;
    sum += EvalBrdf(s, sp.ns, sp.v, wi, false).cwiseProduct(e) * nDotL;
  }
  return sum;
}

/// Environment on the diffuse lobe: cosine-weighted estimator f_d L cos / (cos / pi) = pi f_d L.
Vec3f EnvironmentDiffuse(const Context& c, const ShadingPoint& sp, const SurfaceSample& s, int n, Rng& rng) {
  if (n <= 0 || s.metallic >= 1.f) return Vec3f::Zero();
  Vec3f sum = Vec3f::Zero();
  for (int i = 0; i < n; ++i) {
    const Vec3f wi = CosineSample(sp.ns, rng);
    if (sp.ng.dot(wi) <= 0.f) continue;
    if (!Visible(c, sp.origin, wi, 1e30f, rng)) continue;
    sum += EvalBrdf(s, sp.ns, sp.v, wi, true).cwiseProduct(EnvironmentRadiance(c, wi));
  }
  return sum * (float(kPi) / float(n));
}

Vec3f Shade(const Context& c, const Hit& hit, const Vec3f& rayDir, Rng& rng, bool bounce);

Vec3f Reflect(const Vec3f& v, const Vec3f& n) { return 2.f * n.dot(v) * n - v; }

/// Direction of the specular bounce: v mirrored about a microfacet normal drawn from the GGX
/// distribution, pdf D(h) (n.h) (Walter et al. 2007, "Microfacet Models for Refraction through
/// Rough Surfaces", eqs. 35-36: tan^2 theta_h = a^2 u / (1 - u)). As roughness -> 0 this is the
/// mirror direction about the shading normal; for rough surfaces it keeps reflections from
/// being sharp mirror images. Falls back to the mirror direction (about the shading normal,
/// else the geometric one) when the sample leaves the surface.
Vec3f ReflectionDirection(const ShadingPoint& sp, const SurfaceSample& s, Rng& rng) {
  const float a = s.roughness * s.roughness;
  const float u1 = rng.Uniform(), u2 = rng.Uniform();
  const float cos2 = (1.f - u1) / (1.f + (a * a - 1.f) * u1);
  const float cosT = std::sqrt(std::clamp(cos2, 0.f, 1.f)), sinT = std::sqrt(std::max(0.f, 1.f - cosT * cosT));
  const float phi = float(2.0 * kPi) * u2;
  Vec3f t, b;
  Basis(sp.ns, t, b);
  const Vec3f h = (sinT * std::cos(phi) * t + sinT * std::sin(phi) * b + cosT * sp.ns).normalized();
  Vec3f r = Reflect(sp.v, h);
  if (h.dot(sp.v) <= 0.f || sp.ng.dot(r) <= 0.f) r = Reflect(sp.v, sp.ns);
  if (sp.ng.dot(r) <= 0.f) r = Reflect(sp.v, sp.ng);
  return r.normalized();
}

/// Radiance arriving along ray from a secondary (reflection) trace: the hit's shading without
/// a further bounce, or the environment on a miss.
Vec3f TraceReflection(const Context& c, const Ray& ray, Rng& rng) {
  const std::optional<Hit> hit = TraceSurface(c, ray, &rng);
  if (!hit) return EnvironmentRadiance(c, ray.direction.cast<float>());
  return Shade(c, *hit, ray.direction.cast<float>(), rng, false);
}

Vec3f Shade(const Context& c, const Hit& hit, const Vec3f& rayDir, Rng& rng, bool bounce) {
  SurfaceSample s = EvalMaterial(c, hit);
  if (!bounce) s.roughness = std::max(s.roughness, kSecondaryMinRoughness);
  const ShadingPoint sp = MakeShadingPoint(c, hit, rayDir);
  Vec3f radiance = s.emissive + DirectLight(c, sp, s, rng);
  const int envRays = bounce ? c.params.environmentSamples : std::min(1, c.params.environmentSamples);
  radiance += EnvironmentDiffuse(c, sp, s, envRays, rng);
  if (bounce) {
    const float nDotV = std::max(sp.ns.dot(sp.v), 1e-4f);
    const Vec3f r = ReflectionDirection(sp, s, rng);
    if (sp.ng.dot(r) > 0.f) {
      const Ray ray{sp.origin, r.cast<double>()};
      radiance += SpecularAlbedo(s, nDotV).cwiseProduct(TraceReflection(c, ray, rng));
    }
  }
  return radiance;
}

// ---- images ---------------------------------------------------------------------------------

void RenderTile(const Context& c, const Camera& cam, uint64_t viewSeed, int x0, int y0, int x1, int y1,
                CaptureImage& img) {
  const int n = int(std::ceil(std::sqrt(double(c.params.spp)) - 1e-9));
  const int tw = x1 - x0, nPix = tw * (y1 - y0);
  const Vec3d forward = cam.Forward();
  const bool planar = !IsFisheye(cam.model);

  // Depth and object ID from the ray through the pixel centre.
  std::vector<Ray> rays;
  std::vector<int> rayPixel;
  rays.reserve(size_t(nPix));
  rayPixel.reserve(size_t(nPix));
  std::vector<char> inside(size_t(nPix), 0);
  for (int k = 0; k < nPix; ++k) {
    const int x = x0 + k % tw, y = y0 + k / tw;
    if (std::optional<Ray> r = GenerateRay(cam, Vec2d(x + 0.5, y + 0.5))) {
      inside[size_t(k)] = 1;
      rays.push_back(*r);
      rayPixel.push_back(k);
    }
  }
  std::vector<std::optional<Hit>> hits;
  c.caster.IntersectCoherent(rays, hits);
  for (size_t i = 0; i < rays.size(); ++i) {
    const int k = rayPixel[i];
    const size_t idx = size_t(y0 + k / tw) * size_t(img.width) + size_t(x0 + k % tw);
    const std::optional<Hit> hit = ResolveSurface(c, rays[i], hits[i], nullptr);
    if (!hit) continue;
    img.depth[idx] = planar ? float(double(hit->distance) * rays[i].direction.dot(forward)) : hit->distance;
    img.ids[idx] = uint16_t(hit->objectId + 1);
  }

  // Colour: n x n jittered strata per pixel, each pixel drawing from its own stream.
  std::vector<Rng> rngs;
  rngs.reserve(size_t(nPix));
  for (int k = 0; k < nPix; ++k) {
    const uint64_t pixel = uint64_t(y0 + k / tw) * uint64_t(img.width) + uint64_t(x0 + k % tw);
    rngs.emplace_back(SeedFrom(c.params.seed, viewSeed, pixel));
  }
  std::vector<Vec3f> sum(size_t(nPix), Vec3f::Zero());
  std::vector<int> hitCount(size_t(nPix), 0);
  for (int s = 0; s < n * n; ++s) {
    const int sx = s % n, sy = s / n;
    rays.clear();
    rayPixel.clear();
    for (int k = 0; k < nPix; ++k) {
      if (!inside[size_t(k)]) continue;
      const float jx = rngs[size_t(k)].Uniform(), jy = rngs[size_t(k)].Uniform();
      const Vec2d p(x0 + k % tw + (sx + jx) / double(n), y0 + k / tw + (sy + jy) / double(n));
      if (std::optional<Ray> r = GenerateRay(cam, p)) {
        rays.push_back(*r);
        rayPixel.push_back(k);
      } else {
        sum[size_t(k)] += c.backgroundLinear;  // beyond a fisheye's image circle
      }
    }
    c.caster.IntersectCoherent(rays, hits);
    for (size_t i = 0; i < rays.size(); ++i) {
      const int k = rayPixel[i];
      Rng& rng = rngs[size_t(k)];
      const std::optional<Hit> hit = ResolveSurface(c, rays[i], hits[i], &rng);
      if (!hit) {
        sum[size_t(k)] += c.backgroundLinear;
        continue;
      }
      const Vec3f radiance = Shade(c, *hit, rays[i].direction.cast<float>(), rng, true);
      // A NaN from a degenerate input must not poison the pixel.
      sum[size_t(k)] += radiance.allFinite() ? Vec3f(radiance.cwiseMax(0.f) * c.params.exposure) : Vec3f::Zero();
      ++hitCount[size_t(k)];
    }
  }
  for (int k = 0; k < nPix; ++k) {
    float* out = &img.rgb[(size_t(y0 + k / tw) * size_t(img.width) + size_t(x0 + k % tw)) * 3];
    if (!inside[size_t(k)] || hitCount[size_t(k)] == 0) {
      for (int ch = 0; ch < 3; ++ch) out[ch] = c.params.background[ch];
      continue;
    }
    const Vec3f mean = sum[size_t(k)] / float(n * n);
    for (int ch = 0; ch < 3; ++ch) out[ch] = std::clamp(LinearToSrgb(std::min(mean[ch], 1.f)), 0.f, 1.f);
  }
}

CaptureImage Render(const Context& c, const Camera& camera, uint64_t viewSeed, Progress* progress) {
  camera.Validate("capture camera");
  CaptureImage img;
  img.width = camera.width;
  img.height = camera.height;
  const size_t nPix = size_t(img.width) * size_t(img.height);
  img.rgb.assign(nPix * 3, 0.f);
  img.depth.assign(nPix, 0.f);
  img.ids.assign(nPix, 0);
  ParallelForTiles(img.width, img.height, c.params.tileSize, [&](int x0, int y0, int x1, int y1) {
    RenderTile(c, camera, viewSeed, x0, y0, x1, y1, img);
    if (progress) progress->Add(int64_t(x1 - x0) * (y1 - y0));
  });
  return img;
}

// ---- data set output --------------------------------------------------------------------------

namespace fs = std::filesystem;

bool HasExtension(const std::string& p, const std::string& ext) {
  std::string e = fs::path(p).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char ch) { return char(std::tolower(ch)); });
  return e == ext;
}

/// A path the data set may use below its root: relative, without "..".
bool SafeRelative(const fs::path& p) {
  if (p.empty() || p.is_absolute() || p.has_root_name()) return false;
  for (const fs::path& part : p)
    if (part == "..") return false;
  return true;
}

/// The rig's depth / ID path relative to its root when it has the extension we write, else fallback.
std::string OutputRelative(const std::string& given, const std::string& root, const std::string& ext,
                           const std::string& fallback) {
  if (given.empty() || !HasExtension(given, ext)) return fallback;
  fs::path p = fs::path(given).lexically_normal();
  if (!root.empty()) {
    const fs::path rel = p.lexically_relative(fs::path(root).lexically_normal());
    if (!rel.empty() && SafeRelative(rel)) return rel.generic_string();
  }
  return SafeRelative(p) ? p.generic_string() : fallback;
}

std::string Join(const std::string& dir, const std::string& rel) { return (fs::path(dir) / rel).string(); }

}  // namespace

CaptureImage RenderView(const Scene& scene, const RayCaster& caster, const Camera& camera,
                        const CaptureParams& params, uint64_t viewSeed) {
  params.Validate();
  const Context c = MakeContext(scene, caster, params);
  return Render(c, camera, viewSeed, nullptr);
}

Dataset CaptureViews(const Scene& scene, const Dataset& rig, const CaptureParams& params, const std::string& outDir) {
  params.Validate();
  const std::string rigName = rig.sourceFile.empty() ? std::string("rig") : rig.sourceFile;
  if (rig.frames.empty()) throw Error("capture: {} has no frames", rigName);
  if (scene.objects.size() > 65535)
    throw Error("capture: {} has {} objects; 16-bit object IDs hold at most 65535", scene.sourcePath,
                scene.objects.size());
  if (outDir.empty()) throw Error("capture: no output folder given");

  Dataset out = rig;
  out.root = outDir;
  out.sourceFile = Join(outDir, "transforms.json");
  out.format = DatasetFormat::Transforms;
  out.background = params.background;
  // No depth_unit: the EXR is in metres and the PNG in millimetres, each by its extension.
  out.depthUnit = 1.0;
  out.depthUnitGiven = false;
  out.objects = scene.ObjectNames();
  out.scene = scene.sourcePath;
  out.rig = rig.rig;

  // Plan every output before rendering, so bad paths fail before any work.
  std::set<std::string> used;
  bool anyPinhole = false, anyFisheye = false;
  std::vector<std::string> imageRel(rig.frames.size()), depthRel(rig.frames.size()), idsRel(rig.frames.size()),
      depthPngRel(rig.frames.size());
  for (size_t i = 0; i < rig.frames.size(); ++i) {
    const Frame& f = rig.frames[i];
    const std::string what = fmt::format("{} frame {} ('{}')", rigName, i, f.filePath);
    f.camera.Validate(what);
    (!IsFisheye(f.camera.model) ? anyPinhole : anyFisheye) = true;
    // The rig's own image name, as PNG (a rig read from photographs names JPEGs, NeRF-synthetic
    // names no extension): images_8/DSC_0007.JPG is captured as images_8/DSC_0007.png.
    fs::path image = fs::path(f.filePath).lexically_normal();
    if (!SafeRelative(image)) throw Error("capture: {}: file_path must be a relative path inside the data set", what);
    if (!HasExtension(f.filePath, ".png")) image.replace_extension(".png");
    const std::string stem = image.stem().string();
    imageRel[i] = image.generic_string();
    depthRel[i] = OutputRelative(f.depthPath, rig.root, ".exr", "depth/" + stem + ".exr");
    idsRel[i] = OutputRelative(f.objectIdPath, rig.root, ".png", "ids/" + stem + ".png");
    depthPngRel[i] = (fs::path(depthRel[i]).replace_extension(".png")).generic_string();
    for (const std::string* p : {&imageRel[i], &depthRel[i], &idsRel[i], &depthPngRel[i]})
      if (!used.insert(*p).second) throw Error("capture: {}: output '{}' is written by another frame", what, *p);
  }
  if (anyPinhole && anyFisheye)
    throw Error("capture: {} mixes pinhole and fisheye cameras; a data set has one depth_type", rigName);
  // The frames and the split lists name the PNGs written (the rig's names may be JPEGs).
  std::map<std::string, std::string> renamed;
  for (size_t i = 0; i < rig.frames.size(); ++i) {
    renamed[rig.frames[i].filePath] = imageRel[i];
    out.frames[i].filePath = imageRel[i];
  }
  for (std::vector<std::string>* list : {&out.trainFiles, &out.valFiles, &out.testFiles})
    for (std::string& name : *list)
      if (const auto it = renamed.find(name); it != renamed.end()) name = it->second;
  out.depthType = anyFisheye ? DepthType::Euclidean : DepthType::Planar;
  if (out.trainFiles.empty() && out.valFiles.empty() && out.testFiles.empty())
    for (const Frame& f : rig.frames) out.trainFiles.push_back(f.filePath);

  const RayCaster caster(scene);
  const Context c = MakeContext(scene, caster, params);
  // A transforms.json left by an earlier capture into this folder would describe a mix of old
  // and new views if this run were interrupted: it goes first, and the new one is written last.
  std::error_code ec;
  fs::remove(out.sourceFile, ec);
  if (ec) throw Error("capture: cannot remove the old '{}': {}", out.sourceFile, ec.message());
  int64_t totalPixels = 0;
  for (const Frame& f : rig.frames) totalPixels += int64_t(f.camera.width) * f.camera.height;
  const std::vector<int> train = out.Split("train");
  const std::set<int> trainSet(train.begin(), train.end());
  // The point cloud: a uniform random subset of the training views' pixels that see the scene
  // (reservoir sampling, Vitter 1985 "Random sampling with a reservoir", algorithm R), seeded,
  // in frame and pixel order, so the same capture gives the same points.
  std::vector<Vec3f> points;
  std::vector<std::array<uint8_t, 3>> pointColours;
  Rng reservoirRng(params.seed, /*stream=*/0x706c79);
  uint64_t seen = 0;
  Progress progress("capture", totalPixels);
  for (size_t i = 0; i < rig.frames.size(); ++i) {
    const Frame& f = rig.frames[i];
    const CaptureImage img = Render(c, f.camera, uint64_t(i), &progress);
    std::vector<uint8_t> bytes(img.rgb.size());
    for (size_t k = 0; k < bytes.size(); ++k) bytes[k] = ToByte(img.rgb[k]);
    Frame& o = out.frames[i];
    o.name = fs::path(imageRel[i]).stem().string();
    o.imagePath = Join(outDir, imageRel[i]);
    o.depthPath = Join(outDir, depthRel[i]);
    o.objectIdPath = Join(outDir, idsRel[i]);
    o.maskPath.clear();
    WritePng8(o.imagePath, img.width, img.height, 3, bytes);
    WriteExr(o.depthPath, img.width, img.height, {"Z"}, img.depth);
    // nerfstudio's depth: millimetres in 16 bits (its default depth_unit_scale_factor is 1e-3);
    // 0 (no depth) where the ray missed or the depth does not fit.
    o.depthPngPath = Join(outDir, depthPngRel[i]);
    std::vector<uint16_t> mm(img.depth.size());
    for (size_t k = 0; k < mm.size(); ++k) {
      const double v = std::round(double(img.depth[k]) * 1000.0);
      mm[k] = v >= 1 && v <= 65535 ? uint16_t(v) : 0;
    }
    WritePng16(o.depthPngPath, img.width, img.height, 1, mm);
    WritePng16(o.objectIdPath, img.width, img.height, 1, img.ids);
    if (params.plyPoints > 0 && trainSet.count(int(i))) {
      const Vec3d forward = f.camera.Forward();
      for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
          const size_t k = size_t(y) * size_t(img.width) + size_t(x);
          if (!(img.depth[k] > 0) || img.ids[k] == 0) continue;
          // Algorithm R: item `seen` replaces a random one with probability N / (seen + 1).
          size_t slot = points.size();
          if (seen >= uint64_t(params.plyPoints)) {
            const uint64_t r = std::min<uint64_t>(uint64_t(reservoirRng.UniformDouble() * double(seen + 1)), seen);
            slot = size_t(r);
          }
          ++seen;
          if (slot >= size_t(params.plyPoints)) continue;
          const auto ray = GenerateRay(f.camera, Vec2d(x + 0.5, y + 0.5));
          if (!ray) continue;
          // Planar depth (pinhole) is along the viewing axis, euclidean (fisheye) along the ray.
          const double along = out.depthType == DepthType::Planar ? ray->direction.dot(forward) : 1.0;
          if (!(along > 1e-9)) continue;
          const Vec3f pos = (ray->origin + ray->direction * (double(img.depth[k]) / along)).cast<float>();
          const std::array<uint8_t, 3> col = {bytes[3 * k], bytes[3 * k + 1], bytes[3 * k + 2]};
          if (slot == points.size()) {
            points.push_back(pos);
            pointColours.push_back(col);
          } else {
            points[slot] = pos;
            pointColours[slot] = col;
          }
        }
    }
  }
  progress.Done();
  if (!points.empty()) {
    out.plyFilePath = Join(outDir, "sparse_pc.ply");
    WritePointCloudPly(out.plyFilePath, points, pointColours,
                       fmt::format("smoe capture: {} of the {} training-view pixels that see the scene, at their depth",
                                   points.size(), seen));
  }
  // Last, so an interrupted capture never has a transforms.json naming views that do not exist.
  WriteTransforms(out, out.sourceFile);
  return out;
}

}  // namespace smoe
