#pragma once
/// Camera poses of two data sets of the same views compared after a similarity alignment (the
/// poses of a structure-from-motion run are known only up to rotation, translation and scale):
/// `smoe info A --poses-against B`.
#include <string>
#include <vector>

#include "smoe/core/math.h"
#include "smoe/io/dataset.h"

namespace smoe {

struct PoseDifference {
  std::string name;        ///< The frame name both data sets share.
  double centreError = 0;  ///< |c_a - T(c_b)|, in A's units.
  double angleDeg = 0;     ///< Angle of R_a^T (R R_b) (camera-to-world rotations), degrees.
};

struct PoseComparison {
  std::vector<PoseDifference> frames;  ///< In A's frame order.
  Mat3d rotation = Mat3d::Identity();  ///< The alignment T(x) = scale * rotation * x + translation, B to A.
  Vec3d translation = Vec3d::Zero();
  double scale = 1;
  double spread = 0;  ///< Median distance of A's matched camera centres from their mean.
  double medianCentreError = 0, maxCentreError = 0, medianAngleDeg = 0, maxAngleDeg = 0;
  int unmatchedA = 0, unmatchedB = 0;  ///< Frames of one set without a frame of that name in the other.
};

/// Matches frames by name (Frame::name, the file stem), aligns B's camera centres to A's with
/// the least-squares similarity (Umeyama 1991, "Least-squares estimation of transformation
/// parameters between two point patterns", IEEE PAMI 13(4), via Eigen::umeyama) and measures
/// every matched camera. Throws smoe::Error naming both data sets when fewer than 3 frames
/// match or the matched centres are degenerate (collinear).
PoseComparison ComparePoses(const Dataset& a, const Dataset& b);

}  // namespace smoe
