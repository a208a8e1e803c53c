#pragma once
/// `smoe preprocess`: posed training images + proxy geometry -> partitioned 6-D surface
/// light-field samples in a SAMPLES folder, streaming (out of core) within a memory bound.
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/io/dataset.h"
#include "smoe/preprocess/partition.h"
#include "smoe/io/samples.h"
#include "smoe/scene/raycast.h"
#include "smoe/scene/scene.h"

namespace smoe {

enum class DepthSource { Proxy, Dataset };
enum class DepthTypeChoice { FromDataset, Auto, Planar, Euclidean };

struct PreprocessParams {
  DepthSource depth = DepthSource::Proxy;          ///< --depth proxy|dataset
  DepthTypeChoice depthType = DepthTypeChoice::FromDataset;  ///< --depth-type (dataset depth only)
  PartitionParams partition;
  int64_t memoryBytes = int64_t(1) << 30;          ///< --memory: bound on the working set.
  std::string split = "train";
  double objectTolerance = 0.01;                   ///< Dataset depth without ID map: nearest proxy object
                                                   ///< within this fraction of the scene diagonal.
  int64_t maxBucketSamples = 0;  ///< Samples per bucket; 0 = derived from memoryBytes (tests force small buckets).
  bool forceOutOfCore = false;   ///< Use bucket files even when everything fits in memory (tests).
  bool estimateBuckets = true;   ///< Out of core, lay buckets out from a sparse first pass; false: one
                                 ///< bucket per object, split on disk (tests).
  /// --holdout-views N: of the split's frames (in data-set order) those at positions p with
  /// p % N == N / 2 (N = 8: 4, 12, 20, ...; the LLFF test rule takes 0, 8, 16, ...) are held out
  /// for validation: reprojected like the others into blocks marked `validation`, which the fit
  /// never trains on. 0 = none. Only when at least two views remain for training.
  int holdoutViews = 8;
  /// Held-out views keep at most this many samples in all (every k-th hit of each view beyond
  /// it, k fixed from the pixel count), so that they stay in memory.
  int64_t validationMaxSamples = int64_t(2) << 20;
  void Validate() const;
};

/// One view's samples with their object IDs (parallel arrays) and skip counters.
struct ViewSamples {
  std::vector<Sample> samples;     ///< Decoded from `encoded` (empty when not asked for).
  std::vector<int32_t> objectIds;
  int64_t pixels = 0, skippedMiss = 0, skippedMasked = 0, skippedInvalidDepth = 0, skippedOutsideFov = 0;
  /// Colours of the pixels whose rays miss the proxy, for the background estimate: (r, g, b)
  /// triples quantised to 16 bits (exact median in Preprocess). An 8-bit image counts its
  /// misses' bytes instead: missBytes[256 c + v] pixels have byte v in channel c (missCodes
  /// empty). Either gives the same histogram of 16-bit codes.
  UninitVector<uint16_t> missCodes;
  std::vector<uint64_t> missBytes;
  /// The samples in their stored form (kSampleBytes each, samples.h), in pixel order. Out of
  /// core the driver regroups them into runs of one bucket each, run r = [runStarts[r],
  /// runStarts[r + 1]).
  UninitVector<uint8_t> encoded;
  std::vector<int64_t> runKeys, runStarts;
};

/// Reprojects one frame's pixels (PIPELINE.md: cast each pixel's ray against the proxy, or
/// unproject the data set's depth). objectMap maps data-set object IDs to proxy object IDs.
/// decode = false leaves `samples` empty (the out-of-core driver needs the stored form only).
ViewSamples ReprojectView(const Dataset& dataset, int frame, const RayCaster& proxy, const PreprocessParams& params,
                          bool planarDepth, const std::vector<int>& objectMap, bool decode = true);

/// The out-of-core bucket layout's cost of a bucket of n estimated samples: the padding its
/// median-cut blocks would get (taken for 6 % more samples, the estimate's error) plus a quarter
/// block per bucket (bucket_layout.cpp, BucketLayout).
int64_t BucketPaddingCost(int64_t n, int64_t blockSamples);
/// The bucket layout's cut of an object's non-empty cells, in octree order with their estimated
/// samples, into consecutive runs (one bucket each): every run within `target` samples (a single
/// cell over it is a run alone) and the sum of BucketPaddingCost over the runs least (dynamic
/// programming, O(cells x cells per run)). Returns each run's first cell, 0 first; empty input,
/// no runs.
std::vector<size_t> CutIntoBuckets(const std::vector<int64_t>& estimates, int64_t target, int64_t blockSamples);

/// Whole preprocessing run; returns the index that was written into outFolder.
SamplesIndex Preprocess(const Dataset& dataset, const Scene& proxy, const PreprocessParams& params,
                        const std::string& outFolder);

}  // namespace smoe
