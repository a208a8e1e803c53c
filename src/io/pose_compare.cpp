// Pose comparison after a similarity alignment (pose_compare.h).
#include "smoe/io/pose_compare.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <Eigen/Geometry>

#include "smoe/core/error.h"

namespace smoe {
namespace {
double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}
}  // namespace

PoseComparison ComparePoses(const Dataset& a, const Dataset& b) {
  std::map<std::string, int> inB;
  for (size_t i = 0; i < b.frames.size(); ++i) inB.emplace(b.frames[i].name, int(i));
  std::vector<std::pair<int, int>> pairs;
  PoseComparison r;
  for (size_t i = 0; i < a.frames.size(); ++i) {
    const auto it = inB.find(a.frames[i].name);
    if (it == inB.end()) {
      ++r.unmatchedA;
      continue;
    }
    pairs.push_back({int(i), it->second});
  }
  r.unmatchedB = int(b.frames.size()) - int(pairs.size());
  const std::string names = fmt::format("'{}' and '{}'", a.sourceFile, b.sourceFile);
  if (pairs.size() < 3)
    throw Error("{} share {} frame names; comparing poses needs 3 or more views of the same name", names, pairs.size());
  Eigen::Matrix3Xd ca(3, Eigen::Index(pairs.size())), cb(3, Eigen::Index(pairs.size()));
  for (size_t k = 0; k < pairs.size(); ++k) {
    ca.col(Eigen::Index(k)) = a.frames[size_t(pairs[k].first)].camera.Center();
    cb.col(Eigen::Index(k)) = b.frames[size_t(pairs[k].second)].camera.Center();
  }
  // Degenerate centres (all on a line) leave the rotation about that line undetermined.
  const auto spreadOf = [](const Eigen::Matrix3Xd& c) {
    const Eigen::Matrix3Xd d = c.colwise() - c.rowwise().mean();
    return Eigen::JacobiSVD<Eigen::Matrix3Xd>(d).singularValues();
  };
  for (const Eigen::Matrix3Xd* c : {&ca, &cb}) {
    const Vec3d sv = spreadOf(*c);
    if (!(sv[1] > 1e-9 * std::max(1.0, sv[0])))
      throw Error("{}: the matched camera centres lie on a line; a similarity alignment needs them spread out", names);
  }
  const Mat4d t = Eigen::umeyama(cb, ca, /*with_scaling=*/true);
  const Mat3d sr = t.topLeftCorner<3, 3>();
  r.scale = std::cbrt(sr.determinant());
  r.rotation = sr / r.scale;
  r.translation = t.topRightCorner<3, 1>();
  std::vector<double> fromMean, errors, angles;
  const Vec3d mean = ca.rowwise().mean();
  for (size_t k = 0; k < pairs.size(); ++k) {
    const Camera& A = a.frames[size_t(pairs[k].first)].camera;
    const Camera& B = b.frames[size_t(pairs[k].second)].camera;
    PoseDifference d;
    d.name = a.frames[size_t(pairs[k].first)].name;
    d.centreError = (A.Center() - (r.scale * r.rotation * B.Center() + r.translation)).norm();
    const Mat3d rel = A.worldFromCamera.topLeftCorner<3, 3>().transpose() * r.rotation *
                      B.worldFromCamera.topLeftCorner<3, 3>();
    d.angleDeg = Eigen::AngleAxisd(rel).angle() * 180 / kPi;
    errors.push_back(d.centreError);
    angles.push_back(d.angleDeg);
    fromMean.push_back((A.Center() - mean).norm());
    r.frames.push_back(d);
  }
  r.spread = Median(fromMean);
  r.medianCentreError = Median(errors);
  r.maxCentreError = *std::max_element(errors.begin(), errors.end());
  r.medianAngleDeg = Median(angles);
  r.maxAngleDeg = *std::max_element(angles.begin(), angles.end());
  return r;
}

}  // namespace smoe
