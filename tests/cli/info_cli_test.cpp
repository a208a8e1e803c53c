// `smoe info` on SAMPLES folders and on proxies with --original, run as a user would.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <regex>
#include <set>

#include "smoe/preprocess/proxy.h"
#include "smoe/io/samples.h"
#include "smoe/scene/gltf.h"
#include "smoe/scene/mesh_gen.h"
#include "test_util.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

std::string Info(const std::string& args, int* status) {
  std::string out;
  *status = test::Run(test::SmoeBinary() + " info " + args, &out);
  return out;
}

// The number after `label` on the line that has it (first match), or NaN.
double NumberAfter(const std::string& text, const std::string& label) {
  const size_t at = text.find(label);
  if (at == std::string::npos) return std::nan("");
  return std::strtod(text.c_str() + at + label.size(), nullptr);
}

// Captures the tiny scene (3 views of 16x12), makes its proxy and preprocesses it into small
// blocks; returns the SAMPLES folder.
std::string MakeSamples(const std::string& dir) {
  std::string log;
  const std::string smoe = test::SmoeBinary();
  EXPECT_EQ(test::Run(smoe + " capture tiny --rig orbit --count 3 --res 16x12 --spp 1 --out " + dir + "/set", &log), 0)
      << log;
  EXPECT_EQ(test::Run(smoe + " proxy tiny --ratio 0.5 --out " + dir + "/proxy.glb", &log), 0) << log;
  EXPECT_EQ(test::Run(smoe + " preprocess " + dir + "/set --proxy " + dir + "/proxy.glb --block-samples 64 --out " +
                          dir + "/samples",
                      &log),
            0)
      << log;
  return dir + "/samples";
}

TEST(InfoCli, SamplesFolderShowsCountsSizeAndBitsPerPixel) {
  const std::string dir = test::TempDir();
  const std::string samples = MakeSamples(dir);
  const SamplesIndex idx = ReadSamplesIndex(samples);
  ASSERT_GT(idx.blocks.size(), 1u);
  int status = 0;
  const std::string out = Info(samples, &status);
  ASSERT_EQ(status, 0) << out;

  EXPECT_EQ(NumberAfter(out, "blocks: "), double(idx.blocks.size())) << out;
  EXPECT_EQ(NumberAfter(out, "samples: "), double(idx.StoredSamples())) << out;
  EXPECT_TRUE(Contains(out, fmt::format("{} padding", idx.PaddingSamples()))) << out;
  EXPECT_EQ(idx.stats.trainingPixels, 3 * 16 * 12);
  EXPECT_EQ(NumberAfter(out, "training pixels: "), 576.0) << out;
  EXPECT_TRUE(Contains(out, "background: (")) << out;

  // Size on disk: every block file plus the index; bits per training pixel from the block bytes.
  std::set<std::string> files;
  for (const BlockInfo& b : idx.blocks) files.insert(b.file);
  int64_t blockBytes = 0;
  for (const std::string& f : files) blockBytes += int64_t(fs::file_size(fs::path(samples) / f));
  const int64_t total = blockBytes + int64_t(fs::file_size(fs::path(samples) / "index.json"));
  EXPECT_TRUE(Contains(out, fmt::format("({} bytes:", total))) << out;
  EXPECT_NEAR(NumberAfter(out, "bits per training pixel: "), 8.0 * double(blockBytes) / 576.0, 0.006) << out;
  EXPECT_EQ(blockBytes, idx.StoredSamples() * kSampleBytes);

  // One row per object with its path and original sample count; the counts add up.
  int64_t sum = 0;
  for (size_t i = 0; i < idx.objects.size(); ++i) {
    const std::regex row(fmt::format(R"(\n\s+{}\s+{}\s+\d+\s+\d+\s+\S+\s+{}\n)", i, idx.stats.samplesPerObject[i],
                                     idx.objects[i]));
    EXPECT_TRUE(std::regex_search(out, row)) << idx.objects[i] << "\n" << out;
    sum += idx.stats.samplesPerObject[i];
  }
  EXPECT_EQ(sum, idx.StoredSamples() - idx.PaddingSamples());
  EXPECT_TRUE(Contains(out, "partition=median")) << out;

  // index.json itself names the same folder.
  const std::string viaIndex = Info(samples + "/index.json", &status);
  EXPECT_EQ(status, 0) << viaIndex;
  EXPECT_EQ(NumberAfter(viaIndex, "blocks: "), double(idx.blocks.size()));
}

