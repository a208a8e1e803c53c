// SMoE renderer: Embree ray casting per tile, then per-tile, per-object regression groups.
#include "smoe/render/smoe_render.h"

#include <chrono>
#include <map>

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/io/image.h"

namespace smoe {

void SmoeRenderParams::Validate() const {
  regression.Validate();
  if (tileSize < 1 || tileSize > 64) throw Error("tile size {} must be in [1, 64]", tileSize);
  if (!background.allFinite() || (background.array() < 0).any() || (background.array() > 1).any())
    throw Error("background ({}, {}, {}) must be in [0, 1]", background[0], background[1], background[2]);
}

std::vector<int> MatchObjects(const std::vector<std::string>& proxyObjects, const std::vector<std::string>& modelObjects,
                              bool warn) {
  std::map<std::string, int> byName;
  for (size_t i = 0; i < modelObjects.size(); ++i) byName[modelObjects[i]] = static_cast<int>(i);
  std::vector<int> map(proxyObjects.size(), -1);
  std::vector<char> used(modelObjects.size(), 0);
  for (size_t i = 0; i < proxyObjects.size(); ++i) {
    const auto it = byName.find(proxyObjects[i]);
    if (it != byName.end()) {
      map[i] = it->second;
      used[it->second] = 1;
    } else if (warn) {
      Warn("proxy object '{}' has no kernels in the model: it is drawn in the background colour", proxyObjects[i]);
    }
  }
  for (size_t i = 0; i < modelObjects.size(); ++i)
    if (!used[i] && warn) Warn("model object '{}' is not in the proxy: its kernels are never shown", modelObjects[i]);
  return map;
}

RenderedImage RenderSmoe(const PreparedModel& model, const RayCaster& proxy, const std::vector<int>& proxyToModel,
                         const Camera& cam, const SmoeRenderParams& p, SmoeRenderScratch* scratch) {
  p.Validate();
  using Clock = std::chrono::steady_clock;
  // The frame time starts before the per-pixel buffers: fresh ones cost page faults (about 110 ms
  // of a 1920x1080 frame, 90 MB), which a caller rendering many frames avoids with a scratch.
  const auto t0 = Clock::now();
  const int W = cam.width, H = cam.height, T = p.tileSize;
  RenderedImage img;
  img.width = W, img.height = H;
  img.rgb.assign(static_cast<size_t>(W) * H * 3, 0);
  // Pass 1: ray casting. Per pixel: model object (-1 miss / no kernels), u = (x, -dir); u and
  // the normals are read only where a ray hit, so a reused scratch needs no clearing there.
  SmoeRenderScratch local;
  SmoeRenderScratch& sc = scratch ? *scratch : local;
  const size_t n = static_cast<size_t>(W) * H;
  sc.obj.assign(n, -1);
  sc.u.resize(n * 6);
  sc.hit.assign(n, 0);
  const bool residual = model.HasResidual();
  sc.normal.resize(residual ? n * 3 : 0);
  std::vector<int>& obj = sc.obj;
  std::vector<float>& u = sc.u;
  std::vector<char>& hit = sc.hit;
  std::vector<float>& normal = sc.normal;
  CastCamera(proxy, cam, T, [&](const PixelHit& h, int px) {
    hit[px] = 1;
    const int po = h.objectId;
    obj[px] = po >= 0 && po < static_cast<int>(proxyToModel.size()) ? proxyToModel[po] : -1;
    float* up = &u[static_cast<size_t>(px) * 6];
    for (int j = 0; j < 3; ++j) {
      up[j] = h.position[j];
      up[3 + j] = static_cast<float>(-h.direction[j]);
    }
    if (residual)
      for (int j = 0; j < 3; ++j) normal[static_cast<size_t>(px) * 3 + j] = h.normal[j];
  }, residual);
  const auto t1 = Clock::now();
  // Pass 2: shading, per tile and per object.
  const int tilesX = (W + T - 1) / T, tilesY = (H + T - 1) / T;
  std::vector<RegressionStats> tileStats(static_cast<size_t>(tilesX) * tilesY);
  std::vector<int64_t> tileHits(tileStats.size(), 0);
  const uint8_t bg[3] = {ToByte(p.background[0]), ToByte(p.background[1]), ToByte(p.background[2])};
  ParallelForTiles(W, H, T, [&](int x0, int y0, int x1, int y1) {
    const size_t tile = static_cast<size_t>(y0 / T) * tilesX + x0 / T;
    // Per-thread buffers: no allocation per tile once they have grown.
    SmoeRenderScratch::Tile& buffers = sc.tiles.Get();
    std::vector<int>& pix = buffers.pix;
    std::vector<int>& objects = buffers.objects;
    std::vector<float>& soa = buffers.soa;
    std::vector<float>& rgb = buffers.rgb;
    std::vector<float>& nsoa = buffers.nsoa;
    RegressionScratch& regression = sc.regression.Get();
    objects.clear();
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        const int px = y * W + x;
        uint8_t* out = &img.rgb[static_cast<size_t>(px) * 3];
        if (!hit[px] || obj[px] < 0 || (p.raycastOnly && hit[px])) {
          const bool white = p.raycastOnly && hit[px];
          for (int c = 0; c < 3; ++c) out[c] = white ? 255 : bg[c];
        } else if (std::find(objects.begin(), objects.end(), obj[px]) == objects.end()) {
          objects.push_back(obj[px]);
        }
        tileHits[tile] += hit[px];
      }
    if (p.raycastOnly) return;
    const bool global = p.regression.cull == CullMode::kNone;
    // kNone evaluates all objects together, so one group holds every hit pixel of the tile
    // (kEveryObject is no object ID, and pixels without kernels are left out below either way).
    if (global && !objects.empty()) objects.assign(1, kEveryObject);
    for (int o : objects) {
      pix.clear();
      for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x) {
          const int px = y * W + x;
          if (obj[px] >= 0 && (o == kEveryObject || obj[px] == o)) pix.push_back(px);
        }
      const int n = static_cast<int>(pix.size());
      soa.resize(static_cast<size_t>(6) * n);
      rgb.resize(static_cast<size_t>(3) * n);
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < 6; ++j) soa[static_cast<size_t>(j) * n + i] = u[static_cast<size_t>(pix[i]) * 6 + j];
      if (residual) {
        nsoa.resize(static_cast<size_t>(3) * n);
        for (int i = 0; i < n; ++i)
          for (int j = 0; j < 3; ++j) nsoa[static_cast<size_t>(j) * n + i] = normal[static_cast<size_t>(pix[i]) * 3 + j];
      }
      const PointsSoA pts{soa.data(), n, n};
      EvaluateLayers(model, o, pts, residual ? nsoa.data() : nullptr, n, p.regression, p.background,
                     rgb.data(), &tileStats[tile], &regression);
      for (int i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) img.rgb[static_cast<size_t>(pix[i]) * 3 + c] = ToByte(rgb[3 * i + c]);
    }
  });
  const auto t2 = Clock::now();
  img.raycastMs = std::chrono::duration<double, std::milli>(t1 - t0).count();
  img.shadeMs = std::chrono::duration<double, std::milli>(t2 - t1).count();
  for (size_t t = 0; t < tileStats.size(); ++t) img.stats.Add(tileStats[t]), img.hitPixels += tileHits[t];
  return img;
}

}  // namespace smoe
