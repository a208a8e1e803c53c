#pragma once
/// A regular voxel grid and the surface of a level of a scalar field on it, by naive surface
/// nets (Gibson 1998, "Constrained elastic surface nets"): a vertex per cell the level crosses,
/// at the mean of its edges' crossings, and a quad per grid edge the level crosses, split into
/// two triangles. Used by the proxy tools that build geometry in a grid (visual hull, fusion).
#include <cstdint>
#include <vector>

#include "smoe/core/math.h"
#include "smoe/scene/scene.h"

namespace smoe {

/// nx x ny x nz voxel centres, cubic voxels of edge `voxel`, x fastest.
struct VoxelGrid {
  Vec3d origin = Vec3d::Zero();  ///< Centre of voxel (0, 0, 0).
  double voxel = 1;
  int nx = 0, ny = 0, nz = 0;
  Vec3d Centre(int i, int j, int k) const { return origin + voxel * Vec3d(i, j, k); }
  size_t Index(int i, int j, int k) const { return (size_t(k) * size_t(ny) + size_t(j)) * size_t(nx) + size_t(i); }
  size_t Size() const { return size_t(nx) * size_t(ny) * size_t(nz); }
};

/// A grid of cubic voxels over box, `longest` voxels along its longest side.
VoxelGrid GridOver(const Bounds3f& box, int longest);

/// In place, the 3x3x3 binomial filter (1 2 1) / 4 along each axis; zero outside the grid.
void BinomialFilter(std::vector<float>& f, const VoxelGrid& g);

/// The surface f = level, wound so that normals point from inside (f >= level) to outside.
/// When known is given (one byte per voxel), cells with an unknown corner (0) make no vertex,
/// so the surface ends where the field is unknown. f.size() must equal g.Size().
TriangleMesh SurfaceNets(const std::vector<float>& f, const VoxelGrid& g, float level,
                         const std::vector<uint8_t>* known = nullptr);

}  // namespace smoe
