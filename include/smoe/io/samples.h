#pragma once
/// Surface light-field samples and the SAMPLES folder (PIPELINE.md "Samples and models").
///
/// SAMPLES folder format, version 3 (kSamplesVersion). Version 2 records are 24 bytes (no
/// normal) and version 1 differs from 2 only in the checksum; both are still read (normals then
/// read as zero: unknown).
///   index.json      written LAST and atomically, so a folder with an index is complete.
///   blocks-NNN.bin  block files (NNN = 000, 001, ...): blocks appended back to back; a new file
///                   starts when the next block would take the current one past maxFileBytes
///                   (default kMaxBlockFileBytes = 1 GiB; a larger block gets a file of its own).
/// A block holds samples of ONE object (its object ID is in the index, not in the samples),
/// shuffled, so any prefix of a block is a uniform random microbatch of that block.
///
/// Sample encoding (kSampleBytes = 28 bytes, all fields little-endian, no padding):
///   bytes  0..11  position   3 x float32 (x, y, z), world space, metres, exact.
///   bytes 12..15  direction  octahedral map (Cigolle et al. 2014, "A Survey of Efficient
///                            Representations for Independent Unit Vectors", JCGT 3(2)) as
///                            2 x int16 snorm (value / 32767, clamped to [-1, 1]); encoded with
///                            the paper's "precise" variant (best of the 4 neighbouring lattice
///                            points); angular error <= 3 sqrt(2) * 0.5 / 32767 = 6.47e-5 rad.
///   bytes 16..21  colour     3 x uint16 unorm (value / 65535), display sRGB; error <= 0.5 / 65535.
///   bytes 22..23  flags      uint16: bit 0 = repeat (padding copy, no weight); other bits 0.
///   bytes 24..27  normal     the proxy's shading normal where the sample lies (on the side of
///                            the camera that saw it), encoded as the direction (same error).
///
/// index.json (nlohmann::json): {"format": "smoe-samples", "version": 3, "sample_bytes": 28,
///   "objects": [path...], "background": [r, g, b],
///   "counts": {"blocks", "samples" (stored, padding included), "padding", "original"},
///   "files": [{"name", "bytes"}],
///   "blocks": [{"object", "bounds": {"min": [x,y,z], "max": [x,y,z]}, "count", "padding",
///               "file", "offset", "bytes", "checksum" (16 hex digits, of the block's bytes:
///               XXH3 64-bit with seed 0 from version 2, FNV-1a 64 in version 1),
///               "validation" (optional, true: the block holds samples of held-out training
///               views, which the fit never trains on and validates with)}],
///   "validation_views": [file_path...] (optional: the held-out views),
///   "stats": {"samples_per_object", "training_pixels", "held_out_pixels", "skipped": {"miss",
///             "masked", "invalid_depth", "outside_fov"}, "directions_per_area"} (samples and
///             skipped pixels of the training views; held-out views' pixels counted apart),
///   "params": {...the parameters that made it...}}
/// A reader refuses a newer version, a block whose bytes are not count x sample_bytes, an object ID out of
/// range, a file name with a folder in it, and a file too short for a block it lists.
#include <cstdint>
#include <cstring>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "smoe/core/buffer.h"
#include "smoe/core/hash.h"
#include "smoe/core/math.h"

