#pragma once
/// SMoE kernels and models (PIPELINE.md "Background in one page", "Samples and models").
///
/// A kernel is a 9-D Gaussian over y = (x, d, c): position x (metres, world space), unit
/// outgoing direction d, display-sRGB colour c, with a prior pi. Every kernel belongs to one
/// object; an object's priors sum to one. Index ranges used throughout:
///   [0, 3) position, [3, 6) direction, [6, 9) colour; u = y[0, 6) is the regression input.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "smoe/core/math.h"

namespace smoe {

using Vec6d = Eigen::Matrix<double, 6, 1>;
using Vec9d = Eigen::Matrix<double, 9, 1>;
using Mat6d = Eigen::Matrix<double, 6, 6>;
using Mat9d = Eigen::Matrix<double, 9, 9>;
using Vec6f = Eigen::Matrix<float, 6, 1>;

struct Kernel {
  double prior = 0.0;              ///< pi_k; sums to 1 over the kernels of one object.
  Vec9d mean = Vec9d::Zero();      ///< (mu_x, mu_d, mu_c).
  Mat9d cov = Mat9d::Identity();   ///< Symmetric positive definite.
};

/// The kernels of one object (a glTF node path shared by data set, SAMPLES, proxy and model),
/// in two layers whose colours add (regression.h, "Layers"):
///   base      u = (x, d): position and outgoing direction; y = (x, d, c);
///   residual  u = (x, r): position and the outgoing direction reflected about the proxy's
///             shading normal n at x, r = 2 (n.d) n - d; y = (x, r, (c - base(x, d) + 1) / 2),
///             the base layer's colour error mapped from [-1, 1] to [0, 1]. Empty: no residual.
struct ModelObject {
  std::string name;
  std::vector<Kernel> kernels;   ///< Base layer.
  std::vector<Kernel> residual;  ///< Residual layer (reflected directions); may be empty.
  int64_t samples = 0;   ///< Training samples (padding excluded) the object's kernels were fitted to.
  Bounds3f bounds;       ///< Of those samples' positions; empty for an object without samples.
};

/// A surface light-field model: per object (index = object ID of the name table), its kernels.
struct Model {
  std::vector<ModelObject> objects;
  Bounds3f bounds;                     ///< Scene bounds (of all samples).
  Vec3f background = Vec3f::Zero();    ///< Display sRGB, from SAMPLES (preprocess's estimate).
  int64_t trainingPixels = 0;          ///< Pixels of all training views (bits per pixel).
  nlohmann::json fitParams = nlohmann::json::object();  ///< The parameters that made it.

  int64_t KernelCount() const;          ///< Both layers.
  int64_t ResidualKernelCount() const;  ///< The residual layer's.
  int64_t SampleCount() const;
};

/// Throws smoe::Error("<context>: kernel <i>: ...") unless the kernel is finite, its prior in
/// (0, 1], its covariance symmetric (to 1e-6 relative) and positive definite, including the
/// 6x6 input block Sigma_uu.
void ValidateKernel(const Kernel& k, const std::string& context, int64_t index);

}  // namespace smoe
