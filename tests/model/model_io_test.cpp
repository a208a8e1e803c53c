#include "smoe/model/model_io.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <cstring>
#include <functional>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/hash.h"
#include "smoe/core/rng.h"
#include "smoe/model/regression.h"
#include "test_util.h"

namespace smoe {
namespace {

Model SmallModel() {
  Model m;
  m.objects.resize(2);
  m.objects[0].name = "table";
  m.objects[1].name = "group/sphere";
  for (int o = 0; o < 2; ++o) {
    for (int k = 0; k < 3 + o; ++k) {
      Kernel kn;
      kn.prior = 1.0 / (3 + o);
      for (int i = 0; i < 9; ++i) kn.mean[i] = 0.1 * (i + k + o);
      kn.cov = Mat9d::Identity() * (0.01 + 0.001 * k);
      kn.cov(0, 3) = kn.cov(3, 0) = 0.001;
      m.objects[o].kernels.push_back(kn);
    }
    m.objects[o].samples = 100 * (o + 1);
    m.objects[o].bounds.Extend(Vec3f(0, 0, 0));
    m.objects[o].bounds.Extend(Vec3f(1, 2, 3));
  }
  m.objects[1].residual = {m.objects[1].kernels[0], m.objects[1].kernels[3]};
  m.bounds.Extend(Vec3f(-1, -1, -1));
  m.bounds.Extend(Vec3f(1, 1, 1));
  m.background = Vec3f(0.1f, 0.2f, 0.3f);
  m.trainingPixels = 12345;
  m.fitParams = {{"kernels", 9}, {"seed", 1}};
  return m;
}

// Kernels like a fit's: on a 0.4 m object, anisotropic position and direction spreads, colour
// correlated with both (a random 9x9 factor on top of the scales).
std::vector<Kernel> FitLikeKernels(int n, uint64_t seed) {
  Rng rng(seed);
  std::vector<Kernel> ks(static_cast<size_t>(n));
  for (Kernel& k : ks) {
    k.prior = 1.0 / n * (0.2 + 1.6 * rng.UniformDouble());
    for (int i = 0; i < 3; ++i) k.mean[i] = 0.4 * rng.UniformDouble() - 0.2;
    Vec3d d(rng.Normal(), rng.Normal(), rng.Normal());
    k.mean.segment<3>(3) = 0.9 * d.normalized();
    for (int i = 6; i < 9; ++i) k.mean[i] = rng.UniformDouble();
    Vec9d scale;
    scale << 0.004, 0.003, 0.0005, 0.1, 0.08, 0.05, 0.05, 0.05, 0.05;
    Mat9d A = Mat9d::Identity();
    for (int r = 0; r < 9; ++r)
      for (int c = 0; c < r; ++c) A(r, c) = 0.3 * rng.Normal();
    const Mat9d L = scale.asDiagonal() * A;
    k.cov = L * L.transpose() + 1e-8 * Mat9d::Identity();
  }
  return ks;
}

std::string ErrorOf(const std::string& bytes) {
  try {
    DecodeModel(bytes, "m.smoe");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// Re-seals bytes of a version 2 file with a valid checksum (to test the checks behind it).
std::string Reseal(std::string b) {
  const uint64_t c = FastChecksum64(b.data(), b.size() - 8);
  std::memcpy(&b[b.size() - 8], &c, 8);
  return b;
}

ModelWriteParams Float32() {
  ModelWriteParams p;
  p.encoding = ModelEncoding::kFloat32;
  return p;
}

TEST(ModelIo, Float32RoundTripIsExactInFloat) {
  const Model m = SmallModel();
  const std::string path = test::TempDir() + "/m.smoe";
  WriteModel(path, m, Float32());
  const Model r = ReadModel(path);
  ASSERT_EQ(r.objects.size(), 2u);
  EXPECT_EQ(r.objects[1].name, "group/sphere");
  EXPECT_EQ(r.objects[1].kernels.size(), 4u);
  EXPECT_EQ(r.objects[1].residual.size(), 2u);
  EXPECT_EQ(r.objects[0].residual.size(), 0u);
  EXPECT_EQ(r.objects[1].samples, 200);
  EXPECT_EQ(r.trainingPixels, 12345);
  EXPECT_EQ(r.fitParams["kernels"], 9);
  EXPECT_EQ(r.KernelCount(), 9);
  EXPECT_EQ(r.ResidualKernelCount(), 2);
  EXPECT_FLOAT_EQ(r.background[2], 0.3f);
  EXPECT_NEAR(r.objects[0].kernels[2].cov(0, 0), 0.012, 1e-8);
  EXPECT_NEAR(r.objects[0].kernels[2].cov(3, 0), 0.001, 1e-8);
  EXPECT_NEAR(r.objects[0].kernels[2].cov(3, 1), 0.0, 1e-8);
  EXPECT_NEAR(r.objects[1].residual[1].cov(1, 1), m.objects[1].kernels[3].cov(1, 1), 1e-8);
  // Encoding is a pure function of the model: same bytes again, and after a round trip.
  EXPECT_EQ(EncodeModel(m, Float32()), EncodeModel(m, Float32()));
  EXPECT_EQ(EncodeModel(r, Float32()), ReadFile(path));
  const ModelFileInfo info = ReadModelFileInfo(path);
  EXPECT_EQ(info.version, kModelVersion);
  EXPECT_EQ(info.encoding, "float32");
  EXPECT_EQ(info.kernels, 9);
  EXPECT_EQ(info.residualKernels, 2);
  EXPECT_EQ(info.payloadBytes, 9 * kKernelFloats * 4);
}

// Every decoded parameter lies within half a step of the fitted one (model_io.h), the kernels
// stay positive definite, and the regression moves by a small fraction of an 8-bit step.
TEST(ModelIo, QuantisedKernelsAreWithinHalfAStep) {
  Model m;
  m.objects.resize(1);
  m.objects[0].name = "object";
  m.objects[0].kernels = FitLikeKernels(300, 3);
  m.objects[0].residual = FitLikeKernels(100, 4);
  m.objects[0].samples = 1000;
  const ModelWriteParams params;
  const KernelCodecSteps& s = params.steps;
  const std::string bytes = EncodeModel(m, params);
  EXPECT_EQ(bytes, EncodeModel(m, params));
  const Model q = DecodeModel(bytes, "q.smoe");
  // Much smaller than float32's 220 bytes per kernel.
  EXPECT_LT(bytes.size(), EncodeModel(m, Float32()).size() / 3);
  Bounds3f box;
  for (const auto* layer : {&m.objects[0].kernels, &m.objects[0].residual})
    for (const Kernel& k : *layer) box.Extend(Vec3f(k.mean.head<3>().cast<float>()));
  const double gridStep = box.Extent().maxCoeff() / 65535.0 * (1 + 1e-5);
  for (int layer = 0; layer < 2; ++layer) {
    const auto& a = layer == 0 ? m.objects[0].kernels : m.objects[0].residual;
    const auto& b = layer == 0 ? q.objects[0].kernels : q.objects[0].residual;
    ASSERT_EQ(a.size(), b.size());
    for (size_t k = 0; k < a.size(); ++k) {
      const Kernel &x = a[k], &y = b[k];
      EXPECT_LE(std::abs(std::log(y.prior / x.prior)), s.logPrior / 2 + 1e-9);
      for (int i = 0; i < 3; ++i) EXPECT_LE(std::abs(y.mean[i] - x.mean[i]), gridStep / 2 + 1e-12);
      for (int i = 3; i < 6; ++i) EXPECT_LE(std::abs(y.mean[i] - x.mean[i]), s.direction / 2 + 1e-12);
      for (int i = 6; i < 9; ++i) EXPECT_LE(std::abs(y.mean[i] - x.mean[i]), s.colour / 2 + 1e-12);
      const Mat6d Lx = Eigen::LLT<Mat6d>(Mat6d(x.cov.topLeftCorner<6, 6>())).matrixL();
      const Mat6d Ly = Eigen::LLT<Mat6d>(Mat6d(y.cov.topLeftCorner<6, 6>())).matrixL();
      for (int r = 0; r < 6; ++r) {
        EXPECT_LE(std::abs(std::log(Ly(r, r) / Lx(r, r))), s.logScale / 2 + 1e-6);
        for (int c = 0; c < r; ++c) EXPECT_LE(std::abs((Ly(r, c) - Lx(r, c)) / Ly(r, r)), s.shape / 2 + 1e-6);
      }
      // The gain, in colour per decoded input standard deviation.
      const Eigen::Matrix<double, 3, 6> Wx = Eigen::LLT<Mat6d>(Mat6d(x.cov.topLeftCorner<6, 6>()))
                                                 .solve(Eigen::Matrix<double, 6, 3>(x.cov.block<6, 3>(0, 6)))
                                                 .transpose();
      const Eigen::Matrix<double, 3, 6> Wy = Eigen::LLT<Mat6d>(Mat6d(y.cov.topLeftCorner<6, 6>()))
                                                 .solve(Eigen::Matrix<double, 6, 3>(y.cov.block<6, 3>(0, 6)))
                                                 .transpose();
      const Vec6d sigma = (Ly * Ly.transpose()).diagonal().cwiseSqrt();
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 6; ++c) EXPECT_LE(std::abs((Wy(r, c) - Wx(r, c)) * sigma[c]), s.gain / 2 + 1e-6);
      EXPECT_NO_THROW(ValidateKernel(y, "decoded", int64_t(k)));
    }
  }
  // The regression at points near the kernels: within an 8-bit step on average.
  RegressionParams rp;
  rp.cull = CullMode::kObject;
  const PreparedObject pa = PrepareObject(m.objects[0].kernels, rp), pb = PrepareObject(q.objects[0].kernels, rp);
  Rng rng(9);
  double sum = 0, worst = 0;
  for (int i = 0; i < 500; ++i) {
    const Kernel& k = m.objects[0].kernels[size_t(i) % 300];
    Vec6f u = k.mean.head<6>().cast<float>();
    for (int j = 0; j < 6; ++j) u[j] += float(std::sqrt(k.cov(j, j)) * rng.Normal());
    const Vec3f ca = EvaluateObjectAt(pa, u, rp), cb = EvaluateObjectAt(pb, u, rp);
    const double e = (ca - cb).cwiseAbs().maxCoeff();
    sum += e, worst = std::max(worst, e);
  }
  EXPECT_LT(sum / 500, 1.0 / 255);
  EXPECT_LT(worst, 0.1);
  const ModelFileInfo info = [&] {
    const std::string path = test::TempDir() + "/q.smoe";
    WriteFileAtomically(path, bytes);
    return ReadModelFileInfo(path);
  }();
  EXPECT_EQ(info.encoding, "quantised");
  EXPECT_EQ(info.kernels, 400);
  EXPECT_EQ(info.residualKernels, 100);
  EXPECT_EQ(info.bytes, int64_t(bytes.size()));
}

TEST(ModelIo, RejectsBadFiles) {
  for (const ModelWriteParams& p : {ModelWriteParams(), Float32()}) {
    const std::string good = EncodeModel(SmallModel(), p);
    EXPECT_NE(ErrorOf(good.substr(0, good.size() - 100)).find("truncated"), std::string::npos);
    EXPECT_NE(ErrorOf(good.substr(0, 20)).find("not a MODEL.smoe"), std::string::npos);
    std::string flipped = good;
    flipped[good.size() - 50] ^= 0x40;
    EXPECT_NE(ErrorOf(flipped).find("checksum"), std::string::npos);
    std::string magic = good;
    magic[0] = 'X';
    EXPECT_NE(ErrorOf(magic).find("not a MODEL.smoe"), std::string::npos);
    std::string newer = good;
    newer[8] = 9;
    EXPECT_NE(ErrorOf(newer).find("newer"), std::string::npos);
    EXPECT_NE(ErrorOf("").find("m.smoe"), std::string::npos);
  }
  // A corrupt payload behind a valid checksum (written by another tool): zstd refuses it.
  std::string b = EncodeModel(SmallModel());
  b[b.size() - 20] ^= 0x5a;
  const std::string e = ErrorOf(Reseal(b));
  EXPECT_NE(e.find("m.smoe: kernel payload"), std::string::npos) << e;
  // Missing or impossible quantisation steps.
  std::string steps = EncodeModel(SmallModel());
  const size_t at = steps.find("\"gain\":0.001953125");
  ASSERT_NE(at, std::string::npos);
  steps.replace(at, 18, "\"gain\":-0.00195312");
  EXPECT_NE(ErrorOf(Reseal(steps)).find("steps.gain"), std::string::npos);
}

TEST(ModelIo, RejectsNonPositiveDefiniteKernelWithIndex) {
  // The encoder refuses a kernel that is not positive definite, naming the object and kernel.
  Model m = SmallModel();
  m.objects[1].kernels[2].cov(4, 4) = -0.5;
  for (const ModelWriteParams& p : {ModelWriteParams(), Float32()}) {
    std::string e;
    try {
      const Model r = DecodeModel(EncodeModel(m, p), "m.smoe");
    } catch (const Error& err) {
      e = err.what();
    }
    EXPECT_NE(e.find("group/sphere"), std::string::npos) << e;
    EXPECT_NE(e.find("kernel 2"), std::string::npos) << e;
  }
  // A float32 factor with a negative diagonal written by another tool (checksum valid).
  std::string b = EncodeModel(SmallModel(), Float32());
  const size_t kernels = b.size() - 8 - 9 * 220;
  const size_t at = kernels + (3 + 2) * 220 + 10 * 4;  // object 1, kernel 2, L(0, 0)
  const float neg = -0.1f;
  std::memcpy(&b[at], &neg, 4);
  std::string e = ErrorOf(Reseal(b));
  EXPECT_NE(e.find("group/sphere"), std::string::npos) << e;
  EXPECT_NE(e.find("kernel 2"), std::string::npos) << e;
  EXPECT_NE(e.find("positive definite"), std::string::npos) << e;
  m = SmallModel();
  m.objects[0].kernels[1].prior = std::nan("");
  EXPECT_NE(ErrorOf(EncodeModel(m, Float32())).find("kernel 1"), std::string::npos);
}

TEST(ModelIo, RejectsInconsistentHeader) {
  for (const ModelWriteParams& p : {ModelWriteParams(), Float32()}) {
    // Change kernel_count in the JSON header (same length) and re-seal the checksum.
    std::string b = EncodeModel(SmallModel(), p);
    const size_t at = b.find("\"kernel_count\":9");
    ASSERT_NE(at, std::string::npos);
    b[at + 15] = '8';
    const std::string e = ErrorOf(Reseal(b));
    EXPECT_TRUE(e.find("does not match") != std::string::npos || e.find("inconsistent") != std::string::npos ||
                e.find("header says") != std::string::npos)
        << e;
  }
  EXPECT_THROW(ReadModel(test::TempDir() + "/missing.smoe"), Error);
}

// The container with its JSON header edited (length updated; the checksum still to reseal).
std::string WithHeader(const std::string& b, const std::function<void(nlohmann::json&)>& edit) {
  uint64_t n = 0;
  std::memcpy(&n, &b[16], 8);
  nlohmann::json h = nlohmann::json::parse(b.substr(24, n));
  edit(h);
  const std::string header = h.dump();
  std::string out = b.substr(0, 16);
  const uint64_t m = header.size();
  out.append(reinterpret_cast<const char*>(&m), 8);
  return out + header + b.substr(24 + n);
}

// Counts no payload could hold fail with a message before anything of their size is allocated
// (kernel_count + 2^62 used to fail in std::vector with no file name); negative pixel counts too.
TEST(ModelIo, RejectsImpossibleCountsByName) {
  const std::string b = EncodeModel(SmallModel());
  std::string e = ErrorOf(Reseal(WithHeader(b, [](nlohmann::json& h) {
    h["kernel_count"] = int64_t(1) << 40;
    h["objects"][0]["count"] = (int64_t(1) << 40) - 6;
  })));
  EXPECT_NE(e.find("kernel_count 1099511627776 is more than"), std::string::npos) << e;
  EXPECT_NE(e.find("m.smoe"), std::string::npos) << e;
  e = ErrorOf(Reseal(WithHeader(b, [](nlohmann::json& h) { h["training_pixels"] = -5; })));
  EXPECT_NE(e.find("training_pixels -5 is negative"), std::string::npos) << e;
}

// Version 1 files (float32 kernels, one layer, FNV-1a checksum) are still read.
TEST(ModelIo, ReadsVersion1Files) {
  const Model m = SmallModel();
  nlohmann::json h = {{"format", "smoe-model"}, {"version", 1}, {"kernel_count", 7}, {"kernel_encoding", "55 x float32"},
                      {"bounds", nullptr},      {"background", {0.1, 0.2, 0.3}},   {"training_pixels", 12345},
                      {"fit", {{"seed", 1}}}};
  h["objects"] = {{{"name", "table"}, {"first", 0}, {"count", 3}, {"samples", 100}, {"bounds", nullptr}},
                  {{"name", "group/sphere"}, {"first", 3}, {"count", 4}, {"samples", 200}, {"bounds", nullptr}}};
  const std::string header = h.dump();
  std::string b("SMOEMODL", 8);
  const auto put = [&](auto v) { b.append(reinterpret_cast<const char*>(&v), sizeof v); };
  put(uint32_t(1)), put(uint32_t(0)), put(uint64_t(header.size()));
  b += header;
  for (const auto& o : m.objects)
    for (const Kernel& k : o.kernels) {
      put(float(k.prior));
      for (int i = 0; i < 9; ++i) put(float(k.mean[i]));
      const Mat9d L = Eigen::LLT<Mat9d>(k.cov).matrixL();
      for (int r = 0; r < 9; ++r)
        for (int c = 0; c <= r; ++c) put(float(L(r, c)));
    }
  put(Checksum64(b.data(), b.size()));
  const Model r = DecodeModel(b, "v1.smoe");
  ASSERT_EQ(r.objects.size(), 2u);
  EXPECT_EQ(r.objects[1].kernels.size(), 4u);
  EXPECT_TRUE(r.objects[1].residual.empty());
  EXPECT_NEAR(r.objects[0].kernels[2].cov(0, 0), 0.012, 1e-8);
  EXPECT_EQ(r.trainingPixels, 12345);
}

}  // namespace
}  // namespace smoe