namespace smoe {

/// One 9-D sample: 6-D input (position, unit outgoing direction towards the camera) and colour.
struct Sample {
  Vec3f position;
  Vec3f direction;   ///< Unit, from the surface point towards the camera centre.
  Vec3f color;       ///< Display sRGB in [0, 1].
  /// Unit shading normal of the proxy at the sample, on the side of the camera that saw it (the
  /// reflected direction 2 (n.d) n - d follows from it); zero when unknown (SAMPLES before
  /// version 3).
  Vec3f normal = Vec3f::Zero();
  bool repeat = false;  ///< Padding copy of another sample of the same block: gets no weight.
};

/// A leaf of a partition: samples of one object.
struct Block {
  int objectId = -1;
  std::vector<Sample> samples;  ///< Originals first until shuffled; repeats flagged.
  int64_t paddingCount = 0;     ///< Number of samples with repeat = true.
  Bounds3f bounds;              ///< Of the positions (originals and repeats alike).
  bool validation = false;      ///< Samples of held-out training views (BlockInfo::validation).
};

/// Statistics recorded in the index.
struct SampleStats {
  std::vector<int64_t> samplesPerObject;   ///< Original samples (no padding) per object ID.
  int64_t trainingPixels = 0;              ///< Pixels of all training views, held-out ones included.
  int64_t heldOutPixels = 0;               ///< Pixels of the held-out views (their samples are in validation blocks).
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
  uint64_t checksum = 0;      ///< Of the block's bytes (BlockChecksum).
  bool validation = false;    ///< Samples of held-out training views (never trained on).
};

struct SamplesIndex {
  int version = 1;
  int sampleBytes = 28;       ///< Bytes per stored record: kSampleBytes, 24 before version 3.
  std::vector<std::string> validationViews;  ///< file_path of every held-out training view.
  std::vector<std::string> objects;
  std::vector<BlockInfo> blocks;
  Vec3f background = Vec3f::Zero();
  SampleStats stats;
  nlohmann::json params;      ///< The parameters that made it.

  /// Samples stored in all blocks (padding included) / padding only.
  int64_t StoredSamples() const;
  int64_t PaddingSamples() const;
};

/// Bytes per stored sample (layout above).
constexpr int kSampleBytes = 28;
/// Bytes per record in SAMPLES of an older format version (no normal).
constexpr int kSampleBytesV2 = 24;
/// The SAMPLES format version this smoe writes and the newest it reads.
constexpr int kSamplesVersion = 3;
/// The block checksum of a SAMPLES version (FastChecksum64 from 2 on, Checksum64 before).
uint64_t BlockChecksum(int version, const void* data, size_t bytes);
/// Default size past which SamplesWriter starts a new block file.
constexpr int64_t kMaxBlockFileBytes = int64_t(1) << 30;
/// Flag bits of a stored sample.
constexpr uint16_t kSampleFlagRepeat = 1;

/// Encodes one sample to kSampleBytes bytes (direction and colour quantised; a zero or
/// non-finite direction is stored as +Z, non-finite colour channels as 0).
void EncodeSample(const Sample& s, uint8_t* out);
/// EncodeSample for n samples into n * kSampleBytes bytes (the same bytes, several times faster:
/// the directions are encoded side by side in SIMD registers).
void EncodeSamples(const Sample* samples, size_t n, uint8_t* out);
/// A colour channel as EncodeSample stores it (unorm16: non-finite and <= 0 give 0, >= 1 65535).
uint16_t QuantiseColour(float c);
/// The records EncodeSamples writes for n original samples given as arrays (the reprojection's
/// hits, without a Sample each): colours already quantised (QuantiseColour), 3 per sample.
void EncodeSampleArrays(size_t n, const Vec3f* positions, const Vec3f* directions, const Vec3f* normals,
                        const uint16_t* colours, uint8_t* out);
/// Decodes one record of recordBytes (kSampleBytes, or kSampleBytesV2 for older SAMPLES: the
/// normal is then zero); the direction and normal are unit length, the colour in [0, 1].
Sample DecodeSample(const uint8_t* in, int recordBytes = kSampleBytes);
/// The flag bits of an encoded sample (DecodeSample keeps only bit 0). Inline: the partition
/// and the bucket grouping read them for every sample.
inline uint16_t EncodedSampleFlags(const uint8_t* in) { return uint16_t(in[22] | (uint16_t(in[23]) << 8)); }
/// The position of an encoded sample (its first 12 bytes, three little-endian floats), without
/// decoding the rest.
inline Vec3f EncodedPosition(const uint8_t* in) {
  float xyz[3];
  for (int k = 0; k < 3; ++k) {
    const uint8_t* p = in + 4 * k;
    const uint32_t v = uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) | (uint32_t(p[3]) << 24);
    std::memcpy(&xyz[k], &v, 4);
  }
  return Vec3f(xyz[0], xyz[1], xyz[2]);
}


