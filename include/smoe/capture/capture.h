#pragma once
/// Ground-truth rendering of a glTF scene from every camera of a rig (replaces the Blender
/// add-on): glTF metallic-roughness BRDF, punctual lights with hard shadows, environment light,
/// one specular bounce, stratified anti-aliasing. Writes a data set (PIPELINE.md).
///
/// Shading model (details and citations in src/capture/capture.cpp and brdf.cpp):
/// - BRDF: glTF 2.0 Appendix B (Lambert diffuse + GGX / height-correlated Smith / Schlick).
/// - Lights: the scene's KHR_lights_punctual lights (candela / lux, range window, smooth spot
///   cone) with hard shadows, plus the environment light (linear radiance lerped between
///   environmentBottom and environmentTop by direction y), sampled with environmentSamples
///   cosine-weighted rays with visibility for the diffuse lobe. The environment lights the scene
///   but is never seen directly: pixels whose camera ray hits nothing get `background` exactly.
/// - One specular bounce: a ray in the mirror direction about a microfacet normal drawn from
///   the GGX distribution of the surface's roughness (the mirror direction about the shading
///   normal for smooth surfaces; rough ones blur their reflections over the samples), weighted
///   by the split-sum directional albedo of the specular lobe (Karis 2014 analytic fit). Its hit
///   is shaded with direct light, one environment ray and emission, no further bounce, at a
///   roughness >= 0.35 (path regularisation against fireflies); a miss returns the environment.
/// - Default light rig, used when the scene has no lights and defaultLights is set: a white
///   key directional light of 1.5 lux travelling along -(1, 2, 1.5)/|.| (from upper right front)
///   and a white fill directional light of 0.5 lux travelling along -(-1.5, 0.5, -1)/|.|, plus
///   the environment. Both are directional, so they light any scene whatever its bounds and
///   scale; with the default environment a white upward-facing surface reaches about 0.9 linear.
/// - Triangles without a material (-1) use a grey dielectric: base colour 0.8, metallic 0,
///   roughness 0.5 (glTF's default, a white rough metal, would render almost black).
/// - Roughness is clamped to >= 0.02 so point-light highlights on mirrors stay finite.
/// - Alpha MASK: texels with alpha < alphaCutoff are holes (rays, shadow rays, depth and IDs pass
///   through). Alpha BLEND: stochastic transparency: each sample sees the surface with
///   probability alpha (converges to alpha compositing over spp); shadow rays likewise; the depth
///   and ID ray through the pixel centre counts the surface where alpha >= 0.5.
/// - Both faces of every triangle are shaded (normals face the viewer), as Blender does.
/// - Anti-aliasing: ceil(sqrt(spp))^2 stratified jittered samples per pixel; every random number
///   of pixel p of view v comes from Rng(SeedFrom(seed, v, p)), p = y * width + x, so output is
///   identical for any thread count and tile size.
/// - Tone: mean linear radiance x exposure -> sRGB transfer -> clamp to [0,1] (-> 8 bits on write).
#include <string>

#include "smoe/io/dataset.h"
#include "smoe/scene/raycast.h"
#include "smoe/scene/scene.h"

namespace smoe {

struct CaptureParams {
  int spp = 16;                        ///< Samples per pixel (stratified; rounded up to a square).
  uint64_t seed = 0;
  Vec3f background = Vec3f(0.f, 0.f, 0.f);   ///< Display sRGB of pixels that see no geometry.
  Vec3f environmentTop = Vec3f(0.6f, 0.65f, 0.75f);   ///< Linear radiance of the environment light (+Y).
  Vec3f environmentBottom = Vec3f(0.25f, 0.22f, 0.2f); ///< Linear radiance towards -Y; equal = constant.
  int environmentSamples = 4;          ///< Cosine-weighted rays per shading point for the environment (0 = off).
  bool defaultLights = true;           ///< Add the documented default light rig when the scene has none.
  float exposure = 1.0f;               ///< Multiplies radiance before the sRGB transfer.
  int tileSize = 16;
  /// Points of sparse_pc.ply (nerfstudio's ply_file_path, which splatfacto starts from): a
  /// uniform random subset (seeded by `seed`) of the training views' pixels that see the scene,
  /// placed at their depth, with their colour; at most this many (0: no point cloud).
  int64_t plyPoints = 100000;

  /// Throws smoe::Error naming the field and value (spp >= 1, exposure > 0, tileSize >= 1,
  /// background in [0,1], environment radiance finite and >= 0, environmentSamples >= 0).
  void Validate() const;
};

/// Renders every frame of `rig` (a data set whose images do not exist) into outDir: images/,
/// depth/ (float32 EXR in metres, planar for pinhole and euclidean for fisheye, and the same depth
/// as a 16-bit PNG in millimetres for nerfstudio, 0 where there is none or beyond 65.535 m),
/// ids/ (16-bit PNG), sparse_pc.ply (plyPoints) and transforms.json with background,
/// depth_type, objects, scene, ply_file_path and splits (no depth_unit: each depth file's
/// extension gives its unit, metres for EXR and millimetres for PNG, as PIPELINE.md has it).
/// Every file is written atomically and transforms.json last. Image paths are the rig's
/// file_path (must be relative .png without ".."); depth and ID paths the rig's when they are
/// .exr / .png, else depth/<stem>.exr and ids/<stem>.png. Throws smoe::Error naming the frame
/// for invalid cameras or paths, and for rigs that mix pinhole and fisheye cameras.
/// Returns the written data set.
Dataset CaptureViews(const Scene& scene, const Dataset& rig, const CaptureParams& params, const std::string& outDir);

/// Renders one camera to linear-light display values: rgb (display sRGB in [0,1], w*h*3),
/// depth (w*h, convention per camera model: planar for pinhole, euclidean for fisheye, 0 = miss)
/// and ids (w*h, 0 = miss, object + 1).
struct CaptureImage {
  int width = 0, height = 0;
  std::vector<float> rgb;
  std::vector<float> depth;
  std::vector<uint16_t> ids;
};
/// Renders one view; viewSeed is the view's index in its rig (seeds SeedFrom(params.seed,
/// viewSeed, pixel)). caster must be built from scene. Thread safe; parallel over tiles inside.
CaptureImage RenderView(const Scene& scene, const RayCaster& caster, const Camera& camera,
                        const CaptureParams& params, uint64_t viewSeed);

/// The lights used for rendering: the scene's, or the default rig above when it has none and
/// params.defaultLights is set.
std::vector<Light> EffectiveLights(const Scene& scene, const CaptureParams& params);

}  // namespace smoe
