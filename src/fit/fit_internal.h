#pragma once
// The fitter's parts (fit.h has the algorithm and its citations): the sample source
// (sample_source.cpp), initialisation (init.cpp), the truncated E-step (estep.cpp), the
// stepwise M-step with re-seeding (mstep.cpp) and the driver (fit.cpp). Not installed: only
// src/fit/ includes it.
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/fit/fit.h"
#include "smoe/model/kernel.h"
#include "smoe/model/kernel_bvh.h"
#include "smoe/model/regression.h"
#include "smoe/io/samples.h"

namespace smoe::fit {

// A sample in the fitter is 9 floats y = (x, u, c): position, the layer's direction (the view
// direction d for the base layer, the reflected direction r for the residual one) and the
// layer's colour (c, or (c - base + 1) / 2). kY = 9 floats per sample.
constexpr int kY = 9;
constexpr int kChunk = 256;  // samples per E-step chunk (fixed: results independent of threads)

// The non-repeat samples of SAMPLES blocks (cached in memory when they fit), as y in world
// coordinates in the current layer's space, and their normals.
class SampleSource {
 public:
  SampleSource(std::string folder, const SamplesIndex& index, bool cache);
  /// Appends the non-repeat samples of stored range [a, b) of a block to out (kY floats each) and,
  /// when normals is not null, their normals (3 floats each).
  void Read(int block, int64_t a, int64_t b, std::vector<float>& out, std::vector<float>* normals = nullptr) const;
  /// From now on Read gives the residual layer's samples of the base layer `base` (by object ID,
  /// kernels in coordinates centred at origin[object]): (x, r, (c - base(x, d) + 1) / 2). May be
  /// called again with another base (`base` must outlive the source's use).
  void UseResidualSpace(const std::vector<PreparedObject>& base, const std::vector<Vec3d>& origin);
  /// From now on Read gives base-space samples again (the default).
  void UseBaseSpace() { base_ = nullptr; }
  /// Every sample carries a proxy normal (SAMPLES version 3 and later).
  bool HasNormals() const { return index_.sampleBytes >= kSampleBytes; }

 private:
  struct BlockCache {
    std::vector<float> y;         // kY floats per non-repeat sample, base space
    std::vector<float> n;         // 3 floats per non-repeat sample
    std::vector<float> base;      // 3 floats per non-repeat sample: the base layer's colour (residual space)
    std::vector<int64_t> stored;  // their stored indices (ascending)
  };
  static constexpr int kBaseGroup = 64;  // stored indices per group of the base layer's evaluation
  // The base layer's colour at samples y (kY floats each, base space) of an object, with their
  // stored indices (ascending).
  void BaseColour(int objectId, const float* y, const int64_t* stored, int64_t count, float* rgb,
                  RegressionScratch& scratch) const;
  // Base-space samples to residual space, given their normals and base colours.
  static void ToResidual(float* y, const float* n, const float* base, int64_t count);
  std::string folder_;
  const SamplesIndex& index_;
  bool cached_;
  std::vector<BlockCache> blocks_;
  const std::vector<PreparedObject>* base_ = nullptr;
  std::vector<Vec3d> origin_;
};

// Largest remainders (Hamilton's method): seats shared in proportion to the weights, each
// positive weight getting max(minimum, floor(q)) of its quota q = seats * w / sum(w) and then
// one more in order of decreasing q - floor(q) (ties: lower index first) while seats remain;
// weights <= 0 get none. Kernels per object (ShareKernels) and per block (Initialise).
std::vector<int64_t> LargestRemainders(const std::vector<int64_t>& weights, int64_t seats, int64_t minimum = 0);

// Subtracts origin from the positions of y (kY floats each).
void Center(std::vector<float>& y, const Vec3d& origin);

// E-step kernels: 9-D inverse Cholesky factors and truncated position extents.
struct EKernel {
  double mu[9];
  double P[45];  // L^-1 packed by rows (lower triangular)
  double logNorm;
  Bounds3f box;
};
struct EModel {
  std::vector<EKernel> k;   // in BVH order
  std::vector<int> order;   // k[i] is kernel order[i]
  KernelBvh bvh;
};
EModel BuildEModel(const std::vector<Kernel>& kernels, double truncation);

// Responsibilities grouped by kernel in sample order, and the summed log-likelihood.
struct Responsibilities {
  std::vector<int64_t> offset;   // per kernel (K + 1)
  std::vector<int32_t> sample;
  std::vector<double> r;
  std::vector<int32_t> best;     // per sample: the most responsible kernel (-1 none)
  double llSum = 0;
};
Responsibilities EStep(const EModel& em, const std::vector<float>& y, bool exact);

// Per-object fitting state of the layer being fitted.
struct ObjectFit {
  int id = 0;
  std::string name;
  std::vector<int> blocks;          // training blocks
  std::vector<int64_t> trainEnd;    // per block: stored index where the held-out samples start
  std::vector<int64_t> trainCount;  // per block: non-repeat training samples (estimate when out of core)
  int64_t nTrain = 0;
  Vec3d origin = Vec3d::Zero();
  double diag = 1.0;
  Bounds3f bounds;
  std::vector<Kernel> kernels;      // the layer being fitted, object-centred coordinates (x - origin)
  std::vector<Kernel> base;         // the base layer, once fitted (residual stage)
  std::vector<double> s0;
  std::vector<Vec9d> s1;
  std::vector<Mat9d> s2;
  Vec9d reg = Vec9d::Zero();
  double slant = 0;                 // FitParams::slant (0 when not regularised)
  // Results of the last iteration.
  double llSum = 0;
  int64_t llCount = 0;
  int64_t reseeded = 0;
};

// Initial kernels of a layer: k-means++ seeds per block (fit.h, step 1); sets kernels and
// statistics. `layer` (0 base, 1 residual) selects the random streams.
void Initialise(ObjectFit& o, int K, const SampleSource& src, const FitParams& p, int layer);
// Sufficient statistics of the current kernels (a resumed model, the final iterations): the
// regulariser o.reg is taken out of the covariances (the M-step adds it back) where they stay
// positive definite without it.
void InitStats(ObjectFit& o);
// A kernel's covariance from the scatter of its samples, with the layer's floors reg (fit.h,
// step 2): the joint floor diag(reg) when slant is 0, else the slanted floor (mstep.cpp);
// Unregularise is its inverse (the scatter of a stored kernel).
Mat9d Regularise(const Mat9d& scatter, const Vec9d& reg, double slant);
Mat9d Unregularise(const Mat9d& cov, const Vec9d& reg, double slant);
// One EM iteration of one object (t = 0-based global iteration).
void Step(ObjectFit& o, int t, const SampleSource& src, const FitParams& p);
// Kernels with support.
int64_t Alive(const ObjectFit& o, const FitParams& p);
// Colour squared errors of the regression at n centred samples (groups of `group` consecutive
// samples evaluated together: callers sort them spatially first).
std::vector<double> ColourErrors(const PreparedObject& po, const std::vector<float>& y, int group);
// Sorts samples (kY floats each, and `extra` floats per sample in *side, when given) along a
// Morton curve of their positions, so that consecutive samples are close.
void SortSpatially(std::vector<float>& y, std::vector<float>* side, int extra);

}  // namespace smoe::fit
