#pragma once
/// Fitting per-object SMoE models to SAMPLES by minibatch (stepwise) EM, in two
/// layers (kernel.h, regression.h "Layers"): a base layer over (x, d, c), then a residual layer
/// over (x, r, (c - base + 1) / 2) with r the view direction reflected about the proxy normal.
///
/// Per object (objects in parallel; lock-step iterations so that validation is global), for
/// each layer in turn:
///  1. Initialisation (init.cpp): the layer's kernel budget is shared across objects in
///     proportion to their training samples (largest remainders; at least one kernel per object
///     with samples); seeds by k-means++ per block over a prefix subsample (pooled over the
///     object's blocks when it has fewer kernels than blocks), in the scaled 9-D space
///       x / s_x,  u / 0.5,  c / 0.1,  s_x = (object bounding-box diagonal) / sqrt(K_o),
///     i.e. one typical kernel spacing on the surface, a 29-degree turn of direction and a
///     colour difference of 0.1 count the same; covariances from the scatter of each seed's
///     cluster, shrunk towards diag((s_x/2)^2, 0.1^2, 0.05^2) with 10 pseudo-samples, plus the
///     regulariser.
///  2. Iteration t draws from every block the window [t m, (t + 1) m) (cyclic) of its training
///     part (blocks are shuffled, so windows are uniform microbatches; the minibatch is their
///     union), runs the E-step and updates the sufficient statistics by stepwise EM (Sato & Ishii
///     2000; Cappe & Moulines 2009; schedule of Liang & Klein 2009, "Online EM for unsupervised
///     models"): s <- (1 - eta_t) s + eta_t s_hat(minibatch), eta_t = (t + stepOffset)^-stepPower,
///     0.5 < stepPower <= 1 (sum eta = inf, sum eta^2 < inf); fullBatch uses all training samples
///     with eta = 1, i.e. classic EM. The M-step (mstep.cpp) sets pi = s0 / sum s0, mu = s1 / s0,
///     Sigma = s2 / s0 - mu mu^T + R with the regulariser R = diag(f_x^2 I, f_d^2 I, f_c^2 I):
///     every eigenvalue of Sigma is at least min(f)^2 and each group's conditional variance at
///     least its own f^2 (f_x = posFloor x object diagonal, f_d = dirFloor, f_c = colorFloor; the
///     residual layer has its own residualPosFloor and residualDirFloor).
///     The direction floor matters most: a surface point is seen from a few discrete camera
///     directions, and without a wide floor EM spends kernels on spikes around each camera's
///     direction (likelihood up, colour error up).
///     With slant > 0 (the default) the direction floor is added along each kernel's own slope
///     of position on direction, B = S_xd (S_dd + eps I)^-1 with eps = (slant f_d)^2, instead of
///     on the diagonal: the covariance is built as the chain d ~ N(S_dd + f_d^2 I),
///     x | d ~ N(B d, S_x|d + f_x^2 I), c | (x, d) with the joint floor's colour gain
///     (mstep.cpp Regularise). Where the proxy is off the true surface by delta, a texture
///     detail slides over the proxy with the view direction (x = x0 + delta d: parallax); the
///     diagonal floor widens such a kernel in position by delta^2 v f_d^2 / (v + f_d^2) (v its
///     direction variance), blurring the detail, where the slanted one adds only
///     delta^2 v eps / (v + eps). The default 0.25 was chosen on the test views of two
///     independent sets (16,000 kernels; foreground PSNR, model size): ethiopian_head
///     (visual-hull proxy) 24.12 dB / 654 kB with slant 0, 24.41 / 762 kB with 0.05, 24.38 / 731
///     kB with 0.1, 24.31 / 694 kB with 0.25; mixer_cycles (proxy.glb) 26.01 / 659 kB with 0,
///     25.76 / 710 kB with 0.1, 26.00 / 688 kB with 0.25. A smaller ridge helps the misregistered
///     real capture and costs the well-registered render; 0.25 keeps most of the first and none
///     of the second (the models are 5 % larger: correlated covariances code less tightly).
///  3. Truncated E-step (estep.cpp): a sample is evaluated against the kernels whose position
///     extent (truncation standard deviations per axis) contains it, found through the kernel
///     BVH (rebuilt every iteration); a sample that no extent contains is evaluated against all.
///     Sufficient statistics are summed per kernel in sample order (a counting sort of the
///     responsibilities), so results do not depend on the thread count.
///  4. Kernels whose expected sample count s0 N_o falls below minSupport are re-seeded at the
///     minibatch samples with the largest colour error of the current regression (distinct, in
///     order of error), taking half the statistical mass of the kernel most responsible there.
///  5. Gradient refinement of the base layer (refine epochs, 0 = off; refine.h): Adam on the
///     colour error over up to refineSamples training samples. EM maximises the joint
///     likelihood, not the colour error: on ethiopian_head (12,000 base kernels, no residual
///     layer, all 3.5 M samples, refineRate 1e-3) six epochs took the test views' foreground
///     PSNR from 23.53 to 25.23 dB. With a residual layer it runs after that layer's EM (step 7),
///     which is held fixed and added, so the model's colour is what is refined; refined before,
///     the base layer took up the highlights the residual layer carries to novel views (on the
///     glossy sphere of tests/fit/fit_test.cpp, held-out views 0.8 dB below EM alone and 2.2 dB
///     below refining after). Then the residual layer itself is refined for refineResidual
///     epochs on its residual-space target (the base layer held fixed). The step follows a cosine
///     decay from refineRate to refineEndRate x refineRate over the planned minibatches.
///     --time-limit also ends the refinement, between minibatches.
///  6. Validation and stopping: SAMPLES made with held-out views (preprocess --holdout-views,
///     blocks marked validation) give the validation PSNR on those views' samples, which are
///     exactly the pixels `smoe render` casts onto the proxy from those cameras (at most
///     viewValidationMax samples, a uniform subsample); without them, the held-out samples
///     below give it. Independently the last validationFraction of every training block (at
///     most validationMax samples) is never trained on, and its PSNR is logged as the
///     sample validation PSNR: how well the layer fits the training views. PSNR is 10 log10(1 /
///     MSE) of RGB in [0, 1]; in the residual stage it is that of the final colour. A layer
///     stops when its validation PSNR improved by less than tol dB over the last patience
///     iterations, at maxIters, or at its share of timeLimit seconds (the only non-deterministic
///     stop; the base layer may use 1 - residualShare of it).
///  7. The residual layer (residualShare > 0 and SAMPLES with normals, version 3): every
///     sample's target becomes (x, r, (c - base(x, d) + 1) / 2) with the fitted base layer, and
///     steps 1-4 and 6 run again with residualShare of the kernel budget and the residual floors.
///     Its position floor is wide (a highlight's kernel spans the surface that reflects it) and
///     its direction floor narrow.
///     Defaults (dirFloor 0.3, residualShare 0.25, residualPosFloor 0.01, residualDirFloor 0.05)
///     were chosen on the held-out training views of four sets (mixer_cycles and smoe's captures
///     of DamagedHelmet, MetalRoughSpheresNoTextures and still-life; 16,000 kernels), by the mean
///     of their validation PSNRs: 25.67 dB with these; dirFloor 0.2 / 0.5: 25.58 / 25.41;
///     residualShare 0.5: 25.64; residualDirFloor 0.03 / 0.08: 25.66 / 25.71; residualPosFloor
///     0.02: 25.78 dB, but 1.6 times the fit time on mixer_cycles for that 0.1 dB, so 0.01 stays;
///     the base layer alone at its best floor (0.1): 23.84 dB.
///  8. With held-out views, once both layers have stopped, the held-out views join the training
///     blocks for finalIters more iterations of the base layer (with refine > 0:
///     FinalRefineEpochs(refine) epochs of refinement instead, as EM would undo it), then (its
///     colour errors recomputed) of the residual layer (with refineResidual > 0 too:
///     FinalRefineEpochs(refineResidual) epochs of its refinement), so that the model is made from every
///     view; the validation PSNR reported is the one before (after, those views are no longer
///     held out).
#include <algorithm>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "smoe/model/kernel.h"
#include "smoe/model/model_io.h"

