// Oriented bounding boxes for smoe proxy --boxes (proxy_internal.h): axes from the eigenvectors
// of the covariance of the surface (uniform density over the triangles, Gottschalk, Lin and
// Manocha 1996, "OBBTree", SIGGRAPH, section 4), with a few face-normal frames as further
// candidates for surfaces whose covariance is isotropic (a cube), keeping the smallest box.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <optional>

#include "proxy_internal.h"

namespace smoe::proxy_detail {
namespace {

// Smallest-volume box over the candidate frames; thin sides count with minThickness so flat
// objects still compare by area.
struct BoxFit {
  Mat3d axes = Mat3d::Identity();
  Vec3d lo = Vec3d::Zero(), hi = Vec3d::Zero();
  double volume = std::numeric_limits<double>::infinity();
};

BoxFit FitInFrame(const std::vector<Vec3d>& points, const Mat3d& axes, double minThickness) {
  BoxFit fit;
  fit.axes = axes;
  fit.lo = Vec3d::Constant(std::numeric_limits<double>::infinity());
  fit.hi = -fit.lo;
  for (const Vec3d& p : points) {
    const Vec3d q = axes.transpose() * p;
    fit.lo = fit.lo.cwiseMin(q);
    fit.hi = fit.hi.cwiseMax(q);
  }
  fit.volume = 1.0;
  for (int i = 0; i < 3; ++i) fit.volume *= std::max(fit.hi[i] - fit.lo[i], minThickness);
  return fit;
}

// Completes a unit vector n and a direction u (not parallel to n) to an orthonormal frame.
std::optional<Mat3d> FrameFrom(const Vec3d& n, const Vec3d& u) {
  Vec3d e1 = u - u.dot(n) * n;
  if (!(e1.norm() > 1e-9)) return std::nullopt;
  e1.normalize();
  Mat3d axes;
  axes.col(0) = n;
  axes.col(1) = e1;
  axes.col(2) = n.cross(e1);
  return axes;
}

}  // namespace

TriangleMesh OrientedBox(const TriangleMesh& in, double minThickness) {
  TriangleMesh out;
  // Points of the surface (vertices of triangles), or all vertices of a triangle-free mesh.
  std::vector<Vec3d> points;
  if (in.indices.empty()) {
    for (const Vec3f& p : in.positions) points.push_back(p.cast<double>());
  } else {
    std::vector<bool> used(in.positions.size(), false);
    for (uint32_t i : in.indices) used[i] = true;
    for (size_t v = 0; v < in.positions.size(); ++v)
      if (used[v]) points.push_back(in.positions[v].cast<double>());
  }
  if (points.empty()) return out;
  // Moments about the first point keep the covariance accurate far from the origin.
  const Vec3d origin = points[0];

  // Covariance of the uniform density on the triangles (Gottschalk et al. 1996, eq. 2-4 in
  // second-moment form): for a triangle with corners p_i, centroid-free sum s = p0 + p1 + p2,
  // E[x x^T] = (sum_i p_i p_i^T + s s^T) / 12 and E[x] = s / 3.
  double totalArea = 0.0;
  Vec3d first = Vec3d::Zero();
  Mat3d second = Mat3d::Zero();
  std::vector<std::pair<double, size_t>> trianglesByArea;
  std::map<int32_t, double> materialArea;
  for (size_t t = 0; t < in.TriangleCount(); ++t) {
    const Vec3d a = in.positions[in.indices[3 * t]].cast<double>() - origin;
    const Vec3d b = in.positions[in.indices[3 * t + 1]].cast<double>() - origin;
    const Vec3d c = in.positions[in.indices[3 * t + 2]].cast<double>() - origin;
    const double area = 0.5 * (b - a).cross(c - a).norm();
    const Vec3d s = a + b + c;
    totalArea += area;
    first += area * s / 3.0;
    second += area * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose()) / 12.0;
    trianglesByArea.emplace_back(area, t);
    materialArea[in.triangleMaterial.empty() ? -1 : in.triangleMaterial[t]] += area;
  }
  Mat3d covariance;
  if (totalArea > 0.0 && std::isfinite(totalArea)) {
    const Vec3d mean = first / totalArea;
    covariance = second / totalArea - mean * mean.transpose();
  } else {
    // No area (lines, points): the covariance of the vertices.
    Vec3d mean = Vec3d::Zero();
    for (const Vec3d& p : points) mean += p - origin;
    mean /= double(points.size());
    covariance = Mat3d::Zero();
    for (const Vec3d& p : points) covariance += (p - origin - mean) * (p - origin - mean).transpose();
    covariance /= double(points.size());
  }

