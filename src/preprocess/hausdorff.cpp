// Hausdorff distances between meshes (proxy.h: HausdorffDistance, ObjectHausdorff): both
// surfaces sampled uniformly by area (Osada, Funkhouser, Chazelle and Dobkin 2002, "Shape
// Distributions", eq. 1), exact nearest points on the other mesh's triangles (Ericson 2005,
// "Real-Time Collision Detection", 5.1.5) through a median-split BVH. Deterministic for any
// thread count (fixed chunks).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <unordered_map>

#include "proxy_internal.h"
#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/core/rng.h"
#include "smoe/preprocess/proxy.h"

namespace smoe {
namespace {

// Closest point on triangle abc to p (Ericson 2005, 5.1.5, ClosestPtPointTriangle), by
// Voronoi regions. Degenerate triangles fall back to their edges.
Vec3d ClosestOnSegment(const Vec3d& p, const Vec3d& a, const Vec3d& b) {
  const Vec3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return a + t * ab;
}

Vec3d ClosestOnTriangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  const Vec3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const Vec3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double den = d1 - d3;
    return a + (den > 0.0 ? d1 / den : 0.0) * ab;
  }
  const Vec3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double den = d2 - d6;
    return a + (den > 0.0 ? d2 / den : 0.0) * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double den = (d4 - d3) + (d5 - d6);
    return b + (den > 0.0 ? (d4 - d3) / den : 0.0) * (c - b);
  }
  const double sum = va + vb + vc;
  if (!(sum > 0.0)) {
    // Zero area: the nearest of the three edges.
    const Vec3d q0 = ClosestOnSegment(p, a, b), q1 = ClosestOnSegment(p, b, c), q2 = ClosestOnSegment(p, c, a);
    const double e0 = (q0 - p).squaredNorm(), e1 = (q1 - p).squaredNorm(), e2 = (q2 - p).squaredNorm();
    return e0 <= e1 && e0 <= e2 ? q0 : (e1 <= e2 ? q1 : q2);
  }
  const double v = vb / sum, w = vc / sum;
  return a + v * ab + w * ac;
}

// Median-split bounding-volume hierarchy over a mesh's triangles for nearest-point queries.
class TriangleBvh {
 public:
  explicit TriangleBvh(const TriangleMesh& mesh) {
    const size_t n = mesh.TriangleCount();
    tris_.resize(n);
    for (size_t t = 0; t < n; ++t)
      for (int i = 0; i < 3; ++i) tris_[t][i] = mesh.positions[mesh.indices[3 * t + i]].cast<double>();
    if (n == 0) return;
    std::vector<uint32_t> order(n);
    for (size_t t = 0; t < n; ++t) order[t] = uint32_t(t);
    nodes_.reserve(2 * n / kLeafSize + 2);
    Build(order, 0, n);
    std::vector<std::array<Vec3d, 3>> sorted(n);
    for (size_t i = 0; i < n; ++i) sorted[i] = tris_[order[i]];
    tris_.swap(sorted);
  }

  bool Empty() const { return tris_.empty(); }

