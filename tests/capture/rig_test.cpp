#include "smoe/capture/rig.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <set>
#include <tuple>

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"

namespace smoe {
namespace {

constexpr double kDeg = kPi / 180.0;

Vec3d Position(const Mat4d& m) { return m.topRightCorner<3, 1>(); }
Vec3d Forward(const Mat4d& m) { return -m.block<3, 1>(0, 2); }

RigParams Params(RigType type) {
  RigParams p;
  p.type = type;
  p.width = 32;
  p.height_px = 24;
  return p;
}

// Rig pose used by the pose tests: off-centre, rotated, scaled.
RigParams Posed(RigParams p) {
  p.center = Vec3d(0.5, -1.0, 2.0);
  p.rotationDeg = Vec3d(20, -35, 70);
  p.scale = 1.7;
  p.radius = 3.0;
  return p;
}

std::string ErrorOf(const RigParams& p, const std::optional<Bounds3f>& b = std::nullopt) {
  try {
    MakeRig(p, b);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

double MinDistance(const Vec3d& p, const std::vector<Mat4d>& poses) {
  double best = 1e300;
  for (const Mat4d& m : poses) best = std::min(best, (Position(m) - p).norm());
  return best;
}

void ExpectRigid(const std::vector<Mat4d>& poses) {
  for (size_t i = 0; i < poses.size(); ++i) {
    const Mat3d r = poses[i].topLeftCorner<3, 3>();
    EXPECT_LT((r.transpose() * r - Mat3d::Identity()).norm(), 1e-12) << "camera " << i;
    EXPECT_NEAR(r.determinant(), 1.0, 1e-12) << "camera " << i;
    EXPECT_EQ(poses[i].row(3), Eigen::RowVector4d(0, 0, 0, 1)) << "camera " << i;
  }
}

TEST(Rig, TypeNamesRoundTrip) {
  for (RigType t : {RigType::Plane, RigType::Cuboid, RigType::Cylinder, RigType::Sphere, RigType::Random, RigType::Orbit})
    EXPECT_EQ(ParseRigType(RigTypeName(t)), t);
  try {
    ParseRigType("donut");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("donut"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("cylinder"), std::string::npos);
  }
}

TEST(Rig, CountsAndSplits) {
  struct Case {
    RigParams p;
    int64_t train;
  };
  std::vector<Case> cases;
  auto add = [&](RigParams p, int64_t n) { cases.push_back({p, n}); };
  RigParams p = Params(RigType::Plane);
  add(p, 25);
  p.gridX = 4, p.gridY = 3;
  add(p, 12);
  p = Params(RigType::Cuboid);
  add(p, 54);
  p.gridX = 2, p.gridY = 5;
  add(p, 60);
  p = Params(RigType::Cylinder);
  add(p, 36);
  p.rings = 2, p.perRing = 8;
  add(p, 16);
  p = Params(RigType::Sphere);
  add(p, 42);
  for (int level = 0; level <= 3; ++level) {
    p.subdiv = level;
    add(p, std::vector<int64_t>{12, 42, 162, 642}[size_t(level)]);
  }
  p.subdiv = -1, p.count = 77;
  add(p, 77);
  p = Params(RigType::Random);
  add(p, 100);
  p.count = 33;
  add(p, 33);
  p = Params(RigType::Orbit);
  add(p, 120);
  p.count = 9;
  add(p, 9);
  for (int holdout : {0, 1, 5}) {
    for (Case c : cases) {
      c.p.holdout = holdout;
      const Dataset ds = MakeRig(c.p);
      const std::string what = RigTypeName(c.p.type) + " holdout " + std::to_string(holdout);
      ASSERT_EQ(int64_t(ds.frames.size()), c.train + holdout) << what;
      ASSERT_EQ(int64_t(ds.trainFiles.size()), c.train) << what;
      ASSERT_EQ(int64_t(ds.testFiles.size()), holdout) << what;
      EXPECT_EQ(ds.valFiles, ds.testFiles) << what;
      for (int64_t i = 0; i < c.train; ++i) EXPECT_EQ(ds.trainFiles[size_t(i)], ds.frames[size_t(i)].filePath);
      for (int i = 0; i < holdout; ++i) EXPECT_EQ(ds.testFiles[size_t(i)], ds.frames[size_t(c.train + i)].filePath);
      EXPECT_EQ(int64_t(RigPoses(c.p, std::nullopt, false).size()), c.train) << what;
      EXPECT_EQ(int(RigPoses(c.p, std::nullopt, true).size()), holdout) << what;
      EXPECT_EQ(ds.rig["cameras"], c.train) << what;
      EXPECT_EQ(ds.rig["holdout"], holdout) << what;
    }
  }
}

TEST(Rig, FramePathsAndDatasetFields) {
  RigParams p = Params(RigType::Sphere);
  p.subdiv = 0;
  p.holdout = 2;
  Dataset ds = MakeRig(p);
  EXPECT_EQ(ds.frames[0].filePath, "images/0000.png");
  EXPECT_EQ(ds.frames[0].name, "0000");
  EXPECT_EQ(ds.frames[13].filePath, "images/0013.png");
  EXPECT_EQ(ds.frames[13].depthPath, "depth/0013.exr");
  EXPECT_EQ(ds.frames[13].objectIdPath, "ids/0013.png");
  EXPECT_EQ(ds.testFiles, (std::vector<std::string>{"images/0012.png", "images/0013.png"}));
  EXPECT_EQ(ds.depthType, DepthType::Planar);
  EXPECT_EQ(ds.depthUnit, 1.0);
  EXPECT_EQ(ds.format, DatasetFormat::Transforms);
  const Camera& c = ds.frames[3].camera;
  EXPECT_EQ(c.width, 32);
  EXPECT_EQ(c.height, 24);
  EXPECT_EQ(c.cx, 16);
  EXPECT_EQ(c.cy, 12);
  EXPECT_EQ(c.fx, c.fy);
  c.Validate("rig camera");

  // More than 10,000 frames need a fifth digit.
  p.subdiv = -1;
  p.count = 10000;
  p.holdout = 1;
  ds = MakeRig(p);
  EXPECT_EQ(ds.frames[0].filePath, "images/00000.png");
  EXPECT_EQ(ds.frames[10000].filePath, "images/10000.png");
  std::set<std::string> unique;
  for (const Frame& f : ds.frames) unique.insert(f.filePath);
  EXPECT_EQ(unique.size(), ds.frames.size());
}

TEST(Rig, InwardCamerasLookAtTheCentre) {
  std::vector<RigParams> rigs;
  RigParams p = Posed(Params(RigType::Sphere));
  p.inward = true;
  rigs.push_back(p);
  p.count = 200;
  rigs.push_back(p);
  p = Posed(Params(RigType::Orbit));
  rigs.push_back(p);
  p.elevationDeg = 30;
  rigs.push_back(p);
  p = Posed(Params(RigType::Random));
  p.jitterDeg = 0;
  rigs.push_back(p);
  for (RigParams r : rigs) {
    r.holdout = 7;
    for (bool holdout : {false, true}) {
      const auto poses = RigPoses(r, std::nullopt, holdout);
      for (size_t i = 0; i < poses.size(); ++i) {
        const Vec3d toCentre = (*r.center - Position(poses[i])).normalized();
        EXPECT_GT(Forward(poses[i]).dot(toCentre), 1 - 1e-9) << RigTypeName(r.type) << " camera " << i;
      }
    }
  }
}

TEST(Rig, OutwardCamerasLookAway) {
  for (int count : {0, 300}) {
    RigParams p = Posed(Params(RigType::Sphere));
    p.count = count;
    p.holdout = 5;
    for (bool holdout : {false, true})
      for (const Mat4d& m : RigPoses(p, std::nullopt, holdout)) {
        const Vec3d away = (Position(m) - *p.center).normalized();
        EXPECT_GT(Forward(m).dot(away), 1 - 1e-9);
      }
  }
}

TEST(Rig, SphereCamerasLieOnTheScaledSphere) {
  for (int count : {0, 1, 2, 250}) {
    RigParams p = Posed(Params(RigType::Sphere));
    p.count = count;
    p.holdout = 3;
    for (bool holdout : {false, true})
      for (const Mat4d& m : RigPoses(p, std::nullopt, holdout))
        EXPECT_NEAR((Position(m) - *p.center).norm(), 3.0 * 1.7, 1e-12);
  }
}

TEST(Rig, CylinderCamerasLookHorizontallyAtTheAxis) {
  for (bool inward : {false, true}) {
    RigParams p = Posed(Params(RigType::Cylinder));
    p.rings = 4;
    p.perRing = 7;
    p.height = 2.0;
    p.inward = inward;
    p.holdout = 21;
    const Mat3d rot = EulerXYZ(p.rotationDeg);
    std::set<long> heights;
    for (bool holdout : {false, true}) {
      for (const Mat4d& m : RigPoses(p, std::nullopt, holdout)) {
        const Vec3d local = rot.transpose() * (Position(m) - *p.center) / p.scale;
        const Vec3d fLocal = rot.transpose() * Forward(m);
        EXPECT_NEAR(std::hypot(local.x(), local.z()), 3.0, 1e-12);
        EXPECT_LE(std::abs(local.y()), 1.0 + 1e-12);
        EXPECT_NEAR(fLocal.y(), 0.0, 1e-12);
        const Vec3d radial = Vec3d(local.x(), 0, local.z()).normalized();
        EXPECT_GT(fLocal.dot(inward ? -radial : radial), 1 - 1e-9);
        if (!holdout) heights.insert(std::lround(local.y() * 1e6));
      }
    }
    EXPECT_EQ(heights, (std::set<long>{-1000000, -333333, 333333, 1000000}));
  }
}

TEST(Rig, PlaneGridIsParallelAndSpaced) {
  for (bool inward : {false, true}) {
    RigParams p = Posed(Params(RigType::Plane));
    p.gridX = 4;
    p.gridY = 3;
    p.baseline = 0.25;
    p.inward = inward;
    const Mat3d rot = EulerXYZ(p.rotationDeg);
    const auto poses = RigPoses(p, std::nullopt, false);
    ASSERT_EQ(poses.size(), 12u);
    for (size_t i = 0; i < poses.size(); ++i) {
      const Vec3d local = rot.transpose() * (Position(poses[i]) - *p.center) / p.scale;
      const Vec3d expected((double(i % 4) - 1.5) * 0.25, (1.0 - double(i / 4)) * 0.25, 3.0);
      EXPECT_LT((local - expected).norm(), 1e-12) << "camera " << i;
      EXPECT_GT(Forward(poses[i]).dot(rot * Vec3d(0, 0, inward ? -1 : 1)), 1 - 1e-12);
      // Parallel cameras share one orientation.
      EXPECT_LT((poses[i].topLeftCorner<3, 3>() - poses[0].topLeftCorner<3, 3>()).norm(), 1e-12);
    }
    // Inward: image right is the rig's +X and up its +Y, so rows run top to bottom.
    const Vec3d right = poses[0].col(0).head<3>(), up = poses[0].col(1).head<3>();
    if (inward) {
      EXPECT_GT(right.dot(rot * Vec3d::UnitX()), 1 - 1e-12);
    }
    EXPECT_GT(up.dot(rot * Vec3d::UnitY()), 1 - 1e-12);
  }
}

TEST(Rig, PlaneHoldoutAtCellCentres) {
  RigParams p = Params(RigType::Plane);
  p.gridX = 5;
  p.gridY = 4;
  p.baseline = 0.2;
  p.holdout = 12;  // all 4 x 3 cells
  const auto train = RigPoses(p, std::nullopt, false);
  const auto test = RigPoses(p, std::nullopt, true);
  std::set<std::pair<long, long>> cells;
  for (const Mat4d& m : test) {
    const Vec3d c = Position(m);
    EXPECT_NEAR(c.z(), 1.0, 1e-12);
    // The four training cameras around the cell are at +-baseline/2.
    for (double dx : {-0.1, 0.1})
      for (double dy : {-0.1, 0.1}) EXPECT_LT(MinDistance(c + Vec3d(dx, dy, 0), train), 1e-12);
    EXPECT_NEAR(MinDistance(c, train), std::sqrt(0.02), 1e-12);
    cells.insert({std::lround(c.x() * 100), std::lround(c.y() * 100)});
  }
  EXPECT_EQ(cells.size(), 12u);

  // Fewer holdout cameras are spread over the cells, deterministically.
  p.holdout = 3;
  const auto few = RigPoses(p, std::nullopt, true);
  EXPECT_EQ(few, RigPoses(p, std::nullopt, true));
  EXPECT_GT((Position(few[0]) - Position(few[2])).norm(), 0.3);

  // A single row has midpoints along it only.
  p.gridY = 1;
  p.holdout = 4;
  for (const Mat4d& m : RigPoses(p, std::nullopt, true)) {
    EXPECT_NEAR(Position(m).y(), 0.0, 1e-12);
    EXPECT_NEAR(MinDistance(Position(m), RigPoses(p, std::nullopt, false)), 0.1, 1e-12);
  }
}

TEST(Rig, CuboidFacesAndNormals) {
  for (bool inward : {false, true}) {
    RigParams p = Posed(Params(RigType::Cuboid));
    p.gridX = 3;
    p.gridY = 2;
    p.inward = inward;
    p.holdout = 12;  // 6 faces x 2 cells
    const Mat3d rot = EulerXYZ(p.rotationDeg);
    const Vec3d normals[6] = {Vec3d::UnitX(), -Vec3d::UnitX(), Vec3d::UnitY(), -Vec3d::UnitY(), Vec3d::UnitZ(), -Vec3d::UnitZ()};
    for (bool holdout : {false, true}) {
      const auto poses = RigPoses(p, std::nullopt, holdout);
      const size_t perFace = holdout ? 2 : 6;
      ASSERT_EQ(poses.size(), 6 * perFace);
      for (size_t i = 0; i < poses.size(); ++i) {
        const Vec3d n = normals[i / perFace];
        const Vec3d local = rot.transpose() * (Position(poses[i]) - *p.center) / p.scale;
        EXPECT_NEAR(local.dot(n), 3.0, 1e-12) << "camera " << i;
        // Default baseline 2 r / 3: the grid stays inside the face.
        EXPECT_LE(local.cwiseAbs().maxCoeff(), 3.0 + 1e-12);
        EXPECT_GT(Forward(poses[i]).dot(rot * (inward ? -n : n)), 1 - 1e-12) << "camera " << i;
      }
    }
  }
}

TEST(Rig, CylinderAndOrbitHoldoutBetweenCameras) {
  RigParams p = Params(RigType::Orbit);
  p.count = 10;
  p.holdout = 10;
  auto train = RigPoses(p, std::nullopt, false);
  auto test = RigPoses(p, std::nullopt, true);
  const double chordHalf = 2 * std::sin(kPi / 20);  // distance to the two neighbours at 18 degrees
  for (size_t i = 0; i < test.size(); ++i) {
    const Vec3d c = Position(test[i]);
    EXPECT_NEAR(c.norm(), 1.0, 1e-12);
    EXPECT_NEAR(MinDistance(c, train), chordHalf, 1e-12);
    // Midway between consecutive training cameras i and i + 1.
    const Vec3d mid = (Position(train[i]) + Position(train[(i + 1) % 10])).normalized();
    EXPECT_LT((c - mid).norm(), 1e-12);
  }

  p = Params(RigType::Cylinder);
  p.rings = 3;
  p.perRing = 6;
  p.height = 1.0;
  p.holdout = 12;  // all 2 x 6 cells
  train = RigPoses(p, std::nullopt, false);
  test = RigPoses(p, std::nullopt, true);
  std::set<long> heights;
  for (const Mat4d& m : test) {
    const Vec3d c = Position(m);
    heights.insert(std::lround(c.y() * 1000));
    EXPECT_GT(MinDistance(c, train), 0.2);
  }
  EXPECT_EQ(heights, (std::set<long>{-250, 250}));
}

TEST(Rig, HoldoutNeverCoincidesWithTraining) {
  for (RigType t : {RigType::Plane, RigType::Cuboid, RigType::Cylinder, RigType::Sphere, RigType::Random, RigType::Orbit}) {
    for (int holdout : {1, 7}) {
      RigParams p = Posed(Params(t));
      p.holdout = holdout;
      const auto train = RigPoses(p, std::nullopt, false);
      const auto test = RigPoses(p, std::nullopt, true);
      ASSERT_EQ(int(test.size()), holdout);
      for (size_t i = 0; i < test.size(); ++i) {
        EXPECT_GT(MinDistance(Position(test[i]), train), 1e-3) << RigTypeName(t) << " holdout " << i;
        for (size_t j = 0; j < i; ++j)
          EXPECT_GT((Position(test[i]) - Position(test[j])).norm(), 1e-3) << RigTypeName(t) << " holdout " << i;
      }
    }
  }
}

TEST(Rig, SphereHoldoutDiffersFromTraining) {
  for (int count : {0, 100}) {
    RigParams p = Params(RigType::Sphere);
    p.count = count;
    p.holdout = count ? 100 : 20;
    const auto train = RigPoses(p, std::nullopt, false);
    const auto test = RigPoses(p, std::nullopt, true);
    // Well inside the lattice spacing (~ sqrt(4 pi / n)).
    const double spacing = std::sqrt(4 * kPi / double(train.size()));
    for (const Mat4d& m : test) EXPECT_GT(MinDistance(Position(m), train), 0.15 * spacing);
  }
}

TEST(Rig, RigPoseAppliesRotationScaleAndCentre) {
  for (RigType t : {RigType::Plane, RigType::Cuboid, RigType::Cylinder, RigType::Sphere, RigType::Random, RigType::Orbit}) {
    RigParams base = Params(t);
    base.radius = 3.0;
    base.holdout = 2;
    const RigParams posed = Posed(base);
    const Mat3d rot = EulerXYZ(posed.rotationDeg);
    for (bool holdout : {false, true}) {
      const auto a = RigPoses(base, std::nullopt, holdout);
      const auto b = RigPoses(posed, std::nullopt, holdout);
      ASSERT_EQ(a.size(), b.size());
      for (size_t i = 0; i < a.size(); ++i) {
        EXPECT_LT((Position(b[i]) - (*posed.center + posed.scale * rot * Position(a[i]))).norm(), 1e-12)
            << RigTypeName(t) << " camera " << i;
        EXPECT_LT((b[i].topLeftCorner<3, 3>() - rot * a[i].topLeftCorner<3, 3>()).norm(), 1e-9)
            << RigTypeName(t) << " camera " << i;
      }
    }
  }
}

TEST(Rig, EulerXYZRotatesXThenYThenZ) {
  const Mat3d r = EulerXYZ(Vec3d(90, 0, 90));
  // X by 90 takes +Y to +Z; Z by 90 then leaves +Z.
  EXPECT_LT((r * Vec3d::UnitY() - Vec3d::UnitZ()).norm(), 1e-15);
  // +X: X leaves it, Z by 90 takes it to +Y.
  EXPECT_LT((r * Vec3d::UnitX() - Vec3d::UnitY()).norm(), 1e-15);
  EXPECT_LT((EulerXYZ(Vec3d(0, 90, 0)) * Vec3d::UnitZ() - Vec3d::UnitX()).norm(), 1e-15);
}

TEST(Rig, PosesAreRigidIncludingPoles) {
  for (RigType t : {RigType::Plane, RigType::Cuboid, RigType::Cylinder, RigType::Sphere, RigType::Random, RigType::Orbit}) {
    for (bool inward : {false, true}) {
      RigParams p = Posed(Params(t));
      p.inward = inward;
      p.holdout = 3;
      if (t == RigType::Sphere) p.subdiv = 2;  // has vertices on the poles
      ExpectRigid(RigPoses(p, std::nullopt, false));
      ExpectRigid(RigPoses(p, std::nullopt, true));
    }
  }
  // Straight up and down: image right stays +X (rig frame).
  RigParams p = Params(RigType::Sphere);
  p.subdiv = 0;
  const auto poses = RigPoses(p, std::nullopt, false);
  for (size_t i : {size_t(0), size_t(11)}) {
    EXPECT_NEAR(std::abs(Forward(poses[i]).y()), 1.0, 1e-12);
    EXPECT_NEAR(poses[i](0, 0), 1.0, 1e-12);
  }
}

TEST(Rig, PosesMatchLookAt) {
  for (RigType t : {RigType::Plane, RigType::Cuboid, RigType::Cylinder, RigType::Sphere, RigType::Random, RigType::Orbit}) {
    RigParams p = Posed(Params(t));
    p.holdout = 4;
    const Vec3d up = EulerXYZ(p.rotationDeg) * Vec3d::UnitY();
    for (bool holdout : {false, true})
      for (const Mat4d& m : RigPoses(p, std::nullopt, holdout)) {
        if (std::abs(Forward(m).dot(up)) > 0.999) continue;  // straight up/down use +-Z as up
        EXPECT_LT((m - LookAt(Position(m), Position(m) + Forward(m), up)).norm(), 1e-12) << RigTypeName(t);
      }
  }
}

TEST(Rig, RandomRigIsSeededAndInTheShell) {
  RigParams p = Posed(Params(RigType::Random));
  p.count = 500;
  p.holdout = 50;
  p.seed = 11;
  const auto a = RigPoses(p, std::nullopt, false);
  EXPECT_EQ(a, RigPoses(p, std::nullopt, false));
  const auto h = RigPoses(p, std::nullopt, true);
  for (const Mat4d& m : h) EXPECT_GT(MinDistance(Position(m), a), 0.0);
  RigParams q = p;
  q.seed = 12;
  const auto b = RigPoses(q, std::nullopt, false);
  int same = 0;
  for (size_t i = 0; i < a.size(); ++i) same += (Position(a[i]) - Position(b[i])).norm() < 1e-9;
  EXPECT_EQ(same, 0);

  double maxJitter = 0, minR = 1e9, maxR = 0, meanR3 = 0;
  for (const auto* poses : {&a, &h})
    for (const Mat4d& m : *poses) {
      const Vec3d rel = Position(m) - *p.center;
      const double r = rel.norm() / (p.scale * 3.0);
      minR = std::min(minR, r);
      maxR = std::max(maxR, r);
      meanR3 += r * r * r;
      maxJitter = std::max(maxJitter, std::acos(std::clamp(Forward(m).dot(-rel.normalized()), -1.0, 1.0)));
    }
  meanR3 /= double(a.size() + h.size());
  EXPECT_GE(minR, 0.8 - 1e-12);
  EXPECT_LE(maxR, 1.2 + 1e-12);
  // Uniform in volume: r^3 is uniform on [0.512, 1.728], mean 1.12.
  EXPECT_NEAR(meanR3, 1.12, 0.05);
  EXPECT_LE(maxJitter, 2.0 * kDeg + 1e-9);
  EXPECT_GT(maxJitter, 1.5 * kDeg);
}

TEST(Rig, IdenticalForAnyThreadCount) {
  for (RigType t : {RigType::Sphere, RigType::Random, RigType::Cylinder, RigType::Plane}) {
    RigParams p = Posed(Params(t));
    if (t == RigType::Sphere || t == RigType::Random) p.count = 20000;
    if (t == RigType::Plane) p.gridX = p.gridY = 150;
    if (t == RigType::Cylinder) p.rings = 100, p.perRing = 200;
    const auto all = RigPoses(p, std::nullopt, false);
    ThreadLimit one(1);
    EXPECT_EQ(all, RigPoses(p, std::nullopt, false)) << RigTypeName(t);
  }
}

TEST(Rig, IcosphereVertices) {
  for (int level = 0; level <= 3; ++level) {
    const auto v = IcosphereVertices(level);
    ASSERT_EQ(v.size(), size_t(10 * (1 << (2 * level)) + 2));
    double minDist = 1e9;
    for (size_t i = 0; i < v.size(); ++i) {
      EXPECT_NEAR(v[i].norm(), 1.0, 1e-14);
      for (size_t j = i + 1; j < v.size(); ++j) minDist = std::min(minDist, (v[i] - v[j]).norm());
    }
    // No duplicated midpoints: the closest pair is an edge of the subdivided mesh.
    EXPECT_GT(minDist, 0.5 * 1.0515 / (1 << level));
  }
  // Poles on +-Y; the level-0 rings at y = +-1/sqrt 5 (Blender's icosphere).
  const auto v = IcosphereVertices(0);
  EXPECT_EQ(v[0], Vec3d(0, -1, 0));
  EXPECT_EQ(v[11], Vec3d(0, 1, 0));
  for (int i = 1; i <= 10; ++i) EXPECT_NEAR(std::abs(v[size_t(i)].y()), 1 / std::sqrt(5.0), 1e-15);
  EXPECT_THROW(IcosphereVertices(-1), Error);
}

TEST(Rig, FibonacciSphere) {
  const auto v = FibonacciSphere(1000);
  Vec3d mean = Vec3d::Zero();
  for (const Vec3d& p : v) {
    EXPECT_NEAR(p.norm(), 1.0, 1e-12);
    mean += p;
  }
  EXPECT_LT((mean / 1000).norm(), 1e-3);
  EXPECT_NEAR(v.front().y(), 1 - 1.0 / 1000, 1e-15);
  const auto t = FibonacciSphere(1000, 0.3);
  const double c = std::cos(0.3), sn = std::sin(0.3);
  for (size_t i = 0; i < v.size(); ++i)
    EXPECT_LT((t[i] - Vec3d(c * v[i].x() - sn * v[i].z(), v[i].y(), sn * v[i].x() + c * v[i].z())).norm(), 1e-9);
  EXPECT_THROW(FibonacciSphere(0), Error);
}

TEST(Rig, DefaultsFromSceneBounds) {
  Bounds3f b;
  b.Extend(Vec3f(-1, 0, -2));
  b.Extend(Vec3f(3, 2, 2));  // centre (1, 1, 0), half-diagonal 3
  RigParams p = Params(RigType::Sphere);
  p.inward = true;
  Dataset ds = MakeRig(p, b);
  EXPECT_NEAR(ds.rig["radius"].get<double>(), 7.5, 1e-6);
  EXPECT_EQ(ds.rig["center"], nlohmann::json::array({1.0, 1.0, 0.0}));
  const double fov = 2 * std::asin(1.05 / 2.5);
  EXPECT_NEAR(ds.rig["fov_deg"].get<double>(), fov / kDeg, 1e-9);
  EXPECT_NEAR(ds.frames[0].camera.fy, 12 / std::tan(fov / 2), 1e-9);
  for (const Frame& f : ds.frames) EXPECT_NEAR((f.camera.Center() - Vec3d(1, 1, 0)).norm(), 7.5, 1e-6);
  EXPECT_TRUE(ds.rig.contains("scene_bounds"));

  // The radius given: the bounding sphere is framed from there (clamped when inside it).
  p.radius = 6.3;
  EXPECT_NEAR(MakeRig(p, b).rig["fov_deg"].get<double>(), 2 * std::asin(3 * 1.05 / 6.3) / kDeg, 1e-9);
  p.radius = 2.0;
  EXPECT_EQ(MakeRig(p, b).rig["fov_deg"].get<double>(), 120.0);
  // Scale moves the cameras, so the framing distance too.
  p.radius = 3.0;
  p.scale = 2.1;
  EXPECT_NEAR(MakeRig(p, b).rig["fov_deg"].get<double>(), 2 * std::asin(3 * 1.05 / 6.3) / kDeg, 1e-9);
  // Random rigs frame from their nearest camera distance.
  RigParams r = Params(RigType::Random);
  r.radius = 10.0;
  EXPECT_NEAR(MakeRig(r, b).rig["fov_deg"].get<double>(), 2 * std::asin(3 * 1.05 / 8.0) / kDeg, 1e-9);
  // Outward cameras: 60 degrees; the centre given overrides the scene's.
  p = Params(RigType::Cylinder);
  p.center = Vec3d(0, 0, 0);
  ds = MakeRig(p, b);
  EXPECT_EQ(ds.rig["fov_deg"].get<double>(), 60.0);
  EXPECT_EQ(ds.rig["center"], nlohmann::json::array({0.0, 0.0, 0.0}));
  EXPECT_NEAR(ds.rig["height"].get<double>(), 7.5, 1e-6);

  // Without a scene: radius 1, centre 0, inward fov as for a scene of radius 1 / 2.5.
  p = Params(RigType::Orbit);
  ds = MakeRig(p);
  EXPECT_EQ(ds.rig["radius"].get<double>(), 1.0);
  EXPECT_EQ(ds.rig["center"], nlohmann::json::array({0.0, 0.0, 0.0}));
  EXPECT_NEAR(ds.rig["fov_deg"].get<double>(), fov / kDeg, 1e-9);
  EXPECT_FALSE(ds.rig.contains("scene_bounds"));

  EXPECT_NE(ErrorOf(p, Bounds3f()).find("empty"), std::string::npos);
}

TEST(Rig, FisheyeIntrinsics) {
  RigParams p = Params(RigType::Sphere);
  p.camera = CameraModel::Equidistant;
  Dataset ds = MakeRig(p);
  const Camera& c = ds.frames[0].camera;
  EXPECT_EQ(c.model, CameraModel::Equidistant);
  EXPECT_DOUBLE_EQ(c.fisheyeFov, kPi);
  EXPECT_DOUBLE_EQ(c.fx * kPi / 2, 12.0);  // image circle fits the 24-pixel side
  EXPECT_EQ(c.fx, c.fy);
  EXPECT_EQ(ds.depthType, DepthType::Euclidean);
  EXPECT_EQ(ds.rig["fisheye_fov_deg"].get<double>(), 180.0);
  c.Validate("fisheye rig camera");

  p.camera = CameraModel::Equisolid;
  p.fovDeg = 120;
  ds = MakeRig(p);
  EXPECT_NEAR(2 * ds.frames[0].camera.fx * std::sin(kPi / 6), 12.0, 1e-12);
  EXPECT_NEAR(ds.frames[0].camera.fisheyeFov, 2 * kPi / 3, 1e-15);
  EXPECT_EQ(ds.rig["camera"], "equisolid");
}

TEST(Rig, RigJsonRecordsResolvedParameters) {
  RigParams p = Params(RigType::Plane);
  p.gridX = 3;
  p.gridY = 2;
  p.radius = 2.0;
  Dataset ds = MakeRig(p);
  EXPECT_EQ(ds.rig["type"], "plane");
  EXPECT_EQ(ds.rig["grid"], nlohmann::json::array({3, 2}));
  EXPECT_NEAR(ds.rig["baseline"].get<double>(), 2.0 / 3, 1e-15);
  EXPECT_EQ(ds.rig["inward"], false);
  EXPECT_EQ(ds.rig["resolution"], nlohmann::json::array({32, 24}));
  EXPECT_FALSE(ds.rig.contains("seed"));

  p = Params(RigType::Random);
  p.seed = 5;
  ds = MakeRig(p);
  EXPECT_EQ(ds.rig["seed"], 5);
  EXPECT_EQ(ds.rig["count"], 100);
  EXPECT_EQ(ds.rig["inward"], true);
  EXPECT_EQ(ds.rig["shell"], nlohmann::json::array({0.8, 1.2}));

  p = Params(RigType::Sphere);
  EXPECT_EQ(MakeRig(p).rig["subdiv"], 1);
  EXPECT_EQ(MakeRig(p).rig["lattice"], "icosphere");
}

TEST(Rig, ValidateNamesTheField) {
  struct Case {
    std::function<void(RigParams&)> set;
    std::string expect;
  };
  const std::vector<Case> cases = {
      {[](RigParams& p) { p.radius = -1; }, "--radius"},
      {[](RigParams& p) { p.radius = std::nan(""); }, "--radius"},
      {[](RigParams& p) { p.fovDeg = 180; }, "--fov"},
      {[](RigParams& p) { p.fovDeg = 0; }, "--fov"},
      {[](RigParams& p) { p.camera = CameraModel::Equisolid, p.fovDeg = 200; }, "--fov"},
      {[](RigParams& p) { p.width = 0; }, "--res"},
      {[](RigParams& p) { p.height_px = -4; }, "--res"},
      {[](RigParams& p) { p.count = -2; }, "--count"},
      {[](RigParams& p) { p.subdiv = 12; }, "--subdiv"},
      {[](RigParams& p) { p.subdiv = 2, p.count = 10; }, "--subdiv"},
      {[](RigParams& p) { p.scale = 0; }, "--scale"},
      {[](RigParams& p) { p.rotationDeg.x() = INFINITY; }, "--rotate"},
      {[](RigParams& p) { p.center = Vec3d(0, NAN, 0); }, "--center"},
      {[](RigParams& p) { p.holdout = -1; }, "--holdout"},
      {[](RigParams& p) { p.type = RigType::Plane, p.count = 5; }, "--count"},
      {[](RigParams& p) { p.type = RigType::Plane, p.gridX = 2, p.gridY = 2, p.holdout = 2; }, "--holdout"},
      {[](RigParams& p) { p.type = RigType::Plane, p.gridX = 1, p.gridY = 1, p.holdout = 1; }, "--holdout"},
      {[](RigParams& p) { p.type = RigType::Orbit, p.count = 4, p.holdout = 5; }, "--holdout"},
      {[](RigParams& p) { p.type = RigType::Plane, p.baseline = 0; }, "--baseline"},
      {[](RigParams& p) { p.baseline = 0.1; }, "--baseline"},
      {[](RigParams& p) { p.type = RigType::Cylinder, p.height = -1; }, "--height"},
      {[](RigParams& p) { p.type = RigType::Cuboid, p.gridX = 2000, p.gridY = 2000; }, "limit"},
      {[](RigParams& p) { p.count = 20000000; }, "--count"},
      {[](RigParams& p) { p.type = RigType::Random, p.jitterDeg = 91; }, "--jitter"},
      {[](RigParams& p) { p.type = RigType::Random, p.shellInner = 1.5; }, "--shell"},
      {[](RigParams& p) { p.elevationDeg = 10; }, "--elevation"},
      {[](RigParams& p) { p.type = RigType::Orbit, p.elevationDeg = 90; }, "--elevation"},
      {[](RigParams& p) { p.rings = 3; }, "--rings"},
      {[](RigParams& p) { p.gridX = 3; }, "--grid"},
  };
  for (const Case& c : cases) {
    RigParams p = Params(RigType::Sphere);
    c.set(p);
    std::string msg;
    try {
      p.Validate();
    } catch (const Error& e) {
      msg = e.what();
    }
    EXPECT_NE(msg.find(c.expect), std::string::npos) << "expected '" << c.expect << "' in '" << msg << "'";
    EXPECT_NE(ErrorOf(p).find(c.expect), std::string::npos) << c.expect;
  }
  Params(RigType::Sphere).Validate();
  RigParams ok = Params(RigType::Orbit);
  ok.holdout = 120;
  ok.Validate();
}

}  // namespace
}  // namespace smoe
