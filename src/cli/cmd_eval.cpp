// smoe eval RENDERS --dataset DATASET [--split test] [--out EVAL]: the evaluation protocol.
#include <fmt/format.h>

#include "commands.h"
#include "smoe/eval/eval.h"

namespace smoe::cli {

void AddEvalCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("eval", "PSNR (all pixels and foreground) and SSIM of renders against held-out views");
  struct Opts {
    std::string renders, dataset;
    EvalParams p;
  };
  static Opts o;
  cmd->add_option("RENDERS", o.renders, "folder of <view>.png renders (smoe render --out)")->required();
  cmd->add_option("--dataset", o.dataset, "the data set with the ground-truth views")->required();
  cmd->add_option("--split", o.p.split, "train | val | test | all")->capture_default_str();
  cmd->add_option("--out", o.p.out, "output folder EVAL (default RENDERS.eval; never inside RENDERS)");
  cmd->callback([] {
    const EvalResult r = Evaluate(o.renders, o.dataset, o.p);
    fmt::print("{}", EvalMarkdown(r));
    fmt::print("eval: {} views, PSNR {:.2f} dB{}, SSIM {:.4f} -> {}/eval.json, eval.md, contact-sheet.png\n", r.views.size(),
               r.psnr, r.hasFg ? fmt::format(" (foreground {:.2f} dB)", r.psnrFg) : "", r.ssim, r.out);
  });
}

}  // namespace smoe::cli
