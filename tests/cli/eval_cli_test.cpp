// smoe eval through the command line: identical renders, report files, and the error cases.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "smoe/core/fs.h"
#include "smoe/eval/eval.h"
#include "smoe/io/dataset.h"
#include "smoe/io/image.h"
#include "test_util.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;

struct Set {
  std::string dir;
  int status = -1;
  std::string log;
};

const Set& TinySet() {
  static Set s = [] {
    Set r;
    r.dir = test::TempDir() + "/eval";
    r.status = test::Run(test::SmoeBinary() + " capture tiny --rig sphere --inward --count 4 --holdout 2 --res 32x24 --spp 1 --out " +
                             r.dir + "/ds",
                         &r.log);
    return r;
  }();
  return s;
}

// RENDERS = copies of the test views' ground truth.
std::string CopyRenders(const Set& s, const std::string& name) {
  const std::string out = s.dir + "/" + name;
  fs::create_directories(out);
  const Dataset ds = ReadDataset(s.dir + "/ds");
  for (int f : ds.Split("test")) fs::copy_file(ds.frames[f].imagePath, out + "/" + ds.frames[f].name + ".png", fs::copy_options::overwrite_existing);
  return out;
}

TEST(EvalCli, IdenticalRendersGive100DbAndWellFormedReports) {
  const Set& s = TinySet();
  ASSERT_EQ(s.status, 0) << s.log;
  const std::string renders = CopyRenders(s, "same");
  std::string out;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " eval " + renders + " --dataset " + s.dir + "/ds", &out), 0) << out;
  EXPECT_NE(out.find("PSNR 100.00 dB"), std::string::npos) << out;
  const std::string ev = renders + ".eval";
  const auto j = nlohmann::json::parse(ReadFile(ev + "/eval.json"));
  EXPECT_DOUBLE_EQ(j["mean"]["psnr"].get<double>(), 100.0);
  EXPECT_DOUBLE_EQ(j["mean"]["psnr_fg"].get<double>(), 100.0);
  EXPECT_NEAR(j["mean"]["ssim"].get<double>(), 1.0, 1e-12);
  ASSERT_EQ(j["views"].size(), 2u);
  for (const char* k : {"name", "psnr", "psnr_fg", "ssim"}) EXPECT_TRUE(j["views"][0].contains(k)) << k;
  EXPECT_EQ(j["split"], "test");
  EXPECT_TRUE(fs::exists(ev + "/eval.md"));
  EXPECT_TRUE(fs::exists(ev + "/contact-sheet.png"));
  const ImageInfo sheet = ReadImageInfo(ev + "/contact-sheet.png");
  EXPECT_EQ(sheet.width, 3 * 192);
  EXPECT_EQ(sheet.height, 2 * 144);
  EXPECT_TRUE(fs::exists(ev + "/" + j["views"][0]["name"].get<std::string>() + "-error.png"));
  // Nothing was written into RENDERS.
  int files = 0;
  for (const auto& e : fs::directory_iterator(renders)) files += e.is_regular_file();
  EXPECT_EQ(files, 2);
}

