#pragma once
/// Capture rigs (PIPELINE.md "Rig flags"): the planar, cuboid, cylinder and sphere rigs of the
/// 2020 thesis and the IDLab Blender add-on, plus random and orbit rigs. A rig is a Dataset
/// without images (RIG.json).
///
/// Geometry, in rig-local coordinates (world = centre + scale * R * local, R = Rz Ry Rx, the
/// "XYZ" Euler order of Blender; camera orientations get R only, so poses stay rigid):
/// - plane: an nx x ny grid of parallel cameras in the plane z = radius, spacing baseline, rows
///   from +Y (top) to -Y, columns from -X to +X. Outward (the default, as for every rig) looks
///   along +Z, away from the centre; --inward looks along -Z, at the scene around the centre.
/// - cuboid: the plane grid on each face of a cube of half-size radius, faces in the order
///   +X, -X, +Y, -Y, +Z, -Z; cameras along the face normal (outward) or against it (inward).
/// - cylinder: rings x perRing cameras on a +Y cylinder (rings from top to bottom, ring
///   cameras from +Z turning towards +X), looking horizontally away from / towards the axis.
/// - sphere: icosphere vertices (subdiv) or a spherical Fibonacci lattice (count) at radius,
///   looking along / against the radial direction.
/// - random: count cameras uniform in the volume of the shell radius x [shellInner, shellOuter],
///   each looking at the centre with a direction jitter uniform in a cone of jitterDeg; always
///   inward (the inward flag is ignored).
/// - orbit: count cameras on a circle at elevationDeg above the rig's XZ plane, ordered like the
///   cylinder's ring, looking at the centre; always inward.
/// Camera up is the rig's +Y; cameras looking (almost) straight up use +Z and straight down -Z,
/// so image right stays +X.
/// Holdout cameras (test split) lie between training cameras: grid-cell centres (plane, cuboid,
/// cylinder; holdout <= number of cells, spread evenly over the cells in order), a Fibonacci
/// lattice of holdout points twisted by half the golden angle (sphere), new draws from another
/// seed stream (random), arc midpoints between consecutive cameras (orbit; holdout <= count).
/// Intrinsics: pinhole fy = fx = (h/2) / tan(fov/2), cx = w/2, cy = h/2; fisheye fovDeg is the
/// image circle's full field of view (default 180), fitted to the smaller image side
/// (equidistant r = fx theta, equisolid r = 2 fx sin(theta/2)).
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "smoe/core/camera.h"
#include "smoe/io/dataset.h"

namespace smoe {

enum class RigType { Plane, Cuboid, Cylinder, Sphere, Random, Orbit };
/// "plane", "cuboid", "cylinder", "sphere", "random", "orbit".
std::string RigTypeName(RigType t);
RigType ParseRigType(const std::string& name);  ///< Throws smoe::Error listing the valid names.

/// Most cameras a rig may have (training + holdout).
constexpr int64_t kMaxRigCameras = 10000000;

struct RigParams {
  RigType type = RigType::Sphere;
  int count = 0;                 ///< Sphere (Fibonacci lattice when > 0), random (100), orbit (120); 0 = rig default.
  int gridX = 0, gridY = 0;      ///< Plane (5 x 5) / cuboid faces (3 x 3); 0 = default.
  int rings = 0, perRing = 0;    ///< Cylinder (3 rings of 12); 0 = default.
  int subdiv = -1;               ///< Sphere icosphere level (12/42/162/642 vertices for 0..3); -1 = default (1).
  bool inward = false;           ///< Cameras look at the rig centre ("inverted" in the add-on).
  std::optional<double> radius;  ///< Default: 2.5 x scene bounding-sphere radius, else 1.
  std::optional<Vec3d> center;   ///< Default: scene bounding-box centre, else 0.
  std::optional<double> fovDeg;  ///< Pinhole vertical fov; default: inward cameras frame the scene's bounding
                                 ///< sphere (without a scene: a sphere of radius / 2.5) from the nearest camera
                                 ///< distance with a 5 % margin, 2 asin(1.05 r_s / d) clamped to [1, 120];
                                 ///< outward 60. Fisheye: image-circle fov, default 180.
  std::optional<double> baseline;  ///< Plane grid spacing, default radius / max(nx, ny); cuboid default
                                   ///< 2 radius / max(nx, ny) (the grid cells tile the face).
  std::optional<double> height;    ///< Cylinder height; default: radius.
  Vec3d rotationDeg = Vec3d::Zero();  ///< Rig pose: XYZ Euler rotation (degrees) about the centre.
  double scale = 1.0;                 ///< Rig pose: uniform scale about the centre (positions only).
  CameraModel camera = CameraModel::Pinhole;
  int width = 256, height_px = 256;
  int holdout = 0;               ///< Extra test cameras between training cameras.
  uint64_t seed = 0;             ///< Random rig.
  double jitterDeg = 2.0;        ///< Random rig: look-direction jitter (cone half-angle, [0, 90]).
  double shellInner = 0.8, shellOuter = 1.2;  ///< Random rig: shell radii as fractions of radius.
  double elevationDeg = 0.0;     ///< Orbit: elevation of the circle seen from the centre, (-90, 90).

  /// Throws smoe::Error naming the field, its flag and value; also checks flags that the rig
  /// type does not use, camera counts (<= kMaxRigCameras) and holdout <= available cells.
  void Validate() const;
};

/// Creates the rig's cameras as a data set: frames "images/NNNN.png" (4 digits or more) with
/// depth "depth/NNNN.exr" and object-ID "ids/NNNN.png" paths (relative, root left empty),
/// training frames first, then holdout frames in the test split (val = test); depth type planar
/// for pinhole and euclidean for fisheye, depth unit 1; `rig` holds the resolved parameters.
/// sceneBounds frames the defaults (radius, centre, fov) when given. Validates params.
Dataset MakeRig(const RigParams& params, const std::optional<Bounds3f>& sceneBounds = std::nullopt);

/// Camera-to-world poses only (no strings): the training cameras (holdout = false) or the
/// params.holdout holdout cameras (holdout = true), in MakeRig's order. Identical for any
/// thread count. Validates params. The fast path measured by bench/ (1,000,000 poses).
std::vector<Mat4d> RigPoses(const RigParams& params, const std::optional<Bounds3f>& sceneBounds, bool holdout);

/// The rig pose's rotation R = Rz(rz) Ry(ry) Rx(rx) (Blender's XYZ Euler order), degrees.
Mat3d EulerXYZ(const Vec3d& rotationDeg);

/// Icosphere vertices on the unit sphere at a subdivision level (12, 42, 162, 642, ... =
/// 10 * 4^level + 2): the 12 icosahedron vertices first, then edge midpoints in creation order.
std::vector<Vec3d> IcosphereVertices(int level);
/// n points of a spherical Fibonacci lattice on the unit sphere, rotated by `twist` radians
/// about +Y: y_i = 1 - (2i + 1) / n, azimuth i * golden angle + twist.
std::vector<Vec3d> FibonacciSphere(int n, double twist = 0.0);

}  // namespace smoe
