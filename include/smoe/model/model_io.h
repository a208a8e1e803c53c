#pragma once
/// MODEL.smoe, format version 2 (PIPELINE.md "Samples and models"). Little-endian:
///   bytes 0..7     magic "SMOEMODL"
///   bytes 8..11    uint32 format version (kModelVersion; version 1 files are still read)
///   bytes 12..15   uint32 0 (reserved)
///   bytes 16..23   uint64 H, byte length of the header
///   H bytes        header, JSON (UTF-8, keys sorted): {"format": "smoe-model", "version",
///                  "kernel_count", "kernel_encoding", "objects": [{"name", "first", "count",
///                  "residual_count", "samples", "bounds": {"min", "max"} | null,
///                  "position_grid": {"min": [x, y, z], "step"} (quantised)}], "bounds",
///                  "background", "training_pixels", "fit": {...the fit parameters...},
///                  "steps": {...} and "payload_bytes", "raw_bytes" (quantised)}
///   payload        the kernels of every object, its base layer then its residual layer
///                  (kernel.h), objects back to back at the header's ranges (first, count +
///                  residual_count), in one of two encodings:
///     "float32"    kernel_count x 55 float32: prior, mean[9], the Cholesky factor L of the
///                  covariance (Sigma = L L^T), lower triangle by rows (45 values: (0,0), (1,0),
///                  (1,1), (2,0), ...), diagonal > 0 (version 1's layout). Storing L keeps every
///                  stored kernel positive definite in float32 (a rounded covariance may not be).
///     "quantised"  (default) every kernel in regression form (regression.h): log pi, mu_x, mu_u
///                  (direction), mu_c, the Cholesky factor L_uu of Sigma_uu (log diagonal, and
///                  off-diagonal entries divided by their row's diagonal), the gain
///                  W = Sigma_cu Sigma_uu^-1 times each input's standard deviation (colour per
///                  standard deviation), and the Cholesky factor of the conditional colour
///                  covariance Sigma_cc - W Sigma_uc (log diagonal, scaled off-diagonal), each
///                  rounded to a multiple of its step in "steps" (positions on a per-object
///                  grid: grid min + step x q, q in [0, 65535]); so every decoded value is
///                  within half a step of the fitted one (KernelCodecSteps has the steps and the
///                  error each causes), and every decoded kernel is positive definite. The 55
///                  integers of a kernel are stored column by column over all kernels (each
///                  column: zigzag int32, as 4 byte planes), and the whole is one zstd frame
///                  (Collet & Kucherawy, RFC 8878) of raw_bytes decompressed.
///   last 8 bytes   uint64 checksum of every byte before it: XXH3 64 (FastChecksum64) from
///                  version 2, FNV-1a 64 in version 1.
/// No thread count, time stamp or absolute path is stored, so the same inputs and seed give the
/// same bytes. Readers refuse a wrong magic, a newer version, a size that does not match the
/// header, a checksum mismatch, a payload that does not decode, inconsistent ranges and
/// invalid kernels (ValidateKernel: the message names the file, object and kernel's index).
#include <cstdint>
#include <string>

#include "smoe/model/kernel.h"

namespace smoe {

constexpr int kModelVersion = 2;
constexpr int kKernelFloats = 55;

/// Quantisation steps of the "quantised" encoding, and what each bounds (half a step). Positions
/// are on a 16-bit grid per object: within 1/131070 of the largest side of the box of the
/// object's kernel means (3.4 um for a 0.45 m object, against position floors of 0.45 mm).
struct KernelCodecSteps {
  // Chosen on mixer_cycles (16,000 kernels, 12 test views): 41 bytes per kernel and 0.01 dB of
  // foreground PSNR against float32 (half these steps: 54 bytes, 0.00 dB; twice: 36, 0.04 dB).
  double logPrior = 1.0 / 8;       ///< nats: prior within 6.4 %.
  double direction = 1.0 / 256;    ///< direction mean components (unit vectors; floors are >= 0.05).
  double colour = 1.0 / 512;       ///< colour mean components: within 1/4 of an 8-bit step.
  double logScale = 1.0 / 32;      ///< log of L_uu's diagonal: each scale within 1.6 %.
  double shape = 1.0 / 64;         ///< L_uu's off-diagonal entries / their row's diagonal.
  double gain = 1.0 / 512;         ///< W x input standard deviation: the expert's colour within
                                   ///< 1/1024 per standard deviation of each input.
  double logColourScale = 1.0 / 16;  ///< conditional colour covariance (not used by rendering).
  double colourShape = 1.0 / 32;
  nlohmann::json ToJson() const;
  /// Throws smoe::Error naming `origin` unless every step is present, finite and > 0.
  static KernelCodecSteps FromJson(const nlohmann::json& j, const std::string& origin);
};

enum class ModelEncoding { kQuantised, kFloat32 };

struct ModelWriteParams {
  ModelEncoding encoding = ModelEncoding::kQuantised;
  KernelCodecSteps steps;
  int zstdLevel = 19;  ///< zstd compression level (1-22).
  void Validate() const;
};

/// The exact bytes of a model file.
std::string EncodeModel(const Model& model, const ModelWriteParams& params = {});
/// Parses bytes (origin names the file in errors).
Model DecodeModel(const std::string& bytes, const std::string& origin);
/// Writes atomically.
void WriteModel(const std::string& path, const Model& model, const ModelWriteParams& params = {});
/// Reads and validates; throws smoe::Error naming the file and element.
Model ReadModel(const std::string& path);
/// The model as stored: what ReadModel(WriteModel(m, params)) gives.
Model RoundTrip(const Model& model, const ModelWriteParams& params = {});

/// What `smoe info` reports of a model file's encoding.
struct ModelFileInfo {
  int version = 0;
  std::string encoding;          ///< "float32" or "quantised".
  int64_t kernels = 0, residualKernels = 0, bytes = 0, payloadBytes = 0;
};
/// Reads only the header (after the same checks as ReadModel of magic, version and sizes).
ModelFileInfo ReadModelFileInfo(const std::string& path);
/// The same for a model's bytes already in memory (origin names them in messages).
ModelFileInfo DecodeModelFileInfo(const std::string& bytes, const std::string& origin);

}  // namespace smoe
