#include "smoe/model/kernel.h"

#include <Eigen/Cholesky>
#include <cmath>

#include "smoe/core/error.h"

namespace smoe {

int64_t Model::KernelCount() const {
  int64_t n = 0;
  for (const auto& o : objects) n += static_cast<int64_t>(o.kernels.size() + o.residual.size());
  return n;
}

int64_t Model::ResidualKernelCount() const {
  int64_t n = 0;
  for (const auto& o : objects) n += static_cast<int64_t>(o.residual.size());
  return n;
}

int64_t Model::SampleCount() const {
  int64_t n = 0;
  for (const auto& o : objects) n += o.samples;
  return n;
}

void ValidateKernel(const Kernel& k, const std::string& context, int64_t index) {
  if (!std::isfinite(k.prior) || !(k.prior > 0.0) || k.prior > 1.0 + 1e-6)
    throw Error("{}: kernel {}: prior {} is not in (0, 1]", context, index, k.prior);
  if (!k.mean.allFinite()) throw Error("{}: kernel {}: mean is not finite", context, index);
  if (!k.cov.allFinite()) throw Error("{}: kernel {}: covariance is not finite", context, index);
  const double scale = k.cov.diagonal().cwiseAbs().maxCoeff();
  if (((k.cov - k.cov.transpose()).cwiseAbs().array() > 1e-6 * scale).any())
    throw Error("{}: kernel {}: covariance is not symmetric", context, index);
  Eigen::LLT<Mat9d> llt(k.cov);
  if (llt.info() != Eigen::Success || !(llt.matrixL().toDenseMatrix().diagonal().array() > 0).all())
    throw Error("{}: kernel {}: covariance is not positive definite", context, index);
}

}  // namespace smoe
