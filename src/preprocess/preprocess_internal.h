#pragma once
// The parts of the preprocessor that preprocess.cpp (the driver, Preprocess) puts together: the
// background histogram (background.cpp), the depth convention and object map of the
// reprojection (reproject.cpp, beside ReprojectView), the spatial buckets with their spill file
// (buckets.cpp) and their layout (bucket_layout.cpp, beside CutIntoBuckets). Not installed:
// only src/preprocess/ includes it.
#include <algorithm>
#include <array>
#include <cstdint>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "smoe/core/buffer.h"
#include "smoe/io/dataset.h"
#include "smoe/preprocess/preprocess.h"
#include "smoe/io/samples.h"
#include "smoe/scene/raycast.h"
#include "smoe/scene/scene.h"

namespace smoe::preprocess_detail {

// ---- background.cpp ----

// Background estimate: a miss colour channel quantised to 16 bits (the histogram's bins). lround
// of the clamped value without the libm call: the float product is exact in double, so adding
// 0.5 there and truncating rounds half up exactly as lround does for values >= 0. NaN (an EXR can
// hold one) counts as 0.
inline uint16_t MissCode(float c) { return uint16_t(double((c > 0 ? std::min(c, 1.f) : 0.f) * 65535.f) + 0.5); }

// MissCode of every byte of an 8-bit image (as ReadImage gives it: ByteToFloat).
const std::array<uint16_t, 256>& MissCodeOfByte();

// Background estimate: exact median of the 16-bit quantised miss colours per channel, kept as
// histograms so memory does not grow with the number of missed pixels.
struct MissHistogram {
  // 64-bit counts: a large data set's background (one colour, say black) can put more than 2^32
  // missed pixels into one bin.
  std::vector<uint64_t> bins = std::vector<uint64_t>(3 * 65536, 0);
  int64_t count = 0;
  // MissCode (r, g, b) triples, as the reprojection workers quantise them.
  void AddCodes(const UninitVector<uint16_t>& codes);
  // Per-channel byte counts of an 8-bit view's misses (ViewSamples::missBytes), each byte v
  // counting as code codeOfByte[v].
  void AddByteCounts(const std::vector<uint64_t>& counts, const std::array<uint16_t, 256>& codeOfByte);
  void Add(const MissHistogram& o);
  Vec3f Median() const;
};

// ---- reproject.cpp ----

// --depth-type auto: the convention under which reprojections between the closest view pairs agree.
bool DecidePlanar(const Dataset& ds, const std::vector<int>& frames, std::string& note);

// Maps data-set object IDs (index into dataset.objects) to proxy object indices by path.
std::vector<int> MapObjects(const Dataset& ds, const Scene& proxy);

// ---- buckets.cpp ----

// Spatial buckets. Each object has a regular grid of cells over its proxy bounds (slightly
// padded, since noisy depth can land off the proxy), and every cell belongs to one bucket
// (bucketOfCell, see BucketLayout). In memory the buckets' samples stay in `pending`; out of core
// flushed samples go to one spill file, appended in large sequential writes (a flush writes every
// bucket's pending samples one after another), and each bucket keeps the list of its segments
// there, in view order. (A file per bucket, opened and appended at every flush, took 1.9 s of
// flushing for 676 views of 512x512 and ~900 buckets.)
struct Buckets {
  struct Grid {
    Bounds3f bounds;
    int cells = 1;                       // per axis
    Vec3f scale = Vec3f::Zero();         // cells / extent, per axis
    std::vector<uint32_t> bucketOfCell;  // cells^3, x fastest
    // cells / extent per axis for a grid of `cells` over b (a flat axis counts as 1e-30 wide).
    static Vec3f CellScale(const Bounds3f& b, int cells) { return float(cells) * b.Extent().cwiseMax(1e-30f).cwiseInverse(); }
    void SetCells(int n) {
      cells = n;
      scale = CellScale(bounds, n);
    }
  };
  std::string folder;
  std::vector<Grid> grids;               // per object
  std::vector<int> objectOfBucket;       // bucket key -> object
  // Per bucket key: its samples not yet flushed, as runs in the views' own buffers (a view's
  // samples are grouped by bucket where it was reprojected, GroupForBuckets), which stay alive
  // until their last run is flushed or partitioned: appending a view copies nothing. (A copy of
  // every sample into per-bucket chunks, on the one appending thread, was one pass too many.)
  struct Run {
    std::shared_ptr<const UninitVector<uint8_t>> buffer;
    const uint8_t* bytes = nullptr;
    int64_t count = 0;
  };
  std::vector<std::vector<Run>> pending;
  std::vector<int64_t> counts;           // bucket key -> samples
  std::vector<int64_t> dirty;            // keys with pending samples, in the order they came
  int64_t pendingBytes = 0;
  struct Segment {
    int64_t offset = 0, bytes = 0;
  };
  std::vector<std::vector<Segment>> segments;  // bucket key -> its flushed bytes in the spill file
  std::ofstream spill;
  int64_t spillBytes = 0;