  /// Squared distance from p to the nearest triangle (+inf when there is none).
  double SquaredDistance(const Vec3d& p) const {
    double best = std::numeric_limits<double>::infinity();
    if (nodes_.empty()) return best;
    std::array<uint32_t, 128> stack;
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const uint32_t nodeIndex = stack[--top];
      const Node& node = nodes_[nodeIndex];
      if (BoxDistance2(node, p) >= best) continue;
      if (node.count > 0) {
        for (uint32_t i = node.start; i < node.start + node.count; ++i) {
          const auto& t = tris_[i];
          best = std::min(best, (ClosestOnTriangle(p, t[0], t[1], t[2]) - p).squaredNorm());
        }
        continue;
      }
      // Nearer child last, so it is visited first.
      const uint32_t left = nodeIndex + 1, right = node.right;
      const double dl = BoxDistance2(nodes_[left], p), dr = BoxDistance2(nodes_[right], p);
      SMOE_CHECK_LE(top + 2, int(stack.size()));
      if (dl <= dr) {
        if (dr < best) stack[top++] = right;
        if (dl < best) stack[top++] = left;
      } else {
        if (dl < best) stack[top++] = left;
        if (dr < best) stack[top++] = right;
      }
    }
    return best;
  }

 private:
  static constexpr size_t kLeafSize = 4;
  struct Node {
    Vec3d lo, hi;
    uint32_t start = 0, count = 0;  // Leaf: triangles [start, start + count).
    uint32_t right = 0;             // Inner: left child is the next node.
  };
  static double BoxDistance2(const Node& n, const Vec3d& p) {
    const Vec3d d = (n.lo - p).cwiseMax(p - n.hi).cwiseMax(0.0);
    return d.squaredNorm();
  }

  uint32_t Build(std::vector<uint32_t>& order, size_t begin, size_t end) {
    const uint32_t index = uint32_t(nodes_.size());
    nodes_.emplace_back();
    Vec3d lo = Vec3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    Vec3d clo = lo, chi = hi;
    for (size_t i = begin; i < end; ++i) {
      const auto& t = tris_[order[i]];
      for (int k = 0; k < 3; ++k) {
        lo = lo.cwiseMin(t[k]);
        hi = hi.cwiseMax(t[k]);
      }
      const Vec3d centroid = (t[0] + t[1] + t[2]) / 3.0;
      clo = clo.cwiseMin(centroid);
      chi = chi.cwiseMax(centroid);
    }
    nodes_[index].lo = lo;
    nodes_[index].hi = hi;
    if (end - begin <= kLeafSize) {
      nodes_[index].start = uint32_t(begin);
      nodes_[index].count = uint32_t(end - begin);
      return index;
    }
    int axis = 0;
    (chi - clo).maxCoeff(&axis);
    const size_t mid = begin + (end - begin) / 2;
    // Ties broken by triangle index keep the tree independent of the sort implementation.
    std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end, [&](uint32_t x, uint32_t y) {
      const double cx = tris_[x][0][axis] + tris_[x][1][axis] + tris_[x][2][axis];
      const double cy = tris_[y][0][axis] + tris_[y][1][axis] + tris_[y][2][axis];
      return cx < cy || (cx == cy && x < y);
    });
    Build(order, begin, mid);
    const uint32_t right = Build(order, mid, end);
    nodes_[index].right = right;
    return index;
  }

  std::vector<std::array<Vec3d, 3>> tris_;
  std::vector<Node> nodes_;
};

constexpr int64_t kSampleChunk = 1024;

// Largest squared distance from the vertices and area-uniform samples of `from` to `to`.
double DirectedHausdorff2(const TriangleMesh& from, const TriangleBvh& to, int nSamples, uint64_t seed) {
  const size_t nTris = from.TriangleCount();
  auto corner = [&](size_t t, int i) { return from.positions[from.indices[3 * t + i]].cast<double>(); };
  // Every vertex of a triangle once, then area-uniform samples; per-chunk maxima are reduced
  // in chunk order (the maximum is order-free anyway).
  std::vector<uint32_t> vertices;
  {
    std::vector<bool> used(from.positions.size(), false);
    for (uint32_t i : from.indices)
      if (!used[i]) {
        used[i] = true;
        vertices.push_back(i);
      }
  }
  const int64_t nVertices = int64_t(vertices.size());
  std::vector<double> vertexMax(size_t((nVertices + kSampleChunk - 1) / kSampleChunk), 0.0);
  ParallelFor(nVertices, kSampleChunk, [&](int64_t begin, int64_t end) {
    double m = 0.0;
    for (int64_t i = begin; i < end; ++i)
      m = std::max(m, to.SquaredDistance(from.positions[vertices[size_t(i)]].cast<double>()));
    vertexMax[size_t(begin / kSampleChunk)] = m;
  });
  double result = 0.0;
  for (double m : vertexMax) result = std::max(result, m);

  std::vector<double> cdf(nTris);
  double total = 0.0;
  for (size_t t = 0; t < nTris; ++t) {
    total += 0.5 * (corner(t, 1) - corner(t, 0)).cross(corner(t, 2) - corner(t, 0)).norm();
    cdf[t] = total;
  }
  if (!(total > 0.0) || !std::isfinite(total) || nSamples <= 0) return result;
  std::vector<double> sampleMax(size_t((nSamples + kSampleChunk - 1) / kSampleChunk), 0.0);
  ParallelFor(nSamples, kSampleChunk, [&](int64_t begin, int64_t end) {
    const uint64_t chunk = uint64_t(begin / kSampleChunk);
    Rng rng(SeedFrom(seed, chunk));
    double m = 0.0;
    for (int64_t s = begin; s < end; ++s) {
      const double u = rng.UniformDouble() * total;
      const size_t t = std::min(size_t(std::upper_bound(cdf.begin(), cdf.end(), u) - cdf.begin()), nTris - 1);
      // Osada et al. 2002, eq. 1: uniform on the triangle.
      const double r1 = std::sqrt(rng.UniformDouble()), r2 = rng.UniformDouble();
      const Vec3d p = (1.0 - r1) * corner(t, 0) + r1 * (1.0 - r2) * corner(t, 1) + r1 * r2 * corner(t, 2);
      m = std::max(m, to.SquaredDistance(p));
    }
    sampleMax[chunk] = m;
  });
  for (double m : sampleMax) result = std::max(result, m);
  return result;
}

