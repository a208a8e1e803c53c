// smoe eval RENDERS... --dataset DATASET [--split test] [--out EVAL]: the evaluation protocol.
// With several RENDERS folders (one per method or kernel budget) it also writes the comparison
// table and the rate-distortion plot into EVAL.
#include <filesystem>
#include <set>

#include <fmt/format.h>

#include "commands.h"
#include "options.h"
#include "smoe/core/error.h"
#include "smoe/eval/eval.h"

namespace smoe::cli {

void AddEvalCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("eval", "PSNR (all pixels and foreground) and SSIM of renders against held-out views; "
                                         "several RENDERS give a comparison table and a rate-distortion plot");
  struct Opts {
    std::vector<std::string> renders;
    std::string dataset;
    std::vector<std::string> labels;
    std::vector<int64_t> sizes;
    EvalParams p;
  };
  static Opts o;
  cmd->add_option("RENDERS", o.renders, "folder(s) of <view>.png renders (smoe render --out)")->required();
  cmd->add_option("--dataset", o.dataset, "the data set with the ground-truth views")->required();
  cmd->add_option("--split", o.p.split, "train | val | test | all")->capture_default_str();
  cmd->add_option("--out", o.p.out,
                  "output folder EVAL (one RENDERS: default RENDERS.eval; several: required, each evaluated into "
                  "EVAL/<name>, plus comparison.md, comparison.json and rd.svg)");
  cmd->add_option("--thumbnail", o.p.thumbnail, "width of each contact-sheet cell (pixels)")->capture_default_str();
  cmd->add_option("--match", o.p.match,
                  "pair renders with views by name (stem: RENDERS/<view>.png, as smoe render writes) or by order (the "
                  "images of RENDERS sorted naturally, as other tools write 00000.png, ...)")
      ->capture_default_str();
  cmd->add_option("--label", o.labels, "row name in the comparison, one per RENDERS in order, repeated or comma-separated (default: "
                  "the folder's name)")
      ->delimiter(',');
  cmd->add_option("--size-bytes", o.sizes,
                  "size of what made the renders, one per RENDERS in order (for another tool's renders, which have no "
                  "timing.json; 0 = from timing.json), repeated or comma-separated")
      ->delimiter(',');
  AddDatasetOptions(cmd, o.p.dataset);
  cmd->callback([] {
    namespace fs = std::filesystem;
    if (!o.labels.empty() && o.labels.size() != o.renders.size())
      throw Error("--label given {} times for {} RENDERS folders: give one per folder, in order", o.labels.size(),
                  o.renders.size());
    if (!o.sizes.empty() && o.sizes.size() != o.renders.size())
      throw Error("--size-bytes given {} times for {} RENDERS folders: give one per folder, in order", o.sizes.size(),
                  o.renders.size());
    const auto paramsOf = [](size_t i) {
      EvalParams p = o.p;
      if (!o.labels.empty()) p.label = o.labels[i];
      if (!o.sizes.empty()) p.sizeBytes = o.sizes[i];
      return p;
    };
    if (o.renders.size() == 1) {
      const EvalResult r = Evaluate(o.renders[0], o.dataset, paramsOf(0));
      fmt::print("{}", EvalMarkdown(r));
      fmt::print("eval: {} views, PSNR {:.2f} dB{}, SSIM {:.4f} -> {}/eval.json, eval.md, contact-sheet.png\n", r.views.size(),
                 r.psnr, r.hasFg ? fmt::format(" (foreground {:.2f} dB)", r.psnrFg) : "", r.ssim, r.out);
      return;
    }
    if (o.p.out.empty()) throw Error("eval of {} RENDERS folders needs --out EVAL for the comparison", o.renders.size());
    std::set<std::string> names;
    std::vector<EvalResult> results;
    for (size_t i = 0; i < o.renders.size(); ++i) {
      const std::string& r = o.renders[i];
      std::string norm = fs::path(r).lexically_normal().string();
      while (norm.size() > 1 && norm.back() == '/') norm.pop_back();
      EvalParams p = paramsOf(i);
      const std::string name = p.label.empty() ? fs::path(norm).filename().string() : p.label;
      if (!names.insert(name).second)
        throw Error("two RENDERS folders are named '{}' ({}): the comparison labels rows by folder name (or --label)",
                    name, r);
      if (name == "." || name == ".." || name.find('/') != std::string::npos)
        throw Error("--label '{}' names a folder of EVAL: it must not be '.', '..' or hold '/'", name);
      p.out = (fs::path(o.p.out) / name).string();
      results.push_back(Evaluate(r, o.dataset, p));
      fmt::print("eval: {}: PSNR {:.2f} dB, SSIM {:.4f}\n", name, results.back().psnr, results.back().ssim);
    }
    WriteComparison(results, o.p.out);
    fmt::print("{}", ComparisonMarkdown(results));
    fmt::print("eval: {} methods compared -> {}/comparison.md, comparison.json, rd.svg\n", results.size(), o.p.out);
  });
}

}  // namespace smoe::cli
