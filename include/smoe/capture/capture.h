#pragma once
/// Ground-truth rendering of a glTF scene from every camera of a rig (replaces the Blender
/// add-on): glTF metallic-roughness BRDF, punctual lights with hard shadows, environment light,
/// one specular bounce, stratified anti-aliasing. Writes a data set (PIPELINE.md).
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
  int environmentSamples = 4;          ///< Cosine-weighted rays per shading point for the environment.
  bool defaultLights = true;           ///< Add the documented default light rig when the scene has none.
  float exposure = 1.0f;               ///< Multiplies radiance before the sRGB transfer.
  int tileSize = 16;

  void Validate() const;
};


/// Renders every frame of `rig` (a data set whose images do not exist) into outDir: images/,
/// depth/ (float32 EXR, planar for pinhole and euclidean for fisheye), ids/ (16-bit PNG) and
/// transforms.json with background, depth_type, depth_unit, objects, scene and splits.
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
CaptureImage RenderView(const Scene& scene, const RayCaster& caster, const Camera& camera,
                        const CaptureParams& params, uint64_t viewSeed);

/// The lights used for rendering: the scene's, or the default rig when it has none and
/// params.defaultLights is set (documented in capture.cpp).
std::vector<Light> EffectiveLights(const Scene& scene, const CaptureParams& params);

}  // namespace smoe
