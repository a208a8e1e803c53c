#pragma once
/// A proxy from the data set's depth maps (`smoe proxy --from-depth DATASET`): the depth maps of
/// the training views fused in a truncated signed distance field (Curless and Levoy 1996, "A
/// volumetric method for building complex models from range images") and meshed by surface
/// nets, then decimated like any proxy (MakeProxy).
///
/// 1. Every pixel with a valid depth (ValidDepth; and the mask, when there is one, says use)
///    becomes a distance along its pixel centre's unit ray (DepthToDistance: planar or
///    euclidean as the data set declares) and a point. Objects: with object-ID images, one per
///    data-set object that has pixels (its name kept); without, one object `objectName`.
/// 2. Per object, the grid: the box of its points without the `trim` share at either end of
///    every axis (a few stray depths do not blow it up), `resolution` voxels along its longest
///    side, padded by twice the truncation distance (`truncation` voxels: on mixer_cycles at 256
///    voxels ULR's foreground PSNR was 19.56 / 22.91 / 24.87 / 24.99 / 25.03 dB at 1.5 / 3 / 4 /
///    6 / 8 voxels; below 4 the band of known voxels is too thin and the surface has holes).
/// 3. Fusion (weight 1 per pixel) and surface nets as in the proxy's refinement
///    (proxy_refine.h, step 2): the surface ends where no view measured the field.
/// 4. Decimated to `faces` faces in all, shared among the objects by their fused faces.
/// Deterministic for any thread count. All depth maps are held in memory (12 bytes a pixel).
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/io/dataset.h"
#include "smoe/scene/scene.h"

namespace smoe {

struct DepthFusionParams {
  int resolution = 160;          ///< Voxels along each object's longest side (32..1024).
  double truncation = 6;         ///< Truncation distance of the signed distance field, voxels [1, 16].
  double trim = 0.001;           ///< Share of the points left out at either end of every axis of the box, [0, 0.2).
  int64_t faces = 20000;         ///< Face budget of the fused proxy (0: no decimation).
  std::string split = "train";   ///< Frames whose depth maps are fused.
  std::string objectName = "object";  ///< The object's name when the data set has no object IDs.
  void Validate() const;         ///< Throws smoe::Error naming the flag.
};

struct DepthFusionObject {
  std::string path;
  int64_t pixels = 0;            ///< Pixels with depth fused into it.
  size_t faces = 0;              ///< After decimation.
  Bounds3f box;                  ///< Its trimmed points' box.
};

struct DepthFusionResult {
  Scene scene;
  std::vector<DepthFusionObject> objects;  ///< As scene.objects.
  int views = 0;
  bool planar = true;            ///< The depth convention used.
};

/// Throws smoe::Error naming the data set (and frame) when the split is empty, a frame has no
/// depth map or one of another size than its camera, or no pixel has a valid depth.
DepthFusionResult FuseDepthMaps(const Dataset& dataset, const DepthFusionParams& params);

}  // namespace smoe
