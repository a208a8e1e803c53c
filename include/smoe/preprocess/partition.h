#pragma once
/// Partitions of one object's samples into balanced blocks (2020 thesis, sec. 4.2.2, improved):
/// an octree (midpoint splits; fast; unbalanced) and a median-cut tree (median of the widest
/// dimension; n -> floor(n/2), ceil(n/2); all leaves at one depth, sizes differ by <= 1), over
/// 3-D positions or the 6-D (position, scaled direction) space. Details in partition.cpp.
///
/// Partition coordinates: dims 0..2 are the world position; in 6-D, dims 3..5 are the unit
/// direction times directionFactor = directionScale x (diagonal of the object's position bounds)
/// (directionScale alone when that diagonal is 0), so a direction difference weighs like that
/// length of position. The octree splits every dimension at the midpoint of the node's cell:
/// 8 children in 3-D, 64 in 6-D (a 2^d-tree); only non-empty children are kept. The octree's
/// leaves can be far below blockSamples and are padded up to it: in 6-D the 64-way split makes
/// this costly (partition_bench's sphere + plane: ~19x more stored than original samples at
/// blockSamples 4096, vs ~2.7x in 3-D and <= 2x for the median cut), so prefer the median cut.
#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "smoe/io/samples.h"

namespace smoe {

enum class PartitionType { Octree, MedianCut };
enum class PartitionSpace { Space3D, Space6D };

/// "octree" / "median"; "3d" / "6d" (the CLI's --partition and --space values).
std::string PartitionTypeName(PartitionType t);
std::string PartitionSpaceName(PartitionSpace s);
/// Inverses of the above; throw smoe::Error naming the value and the accepted ones.
PartitionType ParsePartitionType(const std::string& name);
PartitionSpace ParsePartitionSpace(const std::string& name);

struct PartitionParams {
  PartitionType type = PartitionType::MedianCut;
  PartitionSpace space = PartitionSpace::Space3D;
  int64_t blockSamples = 4096;    ///< Target samples per block; leaves below it are padded to it.
  /// 6-D only: a direction coordinate counts as directionScale x (object bounding-box diagonal)
  /// in the split metric (documented in partition.cpp).
  double directionScale = 0.25;
  /// Octree only: deepest level (root = 0). Only leaves at this depth may hold more than
  /// blockSamples (duplicate or nearly duplicate points); they are kept whole, not cut.
  int maxDepth = 32;
  uint64_t seed = 0;              ///< Padding choice and in-block shuffles.

  /// Throws smoe::Error naming the field and value: blockSamples in [1, 2^31 - 1],
  /// directionScale finite and >= 0, maxDepth in [0, 64].
  void Validate() const;
};

/// The parameters as recorded in a SAMPLES index ("partition", "space", "block_samples", ...).
nlohmann::json PartitionParamsJson(const PartitionParams& params);

/// One node of a partition tree.
struct PartitionNode {
  int depth = 0;                 ///< Root = 0.
  int64_t parent = -1;           ///< Node index; -1 for the root.
  int64_t firstChild = -1;       ///< Children are nodes[firstChild, firstChild + childCount).
  int childCount = 0;            ///< 0 for a leaf.
  int64_t begin = 0, end = 0;    ///< Its samples: tree.order[begin, end) (leaves: contiguous, disjoint).
  int octant = -1;               ///< Octree: child number in the parent (bit k set = upper half of dim k).
  int splitDim = -1;             ///< Median cut, inner nodes: the dimension split at splitValue.
  double splitValue = 0;         ///< Left child: coordinate <= splitValue; right: >= splitValue.
  /// Cell in partition coordinates (first tree.dims entries): the root's is the samples'
  /// bounds; children tile their parent's cell exactly (octree: the 2^d midpoint cells, empty
  /// ones dropped; median cut: the two halves at splitValue). Every sample lies in its cell.
  std::array<double, 6> lo{}, hi{};
};

/// A partition tree over one object's samples: nodes breadth first (root first; siblings
/// contiguous), leaves in tree order (depth first, left to right), which is also the order of
/// their sample ranges in `order`.
struct PartitionTree {
  int dims = 3;                  ///< 3 or 6.
  double directionFactor = 0;    ///< 6-D: direction scale of the partition coordinates.
  std::vector<int64_t> order;    ///< A permutation of the sample indices, leaves contiguous.
  std::vector<PartitionNode> nodes;
  std::vector<int64_t> leaves;   ///< Node indices of the leaves, in tree order.
};

/// Partition coordinates of one sample (dims 3..5 only used in 6-D), as the trees compare them.
std::array<float, 6> PartitionPoint(const Sample& s, double directionFactor);
/// directionScale x diagonal of the samples' position bounds (directionScale if that is 0).
double DirectionFactor(const std::vector<Sample>& samples, double directionScale);

/// Builds the tree of params.type over params.space. Deterministic, and identical for any thread
/// count (independent subtrees run in parallel through ParallelFor). Median finding is linear
/// time (std::nth_element), never a sort. Throws smoe::Error on invalid params or more than
/// 2^32 - 1 samples. No samples give a tree without nodes.
PartitionTree BuildPartitionTree(const std::vector<Sample>& samples, const PartitionParams& params);

/// Partitions the samples of one object (all with the same objectId) into blocks, pads short
/// leaves with repeats of their own samples and shuffles every block with a generator seeded
/// from (seed, objectId, block index). Consumes `samples`. Blocks come in tree order.
std::vector<Block> PartitionObject(std::vector<Sample>&& samples, int objectId, const PartitionParams& params);
/// Same blocks, handed to emit one at a time in tree order (so a writer can store them without
/// holding all); emit runs on the calling thread.
void PartitionObject(std::vector<Sample>&& samples, int objectId, const PartitionParams& params,
                     const std::function<void(Block&& block)>& emit);

/// The same blocks as PartitionObject over the same samples in their stored form (`records`:
/// chunks of whole kSampleBytes records, concatenated in order, all of objectId), already
/// encoded: each block is gathered from the records themselves (padding copies get the repeat
/// flag) instead of being decoded and encoded again, which gives the same bytes because
/// decoding and re-encoding a stored sample is exact. The tree reads its coordinates straight
/// from the records (a 3-D partition never decodes a direction); no decoded copy of the samples
/// is held. Consumes `records`; emit runs on the calling thread, in tree order.
void PartitionEncoded(std::vector<UninitVector<uint8_t>>&& records, int objectId, const PartitionParams& params,
                      const std::function<void(EncodedBlock&& block)>& emit);

/// Turns one leaf into a block: pads it to blockSamples with repeats of its own samples
/// (flagged, chosen without replacement while possible, Rng from SeedFrom(seed, objectId,
/// blockIndex)), shuffles it (Fisher-Yates, same kind of seed) and computes its bounds.
/// Leaves with >= blockSamples samples are only shuffled. leaf must not be empty.
Block MakeBlock(std::vector<Sample>&& leaf, int objectId, int64_t blockIndex, const PartitionParams& params);

/// The two trees without padding or shuffling (exposed for tests and benchmarks): leaves as
/// index lists into `samples`.
std::vector<std::vector<int64_t>> PartitionOctree(const std::vector<Sample>& samples, const PartitionParams& params);
std::vector<std::vector<int64_t>> PartitionMedianCut(const std::vector<Sample>& samples, const PartitionParams& params);

/// Median cut depth: the smallest L with ceil(n / 2^L) <= blockSamples.
int MedianCutDepth(int64_t n, int64_t blockSamples);

}  // namespace smoe
