// Embree 3 ray casting of a smoe::Scene (the only file that includes Embree).
// In: a Scene (world-space triangle meshes). Out: closest hits with the hit point, geometric and
// interpolated shading normals, interpolated TEXCOORD_0/1, object, triangle and material; the
// object or surface point nearest to a point (rtcPointQuery, Ericson 2005, "Real-Time Collision
// Detection", 5.1.5 for the closest point on a triangle).
// One RTC_GEOMETRY_TYPE_TRIANGLE per object with triangles; geometry IDs map to object indices
// through a table. Embree reports errors through a device callback, which must not throw through
// Embree's C frames: it records the message and the wrapper throws smoe::Error after the call.
#include "smoe/scene/raycast.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <string>
#include <utility>

#include "smoe/core/error.h"

namespace smoe {

namespace {

// Errors reported by Embree's device callback, kept until the wrapper can throw them.
struct EmbreeErrors {
  std::mutex mutex;
  std::atomic<bool> failed{false};
  std::string message;

  void Record(RTCError code, const char* str) {
    std::lock_guard<std::mutex> lock(mutex);
    if (!failed) message = fmt::format("Embree error {}: {}", int(code), str ? str : "(no message)");
    failed = true;
  }
  /// Throws the recorded Embree error (if any) with the context of the failed call.
  void Check(const char* what) {
    if (!failed) return;
    std::string msg;
    {
      std::lock_guard<std::mutex> lock(mutex);
      msg = message;
      message.clear();
      failed = false;
    }
    throw Error("ray casting: {} failed: {}", what, msg);
  }
};

void OnEmbreeError(void* userPtr, RTCError code, const char* str) {
  static_cast<EmbreeErrors*>(userPtr)->Record(code, str);
}

}  // namespace

struct RayCaster::Impl {
  EmbreeErrors errors;
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<int> objectOfGeometry;  ///< geomID -> object index.
  // Shared buffers, owned here: Embree reads vertex buffers with 16-byte loads, so each vertex
  // buffer has one float of padding beyond its last element (Embree 3 API manual,
  // rtcSetSharedGeometryBuffer).
  std::vector<std::vector<float>> vertexBuffers;
  std::vector<std::vector<uint32_t>> indexBuffers;

