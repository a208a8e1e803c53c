// Hausdorff distances between meshes (proxy.h: HausdorffDistance, ObjectHausdorff): both
// surfaces sampled uniformly by area (Osada, Funkhouser, Chazelle and Dobkin 2002, "Shape
// Distributions", eq. 1), exact nearest points on the other mesh's triangles (Embree's point
// query searches, the distance is computed in double: RayCaster::ClosestPoint). Deterministic
// for any thread count (fixed chunks).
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
#include "smoe/scene/raycast.h"

namespace smoe {
namespace {

// RayCaster works on a Scene: one object with the mesh's positions and triangles, all that a
// distance needs (no normals, texture coordinates or materials to check).
Scene TrianglesScene(const TriangleMesh& mesh) {
  Scene scene;
  Object& object = scene.objects.emplace_back();
  object.mesh.positions = mesh.positions;
  object.mesh.indices = mesh.indices;
  return scene;
}

// Squared distance from p to the nearest triangle of `to` (+inf when there is none).
double SquaredDistance(const RayCaster& to, const Vec3d& p) {
  const std::optional<SurfacePoint> q = to.ClosestPoint(p);
  return q ? q->squaredDistance : std::numeric_limits<double>::infinity();
}

constexpr int64_t kSampleChunk = 1024;

// Largest squared distance from the vertices and area-uniform samples of `from` to `to`.
double DirectedHausdorff2(const TriangleMesh& from, const RayCaster& to, int nSamples, uint64_t seed) {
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
      m = std::max(m, SquaredDistance(to, from.positions[vertices[size_t(i)]].cast<double>()));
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
      m = std::max(m, SquaredDistance(to, p));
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
  const Scene sceneA = TrianglesScene(a), sceneB = TrianglesScene(b);
  const RayCaster toA(sceneA), toB(sceneB);
  // Each mesh's samples are seeded by its content, not its argument position, so that
  // HausdorffDistance(a, b) == HausdorffDistance(b, a) exactly.
  const uint64_t hashA = MeshHash(a), hashB = MeshHash(b);
  const double ab = DirectedHausdorff2(a, toB, samplesPerMesh, SeedFrom(seed, hashA));
  const double ba = DirectedHausdorff2(b, toA, samplesPerMesh, SeedFrom(seed, hashB));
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
