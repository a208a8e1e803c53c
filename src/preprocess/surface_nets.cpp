// Voxel grids and naive surface nets (the algorithm and its citation in surface_nets.h).
// In: a scalar field on a grid; out: a triangle mesh. Serial: a linear pass over the grid.
#include "smoe/preprocess/surface_nets.h"

#include <algorithm>
#include <cmath>

namespace smoe {

VoxelGrid GridOver(const Bounds3f& box, int longest) {
  VoxelGrid g;
  const Vec3d lo = box.min.cast<double>(), ext = (box.max - box.min).cast<double>();
  g.voxel = std::max(ext.maxCoeff(), 1e-12) / longest;
  g.nx = std::max(1, int(std::ceil(ext.x() / g.voxel)));
  g.ny = std::max(1, int(std::ceil(ext.y() / g.voxel)));
  g.nz = std::max(1, int(std::ceil(ext.z() / g.voxel)));
  g.origin = lo + Vec3d::Constant(0.5 * g.voxel);
  return g;
}

void BinomialFilter(std::vector<float>& f, const VoxelGrid& g) {
  const int n[3] = {g.nx, g.ny, g.nz};
  std::vector<float> s(f.size(), 0.f);
  for (int axis = 0; axis < 3; ++axis) {
    for (int k = 0; k < g.nz; ++k)
      for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i) {
          int q[3] = {i, j, k};
          const int centre = q[axis];
          float acc = 2.f * f[g.Index(i, j, k)];
          for (int d : {-1, 1}) {
            q[axis] = centre + d;
            if (q[axis] >= 0 && q[axis] < n[axis]) acc += f[g.Index(q[0], q[1], q[2])];
          }
          s[g.Index(i, j, k)] = 0.25f * acc;
        }
    f.swap(s);
  }
}

TriangleMesh SurfaceNets(const std::vector<float>& f, const VoxelGrid& g, float level, const std::vector<uint8_t>* known) {
  TriangleMesh m;
  const int cx = g.nx - 1, cy = g.ny - 1, cz = g.nz - 1;
  if (cx < 1 || cy < 1 || cz < 1) return m;
  std::vector<int32_t> vertexOf(size_t(cx) * size_t(cy) * size_t(cz), -1);
  const auto cell = [&](int i, int j, int k) { return (size_t(k) * size_t(cy) + size_t(j)) * size_t(cx) + size_t(i); };
  const auto at = [&](int i, int j, int k) { return f[g.Index(i, j, k)]; };
  const auto isKnown = [&](int i, int j, int k) { return !known || (*known)[g.Index(i, j, k)] != 0; };
  static const int kCorner[8][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1}};
  static const int kEdge[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3}, {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  for (int k = 0; k < cz; ++k)
    for (int j = 0; j < cy; ++j)
      for (int i = 0; i < cx; ++i) {
        float v[8];
        int inside = 0;
        bool allKnown = true;
        for (int c = 0; c < 8; ++c) {
          const int a = i + kCorner[c][0], b = j + kCorner[c][1], d = k + kCorner[c][2];
          allKnown = allKnown && isKnown(a, b, d);
          inside += (v[c] = at(a, b, d)) >= level;
        }
        if (!allKnown || inside == 0 || inside == 8) continue;
        Vec3d sum = Vec3d::Zero();
        int crossings = 0;
        for (const auto& e : kEdge) {
          const float a = v[e[0]], b = v[e[1]];
          if ((a >= level) == (b >= level)) continue;
          const double t = (double(level) - a) / (double(b) - a);
          const Vec3d pa(kCorner[e[0]][0], kCorner[e[0]][1], kCorner[e[0]][2]);
          const Vec3d pb(kCorner[e[1]][0], kCorner[e[1]][1], kCorner[e[1]][2]);
          sum += pa + t * (pb - pa);
          ++crossings;
        }
        vertexOf[cell(i, j, k)] = int32_t(m.positions.size());
        m.positions.push_back((g.Centre(i, j, k) + g.voxel * (sum / crossings)).cast<float>());
      }
  const auto quad = [&](int32_t a, int32_t b, int32_t c, int32_t d, bool flip) {
    if (a < 0 || b < 0 || c < 0 || d < 0) return;
    const uint32_t q[4] = {uint32_t(a), uint32_t(b), uint32_t(c), uint32_t(d)};
    const uint32_t t[6] = {q[0], q[1], q[2], q[0], q[2], q[3]};
    for (int s = 0; s < 6; ++s) m.indices.push_back(flip ? t[5 - s] : t[s]);
  };
  // Grid edges along axis a between samples p and p + e_a; the four cells around it, in the
  // cyclic order of the other two axes (b, c) = (a + 1, a + 2): (-,-), (+,-), (+,+), (-,+),
  // whose quad faces +a. The four cells exist when the edge's two other coordinates are in
  // [1, n - 2].
  for (int k = 0; k < g.nz; ++k)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const bool in0 = at(i, j, k) >= level;
        const bool jOk = j >= 1 && j + 1 < g.ny, kOk = k >= 1 && k + 1 < g.nz, iOk = i >= 1 && i + 1 < g.nx;
        if (i + 1 < g.nx && jOk && kOk && in0 != (at(i + 1, j, k) >= level))  // x edge: (b, c) = (y, z)
          quad(vertexOf[cell(i, j - 1, k - 1)], vertexOf[cell(i, j, k - 1)], vertexOf[cell(i, j, k)],
               vertexOf[cell(i, j - 1, k)], !in0);
        if (j + 1 < g.ny && kOk && iOk && in0 != (at(i, j + 1, k) >= level))  // y edge: (b, c) = (z, x)
          quad(vertexOf[cell(i - 1, j, k - 1)], vertexOf[cell(i - 1, j, k)], vertexOf[cell(i, j, k)],
               vertexOf[cell(i, j, k - 1)], !in0);
        if (k + 1 < g.nz && iOk && jOk && in0 != (at(i, j, k + 1) >= level))  // z edge: (b, c) = (x, y)
          quad(vertexOf[cell(i - 1, j - 1, k)], vertexOf[cell(i, j - 1, k)], vertexOf[cell(i, j, k)],
               vertexOf[cell(i - 1, j, k)], !in0);
      }
  return m;
}

}  // namespace smoe
