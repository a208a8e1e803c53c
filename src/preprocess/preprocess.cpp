// Preprocessing (PIPELINE.md "Stages", preprocess): every training pixel becomes a 9-D sample
// (position on the proxy, unit direction towards the camera, display-sRGB colour) of the proxy
// object it lands on; samples are partitioned per object into balanced blocks (partition.cpp)
// and written as a SAMPLES folder (io/samples.cpp).
//
// Out of core: views are reprojected in small parallel batches and appended, in view order, to
// spatial buckets in one spill file (cells of a grid over each object's proxy bounds, cut into
// buckets of at most half a partition's capacity, sized for full blocks, from a sparse first
// pass: BucketLayout), so peak memory is bounded by --memory whatever the data set's size; each
// bucket is then read back, split further if it is still too large, and partitioned in memory.
// When everything fits in memory the buckets (of at most 256k samples, so that every tree is
// built within the caches) stay in memory; for the same layout both paths give the same blocks
// (one bucket per object when the set is small): samples are quantised to their stored form (EncodeSamples) as they are
// produced, so both paths see the same values in the same order.
#include "smoe/preprocess/preprocess.h"
#include "smoe/preprocess/preprocess.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <functional>
#include <mutex>
#include <numeric>
#include <optional>
#include <utility>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/memory.h"
#include "smoe/core/parallel.h"
#include "smoe/core/progress.h"
#include "smoe/io/image.h"
#include "preprocess_internal.h"

