#pragma once
/// Camera models of PIPELINE.md as ray generators and projectors, exact inverses of each other.
/// Camera space is OpenGL's: +X right, +Y up, the camera looks down -Z. Pixel (i, j) has its
/// centre at (i + 0.5, j + 0.5); image y grows downwards, so y = cy - fy * Yc / -Zc.
#include <array>
#include <optional>
#include <string>

#include "smoe/core/math.h"

namespace smoe {

enum class CameraModel {
  Pinhole,      ///< PINHOLE / OPENCV with zero distortion.
  /// OPENCV: pinhole with Brown-Conrady distortion (k1 k2 k3 radial, p1 p2 tangential) of the
  /// normalised image point (x, y) = (X/Z, Y/Z) in OpenCV camera axes: x_d = x (1 + k1 r^2 +
  /// k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2), y_d = y (...) + p1 (r^2 + 2 y^2) + 2 p2 x y
  /// (OpenCV calib3d "Camera Calibration"; COLMAP's OPENCV, RADIAL and SIMPLE_RADIAL).
  OpenCv,
  Equidistant,  ///< OPENCV_FISHEYE: r = fl * theta_d, theta_d = theta (1 + k1 t^2 + k2 t^4 + k3 t^6 + k4 t^8).
  Equisolid,    ///< FISHEYE_EQUISOLID: r = 2 fl sin(theta / 2).
};

/// "PINHOLE" / "OPENCV" / "OPENCV_FISHEYE" / "FISHEYE_EQUISOLID".
std::string CameraModelName(CameraModel m);
/// Inverse of CameraModelName, except that "OPENCV" gives Pinhole (a reader that finds non-zero
/// distortion makes it OpenCv). Throws smoe::Error otherwise.
CameraModel ParseCameraModel(const std::string& name);
/// Equidistant and equisolid: an image circle, angles beyond 90 degrees, depth along the ray.
inline bool IsFisheye(CameraModel m) { return m == CameraModel::Equidistant || m == CameraModel::Equisolid; }

struct Ray {
  Vec3d origin;
  Vec3d direction;  ///< Unit length.
};

struct Camera {
  CameraModel model = CameraModel::Pinhole;
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;       ///< Pixels.
  std::array<double, 4> k{{0, 0, 0, 0}};      ///< Equidistant distortion k1..k4; OpenCv radial k1 k2 k3 (k[3] = 0).
  std::array<double, 2> p{{0, 0}};            ///< OpenCv tangential distortion p1 p2.
  double fisheyeFov = 0;                      ///< Full field of view of the image circle (radians); fisheye only.
  Mat4d worldFromCamera = Mat4d::Identity();  ///< Camera-to-world, rigid (orthonormal rotation).

  Vec3d Center() const { return worldFromCamera.topRightCorner<3, 1>(); }
  /// Unit viewing axis in world space (camera -Z).
  Vec3d Forward() const { return -worldFromCamera.block<3, 1>(0, 2).normalized(); }

  /// Throws smoe::Error naming `what` when sizes, focal lengths, fov or the pose are invalid.
  void Validate(const std::string& what) const;
};

/// Unit camera-space direction through image point (x, y) (pixel coordinates, continuous).
/// nullopt outside a fisheye's field of view or where the distortion cannot be inverted.
std::optional<Vec3d> CameraDirection(const Camera& cam, const Vec2d& pixel);
/// World-space ray through image point (x, y); nullopt as for CameraDirection.
std::optional<Ray> GenerateRay(const Camera& cam, const Vec2d& pixel);
/// Unit world directions of the rays through the pixel centres (x + 0.5, y + 0.5) of row y, for
/// x in [x0, x1): dirs[x - x0] and inside[x - x0] (false where a fisheye pixel is outside the
/// field of view; the direction is then zero). The rays of GenerateRay up to rounding (a pinhole
/// row is one affine map per pixel and one normalisation); every ray starts at cam.Center().
/// The cheap path for reprojecting whole views and casting render tiles.
void GenerateRowDirections(const Camera& cam, int y, int x0, int x1, Vec3d* dirs, bool* inside);
/// Image point of a camera-space direction (need not be unit); nullopt behind a pinhole camera
/// or beyond a fisheye's field of view.
std::optional<Vec2d> ProjectDirection(const Camera& cam, const Vec3d& dirCamera);
/// Image point of a world point; nullopt as for ProjectDirection. Does not test image bounds.
std::optional<Vec2d> Project(const Camera& cam, const Vec3d& world);

/// Converts a depth value of the given convention at a pixel into the distance along the ray.
/// planar: depth = -z in camera space; euclidean: depth = distance along the ray.
double DepthToDistance(const Camera& cam, const Vec2d& pixel, double depth, bool planar);

/// A pinhole camera with vertical field of view fovY (radians) looking from eye at target.
Camera LookAtCamera(const Vec3d& eye, const Vec3d& target, const Vec3d& up, double fovY, int width, int height);
/// Camera-to-world rotation+translation for a camera at eye looking at target; up need not be
/// orthogonal to the view direction; a fallback up is chosen when they are parallel.
Mat4d LookAt(const Vec3d& eye, const Vec3d& target, const Vec3d& up);

/// Camera with intrinsics scaled to a new resolution.
Camera Rescaled(const Camera& cam, int width, int height);

}  // namespace smoe
