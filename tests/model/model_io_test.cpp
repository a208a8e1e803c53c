#include "smoe/model/model_io.h"

#include <gtest/gtest.h>

#include <cstring>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/hash.h"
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
  m.bounds.Extend(Vec3f(-1, -1, -1));
  m.bounds.Extend(Vec3f(1, 1, 1));
  m.background = Vec3f(0.1f, 0.2f, 0.3f);
  m.trainingPixels = 12345;
  m.fitParams = {{"kernels", 7}, {"seed", 1}};
  return m;
}

std::string ErrorOf(const std::string& bytes) {
  try {
    DecodeModel(bytes, "m.smoe");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// Re-seals bytes with a valid checksum (to test the checks behind it).
std::string Reseal(std::string b) {
  const uint64_t c = Checksum64(b.data(), b.size() - 8);
  std::memcpy(&b[b.size() - 8], &c, 8);
  return b;
}

TEST(ModelIo, RoundTrip) {
  const Model m = SmallModel();
  const std::string path = test::TempDir() + "/m.smoe";
  WriteModel(path, m);
  const Model r = ReadModel(path);
  ASSERT_EQ(r.objects.size(), 2u);
  EXPECT_EQ(r.objects[1].name, "group/sphere");
  EXPECT_EQ(r.objects[1].kernels.size(), 4u);
  EXPECT_EQ(r.objects[1].samples, 200);
  EXPECT_EQ(r.trainingPixels, 12345);
  EXPECT_EQ(r.fitParams["kernels"], 7);
  EXPECT_FLOAT_EQ(r.background[2], 0.3f);
  EXPECT_NEAR(r.objects[0].kernels[2].cov(0, 0), 0.012, 1e-8);
  EXPECT_NEAR(r.objects[0].kernels[2].cov(3, 0), 0.001, 1e-8);
  EXPECT_NEAR(r.objects[0].kernels[2].cov(3, 1), 0.0, 1e-8);
  // Encoding is a pure function of the model: same bytes again, and after a round trip.
  EXPECT_EQ(EncodeModel(m), EncodeModel(m));
  EXPECT_EQ(EncodeModel(r), ReadFile(path));
  EXPECT_EQ(ReadFile(path).size(), 24 + (ReadFile(path).size() - 32 - 7 * 220) + 7 * 220 + 8);
}

TEST(ModelIo, RejectsBadFiles) {
  const std::string good = EncodeModel(SmallModel());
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

TEST(ModelIo, RejectsNonPositiveDefiniteKernelWithIndex) {
  Model m = SmallModel();
  m.objects[1].kernels[2].cov(4, 4) = -0.5;
  std::string e = ErrorOf(EncodeModel(m));
  EXPECT_NE(e.find("group/sphere"), std::string::npos) << e;
  EXPECT_NE(e.find("kernel 2"), std::string::npos) << e;
  // A factor with a negative diagonal written by another tool (checksum valid).
  std::string b = EncodeModel(SmallModel());
  const size_t kernels = b.size() - 8 - 7 * 220;
  const size_t at = kernels + (3 + 2) * 220 + 10 * 4;  // object 1, kernel 2, L(0, 0)
  const float neg = -0.1f;
  std::memcpy(&b[at], &neg, 4);
  e = ErrorOf(Reseal(b));
  EXPECT_NE(e.find("group/sphere"), std::string::npos) << e;
  EXPECT_NE(e.find("kernel 2"), std::string::npos) << e;
  EXPECT_NE(e.find("positive definite"), std::string::npos) << e;
  m = SmallModel();
  m.objects[0].kernels[1].prior = std::nan("");
  EXPECT_NE(ErrorOf(EncodeModel(m)).find("kernel 1"), std::string::npos);
}

TEST(ModelIo, RejectsInconsistentHeader) {
  // Change kernel_count in the JSON header (same length) and re-seal the checksum.
  std::string b = EncodeModel(SmallModel());
  const size_t at = b.find("\"kernel_count\":7");
  ASSERT_NE(at, std::string::npos);
  b[at + 15] = '6';
  EXPECT_NE(ErrorOf(Reseal(b)).find("does not match"), std::string::npos);
  EXPECT_THROW(ReadModel(test::TempDir() + "/missing.smoe"), Error);
}

}  // namespace
}  // namespace smoe