namespace smoe {
namespace fs = std::filesystem;
using namespace preprocess_detail;

void PreprocessParams::Validate() const {
  partition.Validate();
  if (memoryBytes < (int64_t(16) << 20))
    throw Error("--memory {} bytes is too small (at least 16 MiB are needed)", memoryBytes);
  if (!(objectTolerance > 0 && objectTolerance < 1))
    throw Error("object tolerance {} must be in (0, 1) (fraction of the scene diagonal)", objectTolerance);
  if (split != "train" && split != "val" && split != "test" && split != "all")
    throw Error("--split '{}' must be train, val, test or all", split);
  if (holdoutViews < 0 || holdoutViews == 1)
    throw Error("--holdout-views {} must be 0 (none) or at least 2 (one view in N held out)", holdoutViews);
  if (validationMaxSamples < 1) throw Error("validation sample cap {} must be positive", validationMaxSamples);
}

namespace {

float MeshArea(const TriangleMesh& m) {
  double a = 0;
  for (size_t t = 0; t < m.TriangleCount(); ++t) {
    const Vec3f& p0 = m.positions[m.indices[3 * t]];
    const Vec3f& p1 = m.positions[m.indices[3 * t + 1]];
    const Vec3f& p2 = m.positions[m.indices[3 * t + 2]];
    a += 0.5 * double((p1 - p0).cross(p2 - p0).norm());
  }
  return float(a);
}

// The held-out views' samples (PreprocessParams::holdoutViews): reprojected one view at a time,
// kept in memory per object in view order (every k-th hit when they would pass
// validationMaxSamples), partitioned like training samples and appended as validation blocks.
// Their pixels count as training pixels (the model is judged against every training view's bits).
void AppendValidationBlocks(const Dataset& ds, const std::vector<int>& frames, const RayCaster& caster,
                            const PreprocessParams& params, bool planar, const std::vector<int>& objectMap, int nObjects,
                            SamplesWriter& writer, SampleStats& stats) {
  int64_t pixels = 0;
  for (int f : frames) pixels += int64_t(ds.frames[size_t(f)].camera.width) * ds.frames[size_t(f)].camera.height;
  const int64_t stride = std::max<int64_t>(1, (pixels + params.validationMaxSamples - 1) / params.validationMaxSamples);
  std::vector<UninitVector<uint8_t>> records(static_cast<size_t>(nObjects));
  std::vector<int64_t> counts(static_cast<size_t>(nObjects), 0);
  Progress progress("preprocess: held-out views", int64_t(frames.size()));
  // Views in parallel, appended in view order (the same bytes for any thread count).
  const int inFlight = std::max(1, MaxThreads());
  std::vector<ViewSamples> slots(static_cast<size_t>(inFlight));
  ParallelOrdered(
      int64_t(frames.size()), inFlight,
      [&](int64_t i) {
        slots[size_t(i % inFlight)] =
            ReprojectView(ds, frames[size_t(i)], caster, params, planar, objectMap, /*decode=*/false);
        progress.Add();
      },
      [&](int64_t i) {
        ViewSamples& v = slots[size_t(i % inFlight)];
        stats.trainingPixels += v.pixels;
        stats.heldOutPixels += v.pixels;
        for (size_t k = 0; k < v.objectIds.size(); k += size_t(stride)) {
          const uint8_t* record = v.encoded.data() + k * kSampleBytes;
          records[size_t(v.objectIds[k])].insert(records[size_t(v.objectIds[k])].end(), record, record + kSampleBytes);
          ++counts[size_t(v.objectIds[k])];
        }
        v = ViewSamples();
      });
  progress.Done();
  for (int o = 0; o < nObjects; ++o) {
    if (counts[size_t(o)] == 0) continue;
    std::vector<UninitVector<uint8_t>> in;
    in.push_back(std::move(records[size_t(o)]));
    std::vector<EncodedBlock> blocks;
    // Partitioned as object nObjects + o, so that padding and shuffles draw other random streams
    // than the training blocks of o.
    PartitionEncoded(std::move(in), nObjects + o, params.partition, [&](EncodedBlock&& b) {
      b.info.objectId = o;
      b.info.validation = true;
      blocks.push_back(std::move(b));
    });
    writer.AddEncoded(blocks);
  }
}

}  // namespace

SamplesIndex Preprocess(const Dataset& ds, const Scene& proxyScene, const PreprocessParams& params,
                        const std::string& outFolder) {
  params.Validate();
  const std::vector<int> splitFrames = ds.Split(params.split);
  if (splitFrames.empty()) throw Error("{}: the {} split has no frames", ds.sourceFile, params.split);
  // Held-out training views (PreprocessParams::holdoutViews).
  std::vector<int> frames, heldOut;
  const int N = params.holdoutViews;
  for (size_t p = 0; p < splitFrames.size(); ++p)
    (N > 0 && int(p % size_t(N)) == N / 2 ? heldOut : frames).push_back(splitFrames[p]);
  if (frames.size() < 2) {
    frames = splitFrames;
    heldOut.clear();
  }
  if (proxyScene.objects.empty()) throw Error("{}: the proxy has no objects", proxyScene.sourcePath);
  const RayCaster caster(proxyScene);
  const std::vector<int> objectMap = MapObjects(ds, proxyScene);
  const int nObjects = int(proxyScene.objects.size());

  bool planar = ds.depthType == DepthType::Planar;
  std::string depthNote;
  if (params.depth == DepthSource::Dataset) {
    if (params.depthType == DepthTypeChoice::Planar) planar = true;
    if (params.depthType == DepthTypeChoice::Euclidean) planar = false;
    if (params.depthType == DepthTypeChoice::Auto) planar = DecidePlanar(ds, frames, depthNote);
  }

  // Memory plan. A sample costs sizeof(Sample) in memory plus partition overhead (index arrays,
  // padding copies); a view in flight costs its decoded images and its samples.
  int64_t maxPixels = 0, totalPixels = 0;
  for (int f : frames) {
    const int64_t px = int64_t(ds.frames[f].camera.width) * ds.frames[f].camera.height;
    maxPixels = std::max(maxPixels, px);
    totalPixels += px;
  }
  // A bucket being partitioned: its stored bytes, the tree's items and order, and the blocks
  // gathered from the stored bytes (padding included). Sized when the partition decoded every
  // sample (two 40-byte copies); kept, as a margin, because the plan shapes the output.
  const int64_t bytesPerSample = int64_t(sizeof(Sample)) * 2 + kSampleBytes + 16;
  // What the process holds before any work (code and the shared libraries it maps: ~10 MiB when
  // only PNG files were read, ~130 MiB once smoe's OpenImageIO module is loaded, for EXR depth
  // say; the proxy and Embree's BVH are built by now) counts towards peak RSS. The partition's
  // plan (bucket layout, leaf sizes, in memory or not) shapes the blocks, so it must not depend
  // on what this run happens to measure (the same input and --memory must give the same bytes):
  // it assumes planBase for that part, from the input alone: 48 MiB, 128 MiB more when a file
  // the frames read is not a .png (OpenImageIO reads it), and 256 bytes per proxy triangle
  // (mesh and Embree's BVH, ~100 bytes measured). The measured value (plus 32 MiB of allocator
  // slack) only sizes what does not change the output: the views in flight and when bucket
  // bytes are flushed. (A fixed allowance of 176 MiB instead left a PNG data set at --memory
  // 256M a plan of 80 MiB, for a peak RSS of 66 MiB.)
  const bool readsDepth = params.depth == DepthSource::Dataset;
  bool pngOnly = true;
  for (int f : frames) {
    const Frame& fr = ds.frames[size_t(f)];
    for (const std::string* path : {&fr.imagePath, &fr.maskPath, &fr.depthPath, &fr.objectIdPath}) {
      const bool read = path == &fr.imagePath || path == &fr.maskPath || readsDepth;
      if (read && !path->empty() && LowerExtension(*path) != ".png") pngOnly = false;
    }
  }
  const int64_t planBase = (int64_t(48) << 20) + (pngOnly ? 0 : int64_t(128) << 20) +
                           int64_t(proxyScene.TriangleCount()) * 256;
  const int64_t planBudget = std::max<int64_t>(params.memoryBytes - planBase, params.memoryBytes / 4);
  const int64_t startRss = ResidentBytes();
  const int64_t baseBytes = std::max<int64_t>(int64_t(48) << 20, startRss + (int64_t(32) << 20));
  const int64_t measuredBudget = std::max<int64_t>(params.memoryBytes - baseBytes, params.memoryBytes / 4);
  if (baseBytes + params.memoryBytes / 4 > params.memoryBytes)
    fmt::print(stderr,
               "preprocess: warning: --memory {} MiB leaves little beside the {} MiB the process holds before any work; "
               "the working set is held to {} MiB and peak RSS may exceed the bound\n",
               params.memoryBytes >> 20, startRss >> 20, measuredBudget >> 20);
  else if (baseBytes > planBase && planBudget < params.memoryBytes / 2)
    fmt::print(stderr,
               "preprocess: warning: the process holds {} MiB before any work, {} MiB more than the partition plan assumes; "
               "peak RSS may exceed --memory by up to that much\n",
               startRss >> 20, (baseBytes - planBase) >> 20);
  const int64_t budget = std::min(planBudget, measuredBudget);
  // Reprojection holds the views in flight (up to 5/8 of the budget) and the pending bucket
  // bytes (flushed past a quarter); partitioning, which comes after, holds a bucket (half).
  const int64_t planCapacity = std::max<int64_t>(params.partition.blockSamples, planBudget / 2 / bytesPerSample);
  const int64_t bucketCapacity = params.maxBucketSamples > 0 ? params.maxBucketSamples : planCapacity;
  const bool inMemory = !params.forceOutOfCore && totalPixels <= bucketCapacity;
  // Out of core, two buckets are partitioned at a time (ParallelOrdered below): each gets half.
  const int kBucketsInFlight = 2;
  const int64_t leafCapacity = params.maxBucketSamples > 0 ? params.maxBucketSamples
                                                           : std::max<int64_t>(params.partition.blockSamples, planCapacity / kBucketsInFlight);
  // A view in flight holds its decoded image (float RGB, plus the 8-bit decode buffer and the
  // inflated rows before unfiltering, and the file's compressed bytes: ~1.5 bytes a pixel),
  // the depth and ID maps when they are read, per pixel at most one stored sample and its grouped
  // copy, keys and order, object ID, and quantised miss colour.
  const bool useDepth = params.depth == DepthSource::Dataset;
  const int64_t bytesPerViewPixel = 12 + 3 + 3 + 2 + 1 + (useDepth ? 4 + 2 : 0) + 4 + 6 +
                                    2 * kSampleBytes + 8 + 4;
  const int batch = int(std::clamp<int64_t>(budget / 8 * 5 / std::max<int64_t>(1, maxPixels * bytesPerViewPixel), 1,
                                            std::max(1, 2 * MaxThreads())));

  MakeDirectories(outFolder);
  // A stale index would make an interrupted run look complete: remove it first.
  std::error_code ec;
  fs::remove(fs::path(outFolder) / "index.json", ec);

  // The buckets of BucketLayout: in memory held in their stored form and never flushed, out of
  // core spilled to disk. In memory they are capped at kMemoryBucketSamples, so that each tree
  // is built within the caches (a tree over a whole object of millions of samples took twice as
  // long per sample, its passes bound by memory bandwidth); a set that fits in one bucket per
  // object gives the same blocks either way. 256k: (a) of BENCHMARKS.md took 1.12-1.27 s with
  // 24.1 % padding, against 1.24-1.57 s and 25.3 % at 512k and 1.16-1.25 s but 28.7 % at 128k
  // (smaller buckets: fewer levels per tree, but more leaves cut short at bucket borders).
  constexpr int64_t kMemoryBucketSamples = int64_t(1) << 18;
  // The spill folder goes however this function ends: a run that throws (a corrupt view, a full
  // disk) must not leave gigabytes of spill behind. Declared before `buckets`, so its files are
  // closed first.
  struct RemoveOnExit {
    std::string path;
    ~RemoveOnExit() {
      std::error_code e;
      if (!path.empty()) fs::remove_all(path, e);
    }
  } spillFolder;
  Buckets buckets;
  buckets.folder = (fs::path(outFolder) / ".buckets").string();
  if (!inMemory) {
    spillFolder.path = buckets.folder;
    fs::remove_all(buckets.folder, ec);
    MakeDirectories(buckets.folder);
  }
  for (Bounds3f b : caster.objectBounds()) {
    const float pad = 0.01f * std::max(b.Diagonal(), 1e-6f);
    b.min.array() -= pad;
    b.max.array() += pad;
    buckets.grids.emplace_back().bounds = b;
  }
  if (params.estimateBuckets) {
    // Buckets of half a leaf's capacity: the estimate is a sample of the rays, and a bucket past
    // the capacity costs a split on disk. At most 16 bytes of hits per ray, a quarter of
    // --memory, and no more than 4 M rays.
    const int64_t capacity = inMemory ? std::min(leafCapacity, kMemoryBucketSamples) : leafCapacity;
    BucketLayout(ds, frames, caster, std::max<int64_t>(1, capacity / 2), params.partition.blockSamples,
                 std::clamp<int64_t>(params.memoryBytes / 64, int64_t(1) << 18, int64_t(1) << 22), buckets);
  } else {
    for (int o = 0; o < nObjects; ++o) {
      buckets.objectOfBucket.push_back(o);
      buckets.grids[size_t(o)].SetCells(1);
      buckets.grids[size_t(o)].bucketOfCell.assign(1, uint32_t(o));
    }
  }
  buckets.Init(int64_t(buckets.objectOfBucket.size()));

  SampleStats stats;
  stats.samplesPerObject.assign(size_t(nObjects), 0);
  // The background histogram is filled by the workers, one per slot (a slot serves one view at a
  // time), and summed at the end: integer counts, so the order views are added in does not matter.
  std::vector<MissHistogram> slotMiss(static_cast<size_t>(batch));
  Progress progress("preprocess: reproject", int64_t(frames.size()));
  // Views are reprojected in parallel, at most `batch` in flight, and appended in view order on
  // one thread while later views are being reprojected, so every run sees the samples in the
  // same order.
  // What a view in flight holds between its worker and the appending thread: its samples and
  // their count per object.
  std::vector<ViewSamples> slots(static_cast<size_t>(batch));
  std::vector<std::vector<int64_t>> slotObjects(static_cast<size_t>(batch), std::vector<int64_t>(size_t(nObjects)));
  ParallelOrdered(
      int64_t(frames.size()), batch,
      [&](int64_t i) {
        ViewSamples& v = slots[size_t(i % batch)];
        v = ReprojectView(ds, frames[size_t(i)], caster, params, planar, objectMap, /*decode=*/false);
        GroupForBuckets(buckets, v);
        slotMiss[size_t(i % batch)].AddCodes(v.missCodes);
        slotMiss[size_t(i % batch)].AddByteCounts(v.missBytes, MissCodeOfByte());
        v.missCodes = UninitVector<uint16_t>();
        std::vector<int64_t>& perObject = slotObjects[size_t(i % batch)];
        std::fill(perObject.begin(), perObject.end(), 0);
        ForEachRun(v.objectIds.data(), v.objectIds.size(),
                   [&](size_t s, size_t e) { perObject[size_t(v.objectIds[s])] += int64_t(e - s); });
        progress.Add();
      },
      [&](int64_t i) {
        ViewSamples& v = slots[size_t(i % batch)];
        stats.trainingPixels += v.pixels;
        stats.skippedMiss += v.skippedMiss;
        stats.skippedMasked += v.skippedMasked;
        stats.skippedInvalidDepth += v.skippedInvalidDepth;
        stats.skippedOutsideFov += v.skippedOutsideFov;
        for (int o = 0; o < nObjects; ++o) stats.samplesPerObject[size_t(o)] += slotObjects[size_t(i % batch)][size_t(o)];
        const auto buffer = std::make_shared<const UninitVector<uint8_t>>(std::move(v.encoded));
        for (size_t r = 0; r + 1 < v.runStarts.size(); ++r)
          buckets.AddRun(v.runKeys[r], buffer, buffer->data() + size_t(v.runStarts[r]) * kSampleBytes,
                         v.runStarts[r + 1] - v.runStarts[r]);
        v = ViewSamples();
        if (!inMemory && buckets.pendingBytes > budget / 4) buckets.Flush();
      });
  progress.Done();
  // Out of core, what is still pending stays in memory for the partition (Buckets::Read): at
  // most a quarter of the budget, beside the half the partition's buckets take.

  SamplesIndex index;
  index.objects = proxyScene.ObjectNames();
  MissHistogram miss;
  for (const MissHistogram& h : slotMiss) miss.Add(h);
  index.background = miss.Median();
  index.params = {{"depth", params.depth == DepthSource::Proxy ? "proxy" : "dataset"},
                  {"partition", params.partition.type == PartitionType::Octree ? "octree" : "median"},
                  {"space", params.partition.space == PartitionSpace::Space3D ? "3d" : "6d"},
                  {"block_samples", params.partition.blockSamples},
                  {"direction_scale", params.partition.directionScale},
                  {"seed", params.partition.seed},
                  {"memory", params.memoryBytes},
                  {"split", params.split},
                  {"out_of_core", !inMemory},
                  {"buckets", int64_t(buckets.objectOfBucket.size())},
                  {"buckets_split", 0}};
  if (params.depth == DepthSource::Dataset) index.params["depth_type"] = planar ? "planar" : "euclidean";
  if (!depthNote.empty()) index.params["depth_type_note"] = depthNote;
  for (int o = 0; o < nObjects; ++o) {
    const float area = MeshArea(proxyScene.objects[size_t(o)].mesh);
    stats.directionsPerArea.push_back(area > 0 ? double(stats.samplesPerObject[size_t(o)]) / area : 0.0);
  }
  index.stats = stats;

  // Partition: the buckets (out of core, first split on disk into leaves of at most
  // leafCapacity samples) are partitioned two at a time in their stored form, and their blocks
  // appended in bucket order, so the result does not depend on the thread count.
  struct Leaf {
    int object = 0;
    int64_t count = 0;
    int64_t key = -1;            // out of core: the bucket whose samples are in the spill file,
    std::string path;            // or the leaf's own file (a bucket split on disk)
    std::vector<Buckets::Run> runs;  // in memory: its stored samples
  };
  std::vector<Leaf> leaves;
  if (inMemory) {
    for (int64_t key = 0; key < buckets.KeyCount(); ++key) {
      if (buckets.counts[size_t(key)] == 0) continue;
      Leaf leaf;
      leaf.object = buckets.objectOfBucket[size_t(key)];
      leaf.count = buckets.counts[size_t(key)];
      leaf.runs = std::move(buckets.pending[size_t(key)]);
      leaves.push_back(std::move(leaf));
    }
    buckets.pending.clear();
  } else {
    // Buckets in key order (object-major). The layout comes from an estimate, so a bucket can
    // still exceed the capacity: it is then split into octants on disk, recursively.
    buckets.CloseSpill();
    for (int64_t key = 0; key < buckets.KeyCount(); ++key) {
      const int64_t count = buckets.counts[size_t(key)];
      if (count == 0) continue;
      const int object = buckets.objectOfBucket[size_t(key)];
      if (count <= leafCapacity) {
        Leaf leaf;
        leaf.object = object;
        leaf.count = count;
        leaf.key = key;
        leaves.push_back(std::move(leaf));
        continue;
      }
      // Too large: copied into a file of its own and split there.
      index.params["buckets_split"] = index.params["buckets_split"].get<int64_t>() + 1;
      buckets.CopyToFile(key, buckets.Path(key));
      SplitBucketFile(buckets.Path(key), count, leafCapacity, 0, [&](const std::string& path, int64_t n) {
        Leaf leaf;
        leaf.object = object;
        leaf.count = n;
        leaf.path = path;
        leaves.push_back(std::move(leaf));
      });
    }
  }
  SamplesWriter writer(outFolder);
  Progress partitionProgress("preprocess: partition", std::accumulate(stats.samplesPerObject.begin(), stats.samplesPerObject.end(), int64_t(0)));
  std::vector<std::vector<EncodedBlock>> encoded(kBucketsInFlight);
  ParallelOrdered(
      int64_t(leaves.size()), kBucketsInFlight,
      [&](int64_t i) {
        Leaf& leaf = leaves[size_t(i)];
        std::vector<UninitVector<uint8_t>> records;
        if (leaf.key >= 0) records = buckets.Read(leaf.key);
        else if (!leaf.path.empty()) records = ReadBucket(leaf.path, leaf.count);
        else records.push_back(Buckets::Concatenate(std::move(leaf.runs)));
        if (!leaf.path.empty()) fs::remove(leaf.path, ec);
        if (leaf.key >= 0) buckets.Discard(leaf.key);
        std::vector<EncodedBlock>& out = encoded[size_t(i % kBucketsInFlight)];
        PartitionEncoded(std::move(records), leaf.object, params.partition,
                         [&](EncodedBlock&& block) { out.push_back(std::move(block)); });
      },
      [&](int64_t i) {
        writer.AddEncoded(encoded[size_t(i % kBucketsInFlight)]);
        encoded[size_t(i % kBucketsInFlight)].clear();
        partitionProgress.Add(leaves[size_t(i)].count);
      });
  partitionProgress.Done();
  if (!heldOut.empty()) {
    for (int f : heldOut) index.validationViews.push_back(ds.frames[size_t(f)].filePath);
    AppendValidationBlocks(ds, heldOut, caster, params, planar, objectMap, nObjects, writer, index.stats);
  }
  index.params["holdout_views"] = heldOut.empty() ? 0 : N;
  // The index as written (parsing the file back took 25 ms for 169 views, 3019 blocks).
  return writer.Finish(std::move(index));
}

}  // namespace smoe