  void Check(const char* what) { errors.Check(what); }
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

namespace {

// Barycentric interpolation of a per-vertex attribute with Embree's (u, v): p = (1-u-v) p0 + u p1 + v p2.
template <typename V>
V Interpolate(const std::vector<V>& attr, const uint32_t* tri, float u, float v) {
  return (1.f - u - v) * attr[tri[0]] + u * attr[tri[1]] + v * attr[tri[2]];
}

void InitRay(RTCRay& r, const Vec3d& origin, const Vec3d& dir, float tMin, float tMax) {
  r.org_x = float(origin.x());
  r.org_y = float(origin.y());
  r.org_z = float(origin.z());
  r.dir_x = float(dir.x());
  r.dir_y = float(dir.y());
  r.dir_z = float(dir.z());
  r.tnear = tMin;
  r.tfar = tMax;
  r.time = 0.f;
  r.mask = 0xFFFFFFFFu;
  r.id = 0;
  r.flags = 0;
}

void InitRayHit(RTCRayHit& rh, const Vec3d& origin, const Vec3d& dir, float tMin, float tMax) {
  InitRay(rh.ray, origin, dir, tMin, tMax);
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
}

bool ValidRay(const Ray& ray) { return ray.origin.allFinite() && ray.direction.allFinite(); }

}  // namespace

RayCaster::RayCaster(const Scene& scene) : scene_(scene), impl_(std::make_unique<Impl>()) {
  for (const Object& obj : scene.objects) {
    Bounds3f& b = objectBounds_.emplace_back();
    for (const Vec3f& p : obj.mesh.positions) b.Extend(p);
  }
  Impl& m = *impl_;
  m.device = rtcNewDevice("verbose=0");
  if (!m.device) throw Error("ray casting: cannot create the Embree device (error {})", int(rtcGetDeviceError(nullptr)));
  rtcSetDeviceErrorFunction(m.device, OnEmbreeError, &m.errors);
  m.scene = rtcNewScene(m.device);
  m.Check("rtcNewScene");
  rtcSetSceneFlags(m.scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(m.scene, RTC_BUILD_QUALITY_HIGH);

  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const Object& obj = scene.objects[o];
    const TriangleMesh& mesh = obj.mesh;
    if (mesh.indices.size() % 3 != 0)
      throw Error("ray casting: object '{}' has {} indices, not a multiple of 3", obj.path, mesh.indices.size());
    const size_t nTri = mesh.TriangleCount();
    if (nTri == 0) continue;  // Embree rejects empty geometries; the object is simply invisible.
    const size_t nVert = mesh.positions.size();
    if (nVert > size_t(UINT32_MAX) || nTri > size_t(UINT32_MAX))
      throw Error("ray casting: object '{}' is too large ({} vertices, {} triangles)", obj.path, nVert, nTri);
    auto checkAttr = [&](size_t n, const char* name) {
      if (n != 0 && n != nVert)
        throw Error("ray casting: object '{}' has {} {} for {} vertices", obj.path, n, name, nVert);
    };
    checkAttr(mesh.normals.size(), "normals");
    checkAttr(mesh.uv0.size(), "TEXCOORD_0 values");
    checkAttr(mesh.uv1.size(), "TEXCOORD_1 values");
    if (!mesh.triangleMaterial.empty() && mesh.triangleMaterial.size() != nTri)
      throw Error("ray casting: object '{}' has {} triangle materials for {} triangles", obj.path,
                  mesh.triangleMaterial.size(), nTri);
    for (size_t t = 0; t < mesh.triangleMaterial.size(); ++t) {
      const int mat = mesh.triangleMaterial[t];
      if (mat < -1 || mat >= int(scene.materials.size()))
        throw Error("ray casting: object '{}' triangle {} uses material {} of {}", obj.path, t, mat,
                    scene.materials.size());
    }
    // Out-of-range indices would make Embree read out of bounds: reject them here.
    for (size_t i = 0; i < mesh.indices.size(); ++i)
      if (mesh.indices[i] >= nVert)
        throw Error("ray casting: object '{}' triangle {} uses vertex {} of {}", obj.path, i / 3, mesh.indices[i], nVert);

    std::vector<float> vb(3 * nVert + 1, 0.f);
    for (size_t v = 0; v < nVert; ++v)
      for (int c = 0; c < 3; ++c) vb[3 * v + c] = mesh.positions[v][c];
    std::vector<uint32_t> ib(mesh.indices.begin(), mesh.indices.end());

    RTCGeometry geom = rtcNewGeometry(m.device, RTC_GEOMETRY_TYPE_TRIANGLE);
    m.Check("rtcNewGeometry");
    rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, vb.data(), 0, 3 * sizeof(float), nVert);
    rtcSetSharedGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, ib.data(), 0, 3 * sizeof(uint32_t), nTri);
    rtcCommitGeometry(geom);
    const unsigned geomId = rtcAttachGeometry(m.scene, geom);
    rtcReleaseGeometry(geom);  // The scene holds its own reference.
    if (m.errors.failed) m.Check(fmt::format("adding object '{}'", obj.path).c_str());
    if (geomId != m.objectOfGeometry.size()) throw Error("ray casting: unexpected Embree geometry ID {}", geomId);
    m.objectOfGeometry.push_back(int(o));
    // Moving a std::vector keeps its heap buffer, so the pointers given to Embree stay valid.
    m.vertexBuffers.push_back(std::move(vb));
    m.indexBuffers.push_back(std::move(ib));
  }
  rtcCommitScene(m.scene);
  m.Check("rtcCommitScene (BVH build)");
}

RayCaster::~RayCaster() = default;

