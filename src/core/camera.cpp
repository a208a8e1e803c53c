// Camera models of PIPELINE.md "Data sets": pinhole, OPENCV (pinhole with Brown-Conrady radial
// and tangential distortion, Brown 1966 "Decentering distortion of lenses", as OpenCV's calib3d
// defines it), OPENCV_FISHEYE (equidistant with k1..k4,
// Kannala & Brandt 2006 "A generic camera model and calibration method for conventional,
// wide-angle, and fish-eye lenses", eq. 6 as used by OpenCV's fisheye module) and equisolid
// (r = 2 f sin(theta/2)). Ray generation and projection are exact inverses: the distortion
// polynomial is inverted by Newton's method to machine precision.
#include "smoe/core/camera.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "smoe/core/error.h"

namespace smoe {
namespace {

// Field of view used when a fisheye camera declares none: a hemisphere.
double HalfFov(const Camera& cam) { return cam.fisheyeFov > 0 ? 0.5 * cam.fisheyeFov : 0.5 * kPi; }

// theta_d(theta) of the equidistant model and its derivative.
double DistortTheta(const Camera& cam, double t, double* derivative = nullptr) {
  const double t2 = t * t;
  const auto& k = cam.k;
  const double poly = 1 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])));
  if (derivative)
    *derivative = 1 + t2 * (3 * k[0] + t2 * (5 * k[1] + t2 * (7 * k[2] + t2 * 9 * k[3])));
  return t * poly;
}

// Image radius (in units of the focal length) of a ray at angle theta from the optical axis.
double RadiusOfTheta(const Camera& cam, double theta) {
  return cam.model == CameraModel::Equisolid ? 2.0 * std::sin(0.5 * theta) : DistortTheta(cam, theta);
}

// Inverse of RadiusOfTheta on [0, half fov]; nullopt beyond the image circle.
std::optional<double> ThetaOfRadius(const Camera& cam, double r) {
  const double maxTheta = HalfFov(cam);
  if (cam.model == CameraModel::Equisolid) {
    if (r > 2.0 * std::sin(0.5 * maxTheta) * (1 + 1e-12)) return std::nullopt;
    return 2.0 * std::asin(std::min(1.0, 0.5 * r));
  }
  if (r > DistortTheta(cam, maxTheta) * (1 + 1e-12)) return std::nullopt;
  // Newton from the undistorted guess; theta_d is monotonic on [0, maxTheta] (Validate).
  double t = std::min(r, maxTheta);
  for (int i = 0; i < 50; ++i) {
    double d;
    const double f = DistortTheta(cam, t, &d) - r;
    if (d <= 0) return std::nullopt;
    const double step = f / d;
    t = std::clamp(t - step, 0.0, maxTheta);
    if (std::abs(step) < 1e-15) break;
  }
  return t;
}

// OpenCv: the distorted normalised point of (x, y) (OpenCV axes) and, when asked, its Jacobian.
Vec2d DistortOpenCv(const Camera& cam, double x, double y, Eigen::Matrix2d* jacobian = nullptr) {
  const auto& k = cam.k;
  const double p1 = cam.p[0], p2 = cam.p[1];
  const double r2 = x * x + y * y;
  const double radial = 1 + r2 * (k[0] + r2 * (k[1] + r2 * k[2]));
  if (jacobian) {
    const double dRadial = k[0] + r2 * (2 * k[1] + r2 * 3 * k[2]);  // d radial / d r2
    (*jacobian)(0, 0) = radial + 2 * x * x * dRadial + 2 * p1 * y + 6 * p2 * x;
    (*jacobian)(0, 1) = 2 * x * y * dRadial + 2 * p1 * x + 2 * p2 * y;
    (*jacobian)(1, 0) = 2 * x * y * dRadial + 2 * p1 * x + 2 * p2 * y;
    (*jacobian)(1, 1) = radial + 2 * y * y * dRadial + 6 * p1 * y + 2 * p2 * x;
  }
  return Vec2d(x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x), y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y);
}