uint64_t FloatBits(float f) {
  uint32_t bits;
  std::memcpy(&bits, &f, sizeof(bits));
  return bits;
}

// Hash of the triangles' corner positions (what the Hausdorff distance sees).
uint64_t MeshHash(const TriangleMesh& m) {
  uint64_t h = Mix64(m.indices.size());
  for (uint32_t i : m.indices) {
    const Vec3f& p = m.positions[i];
    h = Mix64(h ^ (FloatBits(p.x()) | (FloatBits(p.y()) << 32)));
    h = Mix64(h ^ FloatBits(p.z()));
  }
  return h;
}

}  // namespace

using proxy_detail::CheckMesh;

double HausdorffDistance(const TriangleMesh& a, const TriangleMesh& b, int samplesPerMesh, uint64_t seed) {
  if (samplesPerMesh < 0) throw Error("HausdorffDistance: samplesPerMesh must be >= 0, got {}", samplesPerMesh);
  CheckMesh(a, "HausdorffDistance: mesh a");
  CheckMesh(b, "HausdorffDistance: mesh b");
  const bool emptyA = a.TriangleCount() == 0, emptyB = b.TriangleCount() == 0;
  if (emptyA && emptyB) return 0.0;
  if (emptyA || emptyB) return std::numeric_limits<double>::infinity();
  const TriangleBvh bvhA(a), bvhB(b);
  // Each mesh's samples are seeded by its content, not its argument position, so that
  // HausdorffDistance(a, b) == HausdorffDistance(b, a) exactly.
  const uint64_t hashA = MeshHash(a), hashB = MeshHash(b);
  const double ab = DirectedHausdorff2(a, bvhB, samplesPerMesh, SeedFrom(seed, hashA));
  const double ba = DirectedHausdorff2(b, bvhA, samplesPerMesh, SeedFrom(seed, hashB));
  return std::sqrt(std::max(ab, ba));
}

std::vector<double> ObjectHausdorff(const Scene& proxy, const Scene& original, int samplesPerMesh, uint64_t seed) {
  std::unordered_map<std::string, size_t> byPath;
  for (size_t i = 0; i < original.objects.size(); ++i) byPath.emplace(original.objects[i].path, i);
  std::vector<double> result(proxy.objects.size(), std::numeric_limits<double>::quiet_NaN());
  for (size_t i = 0; i < proxy.objects.size(); ++i) {
    auto it = byPath.find(proxy.objects[i].path);
    if (it == byPath.end()) continue;
    result[i] = HausdorffDistance(proxy.objects[i].mesh, original.objects[it->second].mesh, samplesPerMesh,
                                  SeedFrom(seed, i));
  }
  return result;
}

}  // namespace smoe
