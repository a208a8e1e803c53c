// smoe fit SAMPLES --kernels K --out MODEL.smoe: minibatch EM of per-object SMoE models.
#include <algorithm>
#include <cstdio>
#include <unistd.h>

#include <fmt/format.h>

#include "commands.h"
#include "options.h"
#include "smoe/core/error.h"
#include "smoe/core/hash.h"
#include "smoe/core/fs.h"
#include "smoe/fit/fit.h"
#include "smoe/model/model_io.h"

namespace smoe::cli {

void AddFitCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("fit", "Fit per-object SMoE models to SAMPLES by minibatch EM");
  struct Opts {
    std::string samples, out, memory = "2G", resume;
    FitParams p;
    bool exact = false, noReseed = false, quiet = false, lossless = false;
  };
  static Opts o;
  FitParams& p = o.p;
  cmd->add_option("SAMPLES", o.samples, "SAMPLES folder written by smoe preprocess")->required();
  cmd->add_option("--out", o.out, "output MODEL.smoe (the fit log goes to MODEL.smoe.fit.json)")->required();
  cmd->add_option("--kernels", p.kernels, "kernel budget shared across objects by sample count")->capture_default_str();
  cmd->add_option("--kernels-per-object", p.kernelsPerObject, "kernels for every object (overrides --kernels)");
  cmd->add_option("--seed", p.seed, "seed of the initialisation")->capture_default_str();
  cmd->add_option("--threads", p.threads, "worker threads (0 = all cores)")->capture_default_str();
  cmd->add_option("--microbatch", p.microbatch, "samples drawn from every block per iteration")->capture_default_str();
  cmd->add_option("--max-iters", p.maxIters, "iteration limit")->capture_default_str();
  cmd->add_option("--tol", p.tol, "stop when validation PSNR gains less than this (dB) over --patience iterations")
      ->capture_default_str();
  cmd->add_option("--patience", p.patience, "iterations of the convergence test")->capture_default_str();
  cmd->add_option("--time-limit", p.timeLimit, "stop after this many seconds (0 = none)")->capture_default_str();
  cmd->add_option("--truncation", p.truncation, "E-step kernel extent (standard deviations)")->capture_default_str();
  cmd->add_option("--pos-floor", p.posFloor, "floor of position standard deviations, x object diagonal")->capture_default_str();
  cmd->add_option("--dir-floor", p.dirFloor, "floor of direction standard deviations")->capture_default_str();
  cmd->add_option("--color-floor", p.colorFloor, "floor of colour standard deviations")->capture_default_str();
  cmd->add_option("--slant", p.slant,
                  "direction floor along each kernel's position-direction slope (parallax), slope ridge = (slant x floor)^2; 0 = the joint diagonal floor")
      ->capture_default_str();
  cmd->add_option("--step-offset", p.stepOffset, "stepwise EM: eta_t = (t + offset)^-power")->capture_default_str();
  cmd->add_option("--step-power", p.stepPower, "stepwise EM power in (0.5, 1]")->capture_default_str();
  cmd->add_flag("--exact-e-step", o.exact, "evaluate every kernel for every sample (reference; slow)");
  cmd->add_flag("--no-reseed", o.noReseed, "keep kernels that lose their support");
  cmd->add_option("--min-support", p.minSupport, "re-seed kernels below this expected sample count")->capture_default_str();
  cmd->add_option("--validation", p.validationFraction, "fraction of every block held out for validation")
      ->capture_default_str();
  cmd->add_option("--memory", o.memory, "cache decoded samples in memory below this size (K, M, G)")->capture_default_str();
  cmd->add_option("--resume", o.resume, "continue from a saved MODEL.smoe");
  cmd->add_option("--refine", p.refine, "epochs of gradient refinement (Adam on the colour error) after EM (0 = off)")
      ->capture_default_str();
  cmd->add_option("--refine-rate", p.refineRate, "refinement step, relative to each parameter's scale")->capture_default_str();
  cmd->add_option("--refine-end-rate", p.refineEndRate, "last refinement step as a fraction of --refine-rate (cosine decay; 1 = constant)")
      ->capture_default_str();
  cmd->add_option("--refine-residual", p.refineResidual, "epochs of refinement of the residual layer after the base layer's (0 = off; only with --refine > 0)")
      ->capture_default_str();
  cmd->add_option("--refine-samples", p.refineSamples, "training samples the refinement uses")->capture_default_str();
  cmd->add_option("--residual-share", p.residualShare,
                  "part of --kernels for the residual layer (reflected directions; 0 = base layer only)")
      ->capture_default_str();
  cmd->add_option("--residual-pos-floor", p.residualPosFloor, "residual layer: floor of position standard deviations, x object diagonal")
      ->capture_default_str();
  cmd->add_option("--residual-dir-floor", p.residualDirFloor, "residual layer: floor of reflected-direction standard deviations")
      ->capture_default_str();
  cmd->add_option("--final-iters", p.finalIters,
                  "after validation, iterations of each layer with the held-out views trained on (0 = never)")
      ->capture_default_str();
  cmd->add_flag("--lossless", o.lossless, "store kernels as float32 (4.5x larger) instead of quantised and zstd-coded");
  cmd->add_flag("--quiet", o.quiet, "print only the summary line");
  cmd->callback([] {
    FitParams& p = o.p;
    p.exactEStep = o.exact;
    p.reseed = !o.noReseed;
    p.memory = ParseBytes(o.memory, "--memory");
    p.resume = o.resume;
    p.storage.encoding = o.lossless ? ModelEncoding::kFloat32 : ModelEncoding::kQuantised;
    p.Validate();
    const bool tty = isatty(fileno(stderr)) != 0;
    FitResult r = FitSamples(o.samples, p, [&](const FitIteration& it) {
      if (o.quiet) return;
      const double per = it.seconds / std::max(1, static_cast<int>(it.iteration));
      const double eta = per * std::max(0, p.maxIters - it.iteration);
      const std::string line = fmt::format(
          "{}{} iter {:4d}  log-lik {:9.3f}  val PSNR {:6.2f} dB (samples {:6.2f})  alive {:6d}  reseeded {:4d}  {:7.1f} s  "
          "ETA <= {:.0f} s",
          it.layer == 0 ? "base    " : "residual", it.final ? " (+held-out)" : "", it.iteration, it.logLikelihood,
          it.validationPsnr,
          it.sampleValidationPsnr, it.alive, it.reseeded, it.seconds, eta);
      std::fprintf(stderr, "%s%s", line.c_str(), tty ? "\r" : "\n");
      std::fflush(stderr);
    });
    if (tty && !o.quiet) std::fprintf(stderr, "\n");
    // The log names the model it belongs to by the checksum of its bytes: two fits racing for
    // one --out can leave one's model beside the other's log, and `smoe info` then says so.
    const std::string bytes = EncodeModel(r.model, p.storage);
    WriteFileAtomically(o.out, bytes);
    nlohmann::json log = FitLogJson(r, p);
    log["model_checksum"] = fmt::format("{:016x}", FastChecksum64(bytes.data(), bytes.size()));
    WriteFileAtomically(o.out + ".fit.json", log.dump(2) + "\n");
    const double final = r.psnr;
    if (p.refine > 0 && !o.quiet)
      fmt::print("  refine: {} epochs, training MSE {:.3g} -> {:.3g}, validation PSNR {:.2f} -> {:.2f} dB\n", p.refine,
                 r.refineInitialMse, r.refineEpochMse.empty() ? r.refineInitialMse : r.refineEpochMse.back(),
                 r.refinePsnrBefore, r.refinePsnrAfter);
    if (!o.quiet) {
      const auto count = [&](int layer) {
        return std::count_if(r.log.begin(), r.log.end(), [&](const FitIteration& i) { return i.layer == layer; });
      };
      fmt::print("  validation on held-out {} ({} samples; {} held-out samples of the training views)\n",
                 r.validationBy, r.validationBy == "views" ? r.validationSamples : r.sampleValidationSamples,
                 r.sampleValidationSamples);
      fmt::print("  base layer: stopped ({}) after {} iterations, validation PSNR {:.2f} -> {:.2f} dB\n", r.baseStop,
                 count(0), r.initialPsnr, r.basePsnr);
      if (r.model.ResidualKernelCount() > 0)
        fmt::print("  residual layer: {} kernels, stopped ({}) after {} iterations, validation PSNR {:.2f} -> {:.2f} dB\n",
                   r.model.ResidualKernelCount(), r.residualStop, count(1), r.residualInitialPsnr, r.psnr);
      if (r.finalIters > 0)
        fmt::print("  then {} iterations of each layer with the held-out views trained on (PSNR on them now {:.2f} dB)\n",
                   r.finalIters, r.finalPsnr);
      fmt::print("  stored {}: {:+.3f} dB of validation PSNR\n",
                 p.storage.encoding == ModelEncoding::kQuantised ? "quantised" : "as float32", r.storedPsnr - r.finalPsnr);
      fmt::print("  -> {}\n", o.out);
    }
    fmt::print("fit: {} kernels, validation PSNR {:.2f} dB ({}), {:.1f} s\n", r.model.KernelCount(), final,
               r.validationBy == "views" ? "held-out views" : "held-out samples", r.seconds);
  });
}

}  // namespace smoe::cli
