#pragma once
/// smoe eval: the fixed evaluation protocol of PIPELINE.md over a RENDERS folder and the
/// held-out views of a data set. Writes into EVAL (never inside RENDERS): eval.json, eval.md,
/// <view>-error.png heat maps and contact-sheet.png (a row per view: ground truth | render | error).
#include <string>
#include <vector>

namespace smoe {

struct EvalParams {
  std::string split = "test";
  std::string out;          ///< EVAL folder; empty = RENDERS + ".eval".
  int thumbnail = 192;      ///< Width of each contact-sheet cell (height keeps the aspect).
  void Validate() const;
};

struct ViewMetrics {
  std::string name;
  double psnr = 0, psnrFg = 0, ssim = 0;
  bool hasFg = false;
};

struct EvalResult {
  std::vector<ViewMetrics> views;
  double psnr = 0, psnrFg = 0, ssim = 0;  ///< Means of the per-view values.
  bool hasFg = false;                     ///< The data set gives a foreground (IDs, depth or alpha).
  std::string split, dataset, renders, out;
};

/// Evaluates and writes the outputs; throws smoe::Error naming the file for a missing render,
/// a size mismatch or an EVAL folder inside RENDERS.
EvalResult Evaluate(const std::string& renders, const std::string& dataset, const EvalParams& params);

/// The eval.md table (also printed by the command).
std::string EvalMarkdown(const EvalResult& r);

}  // namespace smoe
