// TSDF fusion (tsdf.h). Parallelism: voxel slices in parallel; nothing else.
#include "tsdf.h"

#include <algorithm>
#include <cmath>

#include "smoe/core/parallel.h"

namespace smoe::preprocess_detail {

TriangleMesh FuseTsdf(const std::vector<const FusionView*>& views, int object, const VoxelGrid& g, double trunc,
                      Progress& progress) {
  // The voxels near a measured point: marked, then dilated by the truncation.
  std::vector<uint8_t> near(g.Size(), 0);
  for (const FusionView* pv : views) {
    const FusionView& v = *pv;
    const Vec3d c = v.cam.Center();
    const Mat3d rot = v.cam.worldFromCamera.topLeftCorner<3, 3>();
    for (size_t i = 0; i < v.t.size(); ++i) {
      if (v.object[i] != object || v.t[i] <= 0) continue;
      // The direction of this object's pixels alone: over all objects, one per pixel.
      const auto d = CameraDirection(v.cam, Vec2d(double(i % size_t(v.w)) + 0.5, double(i / size_t(v.w)) + 0.5));
      if (!d) continue;
      const Vec3d q = (c + double(v.t[i]) * (rot * *d) - g.origin) / g.voxel;
      const int x = int(std::lround(q.x())), y = int(std::lround(q.y())), z = int(std::lround(q.z()));
      if (x >= 0 && y >= 0 && z >= 0 && x < g.nx && y < g.ny && z < g.nz) near[g.Index(x, y, z)] = 1;
    }
  }
  const int r = int(std::ceil(trunc / g.voxel)) + 1;
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<uint8_t> d(near.size(), 0);
    const int len[3] = {g.nx, g.ny, g.nz};
    for (int k = 0; k < g.nz; ++k)
      for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i) {
          if (!near[g.Index(i, j, k)]) continue;
          int q[3] = {i, j, k};
          const int centre = q[axis];
          for (int s = std::max(0, centre - r); s <= std::min(len[axis] - 1, centre + r); ++s) {
            q[axis] = s;
            d[g.Index(q[0], q[1], q[2])] = 1;
          }
        }
    near.swap(d);
  }
  // Truncated signed distance, positive in front of the measured surface (Curless and Levoy
  // 1996: d = measured - voxel distance along the view's ray, capped at trunc, ignored behind
  // -trunc), averaged with the pixels' weights.
  std::vector<float> f(g.Size(), 0.f);
  std::vector<uint8_t> known(g.Size(), 0);
  ParallelFor(g.nz, 1, [&](int64_t k0, int64_t k1) {
    for (int64_t k = k0; k < k1; ++k) {
      for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i) {
          const size_t idx = g.Index(i, j, int(k));
          if (!near[idx]) continue;
          const Vec3d x = g.Centre(i, j, int(k));
          double sum = 0, wsum = 0;
          for (const FusionView* pv : views) {
            const FusionView& v = *pv;
            const auto px = Project(v.cam, x);
            if (!px || !(px->x() >= 0 && px->y() >= 0 && px->x() < v.w && px->y() < v.h)) continue;
            const size_t q = size_t(int(px->y())) * size_t(v.w) + size_t(int(px->x()));
            if (v.object[q] != object || v.t[q] <= 0) continue;
            const double sdf = double(v.t[q]) - (x - v.cam.Center()).norm();
            if (sdf < -trunc) continue;
            sum += v.weight[q] * std::min(1.0, sdf / trunc);
            wsum += v.weight[q];
          }
          if (wsum > 0) f[idx] = float(-sum / wsum), known[idx] = 1;
        }
      progress.Add();
    }
  });
  // A 3x3x3 binomial filter over the known voxels (normalised convolution: the filtered field
  // divided by the filtered mask), so that depth noise does not roughen the surface.
  std::vector<float> m(g.Size());
  for (size_t i = 0; i < m.size(); ++i) m[i] = known[i], f[i] *= known[i];
  BinomialFilter(f, g);
  BinomialFilter(m, g);
  for (size_t i = 0; i < f.size(); ++i) f[i] = known[i] && m[i] > 0 ? f[i] / m[i] : 0.f;
  return SurfaceNets(f, g, 0.f, &known);
}

}  // namespace smoe::preprocess_detail