// Inverse of DistortOpenCv by Newton's method from the distorted point; nullopt when it does
// not converge (outside the region where the distortion is invertible).
std::optional<Vec2d> UndistortOpenCv(const Camera& cam, const Vec2d& distorted) {
  Vec2d u = distorted;
  for (int i = 0; i < 50; ++i) {
    Eigen::Matrix2d j;
    const Vec2d f = DistortOpenCv(cam, u.x(), u.y(), &j) - distorted;
    const double det = j.determinant();
    if (!(det > 1e-12)) return std::nullopt;
    const Vec2d step = j.inverse() * f;
    u -= step;
    if (!u.allFinite()) return std::nullopt;
    if (step.norm() < 1e-15 * (1 + u.norm())) return u;
  }
  // Converged to rounding (steps of a few ulps) or not at all: accept only a tiny residual.
  if ((DistortOpenCv(cam, u.x(), u.y()) - distorted).norm() < 1e-12 * (1 + distorted.norm())) return u;
  return std::nullopt;
}

}  // namespace

std::string CameraModelName(CameraModel m) {
  switch (m) {
    case CameraModel::Pinhole: return "PINHOLE";
    case CameraModel::OpenCv: return "OPENCV";
    case CameraModel::Equidistant: return "OPENCV_FISHEYE";
    case CameraModel::Equisolid: return "FISHEYE_EQUISOLID";
  }
  return "?";
}

CameraModel ParseCameraModel(const std::string& name) {
  if (name == "PINHOLE" || name == "OPENCV" || name == "pinhole") return CameraModel::Pinhole;
  if (name == "OPENCV_FISHEYE" || name == "equidistant") return CameraModel::Equidistant;
  if (name == "FISHEYE_EQUISOLID" || name == "equisolid") return CameraModel::Equisolid;
  throw Error("unknown camera model '{}' (expected PINHOLE, OPENCV, OPENCV_FISHEYE or FISHEYE_EQUISOLID)", name);
}

void Camera::Validate(const std::string& what) const {
  if (width <= 0 || height <= 0) throw Error("{}: image size {}x{} must be positive", what, width, height);
  // 2^28 pixels (16384 x 16384): larger images are not decoded into memory (3 floats a pixel).
  if (int64_t(width) * int64_t(height) > (int64_t(1) << 28))
    throw Error("{}: image size {}x{} exceeds 2^28 pixels (16384 x 16384)", what, width, height);
  if (!(std::isfinite(fx) && std::isfinite(fy) && fx > 0 && fy > 0))
    throw Error("{}: focal lengths fl_x={} fl_y={} must be positive and finite", what, fx, fy);
  // A focal length below a millionth of the image size sees everything in one pixel's width:
  // no ray of a pixel centre would meet anything (the cause of "0 samples" with fl_x = 1e-300).
  if (std::min(fx, fy) < 1e-6 * std::max(width, height))
    throw Error("{}: focal lengths fl_x={} fl_y={} are implausibly small for {}x{} pixels", what, fx, fy, width, height);
  if (!(std::isfinite(cx) && std::isfinite(cy))) throw Error("{}: principal point ({}, {}) is not finite", what, cx, cy);
  for (double v : k)
    if (!std::isfinite(v)) throw Error("{}: distortion coefficient is not finite", what);
  for (double v : p)
    if (!std::isfinite(v)) throw Error("{}: distortion coefficient is not finite", what);
  if (model != CameraModel::OpenCv && (p[0] != 0 || p[1] != 0))
    throw Error("{}: tangential distortion p1, p2 belongs to the OPENCV model only", what);
  if (model == CameraModel::OpenCv) {
    // Rays and projections must be exact inverses over the whole image: every pixel of a 17 x 17
    // grid over it (corners included) must undistort and distort back to itself.
    if (k[3] != 0) throw Error("{}: OPENCV has radial k1 k2 k3 only; k4 = {} is not part of it", what, k[3]);
    for (int j = 0; j <= 16; ++j)
      for (int i = 0; i <= 16; ++i) {
        const Vec2d px(width * i / 16.0, height * j / 16.0);
        const auto d = CameraDirection(*this, px);
        const auto back = d ? ProjectDirection(*this, *d) : std::nullopt;
        if (!back || (*back - px).norm() > 1e-6)
          throw Error("{}: OPENCV distortion (k1 {} k2 {} k3 {} p1 {} p2 {}) cannot be inverted at pixel ({}, {})", what, k[0],
                      k[1], k[2], p[0], p[1], px.x(), px.y());
      }
  }
  if (IsFisheye(model)) {
    if (!(fisheyeFov >= 0 && fisheyeFov <= 2 * kPi))
      throw Error("{}: fisheye_fov {} rad must be in (0, 2 pi]", what, fisheyeFov);
    if (model == CameraModel::Equisolid && HalfFov(*this) > kPi + 1e-12)
      throw Error("{}: equisolid fisheye_fov {} rad exceeds 2 pi", what, fisheyeFov);
    if (model == CameraModel::Equidistant) {
      // The distortion polynomial must be invertible over the field of view.
      const int n = 256;
      for (int i = 0; i <= n; ++i) {
        double d;
        DistortTheta(*this, HalfFov(*this) * i / n, &d);
        if (d <= 0) throw Error("{}: distortion k1..k4 is not monotonic within fisheye_fov", what);
      }
    }
  }
  if (!worldFromCamera.allFinite()) throw Error("{}: transform_matrix is not finite", what);
  const Mat3d r = worldFromCamera.topLeftCorner<3, 3>();
  if (std::abs(r.determinant()) < 1e-12) throw Error("{}: transform_matrix is not invertible", what);
  if ((r.transpose() * r - Mat3d::Identity()).norm() > 1e-6 || r.determinant() < 0)
    throw Error("{}: transform_matrix rotation is not orthonormal and right-handed", what);
  if (std::abs(worldFromCamera(3, 3) - 1) > 1e-9 || worldFromCamera.row(3).head<3>().norm() > 1e-9)
    throw Error("{}: transform_matrix last row must be 0 0 0 1", what);
}

