// FitParams validation and serialisation; kernel budget sharing.
#include <algorithm>
#include <cmath>
#include <numeric>

#include "smoe/core/error.h"
#include "smoe/fit/fit.h"

#include "fit_internal.h"

namespace smoe {

void FitParams::Validate() const {
  if (kernels < 1) throw Error("--kernels {} must be >= 1", kernels);
  if (kernelsPerObject < 0) throw Error("--kernels-per-object {} must be >= 0", kernelsPerObject);
  if (threads < 0) throw Error("--threads {} must be >= 0", threads);
  if (microbatch < 1) throw Error("--microbatch {} must be >= 1", microbatch);
  if (maxIters < 0) throw Error("--max-iters {} must be >= 0", maxIters);
  if (!(tol >= 0) || !std::isfinite(tol)) throw Error("--tol {} must be >= 0 (dB)", tol);
  if (patience < 1) throw Error("--patience {} must be >= 1", patience);
  if (!(timeLimit >= 0) || !std::isfinite(timeLimit)) throw Error("--time-limit {} must be >= 0 seconds", timeLimit);
  if (!(stepPower > 0.5 && stepPower <= 1.0)) throw Error("step power {} must be in (0.5, 1]", stepPower);
  if (!(stepOffset >= 1.0) || !std::isfinite(stepOffset)) throw Error("step offset {} must be >= 1", stepOffset);
  if (!(truncation > 0) || !std::isfinite(truncation)) throw Error("--truncation {} must be > 0", truncation);
  if (!(posFloor > 0 && dirFloor > 0 && colorFloor > 0) || !std::isfinite(posFloor + dirFloor + colorFloor))
    throw Error("covariance floors ({}, {}, {}) must be > 0", posFloor, dirFloor, colorFloor);
  if (!(slant >= 0) || !std::isfinite(slant)) throw Error("--slant {} must be >= 0 (0 = the joint floor)", slant);
  if (!(minSupport >= 0) || !std::isfinite(minSupport)) throw Error("--min-support {} must be >= 0", minSupport);
  if (!(validationFraction >= 0 && validationFraction < 0.5))
    throw Error("--validation {} must be in [0, 0.5)", validationFraction);
  if (validationMax < 0) throw Error("validation maximum {} must be >= 0", validationMax);
  if (memory < 0) throw Error("--memory {} must be >= 0", memory);
  if (refine < 0) throw Error("--refine {} must be >= 0 epochs", refine);
  if (!(refineRate > 0 && refineRate < 1)) throw Error("--refine-rate {} must be in (0, 1)", refineRate);
  if (refineResidual < 0) throw Error("--refine-residual {} must be >= 0", refineResidual);
  if (!(refineEndRate > 0 && refineEndRate <= 1))
    throw Error("--refine-end-rate {} must be in (0, 1]", refineEndRate);
  if (refineSamples < 1) throw Error("--refine-samples {} must be >= 1", refineSamples);
  if (!(residualShare >= 0 && residualShare < 1)) throw Error("--residual-share {} must be in [0, 1)", residualShare);
  if (!(residualPosFloor > 0 && residualDirFloor > 0) || !std::isfinite(residualPosFloor + residualDirFloor))
    throw Error("residual floors ({}, {}) must be > 0", residualPosFloor, residualDirFloor);
  if (viewValidationMax < 1) throw Error("view validation maximum {} must be >= 1", viewValidationMax);
  storage.Validate();
  if (finalIters < 0) throw Error("--final-iters {} must be >= 0", finalIters);
}

nlohmann::json FitParams::ToJson() const {
  return {{"kernels", kernels},
          {"kernels_per_object", kernelsPerObject},
          {"seed", seed},
          {"microbatch", microbatch},
          {"slant", slant},
          {"max_iters", maxIters},
          {"tol", tol},
          {"patience", patience},
          {"time_limit", timeLimit},
          {"step_power", stepPower},
          {"step_offset", stepOffset},
          {"truncation", truncation},
          {"exact_e_step", exactEStep},
          {"full_batch", fullBatch},
          {"regularize", regularize},
          {"pos_floor", posFloor},
          {"dir_floor", dirFloor},
          {"color_floor", colorFloor},
          {"reseed", reseed},
          {"min_support", minSupport},
          {"validation_fraction", validationFraction},
          {"validation_max", validationMax},
          {"resumed", !resume.empty()},
          {"refine", refine},
          {"refine_rate", refineRate},
          {"refine_end_rate", refineEndRate},
          {"refine_samples", refineSamples},
          {"refine_residual", refineResidual},
          {"residual_share", residualShare},
          {"residual_pos_floor", residualPosFloor},
          {"residual_dir_floor", residualDirFloor},
          {"view_validation_max", viewValidationMax},
          {"final_iters", finalIters},
          {"encoding", storage.encoding == ModelEncoding::kQuantised ? "quantised" : "float32"}};
}

namespace fit {

std::vector<int64_t> LargestRemainders(const std::vector<int64_t>& weights, int64_t seats, int64_t minimum) {
  std::vector<int64_t> out(weights.size(), 0);
  const double total = static_cast<double>(std::accumulate(weights.begin(), weights.end(), int64_t(0)));
  if (total <= 0) return out;
  std::vector<std::pair<double, size_t>> rem;
  int64_t used = 0;
  for (size_t i = 0; i < weights.size(); ++i) {
    if (weights[i] <= 0) continue;
    const double q = static_cast<double>(seats) * static_cast<double>(weights[i]) / total;
    out[i] = std::max<int64_t>(minimum, static_cast<int64_t>(std::floor(q)));
    used += out[i];
    rem.push_back({q - std::floor(q), i});
  }
  std::stable_sort(rem.begin(), rem.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  for (size_t i = 0; used < seats && i < rem.size(); ++i, ++used) ++out[rem[i].second];
  return out;
}

}  // namespace fit

std::vector<int64_t> ShareKernels(const std::vector<int64_t>& samples, int64_t budget, int perObject, int64_t minimum) {
  const size_t n = samples.size();
  std::vector<int64_t> k(n, 0);
  auto cap = [](int64_t s) { return std::max<int64_t>(1, s / 8); };
  if (perObject > 0) {
    for (size_t o = 0; o < n; ++o)
      if (samples[o] > 0) k[o] = std::min<int64_t>(perObject, cap(samples[o]));
    return k;
  }
  k = fit::LargestRemainders(samples, budget, minimum);
  for (size_t o = 0; o < n; ++o) k[o] = std::min(k[o], samples[o] > 0 ? (k[o] > 0 ? cap(samples[o]) : 0) : 0);
  return k;
}

nlohmann::json FitLogJson(const FitResult& r, const FitParams& p) {
  nlohmann::json it = nlohmann::json::array();
  for (const auto& i : r.log)
    it.push_back({{"layer", i.layer == 0 ? "base" : "residual"},
                  {"iteration", i.iteration},
                  {"log_likelihood", i.logLikelihood},
                  {"validation_psnr", i.validationPsnr},
                  {"sample_validation_psnr", i.sampleValidationPsnr},
                  {"trained_on_held_out_views", i.final},
                  {"alive", i.alive},
                  {"reseeded", i.reseeded},
                  {"seconds", i.seconds}});
  nlohmann::json params = p.ToJson();
  params["threads"] = p.threads;
  return {{"params", params},
          {"iterations", it},
          {"stop", r.stop},
          {"base_stop", r.baseStop},
          {"residual_stop", r.residualStop},
          {"validation_by", r.validationBy},
          {"seconds", r.seconds},
          {"initial_validation_psnr", r.initialPsnr},
          {"base_validation_psnr", r.basePsnr},
          {"validation_psnr", r.psnr},
          {"final_validation_psnr", r.finalPsnr},
          {"stored_validation_psnr", r.storedPsnr},
          {"final_iters", r.finalIters},
          {"validation_samples", r.validationSamples},
          {"sample_validation_samples", r.sampleValidationSamples},
          {"kernels", r.model.KernelCount()},
          {"residual_kernels", r.model.ResidualKernelCount()},
          {"refine", {{"validation_psnr_before", r.refinePsnrBefore},
                      {"validation_psnr_after", r.refinePsnrAfter},
                      {"initial_training_mse", r.refineInitialMse},
                      {"epoch_training_mse", r.refineEpochMse},
                      {"final_epochs", r.finalRefineEpochs},
                      {"final_epoch_training_mse", r.finalRefineEpochMse},
                      {"residual_epoch_training_mse", r.refineResidualEpochMse}}}};
}

}  // namespace smoe
