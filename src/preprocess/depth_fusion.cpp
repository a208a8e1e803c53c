// A proxy from the data set's depth maps (algorithm in depth_fusion.h).
// In: a data set with depth; out: a Scene, one object per data-set object with depth (or one).
// Parallelism: views load in parallel, the fusion runs voxel slices in parallel (tsdf.cpp).
#include "smoe/preprocess/depth_fusion.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/core/progress.h"
#include "smoe/preprocess/proxy.h"
#include "smoe/preprocess/surface_nets.h"
#include "tsdf.h"

namespace smoe {

void DepthFusionParams::Validate() const {
  if (resolution < 32 || resolution > 1024) throw Error("--resolution {} must be in [32, 1024] voxels", resolution);
  if (!(truncation >= 1 && truncation <= 16)) throw Error("--truncation {} must be in [1, 16] voxels", truncation);
  if (!(trim >= 0 && trim < 0.2)) throw Error("--trim {} must be in [0, 0.2)", trim);
  if (faces < 0 || (faces > 0 && faces < int64_t(kProxyMinFaces)))
    throw Error("--faces {} must be 0 (no decimation) or at least {}", faces, kProxyMinFaces);
  if (objectName.empty()) throw Error("the fused object needs a name");
}

DepthFusionResult FuseDepthMaps(const Dataset& ds, const DepthFusionParams& p) {
  p.Validate();
  const std::vector<int> frames = ds.Split(p.split);
  if (frames.empty()) throw Error("{}: the {} split has no views to fuse", ds.sourceFile, p.split);
  for (int f : frames)
    if (ds.frames[size_t(f)].depthPath.empty())
      throw Error("{}: frame '{}' has no depth map (--from-depth fuses depth maps)", ds.sourceFile,
                  ds.frames[size_t(f)].filePath);
  DepthFusionResult res;
  res.planar = ds.depthType == DepthType::Planar;
  res.views = int(frames.size());
  // Step 1: distances, objects and points per view.
  using preprocess_detail::FusionView;
  std::vector<FusionView> views(frames.size());
  std::vector<uint8_t> hasIds(frames.size(), 0);
  {
    Progress progress("proxy: depth maps", int64_t(frames.size()));
    ParallelForEach(int64_t(frames.size()), [&](int64_t i) {
      const Frame& fr = ds.frames[size_t(frames[size_t(i)])];
      const FrameImages img = LoadFrame(ds, frames[size_t(i)], true, true, true, false);
      FusionView& v = views[size_t(i)];
      v.cam = fr.camera;
      v.w = v.cam.width, v.h = v.cam.height;
      const size_t n = size_t(v.w) * size_t(v.h);
      v.t.assign(n, 0.f);
      v.object.assign(n, -1);
      v.weight.assign(n, 1.f);
      hasIds[size_t(i)] = !img.objectIds.empty();
      for (size_t q = 0; q < n; ++q) {
        const float d = img.depthMeters[q];
        if (!ValidDepth(d) || (!img.mask.empty() && !img.mask[q])) continue;
        int obj = 0;
        if (!img.objectIds.empty()) {
          if (img.objectIds[q] == 0) continue;
          obj = int(img.objectIds[q]) - 1;
        }
        const Vec2d px(double(q % size_t(v.w)) + 0.5, double(q / size_t(v.w)) + 0.5);
        const double t = DepthToDistance(v.cam, px, d, res.planar);
        if (!(t > 0) || !std::isfinite(t) || !CameraDirection(v.cam, px)) continue;
        v.t[q] = float(t), v.object[q] = obj;
      }
      progress.Add();
    });
  }
  // Objects: the data set's named objects when every view has IDs, else one.
  const bool byIds = std::all_of(hasIds.begin(), hasIds.end(), [](uint8_t h) { return h != 0; });
  if (!byIds)
    for (FusionView& v : views)
      for (size_t q = 0; q < v.t.size(); ++q) v.object[q] = v.t[q] > 0 ? 0 : -1;
  const int nObjects = byIds ? std::max<int>(1, int(ds.objects.size())) : 1;
  // Step 2: each object's points (every pixel's, per axis), trimmed to its box.
  std::vector<std::vector<float>> coords(static_cast<size_t>(nObjects) * 3);
  std::vector<int64_t> pixels(static_cast<size_t>(nObjects), 0);
  for (const FusionView& v : views) {
    const Vec3d c = v.cam.Center();
    const Mat3d rot = v.cam.worldFromCamera.topLeftCorner<3, 3>();
    for (size_t q = 0; q < v.t.size(); ++q) {
      const int o = v.object[q];
      if (o < 0 || o >= nObjects || v.t[q] <= 0) continue;
      const auto d = CameraDirection(v.cam, Vec2d(double(q % size_t(v.w)) + 0.5, double(q / size_t(v.w)) + 0.5));
      const Vec3d x = c + double(v.t[q]) * (rot * *d);
      for (int a = 0; a < 3; ++a) coords[size_t(o) * 3 + size_t(a)].push_back(float(x[a]));
      ++pixels[size_t(o)];
    }
  }
  const int64_t total = std::accumulate(pixels.begin(), pixels.end(), int64_t(0));
  if (total == 0)
    throw Error("{}: no pixel of the {} {} views has a valid depth", ds.sourceFile, frames.size(), p.split);
  std::vector<Bounds3f> boxes(static_cast<size_t>(nObjects));
  for (int o = 0; o < nObjects; ++o) {
    if (pixels[size_t(o)] == 0) continue;
    Vec3f lo, hi;
    for (int a = 0; a < 3; ++a) {
      std::vector<float>& c = coords[size_t(o) * 3 + size_t(a)];
      const size_t n = c.size(), k = std::min(n - 1, size_t(std::floor(p.trim * double(n))));
      std::nth_element(c.begin(), c.begin() + ptrdiff_t(k), c.end());
      lo[a] = c[k];
      std::nth_element(c.begin(), c.begin() + ptrdiff_t(n - 1 - k), c.end());
      hi[a] = c[n - 1 - k];
      std::vector<float>().swap(c);
    }
    boxes[size_t(o)].Extend(lo);
    boxes[size_t(o)].Extend(hi);
  }
  // Step 3: fusion per object.
  std::vector<const FusionView*> fviews;
  for (const FusionView& v : views) fviews.push_back(&v);
  const auto gridOf = [&](const Bounds3f& box, double& trunc) {
    trunc = p.truncation * GridOver(box, p.resolution).voxel;
    Bounds3f padded = box;
    padded.min.array() -= float(2 * trunc);
    padded.max.array() += float(2 * trunc);
    return GridOver(padded, p.resolution);
  };
  int64_t slices = 0;
  for (int o = 0; o < nObjects; ++o) {
    double trunc = 0;
    if (pixels[size_t(o)] > 0) slices += gridOf(boxes[size_t(o)], trunc).nz;
  }
  Scene fused;
  {
    Progress progress("proxy: fusion", slices);
    for (int o = 0; o < nObjects; ++o) {
      if (pixels[size_t(o)] == 0) continue;
      double trunc = 0;
      const VoxelGrid g = gridOf(boxes[size_t(o)], trunc);
      Object obj;
      obj.path = byIds && !ds.objects.empty() ? ds.objects[size_t(o)] : p.objectName;
      obj.mesh = preprocess_detail::FuseTsdf(fviews, o, g, trunc, progress);
      if (obj.mesh.TriangleCount() == 0) {
        Warn("object '{}': the fusion of its {} depth pixels gave no surface; left out", obj.path, pixels[size_t(o)]);
        continue;
      }
      DepthFusionObject info;
      info.path = obj.path;
      info.pixels = pixels[size_t(o)];
      info.box = boxes[size_t(o)];
      res.objects.push_back(info);
      fused.objects.push_back(std::move(obj));
    }
  }
  if (fused.objects.empty()) throw Error("{}: the fused depth maps have no surface", ds.sourceFile);
  // Step 4: welded and decimated like any proxy.
  res.scene = ProxyWithFaces(fused, p.faces);
  for (size_t o = 0; o < res.objects.size(); ++o) res.objects[o].faces = res.scene.objects[o].mesh.TriangleCount();
  return res;
}

}  // namespace smoe
