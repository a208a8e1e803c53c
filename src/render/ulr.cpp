// Unstructured lumigraph and nearest-view baselines (definitions and citation in ulr.h).
#include "smoe/render/ulr.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/io/image.h"

namespace smoe {

void UlrParams::Validate() const {
  if (k < 1 || k > 64) throw Error("ULR k = {} must be in [1, 64]", k);
  if (!(resolutionWeight >= 0) || !std::isfinite(resolutionWeight))
    throw Error("ULR resolution weight {} must be >= 0", resolutionWeight);
  if (!(fovMargin >= 0)) throw Error("ULR field-of-view margin {} must be >= 0", fovMargin);
  if (tileSize < 1 || tileSize > 64) throw Error("tile size {} must be in [1, 64]", tileSize);
  if (!(depthTolerance > 0 && depthTolerance < 1)) throw Error("ULR depth tolerance {} must be in (0, 1)", depthTolerance);
}

std::vector<TrainingView> LoadTrainingViews(const Dataset& ds, const std::string& split, bool depth) {
  const std::vector<int> frames = ds.Split(split);
  if (frames.empty()) throw Error("{}: the {} split has no training views", ds.root, split);
  std::vector<TrainingView> views(frames.size());
  ParallelForEach(static_cast<int64_t>(frames.size()), [&](int64_t i) {
    const Frame& fr = ds.frames[size_t(frames[size_t(i)])];
    if (depth && fr.depthPath.empty())
      throw Error("{}: frame '{}' has no depth map: the depth oracle needs depth for every training view", ds.root, fr.name);
    FrameImages img = LoadFrame(ds, frames[size_t(i)], depth, false, false);
    views[size_t(i)].camera = fr.camera;
    views[size_t(i)].rgb = std::move(img.rgb);
    views[size_t(i)].depthMeters = std::move(img.depthMeters);
    views[size_t(i)].planarDepth = ds.depthType == DepthType::Planar;
  });
  return views;
}

namespace {

Vec3f Bilinear(const TrainingView& v, const Vec2d& px) {
  const int w = v.camera.width, h = v.camera.height;
  const double fx = std::clamp(px[0] - 0.5, 0.0, double(w - 1)), fy = std::clamp(px[1] - 0.5, 0.0, double(h - 1));
  const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
  const int x1 = std::min(x0 + 1, w - 1), y1 = std::min(y0 + 1, h - 1);
  const float tx = static_cast<float>(fx - x0), ty = static_cast<float>(fy - y0);
  auto at = [&](int x, int y) { return Vec3f(&v.rgb[(static_cast<size_t>(y) * w + x) * 3]); };
  return (1 - ty) * ((1 - tx) * at(x0, y0) + tx * at(x1, y0)) + ty * ((1 - tx) * at(x0, y1) + tx * at(x1, y1));
}

// The oracle's visibility: the depth x would have in camera v agrees with v's depth map at x's
// pixel (a shadow-map test; the relative tolerance absorbs pixel footprint and quantisation).
bool VisibleByDepth(const TrainingView& v, const Vec3d& x, const Vec2d& px, double tol) {
  const int ix = std::min(v.camera.width - 1, std::max(0, static_cast<int>(px[0])));
  const int iy = std::min(v.camera.height - 1, std::max(0, static_cast<int>(px[1])));
  const float stored = v.depthMeters[static_cast<size_t>(iy) * v.camera.width + ix];
  if (!ValidDepth(stored)) return false;
  const Vec3d local = v.camera.worldFromCamera.topLeftCorner<3, 3>().transpose() * (x - v.camera.Center());
  const double predicted = v.planarDepth ? -local.z() : local.norm();
  return std::abs(predicted - stored) <= tol * stored;
}

struct Candidate {
  double penalty;
  int view;
  Vec2d px;
};

// A thread's working memory while it shades pixels: every camera that sees the point, the
// visible ones, and their weights.
struct PixelBuffers {
  std::vector<Candidate> all, vis;
  std::vector<std::pair<int, double>> w;
};

// Cameras that see x, best first; stops after `need` visible ones. all: working memory (every
// camera that has x in view), reused so that a pixel allocates nothing.
void VisibleCandidates(const std::vector<TrainingView>& views, const RayCaster& proxy, const Vec3d& x, const Vec3d& eye,
                       const UlrParams& p, size_t need, std::vector<Candidate>& out, int64_t* rays,
                       std::vector<Candidate>& all) {
  all.clear();
  const Vec3d toEye = (x - eye);
  const double dEye = toEye.norm();
  for (int i = 0; i < static_cast<int>(views.size()); ++i) {
    const Camera& c = views[i].camera;
    const auto px = Project(c, x);
    if (!px) continue;
    const double m = p.fovMargin;
    if ((*px)[0] < m || (*px)[1] < m || (*px)[0] > c.width - m || (*px)[1] > c.height - m) continue;
    const Vec3d toCam = x - c.Center();
    const double dCam = toCam.norm();
    const double cosA = std::clamp(toEye.dot(toCam) / std::max(dEye * dCam, 1e-300), -1.0, 1.0);
    const double pen = std::acos(cosA) + p.resolutionWeight * std::max(0.0, dCam - dEye) / std::max(dEye, 1e-12);
    all.push_back({pen, i, *px});
  }
  std::sort(all.begin(), all.end(), [](const Candidate& a, const Candidate& b) {
    return a.penalty < b.penalty || (a.penalty == b.penalty && a.view < b.view);
  });
  out.clear();
  for (const Candidate& cd : all) {
    const Vec3d c = views[cd.view].camera.Center();
    const Vec3d d = x - c;
    const double dist = d.norm();
    if (!(dist > 0)) continue;
    if (rays) ++*rays;
    if (p.depthGeometry) {
      if (!VisibleByDepth(views[cd.view], x, cd.px, p.depthTolerance)) continue;
    } else {
      const auto hit = proxy.Intersect(Ray{c, d / dist}, 0.f, static_cast<float>(dist * (1 - 1e-4)));
      if (hit) continue;  // something on the proxy is in front of x
    }
    out.push_back(cd);
    if (out.size() >= need) break;
  }
}

// Blending weights as (index into vis, weight), written into w (reused, no allocation per pixel).
void Weights(const std::vector<Candidate>& vis, const UlrParams& p, std::vector<std::pair<int, double>>& w) {
  w.clear();
  if (vis.empty()) return;
  const int k = p.nearest ? 1 : p.k;
  if (p.nearest || vis.front().penalty <= 0.0 || vis.size() == 1) {
    w.push_back({0, 1.0});
    return;
  }
  // p_thresh: the (k+1)-th smallest penalty, or (when fewer cameras see x) the largest one
  // slightly enlarged so the last camera keeps a small weight.
  const size_t n = std::min<size_t>(vis.size(), static_cast<size_t>(k));
  const double thresh = vis.size() > n ? vis[n].penalty : vis.back().penalty * 1.0001 + 1e-12;
  double sum = 0;
  for (size_t i = 0; i < n; ++i) {
    const double pi = vis[i].penalty;
    const double wi = std::max(0.0, 1.0 - pi / thresh) / pi;
    if (wi > 0) w.push_back({static_cast<int>(i), wi}), sum += wi;
  }
  if (!(sum > 0)) {
    w.assign(1, {0, 1.0});
    return;
  }
  for (auto& [_, wi] : w) wi /= sum;
}

}  // namespace

Vec3f EstimateBackground(const std::vector<TrainingView>& views, const RayCaster& proxy, bool depth) {
  // 16-bit codes as preprocess's MissCode: round(clamp(c, 0, 1) * 65535); 64-bit counts.
  std::vector<uint64_t> bins(3 * 65536, 0);
  int64_t count = 0;
  std::mutex merge;
  ParallelForEach(static_cast<int64_t>(views.size()), [&](int64_t i) {
    const TrainingView& v = views[size_t(i)];
    const Camera& cam = v.camera;
    const size_t n = size_t(cam.width) * size_t(cam.height);
    std::vector<char> sees(n, 0);
    if (depth) {
      for (size_t p = 0; p < n && p < v.depthMeters.size(); ++p) sees[p] = ValidDepth(v.depthMeters[p]);
    } else {
      CastCamera(proxy, cam, 16, [&](const PixelHit&, int px) { sees[size_t(px)] = 1; });
    }
    std::vector<uint64_t> local(3 * 65536, 0);
    int64_t misses = 0;
    for (int y = 0; y < cam.height; ++y)
      for (int x = 0; x < cam.width; ++x) {
        const size_t p = size_t(y) * size_t(cam.width) + size_t(x);
        if (sees[p] || !GenerateRay(cam, Vec2d(x + 0.5, y + 0.5))) continue;
        ++misses;
        for (size_t c = 0; c < 3; ++c) {
          const float f = std::clamp(v.rgb[3 * p + c], 0.f, 1.f);
          ++local[c * 65536 + size_t(double(f * 65535.f) + 0.5)];
        }
      }
    const std::lock_guard<std::mutex> lock(merge);  // integer sums: the order does not matter
    for (size_t b = 0; b < bins.size(); ++b) bins[b] += local[b];
    count += misses;
  });
  Vec3f m = Vec3f::Zero();
  if (count == 0) return m;
  for (int c = 0; c < 3; ++c) {
    int64_t acc = 0;
    for (int v = 0; v < 65536; ++v) {
      acc += int64_t(bins[size_t(c) * 65536 + size_t(v)]);
      if (2 * acc >= count) {
        m[c] = float(v) / 65535.f;
        break;
      }
    }
  }
  return m;
}

std::vector<std::pair<int, double>> UlrWeights(const std::vector<TrainingView>& views, const RayCaster& proxy,
                                               const Vec3d& x, const Vec3d& eye, const UlrParams& p) {
  std::vector<Candidate> vis, all;
  VisibleCandidates(views, proxy, x, eye, p, static_cast<size_t>(p.nearest ? 1 : p.k + 1), vis, nullptr, all);
  std::vector<std::pair<int, double>> w;
  Weights(vis, p, w);
  for (auto& [i, _] : w) i = vis[i].view;
  return w;
}

RenderedImage RenderUlr(const std::vector<TrainingView>& views, const RayCaster& proxy, const Camera& cam,
                        const UlrParams& p, const DepthGeometry& oracle) {
  p.Validate();
  if (p.depthGeometry) {
    if (!oracle.depthMeters || oracle.depthMeters->size() != static_cast<size_t>(cam.width) * cam.height)
      throw Error("ULR depth oracle: the view's depth map is missing or not {}x{}", cam.width, cam.height);
    for (const auto& v : views)
      if (v.depthMeters.size() != static_cast<size_t>(v.camera.width) * v.camera.height)
        throw Error("ULR depth oracle: a training view has no depth map");
  }
  using Clock = std::chrono::steady_clock;
  RenderedImage img;
  const int W = cam.width, H = cam.height;
  img.width = W, img.height = H;
  img.rgb.assign(static_cast<size_t>(W) * H * 3, 0);
  std::vector<Vec3f> hitPos(static_cast<size_t>(W) * H);
  std::vector<char> hit(static_cast<size_t>(W) * H, 0);
  std::vector<Vec3d> origin(static_cast<size_t>(W) * H);
  const auto t0 = Clock::now();
  if (p.depthGeometry) {
    ParallelFor(H, 1, [&](int64_t y0, int64_t y1) {
      for (int64_t y = y0; y < y1; ++y)
        for (int x = 0; x < W; ++x) {
          const int px = static_cast<int>(y) * W + x;
          const float d = (*oracle.depthMeters)[px];
          const Vec2d pix(x + 0.5, y + 0.5);
          const auto ray = ValidDepth(d) ? GenerateRay(cam, pix) : std::nullopt;
          if (!ray) continue;
          hit[px] = 1, origin[px] = ray->origin;
          hitPos[px] = (ray->origin + DepthToDistance(cam, pix, d, oracle.planar) * ray->direction).cast<float>();
        }
    });
  } else {
    CastCamera(proxy, cam, p.tileSize, [&](const PixelHit& h, int px) {
      hit[px] = 1, hitPos[px] = h.position, origin[px] = h.origin;
    });
  }
  const auto t1 = Clock::now();
  const int tilesX = (W + p.tileSize - 1) / p.tileSize, tilesY = (H + p.tileSize - 1) / p.tileSize;
  std::vector<int64_t> tileRays(static_cast<size_t>(tilesX) * tilesY, 0), tileHits(tileRays.size(), 0);
  const uint8_t bg[3] = {ToByte(p.background[0]), ToByte(p.background[1]), ToByte(p.background[2])};
  // Per thread, for this frame: no allocation per pixel once they have grown (a few per thread
  // and frame).
  ThreadLocal<PixelBuffers> perThread;
  ParallelForTiles(W, H, p.tileSize, [&](int x0, int y0, int x1, int y1) {
    const size_t tile = static_cast<size_t>(y0 / p.tileSize) * tilesX + x0 / p.tileSize;
    PixelBuffers& buffers = perThread.Get();
    std::vector<Candidate>& vis = buffers.vis;
    std::vector<std::pair<int, double>>& w = buffers.w;
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        const int px = y * W + x;
        uint8_t* out = &img.rgb[static_cast<size_t>(px) * 3];
        Vec3f c = p.background;
        if (hit[px]) {
          ++tileHits[tile];
          VisibleCandidates(views, proxy, hitPos[px].cast<double>(), origin[px], p,
                            static_cast<size_t>(p.nearest ? 1 : p.k + 1), vis, &tileRays[tile], buffers.all);
          Weights(vis, p, w);
          if (!w.empty()) {
            c.setZero();
            for (const auto& [i, wi] : w) c += static_cast<float>(wi) * Bilinear(views[vis[i].view], vis[i].px);
          }
        }
        for (int ch = 0; ch < 3; ++ch) out[ch] = hit[px] ? ToByte(c[ch]) : bg[ch];
      }
  });
  const auto t2 = Clock::now();
  img.raycastMs = std::chrono::duration<double, std::milli>(t1 - t0).count();
  img.shadeMs = std::chrono::duration<double, std::milli>(t2 - t1).count();
  for (size_t t = 0; t < tileRays.size(); ++t) img.visibilityRays += tileRays[t], img.hitPixels += tileHits[t];
  return img;
}

}  // namespace smoe