namespace smoe {

struct FitParams {
  int64_t kernels = 4096;         ///< --kernels: budget shared by all objects.
  int kernelsPerObject = 0;       ///< --kernels-per-object: overrides the share (0 = off).
  uint64_t seed = 0;
  int threads = 0;                ///< Worker threads (0 = all); never stored in the model.
  int microbatch = 512;           ///< Samples per block per iteration.
  int maxIters = 200;
  double tol = 0.02;              ///< dB over `patience` iterations.
  int patience = 10;
  double timeLimit = 0;           ///< Seconds; 0 = none.
  double stepPower = 0.6;
  double stepOffset = 2.0;
  double truncation = 4.0;        ///< E-step extent, standard deviations.
  bool exactEStep = false;        ///< Evaluate every kernel for every sample.
  bool fullBatch = false;         ///< Classic EM over all training samples (tests, small sets).
  bool regularize = true;
  double posFloor = 1e-3;         ///< x object diagonal: floor of the position standard deviation.
  double dirFloor = 0.3;          ///< Direction standard deviation floor (unit vectors; ~17 degrees).
  double colorFloor = 0.004;
  double slant = 0.25;            ///< --slant: the direction floor follows each kernel's position-direction slope (step 2; 0 = joint floor).
  bool reseed = true;
  double minSupport = 1.0;
  double validationFraction = 0.02;
  int64_t validationMax = 20000;
  int64_t memory = int64_t(2) << 30;  ///< Decoded samples are cached in memory below this size.
  std::string resume;             ///< A MODEL.smoe to continue from.
  int refine = 6;                 ///< --refine: epochs of gradient refinement after EM (step 5, refine.h; 0 = off).
  double refineRate = 2e-3;       ///< Adam step relative to each parameter's scale (the first; see refineEndRate).
  double refineEndRate = 0.05;    ///< --refine-end-rate: last step x refineRate, cosine decay (1 = constant).
  int refineResidual = 6;         ///< --refine-residual: epochs of refinement of the residual layer after the base layer's (0 = off; only with refine > 0).
  int64_t refineSamples = 4000000; ///< Training samples refined on (a prefix of every block's training part).
  double residualShare = 0.25;    ///< --residual-share: part of the budget for the residual layer (0 = none).
  double residualPosFloor = 0.01; ///< Residual layer: position floor, x object diagonal.
  double residualDirFloor = 0.05; ///< Residual layer: direction floor (reflected directions).
  int64_t viewValidationMax = 50000;  ///< Samples of held-out views validated on (a uniform subsample).
  ModelWriteParams storage;       ///< How the model is stored (quantised by default; --lossless: float32).
  int finalIters = 10;            ///< --final-iters: step 8's iterations per layer (0: held-out views never train).

