#pragma once
/// The SMoE renderer (PIPELINE.md "Background"): for every pixel the camera ray is
/// cast against the proxy with Embree (coherent rays per tile), the hit gives the position x,
/// the object and d = -ray direction, and the regression of that object's kernels is evaluated
/// at u = (x, d) (smoe/model/regression.h: culling modes, the safe bound and the Lambertian
/// fallback). Pixels are shaded per tile and per object as one group, so a tile's pixels share
/// one BVH query and the kernel loop vectorises over pixels. Misses get the background colour.
///
/// Two passes per view, timed apart: ray casting of all tiles, then shading; the frame time is
/// their sum (model loading, BVH building and image writing are reported separately).
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "smoe/core/camera.h"
#include "smoe/core/parallel.h"
#include "smoe/model/regression.h"
#include "smoe/render/camera_rays.h"
#include "smoe/scene/raycast.h"

namespace smoe {

struct SmoeRenderParams {
  RegressionParams regression;
  /// Pixels per tile side: a tile's hit points of one object are culled as one group. Larger
  /// tiles share the BVH traversal among more pixels but loosen the bounds (more kernels per
  /// pixel); 16 was fastest on the 16k-kernel still-life model at 512x512 and 1920x1080
  /// (BENCHMARKS.md; 8: 1.07x and 1.5x the frame time, 32: 1.5x and 1.15x).
  int tileSize = 16;
  Vec3f background = Vec3f::Zero();  ///< Display sRGB; also the colour of proxy objects without kernels.
  bool raycastOnly = false;          ///< Shade nothing (hit pixels white): the ray-cast floor for benchmarks.
  void Validate() const;
};

/// For every proxy object, the index of the model object with the same path (-1 when the model
/// has none; a warning names them), and a warning for model objects missing from the proxy.
std::vector<int> MatchObjects(const std::vector<std::string>& proxyObjects, const std::vector<std::string>& modelObjects,
                              bool warn = true);

/// Per-pixel buffers of RenderSmoe and its per-thread working memory, kept between frames by
/// callers that render many (smoe render, the viewer): fresh per-pixel buffers are zeroed pages
/// the kernel faults in, 90 MB at 1920x1080. Used by one RenderSmoe at a time.
struct SmoeRenderScratch {
  std::vector<int> obj;
  std::vector<float> u, normal;
  std::vector<char> hit;
  /// One tile's groups: pixel indices, objects, and the group's points, colours and normals.
  struct Tile {
    std::vector<int> pix, objects;
    std::vector<float> soa, rgb, nsoa;
  };
  ThreadLocal<Tile> tiles;
  ThreadLocal<RegressionScratch> regression;
};

/// Renders one camera. proxyToModel comes from MatchObjects. Deterministic (pixels independent;
/// the same image with or without a scratch). raycastMs includes setting up the buffers.
RenderedImage RenderSmoe(const PreparedModel& model, const RayCaster& proxy, const std::vector<int>& proxyToModel,
                         const Camera& camera, const SmoeRenderParams& params, SmoeRenderScratch* scratch = nullptr);

}  // namespace smoe
