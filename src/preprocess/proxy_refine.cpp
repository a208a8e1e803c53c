// Photo-consistent refinement of a coarse proxy (algorithm and citations in proxy_refine.h).
// In: a proxy Scene and a data set's training views; out: a refined Scene, same objects.
// Parallelism: the depth search runs views in parallel (each view's pixels serially), the fusion
// runs voxel slices in parallel; nothing else.
#include "smoe/preprocess/proxy_refine.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/core/progress.h"
#include "smoe/preprocess/proxy.h"
#include "smoe/preprocess/surface_nets.h"
#include "smoe/scene/raycast.h"
#include "tsdf.h"

namespace smoe {
namespace {

// FusionView's t: fused distance (0: none), refined, else t0; object: the proxy object the ray
// hits (-1: none); weight: the fusion weight of t.
struct View : preprocess_detail::FusionView {
  std::vector<float> luma;       // w * h, Rec. 709 luma of the display sRGB colour
  std::vector<float> t0;         // proxy distance along the pixel's unit ray (0: the ray misses)
  std::vector<int> neighbours;   // indices into the view list
  Vec3d focus = Vec3d::Zero();   // the mean of its proxy points
};

// Unit world directions through every pixel centre (zero outside a fisheye's circle).
std::vector<Vec3d> PixelDirections(const Camera& cam) {
  std::vector<Vec3d> dirs(size_t(cam.width) * size_t(cam.height));
  const std::unique_ptr<bool[]> inside(new bool[size_t(cam.width)]);
  for (int y = 0; y < cam.height; ++y)
    GenerateRowDirections(cam, y, 0, cam.width, dirs.data() + size_t(y) * size_t(cam.width), inside.get());
  return dirs;
}

Bounds3f MeshBounds(const TriangleMesh& m) {
  Bounds3f b;
  for (const Vec3f& p : m.positions) b.Extend(p);
  return b;
}

// In-place box sum of radius r along rows then columns (zero outside the image).
void BoxSum(std::vector<double>& a, int w, int h, int r, std::vector<double>& tmp) {
  tmp.assign(a.size(), 0.0);
  for (int y = 0; y < h; ++y) {
    const double* row = a.data() + size_t(y) * size_t(w);
    double* out = tmp.data() + size_t(y) * size_t(w);
    double s = 0;
    for (int x = 0; x < std::min(r, w); ++x) s += row[x];
    for (int x = 0; x < w; ++x) {
      if (x + r < w) s += row[x + r];
      out[x] = s;
      if (x - r >= 0) s -= row[x - r];
    }
  }
  for (int x = 0; x < w; ++x) {
    double s = 0;
    for (int y = 0; y < std::min(r, h); ++y) s += tmp[size_t(y) * size_t(w) + size_t(x)];
    for (int y = 0; y < h; ++y) {
      if (y + r < h) s += tmp[size_t(y + r) * size_t(w) + size_t(x)];
      a[size_t(y) * size_t(w) + size_t(x)] = s;
      if (y - r >= 0) s -= tmp[size_t(y - r) * size_t(w) + size_t(x)];
    }
  }
}

// Bilinear luma at continuous pixel coordinates (pixel i spans [i, i + 1)); false outside.
bool Sample(const View& v, const Vec2d& px, float& out) {
  const double u = px.x() - 0.5, s = px.y() - 0.5;
  if (!(u >= 0 && s >= 0 && u <= v.w - 1 && s <= v.h - 1)) return false;
  const int x0 = std::min(int(u), v.w - 2 < 0 ? 0 : v.w - 2), y0 = std::min(int(s), v.h - 2 < 0 ? 0 : v.h - 2);
  const int x1 = std::min(x0 + 1, v.w - 1), y1 = std::min(y0 + 1, v.h - 1);
  const float fx = float(u - x0), fy = float(s - y0);
  const auto at = [&](int x, int y) { return v.luma[size_t(y) * size_t(v.w) + size_t(x)]; };
  out = (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x1, y0)) + fy * ((1 - fx) * at(x0, y1) + fx * at(x1, y1));
  return true;
}

// The neighbours of view r: the other views whose direction to r's mean proxy point is closest
// to r's own (the smallest angles above 1 degree: a view at the same place adds no parallax).
std::vector<int> ChooseNeighbours(const std::vector<View>& views, size_t r, const Vec3d& focus, int k) {
  const Vec3d dr = (views[r].cam.Center() - focus).normalized();
  std::vector<std::pair<double, int>> cand;
  for (size_t j = 0; j < views.size(); ++j) {
    if (j == r) continue;
    const double angle = std::acos(std::clamp(dr.dot((views[j].cam.Center() - focus).normalized()), -1.0, 1.0));
    if (angle > 1.0 * kPi / 180) cand.push_back({angle, int(j)});
  }
  std::sort(cand.begin(), cand.end());
  std::vector<int> out;
  for (size_t i = 0; i < cand.size() && int(out.size()) < k; ++i) out.push_back(cand[i].second);
  return out;
}

// Step 1 for one view: fills v.t and v.weight; adds to the object's counts.
void SearchDepth(std::vector<View>& views, size_t r, const ProxyRefineParams& p, double band,
                 std::vector<ProxyRefineObject>& counts) {
  View& v = views[r];
  const size_t n = size_t(v.w) * size_t(v.h);
  const std::vector<Vec3d> dirs = PixelDirections(v.cam);
  const Vec3d c = v.cam.Center();
  const int S = p.steps, K = int(v.neighbours.size()), R = p.window;
  const double full = double((2 * R + 1) * (2 * R + 1));
  std::vector<double> tmp;
  // The reference window's mean and contrast (pixels that see the proxy only).
  std::vector<double> ra(n), ra2(n), rn(n);
  for (size_t i = 0; i < n; ++i) {
    const bool ok = v.t0[i] > 0;
    ra[i] = ok ? v.luma[i] : 0, ra2[i] = ok ? double(v.luma[i]) * v.luma[i] : 0, rn[i] = ok;
  }
  BoxSum(ra, v.w, v.h, R, tmp), BoxSum(ra2, v.w, v.h, R, tmp), BoxSum(rn, v.w, v.h, R, tmp);
  // scores[s * n + i]: the aggregated NCC of candidate s at pixel i (-2: no score).
  std::vector<float> scores(size_t(S) * n, -2.f);
  std::vector<float> ncc(size_t(K) * n);
  std::vector<double> sb(n), sb2(n), sab(n), sn(n);
  std::vector<float> b(n);
  std::vector<uint8_t> valid(n);
  for (int s = 0; s < S; ++s) {
    const double delta = band * (2.0 * s / (S - 1) - 1.0);
    for (int k = 0; k < K; ++k) {
      const View& u = views[size_t(v.neighbours[size_t(k)])];
      const Vec3d cu = u.cam.Center();
      for (size_t i = 0; i < n; ++i) {
        valid[i] = 0;
        if (v.t0[i] <= 0) continue;
        const Vec3d x = c + (double(v.t0[i]) + delta) * dirs[i];
        const auto px = Project(u.cam, x);
        if (!px || !Sample(u, *px, b[i])) continue;
        // Hidden in u behind its own proxy surface by more than the band: no vote.
        const int qx = std::clamp(int(px->x()), 0, u.w - 1), qy = std::clamp(int(px->y()), 0, u.h - 1);
        const float tu = u.t0[size_t(qy) * size_t(u.w) + size_t(qx)];
        if (tu > 0 && (x - cu).norm() > double(tu) + band) continue;
        valid[i] = 1;
      }
      for (size_t i = 0; i < n; ++i) {
        const double a = valid[i] ? v.luma[i] : 0, bb = valid[i] ? b[i] : 0;
        sb[i] = bb, sb2[i] = bb * bb, sab[i] = a * bb, sn[i] = valid[i];
      }
      BoxSum(sb, v.w, v.h, R, tmp), BoxSum(sb2, v.w, v.h, R, tmp), BoxSum(sab, v.w, v.h, R, tmp);
      BoxSum(sn, v.w, v.h, R, tmp);
      float* out = ncc.data() + size_t(k) * n;
      for (size_t i = 0; i < n; ++i) {
        out[i] = -2.f;
        // Only whole windows: every pixel of the window sees the proxy in both views.
        if (!(v.t0[i] > 0) || sn[i] < full - 0.5 || rn[i] < full - 0.5) continue;
        const double ma = ra[i] / full, mb = sb[i] / full;
        const double va = ra2[i] / full - ma * ma, vb = sb2[i] / full - mb * mb;
        if (va <= 1e-12 || vb <= 1e-12) continue;
        out[i] = float((sab[i] / full - ma * mb) / std::sqrt(va * vb));
      }
    }
    // Mean of the best half of the votes (at least two).
    float votes[16];
    for (size_t i = 0; i < n; ++i) {
      int m = 0;
      for (int k = 0; k < K; ++k)
        if (const float x = ncc[size_t(k) * n + i]; x > -1.5f) votes[m++] = x;
      if (m < 2) continue;
      std::sort(votes, votes + m, std::greater<float>());
      const int top = std::max(2, (m + 1) / 2);
      float sum = 0;
      for (int q = 0; q < top; ++q) sum += votes[q];
      scores[size_t(s) * n + i] = sum / float(top);
    }
  }
  // The best candidate of every pixel (NaN where the match fails), then kept only where it
  // agrees with the median of the matched pixels around it (a 5x5 neighbourhood, at least half
  // of it matched, within 1.5 steps): isolated matches are mostly wrong.
  const double stepSize = 2.0 * band / (S - 1);
  std::vector<float> offset(n, std::numeric_limits<float>::quiet_NaN()), score(n, 0.f);
  for (size_t i = 0; i < n; ++i) {
    if (v.t0[i] <= 0) continue;
    int best = -1;
    float bestScore = -2.f;
    for (int s = 0; s < S; ++s)
      if (scores[size_t(s) * n + i] > bestScore) bestScore = scores[size_t(s) * n + i], best = s;
    const double mean = ra[i] / full, contrast = std::sqrt(std::max(0.0, ra2[i] / full - mean * mean));
    if (best <= 0 || best >= S - 1 || bestScore < p.minScore || contrast < p.minContrast) continue;
    const double sm = scores[size_t(best - 1) * n + i], s0 = bestScore, sp = scores[size_t(best + 1) * n + i];
    double sub = 0;
    if (sm > -1.5 && sp > -1.5 && sm - 2 * s0 + sp < 0) sub = std::clamp(0.5 * (sm - sp) / (sm - 2 * s0 + sp), -0.5, 0.5);
    offset[i] = float(band * (2.0 * best / (S - 1) - 1.0) + sub * stepSize);
    score[i] = bestScore;
  }
  v.t.assign(n, 0.f);
  v.weight.assign(n, 0.f);
  std::vector<float> around;
  for (int y = 0; y < v.h; ++y)
    for (int x = 0; x < v.w; ++x) {
      const size_t i = size_t(y) * size_t(v.w) + size_t(x);
      if (v.t0[i] <= 0) continue;
      ProxyRefineObject& o = counts[size_t(v.object[i])];
      ++o.pixels;
      v.t[i] = v.t0[i], v.weight[i] = float(p.proxyWeight);
      if (std::isnan(offset[i])) continue;
      around.clear();
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= v.w || yy >= v.h) continue;
          const size_t q = size_t(yy) * size_t(v.w) + size_t(xx);
          if (!std::isnan(offset[q]) && v.object[q] == v.object[i]) around.push_back(offset[q]);
        }
      if (around.size() < 13) continue;
      std::nth_element(around.begin(), around.begin() + long(around.size() / 2), around.end());
      const float median = around[around.size() / 2];
      if (std::abs(offset[i] - median) > 1.5 * stepSize) continue;
      v.t[i] = v.t0[i] + offset[i];
      v.weight[i] = score[i];
      ++o.refinedPixels;
      o.meanShift += std::abs(offset[i]);
    }
}

