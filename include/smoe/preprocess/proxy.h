#pragma once
/// Proxy geometry (`smoe proxy`): approximate geometry made with OpenMesh that keeps every
/// object's path, so scene, data set and proxy agree by name. src/preprocess/proxy.cpp is the
/// only file that includes OpenMesh.
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/scene/scene.h"

namespace smoe {

/// Decimation never goes below this many faces per object (a box's worth), and objects with
/// no more faces than this are kept as they are.
constexpr size_t kProxyMinFaces = 12;

struct ProxyParams {
  double ratio = 0.05;   ///< Target fraction of each object's faces kept by quadric decimation, in (0, 1] (1 = none).
  double noise = 0.0;    ///< Vertex displacement sigma, as a fraction of the scene's bounding-box diagonal (>= 0).
  bool boxes = false;    ///< Replace each object by its oriented bounding box (ratio is then ignored).
  uint64_t seed = 0;     ///< Noise seed; object i draws from Rng(SeedFrom(seed, i)).

  /// Throws smoe::Error naming the field and its value.
  void Validate() const;
};

/// Face count quadric decimation aims at for an object of nFaces faces:
/// max(kProxyMinFaces, round(ratio * nFaces)), or nFaces itself when that is not fewer.
size_t ProxyTargetFaces(size_t nFaces, double ratio);

/// Simplified copy of scene: same objects (paths, node indices, order), materials, textures,
/// lights and cameras; meshes decimated (or boxed), then displaced, as requested. Decimated
/// meshes: vertices welded by position (within 1e-6 of the object's diagonal), degenerate
/// triangles dropped, triangles OpenMesh cannot hold (non-manifold) kept undecimated with a
/// warning, per-face materials kept, uv0/uv1 per corner from the input vertices at that
/// position, area-weighted normals. Boxes: 12 triangles, per-face normals, the object's
/// majority material (by area). Noise moves each welded position along its normal by
/// N(0, (noise x scene diagonal)^2) and recomputes normals. Deterministic for a seed and
/// independent of the thread count; warnings are printed in object order. Throws smoe::Error
/// naming the object for malformed meshes (indices out of range, NaN, array sizes).
Scene MakeProxy(const Scene& scene, const ProxyParams& params);

/// MakeProxy with the ratio that leaves about `faces` faces in all (shared among the objects by
/// their faces; 0 or a budget above the scene's: welded only). The proxy tools that build
/// meshes in a grid (visual hull, depth fusion, refinement) end with it.
Scene ProxyWithFaces(const Scene& scene, int64_t faces);

/// Symmetric Hausdorff distance between two meshes: the larger of both directed distances,
/// each the maximum over all vertices and samplesPerMesh area-uniform seeded samples of one
/// mesh of the exact distance to the other mesh's triangles (a lower bound of the true
/// value that converges with samples). 0 when both have no triangles, +inf when one has none.
/// Deterministic for a seed, thread safe.
double HausdorffDistance(const TriangleMesh& a, const TriangleMesh& b, int samplesPerMesh = 20000, uint64_t seed = 0);

/// For every object of proxy, in order: HausdorffDistance to the object of original with the
/// same path (seeded with SeedFrom(seed, object index)); NaN when original has no such path.
std::vector<double> ObjectHausdorff(const Scene& proxy, const Scene& original, int samplesPerMesh = 20000,
                                    uint64_t seed = 0);

}  // namespace smoe
