#pragma once
/// Gradient refinement of an object's kernels on the colour error (src/fit/refine.cpp has the
/// parametrisation and the gradients).
#include <cstdint>
#include <functional>
#include <vector>

#include "smoe/core/progress.h"
#include "smoe/model/kernel.h"

namespace smoe {

struct RefineParams {
  int epochs = 0;              ///< Passes over the samples.
  double learningRate = 1e-3;  ///< Adam step, relative to each parameter's scale.
  double endRate = 1.0;        ///< Step at the end, x learningRate: cosine decay from 1 to it (1 = constant).
  int64_t batch = 2048;        ///< Samples per Adam step.
  double truncation = 3.0;     ///< Kernels whose position extent contains a sample take part.
  uint64_t seed = 0;           ///< Order of the samples in the minibatches.
  Progress* progress = nullptr;  ///< Counts the samples of every minibatch (and stops at Ctrl-C).
  std::function<bool()> timeUp;  ///< Checked before every minibatch: true ends the refinement there.
                                 ///< (the one non-deterministic stop; the epochs done are reported).
  void Validate() const;       ///< Throws smoe::Error naming the field and its value.
};

struct RefineResult {
  double initialMse = 0, finalMse = 0;  ///< Per channel, over the samples given.
  std::vector<double> epochMse;
};

/// The Adam step at `phase` in [0, 1] of the planned minibatches: cosine decay from
/// p.learningRate to p.endRate x p.learningRate (Loshchilov & Hutter 2017, eq. 5, one cycle).
double RefineRate(const RefineParams& p, double phase);

/// Refines kernels in place on samples y (9 floats each: x, d, c), in the kernels' coordinates.
/// offset (optional, 3 floats per sample) is added to the kernels' colour before the clamp: the
/// contribution of a layer held fixed. Deterministic for any thread count. Validates p first.
RefineResult RefineObject(std::vector<Kernel>& kernels, const std::vector<float>& y, const RefineParams& p,
                          const std::vector<float>* offset = nullptr);

}  // namespace smoe
