#pragma once
/// Embree 3 ray casting of a Scene: one triangle geometry per object, geomID -> object ID.
/// src/scene/raycast.cpp is the only file that includes Embree. Embree errors surface as
/// smoe::Error through the device error callback.
#include <memory>
#include <optional>
#include <vector>

#include "smoe/core/camera.h"
#include "smoe/scene/scene.h"

namespace smoe {

struct Hit {
  float distance = 0;         ///< Along the (unit) ray direction.
  Vec3f position;             ///< World space.
  Vec3f geometricNormal;      ///< Unit, facing against the ray.
  Vec3f shadingNormal;        ///< Interpolated vertex normal, unit, flipped to the side of geometricNormal.
  Vec2f uv = Vec2f::Zero();   ///< TEXCOORD_0 interpolated (0 when the mesh has none).
  Vec2f uv1 = Vec2f::Zero();  ///< TEXCOORD_1 interpolated (0 when the mesh has none).
  Vec2f barycentric;          ///< Embree's (u, v) of the triangle.
  int objectId = -1;          ///< Index into Scene::objects.
  int triangle = -1;          ///< Triangle index within the object mesh.
  int material = -1;          ///< Scene material index (-1 = default material).
};

/// The point of a scene's surface nearest to a query point.
struct SurfacePoint {
  Vec3d position;               ///< World space.
  double squaredDistance = 0;   ///< From the query point.
  int objectId = -1;            ///< Index into Scene::objects.
  int triangle = -1;            ///< Triangle index within the object mesh.
};

/// Owns the Embree device and scene. Thread safe for queries after construction.
class RayCaster {
 public:
  /// Keeps a reference to scene: it must outlive the RayCaster.
  explicit RayCaster(const Scene& scene);
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  /// Closest hit along the ray in (tMin, tMax).
  std::optional<Hit> Intersect(const Ray& ray, float tMin = 0.f, float tMax = 1e30f) const;
  /// Coherent primary rays (a tile of a camera): traced as packets/streams with the COHERENT flag.
  /// hits.size() becomes rays.size().
  void IntersectCoherent(const std::vector<Ray>& rays, std::vector<std::optional<Hit>>& hits) const;
  /// Rays from one origin (a camera's row of pixels): only the closest-hit distance along each
  /// unit direction and the object ID (-1 for a miss), and, when shadingNormal is not null, the
  /// hit's shading normal as Hit::shadingNormal gives it (zero for a miss); no texture
  /// coordinates; traced as coherent streams. The cheap query of reprojection and rendering.
  void IntersectFromOrigin(const Vec3d& origin, const Vec3d* directions, size_t n, float* distance, int* objectId,
                           Vec3f* shadingNormal = nullptr) const;
  /// True when anything blocks the segment origin + t dir, t in (tMin, tMax) (rtcOccluded).
  bool Occluded(const Vec3d& origin, const Vec3d& direction, float tMin, float tMax) const;
  /// Object whose surface is closest to p, if within maxDistance (rtcPointQuery); ties go to the
  /// lower object index.
  std::optional<int> NearestObject(const Vec3f& p, float maxDistance) const;
  /// Point of any object's surface nearest to p (nullopt when the scene has no triangles or p is
  /// not finite in float). Embree's rtcPointQuery only searches: distances are exact in double
  /// on the float vertices, so the distance is the minimum over every triangle; ties go to the
  /// lower (object, triangle).
  std::optional<SurfacePoint> ClosestPoint(const Vec3d& p) const;

  const Scene& scene() const { return scene_; }
  /// Bounds of every object's vertices, by object index (empty for an object without vertices).
  const std::vector<Bounds3f>& objectBounds() const { return objectBounds_; }

 private:
  struct Impl;
  const Scene& scene_;
  std::vector<Bounds3f> objectBounds_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace smoe
