#pragma once
/// Surface light-field samples and the SAMPLES folder (PIPELINE.md "Samples and models"):
/// index.json (format version, object name table, per-block object ID, bounds, counts, padding,
/// file, byte offset, checksum, background, training pixels, statistics, parameters) plus
/// binary block files. Blocks are shuffled inside, so any prefix is a uniform random microbatch.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "smoe/core/math.h"

namespace smoe {

/// One 9-D sample: 6-D input (position, unit outgoing direction towards the camera) and colour.
struct Sample {
  Vec3f position;
  Vec3f direction;   ///< Unit, from the surface point towards the camera centre.
  Vec3f color;       ///< Display sRGB in [0, 1].
  bool repeat = false;  ///< Padding copy of another sample of the same block: gets no weight.
};

/// A leaf of a partition: samples of one object.
struct Block {
  int objectId = -1;
  std::vector<Sample> samples;  ///< Originals first until shuffled; repeats flagged.
  int64_t paddingCount = 0;     ///< Number of samples with repeat = true.
  Bounds3f bounds;              ///< Of the positions (originals and repeats alike).
};

/// Statistics recorded in the index.
struct SampleStats {
  std::vector<int64_t> samplesPerObject;   ///< Original samples (no padding) per object ID.
  int64_t trainingPixels = 0;              ///< Pixels of all training views.
  int64_t skippedMiss = 0, skippedMasked = 0, skippedInvalidDepth = 0, skippedOutsideFov = 0;
  std::vector<double> directionsPerArea;   ///< Per object: samples per unit proxy surface area.
};

/// Where a block lives and what it holds (one entry per block in index.json).
struct BlockInfo {
  int objectId = -1;
  Bounds3f bounds;
  int64_t count = 0;          ///< Samples stored, padding included.
  int64_t paddingCount = 0;
  std::string file;           ///< Relative to the SAMPLES folder.
  int64_t offset = 0;         ///< Byte offset in file.
  int64_t bytes = 0;
  uint64_t checksum = 0;      ///< Of the block's bytes (FNV-1a 64).
};

struct SamplesIndex {
  int version = 1;
  std::vector<std::string> objects;
  std::vector<BlockInfo> blocks;
  Vec3f background = Vec3f::Zero();
  SampleStats stats;
  nlohmann::json params;      ///< The parameters that made it.
};

/// Bytes per stored sample (documented in samples.cpp: float32 position, octahedral 2x16-bit
/// direction, 3x16-bit colour, 16-bit flags).
constexpr int kSampleBytes = 24;

/// Encodes / decodes one sample to kSampleBytes bytes (direction and colour quantised).
void EncodeSample(const Sample& s, uint8_t* out);
Sample DecodeSample(const uint8_t* in);

/// FNV-1a 64-bit hash of bytes (checksums of blocks and files).
uint64_t Checksum64(const void* data, size_t bytes, uint64_t seed = 0xcbf29ce484222325ULL);

/// Writes blocks into folder (creating it): blocks.bin (or several files) and index.json,
/// atomically; index.json last so a folder with an index is complete.
void WriteSamples(const std::string& folder, const std::vector<Block>& blocks, SamplesIndex index);

/// Reads and checks index.json; throws smoe::Error naming the file and field.
SamplesIndex ReadSamplesIndex(const std::string& folder);
/// Reads one block (verifying size and checksum; reports the file and block on mismatch).
/// maxSamples > 0 reads only a prefix (a microbatch) without reading further.
Block ReadBlock(const std::string& folder, const SamplesIndex& index, int block, int64_t maxSamples = 0);

}  // namespace smoe
