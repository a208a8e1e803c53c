// Capture rigs: RigParams (+ optional scene bounds) in, camera poses or a rig data set out.
// Replaces the planar, cuboid, cylindrical and spherical set-ups of the IDLab Blender
// light-field add-on (De Pauw 2020, thesis sections 3.2 and 4.3; "inverted" cameras = inward)
// and adds random and orbit rigs. Conventions are documented in include/smoe/capture/rig.h.
// - Sphere: the add-on places cameras on a geodesic polyhedron (thesis 3.2.2), i.e. Blender's
//   icosphere: an icosahedron with poles on the up axis, every edge split at its midpoint and
//   projected onto the sphere per level (10 * 4^L + 2 vertices). Arbitrary counts use the
//   spherical Fibonacci lattice (Gonzalez 2010, "Measurement of areas on a sphere using Fibonacci
//   and latitude-longitude lattices"; Keinert et al. 2015, "Spherical Fibonacci Mapping"):
//   y_i = 1 - (2i + 1) / n, azimuth_i = i * (3 - sqrt 5) pi.
// - Random: positions uniform in the volume of a spherical shell: directions by Marsaglia's
//   method (1972), radius by inverting the CDF of p(r) ~ r^2, r = cbrt(r0^3 + u (r1^3 - r0^3));
//   look directions uniform in a spherical cap, cos(theta) = 1 - u (1 - cos(alpha)), about the
//   direction to the centre, with the tangent basis of Duff et al. 2017, "Building an
//   Orthonormal Basis, Revisited", JCGT 6(1). Camera i draws from PCG stream i of
//   SeedFrom(seed, train or holdout purpose).
// Every pose is a pure function of (resolved parameters, index), so RigPoses runs as one
// ParallelFor over fixed chunks and gives identical results for any thread count.
#include "smoe/capture/rig.h"

#include <fmt/format.h>

#include <array>
#include <cmath>
#include <unordered_map>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/core/rng.h"

