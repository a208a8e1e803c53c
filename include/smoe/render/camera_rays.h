#pragma once
/// What every renderer of the render stage shares (smoe_render.h, ulr.h, render_views.h): the
/// rendered image with its timings, and the tiled ray casting of a camera against the proxy.
#include <cstdint>
#include <memory>
#include <vector>

#include "smoe/core/camera.h"
#include "smoe/core/parallel.h"
#include "smoe/model/regression.h"
#include "smoe/scene/raycast.h"

namespace smoe {

struct RenderedImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  ///< 8-bit display sRGB.
  double raycastMs = 0, shadeMs = 0;
  int64_t hitPixels = 0;
  RegressionStats stats;      ///< SMoE: the regression's counts.
  int64_t visibilityRays = 0;  ///< ULR and nearest: cameras tested for seeing a pixel's point (ray or depth).
  double KernelsPerPixel() const { return hitPixels > 0 ? double(stats.kernelEvals) / double(hitPixels) : 0.0; }
};

/// What CastCamera reports for a pixel whose ray hits the proxy.
struct PixelHit {
  Vec3d origin, direction;  ///< The pixel's ray (unit direction).
  Vec3f position;           ///< Closest hit on the proxy.
  Vec3f normal = Vec3f::Zero();  ///< Shading normal at the hit (Hit::shadingNormal); zero unless asked for.
  int objectId = -1;        ///< Proxy object hit.
};
/// One tile's rays in CastCamera: directions, pixel indices, and what Embree returned.
struct CastBuffers {
  std::vector<Vec3d> dirs;
  std::vector<int> pix, object;
  std::vector<float> distance;
  std::vector<Vec3f> normal;
  std::unique_ptr<bool[]> inside;  ///< GenerateRowDirections' mask of one row.
  size_t insideSize = 0;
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
  // Per-thread buffers of a tile's size, for this call: no allocation per tile once they have
  // grown (a few per thread and frame, which is nothing next to the frame).
  ThreadLocal<CastBuffers> perThread;
  ParallelForTiles(cam.width, cam.height, tileSize, [&](int x0, int y0, int x1, int y1) {
    CastBuffers& b = perThread.Get();
    std::vector<Vec3d>& dirs = b.dirs;
    std::vector<int>& pix = b.pix;
    std::vector<int>& object = b.object;
    std::vector<float>& distance = b.distance;
    std::vector<Vec3f>& normal = b.normal;
    std::unique_ptr<bool[]>& inside = b.inside;
    size_t& insideSize = b.insideSize;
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

}  // namespace smoe