// The fusion grid of an object: its bounds padded by the band and twice the truncation
// distance, which is 4 voxels or half the band, whichever is larger.
struct FusionGrid {
  VoxelGrid g;
  double trunc = 0;
};
FusionGrid MakeFusionGrid(const Bounds3f& bounds, double band, const ProxyRefineParams& p) {
  FusionGrid f;
  f.trunc = std::max(4 * GridOver(bounds, p.resolution).voxel, 0.5 * band);
  Bounds3f box = bounds;
  box.min.array() -= float(band + 2 * f.trunc);
  box.max.array() += float(band + 2 * f.trunc);
  f.g = GridOver(box, p.resolution);
  return f;
}

}  // namespace

void ProxyRefineParams::Validate() const {
  if (!(band >= 0) || !std::isfinite(band)) throw Error("--band {} must be >= 0 (0: 2 % of the proxy's diagonal)", band);
  if (steps < 3 || steps > 257) throw Error("--steps {} must be in [3, 257]", steps);
  if (neighbours < 1 || neighbours > 16) throw Error("--neighbours {} must be in [1, 16]", neighbours);
  if (window < 1 || window > 5) throw Error("--window {} must be in [1, 5]", window);
  if (!(minScore >= -1 && minScore <= 1)) throw Error("--min-score {} must be in [-1, 1]", minScore);
  if (!(minContrast >= 0 && minContrast < 1)) throw Error("--min-contrast {} must be in [0, 1)", minContrast);
  if (!(proxyWeight > 0 && proxyWeight <= 1)) throw Error("--proxy-weight {} must be in (0, 1]", proxyWeight);
  if (resolution < 32 || resolution > 1024) throw Error("--resolution {} must be in [32, 1024] voxels", resolution);
  if (faces < 0 || (faces > 0 && faces < int64_t(kProxyMinFaces)))
    throw Error("--faces {} must be 0 (no decimation) or at least {}", faces, kProxyMinFaces);
}