namespace smoe {
namespace {

constexpr double kDeg = kPi / 180.0;
constexpr double kGoldenAngle = 2.39996322972865332;   // pi (3 - sqrt 5)
constexpr double kGoldenTurns = 0.381966011250105152;  // (3 - sqrt 5) / 2 = golden angle / 2 pi
constexpr double kHoldoutTwist = 0.5 * kGoldenAngle;   // half-way along the spiral to the next point
constexpr double kFramingMargin = 1.05;                // PIPELINE: frame the bounding sphere with 5 % margin
constexpr double kDefaultRadiusFactor = 2.5;           // PIPELINE: radius = 2.5 x bounding-sphere radius
constexpr double kMinFovDeg = 1.0, kMaxFovDeg = 120.0; // clamp of the computed default fov
constexpr double kOutwardFovDeg = 60.0;
constexpr double kFisheyeFovDeg = 180.0;
constexpr int kMaxIcosphereLevel = 9;                  // 2,621,442 vertices; level 10 exceeds kMaxRigCameras
constexpr uint64_t kTrainStream = 0x7269672d7472ULL, kHoldoutStream = 0x7269672d686fULL;
constexpr int64_t kChunk = 4096;
constexpr int kMaxRingTable = 1 << 16;
// Cameras looking within ~1.4 mrad of straight up/down take +-Z as up (see rig.h).
constexpr double kVerticalCos = 1.0 - 1e-6;

// Training and holdout camera counts; everything that does not depend on the scene.
struct Shape {
  int nx = 0, ny = 0, rings = 0, perRing = 0, subdiv = -1, count = 0;
  int64_t nTrain = 0;
  int64_t nCells = -1;  // holdout capacity; -1 = unlimited
  const char* cellWhat = "";
};

struct Resolved {
  RigParams p;
  Shape s;
  bool inward = false;
  double radius = 1, baseline = 0, height = 0, fovDeg = 60;
  Vec3d center = Vec3d::Zero();
  Mat3d rotation = Mat3d::Identity();
  double cosJitter = 1;    // random rig: cos(jitterDeg)
  uint64_t trainSeed = 0, holdoutSeed = 0;  // random rig: SeedFrom(seed, stream)
  std::vector<Vec3d> ico;  // icosphere directions (sphere rigs without a count)
  std::vector<Vec2d> ringTrig;  // cylinder: (sin, cos) of the training azimuths, when perRing is small
};

struct LocalView {
  Vec3d position;  // rig-local
  Vec3d forward;   // rig-local, unit
};

std::string CameraFlagName(CameraModel m) {
  switch (m) {
    case CameraModel::Pinhole: return "pinhole";
    case CameraModel::OpenCv: return "opencv";
    case CameraModel::Equidistant: return "equidistant";
    case CameraModel::Equisolid: return "equisolid";
  }
  return "pinhole";
}

bool IsFinite(const Vec3d& v) { return v.allFinite(); }

int64_t GridCells(int nx, int ny) {
  if (nx == 1 && ny == 1) return 0;
  return int64_t(std::max(nx - 1, 1)) * std::max(ny - 1, 1);
}

void RequireUnused(bool given, const char* flag, RigType t, const char* hint) {
  if (given) throw Error("rig: {} is not used by {} rigs{}", flag, RigTypeName(t), hint);
}

void CheckPositiveInt(int v, const char* field, const char* flag) {
  if (v < 0) throw Error("rig: {} ({}) = {} must be >= 1 (0 = rig default)", field, flag, v);
  if (v > kMaxRigCameras) throw Error("rig: {} ({}) = {} exceeds the limit of {} cameras", field, flag, v, kMaxRigCameras);
}

// Counts of training cameras and holdout cells, with the rig's defaults filled in.
Shape ResolveShape(const RigParams& p) {
  Shape s;
  const RigType t = p.type;
  const bool grid = t == RigType::Plane || t == RigType::Cuboid;
  RequireUnused(p.count != 0 && !(t == RigType::Sphere || t == RigType::Random || t == RigType::Orbit), "--count", t,
                grid ? " (use --grid)" : " (use --rings and --per-ring)");
  RequireUnused((p.gridX != 0 || p.gridY != 0) && !grid, "--grid", t, "");
  RequireUnused((p.rings != 0 || p.perRing != 0) && t != RigType::Cylinder, "--rings/--per-ring", t, "");
  RequireUnused(p.subdiv != -1 && t != RigType::Sphere, "--subdiv", t, "");
  RequireUnused(p.baseline.has_value() && !grid, "--baseline", t, "");
  RequireUnused(p.height.has_value() && t != RigType::Cylinder, "--height", t, "");
  RequireUnused(p.elevationDeg != 0.0 && t != RigType::Orbit, "--elevation", t, "");
  CheckPositiveInt(p.count, "count", "--count");
  CheckPositiveInt(p.gridX, "gridX", "--grid");
  CheckPositiveInt(p.gridY, "gridY", "--grid");
  CheckPositiveInt(p.rings, "rings", "--rings");
  CheckPositiveInt(p.perRing, "perRing", "--per-ring");
  if (p.holdout < 0) throw Error("rig: holdout (--holdout) = {} must be >= 0", p.holdout);

  switch (t) {
    case RigType::Plane:
    case RigType::Cuboid: {
      const int def = t == RigType::Plane ? 5 : 3;
      s.nx = p.gridX ? p.gridX : def;
      s.ny = p.gridY ? p.gridY : def;
      const int64_t faces = t == RigType::Plane ? 1 : 6;
      s.nTrain = faces * s.nx * s.ny;
      s.nCells = faces * GridCells(s.nx, s.ny);
      s.cellWhat = "grid cells between the cameras";
      break;
    }
    case RigType::Cylinder:
      s.rings = p.rings ? p.rings : 3;
      s.perRing = p.perRing ? p.perRing : 12;
      s.nTrain = int64_t(s.rings) * s.perRing;
      s.nCells = int64_t(s.perRing) * std::max(s.rings - 1, 1);
      s.cellWhat = "grid cells between the cameras";
      break;
    case RigType::Sphere:
      if (p.count > 0 && p.subdiv != -1)
        throw Error("rig: give either subdiv (--subdiv {}) or count (--count {}), not both", p.subdiv, p.count);
      if (p.subdiv < -1 || p.subdiv > kMaxIcosphereLevel)
        throw Error("rig: subdiv (--subdiv) = {} must be in [0, {}]", p.subdiv, kMaxIcosphereLevel);
      s.count = p.count;
      s.subdiv = p.count > 0 ? -1 : (p.subdiv >= 0 ? p.subdiv : 1);
      s.nTrain = p.count > 0 ? p.count : 10 * (int64_t(1) << (2 * s.subdiv)) + 2;
      break;
    case RigType::Random:
      s.count = p.count ? p.count : 100;
      s.nTrain = s.count;
      break;
    case RigType::Orbit:
      s.count = p.count ? p.count : 120;
      s.nTrain = s.count;
      s.nCells = s.count;
      s.cellWhat = "arcs between consecutive cameras";
      break;
  }
  if (s.nTrain + p.holdout > kMaxRigCameras)
    throw Error("rig: {} training + {} holdout (--holdout) cameras exceed the limit of {}", s.nTrain, p.holdout,
                kMaxRigCameras);
  if (s.nCells >= 0 && p.holdout > s.nCells)
    throw Error("rig: holdout (--holdout) = {} exceeds the {} {} of this {} rig", p.holdout, s.nCells, s.cellWhat,
                RigTypeName(t));
  return s;
}

Resolved Resolve(const RigParams& p, const std::optional<Bounds3f>& bounds) {
  p.Validate();
  Resolved r;
  r.p = p;
  r.s = ResolveShape(p);
  r.inward = p.inward || p.type == RigType::Random || p.type == RigType::Orbit;

  double sceneRadius = 0;
  if (bounds) {
    if (bounds->Empty() || !bounds->min.allFinite() || !bounds->max.allFinite())
      throw Error("rig: the scene's bounding box is empty or not finite: nothing to frame");
    sceneRadius = 0.5 * double(bounds->Diagonal());
    r.center = bounds->Center().cast<double>();
  }
  if (p.center) r.center = *p.center;
  if (p.radius) {
    r.radius = *p.radius;
  } else if (sceneRadius > 0) {
    r.radius = kDefaultRadiusFactor * sceneRadius;
  } else if (bounds) {
    throw Error("rig: the scene's bounding box is a single point; give --radius");
  }
  r.rotation = EulerXYZ(p.rotationDeg);

  const int maxGrid = std::max(r.s.nx, r.s.ny);
  if (p.type == RigType::Plane) r.baseline = p.baseline.value_or(r.radius / maxGrid);
  if (p.type == RigType::Cuboid) r.baseline = p.baseline.value_or(2.0 * r.radius / maxGrid);
  if (p.type == RigType::Cylinder) r.height = p.height.value_or(r.radius);

  if (p.fovDeg) {
    r.fovDeg = *p.fovDeg;
  } else if (p.camera != CameraModel::Pinhole) {
    r.fovDeg = kFisheyeFovDeg;
  } else if (!r.inward) {
    r.fovDeg = kOutwardFovDeg;
  } else {
    // fov = 2 asin(1.05 r_s / d) from the nearest camera distance d (PIPELINE "Rig flags").
    const double nearest = p.scale * r.radius * (p.type == RigType::Random ? p.shellInner : 1.0);
    const double rs = sceneRadius > 0 ? sceneRadius : p.scale * r.radius / kDefaultRadiusFactor;
    const double sinHalf = kFramingMargin * rs / nearest;
    const double fov = sinHalf >= std::sin(0.5 * kMaxFovDeg * kDeg) ? kMaxFovDeg : 2.0 * std::asin(sinHalf) / kDeg;
    r.fovDeg = std::clamp(fov, kMinFovDeg, kMaxFovDeg);
  }
  if (!(r.radius > 0) || !std::isfinite(r.radius))
    throw Error("rig: radius (--radius) = {} must be > 0 and finite", r.radius);

  if (p.type == RigType::Sphere && r.s.count == 0) r.ico = IcosphereVertices(r.s.subdiv);
  r.cosJitter = std::cos(p.jitterDeg * kDeg);
  r.trainSeed = SeedFrom(p.seed, kTrainStream);
  r.holdoutSeed = SeedFrom(p.seed, kHoldoutStream);
  if (p.type == RigType::Cylinder && r.s.perRing <= kMaxRingTable) {
    r.ringTrig.resize(size_t(r.s.perRing));
    for (int k = 0; k < r.s.perRing; ++k) {
      const double az = 2.0 * kPi * k / r.s.perRing;
      r.ringTrig[size_t(k)] = Vec2d(std::sin(az), std::cos(az));
    }
  }
  return r;
}

// Cube faces +X, -X, +Y, -Y, +Z, -Z; grid "up" axis of each face (that of an inward camera).
const Vec3d kFaceNormal[6] = {Vec3d::UnitX(), -Vec3d::UnitX(), Vec3d::UnitY(),
                              -Vec3d::UnitY(), Vec3d::UnitZ(), -Vec3d::UnitZ()};
const Vec3d kFaceUp[6] = {Vec3d::UnitY(), Vec3d::UnitY(), -Vec3d::UnitZ(),
                          Vec3d::UnitZ(), Vec3d::UnitY(), Vec3d::UnitY()};
constexpr int kPlaneFace = 4;

// Grid position on a face; (gx, gy) are column/row coordinates, possibly half-integer (cells).
LocalView GridView(const Resolved& r, int face, double gx, double gy) {
  const Vec3d& n = kFaceNormal[face];
  const Vec3d& v = kFaceUp[face];
  const Vec3d u = (-n).cross(v);  // image right of the inward camera
  const double x = (gx - 0.5 * (r.s.nx - 1)) * r.baseline;
  const double y = (0.5 * (r.s.ny - 1) - gy) * r.baseline;
  return {n * r.radius + u * x + v * y, r.inward ? Vec3d(-n) : n};
}

// Holdout cell i of n spread evenly over `cells`: floor((i + 1/2) cells / n).
int64_t SpreadCell(int64_t i, int64_t n, int64_t cells) { return ((2 * i + 1) * cells) / (2 * n); }

// Cell centre coordinate along a grid axis of `count` cameras (count 1: the camera column).
double CellCoord(int64_t c, int count) { return count > 1 ? double(c) + 0.5 : 0.0; }

LocalView GridCellView(const Resolved& r, int64_t cell) {
  const int64_t perFace = GridCells(r.s.nx, r.s.ny);
  const int64_t cellsX = std::max(r.s.nx - 1, 1);
  const int face = r.p.type == RigType::Plane ? kPlaneFace : int(cell / perFace);
  const int64_t c = cell % perFace;
  return GridView(r, face, CellCoord(c % cellsX, r.s.nx), CellCoord(c / cellsX, r.s.ny));
}

LocalView CylinderView(const Resolved& r, double ringCoord, const Vec2d& sinCosAzimuth) {
  const double y = r.s.rings > 1 ? r.height * (0.5 - ringCoord / (r.s.rings - 1)) : 0.0;
  const Vec3d d(sinCosAzimuth.x(), 0.0, sinCosAzimuth.y());
  return {r.radius * d + Vec3d(0, y, 0), r.inward ? Vec3d(-d) : d};
}

Vec2d SinCos(double angle) { return {std::sin(angle), std::cos(angle)}; }

Vec3d FibonacciPoint(int64_t i, int64_t n, double twist) {
  const double y = 1.0 - double(2 * i + 1) / double(n);
  const double rho = std::sqrt(std::max(0.0, 1.0 - y * y));
  // i * golden angle, reduced to [0, 2 pi) in turns first: sincos of small arguments is faster.
  const double turns = double(i) * kGoldenTurns;
  const double phi = 2.0 * kPi * (turns - std::floor(turns)) + twist;
  return {rho * std::cos(phi), y, rho * std::sin(phi)};
}

LocalView RadialView(const Resolved& r, const Vec3d& dir) {
  return {r.radius * dir, r.inward ? Vec3d(-dir) : dir};
}

// Orthonormal tangents of unit n (Duff et al. 2017, listing 3).
void TangentBasis(const Vec3d& n, Vec3d& b1, Vec3d& b2) {
  const double sign = std::copysign(1.0, n.z());
  const double a = -1.0 / (sign + n.z());
  const double b = n.x() * n.y() * a;
  b1 = Vec3d(1.0 + sign * n.x() * n.x() * a, sign * b, -sign * n.x());
  b2 = Vec3d(b, sign + n.y() * n.y() * a, -n.y());
}

// Uniform in (0, 1) with 32 bits (one PCG step): 2^-32 resolution is ample for camera placement.
double Uniform32(Rng& rng) { return (double(rng.Next()) + 0.5) * (1.0 / 4294967296.0); }

// A point uniform in the unit disk minus its centre, by rejection (4/pi draws of two on average).
Vec2d UniformDisk(Rng& rng, double& s) {
  for (;;) {
    const Vec2d x(2.0 * Uniform32(rng) - 1.0, 2.0 * Uniform32(rng) - 1.0);
    s = x.squaredNorm();
    if (s < 1.0 && s > 0.0) return x;
  }
}

LocalView RandomView(const Resolved& r, uint64_t stream, int64_t i) {
  // Camera i uses PCG stream i of the (seed, train/holdout) seed: two SplitMix64 steps per
  // camera instead of six for SeedFrom(seed, stream, i).
  Rng rng(stream == kTrainStream ? r.trainSeed : r.holdoutSeed, uint64_t(i));
  // Uniform direction without trigonometry (Marsaglia 1972, "Choosing a point from the surface
  // of a sphere"): (x1, x2) uniform in the disk, s = |x|^2, d = (2 x1 sqrt(1-s), 1 - 2s, 2 x2 sqrt(1-s)).
  double s = 0;
  const Vec2d x = UniformDisk(rng, s);
  const double q = 2.0 * std::sqrt(1.0 - s);
  const Vec3d d(q * x.x(), 1.0 - 2.0 * s, q * x.y());  // unit up to rounding
  const double r0 = r.p.shellInner * r.radius, r1 = r.p.shellOuter * r.radius;
  const double r03 = r0 * r0 * r0;
  const double rad = std::cbrt(r03 + Uniform32(rng) * (r1 * r1 * r1 - r03));
  const Vec3d base = -d;
  if (r.cosJitter == 1.0) return {rad * d, base};
  // Cap sampling with the disk point's squared radius as the uniform variate and its direction as
  // the azimuth (independent and uniform): cos(theta) = 1 - s k, k = 1 - cos(alpha); the tangent
  // part y / |y| sin(theta) = y sqrt(k (2 - s k)) since sin^2 = s k (2 - s k).
  double sj = 0;
  const Vec2d y = UniformDisk(rng, sj);
  const double k = 1.0 - r.cosJitter;
  const double cosT = 1.0 - sj * k;
  Vec3d t1, t2;
  TangentBasis(base, t1, t2);
  const Vec3d f = cosT * base + std::sqrt(std::max(0.0, k * (2.0 - sj * k))) * (y.x() * t1 + y.y() * t2);
  return {rad * d, f};  // unit up to rounding
}

LocalView OrbitView(const Resolved& r, double azimuth) {
  const double e = r.p.elevationDeg * kDeg;
  const Vec3d d(std::cos(e) * std::sin(azimuth), std::sin(e), std::cos(e) * std::cos(azimuth));
  return {r.radius * d, -d};
}

LocalView TrainView(const Resolved& r, int64_t i) {
  const Shape& s = r.s;
  switch (r.p.type) {
    case RigType::Plane:
      return GridView(r, kPlaneFace, double(i % s.nx), double(i / s.nx));
    case RigType::Cuboid: {
      const int64_t perFace = int64_t(s.nx) * s.ny, c = i % perFace;
      return GridView(r, int(i / perFace), double(c % s.nx), double(c / s.nx));
    }
    case RigType::Cylinder:
    {
      const int64_t k = i % s.perRing;
      return CylinderView(r, double(i / s.perRing),
                          r.ringTrig.empty() ? SinCos(2.0 * kPi * double(k) / s.perRing) : r.ringTrig[size_t(k)]);
    }
    case RigType::Sphere:
      return RadialView(r, s.count > 0 ? FibonacciPoint(i, s.count, 0.0) : r.ico[size_t(i)]);
    case RigType::Random:
      return RandomView(r, kTrainStream, i);
    case RigType::Orbit:
      return OrbitView(r, 2.0 * kPi * double(i) / s.count);
  }
  return {};
}

LocalView HoldoutView(const Resolved& r, int64_t i) {
  const Shape& s = r.s;
  const int64_t n = r.p.holdout;
  switch (r.p.type) {
    case RigType::Plane:
    case RigType::Cuboid:
      return GridCellView(r, SpreadCell(i, n, s.nCells));
    case RigType::Cylinder: {
      const int64_t c = SpreadCell(i, n, s.nCells);
      return CylinderView(r, CellCoord(c / s.perRing, s.rings),
                          SinCos(2.0 * kPi * (double(c % s.perRing) + 0.5) / s.perRing));
    }
    case RigType::Sphere:
      return RadialView(r, FibonacciPoint(i, n, kHoldoutTwist));
    case RigType::Random:
      return RandomView(r, kHoldoutStream, i);
    case RigType::Orbit:
      return OrbitView(r, 2.0 * kPi * (double(SpreadCell(i, n, s.nCells)) + 0.5) / s.count);
  }
  return {};
}

Vec3d UpFor(const Vec3d& forward) {
  if (forward.y() > kVerticalCos) return Vec3d::UnitZ();
  if (forward.y() < -kVerticalCos) return -Vec3d::UnitZ();
  return Vec3d::UnitY();
}

// The frame of LookAt (core/camera.h: right = forward x up, true up = right x forward, camera
// -Z = forward), written once in place: the pose arrays are memory bound, and up is never
// parallel to forward here (UpFor), so LookAt's fallback is not needed.
void WriteWorldPose(const Resolved& r, const LocalView& v, Mat4d& m) {
  const Vec3d eye = r.center + r.p.scale * (r.rotation * v.position);
  const Vec3d f = r.rotation * v.forward;
  const Vec3d right = f.cross(r.rotation * UpFor(v.forward)).normalized();
  const Vec3d up = right.cross(f);
  m << right.x(), up.x(), -f.x(), eye.x(),
       right.y(), up.y(), -f.y(), eye.y(),
       right.z(), up.z(), -f.z(), eye.z(),
       0.0, 0.0, 0.0, 1.0;
}

// A million poses are 128 MB that nothing has touched yet (Eigen leaves matrices uninitialised).
// With 4 KB pages the first-touch page faults cost more than computing the poses (measured
// 1.1 s per 128 MB in a VM against 0.06 s with 2 MB pages), so ask the kernel for transparent
// huge pages on the buffer's 2 MB-aligned interior. Only a hint: results do not depend on it.
void AdviseHugePages(void* data, size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr uintptr_t kHuge = uintptr_t(2) << 20;
  const uintptr_t begin = (reinterpret_cast<uintptr_t>(data) + kHuge - 1) & ~(kHuge - 1);
  const uintptr_t end = (reinterpret_cast<uintptr_t>(data) + bytes) & ~(kHuge - 1);
  if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#else
  (void)data, (void)bytes;
#endif
}

std::vector<Mat4d> Poses(const Resolved& r, bool holdout) {
  const int64_t n = holdout ? r.p.holdout : r.s.nTrain;
  std::vector<Mat4d> poses(static_cast<size_t>(n));
  AdviseHugePages(poses.data(), poses.size() * sizeof(Mat4d));
  ParallelFor(n, kChunk, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) WriteWorldPose(r, holdout ? HoldoutView(r, i) : TrainView(r, i), poses[size_t(i)]);
  });
  return poses;
}

