#pragma once
/// Fitting per-object SMoE models to SAMPLES by minibatch (stepwise) EM (issue 4).
///
/// Per object (objects in parallel; lock-step iterations so that validation is global):
///  1. Initialisation (init.cpp): the kernel budget is shared across objects in proportion to
///     their training samples (largest remainders; at least one kernel per object with samples);
///     seeds by k-means++ per block over a prefix subsample (pooled over the object's blocks
///     when it has fewer kernels than blocks), in the scaled 9-D space
///       x / s_x,  d / 0.5,  c / 0.1,  s_x = (object bounding-box diagonal) / sqrt(K_o),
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
///     with eta = 1, i.e. classic EM. The M-step sets pi = s0 / sum s0, mu = s1 / s0,
///     Sigma = s2 / s0 - mu mu^T + R with the regulariser R = diag(f_x^2 I, f_d^2 I, f_c^2 I):
///     every eigenvalue of Sigma is at least min(f)^2 and each group's conditional variance at
///     least its own f^2 (f_x = posFloor x object diagonal, f_d = dirFloor, f_c = colorFloor).
///     The direction floor matters most: a surface point is seen from a few discrete camera
///     directions, and without a wide floor EM spends kernels on spikes around each camera's
///     direction (likelihood up, colour error up). On the still-life scene (40 views, 8192
///     kernels) validation PSNR after 20 iterations was 22.4 dB at f_d = 0.01, 25.7 dB at 0.1,
///     27.9 dB at 0.2 and 28.2 dB at 0.3.
///  3. Truncated E-step: a sample is evaluated against the kernels whose position extent
///     (truncation standard deviations per axis) contains it, found through the kernel BVH
///     (rebuilt every iteration); a sample that no extent contains is evaluated against all.
///     Sufficient statistics are summed per kernel in sample order (a counting sort of the
///     responsibilities), so results do not depend on the thread count.
///  4. Kernels whose expected sample count s0 N_o falls below minSupport are re-seeded at the
///     minibatch samples with the largest colour error of the current regression (distinct, in
///     order of error), taking half the statistical mass of the kernel most responsible there.
///  5. Optional gradient refinement (refine > 0 epochs, refine.h): Adam on the colour error of
///     the regression over up to refineSamples training samples, after EM.
///  6. Validation: the last validationFraction of every block (at most validationMax samples in
///     all) is never trained on; its colour PSNR (10 log10(1 / MSE), RGB in [0, 1]) is measured
///     after every iteration. The fit stops when it improved by less than tol dB over the last
///     patience iterations, at maxIters, or at timeLimit seconds (the only non-deterministic stop).
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "smoe/model/kernel.h"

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
  bool reseed = true;
  double minSupport = 1.0;
  double validationFraction = 0.02;
  int64_t validationMax = 20000;
  int64_t memory = int64_t(2) << 30;  ///< Decoded samples are cached in memory below this size.
  std::string resume;             ///< A MODEL.smoe to continue from.
  int refine = 0;                 ///< --refine: epochs of gradient refinement after EM (refine.h).
  double refineRate = 2e-3;       ///< Adam step relative to each parameter's scale.
  int64_t refineSamples = 200000; ///< Training samples refined on (a prefix of every block's training part).

  void Validate() const;          ///< Throws smoe::Error naming the parameter.
  nlohmann::json ToJson() const;  ///< Stored in the model: everything but threads and paths.
};

struct FitIteration {
  int iteration = 0;              ///< 1-based, counting from a resumed model's iterations.
  double logLikelihood = 0;       ///< Mean log density of the minibatch samples (9-D).
  double validationPsnr = 0;
  int64_t alive = 0;              ///< Kernels with support.
  int64_t reseeded = 0;
  double seconds = 0;             ///< Since the start of the fit.
};

struct FitResult {
  Model model;
  std::vector<FitIteration> log;
  std::string stop;               ///< "converged", "max-iters" or "time-limit".
  double seconds = 0;
  double initialPsnr = 0;         ///< Validation PSNR of the initial model.
  int64_t validationSamples = 0;
  double refinePsnrBefore = 0, refinePsnrAfter = 0;  ///< Validation PSNR around the refinement.
  std::vector<double> refineEpochMse;                ///< Training MSE (per channel) per epoch, summed over objects.
  double refineInitialMse = 0;
};

/// Fits a model to a SAMPLES folder. onIteration (optional) is called after every iteration.
FitResult FitSamples(const std::string& samplesFolder, const FitParams& params,
                     const std::function<void(const FitIteration&)>& onIteration = {});

/// Kernels per object (by object ID) for a budget (largest remainders, >= 1 per object with
/// samples, 0 for objects without samples, at most max(1, samples / 8) each).
std::vector<int64_t> ShareKernels(const std::vector<int64_t>& samplesPerObject, int64_t budget, int perObject);

/// The fit log written next to a model: {"params", "iterations": [{...FitIteration}], "stop",
/// "seconds", "initial_validation_psnr", "validation_samples"}.
nlohmann::json FitLogJson(const FitResult& r, const FitParams& p);

}  // namespace smoe
