#pragma once
/// MODEL.smoe, format version 1 (PIPELINE.md "Samples and models"). Little-endian:
///   bytes 0..7     magic "SMOEMODL"
///   bytes 8..11    uint32 format version (kModelVersion)
///   bytes 12..15   uint32 0 (reserved)
///   bytes 16..23   uint64 H, byte length of the header
///   H bytes        header, JSON (UTF-8, keys sorted): {"format": "smoe-model", "version",
///                  "kernel_count", "kernel_encoding", "objects": [{"name", "first", "count",
///                  "samples", "bounds": {"min", "max"} | null}], "bounds", "background",
///                  "training_pixels", "fit": {...the fit parameters...}}
///   kernels        kernel_count x 55 float32: prior, mean[9], the Cholesky factor L of the
///                  covariance (Sigma = L L^T), lower triangle by rows (45 values: (0,0), (1,0),
///                  (1,1), (2,0), ...), diagonal > 0; objects' kernels back to back in object
///                  order, at the header's ranges. Storing L keeps every stored kernel positive
///                  definite in float32 (a rounded covariance may not be).
///   last 8 bytes   uint64 FNV-1a 64 checksum of every byte before it.
/// No thread count, time stamp or absolute path is stored, so the same inputs and seed give the
/// same bytes. Readers refuse a wrong magic, a newer version, a size that does not match the
/// header, a checksum mismatch, inconsistent ranges and invalid kernels (ValidateKernel: the
/// message names the object and the kernel's index).
#include <string>

#include "smoe/model/kernel.h"

namespace smoe {

constexpr int kModelVersion = 1;
constexpr int kKernelFloats = 55;

/// The exact bytes of a model file (kernels rounded to float32).
std::string EncodeModel(const Model& model);
/// Parses bytes (origin names the file in errors).
Model DecodeModel(const std::string& bytes, const std::string& origin);
/// Writes atomically.
void WriteModel(const std::string& path, const Model& model);
/// Reads and validates; throws smoe::Error naming the file and element.
Model ReadModel(const std::string& path);
/// The model as stored (every value rounded to float32): what ReadModel(WriteModel(m)) gives.
Model RoundTripFloat(const Model& model);

}  // namespace smoe