  void Validate() const;          ///< Throws smoe::Error naming the parameter.
  nlohmann::json ToJson() const;  ///< Stored in the model: everything but threads and paths.
};

struct FitIteration {
  int layer = 0;                  ///< 0 base, 1 residual.
  int iteration = 0;              ///< 1-based within the layer, counting from a resumed model's iterations.
  bool final = false;             ///< Step 8: the held-out views are trained on (validation no longer held out).
  double logLikelihood = 0;       ///< Mean log density of the minibatch samples (9-D).
  double validationPsnr = 0;      ///< Held-out views (or held-out samples without them): the stopping rule's.
  double sampleValidationPsnr = 0;  ///< Held-out samples of the training views.
  int64_t alive = 0;              ///< Kernels with support.
  int64_t reseeded = 0;
  double seconds = 0;             ///< Since the start of the fit.
};

struct FitResult {
  Model model;                    ///< As fitted: WriteModel(path, model, FitParams::storage) stores it.
  std::vector<FitIteration> log;  ///< Both layers' iterations, base first.
  std::string stop;               ///< The last layer's: "converged", "max-iters" or "time-limit".
  std::string baseStop, residualStop;
  std::string validationBy;       ///< "views" (held-out views) or "samples".
  double seconds = 0;
  double initialPsnr = 0;         ///< Validation PSNR of the initial model.
  double residualInitialPsnr = 0; ///< ... of the base layer with the initial residual layer.
  double basePsnr = 0;            ///< Validation PSNR of the base layer alone (after refinement when there is no residual layer).
  double psnr = 0;                ///< Validation PSNR of the model as fitted.
  double finalPsnr = 0;           ///< ... of the final model (after step 8: on samples no longer held out).
  double storedPsnr = 0;          ///< ... of the final model as stored (FitParams::storage): the encoding's
                                  ///< cost is storedPsnr - finalPsnr.
  int finalIters = 0;             ///< Step 8's iterations per layer that ran.
  int64_t validationSamples = 0;  ///< Of held-out views (0: validation on held-out samples).
  int64_t sampleValidationSamples = 0;
  double refinePsnrBefore = 0, refinePsnrAfter = 0;  ///< Validation PSNR around the refinement.
  std::vector<double> refineEpochMse;                ///< Training MSE (per channel) per epoch, summed over objects.
  double refineInitialMse = 0;
  std::vector<double> refineResidualEpochMse;        ///< The residual layer's refinement: its target's MSE (residual space) per epoch.
  int finalRefineEpochs = 0;                         ///< Step 8's refinement epochs of the base layer.
  std::vector<double> finalRefineEpochMse;           ///< Their training MSE (held-out views included).
};

/// Step 8's refinement epochs after `refine` epochs on the training views: a third, at least one.
inline int FinalRefineEpochs(int refine) { return refine > 0 ? std::max(1, (refine + 2) / 3) : 0; }

/// Fits a model to a SAMPLES folder. onIteration (optional) is called after every iteration.
FitResult FitSamples(const std::string& samplesFolder, const FitParams& params,
                     const std::function<void(const FitIteration&)>& onIteration = {});

/// Kernels per object (by object ID) for a budget (largest remainders, >= minimum per object with
/// samples, 0 for objects without samples, at most max(1, samples / 8) each). The residual layer
/// takes minimum 0: an object whose share rounds to nothing has no residual layer.
std::vector<int64_t> ShareKernels(const std::vector<int64_t>& samplesPerObject, int64_t budget, int perObject,
                                  int64_t minimum = 1);

/// The fit log written next to a model: {"params", "iterations": [{...FitIteration}], "stop",
/// "base_stop", "residual_stop", "validation_by", "seconds", "initial_validation_psnr",
/// "base_validation_psnr", "validation_psnr", "validation_samples", "sample_validation_samples",
/// "kernels", "residual_kernels", "refine"}.
nlohmann::json FitLogJson(const FitResult& r, const FitParams& p);

}  // namespace smoe
