#pragma once
/// The 6-D point-cloud viewer of the 2020 thesis (ch. 5, "visualisation tool") as an offline
/// renderer of SAMPLES: a sample is splatted (depth tested) when its direction lies within an
/// opening angle of the direction from the sample to the viewer, so view-dependent highlights
/// move as the viewer moves. No proxy is needed.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "smoe/core/camera.h"
#include "smoe/io/samples.h"

namespace smoe {

struct PointsParams {
  double angleDeg = 4.0;            ///< --angle: opening angle around the sample-to-viewer direction.
  int splatRadius = 1;              ///< Splat half size in pixels (a (2r+1)^2 square).
  int flattenAxis = -1;             ///< --flatten x|y|z (0, 1, 2); -1 = off.
  double flattenValue = 0.0;        ///< Coordinate of the plane samples are moved onto.
  bool showBlocks = false;          ///< --show-blocks: wireframe block bounds.
  Vec3f blockColor = Vec3f(1.f, 0.85f, 0.1f);
  Vec3f background = Vec3f::Zero(); ///< Display sRGB.

  void Validate() const;
};

/// All blocks of a SAMPLES folder in memory, decoded once for rendering many views.
struct PointCloud {
  std::vector<BlockInfo> blocks;                ///< Bounds per block (after flattening, if any).
  std::vector<std::vector<Sample>> samples;     ///< Per block, repeats dropped.
};

/// Reads every block (checksums verified), drops padding repeats, applies params' flattening:
/// each sample moves along its direction onto the plane {x_axis = value} (samples whose
/// direction is parallel to the plane are dropped).
PointCloud LoadPointCloud(const std::string& samplesFolder, const SamplesIndex& index, const PointsParams& params);

struct PointsImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;    ///< 8-bit display sRGB.
  int64_t pointsDrawn = 0;     ///< Samples that passed the angle test and landed in the image.
  int64_t blocksCulled = 0;    ///< Blocks skipped by the frustum test.
  double splatMs = 0;
};

/// Renders one camera; deterministic for any thread count (per-chunk depth buffers merged in
/// chunk order).
PointsImage RenderPoints(const PointCloud& cloud, const Camera& camera, const PointsParams& params);

}  // namespace smoe
