#pragma once
/// A proxy where there is no mesh (`smoe proxy --from-masks DATASET`): the visual hull of the
/// data set's foreground masks (Laurentini 1994, "The visual hull concept for silhouette-based
/// image understanding"), carved in a voxel grid and meshed by surface nets (Gibson 1998,
/// "Constrained elastic surface nets"), then decimated like any proxy (MakeProxy).
///
/// 1. The box to carve: the cameras' centres and the point nearest to all their optical axes,
///    padded; carved coarsely (48 voxels along its longest side) and shrunk to what survives,
///    plus two coarse voxels.
/// 2. Carving at `resolution` voxels along the longest side: a voxel centre is kept when at most
///    `tolerance` of the views that see it (it projects into their image) see background there,
///    and at least two views see it (mask errors and a few views that miss the object do not
///    cut the hull). A voxel outside a view's image (or behind it) counts as background there
///    when that view's foreground does not touch its image border (the whole object is in
///    view), and does not vote otherwise. Foreground: the mask (> 0), else the object IDs
///    (> 0), else an alpha channel (> 0).
/// 3. Surface: the occupancy smoothed by a 3x3x3 binomial filter, its 0.5 level by naive
///    surface nets (a vertex per cell the level crosses, at the mean of its edges' crossings;
///    a quad per grid edge the level crosses), split into triangles.
/// 4. One object, named `objectName`, decimated to at most `faces` faces.
/// Deterministic for any thread count (each voxel's vote depends on that voxel alone).
#include <cstdint>
#include <string>

#include "smoe/io/dataset.h"
#include "smoe/scene/scene.h"

namespace smoe {

struct VisualHullParams {
  int resolution = 160;          ///< Voxels along the longest side of the carved box (16..1024).
  double tolerance = 0.1;        ///< Share of the views seeing a voxel that may call it background.
  int64_t faces = 20000;         ///< Face budget of the decimated hull (0: no decimation).
  std::string split = "train";   ///< Frames whose masks carve.
  std::string objectName = "object";
  void Validate() const;         ///< Throws smoe::Error naming the flag.
};

struct VisualHullResult {
  Scene scene;                   ///< One object: the hull.
  Bounds3f box;                  ///< The carved box.
  double voxel = 0;              ///< Edge of a fine voxel (metres, the data set's units).
  int64_t keptVoxels = 0;
  int views = 0;
};

/// A proxy from the cameras alone (`smoe proxy --from-box DATASET`): the box around the voxel
/// centres (a 96-voxel grid over the box of step 1) that every view of the split sees, padded by
/// a voxel, as one object "object" of 768 triangles (8 x 8 quads a face), for --refine to shape.
/// Throws smoe::Error naming the data set when the views share no region.
Scene BoxFromViews(const Dataset& dataset, const std::string& split = "train");

/// Throws smoe::Error naming the data set and frame when a frame has no mask (nor IDs nor
/// alpha), a mask's size differs from its camera, or nothing survives the carving.
VisualHullResult VisualHullFromMasks(const Dataset& dataset, const VisualHullParams& params);

}  // namespace smoe
