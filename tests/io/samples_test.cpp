#include "smoe/io/samples.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/rng.h"
#include "test_util.h"

namespace smoe {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {
using test::ErrorOf;

Vec3f RandomUnit(Rng& rng) {
  // Uniform on the sphere (Archimedes: z uniform in [-1, 1]).
  const double z = 2 * rng.UniformDouble() - 1, phi = 2 * kPi * rng.UniformDouble();
  const double r = std::sqrt(std::max(0.0, 1 - z * z));
  return Vec3f(float(r * std::cos(phi)), float(r * std::sin(phi)), float(z));
}

Sample RandomSample(Rng& rng) {
  Sample s;
  s.position = Vec3f(float(rng.UniformDouble() * 4 - 2), float(rng.UniformDouble() * 4 - 2), float(rng.UniformDouble() * 4 - 2));
  s.direction = RandomUnit(rng);
  s.color = Vec3f(rng.Uniform(), rng.Uniform(), rng.Uniform());
  s.repeat = rng.UniformInt(4) == 0;
  s.normal = RandomUnit(rng);
  return s;
}

std::vector<Block> MakeBlocks(int nBlocks, int64_t perBlock, int nObjects, uint64_t seed) {
  Rng rng(seed);
  std::vector<Block> blocks(static_cast<size_t>(nBlocks));
  for (int b = 0; b < nBlocks; ++b) {
    blocks[size_t(b)].objectId = b % nObjects;
    for (int64_t i = 0; i < perBlock + b; ++i) blocks[size_t(b)].samples.push_back(RandomSample(rng));
  }
  return blocks;
}

SamplesIndex MakeIndex(int nObjects) {
  SamplesIndex index;
  for (int i = 0; i < nObjects; ++i) index.objects.push_back(fmt::format("root/object{}", i));
  index.background = Vec3f(0.25f, 0.5f, 1.0f);
  index.stats.trainingPixels = 123456;
  index.stats.skippedMiss = 7;
  index.stats.skippedMasked = 8;
  index.stats.skippedInvalidDepth = 9;
  index.stats.skippedOutsideFov = 10;
  index.stats.directionsPerArea.assign(size_t(nObjects), 1.5);
  index.params = {{"partition", "median"}, {"block_samples", 64}};
  return index;
}

double AngleBetween(const Vec3f& a, const Vec3f& b) {
  // atan2 of |cross| and dot is accurate for tiny angles, unlike acos.
  const Vec3d x = a.cast<double>().normalized(), y = b.cast<double>().normalized();
  return std::atan2(x.cross(y).norm(), x.dot(y));
}

void Contains(const std::string& text, const std::string& part) {
  EXPECT_NE(text.find(part), std::string::npos) << "'" << text << "' does not contain '" << part << "'";
}

json ReadJson(const std::string& path) { return json::parse(ReadFile(path)); }
void WriteJson(const std::string& path, const json& j) { WriteFileAtomically(path, j.dump(1)); }

}  // namespace

TEST(SampleEncoding, ByteLayoutIsLittleEndianAsDocumented) {
  Sample s;
  s.position = Vec3f(1.0f, -2.0f, 0.0f);
  s.direction = Vec3f(0, 0, 1);
  s.color = Vec3f(1.0f, 0.0f, 0.5f);
  s.repeat = true;
  uint8_t b[kSampleBytes];
  EncodeSample(s, b);
  const uint8_t expected[kSampleBytes] = {0x00, 0x00, 0x80, 0x3f,  0x00, 0x00, 0x00, 0xc0, 0, 0, 0, 0,  // positions
                                          0, 0, 0, 0,                                                    // +Z -> (0, 0)
                                          0xff, 0xff, 0, 0, 0x00, 0x80,                                  // 1, 0, 32768
                                          0x01, 0x00};                                                   // repeat
  for (int i = 0; i < kSampleBytes; ++i) EXPECT_EQ(int(b[i]), int(expected[i])) << "byte " << i;
  // -Z folds onto a corner of the square: (+1, +1) = 32767 = 0x7fff.
  s.direction = Vec3f(0, 0, -1);
  EncodeSample(s, b);
  EXPECT_EQ(b[12], 0xff);
  EXPECT_EQ(b[13], 0x7f);
  EXPECT_EQ(b[14], 0xff);
  EXPECT_EQ(b[15], 0x7f);
  EXPECT_LT(AngleBetween(DecodeSample(b).direction, Vec3f(0, 0, -1)), 1e-6);
}

TEST(SampleEncoding, RoundTripWithinTheDerivedBounds) {
  // Octahedral snorm16: h = 0.5 / 32767 per coordinate, |dp| <= sqrt(6) h on the octahedron,
  // which is >= 1/sqrt(3) from the origin: angle <= 3 sqrt(2) h (samples.cpp).
  const double bound = 3 * std::sqrt(2.0) * 0.5 / 32767;
  EXPECT_LT(bound, 1e-4);
  Rng rng(42);
  std::vector<Vec3f> dirs;
  for (int i = 0; i < 60000; ++i) dirs.push_back(RandomUnit(rng));
  // Axes, the fold (z = 0), face centres and points just either side of the fold.
  for (int a = 0; a < 3; ++a)
    for (float sgn : {-1.f, 1.f}) {
      Vec3f v = Vec3f::Zero();
      v[a] = sgn;
      dirs.push_back(v);
    }
  for (float x : {-1.f, 1.f})
    for (float y : {-1.f, 1.f})
      for (float z : {-1.f, 0.f, 1e-7f, -1e-7f, 1.f}) dirs.push_back(Vec3f(x, y, z).normalized());
  double maxErr = 0;
  for (size_t i = 0; i < dirs.size(); ++i) {
    Sample s;
    s.position = Vec3f(float(i) * 0.37f - 5.f, -float(i) * 1e-3f, 3.14159f);
    s.direction = dirs[i];
    s.normal = dirs[(i * 7 + 3) % dirs.size()];
    s.color = Vec3f(rng.Uniform(), rng.Uniform(), float(i % 3) * 0.5f);
    s.repeat = (i % 2) == 1;
    uint8_t b[kSampleBytes];
    EncodeSample(s, b);
    const Sample d = DecodeSample(b);
    EXPECT_EQ(d.position, s.position);
    EXPECT_NEAR(d.direction.norm(), 1.0f, 1e-6f);
    const double err = AngleBetween(d.direction, s.direction);
    maxErr = std::max(maxErr, err);
    ASSERT_LE(err, bound + 1e-6) << "direction " << s.direction.transpose();
    // The normal is stored as the direction is, with the same bound.
    ASSERT_LE(AngleBetween(d.normal, s.normal), bound + 1e-6) << "normal " << s.normal.transpose();
    for (int c = 0; c < 3; ++c) ASSERT_LE(std::abs(d.color[c] - s.color[c]), 0.5 / 65535 + 1e-7) << "colour " << c;
    EXPECT_EQ(d.repeat, s.repeat);
    EXPECT_EQ(EncodedSampleFlags(b), s.repeat ? kSampleFlagRepeat : 0);
  }
  // The quantisation is actually exercised (not a lossless accident).
  EXPECT_GT(maxErr, 1e-6);
}

// Samples move between bucket and block files as decoded and re-encoded values: re-encoding a
// decoded sample must give the same bytes, and the precise encoder must keep the closest of the
// four lattice neighbours (checked against a brute-force search).
TEST(SampleEncoding, ReEncodingIsExactAndEncodingPicksTheClosestNeighbour) {
  Rng rng(41);
  for (int i = 0; i < 20000; ++i) {
    Vec3f d(float(rng.Normal()), float(rng.Normal()), float(rng.Normal()));
    if (i % 10 == 0) d[i % 3] = 0;  // octahedron edges
    d.normalize();
    Sample s;
    s.position = Vec3f(1, 2, 3);
    s.direction = d;
    s.color = Vec3f(0.5f, 0.25f, 1.f);
    uint8_t a[kSampleBytes], b[kSampleBytes];
    EncodeSample(s, a);
    EncodeSample(DecodeSample(a), b);
    ASSERT_EQ(std::memcmp(a, b, kSampleBytes), 0) << "direction " << d.transpose();
    // Brute force over the 5x5 lattice neighbourhood of the stored code, in double (the
    // octahedral decoding of Cigolle et al. 2014, listing 2).
    const int16_t qu = int16_t(uint16_t(a[12] | (a[13] << 8))), qv = int16_t(uint16_t(a[14] | (a[15] << 8)));
    const auto cosine = [&](int cu, int cv) {
      const double u = std::max(-1.0, cu / 32767.0), v = std::max(-1.0, cv / 32767.0);
      Eigen::Vector3d o(u, v, 1 - std::abs(u) - std::abs(v));
      if (o.z() < 0) o = Eigen::Vector3d((1 - std::abs(v)) * (u >= 0 ? 1 : -1), (1 - std::abs(u)) * (v >= 0 ? 1 : -1), o.z());
      return o.normalized().dot(d.cast<double>().normalized());
    };
    const double stored = cosine(qu, qv);
    for (int du = -2; du <= 2; ++du)
      for (int dv = -2; dv <= 2; ++dv) {
        const int cu = std::clamp(qu + du, -32767, 32767), cv = std::clamp(qv + dv, -32767, 32767);
        ASSERT_LE(cosine(cu, cv), stored + 1e-15) << "lattice neighbour (" << du << ", " << dv << ") is closer for "
                                                  << d.transpose();
      }
  }
}

// Directions just off the planes x = 0 or y = 0 below the horizon round onto the edge of the
// octahedral square, where (u, +-1) and (-u, +-1) (or (+-1, v) and (+-1, -v)) are one direction:
// the encoder must store one of the two, the one re-encoding gives, whichever side of the plane
// the direction came from (preprocessing copies stored records into blocks instead of
// re-encoding them, and in-memory and out-of-core results must agree).
TEST(SampleEncoding, EdgeOfTheOctahedralSquareHasOneCode) {
  Rng rng(47);
  int onEdge = 0;
  for (int i = 0; i < 20000; ++i) {
    const double a = 2 * kPi * rng.UniformDouble(), tiny = (rng.UniformDouble() - 0.5) * 2e-6;
    // z < 0, one of x, y within 1e-6 of 0 and of either sign.
    Vec3d d = i % 2 ? Vec3d(tiny, std::cos(a), -std::abs(std::sin(a))) : Vec3d(std::cos(a), tiny, -std::abs(std::sin(a)));
    Sample s;
    s.direction = d.normalized().cast<float>();
    uint8_t x[kSampleBytes], y[kSampleBytes];
    EncodeSample(s, x);
    EncodeSample(DecodeSample(x), y);
    ASSERT_EQ(std::memcmp(x, y, kSampleBytes), 0) << "direction " << d.transpose();
    const int16_t qu = int16_t(uint16_t(x[12] | (x[13] << 8))), qv = int16_t(uint16_t(x[14] | (x[15] << 8)));
    if (std::abs(qv) == 32767) { EXPECT_GE(qu, 0) << d.transpose(); ++onEdge; }
    if (std::abs(qu) == 32767) { EXPECT_GE(qv, 0) << d.transpose(); ++onEdge; }
  }
  EXPECT_GT(onEdge, 5000);  // the test does reach the edge
}

// Directions within 0.03, 0.1 and 0.5 lattice steps of a lattice point, all over the octahedron:
// the encoder must keep the brute-force closest point (near lattice points the rounded one, far
// from them whichever of the four neighbours is closest).
TEST(SampleEncoding, DirectionsNearLatticePointsKeepTheClosestPoint) {
  Rng rng(43);
  const auto decode = [](int cu, int cv) {
    const double u = std::max(-1.0, cu / 32767.0), v = std::max(-1.0, cv / 32767.0);
    Eigen::Vector3d o(u, v, 1 - std::abs(u) - std::abs(v));
    if (o.z() < 0) o = Eigen::Vector3d((1 - std::abs(v)) * (u >= 0 ? 1 : -1), (1 - std::abs(u)) * (v >= 0 ? 1 : -1), o.z());
    return o.normalized();
  };
  for (int i = 0; i < 20000; ++i) {
    const int lu = int(rng.UniformDouble() * 65534) - 32767, lv = int(rng.UniformDouble() * 65534) - 32767;
    // A point of the square near (lu, lv): offsets up to 0.03, 0.1 and 0.5 lattice steps, so both paths run.
    const double off = i % 3 == 0 ? 0.03 : i % 3 == 1 ? 0.1 : 0.5;
    const double u = (lu + off * (2 * rng.UniformDouble() - 1)) / 32767.0, v = (lv + off * (2 * rng.UniformDouble() - 1)) / 32767.0;
    Eigen::Vector3d o(u, v, 1 - std::abs(u) - std::abs(v));
    if (o.z() < 0) o = Eigen::Vector3d((1 - std::abs(v)) * (u >= 0 ? 1 : -1), (1 - std::abs(u)) * (v >= 0 ? 1 : -1), o.z());
    o.normalize();
    // Rounded to float through memory, so that the reference below sees exactly the float the
    // encoder gets (without the volatile store, GCC 12 at -O3 gave the reference the unrounded
    // double here).
    volatile float rounded[3] = {float(o.x()), float(o.y()), float(o.z())};
    const float rx = rounded[0], ry = rounded[1], rz = rounded[2];
    const Vec3f d(rx, ry, rz);
    Sample s;
    s.direction = d;
    uint8_t a[kSampleBytes];
    EncodeSample(s, a);
    const int16_t qu = int16_t(uint16_t(a[12] | (a[13] << 8))), qv = int16_t(uint16_t(a[14] | (a[15] << 8)));
    // Normalised in double (a Vector3d first: normalising the cast expression loses precision).
    Eigen::Vector3d t = d.cast<double>();
    t.normalize();
    const double stored = decode(qu, qv).dot(t);
    for (int du = -2; du <= 2; ++du)
      for (int dv = -2; dv <= 2; ++dv) {
        const int cu = std::clamp(qu + du, -32767, 32767), cv = std::clamp(qv + dv, -32767, 32767);
        ASSERT_LE(decode(cu, cv).dot(t), stored + 1e-15)
            << "lattice neighbour (" << du << ", " << dv << ") of (" << qu << ", " << qv << ") is closer for " << d.transpose();
      }
  }
}

// EncodeSamples works in chunks of directions (SIMD across samples): every sample of a batch
// longer than several chunks, degenerate ones among them, gets the bytes EncodeSample gives it
// alone.
TEST(SampleEncoding, BatchEncodingEqualsOneAtATime) {
  Rng rng(53);
  std::vector<Sample> samples(1000);
  for (size_t i = 0; i < samples.size(); ++i) {
    Sample& s = samples[i];
    s.position = Vec3f(float(rng.Normal()), float(rng.Normal()), float(rng.Normal()));
    s.direction = Vec3f(float(rng.Normal()), float(rng.Normal()), float(rng.Normal()));
    if (i % 97 == 0) s.direction = Vec3f::Zero();
    if (i % 89 == 0) s.direction[i % 3] = std::nanf("");
    if (i % 83 == 0) s.direction[i % 3] = -std::numeric_limits<float>::infinity();
    s.color = Vec3f(rng.Uniform(), rng.Uniform(), rng.Uniform());
    s.repeat = i % 5 == 0;
  }
  std::vector<uint8_t> batch(samples.size() * kSampleBytes);
  EncodeSamples(samples.data(), samples.size(), batch.data());
  for (size_t i = 0; i < samples.size(); ++i) {
    uint8_t one[kSampleBytes];
    EncodeSample(samples[i], one);
    ASSERT_EQ(std::memcmp(one, batch.data() + i * kSampleBytes, kSampleBytes), 0) << "sample " << i;
  }
}

// The reprojection encodes its hits from arrays (EncodeSampleArrays, colours quantised by
// QuantiseColour): the bytes of EncodeSamples for the same original samples.
TEST(SampleEncoding, ArraysGiveTheBytesOfSamples) {
  Rng rng(59);
  const size_t n = 700;
  std::vector<Sample> samples(n);
  std::vector<Vec3f> positions(n), directions(n), normals(n);
  std::vector<uint16_t> colours(3 * n);
  for (size_t i = 0; i < n; ++i) {
    Sample& s = samples[i];
    s.position = positions[i] = Vec3f(float(rng.Normal()), float(rng.Normal()), float(rng.Normal()));
    s.direction = directions[i] = Vec3f(float(rng.Normal()), float(rng.Normal()), float(rng.Normal()));
    s.normal = normals[i] = Vec3f(float(rng.Normal()), float(rng.Normal()), float(rng.Normal()));
    // Out of range and non-finite channels too: QuantiseColour clamps as EncodeSample does.
    s.color = Vec3f(1.2f * rng.Uniform() - 0.1f, rng.Uniform(), i % 31 == 0 ? std::nanf("") : rng.Uniform());
    for (int k = 0; k < 3; ++k) colours[3 * i + size_t(k)] = QuantiseColour(s.color[k]);
  }
  std::vector<uint8_t> want(n * kSampleBytes), got(n * kSampleBytes, 0xAB);
  EncodeSamples(samples.data(), n, want.data());
  EncodeSampleArrays(n, positions.data(), directions.data(), normals.data(), colours.data(), got.data());
  for (size_t i = 0; i < n; ++i)
    ASSERT_EQ(std::memcmp(want.data() + i * kSampleBytes, got.data() + i * kSampleBytes, kSampleBytes), 0) << "sample " << i;
  EXPECT_EQ(QuantiseColour(0.5f), 32768);
  EXPECT_EQ(QuantiseColour(-1.f), 0);
  EXPECT_EQ(QuantiseColour(2.f), 65535);
}

TEST(SampleEncoding, DegenerateInputsAreStoredSafely) {
  Sample s;
  s.position = Vec3f(0, 0, 0);
  s.direction = Vec3f::Zero();
  s.color = Vec3f(std::nanf(""), -1.f, 2.f);
  uint8_t b[kSampleBytes];
  EncodeSample(s, b);
  const Sample d = DecodeSample(b);
  EXPECT_LT(AngleBetween(d.direction, Vec3f(0, 0, 1)), 1e-6);
  EXPECT_EQ(d.color, Vec3f(0, 0, 1));
  s.direction = Vec3f(std::nanf(""), 0, 1);
  EncodeSample(s, b);
  EXPECT_LT(AngleBetween(DecodeSample(b).direction, Vec3f(0, 0, 1)), 1e-6);
  // Non-unit directions are normalised by the octahedral projection.
  s.direction = Vec3f(0, 10, 0);
  EncodeSample(s, b);
  EXPECT_LT(AngleBetween(DecodeSample(b).direction, Vec3f(0, 1, 0)), 1e-6);
}

TEST(Checksum, Fnv1a64TestVectors) {
  EXPECT_EQ(Checksum64("", 0), 0xcbf29ce484222325ULL);
  EXPECT_EQ(Checksum64("a", 1), 0xaf63dc4c8601ec8cULL);
  EXPECT_EQ(Checksum64("foobar", 6), 0x85944171f73967e8ULL);
  // Chaining over pieces equals one pass.
  EXPECT_EQ(Checksum64("bar", 3, Checksum64("foo", 3)), Checksum64("foobar", 6));
}

// XXH3 64 with seed 0 (the reference values of xxHash 0.8's XXH3_64bits).
TEST(Checksum, Xxh3TestVectors) {
  EXPECT_EQ(FastChecksum64("", 0), 0x2d06800538d394c2ULL);
  EXPECT_EQ(FastChecksum64("a", 1), 0xe6c632b61e964e1fULL);
  EXPECT_EQ(BlockChecksum(2, "a", 1), FastChecksum64("a", 1));
  EXPECT_EQ(BlockChecksum(1, "a", 1), Checksum64("a", 1));
}

// Folders of format versions 1 and 2 (24-byte records without a normal; version 1 with FNV-1a
// block checksums) are still read and verified; their normals read as zero.
TEST(SamplesFolder, OlderVersionsAreStillReadAndVerified) {
  for (const int version : {1, 2}) {
    const std::string dir = test::TempDir() + fmt::format("/SAMPLES{}", version);
    const std::vector<Block> blocks = MakeBlocks(3, 40, 1, 3);
    WriteSamples(dir, blocks, MakeIndex(1));
    const std::string path = dir + "/index.json";
    json j = ReadJson(path);
    // The same records without their last 4 bytes (the normal), at the offsets of 24-byte records.
    const std::string file = ReadFile(dir + "/blocks-000.bin");
    std::string old;
    for (size_t at = 0; at + kSampleBytes <= file.size(); at += kSampleBytes) old += file.substr(at, kSampleBytesV2);
    WriteFileAtomically(dir + "/blocks-000.bin", old);
    j["version"] = version;
    j["sample_bytes"] = kSampleBytesV2;
    int64_t offset = 0;
    for (json& b : j["blocks"]) {
      const int64_t bytes = b["count"].get<int64_t>() * kSampleBytesV2;
      b["offset"] = offset;
      b["bytes"] = bytes;
      b["checksum"] = fmt::format("{:016x}", FastChecksum64(old.data() + offset, size_t(bytes)));
      offset += bytes;
    }
    WriteJson(path, j);
    if (version == 1)  // version 1 checks the blocks against FNV-1a: the XXH3 sums do not match
      Contains(ErrorOf([&] { ReadBlock(dir, ReadSamplesIndex(dir), 0); }), "block 0 checksum mismatch");
    for (json& b : j["blocks"])
      b["checksum"] = fmt::format("{:016x}", BlockChecksum(version, old.data() + b["offset"].get<int64_t>(),
                                                           b["bytes"].get<size_t>()));
    WriteJson(path, j);
    const SamplesIndex index = ReadSamplesIndex(dir);
    EXPECT_EQ(index.version, version);
    EXPECT_EQ(index.sampleBytes, kSampleBytesV2);
    for (int b = 0; b < 3; ++b) {
      const Block got = ReadBlock(dir, index, b);
      ASSERT_EQ(got.samples.size(), blocks[size_t(b)].samples.size());
      for (size_t i = 0; i < got.samples.size(); ++i) {
        EXPECT_EQ(got.samples[i].position, blocks[size_t(b)].samples[i].position);
        EXPECT_EQ(got.samples[i].normal, Vec3f::Zero());
      }
      EXPECT_EQ(ReadBlockSamples(dir, index, b, 5, 10).size(), 10u);
    }
  }
}

TEST(SamplesFolder, WriteReadRoundTripOverSeveralFiles) {
  const std::string dir = test::TempDir() + "/SAMPLES";
  const std::vector<Block> blocks = MakeBlocks(7, 100, 3, 1);
  // ~2 blocks per file.
  WriteSamples(dir, blocks, MakeIndex(3), 250 * kSampleBytes);
  EXPECT_TRUE(fs::exists(dir + "/blocks-000.bin"));
  EXPECT_TRUE(fs::exists(dir + "/blocks-003.bin"));
  EXPECT_FALSE(fs::exists(dir + "/blocks-004.bin"));
  for (const auto& e : fs::directory_iterator(dir)) EXPECT_NE(e.path().filename().string()[0], '.') << e.path();

  const SamplesIndex index = ReadSamplesIndex(dir);
  EXPECT_EQ(index.version, kSamplesVersion);
  EXPECT_EQ(index.objects, MakeIndex(3).objects);
  EXPECT_EQ(index.background, Vec3f(0.25f, 0.5f, 1.0f));
  EXPECT_EQ(index.stats.trainingPixels, 123456);
  EXPECT_EQ(index.stats.skippedMiss, 7);
  EXPECT_EQ(index.stats.skippedMasked, 8);
  EXPECT_EQ(index.stats.skippedInvalidDepth, 9);
  EXPECT_EQ(index.stats.skippedOutsideFov, 10);
  EXPECT_EQ(index.stats.directionsPerArea, std::vector<double>(3, 1.5));
  EXPECT_EQ(index.params["block_samples"], 64);
  ASSERT_EQ(index.blocks.size(), blocks.size());

  std::vector<int64_t> originals(3, 0);
  for (size_t b = 0; b < blocks.size(); ++b) {
    const BlockInfo& info = index.blocks[b];
    EXPECT_EQ(info.objectId, blocks[b].objectId);
    EXPECT_EQ(info.count, int64_t(blocks[b].samples.size()));
    EXPECT_EQ(info.bytes, info.count * kSampleBytes);
    Bounds3f bounds;
    int64_t padding = 0;
    for (const Sample& s : blocks[b].samples) {
      bounds.Extend(s.position);
      padding += s.repeat ? 1 : 0;
    }
    EXPECT_EQ(info.paddingCount, padding);
    EXPECT_EQ(info.bounds.min, bounds.min);
    EXPECT_EQ(info.bounds.max, bounds.max);
    originals[size_t(info.objectId)] += info.count - padding;

    const Block r = ReadBlock(dir, index, int(b));
    EXPECT_EQ(r.objectId, blocks[b].objectId);
    EXPECT_EQ(r.paddingCount, padding);
    ASSERT_EQ(r.samples.size(), blocks[b].samples.size());
    for (size_t i = 0; i < r.samples.size(); ++i) {
      uint8_t enc[kSampleBytes];
      EncodeSample(blocks[b].samples[i], enc);
      const Sample expect = DecodeSample(enc);
      EXPECT_EQ(r.samples[i].position, expect.position);
      EXPECT_EQ(r.samples[i].direction, expect.direction);
      EXPECT_EQ(r.samples[i].color, expect.color);
      EXPECT_EQ(r.samples[i].repeat, expect.repeat);
    }
  }
  EXPECT_EQ(index.stats.samplesPerObject, originals);  // computed by Finish when not given
  EXPECT_EQ(index.StoredSamples(), 7 * 100 + 21);
}

TEST(SamplesFolder, PrefixAndWindowReadsReadOnlyWhatTheyAskFor) {
  const std::string dir = test::TempDir();
  const std::vector<Block> blocks = MakeBlocks(3, 50, 1, 2);
  WriteSamples(dir, blocks, MakeIndex(1));
  const SamplesIndex index = ReadSamplesIndex(dir);
  const Block full = ReadBlock(dir, index, 1);
  const Block prefix = ReadBlock(dir, index, 1, 10);
  ASSERT_EQ(prefix.samples.size(), 10u);
  for (size_t i = 0; i < 10; ++i) EXPECT_EQ(prefix.samples[i].position, full.samples[i].position);
  int64_t repeats = 0;
  for (const Sample& s : prefix.samples) repeats += s.repeat ? 1 : 0;
  EXPECT_EQ(prefix.paddingCount, repeats);
  EXPECT_EQ(ReadBlock(dir, index, 1, 1000).samples.size(), full.samples.size());
  const std::vector<Sample> window = ReadBlockSamples(dir, index, 1, 20, 15);
  ASSERT_EQ(window.size(), 15u);
  for (size_t i = 0; i < 15; ++i) EXPECT_EQ(window[i].position, full.samples[20 + i].position);
  EXPECT_EQ(ReadBlockSamples(dir, index, 1, 45, 100).size(), full.samples.size() - 45);
  EXPECT_TRUE(ReadBlockSamples(dir, index, 1, 1000, 5).empty());
  Contains(ErrorOf([&] { ReadBlock(dir, index, 3); }), "no block 3 (the index has 3 blocks)");
  Contains(ErrorOf([&] { ReadBlock(dir, index, -1); }), "no block -1");
}

TEST(SamplesFolder, FlippedByteGivesChecksumErrorNamingFileAndBlock) {
  const std::string dir = test::TempDir() + "/SAMPLES";
  WriteSamples(dir, MakeBlocks(3, 40, 1, 3), MakeIndex(1));
  const SamplesIndex index = ReadSamplesIndex(dir);
  // A colour byte in the middle of block 1 (flags would be caught without a checksum too).
  const int64_t at = index.blocks[1].offset + 5 * kSampleBytes + 17;
  {
    std::fstream f(dir + "/blocks-000.bin", std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(at);
    char c = 0;
    f.read(&c, 1);
    c = char(c ^ 0x10);
    f.seekp(at);
    f.write(&c, 1);
  }
  EXPECT_NO_THROW(ReadBlock(dir, index, 0));
  EXPECT_NO_THROW(ReadBlock(dir, index, 2));
  Contains(ErrorOf([&] { ReadBlock(dir, index, 1); }), "SAMPLES/blocks-000.bin: block 1 checksum mismatch (corrupted file)");
  // A prefix before the flipped byte cannot be checksummed and reads fine (documented).
  EXPECT_EQ(ReadBlock(dir, index, 1, 5).samples.size(), 5u);
}

TEST(SamplesFolder, CorruptPrefixIsCaughtWhereItCanBe) {
  const std::string dir = test::TempDir();
  WriteSamples(dir, MakeBlocks(1, 20, 1, 4), MakeIndex(1));
  const SamplesIndex index = ReadSamplesIndex(dir);
  {
    std::fstream f(dir + "/blocks-000.bin", std::ios::in | std::ios::out | std::ios::binary);
    const char bad[2] = {char(0x06), 0};  // unknown flag bits in sample 2
    f.seekp(2 * kSampleBytes + 22);
    f.write(bad, 2);
  }
  Contains(ErrorOf([&] { ReadBlock(dir, index, 0, 5); }), "block 0: sample 2 has unknown flags 0x0006");
  Contains(ErrorOf([&] { ReadBlock(dir, index, 0); }), "checksum mismatch");
}

// index.json's blocks are written as text (SamplesWriter::Finish): bounds must read back bit for
// bit whatever the float (integral, negative zero, tiny, huge, not short in decimal), and a
// folder without blocks must still give a valid index.
TEST(SamplesFolder, BlockBoundsReadBackExactly) {
  const float values[] = {1.f, -0.f, 0.1f, -3.f, 1e-30f, 3.0e38f, 16777217.f, -7.1234567e-5f, 0.f};
  std::vector<Block> blocks;
  for (size_t i = 0; i + 1 < std::size(values); ++i) {
    Block& b = blocks.emplace_back();
    b.objectId = 0;
    for (float v : {values[i], values[i + 1]}) {
      Sample& s = b.samples.emplace_back();
      s.position = Vec3f(v, -v, v * 0.5f);
      s.direction = Vec3f(0, 0, 1);
    }
  }
  const std::string dir = test::TempDir() + "/bounds";
  WriteSamples(dir, blocks, MakeIndex(1));
  const SamplesIndex index = ReadSamplesIndex(dir);
  ASSERT_EQ(index.blocks.size(), blocks.size());
  for (size_t i = 0; i < blocks.size(); ++i) {
    Bounds3f want;
    for (const Sample& s : blocks[i].samples) want.Extend(s.position);
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(std::memcmp(&index.blocks[i].bounds.min[k], &want.min[k], 4), 0) << "block " << i << " min " << k;
      EXPECT_EQ(std::memcmp(&index.blocks[i].bounds.max[k], &want.max[k], 4), 0) << "block " << i << " max " << k;
    }
  }
  const std::string empty = test::TempDir() + "/no-blocks";
  WriteSamples(empty, {}, MakeIndex(1));
  EXPECT_TRUE(ReadSamplesIndex(empty).blocks.empty());
}

TEST(SamplesFolder, TruncatedFileIsReportedByIndexAndBlockReads) {
  const std::string dir = test::TempDir() + "/SAMPLES";
  WriteSamples(dir, MakeBlocks(4, 30, 2, 5), MakeIndex(2));
  const SamplesIndex index = ReadSamplesIndex(dir);
  const std::string file = dir + "/blocks-000.bin";
  fs::resize_file(file, fs::file_size(file) - 10);
  const std::string e = ErrorOf([&] { ReadSamplesIndex(dir); });
  Contains(e, "SAMPLES/blocks-000.bin: truncated file");
  Contains(e, "block 3 needs bytes");
  // An index read before the truncation: the block read checks the size again.
  Contains(ErrorOf([&] { ReadBlock(dir, index, 3); }), "SAMPLES/blocks-000.bin: truncated file");
  EXPECT_NO_THROW(ReadBlock(dir, index, 0));
  fs::remove(file);
  Contains(ErrorOf([&] { ReadSamplesIndex(dir); }), "SAMPLES/blocks-000.bin: missing block file (listed by block 0)");
}

TEST(SamplesFolder, IndexErrorsAreClear) {
  const std::string dir = test::TempDir() + "/SAMPLES";
  WriteSamples(dir, MakeBlocks(3, 10, 2, 6), MakeIndex(2));
  const std::string path = dir + "/index.json";
  const json good = ReadJson(path);
  auto expectError = [&](const std::function<void(json&)>& edit, const std::string& part) {
    json j = good;
    edit(j);
    WriteJson(path, j);
    Contains(ErrorOf([&] { ReadSamplesIndex(dir); }), part);
  };
  expectError([](json& j) { j["version"] = 4; }, "SAMPLES/index.json: format version 4 is newer than this smoe (3)");
  expectError([](json& j) { j["version"] = "one"; }, "SAMPLES/index.json: field 'version' must be an integer");
  expectError([](json& j) { j["format"] = "smoe-model"; }, "not a smoe SAMPLES index");
  expectError([](json& j) { j.erase("blocks"); }, "SAMPLES/index.json: missing field 'blocks'");
  expectError([](json& j) { j["blocks"][1]["object"] = 2; },
              "SAMPLES/index.json: block 1: object ID 2 is out of range (the index names 2 objects)");
  expectError([](json& j) { j["blocks"][2]["bytes"] = 11 * kSampleBytes + 1; }, "block 2: 309 bytes for 12 samples");
  expectError([](json& j) { j["blocks"][0]["count"] = 0; }, "block 0: field 'count' = 0 is out of range");
  expectError([](json& j) { j["blocks"][0]["padding"] = 1000; }, "block 0: field 'padding' = 1000 is out of range");
  expectError([](json& j) { j["blocks"][0]["offset"] = -5; }, "block 0: field 'offset' = -5 is out of range");
  expectError([](json& j) { j["blocks"][0]["offset"] = 1000000; }, "truncated file");
  expectError([](json& j) { j["blocks"][0]["file"] = "../blocks-000.bin"; }, "block 0: field 'file' must be a file name");
  expectError([](json& j) { j["blocks"][0]["checksum"] = 12; }, "block 0: field 'checksum' must be 16 hex digits");
  expectError([](json& j) { j["blocks"][0]["bounds"]["min"] = {0, 0}; }, "block 0: bounds: field 'min' must be an array of 3");
  expectError([](json& j) { j["counts"]["samples"] = 1; }, "counts disagree with the blocks");
  expectError([](json& j) { j["stats"]["samples_per_object"] = {1}; }, "samples_per_object has 1 entries for 2 objects");
  expectError([](json& j) { j["objects"][0] = 3; }, "objects[0] must be a string");
  WriteFileAtomically(path, "{\"format\": \"smoe-samples\", \"version\": ");
  Contains(ErrorOf([&] { ReadSamplesIndex(dir); }), "SAMPLES/index.json: malformed JSON");
  WriteFileAtomically(path, "[1, 2]");
  Contains(ErrorOf([&] { ReadSamplesIndex(dir); }), "SAMPLES/index.json: not a JSON object");
  fs::remove(path);
  Contains(ErrorOf([&] { ReadSamplesIndex(dir); }), "SAMPLES/index.json: no such file");
  WriteJson(path, good);
  EXPECT_NO_THROW(ReadSamplesIndex(dir));
}

TEST(SamplesFolder, RewriteReplacesOldRunAndUnfinishedWriterLeavesItIntact) {
  const std::string dir = test::TempDir();
  WriteSamples(dir, MakeBlocks(6, 20, 1, 7), MakeIndex(1), 30 * kSampleBytes);
  EXPECT_TRUE(fs::exists(dir + "/blocks-005.bin"));
  {
    SamplesWriter w(dir);
    w.AddBlock(MakeBlocks(1, 5, 1, 8)[0]);
    // Destroyed without Finish: the previous SAMPLES still reads completely.
  }
  SamplesIndex old = ReadSamplesIndex(dir);
  ASSERT_EQ(old.blocks.size(), 6u);
  for (int b = 0; b < 6; ++b) EXPECT_NO_THROW(ReadBlock(dir, old, b));
  for (const auto& e : fs::directory_iterator(dir)) EXPECT_NE(e.path().filename().string()[0], '.') << e.path();

  WriteSamples(dir, MakeBlocks(2, 20, 1, 9), MakeIndex(1));
  EXPECT_TRUE(fs::exists(dir + "/blocks-000.bin"));
  EXPECT_FALSE(fs::exists(dir + "/blocks-001.bin"));  // stale files of the larger run removed
  EXPECT_FALSE(fs::exists(dir + "/blocks-005.bin"));
  const SamplesIndex index = ReadSamplesIndex(dir);
  ASSERT_EQ(index.blocks.size(), 2u);
  EXPECT_NO_THROW(ReadBlock(dir, index, 1));
}

TEST(SamplesFolder, StreamingWriterValidatesBlocks) {
  const std::string dir = test::TempDir();
  SamplesWriter w(dir);
  EXPECT_EQ(w.AddBlock(MakeBlocks(1, 3, 1, 10)[0]), 0);
  Block b = MakeBlocks(1, 3, 1, 11)[0];
  b.objectId = 1;
  EXPECT_EQ(w.AddBlock(b), 1);
  EXPECT_EQ(w.Blocks().size(), 2u);
  EXPECT_EQ(w.Blocks()[1].offset, 3 * kSampleBytes);
  Contains(ErrorOf([&] { w.AddBlock(Block{}); }), "block 2 has no samples");
  Block nan = b;
  nan.samples[1].position.y() = std::nanf("");
  Contains(ErrorOf([&] { w.AddBlock(nan); }), "block 2 sample 1 has a non-finite position");
  Contains(ErrorOf([&] { w.Finish(MakeIndex(1)); }), "block 1 has object ID 1 but the index names 1 objects");
  EXPECT_FALSE(fs::exists(dir + "/index.json"));
  w.Finish(MakeIndex(2));
  EXPECT_EQ(ReadSamplesIndex(dir).blocks.size(), 2u);
  Contains(ErrorOf([&] { w.AddBlock(b); }), "not open");
}

}  // namespace smoe