namespace {

// The geometric normal (Embree's Ng, else the triangle's cross product, else -dir) and the
// interpolated vertex normal of a hit, both unit; the geometric one faces against the ray and
// the shading one is flipped to its side.
void HitNormals(const TriangleMesh& mesh, const uint32_t* tri, const RTCRayHit& rh, const Vec3f& dir, Vec3f& geometric,
                Vec3f& shading) {
  Vec3f ng(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
  if (!(ng.squaredNorm() > 0.f) || !ng.allFinite()) {
    const Vec3f& p0 = mesh.positions[tri[0]];
    ng = (mesh.positions[tri[1]] - p0).cross(mesh.positions[tri[2]] - p0);
  }
  if (!(ng.squaredNorm() > 0.f) || !ng.allFinite()) ng = -dir;
  ng.normalize();
  if (ng.dot(dir) > 0.f) ng = -ng;
  geometric = ng;
  Vec3f ns = ng;
  if (!mesh.normals.empty()) {
    const Vec3f n = Interpolate(mesh.normals, tri, rh.hit.u, rh.hit.v);
    if (n.allFinite() && n.squaredNorm() > 1e-20f) ns = n.normalized();
  }
  if (ns.dot(ng) < 0.f) ns = -ns;
  shading = ns;
}

// Fills a Hit from Embree's closest-hit record. Returns nullopt for records that cannot be
// turned into a valid hit (e.g. a numerically degenerate triangle).
std::optional<Hit> MakeHit(const Scene& scene, const std::vector<int>& objectOfGeometry, const Ray& ray,
                           const RTCRayHit& rh) {
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID || rh.hit.geomID >= objectOfGeometry.size()) return std::nullopt;
  const int objectId = objectOfGeometry[rh.hit.geomID];
  const TriangleMesh& mesh = scene.objects[size_t(objectId)].mesh;
  if (size_t(rh.hit.primID) >= mesh.TriangleCount()) return std::nullopt;
  const uint32_t* tri = &mesh.indices[size_t(rh.hit.primID) * 3];
  Hit h;
  h.distance = rh.ray.tfar;
  h.position = (ray.origin + double(rh.ray.tfar) * ray.direction).cast<float>();
  const float u = rh.hit.u, v = rh.hit.v;
  h.barycentric = Vec2f(u, v);
  h.objectId = objectId;
  h.triangle = int(rh.hit.primID);
  h.material = mesh.triangleMaterial.empty() ? -1 : mesh.triangleMaterial[size_t(h.triangle)];

  HitNormals(mesh, tri, rh, ray.direction.cast<float>(), h.geometricNormal, h.shadingNormal);
  if (!mesh.uv0.empty()) h.uv = Interpolate(mesh.uv0, tri, u, v);
  if (!mesh.uv1.empty()) h.uv1 = Interpolate(mesh.uv1, tri, u, v);
  return h;
}

}  // namespace

std::optional<Hit> RayCaster::Intersect(const Ray& ray, float tMin, float tMax) const {
  if (!ValidRay(ray) || !(tMax > tMin)) return std::nullopt;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  InitRayHit(rh, ray.origin, ray.direction, std::max(0.f, tMin), tMax);
  rtcIntersect1(impl_->scene, &ctx, &rh);
  impl_->Check("rtcIntersect1");
  return MakeHit(scene_, impl_->objectOfGeometry, ray, rh);
}

void RayCaster::IntersectCoherent(const std::vector<Ray>& rays, std::vector<std::optional<Hit>>& hits) const {
  hits.assign(rays.size(), std::nullopt);
  // Streams of a bounded size keep the RTCRayHit scratch small and on the stack's neighbour.
  constexpr size_t kStream = 256;
  std::vector<RTCRayHit> batch;
  batch.reserve(std::min(rays.size(), kStream));
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  for (size_t begin = 0; begin < rays.size(); begin += kStream) {
    const size_t end = std::min(rays.size(), begin + kStream);
    batch.resize(end - begin);
    for (size_t i = begin; i < end; ++i) {
      RTCRayHit& rh = batch[i - begin];
      if (ValidRay(rays[i])) {
        InitRayHit(rh, rays[i].origin, rays[i].direction, 0.f, 1e30f);
      } else {
        // An empty interval (tfar < tnear) makes Embree skip the ray.
        InitRayHit(rh, Vec3d::Zero(), Vec3d(0, 0, 1), 0.f, -1.f);
      }
    }
    rtcIntersect1M(impl_->scene, &ctx, batch.data(), unsigned(batch.size()), sizeof(RTCRayHit));
    impl_->Check("rtcIntersect1M");
    for (size_t i = begin; i < end; ++i)
      if (ValidRay(rays[i])) hits[i] = MakeHit(scene_, impl_->objectOfGeometry, rays[i], batch[i - begin]);
  }
}

