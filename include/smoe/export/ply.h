#pragma once
/// PLY export of models and samples, for the point-cloud and splat tools around smoe (MeshLab,
/// CloudCompare, 3D Gaussian Splatting viewers). PIPELINE.md "smoe export".
///
/// Both files are binary little-endian PLY 1.0 (Turk 1994; the format as in
/// https://paulbourke.net/dataformats/ply/) with one element, "vertex"; objects are named in
/// `comment object <id> <path>` header lines.
///
/// A model (WriteModelPly): one vertex per kernel. The first properties are those of a 3DGS
/// checkpoint (Kerbl et al. 2023, "3D Gaussian Splatting for Real-Time Radiance Field
/// Rendering", its save_ply layout), as float32, where their meaning matches:
///   x y z                 the kernel's position mean mu_x (metres, world space);
///   nx ny nz              zero (3DGS writes zeros there too);
///   f_dc_0 f_dc_1 f_dc_2  the mean colour mu_c as a degree-0 spherical harmonic coefficient,
///                         (mu_c - 0.5) / C0 with C0 = 0.28209479177387814 = 1 / (2 sqrt(pi)),
///                         so a 3DGS viewer shows mu_c (display sRGB; no f_rest: degree 0);
///   opacity               logit(0.99) = 4.595: NOT a fitted quantity. SMoE kernels are gated by
///                         their priors and a softmax (regression.h), not alpha-blended, so a
///                         viewer is told each kernel is nearly opaque and shows the surface;
///   scale_0..2 rot_0..3   the position covariance Sigma_xx (the 3x3 marginal, which is what a
///                         3DGS covariance is) as log standard deviations along its eigenvectors
///                         and the rotation taking the axes to them, quaternion (w, x, y, z).
/// Then smoe's own, which keep every parameter (float64 unless said):
///   prior                 pi_k (sums to one over an object's kernels of one layer);
///   object                int32, the object ID (index into the comment lines);
///   layer                 uint8, 0 base, 1 residual (kernel.h "Layers": its colour is the
///                         mapped error (c - base + 1) / 2 and its direction the reflected one);
///   mean_0..8             the 9-D mean (x, d, c);
///   cov_0..44             the 9x9 covariance's upper triangle, row by row (cov_0 = S00, cov_1 =
///                         S01, ..., cov_8 = S08, cov_9 = S11, ...).
///
/// Samples (WriteSamplesPly): one vertex per original sample (padding repeats are skipped):
///   x y z float32, nx ny nz float32 (the proxy's shading normal, zero when unknown), red green
///   blue uint8 (display sRGB, round(255 c)), dir_x dir_y dir_z float32 (unit, towards the camera
///   that saw it), object int32, validation uint8 (1: a held-out view's sample).
#include <cstdint>
#include <string>

#include "smoe/model/kernel.h"

namespace smoe {

struct ModelPlyParams {
  bool residual = false;  ///< Also write the residual layer's kernels (layer = 1).
  void Validate() const {}
};

struct SamplesPlyParams {
  /// At most this many points (0 = all): every block contributes the same fraction, taken from
  /// the front of its shuffled samples (a uniform subsample, the same for any run).
  int64_t maxPoints = 0;
  bool validation = true;  ///< Include the samples of held-out views (validation blocks).
  void Validate() const;   ///< Throws smoe::Error naming the parameter.
};

/// What was written.
struct PlyExportStats {
  int64_t vertices = 0;
  int64_t bytes = 0;
};

/// Writes the model's kernels to path (atomically). Throws smoe::Error naming path on failure.
PlyExportStats WriteModelPly(const Model& model, const std::string& path, const ModelPlyParams& params = {});
/// Writes the samples of a SAMPLES folder to path (atomically), reading one block at a time
/// (every block verified against its checksum). Throws smoe::Error naming the file on failure.
PlyExportStats WriteSamplesPly(const std::string& samplesFolder, const std::string& path,
                               const SamplesPlyParams& params = {});

/// 3DGS's encoding of a covariance (above): log standard deviations along the eigenvectors,
/// in ascending order, and the unit quaternion (w, x, y, z) of the proper rotation R whose
/// columns are those eigenvectors, so that cov = R diag(exp(2 scale)) R^T.
void CovarianceToScaleRotation(const Eigen::Matrix3d& cov, Eigen::Vector3d* logScale, Eigen::Vector4d* wxyz);

}  // namespace smoe
