#pragma once
/// smoe eval: the fixed evaluation protocol of PIPELINE.md over a RENDERS folder and the
/// held-out views of a data set. Writes into EVAL (never inside RENDERS): eval.json, eval.md,
/// <view>-error.png heat maps and contact-sheet.png (a row per view: ground truth | render | error).
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/io/dataset.h"

namespace smoe {

struct EvalParams {
  std::string split = "test";
  std::string out;          ///< EVAL folder; empty = RENDERS + ".eval".
  int thumbnail = 192;      ///< Width of each contact-sheet cell (height keeps the aspect).
  DatasetOptions dataset;   ///< How the data set is read (--downscale, --holdout-every).
  /// How renders are paired with the split's views: "stem", RENDERS/<view name>.png (or .jpg,
  /// .jpeg), as smoe render names them; "order", the image files of RENDERS (.png, .jpg, .jpeg)
  /// in natural order of their names (00002.png before 00010.png, 2.png before 10.png) paired
  /// with the split's views in data-set order, as other tools (3DGS's 00000.png, ...) write them.
  std::string match = "stem";
  /// The row's name in comparison tables (default: the RENDERS folder's name).
  std::string label;
  /// The size of the representation that made the renders, for renders without smoe's
  /// timing.json (another tool's): overrides its size; bits per training pixel then count the
  /// data set's training views. 0: from timing.json.
  int64_t sizeBytes = 0;
  void Validate() const;
};

struct ViewMetrics {
  std::string name;
  double psnr = 0, psnrFg = 0, ssim = 0;
  bool hasFg = false;
};

/// What RENDERS/timing.json says about the method that made the renders (smoe render writes it):
/// the representation's size and the frame time. Absent fields stay at their defaults.
struct RenderInfo {
  bool present = false;          ///< RENDERS/timing.json was found and read.
  std::string method;            ///< smoe | ulr | nearest | points | raycast.
  std::string what;              ///< What the bytes count, e.g. "MODEL.smoe" or "training images (PNG)".
  std::string cull;
  int64_t kernels = 0;           ///< smoe: kernels in the model.
  int jpegQuality = 0;           ///< ulr / nearest: the training images were JPEG-coded at this quality (0: as stored).
  int64_t bytes = 0;             ///< The representation's bytes (PIPELINE.md: the model file's bytes).
  int64_t rawBytes = 0;          ///< ulr / nearest: the training images as raw 8-bit RGB.
  int64_t proxyBytes = 0;        ///< The proxy file every proxy-based method also needs.
  int64_t trainingPixels = 0;
  double bitsPerPixel = 0;       ///< 8 bytes / trainingPixels.
  double frameMs = 0;            ///< Mean total_ms of timing.json.
  int width = 0, height = 0, threads = 0;
};

/// Reads RENDERS/timing.json (present = false when there is none); throws smoe::Error naming the
/// file when it exists but is not valid JSON.
RenderInfo ReadRenderInfo(const std::string& renders);

struct EvalResult {
  std::vector<ViewMetrics> views;
  RenderInfo render;
  double psnr = 0, psnrFg = 0, ssim = 0;  ///< Means of the per-view values.
  bool hasFg = false;                     ///< The data set gives a foreground (IDs, depth or alpha).
  std::string split, dataset, renders, out;
  std::string label;                      ///< EvalParams::label (empty: the folder's name).
};

/// Evaluates and writes the outputs; throws smoe::Error naming the file for a missing render,
/// a size mismatch, a render count that differs from the split's (match "order") or an EVAL
/// folder inside RENDERS.
EvalResult Evaluate(const std::string& renders, const std::string& dataset, const EvalParams& params);

/// The image files of a folder (.png, .jpg, .jpeg, any case) in natural order of their names
/// (runs of digits compared as numbers), leaving out eval's own outputs (*-error.png,
/// contact-sheet.png) and hidden files. Paths, not names.
std::vector<std::string> RenderImagesInOrder(const std::string& folder);

/// The eval.md table (also printed by the command).
std::string EvalMarkdown(const EvalResult& r);

/// Several evaluations side by side (smoe eval R1 R2 ... --out EVAL): one row per RENDERS with
/// method, size, bits per training pixel, PSNR, foreground PSNR, SSIM and frame time. The label of a
/// row is the RENDERS folder's name.
std::string ComparisonMarkdown(const std::vector<EvalResult>& results);

/// The cells of that table (first row: the header), shared by the Markdown and the HTML report.
std::vector<std::vector<std::string>> ComparisonCells(const std::vector<EvalResult>& results);

/// A result's row label: its --label, else the name of its RENDERS folder.
std::string RendersLabel(const EvalResult& r);

/// The rate-distortion plot as a self-contained SVG: PSNR (the foreground PSNR when every row
/// has one) against bits per training pixel; the smoe rows joined into a curve in order of rate
/// (labels: kernels), the rows of each baseline on JPEG-coded training images joined into a
/// curve of their own (labels: JPEG quality), every other method a labelled point. Rows without
/// a size (no timing.json) are left out. Deterministic output for the same input.
std::string RdPlotSvg(const std::vector<EvalResult>& results, const std::string& title);

/// Writes comparison.md, comparison.json and rd.svg into outDir (atomically).
void WriteComparison(const std::vector<EvalResult>& results, const std::string& outDir);

/// One-page HTML report that opens in any browser without a server (smoe demo): the comparison
/// table, the contact sheet of every evaluated method, the rate-distortion plot (when rdSvg names
/// a file) and the commands that made it all. Image links are relative to the report's folder.
struct ReportParams {
  std::string title;
  std::string rdSvg;                       ///< Path of rd.svg, or empty.
  std::vector<std::string> commands;       ///< The command lines that made the results, in order.
  std::vector<std::pair<std::string, std::string>> facts;  ///< Extra "name: value" lines (scene, sizes, times).
};
void WriteHtmlReport(const std::string& path, const std::vector<EvalResult>& results, const ReportParams& params);

}  // namespace smoe
