// The comparison table, the rate-distortion SVG and reading timing.json (src/eval/compare.cpp, eval.cpp).
#include <gtest/gtest.h>

#include <filesystem>
#include <algorithm>
#include <regex>
#include <sstream>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/eval/eval.h"
#include "test_util.h"

namespace smoe {
namespace {

EvalResult Row(const std::string& name, const std::string& method, int64_t kernels, int64_t bytes, double psnr) {
  EvalResult r;
  r.renders = "/x/renders/" + name;
  r.out = "/x/eval/" + name;
  r.dataset = "/x/dataset";
  r.split = "test";
  r.psnr = psnr;
  r.ssim = 0.9;
  r.render.present = true;
  r.render.method = method;
  r.render.kernels = kernels;
  r.render.bytes = bytes;
  r.render.trainingPixels = 8000;
  r.render.bitsPerPixel = bytes > 0 ? 8.0 * double(bytes) / 8000.0 : 0.0;
  return r;
}

TEST(Compare, RdPlotJoinsSmoeRowsInOrderOfRateAndMarksBaselines) {
  // Given out of order: the curve must still run from low to high rate.
  const std::vector<EvalResult> rows = {Row("smoe-4096", "smoe", 4096, 40000, 30), Row("smoe-256", "smoe", 256, 2500, 24),
                                        Row("smoe-1024", "smoe", 1024, 10000, 27), Row("ulr", "ulr", 0, 6000, 29),
                                        Row("unsized", "nearest", 0, 0, 28)};
  const std::string svg = RdPlotSvg(rows, "t <&>");
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  EXPECT_NE(svg.find("t &lt;&amp;&gt;"), std::string::npos) << "title is escaped";
  const std::smatch m = [&] {
    std::smatch mm;
    std::regex_search(svg, mm, std::regex("<polyline[^>]*points=\"([^\"]*)\""));
    return mm;
  }();
  ASSERT_FALSE(m.empty()) << svg;
  std::vector<double> xs, ys;
  std::stringstream ss(m[1].str());
  for (std::string pt; ss >> pt;) {
    const auto comma = pt.find(',');
    xs.push_back(std::stod(pt.substr(0, comma)));
    ys.push_back(std::stod(pt.substr(comma + 1)));
  }
  ASSERT_EQ(xs.size(), 3u);
  EXPECT_LT(xs[0], xs[1]);
  EXPECT_LT(xs[1], xs[2]);
  // Higher PSNR is higher on the page (smaller y).
  EXPECT_GT(ys[0], ys[1]);
  EXPECT_GT(ys[1], ys[2]);
  // One square for the sized baseline; the row without a size is left out.
  size_t rects = 0;
  for (size_t at = svg.find("fill=\"#d62728\"/>"); at != std::string::npos; at = svg.find("fill=\"#d62728\"/>", at + 1)) ++rects;
  EXPECT_EQ(rects, 1u);
  EXPECT_NE(svg.find(">ulr<"), std::string::npos);
  EXPECT_EQ(svg.find(">nearest<"), std::string::npos);
  EXPECT_NE(svg.find("(log scale)"), std::string::npos) << "rates spanning 16x use a log axis";
  EXPECT_EQ(svg, RdPlotSvg(rows, "t <&>")) << "deterministic";
}

// ULR on JPEG-coded views is a curve of its own (labels: quality), and the plot uses the
// foreground PSNR when every row has one.
TEST(Compare, RdPlotDrawsTheJpegBaselineAsACurveOnForegroundPsnr) {
  std::vector<EvalResult> rows = {Row("smoe-1024", "smoe", 1024, 10000, 30), Row("smoe-4096", "smoe", 4096, 40000, 32),
                                  Row("ulr-q90", "ulr", 0, 30000, 31), Row("ulr-q30", "ulr", 0, 9000, 28),
                                  Row("ulr", "ulr", 0, 60000, 31.5)};
  rows[2].render.jpegQuality = 90, rows[3].render.jpegQuality = 30;
  for (EvalResult& r : rows) r.hasFg = true, r.psnrFg = r.psnr - 5;
  const std::string svg = RdPlotSvg(rows, "t");
  size_t lines = 0;
  for (size_t at = svg.find("<polyline"); at != std::string::npos; at = svg.find("<polyline", at + 1)) ++lines;
  EXPECT_EQ(lines, 2u) << svg;
  EXPECT_NE(svg.find(">q30<"), std::string::npos);
  EXPECT_NE(svg.find(">q90<"), std::string::npos);
  EXPECT_NE(svg.find("ulr on JPEG-coded views"), std::string::npos);
  EXPECT_NE(svg.find("foreground PSNR (dB)"), std::string::npos);
  // The PNG ULR stays a point; the table names the JPEG quality.
  EXPECT_NE(svg.find(">ulr<"), std::string::npos);
  EXPECT_NE(ComparisonMarkdown(rows).find("ulr (JPEG q30)"), std::string::npos);
  // One row without a foreground: all-pixel PSNR for all.
  rows[4].hasFg = false;
  EXPECT_EQ(RdPlotSvg(rows, "t").find("foreground PSNR"), std::string::npos);
}

TEST(Compare, EmptyPlotSaysWhy) {
  const std::string svg = RdPlotSvg({Row("a", "smoe", 1, 0, 20)}, "t");
  EXPECT_NE(svg.find("no renders with a size"), std::string::npos);
}

TEST(Compare, MarkdownHasARowPerResult) {
  const std::vector<EvalResult> rows = {Row("smoe-256", "smoe", 256, 2500, 24.5), Row("ulr", "ulr", 0, 6000, 29.25)};
  const std::string md = ComparisonMarkdown(rows);
  EXPECT_NE(md.find("| smoe-256 | smoe (256 kernels) |"), std::string::npos) << md;
  EXPECT_NE(md.find("| 2500 | 2.500 | 24.50 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| ulr | ulr |"), std::string::npos) << md;
  EXPECT_EQ(std::count(md.begin(), md.end(), '\n'), 4);
}

TEST(Compare, ReadRenderInfoComputesBitsPerPixelAndNamesABadFile) {
  const std::string dir = test::TempDir() + "/render-info";
  std::filesystem::create_directories(dir);
  EXPECT_FALSE(ReadRenderInfo(dir).present);
  WriteFileAtomically(dir + "/timing.json",
                      R"({"method": "smoe", "width": 64, "height": 48, "threads": 2, "mean": {"total_ms": 3.5},
                          "size": {"what": "MODEL.smoe", "bytes": 1000, "training_pixels": 4000, "kernels": 7}})");
  const RenderInfo ri = ReadRenderInfo(dir);
  EXPECT_TRUE(ri.present);
  EXPECT_EQ(ri.method, "smoe");
  EXPECT_EQ(ri.kernels, 7);
  EXPECT_DOUBLE_EQ(ri.bitsPerPixel, 2.0);
  EXPECT_DOUBLE_EQ(ri.frameMs, 3.5);
  WriteFileAtomically(dir + "/timing.json", "{\"method\": ");
  try {
    ReadRenderInfo(dir);
    FAIL() << "no error for a truncated timing.json";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/timing.json"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace smoe