  void Init(int64_t keys) {
    pending.assign(size_t(keys), {});
    counts.assign(size_t(keys), 0);
    segments.assign(size_t(keys), {});
  }
  std::string SpillPath() const { return fmt::format("{}/spill.bin", folder); }
  int64_t KeyCount() const { return int64_t(counts.size()); }
  // The cell of p in a grid of `cells` per axis from `min`, `scale` = cells / extent (clamped:
  // samples off the bounds go to the border cells; compared before the conversion to int, so an
  // infinite or NaN coordinate (an object without triangles has empty bounds) goes to cell 0
  // rather than overflowing).
  static int64_t Cell(const Vec3f& min, const Vec3f& scale, int cells, const Vec3f& p) {
    int64_t cell = 0;
    for (int k = 2; k >= 0; --k) {
      const float t = (p[k] - min[k]) * scale[k];
      const int c = t > 0 ? (t < float(cells) ? int(t) : cells - 1) : 0;
      cell = cell * cells + c;
    }
    return cell;
  }
  int64_t Key(int object, const Vec3f& p) const {
    const Grid& g = grids[size_t(object)];
    return g.bucketOfCell[size_t(Cell(g.bounds.min, g.scale, g.cells, p))];
  }
  std::string Path(int64_t key) const { return fmt::format("{}/bucket-{}.bin", folder, key); }
  // Appends `count` encoded samples of one bucket (a run of a view's samples sorted by key, in
  // `buffer`).
  void AddRun(int64_t key, const std::shared_ptr<const UninitVector<uint8_t>>& buffer, const uint8_t* bytes,
              int64_t count) {
    std::vector<Run>& runs = pending[size_t(key)];
    if (runs.empty()) dirty.push_back(key);
    runs.push_back({buffer, bytes, count});
    pendingBytes += count * kSampleBytes;
    counts[size_t(key)] += count;
  }
  // Copies runs to dest, one after another, and releases them; returns the end.
  static uint8_t* MoveRuns(std::vector<Run>& runs, uint8_t* dest) {
    for (const Run& r : runs) {
      std::memcpy(dest, r.bytes, size_t(r.count) * kSampleBytes);
      dest += r.count * kSampleBytes;
    }
    std::vector<Run>().swap(runs);
    return dest;
  }
  // A bucket's pending runs, as one chunk (and released).
  static UninitVector<uint8_t> Concatenate(std::vector<Run>&& runs) {
    int64_t n = 0;
    for (const Run& r : runs) n += r.count;
    UninitVector<uint8_t> all(size_t(n) * kSampleBytes);
    MoveRuns(runs, all.data());
    return all;
  }
  void Flush();
  // After the last flush: the spill file is complete and only read from now on.
  void CloseSpill();
  // Reads a bucket's segments from the spill file in view order, each into dest(segment bytes)
  // (at most the bucket's own size in all).
  // `pendingBytes`: the bucket's bytes still pending, not in the file.
  template <typename Dest>
  void ReadSegments(int64_t key, const Dest& dest, int64_t pendingBytes) const;
  // A bucket's samples, as one chunk: its flushed segments, then the runs still pending (after
  // the last view nothing is flushed: what is pending goes to the partition without a round trip
  // through the spill file), which are released.
  std::vector<UninitVector<uint8_t>> Read(int64_t key);
  int64_t PendingBytesOf(int64_t key) const {
    int64_t n = 0;
    for (const Run& r : pending[size_t(key)]) n += r.count * kSampleBytes;
    return n;
  }
  // A bucket's samples (flushed, then pending) copied into a file of its own, one segment at a time (bounded
  // memory), for a bucket too large to be read whole.
  void CopyToFile(int64_t key, const std::string& path);
  // Drops a bucket's segments once read: the kernel then need not write them back. Without it,
  // the spill file and the output together (2.7 GB for 676 views of 512x512) passed the point
  // where Linux throttles writers to the disk's speed.
  void Discard(int64_t key) const;
};

// Calls f(begin, end) for every run [begin, end) of equal values of v[0, n), in order. A view's
// hits come in long runs of one bucket and one object: counting a run at once avoids one
// increment per sample of the same counter, each waiting on the previous one.
template <typename T, typename F>
void ForEachRun(const T* v, size_t n, const F& f) {
  for (size_t s = 0, e; s < n; s = e) {
    for (e = s + 1; e < n && v[e] == v[s];) ++e;
    f(s, e);
  }
}

// Out of core: a view's samples in their stored form, grouped by bucket (stable, so every
// bucket receives its samples in view and pixel order, as when they were appended one by one),
// computed in the worker that reprojected the view: a counting sort over the bucket keys.
void GroupForBuckets(const Buckets& buckets, ViewSamples& v);

// A bucket file's stored samples, as one chunk.
std::vector<UninitVector<uint8_t>> ReadBucket(const std::string& path, int64_t count);

// Splits a bucket file into octants (at the midpoint of its samples' bounds, written to child
// files in file order) while it holds more than `capacity` samples, recursively, and hands the
// leaf files to onLeaf(path, count) in depth-first octant order. Splitting moves the stored
// records as they are: only their positions are read.
void SplitBucketFile(const std::string& path, int64_t count, int64_t capacity, int depth,
                     const std::function<void(const std::string&, int64_t)>& onLeaf);

// ---- bucket_layout.cpp ----

// The bucket layout (Buckets::grids) from a sparse first pass of rays over the views, cut into
// buckets of at most `target` estimated samples that make full blocks (the method is at the
// definition). Counts are integers: the layout does not depend on the thread count.
void BucketLayout(const Dataset& ds, const std::vector<int>& frames, const RayCaster& caster, int64_t target,
                  int64_t blockSamples, int64_t maxRays, Buckets& buckets);

}  // namespace smoe::preprocess_detail