// Pixels outside a fisheye's image circle are outside the image: renders that differ from the
// ground truth only there score as identical.
TEST(EvalCli, FisheyePixelsOutsideTheCircleAreNotCompared) {
  const std::string dir = test::TempDir() + "/fisheye";
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " capture tiny --rig sphere --inward --count 4 --holdout 2 --res 32x32 "
                          "--spp 1 --camera equidistant --fov 150 --out " + dir + "/ds",
                      &log),
            0)
      << log;
  const Dataset ds = ReadDataset(dir + "/ds");
  fs::create_directories(dir + "/r");
  int outside = 0;
  for (int f : ds.Split("test")) {
    const Frame& fr = ds.frames[size_t(f)];
    ImageF img = ReadImage(fr.imagePath);
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x)
        if (!GenerateRay(fr.camera, Vec2d(x + 0.5, y + 0.5))) {
          ++outside;
          for (int c = 0; c < 3; ++c) img.pixels[(size_t(y) * size_t(img.width) + size_t(x)) * size_t(img.channels) + size_t(c)] = 1.f - img.pixels[(size_t(y) * size_t(img.width) + size_t(x)) * size_t(img.channels) + size_t(c)];
        }
    std::vector<uint8_t> rgb(size_t(img.width) * size_t(img.height) * 3);
    for (size_t k = 0; k < rgb.size() / 3; ++k)
      for (size_t c = 0; c < 3; ++c) rgb[3 * k + c] = ToByte(img.pixels[k * size_t(img.channels) + c]);
    WritePng8(dir + "/r/" + fr.name + ".png", img.width, img.height, 3, rgb);
  }
  ASSERT_GT(outside, 100);  // the corners of a square fisheye image
  std::string out;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " eval " + dir + "/r --dataset " + dir + "/ds", &out), 0) << out;
  const auto j = nlohmann::json::parse(ReadFile(dir + "/r.eval/eval.json"));
  EXPECT_DOUBLE_EQ(j["mean"]["psnr"].get<double>(), 100.0) << out;
  EXPECT_NEAR(j["mean"]["ssim"].get<double>(), 1.0, 1e-12);
}

TEST(EvalCli, ErrorsNameTheFile) {
  const Set& s = TinySet();
  ASSERT_EQ(s.status, 0) << s.log;
  const std::string renders = CopyRenders(s, "bad");
  std::string out;
  // Missing view.
  const Dataset ds = ReadDataset(s.dir + "/ds");
  const std::string victim = renders + "/" + ds.frames[ds.Split("test")[0]].name + ".png";
  fs::remove(victim);
  EXPECT_NE(test::Run(test::SmoeBinary() + " eval " + renders + " --dataset " + s.dir + "/ds", &out), 0);
  EXPECT_NE(out.find(victim), std::string::npos) << out;
  // Wrong size.
  WritePng8(victim, 8, 8, 3, std::vector<uint8_t>(8 * 8 * 3, 0));
  EXPECT_NE(test::Run(test::SmoeBinary() + " eval " + renders + " --dataset " + s.dir + "/ds", &out), 0);
  EXPECT_NE(out.find("8x8"), std::string::npos) << out;
  // EVAL inside RENDERS.
  EXPECT_NE(test::Run(test::SmoeBinary() + " eval " + renders + " --dataset " + s.dir + "/ds --out " + renders + "/ev", &out), 0);
  EXPECT_NE(out.find("inside RENDERS"), std::string::npos) << out;
}

TEST(EvalCli, SeveralRendersNeedOutAndDistinctNames) {
  const Set& s = TinySet();
  ASSERT_EQ(s.status, 0) << s.log;
  const std::string a = CopyRenders(s, "cmp-a"), b = CopyRenders(s, "cmp-b");
  std::string out;
  EXPECT_NE(test::Run(test::SmoeBinary() + " eval " + a + " " + b + " --dataset " + s.dir + "/ds", &out), 0);
  EXPECT_NE(out.find("needs --out"), std::string::npos) << out;
  EXPECT_NE(test::Run(test::SmoeBinary() + " eval " + a + " " + a + "/ --dataset " + s.dir + "/ds --out " + s.dir + "/cmp", &out), 0);
  EXPECT_NE(out.find("two RENDERS folders are named 'cmp-a'"), std::string::npos) << out;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " eval " + a + " " + b + " --dataset " + s.dir + "/ds --out " + s.dir + "/cmp", &out), 0)
      << out;
  const auto j = nlohmann::json::parse(ReadFile(s.dir + "/cmp/comparison.json"));
  ASSERT_EQ(j["rows"].size(), 2u);
  EXPECT_DOUBLE_EQ(j["rows"][0]["psnr"].get<double>(), 100.0);
  EXPECT_TRUE(fs::exists(s.dir + "/cmp/cmp-b/eval.json"));
  EXPECT_TRUE(fs::exists(s.dir + "/cmp/rd.svg"));
}