Camera Intrinsics(const Resolved& r) {
  Camera cam;
  cam.model = r.p.camera;
  cam.width = r.p.width;
  cam.height = r.p.height_px;
  cam.cx = 0.5 * cam.width;
  cam.cy = 0.5 * cam.height;
  const double fov = r.fovDeg * kDeg;
  if (cam.model == CameraModel::Pinhole) {
    cam.fy = 0.5 * cam.height / std::tan(0.5 * fov);
  } else {
    const double rMax = 0.5 * std::min(cam.width, cam.height);
    cam.fy = cam.model == CameraModel::Equidistant ? rMax / (0.5 * fov) : rMax / (2.0 * std::sin(0.25 * fov));
    cam.fisheyeFov = fov;
  }
  cam.fx = cam.fy;
  return cam;
}

nlohmann::json Json(const Vec3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }
nlohmann::json Json(const Vec3f& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

nlohmann::json RigJson(const Resolved& r, const std::optional<Bounds3f>& bounds) {
  const RigParams& p = r.p;
  nlohmann::json j;
  j["type"] = RigTypeName(p.type);
  j["cameras"] = r.s.nTrain;
  j["holdout"] = p.holdout;
  j["inward"] = r.inward;
  j["radius"] = r.radius;
  j["center"] = Json(r.center);
  j["rotation_deg"] = Json(p.rotationDeg);
  j["euler_order"] = "XYZ";
  j["scale"] = p.scale;
  j["camera"] = CameraFlagName(p.camera);
  j["resolution"] = nlohmann::json::array({p.width, p.height_px});
  j[p.camera == CameraModel::Pinhole ? "fov_deg" : "fisheye_fov_deg"] = r.fovDeg;
  switch (p.type) {
    case RigType::Plane:
    case RigType::Cuboid:
      j["grid"] = nlohmann::json::array({r.s.nx, r.s.ny});
      j["baseline"] = r.baseline;
      break;
    case RigType::Cylinder:
      j["rings"] = r.s.rings;
      j["per_ring"] = r.s.perRing;
      j["height"] = r.height;
      break;
    case RigType::Sphere:
      if (r.s.count > 0) {
        j["lattice"] = "fibonacci";
        j["count"] = r.s.count;
      } else {
        j["lattice"] = "icosphere";
        j["subdiv"] = r.s.subdiv;
      }
      break;
    case RigType::Random:
      j["count"] = r.s.count;
      j["seed"] = p.seed;
      j["jitter_deg"] = p.jitterDeg;
      j["shell"] = nlohmann::json::array({p.shellInner, p.shellOuter});
      break;
    case RigType::Orbit:
      j["count"] = r.s.count;
      j["elevation_deg"] = p.elevationDeg;
      break;
  }
  if (bounds) j["scene_bounds"] = {{"min", Json(bounds->min)}, {"max", Json(bounds->max)}};
  return j;
}

}  // namespace