std::optional<Vec3d> CameraDirection(const Camera& cam, const Vec2d& pixel) {
  const double mx = (pixel.x() - cam.cx) / cam.fx;
  const double my = -(pixel.y() - cam.cy) / cam.fy;  // image y grows down, camera +Y is up
  if (cam.model == CameraModel::Pinhole) return Vec3d(mx, my, -1.0).normalized();
  if (cam.model == CameraModel::OpenCv) {
    // OpenCV's normalised point is (mx, -my) (its y grows downwards).
    const auto u = UndistortOpenCv(cam, Vec2d(mx, -my));
    if (!u) return std::nullopt;
    return Vec3d(u->x(), -u->y(), -1.0).normalized();
  }
  const double r = std::hypot(mx, my);
  if (r == 0) return Vec3d(0, 0, -1);
  const auto theta = ThetaOfRadius(cam, r);
  if (!theta) return std::nullopt;
  const double s = std::sin(*theta) / r;
  return Vec3d(mx * s, my * s, -std::cos(*theta));
}

std::optional<Ray> GenerateRay(const Camera& cam, const Vec2d& pixel) {
  const auto d = CameraDirection(cam, pixel);
  if (!d) return std::nullopt;
  return Ray{cam.Center(), TransformVector(cam.worldFromCamera, *d).normalized()};
}

// Cloned for AVX-512 and AVX2 (4 or 8 doubles per instruction, against SSE2's 2): preprocessing
// calls it for every pixel that can hit. The clones compute the same bits: camera.cpp is built
// with -ffp-contract=off (CMakeLists.txt), so no clone fuses a multiply and an add.
__attribute__((target_clones("avx512f", "avx2", "default")))
void GenerateRowDirections(const Camera& cam, int y, int x0, int x1, Vec3d* dirs, bool* inside) {
  if (cam.model != CameraModel::Pinhole) {
    for (int x = x0; x < x1; ++x) {
      const auto ray = GenerateRay(cam, Vec2d(x + 0.5, y + 0.5));
      inside[x - x0] = ray.has_value();
      dirs[x - x0] = ray ? ray->direction : Vec3d::Zero();
    }
    return;
  }
  // Pinhole: the camera-space direction (mx, my, -1) is affine in x, so the world direction
  // R (mx, my, -1) is base + x step before normalisation (CameraDirection's normalisation only
  // rescales it).
  const Mat3d r = cam.worldFromCamera.topLeftCorner<3, 3>();
  const double my = -(y + 0.5 - cam.cy) / cam.fy;
  const Vec3d base = r.col(1) * my - r.col(2);
  const Vec3d step = r.col(0) / cam.fx;
  const Vec3d start = base + r.col(0) * ((0.5 - cam.cx) / cam.fx);
  // In chunks of structure-of-arrays, so that the normalisation vectorises.
  constexpr int kChunk = 64;
  double dx[kChunk], dy[kChunk], dz[kChunk];
  for (int c0 = x0; c0 < x1; c0 += kChunk) {
    const int m = std::min(kChunk, x1 - c0);
    for (int i = 0; i < m; ++i) {
      const double x = double(c0 + i);
      dx[i] = start.x() + step.x() * x, dy[i] = start.y() + step.y() * x, dz[i] = start.z() + step.z() * x;
    }
    for (int i = 0; i < m; ++i) {
      const double inv = 1.0 / std::sqrt(dx[i] * dx[i] + dy[i] * dy[i] + dz[i] * dz[i]);
      dx[i] *= inv, dy[i] *= inv, dz[i] *= inv;
    }
    for (int i = 0; i < m; ++i) dirs[c0 - x0 + i] = Vec3d(dx[i], dy[i], dz[i]), inside[c0 - x0 + i] = true;
  }
}

