// Noise for smoe proxy --noise (proxy_internal.h): vertices displaced along their area-weighted
// normals by Gaussian noise, one draw per welded position so that no crack opens.
#include <cmath>

#include "proxy_internal.h"
#include "smoe/core/rng.h"

namespace smoe::proxy_detail {

// Every welded position moves by sigma * N(0, 1) along its area-weighted normal (a random unit
// direction where the normal is undefined), so split vertices move together.
void Displace(TriangleMesh& m, double sigma, uint64_t seed) {
  const Weld w = WeldVertices(m.positions);
  std::vector<Vec3d> normal(w.points.size(), Vec3d::Zero());
  for (size_t t = 0; t < m.TriangleCount(); ++t) {
    const uint32_t a = w.pointOf[m.indices[3 * t]], b = w.pointOf[m.indices[3 * t + 1]],
                   c = w.pointOf[m.indices[3 * t + 2]];
    const Vec3d n = (w.points[b] - w.points[a]).cross(w.points[c] - w.points[a]);
    normal[a] += n;
    normal[b] += n;
    normal[c] += n;
  }
  Rng rng(seed);
  std::vector<Vec3f> moved(w.points.size());
  for (size_t q = 0; q < w.points.size(); ++q) {
    const double amount = sigma * rng.Normal();
    Vec3d dir = normal[q];
    if (!(dir.norm() > 0.0) || !dir.allFinite()) {
      do {
        dir = Vec3d(rng.Normal(), rng.Normal(), rng.Normal());
      } while (!(dir.norm() > 1e-12));
    }
    moved[q] = (w.points[q] + amount * dir.normalized()).cast<float>();
  }
  for (size_t v = 0; v < m.positions.size(); ++v) m.positions[v] = moved[w.pointOf[v]];
}

}  // namespace smoe::proxy_detail
