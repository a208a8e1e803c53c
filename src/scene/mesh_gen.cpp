// Procedural meshes (mesh_gen.h): parametric grids evaluated in double precision and stored as
// float. Every curved surface is a grid of rows (index i) and columns (index j) whose quads
// (A = (i, j), B = (i + 1, j), C = (i + 1, j + 1), D = (i, j + 1)) become triangles ABD and DBC;
// these are counter-clockwise seen from the side dp/drow x dp/dcol points to, which every shape
// below arranges to be its outside. Tube frames are the rotation-minimising frames of
// Wang, Juettler, Zheng and Liu 2008, "Computation of Rotation Minimizing Frames" (ACM TOG 27(1)),
// computed with their double-reflection method (Algorithm 1).
#include "smoe/scene/mesh_gen.h"

#include <array>
#include <cmath>
#include <functional>
#include <map>
#include <utility>

#include "smoe/core/error.h"

namespace smoe {
namespace {

struct SurfacePoint {
  Vec3d position;
  Vec3d normal;
  Vec2d uv;
};

uint32_t AddVertex(TriangleMesh& mesh, const Vec3d& p, const Vec3d& n, const Vec2d& uv, bool withUv) {
  const uint32_t index = uint32_t(mesh.positions.size());
  mesh.positions.push_back(p.cast<float>());
  mesh.normals.push_back(n.normalized().cast<float>());
  if (withUv) mesh.uv0.push_back(uv.cast<float>());
  return index;
}

void AddTriangle(TriangleMesh& mesh, uint32_t a, uint32_t b, uint32_t c) {
  mesh.indices.insert(mesh.indices.end(), {a, b, c});
  mesh.triangleMaterial.push_back(-1);
}

// (nRows + 1) x (nCols + 1) vertices from f(row, col); seams get their own vertices so that
// texture coordinates can wrap. Winding as described at the top of the file.
void AddParametricGrid(TriangleMesh& mesh, int nRows, int nCols,
                       const std::function<SurfacePoint(int row, int col)>& f) {
  const uint32_t base = uint32_t(mesh.positions.size());
  for (int i = 0; i <= nRows; ++i)
    for (int j = 0; j <= nCols; ++j) {
      const SurfacePoint s = f(i, j);
      AddVertex(mesh, s.position, s.normal, s.uv, true);
    }
  auto at = [&](int i, int j) { return base + uint32_t(i * (nCols + 1) + j); };
  for (int i = 0; i < nRows; ++i)
    for (int j = 0; j < nCols; ++j) {
      AddTriangle(mesh, at(i, j), at(i + 1, j), at(i, j + 1));
      AddTriangle(mesh, at(i, j + 1), at(i + 1, j), at(i + 1, j + 1));
    }
}

// Flat nu x nv grid of the parallelogram origin + s edgeU + t edgeV, facing edgeU x edgeV;
// uv = (s, 1 - t) * uvScale so that the image's top row lies along the far (t = 1) edge.
void AddFlatGrid(TriangleMesh& mesh, const Vec3d& origin, const Vec3d& edgeU, const Vec3d& edgeV, int nu, int nv,
                 const Vec2d& uvScale) {
  const Vec3d normal = edgeU.cross(edgeV).normalized();
  const uint32_t base = uint32_t(mesh.positions.size());
  for (int b = 0; b <= nv; ++b)
    for (int a = 0; a <= nu; ++a) {
      const double s = double(a) / nu, t = double(b) / nv;
      AddVertex(mesh, origin + s * edgeU + t * edgeV, normal, Vec2d(s * uvScale.x(), (1.0 - t) * uvScale.y()), true);
    }
  auto at = [&](int a, int b) { return base + uint32_t(b * (nu + 1) + a); };
  for (int b = 0; b < nv; ++b)
    for (int a = 0; a < nu; ++a) {
      AddTriangle(mesh, at(a, b), at(a + 1, b), at(a + 1, b + 1));
      AddTriangle(mesh, at(a, b), at(a + 1, b + 1), at(a, b + 1));
    }
}

void RequirePositive(const char* shape, const char* name, double value) {
  if (!(value > 0) || !std::isfinite(value)) throw Error("{}: {} must be positive and finite (got {})", shape, name, value);
}
void RequireAtLeast(const char* shape, const char* name, int value, int minimum) {
  if (value < minimum) throw Error("{}: {} must be >= {} (got {})", shape, name, minimum, value);
}
// Keeps index arithmetic in uint32 and meshes reasonable.
void RequireAtMost(const char* shape, const char* name, int value, int maximum) {
  if (value > maximum) throw Error("{}: {} must be <= {} (got {})", shape, name, maximum, value);
}

// Angle of column j of n around +Y, with x = cos, z = -sin (counter-clockwise seen from +Y).
Vec3d Around(double angle) { return Vec3d(std::cos(angle), 0.0, -std::sin(angle)); }

}  // namespace

TriangleMesh MakeUvSphere(float radius, int nSegments, int nRings) {
  RequirePositive("MakeUvSphere", "radius", radius);
  RequireAtLeast("MakeUvSphere", "nSegments", nSegments, 3);
  RequireAtLeast("MakeUvSphere", "nRings", nRings, 2);
  RequireAtMost("MakeUvSphere", "nSegments", nSegments, 4096);
  RequireAtMost("MakeUvSphere", "nRings", nRings, 4096);
  TriangleMesh mesh;
  const double r = radius;
  auto point = [&](int i, int j) {
    const double theta = kPi * i / nRings, phi = 2.0 * kPi * j / nSegments;
    return Vec3d(std::sin(theta) * std::cos(phi), std::cos(theta), -std::sin(theta) * std::sin(phi));
  };
  // Poles get one vertex per segment (u at the segment's middle) so no triangle is degenerate.
  std::vector<uint32_t> top(nSegments), bottom(nSegments);
  for (int j = 0; j < nSegments; ++j)
    top[j] = AddVertex(mesh, Vec3d(0, r, 0), Vec3d(0, 1, 0), Vec2d((j + 0.5) / nSegments, 0.0), true);
  const uint32_t ringBase = uint32_t(mesh.positions.size());
  for (int i = 1; i < nRings; ++i)
    for (int j = 0; j <= nSegments; ++j) {
      const Vec3d n = point(i, j);
      AddVertex(mesh, r * n, n, Vec2d(double(j) / nSegments, double(i) / nRings), true);
    }
  for (int j = 0; j < nSegments; ++j)
    bottom[j] = AddVertex(mesh, Vec3d(0, -r, 0), Vec3d(0, -1, 0), Vec2d((j + 0.5) / nSegments, 1.0), true);
  auto ring = [&](int i, int j) { return ringBase + uint32_t((i - 1) * (nSegments + 1) + j); };
  for (int j = 0; j < nSegments; ++j) AddTriangle(mesh, top[j], ring(1, j), ring(1, j + 1));
  for (int i = 1; i < nRings - 1; ++i)
    for (int j = 0; j < nSegments; ++j) {
      AddTriangle(mesh, ring(i, j), ring(i + 1, j), ring(i, j + 1));
      AddTriangle(mesh, ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1));
    }
  for (int j = 0; j < nSegments; ++j) AddTriangle(mesh, ring(nRings - 1, j), bottom[j], ring(nRings - 1, j + 1));
  return mesh;
}

