#pragma once
/// Capture rigs (PIPELINE.md "Rig flags"): the planar, cuboid, cylinder and sphere rigs of the
/// 2020 thesis and the IDLab Blender add-on, plus random and orbit rigs. A rig is a Dataset
/// without images (RIG.json).
#include <optional>
#include <string>
#include <vector>

#include "smoe/core/camera.h"
#include "smoe/io/dataset.h"

namespace smoe {

enum class RigType { Plane, Cuboid, Cylinder, Sphere, Random, Orbit };
std::string RigTypeName(RigType t);
RigType ParseRigType(const std::string& name);  ///< Throws smoe::Error listing the valid names.

struct RigParams {
  RigType type = RigType::Sphere;
  int count = 0;                 ///< Sphere (Fibonacci lattice when > 0), random, orbit; 0 = rig default.
  int gridX = 0, gridY = 0;      ///< Plane / cuboid faces; 0 = default.
  int rings = 0, perRing = 0;    ///< Cylinder; 0 = default.
  int subdiv = -1;               ///< Sphere icosphere level (12/42/162/642 vertices for 0..3); -1 = default.
  bool inward = false;           ///< Cameras look at the rig centre ("inverted" in the add-on).
  std::optional<double> radius;  ///< Default: 2.5 x scene bounding-sphere radius, else 1.
  std::optional<Vec3d> center;   ///< Default: scene bounding-box centre, else 0.
  std::optional<double> fovDeg;  ///< Vertical; default frames the bounding sphere with a 5 % margin.
  std::optional<double> baseline;  ///< Plane/cuboid grid spacing; default: radius / grid size.
  std::optional<double> height;    ///< Cylinder height; default: radius.
  Vec3d rotationDeg = Vec3d::Zero();  ///< Rig pose: XYZ Euler rotation (degrees) about the centre.
  double scale = 1.0;                 ///< Rig pose: uniform scale about the centre.
  CameraModel camera = CameraModel::Pinhole;
  int width = 256, height_px = 256;
  int holdout = 0;               ///< Extra test cameras between training cameras.
  uint64_t seed = 0;
  double jitterDeg = 2.0;        ///< Random rig: look-direction jitter.

  void Validate() const;  ///< Throws smoe::Error naming the field and value.
};

/// Creates the rig's cameras as a data set: frames "images/NNNN.png" with depth and object-ID
/// paths, training frames first, then holdout frames in the test split (val = test).
/// sceneBounds frames the defaults (radius, centre, fov) when given.
Dataset MakeRig(const RigParams& params, const std::optional<Bounds3f>& sceneBounds = std::nullopt);

/// Camera poses only (no strings): the fast path measured by bench/ (1,000,000 poses).
std::vector<Mat4d> RigPoses(const RigParams& params, const std::optional<Bounds3f>& sceneBounds, bool holdout);

/// Icosphere vertices on the unit sphere at a subdivision level (12, 42, 162, 642, ...).
std::vector<Vec3d> IcosphereVertices(int level);
/// n points of a spherical Fibonacci lattice on the unit sphere, rotated by `twist` radians.
std::vector<Vec3d> FibonacciSphere(int n, double twist = 0.0);

}  // namespace smoe
