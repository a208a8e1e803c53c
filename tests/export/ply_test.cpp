#include "smoe/export/ply.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/rng.h"
#include "smoe/io/samples.h"
#include "test_util.h"

namespace smoe {
namespace {
using test::ErrorOf;

// A small reader of what the writer promises (binary little-endian PLY, one vertex element of
// scalar properties): every property of every vertex as a double, by name.
struct Ply {
  std::vector<std::string> comments, names;
  std::vector<std::map<std::string, double>> vertices;
};

Ply ReadPly(const std::string& path) {
  const std::string bytes = ReadFile(path);
  const size_t end = bytes.find("end_header\n");
  EXPECT_NE(end, std::string::npos);
  std::istringstream header(bytes.substr(0, end));
  Ply ply;
  std::vector<std::string> types;
  int64_t count = -1;
  std::string line;
  std::getline(header, line);
  EXPECT_EQ(line, "ply");
  std::getline(header, line);
  EXPECT_EQ(line, "format binary_little_endian 1.0");
  while (std::getline(header, line)) {
    std::istringstream l(line);
    std::string word;
    l >> word;
    if (word == "comment") ply.comments.push_back(line.substr(8));
    if (word == "element") {
      std::string name;
      l >> name >> count;
      EXPECT_EQ(name, "vertex");
    }
    if (word == "property") {
      std::string type, name;
      l >> type >> name;
      types.push_back(type);
      ply.names.push_back(name);
    }
  }
  const std::map<std::string, int> sizes = {{"float", 4}, {"double", 8}, {"int", 4}, {"uchar", 1}};
  size_t at = end + std::strlen("end_header\n");
  for (int64_t v = 0; v < count; ++v) {
    std::map<std::string, double> vertex;
    for (size_t p = 0; p < types.size(); ++p) {
      const int n = sizes.at(types[p]);
      if (at + size_t(n) > bytes.size()) {
        ADD_FAILURE() << "file ends in vertex " << v;
        return ply;
      }
      const char* b = bytes.data() + at;
      double value = 0;
      if (types[p] == "float") {
        float f;
        std::memcpy(&f, b, 4);
        value = f;
      } else if (types[p] == "double") {
        std::memcpy(&value, b, 8);
      } else if (types[p] == "int") {
        int32_t i;
        std::memcpy(&i, b, 4);
        value = i;
      } else {
        value = uint8_t(*b);
      }
      vertex[ply.names[p]] = value;
      at += size_t(n);
    }
    ply.vertices.push_back(vertex);
  }
  EXPECT_EQ(at, bytes.size()) << "bytes after the last vertex";
  return ply;
}

Mat9d RandomSpd(Rng& rng) {
  Mat9d a;
  for (int i = 0; i < 9; ++i)
    for (int j = 0; j < 9; ++j) a(i, j) = rng.Normal() * 0.1;
  return a * a.transpose() + Mat9d::Identity() * 1e-3;
}

Model RandomModel() {
  Rng rng(7);
  Model m;
  m.objects.resize(2);
  m.objects[0].name = "root/table";
  m.objects[1].name = "root/vase\nwith a line break";
  for (int o = 0; o < 2; ++o) {
    for (int k = 0; k < 4 + o; ++k) {
      Kernel kn;
      kn.prior = 1.0 / (4 + o);
      for (int i = 0; i < 9; ++i) kn.mean[i] = rng.UniformDouble();
      kn.cov = RandomSpd(rng);
      m.objects[o].kernels.push_back(kn);
    }
  }
  Kernel r = m.objects[1].kernels[0];
  r.mean[6] = 0.5;
  m.objects[1].residual = {r};
  return m;
}

TEST(ScaleRotation, ReproducesTheCovariance) {
  Rng rng(3);
  for (int t = 0; t < 50; ++t) {
    const Mat9d c9 = RandomSpd(rng);
    const Eigen::Matrix3d cov = c9.topLeftCorner<3, 3>();
    Eigen::Vector3d s;
    Eigen::Vector4d q;
    CovarianceToScaleRotation(cov, &s, &q);
    EXPECT_NEAR(q.norm(), 1.0, 1e-12);
    EXPECT_GE(q[0], 0.0);
    const Eigen::Matrix3d r = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix();
    const Eigen::Matrix3d back = r * Eigen::Vector3d((2 * s).array().exp()).asDiagonal() * r.transpose();
    EXPECT_LT((back - cov).norm(), 1e-12 * (1 + cov.norm())) << "trial " << t;
    EXPECT_LE(s[0], s[1]);
    EXPECT_LE(s[1], s[2]);
  }
}

TEST(ModelPly, EveryKernelWithThe3dgsAttributesAndEveryParameter) {
  const Model m = RandomModel();
  const std::string path = test::TempDir() + "/model.ply";
  const PlyExportStats stats = WriteModelPly(m, path);
  EXPECT_EQ(stats.vertices, 9);
  const Ply ply = ReadPly(path);
  ASSERT_EQ(ply.vertices.size(), 9u);
  // 3DGS's attribute order (its save_ply, degree 0) comes first.
  const std::vector<std::string> first = {"x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2", "opacity",
                                          "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"};
  for (size_t i = 0; i < first.size(); ++i) EXPECT_EQ(ply.names[i], first[i]);
  EXPECT_EQ(ply.comments[1], "object 0 root/table");
  EXPECT_EQ(ply.comments[2], "object 1 root/vase with a line break");
  size_t v = 0;
  for (int o = 0; o < 2; ++o) {
    for (const Kernel& k : m.objects[size_t(o)].kernels) {
      const auto& p = ply.vertices[v++];
      EXPECT_EQ(p.at("object"), o);
      EXPECT_EQ(p.at("layer"), 0);
      EXPECT_EQ(p.at("prior"), k.prior);
      EXPECT_NEAR(p.at("x"), k.mean[0], 1e-6);
      EXPECT_NEAR(p.at("z"), k.mean[2], 1e-6);
      EXPECT_NEAR(0.5 + 0.28209479177387814 * p.at("f_dc_1"), k.mean[7], 1e-6);
      EXPECT_GT(1 / (1 + std::exp(-p.at("opacity"))), 0.98);
      int c = 0;
      for (int i = 0; i < 9; ++i) {
        EXPECT_EQ(p.at(fmt::format("mean_{}", i)), k.mean[i]);
        for (int j = i; j < 9; ++j) EXPECT_EQ(p.at(fmt::format("cov_{}", c++)), k.cov(i, j));
      }
      // The float scales and rotation give back Sigma_xx to float precision.
      const Eigen::Matrix3d r =
          Eigen::Quaterniond(p.at("rot_0"), p.at("rot_1"), p.at("rot_2"), p.at("rot_3")).normalized().toRotationMatrix();
      const Eigen::Vector3d var(std::exp(2 * p.at("scale_0")), std::exp(2 * p.at("scale_1")), std::exp(2 * p.at("scale_2")));
      const Eigen::Matrix3d back = r * var.asDiagonal() * r.transpose();
      EXPECT_LT((back - k.cov.topLeftCorner<3, 3>()).norm(), 1e-5);
    }
  }
  // The residual layer only on request, flagged.
  WriteModelPly(m, path, ModelPlyParams{true});
  const Ply both = ReadPly(path);
  ASSERT_EQ(both.vertices.size(), 10u);
  EXPECT_EQ(both.vertices[9].at("layer"), 1);
  EXPECT_EQ(both.vertices[9].at("object"), 1);
  EXPECT_EQ(both.vertices[9].at("mean_6"), 0.5);
}

TEST(SamplesPly, OriginalSamplesInBlockOrderWithoutRepeats) {
  Rng rng(11);
  std::vector<Block> blocks(3);
  for (int b = 0; b < 3; ++b) {
    blocks[size_t(b)].objectId = b == 2 ? 1 : 0;
    blocks[size_t(b)].validation = b == 1;
    for (int i = 0; i < 40 + 10 * b; ++i) {
      Sample s;
      s.position = Vec3f(rng.Uniform(), rng.Uniform(), float(b));
      s.direction = Vec3f(rng.Uniform() - 0.5f, rng.Uniform() - 0.5f, 1).normalized();
      s.normal = Vec3f(0, 0, 1);
      s.color = Vec3f(rng.Uniform(), 0.5f, 1.0f);
      s.repeat = i % 5 == 4;
      blocks[size_t(b)].samples.push_back(s);
    }
  }
  SamplesIndex index;
  index.objects = {"root/a", "root/b"};
  const std::string dir = test::TempDir() + "/SAMPLES";
  WriteSamples(dir, blocks, index);
  const SamplesIndex written = ReadSamplesIndex(dir);
  const std::string path = test::TempDir() + "/samples.ply";

  const PlyExportStats all = WriteSamplesPly(dir, path);
  EXPECT_EQ(all.vertices, 32 + 40 + 48);
  const Ply ply = ReadPly(path);
  ASSERT_EQ(ply.vertices.size(), size_t(all.vertices));
  size_t v = 0;
  for (int b = 0; b < 3; ++b) {
    const Block stored = ReadBlock(dir, written, b);
    for (const Sample& s : stored.samples) {
      if (s.repeat) continue;
      const auto& p = ply.vertices[v++];
      EXPECT_EQ(p.at("x"), s.position.x());
      EXPECT_EQ(p.at("z"), s.position.z());
      EXPECT_EQ(p.at("red"), std::lround(s.color.x() * 255));
      EXPECT_EQ(p.at("green"), 128);
      EXPECT_EQ(p.at("blue"), 255);
      EXPECT_NEAR(p.at("dir_x"), s.direction.x(), 1e-6);
      EXPECT_EQ(p.at("nz"), 1.0f);
      EXPECT_EQ(p.at("object"), stored.objectId);
      EXPECT_EQ(p.at("validation"), b == 1 ? 1 : 0);
    }
  }

  // Held-out views' samples left out on request; a cap takes the same fraction of every block.
  SamplesPlyParams noValidation;
  noValidation.validation = false;
  EXPECT_EQ(WriteSamplesPly(dir, path, noValidation).vertices, 32 + 48);
  SamplesPlyParams capped;
  capped.maxPoints = 60;
  EXPECT_EQ(WriteSamplesPly(dir, path, capped).vertices, 16 + 20 + 24);
  const Ply small = ReadPly(path);
  ASSERT_EQ(small.vertices.size(), 60u);
  EXPECT_EQ(small.vertices[16].at("z"), 1.0f);  // block 1 starts after block 0's share
  capped.maxPoints = -1;
  EXPECT_NE(ErrorOf([&] { WriteSamplesPly(dir, path, capped); }).find("--max-points"), std::string::npos);
}

TEST(SamplesPly, ACorruptBlockIsAnErrorAndLeavesNoFile) {
  std::vector<Block> blocks(1);
  blocks[0].objectId = 0;
  for (int i = 0; i < 20; ++i) {
    Sample s;
    s.position = Vec3f(float(i), 0, 0);
    s.direction = Vec3f(0, 0, 1);
    s.color = Vec3f(0.5f, 0.5f, 0.5f);
    blocks[0].samples.push_back(s);
  }
  SamplesIndex index;
  index.objects = {"root/a"};
  const std::string dir = test::TempDir() + "/SAMPLES";
  WriteSamples(dir, blocks, index);
  std::string bytes = ReadFile(dir + "/blocks-000.bin");
  bytes[17] ^= 0x40;  // a colour byte
  WriteFileAtomically(dir + "/blocks-000.bin", bytes);
  const std::string path = test::TempDir() + "/samples.ply";
  EXPECT_NE(ErrorOf([&] { WriteSamplesPly(dir, path); }).find("checksum"), std::string::npos);
  EXPECT_FALSE(std::ifstream(path).good());
}

}  // namespace
}  // namespace smoe