void RayCaster::IntersectFromOrigin(const Vec3d& origin, const Vec3d* directions, size_t n, float* distance,
                                    int* objectId, Vec3f* shadingNormal) const {
  constexpr size_t kStream = 256;
  RTCRayHit batch[kStream];
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  const bool originOk = origin.allFinite();
  const std::vector<int>& objectOfGeometry = impl_->objectOfGeometry;
  for (size_t begin = 0; begin < n; begin += kStream) {
    const size_t m = std::min(n - begin, kStream);
    for (size_t i = 0; i < m; ++i) {
      const Vec3d& d = directions[begin + i];
      if (originOk && d.allFinite()) InitRayHit(batch[i], origin, d, 0.f, 1e30f);
      else InitRayHit(batch[i], Vec3d::Zero(), Vec3d(0, 0, 1), 0.f, -1.f);  // skipped by Embree
    }
    rtcIntersect1M(impl_->scene, &ctx, batch, unsigned(m), sizeof(RTCRayHit));
    impl_->Check("rtcIntersect1M");
    for (size_t i = 0; i < m; ++i) {
      const RTCRayHit& rh = batch[i];
      const bool hit = rh.hit.geomID != RTC_INVALID_GEOMETRY_ID && rh.hit.geomID < objectOfGeometry.size() &&
                       rh.ray.tfar >= 0.f && rh.ray.tfar < 1e30f;
      objectId[begin + i] = hit ? objectOfGeometry[rh.hit.geomID] : -1;
      distance[begin + i] = hit ? rh.ray.tfar : 0.f;
      if (!shadingNormal) continue;
      Vec3f& ns = shadingNormal[begin + i];
      ns = Vec3f::Zero();
      if (!hit) continue;
      const TriangleMesh& mesh = scene_.objects[size_t(objectId[begin + i])].mesh;
      if (size_t(rh.hit.primID) >= mesh.TriangleCount()) continue;
      Vec3f ng;
      HitNormals(mesh, &mesh.indices[size_t(rh.hit.primID) * 3], rh, directions[begin + i].cast<float>(), ng, ns);
    }
  }
}

bool RayCaster::Occluded(const Vec3d& origin, const Vec3d& direction, float tMin, float tMax) const {
  if (!origin.allFinite() || !direction.allFinite() || !(tMax > tMin)) return false;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay r;
  InitRay(r, origin, direction, std::max(0.f, tMin), tMax);
  rtcOccluded1(impl_->scene, &ctx, &r);
  impl_->Check("rtcOccluded1");
  // Embree sets tfar to -inf when the ray is occluded.
  return r.tfar < 0.f && std::isinf(r.tfar);
}

namespace {

// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection, 2005, sec. 5.1.5:
// Voronoi regions of the vertices, edges and face).
Vec3f ClosestPointOnTriangle(const Vec3f& p, const Vec3f& a, const Vec3f& b, const Vec3f& c) {
  const Vec3f ab = b - a, ac = c - a, ap = p - a;
  const float d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vec3f bp = p - b;
  const float d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + (d1 / (d1 - d3)) * ab;
  const Vec3f cp = p - c;
  const float d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + (d2 / (d2 - d6)) * ac;
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  const float denom = va + vb + vc;
  if (!(std::abs(denom) > 0)) return a;  // degenerate triangle
  const float v = vb / denom, w = vc / denom;
  return a + ab * v + ac * w;
}

struct NearestQuery {
  const Scene* scene;
  const std::vector<int>* objectOfGeometry;
  Vec3f p;
  float best;
  int object = -1;
};

bool NearestCallback(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<NearestQuery*>(args->userPtr);
  const int object = (*q->objectOfGeometry)[args->geomID];
  const TriangleMesh& m = q->scene->objects[size_t(object)].mesh;
  const uint32_t* tri = &m.indices[3 * size_t(args->primID)];
  const float d = (ClosestPointOnTriangle(q->p, m.positions[tri[0]], m.positions[tri[1]], m.positions[tri[2]]) - q->p).norm();
  if (d < q->best || (d == q->best && object < q->object)) {
    q->best = d;
    q->object = object;
    args->query->radius = d;  // shrink the search ball
    return true;
  }
  return false;
}

}  // namespace

std::optional<int> RayCaster::NearestObject(const Vec3f& p, float maxDistance) const {
  if (!p.allFinite() || !(maxDistance >= 0)) return std::nullopt;
  NearestQuery q{&scene_, &impl_->objectOfGeometry, p, maxDistance};
  RTCPointQuery query;
  query.x = p.x();
  query.y = p.y();
  query.z = p.z();
  query.time = 0.f;
  query.radius = maxDistance;
  RTCPointQueryContext ctx;
  rtcInitPointQueryContext(&ctx);
  rtcPointQuery(impl_->scene, &query, &ctx, NearestCallback, &q);
  impl_->Check("rtcPointQuery");
  if (q.object < 0) return std::nullopt;
  return q.object;
}

