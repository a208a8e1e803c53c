#pragma once
/// Partitions of one object's samples into balanced blocks (2020 thesis, ch. on preprocessing,
/// improved): an octree (midpoint splits; fast; unbalanced) and a median-cut tree (median of the
/// widest dimension; n -> floor(n/2), ceil(n/2); all leaves at one depth, sizes differ by <= 1),
/// over 3-D positions or the 6-D (position, scaled direction) space.
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/preprocess/samples.h"

namespace smoe {

enum class PartitionType { Octree, MedianCut };
enum class PartitionSpace { Space3D, Space6D };

struct PartitionParams {
  PartitionType type = PartitionType::MedianCut;
  PartitionSpace space = PartitionSpace::Space3D;
  int64_t blockSamples = 4096;    ///< Target samples per block; leaves below it are padded to it.
  /// 6-D only: a direction coordinate counts as directionScale x (object bounding-box diagonal)
  /// in the split metric (documented in partition.cpp).
  double directionScale = 0.25;
  int maxDepth = 32;              ///< Octree safety limit (duplicate points).
  uint64_t seed = 0;              ///< Padding choice and in-block shuffles.

  void Validate() const;
};

/// Partitions the samples of one object (all with the same objectId) into blocks, pads short
/// leaves with repeats of their own samples and shuffles every block with a generator seeded
/// from (seed, objectId, block index). Consumes `samples`. Blocks come in tree order.
std::vector<Block> PartitionObject(std::vector<Sample>&& samples, int objectId, const PartitionParams& params);

/// The two trees without padding or shuffling (exposed for tests and benchmarks): leaves as
/// index lists into `samples`.
std::vector<std::vector<int64_t>> PartitionOctree(const std::vector<Sample>& samples, const PartitionParams& params);
std::vector<std::vector<int64_t>> PartitionMedianCut(const std::vector<Sample>& samples, const PartitionParams& params);

}  // namespace smoe
