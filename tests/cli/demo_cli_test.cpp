// smoe demo end to end at a tiny size (issue 6: "a short end-to-end run of the demo pipeline at
// tiny resolution passes on CI"), and its parameter checks.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "smoe/core/fs.h"
#include "smoe/io/dataset.h"
#include "test_util.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;

TEST(DemoCli, TinyRunWritesTableReportAndHonestSizes) {
  const std::string dir = test::TempDir() + "/demo";
  std::string out;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " demo --out " + dir +
                          " --scene tiny --views 8 --holdout 2 --res 32x32 --spp 1 --kernels 64,16 --max-iters 5",
                      &out),
            0)
      << out;
  // The comparison table is printed last, then the model and the report.
  EXPECT_NE(out.find("| smoe-16 | smoe (16 kernels) |"), std::string::npos) << out;
  EXPECT_NE(out.find("| ulr | ulr | training images (PNG) |"), std::string::npos) << out;
  EXPECT_NE(out.find("report: "), std::string::npos) << out;
  const auto j = nlohmann::json::parse(ReadFile(dir + "/eval/comparison.json"));
  ASSERT_EQ(j["rows"].size(), 6u);
  std::vector<std::string> methods;
  for (const auto& r : j["rows"]) {
    methods.push_back(r["method"]);
    EXPECT_TRUE(std::isfinite(r["psnr"].get<double>()));
    EXPECT_GT(r["psnr"].get<double>(), 8.0) << r.dump();
    ASSERT_TRUE(r.contains("size")) << r.dump();
    const auto& z = r["size"];
    EXPECT_NEAR(z["bits_per_pixel"].get<double>(),
                8.0 * z["bytes"].get<double>() / z["training_pixels"].get<double>(), 1e-9);
    EXPECT_EQ(z["training_pixels"].get<int64_t>(), 8 * 32 * 32) << "pixels of the 8 training views";
  }
  EXPECT_EQ(methods, (std::vector<std::string>{"smoe", "smoe", "ulr", "nearest", "ulr (depth oracle)", "points"}));
  // Sizes are the files' bytes: the model file, and the training PNGs for ULR.
  EXPECT_EQ(j["rows"][1]["size"]["bytes"].get<int64_t>(), int64_t(fs::file_size(dir + "/model-64.smoe")));
  const Dataset ds = ReadDataset(dir + "/dataset");
  int64_t png = 0;
  for (int f : ds.Split("train")) png += int64_t(fs::file_size(ds.frames[f].imagePath));
  EXPECT_EQ(j["rows"][2]["size"]["bytes"].get<int64_t>(), png);
  // The report links what exists, relative to its folder.
  const std::string html = ReadFile(dir + "/report.html");
  EXPECT_NE(html.find("<table>"), std::string::npos);
  EXPECT_NE(html.find("src=\"eval/rd.svg\""), std::string::npos);
  EXPECT_NE(html.find("src=\"eval/smoe-64/contact-sheet.png\""), std::string::npos);
  EXPECT_NE(html.find("smoe fit "), std::string::npos) << "the commands are listed";
  EXPECT_TRUE(fs::exists(dir + "/eval/rd.svg"));
  EXPECT_TRUE(fs::exists(dir + "/eval/ulr/contact-sheet.png"));
  EXPECT_NE(ReadFile(dir + "/eval/rd.svg").find("<polyline"), std::string::npos);
}

TEST(DemoCli, ImpossibleParametersFailBeforeAnyWork) {
  const std::string dir = test::TempDir() + "/demo-bad";
  std::string out;
  EXPECT_NE(test::Run(test::SmoeBinary() + " demo --out " + dir + " --kernels 16,zero", &out), 0);
  EXPECT_NE(out.find("'zero' is not a kernel count"), std::string::npos) << out;
  EXPECT_NE(test::Run(test::SmoeBinary() + " demo --out " + dir + " --scene nosuch", &out), 0);
  EXPECT_NE(out.find("'nosuch' is not a built-in scene"), std::string::npos) << out;
  EXPECT_NE(test::Run(test::SmoeBinary() + " demo --out " + dir + " --holdout 0", &out), 0);
  EXPECT_FALSE(fs::exists(dir)) << "nothing written for bad parameters";
}

}  // namespace
}  // namespace smoe