TEST(InfoCli, DamagedSamplesFolderFailsNamingTheFile) {
  const std::string dir = test::TempDir();
  const std::string samples = MakeSamples(dir);
  const SamplesIndex idx = ReadSamplesIndex(samples);
  const fs::path block = fs::path(samples) / idx.blocks.back().file;
  fs::resize_file(block, fs::file_size(block) - 10);
  int status = 0;
  const std::string out = Info(samples, &status);
  EXPECT_NE(status, 0) << out;
  EXPECT_TRUE(Contains(out, idx.blocks.back().file)) << out;
}

// A fine sphere and a box: the boxed proxy is far from the sphere, the undecimated proxy is not.
std::string WriteScene(const std::string& dir) {
  Scene s;
  s.materials.resize(1);
  TriangleMesh ball = MakeUvSphere(0.5f, 48, 24);
  TriangleMesh crate = MakeBox(Vec3f(0.6f, 0.4f, 0.3f), 2);
  TransformMesh(crate, TranslationMatrix(Vec3d(1.2, 0, 0)));
  s.objects.push_back(Object{"group/ball", 0, ball});
  s.objects.push_back(Object{"crate", 1, crate});
  SaveGltf(s, dir + "/scene.glb");
  return dir + "/scene.glb";
}

// The Hausdorff distance printed on the row of object `path`.
double PrintedHausdorff(const std::string& out, const std::string& path) {
  const std::regex row("hausdorff ([0-9.eE+-]+) \\([^)]*\\)  " + path + "\n");
  std::smatch m;
  if (!std::regex_search(out, m, row)) return std::nan("");
  return std::stod(m[1].str());
}

TEST(InfoCli, ProxyWithOriginalPrintsPerObjectHausdorff) {
  const std::string dir = test::TempDir();
  const std::string scene = WriteScene(dir);
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " proxy " + scene + " --boxes --out " + dir + "/boxes.glb", &log), 0) << log;
  int status = 0;
  const std::string out = Info(dir + "/boxes.glb --original " + scene + " --hausdorff-samples 3000", &status);
  ASSERT_EQ(status, 0) << out;
  // Same value as the library, for the same samples and seed.
  const std::vector<double> expected = ObjectHausdorff(LoadGltf(dir + "/boxes.glb"), LoadGltf(scene), 3000);
  const double ball = PrintedHausdorff(out, "group/ball"), crate = PrintedHausdorff(out, "crate");
  EXPECT_NEAR(ball, expected[0], 1e-3 * expected[0]) << out;
  // A box around a sphere of radius 0.5: its corners are sqrt(3) * 0.5 - 0.5 = 0.366 away.
  EXPECT_NEAR(ball, 0.366, 0.02) << out;
  EXPECT_LT(crate, 1e-4) << out;
  EXPECT_TRUE(Contains(out, "max over 2 matched objects")) << out;

  // A proxy object the original lacks is named as such, and so is an original object the proxy lacks.
  Scene other = LoadGltf(scene);
  other.objects[1].path = "renamed";
  SaveGltf(other, dir + "/other.glb");
  const std::string mismatch = Info(dir + "/other.glb --original " + scene + " --hausdorff-samples 500", &status);
  ASSERT_EQ(status, 0) << mismatch;
  EXPECT_TRUE(std::regex_search(mismatch, std::regex("not in the original  renamed\n"))) << mismatch;
  EXPECT_TRUE(Contains(mismatch, "missing from the proxy: crate")) << mismatch;
  EXPECT_LT(PrintedHausdorff(mismatch, "group/ball"), 1e-4) << mismatch;

  // A built-in scene name works as the original (and as FILE).
  ASSERT_EQ(test::Run(test::SmoeBinary() + " proxy tiny --boxes --out " + dir + "/tiny.glb", &log), 0) << log;
  const std::string builtin = Info(dir + "/tiny.glb --original tiny --hausdorff-samples 500", &status);
  ASSERT_EQ(status, 0) << builtin;
  EXPECT_TRUE(Contains(builtin, "max over 3 matched objects")) << builtin;
}

TEST(InfoCli, BadArgumentsFailNamingTheArgument) {
  const std::string dir = test::TempDir();
  const std::string scene = WriteScene(dir);
  struct Case {
    std::string args, message;
  };
  const Case cases[] = {
      {dir + "/missing.glb", "missing.glb"},
      {dir + " --original " + scene, "--original"},
      {scene + " --original " + dir + "/nowhere.glb", "nowhere.glb"},
      {scene + " --original " + scene + " --hausdorff-samples 0", "--hausdorff-samples"},
  };
  for (const Case& c : cases) {
    int status = 0;
    const std::string out = Info(c.args, &status);
    EXPECT_NE(status, 0) << c.args;
    EXPECT_TRUE(Contains(out, c.message)) << c.args << "\n" << out;
    EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << c.args << "\n" << out;  // one line
  }
}

}  // namespace
}  // namespace smoe