TriangleMesh MakeIcosphere(float radius, int level) {
  RequirePositive("MakeIcosphere", "radius", radius);
  RequireAtLeast("MakeIcosphere", "level", level, 0);
  RequireAtMost("MakeIcosphere", "level", level, 6);
  // The 12 vertices of the icosahedron are the cyclic permutations of (0, +-1, +-g), g the golden ratio.
  const double g = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Vec3d> v = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0}, {0, -1, g}, {0, 1, g},
                          {0, -1, -g}, {0, 1, -g}, {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
  for (Vec3d& p : v) p.normalize();
  std::vector<std::array<uint32_t, 3>> faces = {
      {0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
      {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8}, {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  // The icosahedron is convex and centred, so a face is outward when its normal points away from
  // the centre; enforcing it here makes the table's winding irrelevant. Subdivision keeps it.
  for (auto& f : faces)
    if ((v[f[1]] - v[f[0]]).cross(v[f[2]] - v[f[0]]).dot(v[f[0]] + v[f[1]] + v[f[2]]) < 0) std::swap(f[1], f[2]);
  for (int l = 0; l < level; ++l) {
    std::map<std::pair<uint32_t, uint32_t>, uint32_t> midpoints;
    auto mid = [&](uint32_t a, uint32_t b) {
      const auto key = std::make_pair(std::min(a, b), std::max(a, b));
      auto it = midpoints.find(key);
      if (it != midpoints.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      const uint32_t index = uint32_t(v.size() - 1);
      midpoints.emplace(key, index);
      return index;
    };
    std::vector<std::array<uint32_t, 3>> next;
    next.reserve(faces.size() * 4);
    for (const auto& f : faces) {
      const uint32_t ab = mid(f[0], f[1]), bc = mid(f[1], f[2]), ca = mid(f[2], f[0]);
      next.push_back({f[0], ab, ca});
      next.push_back({f[1], bc, ab});
      next.push_back({f[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    faces.swap(next);
  }
  TriangleMesh mesh;
  for (const Vec3d& p : v) AddVertex(mesh, double(radius) * p, p, Vec2d::Zero(), false);
  for (const auto& f : faces) AddTriangle(mesh, f[0], f[1], f[2]);
  return mesh;
}

TriangleMesh MakeBox(const Vec3f& size, int nDiv) {
  RequirePositive("MakeBox", "size.x", size.x());
  RequirePositive("MakeBox", "size.y", size.y());
  RequirePositive("MakeBox", "size.z", size.z());
  RequireAtLeast("MakeBox", "nDiv", nDiv, 1);
  RequireAtMost("MakeBox", "nDiv", nDiv, 1024);
  const Vec3d h = 0.5 * size.cast<double>();
  // Per face: outward normal n and the in-face axis U; V = n x U makes U x V = n (counter-clockwise).
  const std::array<std::pair<Vec3d, Vec3d>, 6> faces = {{{Vec3d(1, 0, 0), Vec3d(0, 0, -1)},
                                                         {Vec3d(-1, 0, 0), Vec3d(0, 0, 1)},
                                                         {Vec3d(0, 1, 0), Vec3d(1, 0, 0)},
                                                         {Vec3d(0, -1, 0), Vec3d(1, 0, 0)},
                                                         {Vec3d(0, 0, 1), Vec3d(1, 0, 0)},
                                                         {Vec3d(0, 0, -1), Vec3d(-1, 0, 0)}}};
  TriangleMesh mesh;
  for (const auto& [n, u] : faces) {
    const Vec3d v = n.cross(u);
    const Vec3d centre = n.cwiseProduct(h), halfU = u.cwiseProduct(h), halfV = v.cwiseProduct(h);
    AddFlatGrid(mesh, centre - halfU - halfV, 2.0 * halfU, 2.0 * halfV, nDiv, nDiv, Vec2d::Ones());
  }
  return mesh;
}

TriangleMesh MakePlane(float sizeX, float sizeZ, int nx, int nz, const Vec2f& uvScale) {
  RequirePositive("MakePlane", "sizeX", sizeX);
  RequirePositive("MakePlane", "sizeZ", sizeZ);
  RequireAtLeast("MakePlane", "nx", nx, 1);
  RequireAtLeast("MakePlane", "nz", nz, 1);
  RequireAtMost("MakePlane", "nx", nx, 4096);
  RequireAtMost("MakePlane", "nz", nz, 4096);
  if (!uvScale.allFinite()) throw Error("MakePlane: uvScale must be finite");
  TriangleMesh mesh;
  // edgeU = +X, edgeV = -Z: U x V = +Y, and the image top (t = 1) lies along -Z.
  AddFlatGrid(mesh, Vec3d(-0.5 * sizeX, 0, 0.5 * sizeZ), Vec3d(sizeX, 0, 0), Vec3d(0, 0, -double(sizeZ)), nx, nz,
              uvScale.cast<double>());
  return mesh;
}

TriangleMesh MakeCylinder(float radius, float height, int nSegments, int nRows, bool capped) {
  RequirePositive("MakeCylinder", "radius", radius);
  RequirePositive("MakeCylinder", "height", height);
  RequireAtLeast("MakeCylinder", "nSegments", nSegments, 3);
  RequireAtLeast("MakeCylinder", "nRows", nRows, 1);
  RequireAtMost("MakeCylinder", "nSegments", nSegments, 4096);
  RequireAtMost("MakeCylinder", "nRows", nRows, 4096);
  TriangleMesh mesh;
  const double r = radius, h = height;
  // Rows go down (-Y), columns counter-clockwise seen from +Y: (-Y) x (d/dphi) points outwards.
  AddParametricGrid(mesh, nRows, nSegments, [&](int i, int j) {
    const Vec3d n = Around(2.0 * kPi * j / nSegments);
    return SurfacePoint{r * n + Vec3d(0, 0.5 * h - h * i / nRows, 0), n, Vec2d(double(j) / nSegments, double(i) / nRows)};
  });
  if (capped) {
    for (int cap = 0; cap < 2; ++cap) {
      const double y = cap == 0 ? 0.5 * h : -0.5 * h;
      const Vec3d n(0, cap == 0 ? 1 : -1, 0);
      const uint32_t centre = AddVertex(mesh, Vec3d(0, y, 0), n, Vec2d(0.5, 0.5), true);
      const uint32_t first = uint32_t(mesh.positions.size());
      for (int j = 0; j < nSegments; ++j) {
        const Vec3d d = Around(2.0 * kPi * j / nSegments);
        AddVertex(mesh, r * d + Vec3d(0, y, 0), n, Vec2d(0.5 + 0.5 * d.x(), 0.5 + 0.5 * d.z()), true);
      }
      for (int j = 0; j < nSegments; ++j) {
        const uint32_t a = first + uint32_t(j), b = first + uint32_t((j + 1) % nSegments);
        // Counter-clockwise seen from +Y for the top cap, reversed for the bottom one.
        if (cap == 0) AddTriangle(mesh, centre, a, b);
        else AddTriangle(mesh, centre, b, a);
      }
    }
  }
  return mesh;
}

TriangleMesh MakeTorus(float majorRadius, float minorRadius, int nMajor, int nMinor) {
  RequirePositive("MakeTorus", "majorRadius", majorRadius);
  RequirePositive("MakeTorus", "minorRadius", minorRadius);
  if (!(minorRadius < majorRadius))
    throw Error("MakeTorus: minorRadius ({}) must be smaller than majorRadius ({})", minorRadius, majorRadius);
  RequireAtLeast("MakeTorus", "nMajor", nMajor, 3);
  RequireAtLeast("MakeTorus", "nMinor", nMinor, 3);
  RequireAtMost("MakeTorus", "nMajor", nMajor, 4096);
  RequireAtMost("MakeTorus", "nMinor", nMinor, 4096);
  TriangleMesh mesh;
  const double R = majorRadius, r = minorRadius;
  // Rows turn around the tube starting outside and going down first (psi enters with -sin), so
  // at the outer equator d/drow = -Y and d/dcol = -Z as for the cylinder: outward.
  AddParametricGrid(mesh, nMinor, nMajor, [&](int i, int j) {
    const double psi = 2.0 * kPi * i / nMinor;
    const Vec3d radial = Around(2.0 * kPi * j / nMajor);
    const Vec3d n = std::cos(psi) * radial - std::sin(psi) * Vec3d::UnitY();
    return SurfacePoint{R * radial + r * n, n, Vec2d(double(j) / nMajor, double(i) / nMinor)};
  });
  return mesh;
}

TriangleMesh MakeTube(const std::vector<Vec3f>& path, float radius, int nSegments, bool capped) {
  RequirePositive("MakeTube", "radius", radius);
  RequireAtLeast("MakeTube", "nSegments", nSegments, 3);
  RequireAtMost("MakeTube", "nSegments", nSegments, 4096);
  if (path.size() < 2) throw Error("MakeTube: path needs >= 2 points (got {})", path.size());
  if (path.size() > (1u << 20)) throw Error("MakeTube: path has too many points ({})", path.size());
  const size_t n = path.size();
  std::vector<Vec3d> x(n), t(n), normal(n);
  for (size_t k = 0; k < n; ++k) {
    x[k] = path[k].cast<double>();
    if (!x[k].allFinite()) throw Error("MakeTube: path point {} is not finite", k);
  }
  std::vector<Vec3d> segment(n - 1);
  std::vector<double> arc(n, 0.0);
  for (size_t k = 0; k + 1 < n; ++k) {
    const Vec3d d = x[k + 1] - x[k];
    const double len = d.norm();
    if (!(len > 1e-9)) throw Error("MakeTube: path segment {} has zero length", k);
    segment[k] = d / len;
    arc[k + 1] = arc[k] + len;
  }
  t[0] = segment[0];
  t[n - 1] = segment[n - 2];
  for (size_t k = 1; k + 1 < n; ++k) {
    const Vec3d s = segment[k - 1] + segment[k];
    if (s.norm() < 1e-6) throw Error("MakeTube: path reverses at point {}", k);
    t[k] = s.normalized();
  }
  // Initial normal: the axis least aligned with the first tangent, made orthogonal to it.
  Vec3d axis = Vec3d::UnitX();
  if (std::abs(t[0].y()) < std::abs(t[0].dot(axis))) axis = Vec3d::UnitY();
  if (std::abs(t[0].z()) < std::abs(t[0].dot(axis))) axis = Vec3d::UnitZ();
  normal[0] = (axis - axis.dot(t[0]) * t[0]).normalized();
  // Double reflection (Wang et al. 2008, Algorithm 1): reflect the frame in the bisector plane of
  // x_k, x_k+1, then in the plane that maps the reflected tangent onto t_k+1.
  for (size_t k = 0; k + 1 < n; ++k) {
    const Vec3d v1 = x[k + 1] - x[k];
    const double c1 = v1.dot(v1);
    const Vec3d rL = normal[k] - (2.0 / c1) * v1.dot(normal[k]) * v1;
    const Vec3d tL = t[k] - (2.0 / c1) * v1.dot(t[k]) * v1;
    const Vec3d v2 = t[k + 1] - tL;
    const double c2 = v2.dot(v2);
    Vec3d next = c2 > 1e-24 ? Vec3d(rL - (2.0 / c2) * v2.dot(rL) * v2) : rL;
    normal[k + 1] = (next - next.dot(t[k + 1]) * t[k + 1]).normalized();
  }
  TriangleMesh mesh;
  const double r = radius, total = arc[n - 1];
  // Around the tube p = x + r (cos phi N - sin phi B), B = T x N: (d/drow = T) x (d/dcol = -r B) = r N, outward.
  auto ringDir = [&](size_t k, int j) {
    const double phi = 2.0 * kPi * j / nSegments;
    const Vec3d b = t[k].cross(normal[k]);
    return Vec3d(std::cos(phi) * normal[k] - std::sin(phi) * b);
  };
  AddParametricGrid(mesh, int(n - 1), nSegments, [&](int i, int j) {
    const Vec3d d = ringDir(size_t(i), j);
    return SurfacePoint{x[i] + r * d, d, Vec2d(double(j) / nSegments, arc[i] / total)};
  });
  if (capped) {
    for (int end = 0; end < 2; ++end) {
      const size_t k = end == 0 ? 0 : n - 1;
      const Vec3d capNormal = end == 0 ? Vec3d(-t[k]) : t[k];
      const uint32_t centre = AddVertex(mesh, x[k], capNormal, Vec2d(0.5, 0.5), true);
      const uint32_t first = uint32_t(mesh.positions.size());
      for (int j = 0; j < nSegments; ++j) {
        const Vec3d d = ringDir(k, j);
        const double phi = 2.0 * kPi * j / nSegments;
        AddVertex(mesh, x[k] + r * d, capNormal, Vec2d(0.5 + 0.5 * std::cos(phi), 0.5 + 0.5 * std::sin(phi)), true);
      }
      for (int j = 0; j < nSegments; ++j) {
        const uint32_t a = first + uint32_t(j), b = first + uint32_t((j + 1) % nSegments);
        // The ring runs clockwise seen from +T (its winding normal is -T): keep it at the start, reverse at the end.
        if (end == 0) AddTriangle(mesh, centre, a, b);
        else AddTriangle(mesh, centre, b, a);
      }
    }
  }
  return mesh;
}

TriangleMesh MakeRod(const Vec3f& a, const Vec3f& b, float radius, int nSegments, int nRows) {
  RequireAtLeast("MakeRod", "nRows", nRows, 1);
  RequireAtMost("MakeRod", "nRows", nRows, 1 << 16);
  if (!((b - a).norm() > 1e-9f)) throw Error("MakeRod: the end points coincide");
  std::vector<Vec3f> path;
  path.reserve(size_t(nRows) + 1);
  for (int i = 0; i <= nRows; ++i) {
    const double s = double(i) / nRows;
    path.push_back((a.cast<double>() + s * (b - a).cast<double>()).cast<float>());
  }
  return MakeTube(path, radius, nSegments, true);
}

TriangleMesh MakeCylindricalSheet(float radius, float angleRad, float height, int nSegments, int nRows) {
  RequirePositive("MakeCylindricalSheet", "radius", radius);
  RequirePositive("MakeCylindricalSheet", "height", height);
  if (!(angleRad > 0 && angleRad < 2 * kPi))
    throw Error("MakeCylindricalSheet: angleRad must be in (0, 2pi) (got {})", angleRad);
  RequireAtLeast("MakeCylindricalSheet", "nSegments", nSegments, 1);
  RequireAtLeast("MakeCylindricalSheet", "nRows", nRows, 1);
  RequireAtMost("MakeCylindricalSheet", "nSegments", nSegments, 4096);
  RequireAtMost("MakeCylindricalSheet", "nRows", nRows, 4096);
  TriangleMesh mesh;
  const double r = radius, h = height;
  // Built facing outwards ((-Y) x (+X) = +Z at the middle), then flipped to face the axis.
  AddParametricGrid(mesh, nRows, nSegments, [&](int i, int j) {
    const double alpha = angleRad * (double(j) / nSegments - 0.5);
    const Vec3d n(std::sin(alpha), 0, std::cos(alpha));
    return SurfacePoint{r * n + Vec3d(0, 0.5 * h - h * i / nRows, 0), n, Vec2d(double(j) / nSegments, double(i) / nRows)};
  });
  FlipMesh(mesh);
  return mesh;
}

void TransformMesh(TriangleMesh& mesh, const Mat4d& transform) {
  const Mat3d linear = transform.topLeftCorner<3, 3>();
  const double det = linear.determinant();
  if (!(std::abs(det) > 1e-300) || !transform.allFinite())
    throw Error("TransformMesh: the transform is singular or not finite (det {})", det);
  const Mat3d normalMatrix = linear.inverse().transpose();
  for (Vec3f& p : mesh.positions) p = TransformPoint(transform, p.cast<double>()).cast<float>();
  for (Vec3f& n : mesh.normals) n = (normalMatrix * n.cast<double>()).normalized().cast<float>();
  if (det < 0)
    for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) std::swap(mesh.indices[t + 1], mesh.indices[t + 2]);
}

void FlipMesh(TriangleMesh& mesh) {
  for (Vec3f& n : mesh.normals) n = -n;
  for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) std::swap(mesh.indices[t + 1], mesh.indices[t + 2]);
}

void AppendMesh(TriangleMesh& dst, const TriangleMesh& src) {
  SMOE_CHECK_EQ(dst.normals.size(), dst.positions.size());
  SMOE_CHECK_EQ(src.normals.size(), src.positions.size());
  SMOE_CHECK_EQ(src.triangleMaterial.size(), src.TriangleCount());
  const size_t nDst = dst.positions.size(), nSrc = src.positions.size();
  auto mergeUv = [&](std::vector<Vec2f>& d, const std::vector<Vec2f>& s) {
    if (d.empty() && s.empty()) return;
    d.resize(nDst, Vec2f::Zero());
    if (s.empty()) d.resize(nDst + nSrc, Vec2f::Zero());
    else d.insert(d.end(), s.begin(), s.end());
  };
  mergeUv(dst.uv0, src.uv0);
  mergeUv(dst.uv1, src.uv1);
  dst.positions.insert(dst.positions.end(), src.positions.begin(), src.positions.end());
  dst.normals.insert(dst.normals.end(), src.normals.begin(), src.normals.end());
  const uint32_t offset = uint32_t(nDst);
  for (uint32_t i : src.indices) dst.indices.push_back(i + offset);
  dst.triangleMaterial.insert(dst.triangleMaterial.end(), src.triangleMaterial.begin(), src.triangleMaterial.end());
}

void SetMaterial(TriangleMesh& mesh, int material) { mesh.triangleMaterial.assign(mesh.TriangleCount(), material); }

Mat4d TranslationMatrix(const Vec3d& t) {
  Mat4d m = Mat4d::Identity();
  m.topRightCorner<3, 1>() = t;
  return m;
}

Mat4d RotationMatrix(const Vec3d& axis, double angleRad) {
  if (!(axis.norm() > 0) || !axis.allFinite()) throw Error("RotationMatrix: the axis must be non-zero and finite");
  Mat4d m = Mat4d::Identity();
  m.topLeftCorner<3, 3>() = Eigen::AngleAxisd(angleRad, axis.normalized()).toRotationMatrix();
  return m;
}

Mat4d ScaleMatrix(const Vec3d& s) {
  Mat4d m = Mat4d::Identity();
  m.topLeftCorner<3, 3>() = s.asDiagonal();
  return m;
}

}  // namespace smoe