std::string RigTypeName(RigType t) {
  switch (t) {
    case RigType::Plane: return "plane";
    case RigType::Cuboid: return "cuboid";
    case RigType::Cylinder: return "cylinder";
    case RigType::Sphere: return "sphere";
    case RigType::Random: return "random";
    case RigType::Orbit: return "orbit";
  }
  return "unknown";
}

RigType ParseRigType(const std::string& name) {
  for (RigType t : {RigType::Plane, RigType::Cuboid, RigType::Cylinder, RigType::Sphere, RigType::Random, RigType::Orbit})
    if (RigTypeName(t) == name) return t;
  throw Error("rig: unknown rig type '{}' (valid: plane, cuboid, cylinder, sphere, random, orbit)", name);
}

void RigParams::Validate() const {
  if (radius && !(*radius > 0 && std::isfinite(*radius)))
    throw Error("rig: radius (--radius) = {} must be > 0 and finite", *radius);
  if (center && !IsFinite(*center))
    throw Error("rig: center (--center) = {},{},{} must be finite", center->x(), center->y(), center->z());
  if (fovDeg) {
    const double f = *fovDeg;
    if (camera == CameraModel::Pinhole && !(f > 0 && f < 180))
      throw Error("rig: fovDeg (--fov) = {} must be in (0, 180) degrees for a pinhole camera", f);
    if (camera != CameraModel::Pinhole && !(f > 0 && f <= 180))
      throw Error("rig: fovDeg (--fov) = {} must be in (0, 180] degrees for a fisheye camera", f);
  }
  if (baseline && !(*baseline > 0 && std::isfinite(*baseline)))
    throw Error("rig: baseline (--baseline) = {} must be > 0 and finite", *baseline);
  if (height && !(*height > 0 && std::isfinite(*height)))
    throw Error("rig: height (--height) = {} must be > 0 and finite", *height);
  if (!IsFinite(rotationDeg))
    throw Error("rig: rotationDeg (--rotate) = {},{},{} must be finite", rotationDeg.x(), rotationDeg.y(), rotationDeg.z());
  if (!(scale > 0 && std::isfinite(scale))) throw Error("rig: scale (--scale) = {} must be > 0 and finite", scale);
  if (width < 1 || height_px < 1 || width > 65536 || height_px > 65536)
    throw Error("rig: resolution (--res) = {}x{} must be in [1, 65536] per side", width, height_px);
  if (!(jitterDeg >= 0 && jitterDeg <= 90)) throw Error("rig: jitterDeg (--jitter) = {} must be in [0, 90] degrees", jitterDeg);
  if (!(shellInner > 0 && shellInner <= shellOuter && std::isfinite(shellOuter)))
    throw Error("rig: shell (--shell) = {},{} must satisfy 0 < inner <= outer", shellInner, shellOuter);
  if (!(elevationDeg > -90 && elevationDeg < 90))
    throw Error("rig: elevationDeg (--elevation) = {} must be in (-90, 90) degrees", elevationDeg);
  if (int(type) < 0 || int(type) > int(RigType::Orbit)) throw Error("rig: type = {} is not a rig type", int(type));
  ResolveShape(*this);
}

