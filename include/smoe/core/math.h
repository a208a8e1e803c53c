#pragma once
/// Fixed-size Eigen types used across smoe, and an axis-aligned box.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <limits>

namespace smoe {

using Vec2f = Eigen::Vector2f;
using Vec3f = Eigen::Vector3f;
using Vec4f = Eigen::Vector4f;
using Vec2d = Eigen::Vector2d;
using Vec3d = Eigen::Vector3d;
using Vec4d = Eigen::Vector4d;
using Vec3i = Eigen::Vector3i;
using Mat3f = Eigen::Matrix3f;
using Mat3d = Eigen::Matrix3d;
using Mat4f = Eigen::Matrix4f;
using Mat4d = Eigen::Matrix4d;

constexpr double kPi = 3.14159265358979323846;

/// Axis-aligned bounding box; empty when min > max.
struct Bounds3f {
  Vec3f min = Vec3f::Constant(std::numeric_limits<float>::infinity());
  Vec3f max = Vec3f::Constant(-std::numeric_limits<float>::infinity());

  bool Empty() const { return (min.array() > max.array()).any(); }
  void Extend(const Vec3f& p) { min = min.cwiseMin(p); max = max.cwiseMax(p); }
  void Extend(const Bounds3f& b) { min = min.cwiseMin(b.min); max = max.cwiseMax(b.max); }
  Vec3f Center() const { return 0.5f * (min + max); }
  Vec3f Extent() const { return max - min; }
  float Diagonal() const { return Empty() ? 0.f : (max - min).norm(); }
  bool Contains(const Vec3f& p) const {
    return (p.array() >= min.array()).all() && (p.array() <= max.array()).all();
  }
};

/// Applies a 4x4 affine transform to a point / a direction.
inline Vec3d TransformPoint(const Mat4d& m, const Vec3d& p) { return m.topLeftCorner<3, 3>() * p + m.topRightCorner<3, 1>(); }
inline Vec3d TransformVector(const Mat4d& m, const Vec3d& v) { return m.topLeftCorner<3, 3>() * v; }

}  // namespace smoe