namespace {

// The closest point in double for exact distances (ClosestPoint). It differs from the float
// ClosestPointOnTriangle above only for zero-area triangles, answered here with the nearest
// point of their edges; NearestObject keeps the float one, with which reprojection's SAMPLES
// were made.
Vec3d ClosestPointOnSegment(const Vec3d& p, const Vec3d& a, const Vec3d& b) {
  const Vec3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return a + t * ab;
}

Vec3d ClosestPointOnTriangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  const Vec3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const Vec3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double den = d1 - d3;
    return a + (den > 0.0 ? d1 / den : 0.0) * ab;
  }
  const Vec3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double den = d2 - d6;
    return a + (den > 0.0 ? d2 / den : 0.0) * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double den = (d4 - d3) + (d5 - d6);
    return b + (den > 0.0 ? (d4 - d3) / den : 0.0) * (c - b);
  }
  const double sum = va + vb + vc;
  if (!(sum > 0.0)) {
    const Vec3d q0 = ClosestPointOnSegment(p, a, b), q1 = ClosestPointOnSegment(p, b, c),
                q2 = ClosestPointOnSegment(p, c, a);
    const double e0 = (q0 - p).squaredNorm(), e1 = (q1 - p).squaredNorm(), e2 = (q2 - p).squaredNorm();
    return e0 <= e1 && e0 <= e2 ? q0 : (e1 <= e2 ? q1 : q2);
  }
  const double v = vb / sum, w = vc / sum;
  return a + v * ab + w * ac;
}

struct ClosestQuery {
  const Scene* scene;
  const std::vector<int>* objectOfGeometry;
  Vec3d p;
  double magnitude;  // largest |coordinate| of p
  SurfacePoint best;
};

// Embree prunes its BVH with the query point rounded to float and box distances computed in
// float, so the search radius is the exact distance padded far beyond float rounding (1e-5
// relative, against 6e-8 for one rounding) and rounded up: no triangle that is nearer in double
// is ever pruned, at the cost of a few more candidates.
float SearchRadius(double distance, double magnitude) {
  return std::nextafter(float(distance + 1e-5 * (distance + magnitude)), std::numeric_limits<float>::infinity());
}

bool ClosestCallback(RTCPointQueryFunctionArguments* args) {
  auto* q = static_cast<ClosestQuery*>(args->userPtr);
  const int object = (*q->objectOfGeometry)[args->geomID];
  const int triangle = int(args->primID);
  const TriangleMesh& m = q->scene->objects[size_t(object)].mesh;
  const uint32_t* tri = &m.indices[3 * size_t(triangle)];
  const Vec3d c = ClosestPointOnTriangle(q->p, m.positions[tri[0]].cast<double>(), m.positions[tri[1]].cast<double>(),
                                         m.positions[tri[2]].cast<double>());
  const double d2 = (c - q->p).squaredNorm();
  SurfacePoint& b = q->best;
  const bool tie = d2 == b.squaredDistance && std::make_pair(object, triangle) < std::make_pair(b.objectId, b.triangle);
  if (!(d2 < b.squaredDistance) && !tie) return false;
  b = {c, d2, object, triangle};
  args->query->radius = SearchRadius(std::sqrt(d2), q->magnitude);
  return true;
}

}  // namespace

std::optional<SurfacePoint> RayCaster::ClosestPoint(const Vec3d& p) const {
  const Vec3f pf = p.cast<float>();
  if (!pf.allFinite() || impl_->objectOfGeometry.empty()) return std::nullopt;
  ClosestQuery q{&scene_, &impl_->objectOfGeometry, p, p.cwiseAbs().maxCoeff(), {}};
  q.best.squaredDistance = std::numeric_limits<double>::infinity();
  RTCPointQuery query;
  query.x = pf.x();
  query.y = pf.y();
  query.z = pf.z();
  query.time = 0.f;
  query.radius = std::numeric_limits<float>::infinity();
  RTCPointQueryContext ctx;
  rtcInitPointQueryContext(&ctx);
  rtcPointQuery(impl_->scene, &query, &ctx, ClosestCallback, &q);
  impl_->Check("rtcPointQuery");
  if (q.best.objectId < 0) return std::nullopt;
  return q.best;
}

}  // namespace smoe