std::optional<Vec2d> ProjectDirection(const Camera& cam, const Vec3d& dir) {
  if (cam.model == CameraModel::Pinhole) {
    if (!(dir.z() < 0)) return std::nullopt;
    return Vec2d(cam.cx + cam.fx * dir.x() / -dir.z(), cam.cy - cam.fy * dir.y() / -dir.z());
  }
  if (cam.model == CameraModel::OpenCv) {
    if (!(dir.z() < 0)) return std::nullopt;
    const Vec2d d = DistortOpenCv(cam, dir.x() / -dir.z(), -dir.y() / -dir.z());
    return Vec2d(cam.cx + cam.fx * d.x(), cam.cy + cam.fy * d.y());
  }
  const double rho = std::hypot(dir.x(), dir.y());
  const double theta = std::atan2(rho, -dir.z());
  if (!(theta <= HalfFov(cam) * (1 + 1e-12))) return std::nullopt;
  if (rho == 0) return Vec2d(cam.cx, cam.cy);
  const double r = RadiusOfTheta(cam, theta);
  return Vec2d(cam.cx + cam.fx * r * dir.x() / rho, cam.cy - cam.fy * r * dir.y() / rho);
}

std::optional<Vec2d> Project(const Camera& cam, const Vec3d& world) {
  const Mat3d r = cam.worldFromCamera.topLeftCorner<3, 3>();
  const Vec3d local = r.transpose() * (world - cam.Center());
  return ProjectDirection(cam, local);
}

double DepthToDistance(const Camera& cam, const Vec2d& pixel, double depth, bool planar) {
  if (!planar) return depth;
  const auto d = CameraDirection(cam, pixel);
  if (!d || !(d->z() < 0)) return 0;
  return depth / -d->z();
}

Mat4d LookAt(const Vec3d& eye, const Vec3d& target, const Vec3d& up) {
  Vec3d forward = target - eye;
  if (forward.norm() == 0) forward = Vec3d(0, 0, -1);
  forward.normalize();
  Vec3d right = forward.cross(up);
  if (right.norm() < 1e-9 * std::max(1.0, up.norm())) {
    // Up parallel to the view direction: any perpendicular up will do; pick a stable one.
    right = forward.cross(std::abs(forward.z()) < 0.9 ? Vec3d(0, 0, 1) : Vec3d(1, 0, 0));
  }
  right.normalize();
  const Vec3d trueUp = right.cross(forward);
  Mat4d m = Mat4d::Identity();
  m.block<3, 1>(0, 0) = right;
  m.block<3, 1>(0, 1) = trueUp;
  m.block<3, 1>(0, 2) = -forward;
  m.block<3, 1>(0, 3) = eye;
  return m;
}

Camera LookAtCamera(const Vec3d& eye, const Vec3d& target, const Vec3d& up, double fovY, int width, int height) {
  Camera c;
  c.width = width;
  c.height = height;
  c.fy = 0.5 * height / std::tan(0.5 * fovY);
  c.fx = c.fy;
  c.cx = 0.5 * width;
  c.cy = 0.5 * height;
  c.worldFromCamera = LookAt(eye, target, up);
  return c;
}

Camera Rescaled(const Camera& cam, int width, int height) {
  Camera c = cam;
  const double sx = double(width) / cam.width, sy = double(height) / cam.height;
  c.width = width;
  c.height = height;
  c.fx *= sx;
  c.cx *= sx;
  c.fy *= sy;
  c.cy *= sy;
  return c;
}

}  // namespace smoe
