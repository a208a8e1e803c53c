// Welding by position and area-weighted normals for smoe proxy (proxy_internal.h): glTF splits
// vertices at uv seams and hard edges; welding them keeps a decimated or displaced surface closed.
#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "proxy_internal.h"
#include "smoe/core/rng.h"

namespace smoe::proxy_detail {
namespace {

// Positions closer than this fraction of the object's diagonal are one vertex: exporters often
// write seam duplicates a few ulps apart (sin(2 pi) != 0), which exact matching would leave open.
constexpr double kWeldTolerance = 1e-6;


struct CellKey {
  int64_t x, y, z;
  bool operator==(const CellKey& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct CellHash {
  size_t operator()(const CellKey& k) const { return size_t(SeedFrom(uint64_t(k.x), uint64_t(k.y), uint64_t(k.z))); }
};

}  // namespace

Weld WeldVertices(const std::vector<Vec3f>& positions) {
  Weld w;
  w.pointOf.resize(positions.size());
  Bounds3f bounds;
  double maxAbs = 0.0;
  for (const Vec3f& p : positions) {
    bounds.Extend(p);
    maxAbs = std::max(maxAbs, double(p.cwiseAbs().maxCoeff()));
  }
  const double eps = kWeldTolerance * double(bounds.Diagonal());
  // Cells at least eps wide so neighbours within eps lie in adjacent cells; never so small
  // that cell coordinates overflow.
  const double cell = std::max({eps, maxAbs * 1e-12, 1e-30});
  std::unordered_map<CellKey, std::vector<uint32_t>, CellHash> grid;
  grid.reserve(positions.size());
  for (size_t v = 0; v < positions.size(); ++v) {
    const Vec3d p = positions[v].cast<double>();
    const CellKey k{int64_t(std::floor(p.x() / cell)), int64_t(std::floor(p.y() / cell)),
                    int64_t(std::floor(p.z() / cell))};
    uint32_t found = std::numeric_limits<uint32_t>::max();
    for (int64_t dx = -1; dx <= 1; ++dx)
      for (int64_t dy = -1; dy <= 1; ++dy)
        for (int64_t dz = -1; dz <= 1; ++dz) {
          auto it = grid.find(CellKey{k.x + dx, k.y + dy, k.z + dz});
          if (it == grid.end()) continue;
          for (uint32_t q : it->second)
            if (q < found && (w.points[q] - p).squaredNorm() <= eps * eps) found = q;
        }
    if (found == std::numeric_limits<uint32_t>::max()) {
      found = uint32_t(w.points.size());
      w.points.push_back(p);
      grid[k].push_back(found);
    }
    w.pointOf[v] = found;
  }
  return w;
}

// ---------------------------------------------------------------------------------------------
// Normals

// Area-weighted vertex normals (the sum of unnormalised face normals). groupOf maps vertices
// that share a normal to one group (welded position, or the vertex itself for flat faces).
void ComputeNormals(TriangleMesh& m, const std::vector<uint32_t>& groupOf, size_t nGroups) {
  std::vector<Vec3d> sum(nGroups, Vec3d::Zero());
  for (size_t t = 0; t < m.TriangleCount(); ++t) {
    const uint32_t a = m.indices[3 * t], b = m.indices[3 * t + 1], c = m.indices[3 * t + 2];
    const Vec3d pa = m.positions[a].cast<double>(), pb = m.positions[b].cast<double>(),
                pc = m.positions[c].cast<double>();
    const Vec3d n = (pb - pa).cross(pc - pa);
    sum[groupOf[a]] += n;
    sum[groupOf[b]] += n;
    sum[groupOf[c]] += n;
  }
  m.normals.resize(m.positions.size());
  for (size_t v = 0; v < m.positions.size(); ++v) {
    const Vec3d& s = sum[groupOf[v]];
    const double len = s.norm();
    // A vertex of degenerate faces only: any unit vector keeps the "unit normal" contract.
    m.normals[v] = len > 0.0 && std::isfinite(len) ? (s / len).cast<float>() : Vec3f(0, 0, 1);
  }
}

void ComputeWeldedNormals(TriangleMesh& m) {
  const Weld w = WeldVertices(m.positions);
  ComputeNormals(m, w.pointOf, w.points.size());
}

void ComputeFlatNormals(TriangleMesh& m) {
  std::vector<uint32_t> self(m.positions.size());
  for (size_t v = 0; v < self.size(); ++v) self[v] = uint32_t(v);
  ComputeNormals(m, self, self.size());
}

}  // namespace smoe::proxy_detail