// Renders from another tool: named in their own order (2.png before 10.png), labelled, sized.
TEST(EvalCli, OtherToolsRendersPairByOrderWithLabelAndSize) {
  const Set& s = TinySet();
  ASSERT_EQ(s.status, 0) << s.log;
  const Dataset ds = ReadDataset(s.dir + "/ds");
  const std::vector<int> test = ds.Split("test");
  ASSERT_EQ(test.size(), 2u);
  const std::string ext = s.dir + "/ext";
  fs::create_directories(ext);
  // Natural order pairs 2.png with the first view and 10.png with the second; byte order would
  // swap them (and score two different views against each other).
  fs::copy_file(ds.frames[size_t(test[0])].imagePath, ext + "/2.png", fs::copy_options::overwrite_existing);
  fs::copy_file(ds.frames[size_t(test[1])].imagePath, ext + "/10.png", fs::copy_options::overwrite_existing);
  const std::vector<std::string> order = RenderImagesInOrder(ext);
  ASSERT_EQ(order.size(), 2u);
  EXPECT_EQ(fs::path(order[0]).filename(), "2.png");
  std::string out;
  const std::string e = test::SmoeBinary() + " eval ";
  EXPECT_NE(test::Run(e + ext + " --dataset " + s.dir + "/ds", &out), 0);
  EXPECT_NE(out.find("--match order"), std::string::npos) << out;
  ASSERT_EQ(test::Run(e + ext + " --dataset " + s.dir + "/ds --match order", &out), 0) << out;
  EXPECT_NE(out.find("PSNR 100.00 dB"), std::string::npos) << out;
  const auto one = nlohmann::json::parse(ReadFile(ext + ".eval/eval.json"));
  EXPECT_EQ(one["views"][1]["render"], "10.png");
  EXPECT_EQ(one["views"][1]["name"], ds.frames[size_t(test[1])].name);
  // A third image: the counts differ, and eval says so.
  fs::copy_file(ext + "/2.png", ext + "/11.png");
  EXPECT_NE(test::Run(e + ext + " --dataset " + s.dir + "/ds --match order", &out), 0);
  EXPECT_NE(out.find("3 images but the test split"), std::string::npos) << out;
  fs::remove(ext + "/11.png");

  // Labels and sizes, one per folder; bits per training pixel from the data set's training views.
  const std::string ours = CopyRenders(s, "ours");
  const std::string cmp = s.dir + "/cmp-ext";
  EXPECT_NE(test::Run(e + ours + " " + ext + " --dataset " + s.dir + "/ds --match order --label a --out " + cmp, &out), 0);
  EXPECT_NE(out.find("--label given 1 times for 2"), std::string::npos) << out;
  ASSERT_EQ(test::Run(e + ours + " " + ext + " --dataset " + s.dir + "/ds --match order --label mine,3dgs --size-bytes 0,1000 --out " + cmp, &out), 0)
      << out;
  const auto j = nlohmann::json::parse(ReadFile(cmp + "/comparison.json"));
  ASSERT_EQ(j["rows"].size(), 2u);
  EXPECT_EQ(j["rows"][0]["label"], "mine");
  EXPECT_EQ(j["rows"][1]["label"], "3dgs");
  EXPECT_EQ(j["rows"][1]["method"], "3dgs");
  int64_t pixels = 0;
  for (int f : ds.Split("train")) pixels += int64_t(ds.frames[size_t(f)].camera.width) * ds.frames[size_t(f)].camera.height;
  EXPECT_EQ(j["rows"][1]["size"]["bytes"], 1000);
  EXPECT_DOUBLE_EQ(j["rows"][1]["size"]["bits_per_pixel"].get<double>(), 8000.0 / double(pixels));
  EXPECT_TRUE(fs::exists(cmp + "/3dgs/eval.json"));
  EXPECT_NE(ReadFile(cmp + "/comparison.md").find("| 3dgs | 3dgs | given by --size-bytes | 1000 |"), std::string::npos);
}

}  // namespace
}  // namespace smoe
