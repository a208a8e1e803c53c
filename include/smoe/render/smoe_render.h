#pragma once
/// The SMoE renderer (issue 5; PIPELINE.md "Background"): for every pixel the camera ray is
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

struct RenderedImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  ///< 8-bit display sRGB.
  double raycastMs = 0, shadeMs = 0;
  int64_t hitPixels = 0;
  RegressionStats stats;
  double KernelsPerPixel() const { return hitPixels > 0 ? double(stats.kernelEvals) / double(hitPixels) : 0.0; }
};

/// What CastCamera reports for a pixel whose ray hits the proxy.
struct PixelHit {
  Vec3d origin, direction;  ///< The pixel's ray (unit direction).
  Vec3f position;           ///< Closest hit on the proxy.
  Vec3f normal = Vec3f::Zero();  ///< Shading normal at the hit (Hit::shadingNormal); zero unless asked for.
  int objectId = -1;        ///< Proxy object hit.
};
/// Casts every pixel-centre ray of a camera against the proxy, in tiles (coherent ray streams,
/// TBB over tiles; rows of GenerateRowDirections and RayCaster::IntersectFromOrigin, the lean
/// query), and calls onHit(hit, pixel index) for the rays that hit; thread safe callers only
/// (onHit runs concurrently for different pixels). A template so that onHit, called once per
/// hit pixel, inlines (a std::function call per pixel was 7 % of a ray-cast-only frame).
/// normals: also report the shading normal (the residual layer's reflection needs it).
template <typename OnHit>
void CastCamera(const RayCaster& proxy, const Camera& cam, int tileSize, OnHit&& onHit, bool normals = false) {
  const int W = cam.width;
  const Vec3d origin = cam.Center();
  ParallelForTiles(cam.width, cam.height, tileSize, [&](int x0, int y0, int x1, int y1) {
    // Per-thread buffers: no allocation per tile once they have grown.
    thread_local std::vector<Vec3d> dirs;
    thread_local std::vector<int> pix, object;
    thread_local std::vector<float> distance;
    thread_local std::vector<Vec3f> normal;
    thread_local std::unique_ptr<bool[]> inside;
    thread_local size_t insideSize = 0;
    const size_t w = size_t(x1 - x0), cap = w * size_t(y1 - y0);
    if (dirs.size() < cap) dirs.resize(cap), pix.resize(cap), object.resize(cap), distance.resize(cap);
    if (normals && normal.size() < cap) normal.resize(cap);
    if (insideSize < w) inside.reset(new bool[w]), insideSize = w;
    size_t n = 0;
    for (int y = y0; y < y1; ++y) {
      // A row lands at dirs[n..]; pixels outside a fisheye's image circle are compacted away
      // (in place: the write index never passes the read index).
      const size_t rowStart = n;
      GenerateRowDirections(cam, y, x0, x1, dirs.data() + rowStart, inside.get());
      for (size_t i = 0; i < w; ++i)
        if (inside[i]) dirs[n] = dirs[rowStart + i], pix[n] = y * W + x0 + int(i), ++n;
    }
    proxy.IntersectFromOrigin(origin, dirs.data(), n, distance.data(), object.data(), normals ? normal.data() : nullptr);
    PixelHit h;
    h.origin = origin;
    for (size_t i = 0; i < n; ++i) {
      if (object[i] < 0) continue;
      h.direction = dirs[i];
      h.position = (origin + double(distance[i]) * dirs[i]).cast<float>();
      h.objectId = object[i];
      if (normals) h.normal = normal[i];
      onHit(h, pix[i]);
    }
  });
}

/// Renders one camera. proxyToModel comes from MatchObjects. Deterministic (pixels independent).
RenderedImage RenderSmoe(const PreparedModel& model, const RayCaster& proxy, const std::vector<int>& proxyToModel,
                         const Camera& camera, const SmoeRenderParams& params);

}  // namespace smoe
