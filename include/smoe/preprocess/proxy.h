#pragma once
/// Proxy geometry (`smoe proxy`): approximate geometry made with OpenMesh that keeps every
/// object's path, so scene, data set and proxy agree by name. src/preprocess/proxy.cpp is the
/// only file that includes OpenMesh.
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/scene/scene.h"

namespace smoe {

struct ProxyParams {
  double ratio = 0.05;   ///< Target fraction of each object's faces kept by quadric decimation (1 = none).
  double noise = 0.0;    ///< Vertex displacement, as a fraction of the scene's bounding-box diagonal.
  bool boxes = false;    ///< Replace each object by its oriented bounding box.
  uint64_t seed = 0;

  void Validate() const;
};

/// Simplified copy of scene: same objects (paths, order), materials kept, meshes decimated /
/// displaced / boxed as requested. Deterministic for a seed.
Scene MakeProxy(const Scene& scene, const ProxyParams& params);

/// Symmetric Hausdorff distance between two meshes (sampled on both surfaces, with nearest
/// points found exactly on the other mesh's triangles).
double HausdorffDistance(const TriangleMesh& a, const TriangleMesh& b, int samplesPerMesh = 20000, uint64_t seed = 0);

}  // namespace smoe