  // Candidates: the world axes (first, so an axis-aligned box wins ties and comes out exact),
  // the principal axes, and frames from the normals of the largest triangles (an isotropic
  // covariance, as for a cube, leaves the principal axes arbitrary).
  std::vector<Mat3d> candidates{Mat3d::Identity()};
  Eigen::SelfAdjointEigenSolver<Mat3d> solver(covariance);
  if (solver.info() == Eigen::Success && solver.eigenvectors().allFinite()) candidates.push_back(solver.eigenvectors());
  std::sort(trianglesByArea.begin(), trianglesByArea.end(),
            [](const auto& x, const auto& y) { return x.first > y.first || (x.first == y.first && x.second < y.second); });
  std::vector<Vec3d> normalsUsed;
  for (const auto& [area, t] : trianglesByArea) {
    if (normalsUsed.size() >= 8 || !(area > 0.0)) break;
    const Vec3d a = in.positions[in.indices[3 * t]].cast<double>();
    const Vec3d b = in.positions[in.indices[3 * t + 1]].cast<double>();
    const Vec3d c = in.positions[in.indices[3 * t + 2]].cast<double>();
    const Vec3d n = (b - a).cross(c - a).normalized();
    if (!n.allFinite()) continue;
    bool seen = false;
    for (const Vec3d& m : normalsUsed) seen = seen || std::abs(m.dot(n)) > 0.9999;
    if (seen) continue;
    normalsUsed.push_back(n);
    // In-plane axis: each edge (a box face's triangle has two along the box's axes), and the
    // principal direction of the projected covariance.
    for (const Vec3d& edge : std::initializer_list<Vec3d>{b - a, c - b, a - c})
      if (auto f = FrameFrom(n, edge)) candidates.push_back(*f);
    const Mat3d project = Mat3d::Identity() - n * n.transpose();
    Eigen::SelfAdjointEigenSolver<Mat3d> planar(project * covariance * project);
    if (planar.info() == Eigen::Success)
      if (auto f = FrameFrom(n, planar.eigenvectors().col(2))) candidates.push_back(*f);
  }

  std::vector<Vec3d> local(points.size());
  for (size_t i = 0; i < points.size(); ++i) local[i] = points[i] - origin;
  BoxFit best;
  for (const Mat3d& axes : candidates) {
    const BoxFit fit = FitInFrame(local, axes, minThickness);
    if (fit.volume < best.volume * (1.0 - 1e-9)) best = fit;
  }

  Vec3d center = 0.5 * (best.lo + best.hi);
  Vec3d half = 0.5 * (best.hi - best.lo);
  for (int i = 0; i < 3; ++i) half[i] = std::max(half[i], 0.5 * minThickness);
  center = origin + best.axes * center;

  // Majority material by area (ties to the smaller index); a box has one material.
  int32_t material = -1;
  double materialBest = -1.0;
  for (const auto& [m, area] : materialArea)
    if (area > materialBest) {
      materialBest = area;
      material = m;
    }

  const bool withUv0 = !in.uv0.empty(), withUv1 = !in.uv1.empty();
  const std::array<Vec2f, 4> quadUv{Vec2f(0, 1), Vec2f(1, 1), Vec2f(1, 0), Vec2f(0, 0)};
  for (int axis = 0; axis < 3; ++axis)
    for (int sign = -1; sign <= 1; sign += 2) {
      const int j = (axis + 1) % 3, k = (axis + 2) % 3;
      const Vec3d n = double(sign) * best.axes.col(axis);
      const Vec3d fc = center + n * half[axis];
      const Vec3d ej = best.axes.col(j) * half[j], ek = best.axes.col(k) * half[k];
      std::array<Vec3d, 4> corners{fc - ej - ek, fc + ej - ek, fc + ej + ek, fc - ej + ek};
      // Counter-clockwise seen from outside (glTF front faces).
      if ((corners[1] - corners[0]).cross(corners[2] - corners[0]).dot(n) < 0.0) std::swap(corners[1], corners[3]);
      const uint32_t base = uint32_t(out.positions.size());
      for (int c = 0; c < 4; ++c) {
        out.positions.push_back(corners[c].cast<float>());
        out.normals.push_back(n.cast<float>());
        if (withUv0) out.uv0.push_back(quadUv[c]);
        if (withUv1) out.uv1.push_back(quadUv[c]);
      }
      out.indices.insert(out.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
      out.triangleMaterial.insert(out.triangleMaterial.end(), {material, material});
    }
  return out;
}

}  // namespace smoe::proxy_detail