Mat3d EulerXYZ(const Vec3d& rotationDeg) {
  const Vec3d a = rotationDeg * kDeg;
  return (Eigen::AngleAxisd(a.z(), Vec3d::UnitZ()) * Eigen::AngleAxisd(a.y(), Vec3d::UnitY()) *
          Eigen::AngleAxisd(a.x(), Vec3d::UnitX()))
      .toRotationMatrix();
}

std::vector<Vec3d> IcosphereVertices(int level) {
  if (level < 0 || level > kMaxIcosphereLevel)
    throw Error("rig: icosphere level {} must be in [0, {}]", level, kMaxIcosphereLevel);
  // Icosahedron with poles on +-Y (as Blender's icosphere, whose poles are on its up axis):
  // two rings of five at y = -+1/sqrt 5, radius 2/sqrt 5, the upper ring turned by 36 degrees.
  std::vector<Vec3d> v;
  v.reserve(size_t(10 * (int64_t(1) << (2 * level)) + 2));
  v.emplace_back(0, -1, 0);
  const double ringY = 1.0 / std::sqrt(5.0), ringR = 2.0 / std::sqrt(5.0);
  for (int ring = 0; ring < 2; ++ring)
    for (int k = 0; k < 5; ++k) {
      const double az = (ring == 0 ? 54.0 : 18.0) * kDeg + k * 72.0 * kDeg;
      v.emplace_back(ringR * std::sin(az), ring == 0 ? -ringY : ringY, ringR * std::cos(az));
    }
  v.emplace_back(0, 1, 0);
  // Faces: the triples whose three sides all have the (shortest) edge length.
  double edge2 = 1e9;
  for (size_t a = 0; a < 12; ++a)
    for (size_t b = a + 1; b < 12; ++b) edge2 = std::min(edge2, (v[a] - v[b]).squaredNorm());
  auto isEdge = [&](size_t a, size_t b) { return std::abs((v[a] - v[b]).squaredNorm() - edge2) < 1e-9; };
  std::vector<std::array<int32_t, 3>> faces;
  for (size_t a = 0; a < 12; ++a)
    for (size_t b = a + 1; b < 12; ++b)
      for (size_t c = b + 1; c < 12; ++c)
        if (isEdge(a, b) && isEdge(b, c) && isEdge(a, c)) faces.push_back({int32_t(a), int32_t(b), int32_t(c)});
  SMOE_CHECK_EQ(faces.size(), size_t(20));

  for (int l = 0; l < level; ++l) {
    std::unordered_map<uint64_t, int32_t> midpoint;
    midpoint.reserve(faces.size() * 3 / 2);
    auto mid = [&](int32_t a, int32_t b) {
      const uint64_t key = (uint64_t(std::min(a, b)) << 32) | uint64_t(std::max(a, b));
      auto [it, added] = midpoint.emplace(key, int32_t(v.size()));
      if (added) v.push_back((v[size_t(a)] + v[size_t(b)]).normalized());
      return it->second;
    };
    std::vector<std::array<int32_t, 3>> next;
    next.reserve(faces.size() * 4);
    for (const auto& f : faces) {
      const int32_t ab = mid(f[0], f[1]), bc = mid(f[1], f[2]), ca = mid(f[2], f[0]);
      next.push_back({f[0], ab, ca});
      next.push_back({f[1], bc, ab});
      next.push_back({f[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    faces.swap(next);
  }
  return v;
}

std::vector<Vec3d> FibonacciSphere(int n, double twist) {
  if (n < 1) throw Error("rig: Fibonacci lattice size {} must be >= 1", n);
  std::vector<Vec3d> points(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) points[size_t(i)] = FibonacciPoint(i, n, twist);
  return points;
}

std::vector<Mat4d> RigPoses(const RigParams& params, const std::optional<Bounds3f>& sceneBounds, bool holdout) {
  return Poses(Resolve(params, sceneBounds), holdout);
}

Dataset MakeRig(const RigParams& params, const std::optional<Bounds3f>& sceneBounds) {
  const Resolved r = Resolve(params, sceneBounds);
  const std::vector<Mat4d> train = Poses(r, false), test = Poses(r, true);
  const int64_t nTrain = int64_t(train.size()), total = nTrain + int64_t(test.size());
  const int digits = std::max(4, int(fmt::formatted_size("{}", std::max<int64_t>(total - 1, 0))));

  Dataset ds;
  ds.format = DatasetFormat::Transforms;
  ds.depthType = params.camera == CameraModel::Pinhole ? DepthType::Planar : DepthType::Euclidean;
  ds.depthUnit = 1.0;
  ds.depthUnitGiven = true;
  ds.rig = RigJson(r, sceneBounds);
  ds.frames.resize(size_t(total));
  const Camera intrinsics = Intrinsics(r);
  ParallelFor(total, kChunk, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      Frame& f = ds.frames[size_t(i)];
      f.name = fmt::format("{:0{}d}", i, digits);
      f.filePath = "images/" + f.name + ".png";
      f.imagePath = f.filePath;
      f.depthPath = "depth/" + f.name + ".exr";
      f.objectIdPath = "ids/" + f.name + ".png";
      f.camera = intrinsics;
      f.camera.worldFromCamera = i < nTrain ? train[size_t(i)] : test[size_t(i - nTrain)];
    }
  });
  ds.trainFiles.reserve(size_t(nTrain));
  for (int64_t i = 0; i < total; ++i) (i < nTrain ? ds.trainFiles : ds.testFiles).push_back(ds.frames[size_t(i)].filePath);
  ds.valFiles = ds.testFiles;
  return ds;
}

}  // namespace smoe
