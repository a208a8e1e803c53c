#pragma once
// Truncated signed distance fusion of depth maps into a surface (Curless and Levoy 1996, "A
// volumetric method for building complex models from range images"), shared by the proxy's
// photo-consistent refinement (proxy_refine.cpp) and `smoe proxy --from-depth` (depth_fusion.cpp).
// Not installed: only src/preprocess/ includes it.
#include <cstdint>
#include <vector>

#include "smoe/core/camera.h"
#include "smoe/core/progress.h"
#include "smoe/preprocess/surface_nets.h"
#include "smoe/scene/scene.h"

namespace smoe::preprocess_detail {

// One view's distances to fuse: per pixel (row-major, w x h) the distance along the pixel
// centre's unit ray (0: none), the object it belongs to (-1: none) and its weight.
struct FusionView {
  Camera cam;
  int w = 0, h = 0;
  std::vector<float> t;
  std::vector<int32_t> object;
  std::vector<float> weight;
};

// The surface of one object from the views' pixels of that object, on grid g (voxels within
// trunc + 1 voxel of a measured point), truncated at trunc: the voxel's signed distance in front
// of the measured surface along each view's ray, capped at trunc and ignored behind -trunc,
// averaged with the pixels' weights, smoothed by a 3x3x3 binomial filter over the known voxels,
// its zero level by surface nets where the field is known. progress counts g.nz slices. Empty
// when no pixel measures the object. Deterministic for any thread count.
TriangleMesh FuseTsdf(const std::vector<const FusionView*>& views, int object, const VoxelGrid& g, double trunc,
                      Progress& progress);

}  // namespace smoe::preprocess_detail