ProxyRefineResult RefineProxy(const Scene& coarse, const Dataset& ds, const ProxyRefineParams& p) {
  p.Validate();
  const std::vector<int> frames = ds.Split(p.split);
  if (frames.size() < 2)
    throw Error("{}: the {} split has {} views; refining a proxy needs at least 2", ds.sourceFile, p.split, frames.size());
  const Bounds3f all = coarse.Bounds();
  if (all.Empty()) throw Error("the proxy to refine has no triangles");
  ProxyRefineResult res;
  res.band = p.band > 0 ? p.band : 0.02 * double((all.max - all.min).norm());
  res.views = int(frames.size());
  res.objects.resize(coarse.objects.size());
  for (size_t o = 0; o < coarse.objects.size(); ++o) {
    res.objects[o].path = coarse.objects[o].path;
    res.objects[o].coarseFaces = coarse.objects[o].mesh.TriangleCount();
  }

  // The views: luma, and the proxy's distance and object per pixel.
  const RayCaster caster(coarse);
  std::vector<View> views(frames.size());
  {
    Progress progress("proxy: views", int64_t(frames.size()));
    ParallelForEach(int64_t(frames.size()), [&](int64_t i) {
      View& v = views[size_t(i)];
      const FrameImages img = LoadFrame(ds, frames[size_t(i)], false, false, false);
      v.cam = ds.frames[size_t(frames[size_t(i)])].camera;
      v.w = v.cam.width, v.h = v.cam.height;
      const size_t n = size_t(v.w) * size_t(v.h);
      v.luma.resize(n);
      for (size_t q = 0; q < n; ++q)
        v.luma[q] = 0.2126f * img.rgb[3 * q] + 0.7152f * img.rgb[3 * q + 1] + 0.0722f * img.rgb[3 * q + 2];
      const std::vector<Vec3d> dirs = PixelDirections(v.cam);
      v.t0.assign(n, 0.f);
      v.object.assign(n, -1);
      caster.IntersectFromOrigin(v.cam.Center(), dirs.data(), n, v.t0.data(), v.object.data());
      Vec3d sum = Vec3d::Zero();
      int64_t m = 0;
      for (size_t q = 0; q < n; ++q) {
        if (v.object[q] < 0 || !std::isfinite(v.t0[q]) || dirs[q].squaredNorm() == 0) {
          v.t0[q] = 0, v.object[q] = -1;
          continue;
        }
        sum += v.cam.Center() + double(v.t0[q]) * dirs[q], ++m;
      }
      v.focus = m > 0 ? Vec3d(sum / double(m)) : all.Center().cast<double>();
      progress.Add();
    });
  }
  // Each view's neighbours, around the mean of its proxy points.
  for (size_t r = 0; r < views.size(); ++r) views[r].neighbours = ChooseNeighbours(views, r, views[r].focus, p.neighbours);

  // Step 1, per view, with per-view counts summed in view order afterwards.
  std::vector<std::vector<ProxyRefineObject>> counts(views.size(), res.objects);
  {
    Progress progress("proxy: depth search", int64_t(views.size()));
    ParallelForEach(int64_t(views.size()), [&](int64_t r) {
      SearchDepth(views, size_t(r), p, res.band, counts[size_t(r)]);
      progress.Add();
    });
  }
  int64_t seen = 0;
  for (size_t o = 0; o < res.objects.size(); ++o) {
    ProxyRefineObject& t = res.objects[o];
    for (const auto& c : counts) t.pixels += c[o].pixels, t.refinedPixels += c[o].refinedPixels, t.meanShift += c[o].meanShift;
    if (t.refinedPixels > 0) t.meanShift /= double(t.refinedPixels);
    seen += t.pixels;
  }
  if (seen == 0) throw Error("{}: no pixel of the {} views sees the proxy: the poses and the proxy disagree", ds.sourceFile, p.split);

  // Step 2, per object.
  Scene fused;
  fused.materials = coarse.materials;
  fused.textures = coarse.textures;
  {
    int64_t slices = 0;
    for (size_t o = 0; o < coarse.objects.size(); ++o)
      if (res.objects[o].pixels > 0) slices += MakeFusionGrid(MeshBounds(coarse.objects[o].mesh), res.band, p).g.nz;
    Progress progress("proxy: fusion", slices);
    std::vector<const preprocess_detail::FusionView*> fviews;
    for (const View& v : views) fviews.push_back(&v);
    for (size_t o = 0; o < coarse.objects.size(); ++o) {
      Object obj = coarse.objects[o];
      if (res.objects[o].pixels > 0) {
        const FusionGrid fg = MakeFusionGrid(MeshBounds(obj.mesh), res.band, p);
        TriangleMesh m = preprocess_detail::FuseTsdf(fviews, int(o), fg.g, fg.trunc, progress);
        if (m.TriangleCount() > 0) {
          const int material = obj.mesh.triangleMaterial.empty() ? -1 : obj.mesh.triangleMaterial[0];
          m.triangleMaterial.assign(m.TriangleCount(), material);
          obj.mesh = std::move(m);
        } else {
          Warn("object '{}': the fusion gave no surface; its coarse mesh is kept", obj.path);
        }
      } else {
        Warn("object '{}': no training pixel sees it; its coarse mesh is kept", obj.path);
      }
      fused.objects.push_back(std::move(obj));
    }
  }
  // Step 3: welded and decimated like any proxy.
  res.scene = ProxyWithFaces(fused, p.faces);
  for (size_t o = 0; o < res.objects.size(); ++o) res.objects[o].faces = res.scene.objects[o].mesh.TriangleCount();
  return res;
}

}  // namespace smoe