/// A block in its stored form with its index entry (file and offset not yet known), or the
/// reason it cannot be stored (`error`, naming the block's sample). Pure, so that blocks can be
/// encoded and checksummed in parallel and appended in order with SamplesWriter::AddEncoded.
struct EncodedBlock {
  BlockInfo info;
  UninitVector<uint8_t> bytes;  ///< Written in full once sized: not zeroed first.
  std::string error;
};
/// Encodes and checksums one block (bounds and padding count recomputed from its samples).
EncodedBlock EncodeBlock(const Block& block);

/// Name of block file number i: "blocks-000.bin".
std::string BlockFileName(int i);

/// Streams blocks into a SAMPLES folder one at a time (the out-of-core driver never holds them
/// all). Block files are written under temporary names and renamed by Finish, which then writes
/// index.json atomically and last; a writer destroyed before Finish removes its temporaries and
/// leaves any previous SAMPLES in the folder untouched. Not thread safe.
class SamplesWriter {
 public:
  SamplesWriter();
  /// Same as Open(folder, maxFileBytes).
  explicit SamplesWriter(const std::string& folder, int64_t maxFileBytes = kMaxBlockFileBytes);
  ~SamplesWriter();
  SamplesWriter(const SamplesWriter&) = delete;
  SamplesWriter& operator=(const SamplesWriter&) = delete;

  /// Creates folder (and parents); throws smoe::Error when it cannot, or when already open.
  void Open(const std::string& folder, int64_t maxFileBytes = kMaxBlockFileBytes);
  /// Appends a block (>= 1 sample, finite positions, objectId >= 0); returns its block index.
  /// Bounds and the padding count are recomputed from the samples.
  int AddBlock(const Block& block);
  /// Appends blocks[0, count) in order (encoded and checksummed in parallel); returns the first
  /// one's block index. Same checks as AddBlock; on a bad block, the blocks before it are kept.
  int AddBlocks(const Block* blocks, int64_t count);
  /// Appends blocks made by EncodeBlock, in order, and releases their bytes; returns the first
  /// one's block index. Throws on the first block with an error (those before it are kept).
  int AddEncoded(std::vector<EncodedBlock>& blocks);
  /// The blocks written so far.
  const std::vector<BlockInfo>& Blocks() const;
  /// Renames the block files into place, removes stale blocks-NNN.bin of an earlier run, and
  /// writes index.json (index.blocks and index.version are replaced by what was written;
  /// stats.samplesPerObject is computed when empty). Throws smoe::Error on an object ID
  /// outside index.objects or an I/O failure. Returns the index as written: what
  /// ReadSamplesIndex reads back (null params become {}), without parsing the file again.
  SamplesIndex Finish(SamplesIndex index);

 private:
  struct State;
  std::unique_ptr<State> state_;
};

/// Writes blocks into folder (creating it) with a SamplesWriter: blocks-NNN.bin and index.json,
/// index.json last and atomically so a folder with an index is complete.
void WriteSamples(const std::string& folder, const std::vector<Block>& blocks, SamplesIndex index,
                  int64_t maxFileBytes = kMaxBlockFileBytes);

/// Readers below are thread safe (every call opens its own stream).
/// Reads and checks index.json (format, version, fields, object IDs, counts against bytes, block
/// files present and long enough); throws smoe::Error naming the file, block and field.
SamplesIndex ReadSamplesIndex(const std::string& folder);
/// Reads one block (verifying size and checksum; reports the file and block on mismatch).
/// maxSamples > 0 reads only a prefix (a microbatch) of min(maxSamples, count) samples without
/// reading further; a prefix cannot be checksummed (the checksum covers the whole block), only
/// checked for bounds, finite positions and known flags. The Block's bounds are the whole
/// block's (from the index); its paddingCount counts the repeats actually read.
Block ReadBlock(const std::string& folder, const SamplesIndex& index, int block, int64_t maxSamples = 0);
/// Samples [first, first + count) of a block (clamped to the block), unverified like a prefix:
/// successive windows of a shuffled block are independent uniform microbatches.
std::vector<Sample> ReadBlockSamples(const std::string& folder, const SamplesIndex& index, int block,
                                     int64_t first, int64_t count);

}  // namespace smoe
