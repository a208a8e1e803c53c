// Preprocessing (PIPELINE.md "Stages", preprocess): every training pixel becomes a 9-D sample
// (position on the proxy, unit direction towards the camera, display-sRGB colour) of the proxy
// object it lands on; samples are partitioned per object into balanced blocks (partition.cpp)
// and written as a SAMPLES folder (samples.cpp).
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

namespace smoe {
namespace fs = std::filesystem;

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

// Background estimate: a miss colour channel quantised to 16 bits (the histogram's bins). lround
// of the clamped value without the libm call: the float product is exact in double, so adding
// 0.5 there and truncating rounds half up exactly as lround does for values >= 0. NaN (an EXR can
// hold one) counts as 0.
uint16_t MissCode(float c) { return uint16_t(double((c > 0 ? std::min(c, 1.f) : 0.f) * 65535.f) + 0.5); }

// MissCode of every byte of an 8-bit image (as ReadImage gives it: ByteToFloat).
const std::array<uint16_t, 256>& MissCodeOfByte() {
  static const std::array<uint16_t, 256> table = [] {
    std::array<uint16_t, 256> t;
    for (int v = 0; v < 256; ++v) t[size_t(v)] = MissCode(ByteToFloat()[size_t(v)]);
    return t;
  }();
  return table;
}

// Background estimate: exact median of the 16-bit quantised miss colours per channel, kept as
// histograms so memory does not grow with the number of missed pixels.
struct MissHistogram {
  // 64-bit counts: a large data set's background (one colour, say black) can put more than 2^32
  // missed pixels into one bin.
  std::vector<uint64_t> bins = std::vector<uint64_t>(3 * 65536, 0);
  int64_t count = 0;
  // MissCode (r, g, b) triples, as the reprojection workers quantise them.
  void AddCodes(const UninitVector<uint16_t>& codes) {
    // One pass over the (r, g, b) triples; per channel, a run of one code (a plain background)
    // is added once: one increment per pixel of the same bin would wait on the previous one.
    const size_t n = codes.size() / 3 * 3;
    if (n == 0) return;
    uint16_t code[3] = {codes[0], codes[1], codes[2]};
    uint64_t run[3] = {0, 0, 0};
    for (size_t i = 0; i < n; i += 3)
      for (size_t c = 0; c < 3; ++c) {
        if (codes[i + c] != code[c]) {
          bins[c * 65536 + code[c]] += run[c];
          code[c] = codes[i + c];
          run[c] = 0;
        }
        ++run[c];
      }
    for (size_t c = 0; c < 3; ++c) bins[c * 65536 + code[c]] += run[c];
    count += int64_t(n / 3);
  }
  // Per-channel byte counts of an 8-bit view's misses (ViewSamples::missBytes), each byte v
  // counting as code codeOfByte[v].
  void AddByteCounts(const std::vector<uint64_t>& counts, const std::array<uint16_t, 256>& codeOfByte) {
    if (counts.size() != 3 * 256) return;
    uint64_t pixels = 0;
    for (size_t c = 0; c < 3; ++c)
      for (size_t v = 0; v < 256; ++v) {
        bins[c * 65536 + codeOfByte[v]] += counts[c * 256 + v];
        if (c == 0) pixels += counts[v];
      }
    count += int64_t(pixels);
  }
  void Add(const MissHistogram& o) {
    for (size_t i = 0; i < bins.size(); ++i) bins[i] += o.bins[i];
    count += o.count;
  }
  Vec3f Median() const {
    Vec3f m = Vec3f::Zero();
    if (count == 0) return m;
    for (int k = 0; k < 3; ++k) {
      int64_t acc = 0;
      for (int v = 0; v < 65536; ++v) {
        acc += int64_t(bins[size_t(k) * 65536 + v]);
        if (2 * acc >= count) { m[k] = float(v) / 65535.f; break; }
      }
    }
    return m;
  }
};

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

// The surface normal at pixel (x, y) of a depth map (--depth dataset, where no proxy hit gives
// one): the cross product of central differences of the unprojected neighbours (one-sided where a
// neighbour has no depth), turned towards the camera; toCamera when the neighbours give none.
Vec3f DepthNormal(const Camera& cam, const std::vector<float>& depth, int x, int y, bool planar, const Vec3f& toCamera) {
  const auto at = [&](int u, int v) -> std::optional<Vec3d> {
    if (u < 0 || v < 0 || u >= cam.width || v >= cam.height) return std::nullopt;
    const float d = depth[size_t(v) * size_t(cam.width) + size_t(u)];
    if (!ValidDepth(d)) return std::nullopt;
    const Vec2d px(u + 0.5, v + 0.5);
    const auto ray = GenerateRay(cam, px);
    if (!ray) return std::nullopt;
    return ray->origin + DepthToDistance(cam, px, d, planar) * ray->direction;
  };
  const auto centre = at(x, y);
  const auto diff = [&](int dx, int dy) -> std::optional<Vec3d> {
    const auto a = at(x + dx, y + dy), b = at(x - dx, y - dy);
    if (a && b) return *a - *b;
    if (a && centre) return *a - *centre;
    if (b && centre) return *centre - *b;
    return std::nullopt;
  };
  const auto du = diff(1, 0), dv = diff(0, 1);
  if (!du || !dv) return toCamera;
  Vec3f n = du->cross(*dv).cast<float>();
  if (!(n.squaredNorm() > 0.f) || !n.allFinite()) return toCamera;
  n.normalize();
  return n.dot(toCamera) < 0.f ? Vec3f(-n) : n;
}

// Reprojection agreement of one depth convention between two overlapping views: median relative
// error between the depth predicted in view j from view i's unprojected pixels and view j's own.
double ReprojectionError(const Dataset& ds, int fi, int fj, const FrameImages& a, const FrameImages& b,
                         bool planar, int64_t& used) {
  const Camera& ci = ds.frames[fi].camera;
  const Camera& cj = ds.frames[fj].camera;
  const Mat3d rj = cj.worldFromCamera.topLeftCorner<3, 3>();
  std::vector<double> errs;
  const int step = std::max(1, std::min(a.width, a.height) / 64);
  for (int y = 0; y < a.height; y += step)
    for (int x = 0; x < a.width; x += step) {
      const float d = a.depthMeters[size_t(y) * a.width + x];
      if (!ValidDepth(d)) continue;
      const Vec2d px(x + 0.5, y + 0.5);
      const auto ray = GenerateRay(ci, px);
      if (!ray) continue;
      const Vec3d p = ray->origin + DepthToDistance(ci, px, d, planar) * ray->direction;
      const auto q = Project(cj, p);
      if (!q || q->x() < 0 || q->y() < 0 || q->x() >= cj.width || q->y() >= cj.height) continue;
      const int qx = int(q->x()), qy = int(q->y());
      const float stored = b.depthMeters[size_t(qy) * b.width + qx];
      if (!ValidDepth(stored)) continue;
      const Vec3d local = rj.transpose() * (p - cj.Center());
      const double predicted = planar ? -local.z() : local.norm();
      errs.push_back(std::abs(predicted - stored) / stored);
    }
  used += int64_t(errs.size());
  if (errs.empty()) return std::numeric_limits<double>::infinity();
  std::nth_element(errs.begin(), errs.begin() + errs.size() / 2, errs.end());
  return errs[errs.size() / 2];
}

// --depth-type auto: the convention under which reprojections between the closest view pairs agree.
bool DecidePlanar(const Dataset& ds, const std::vector<int>& frames, std::string& note) {
  std::vector<std::pair<int, int>> pairs;
  for (size_t i = 0; i < frames.size() && pairs.size() < 6; i += std::max<size_t>(1, frames.size() / 6)) {
    int best = -1;
    double bestD = 1e300;
    for (size_t j = 0; j < frames.size(); ++j) {
      if (j == i) continue;
      const double dist = (ds.frames[frames[i]].camera.Center() - ds.frames[frames[j]].camera.Center()).norm();
      if (dist < bestD) { bestD = dist; best = int(j); }
    }
    if (best >= 0) pairs.push_back({frames[i], frames[best]});
  }
  double errPlanar = 0, errEuclid = 0;
  int64_t usedP = 0, usedE = 0;
  int nPairs = 0;
  for (auto [i, j] : pairs) {
    const FrameImages a = LoadFrame(ds, i, true, false, false, false), b = LoadFrame(ds, j, true, false, false, false);
    if (a.depthMeters.empty() || b.depthMeters.empty()) continue;
    const double ep = ReprojectionError(ds, i, j, a, b, true, usedP);
    const double ee = ReprojectionError(ds, i, j, a, b, false, usedE);
    if (!std::isfinite(ep) || !std::isfinite(ee)) continue;
    errPlanar += ep;
    errEuclid += ee;
    ++nPairs;
  }
  const bool declared = ds.depthType == DepthType::Planar;
  if (nPairs == 0) {
    note = fmt::format("depth type: auto found no overlapping views with depth; using the declared {}",
                       declared ? "planar" : "euclidean");
    return declared;
  }
  const bool planar = errPlanar <= errEuclid;
  note = fmt::format("depth type: auto chose {} (median relative reprojection error {:.2e} planar vs {:.2e} "
                     "euclidean over {} view pairs)",
                     planar ? "planar" : "euclidean", errPlanar / nPairs, errEuclid / nPairs, nPairs);
  return planar;
}

// Maps data-set object IDs (index into dataset.objects) to proxy object indices by path.
std::vector<int> MapObjects(const Dataset& ds, const Scene& proxy) {
  std::vector<int> map(ds.objects.size(), -1);
  for (size_t i = 0; i < ds.objects.size(); ++i) {
    map[i] = proxy.FindObject(ds.objects[i]);
    if (map[i] < 0) Warn("data-set object '{}' is not in the proxy; its pixels use the nearest proxy object", ds.objects[i]);
  }
  return map;
}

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
  void Flush() {
    if (!spill.is_open()) {
      spill.open(SpillPath(), std::ios::binary | std::ios::trunc);
      if (!spill) throw Error("cannot create the bucket spill file '{}'", SpillPath());
    }
    for (int64_t key : dirty) {
      std::vector<Run>& runs = pending[size_t(key)];
      Segment seg{spillBytes, 0};
      for (const Run& r : runs) {
        spill.write(reinterpret_cast<const char*>(r.bytes), std::streamsize(r.count * kSampleBytes));
        seg.bytes += r.count * kSampleBytes;
      }
      spillBytes += seg.bytes;
      segments[size_t(key)].push_back(seg);
      std::vector<Run>().swap(runs);
    }
    spill.flush();
    if (!spill) throw Error("cannot write the bucket spill file '{}' (disk full?)", SpillPath());
    dirty.clear();
    pendingBytes = 0;
  }
  // After the last flush: the spill file is complete and only read from now on.
  void CloseSpill() {
    if (!spill.is_open()) return;
    spill.close();
    if (!spill) throw Error("cannot write the bucket spill file '{}' (disk full?)", SpillPath());
  }
  // Reads a bucket's segments from the spill file in view order, each into dest(segment bytes)
  // (at most the bucket's own size in all).
  // `pendingBytes`: the bucket's bytes still pending, not in the file.
  template <typename Dest>
  void ReadSegments(int64_t key, const Dest& dest, int64_t pendingBytes) const {
    const int64_t flushed = counts[size_t(key)] * kSampleBytes - pendingBytes;
    std::ifstream in;
    if (!segments[size_t(key)].empty()) in.open(SpillPath(), std::ios::binary);
    int64_t at = 0;
    for (const Segment& seg : segments[size_t(key)]) {
      if (at + seg.bytes > flushed) break;
      in.seekg(seg.offset);
      in.read(reinterpret_cast<char*>(dest(seg.bytes)), std::streamsize(seg.bytes));
      if (!in) break;
      at += seg.bytes;
    }
    if ((!segments[size_t(key)].empty() && !in) || at != flushed)
      throw Error("bucket spill file '{}' is shorter than the {} samples written to bucket {}", SpillPath(),
                  counts[size_t(key)], key);
  }
  // A bucket's samples, as one chunk: its flushed segments, then the runs still pending (after
  // the last view nothing is flushed: what is pending goes to the partition without a round trip
  // through the spill file), which are released.
  std::vector<UninitVector<uint8_t>> Read(int64_t key) {
    // emplace_back, not the (1, chunk) constructor: that copies a temporary chunk, which cost a
    // memcpy of every sample and twice the bucket's memory for a moment.
    std::vector<UninitVector<uint8_t>> bytes;
    bytes.emplace_back(size_t(counts[size_t(key)]) * kSampleBytes);
    uint8_t* next = bytes[0].data();
    ReadSegments(key, [&](int64_t n) { return std::exchange(next, next + n); }, PendingBytesOf(key));
    MoveRuns(pending[size_t(key)], next);
    return bytes;
  }
  int64_t PendingBytesOf(int64_t key) const {
    int64_t n = 0;
    for (const Run& r : pending[size_t(key)]) n += r.count * kSampleBytes;
    return n;
  }
  // A bucket's samples (flushed, then pending) copied into a file of its own, one segment at a time (bounded
  // memory), for a bucket too large to be read whole.
  void CopyToFile(int64_t key, const std::string& path) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    std::vector<uint8_t> seg;
    ReadSegments(key, [&](int64_t n) {
      if (!seg.empty()) out.write(reinterpret_cast<const char*>(seg.data()), std::streamsize(seg.size()));
      seg.resize(size_t(n));
      return seg.data();
    }, PendingBytesOf(key));
    out.write(reinterpret_cast<const char*>(seg.data()), std::streamsize(seg.size()));
    for (const Run& r : pending[size_t(key)])
      out.write(reinterpret_cast<const char*>(r.bytes), std::streamsize(r.count * kSampleBytes));
    std::vector<Run>().swap(pending[size_t(key)]);
    out.close();
    if (!out) throw Error("cannot write bucket file '{}' (disk full?)", path);
  }
  // Drops a bucket's segments once read: the kernel then need not write them back. Without it,
  // the spill file and the output together (2.7 GB for 676 views of 512x512) passed the point
  // where Linux throttles writers to the disk's speed.
  void Discard(int64_t key) const {
    std::vector<std::pair<int64_t, int64_t>> ranges;
    for (const Segment& seg : segments[size_t(key)]) ranges.push_back({seg.offset, seg.bytes});
    DiscardFileRanges(SpillPath(), ranges);
  }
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
void GroupForBuckets(const Buckets& buckets, ViewSamples& v) {
  const size_t n = v.objectIds.size();
  std::vector<uint32_t> keys(n);
  for (size_t s = 0; s < n; ++s)
    keys[s] = uint32_t(buckets.Key(v.objectIds[s], EncodedPosition(v.encoded.data() + s * kSampleBytes)));
  // Neighbouring pixels mostly land in one bucket: keys are counted and moved a run at a time.
  std::vector<int64_t> next(size_t(buckets.KeyCount()) + 1, 0);
  ForEachRun(keys.data(), n, [&](size_t s, size_t e) { next[size_t(keys[s]) + 1] += int64_t(e - s); });
  v.runKeys.clear();
  v.runStarts.assign(1, 0);
  for (size_t k = 0; k + 1 < next.size(); ++k) {
    if (next[k + 1] == 0) continue;
    v.runKeys.push_back(int64_t(k));
    v.runStarts.push_back(v.runStarts.back() + next[k + 1]);
  }
  for (size_t k = 1; k < next.size(); ++k) next[k] += next[k - 1];
  UninitVector<uint8_t> grouped(n * kSampleBytes);
  ForEachRun(keys.data(), n, [&](size_t s, size_t e) {
    std::memcpy(grouped.data() + size_t(next[keys[s]]) * kSampleBytes, v.encoded.data() + s * kSampleBytes,
                (e - s) * kSampleBytes);
    next[keys[s]] += int64_t(e - s);
  });
  v.encoded = std::move(grouped);
}

// The bucket layout (Buckets::grids), from an estimate of where the samples will land. A sparse
// first pass casts the rays of every stride-th pixel of every stride-th row of every view
// against the proxy (no image is read; with --depth dataset the proxy stands in for the depth
// maps) and counts the hits per cell of each object's grid, a hit standing for stride^2
// samples. An object whose estimate is within `target` is one bucket. Otherwise its grid has 2^D
// cells per axis, D from its estimated samples (surfaces fill ~4^D of the 8^D cells, so
// D ~ log4(samples / target) + 3 gives ~64 cells to a bucket, at most 6), and the cells, in
// octree (Morton) order, are cut into runs of at most `target` estimated samples by dynamic
// programming over the non-empty cells, minimising the padding of the blocks the runs will
// make (BucketPaddingCost): a bucket of 0.92 x 2^L blocks pads 8 %, one of 1.05 x 2^L almost
// 50 %. Runs of the octree order are unions of octree cells, so buckets stay compact. Buckets
// within `target` seldom overflow (which would cost a split on disk, SplitBucketFile). Counts
// are integers, so the layout does not depend on the thread count.
void BucketLayout(const Dataset& ds, const std::vector<int>& frames, const RayCaster& caster, int64_t target,
                  int64_t blockSamples, int64_t maxRays, Buckets& buckets) {
  constexpr int kFineLevels = 6, kFine = 1 << kFineLevels;  // counting grid: 64 cells per axis
  const size_t nObjects = buckets.grids.size();
  // The counting grid of each object, from its padded bounds.
  std::vector<Vec3f> fineScale(nObjects);
  for (size_t o = 0; o < nObjects; ++o)
    fineScale[o] = Buckets::Grid::CellScale(buckets.grids[o].bounds, kFine);
  int64_t totalPixels = 0;
  for (int f : frames) totalPixels += int64_t(ds.frames[size_t(f)].camera.width) * ds.frames[size_t(f)].camera.height;
  // At most maxRays rays whatever the data set's size (a hit is kept as 8 bytes, twice).
  const int stride = std::max(8, int(std::ceil(std::sqrt(double(totalPixels) / double(maxRays)))));
  // Per view, the (object, fine cell) of every hit, as object * 64^3 + cell.
  std::vector<std::vector<int64_t>> hits(frames.size());
  ParallelFor(int64_t(frames.size()), 1, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const Camera& cam = ds.frames[size_t(frames[size_t(i)])].camera;
      const size_t W = size_t(cam.width);
      std::vector<Vec3d> row(W), dirs;
      const std::unique_ptr<bool[]> inside(new bool[W]);
      std::vector<float> distance(W);
      std::vector<int> object(W);
      const Vec3d origin = cam.Center();
      for (int y = stride / 2; y < cam.height; y += stride) {
        GenerateRowDirections(cam, y, 0, cam.width, row.data(), inside.get());
        dirs.clear();
        for (size_t x = size_t(stride / 2); x < W; x += size_t(stride))
          if (inside[x]) dirs.push_back(row[x]);
        caster.IntersectFromOrigin(origin, dirs.data(), dirs.size(), distance.data(), object.data());
        for (size_t r = 0; r < dirs.size(); ++r) {
          if (object[r] < 0) continue;
          const Vec3f p = (origin + double(distance[r]) * dirs[r]).cast<float>();
          const size_t o = size_t(object[r]);
          hits[size_t(i)].push_back(int64_t(o) * kFine * kFine * kFine +
                                    Buckets::Cell(buckets.grids[o].bounds.min, fineScale[o], kFine, p));
        }
      }
    }
  });
  std::vector<int64_t> all;
  for (std::vector<int64_t>& h : hits) {
    all.insert(all.end(), h.begin(), h.end());
    std::vector<int64_t>().swap(h);
  }
  std::sort(all.begin(), all.end());
  const int64_t weight = int64_t(stride) * stride;
  uint32_t nextBucket = 0;
  size_t at = 0;
  for (size_t o = 0; o < nObjects; ++o) {
    // This object's hits (a run of the sorted keys).
    const size_t first = at;
    while (at < all.size() && all[at] / (int64_t(kFine) * kFine * kFine) == int64_t(o)) ++at;
    const int64_t estimate = int64_t(at - first) * weight;
    Buckets::Grid& g = buckets.grids[o];
    if (estimate <= target) {
      g.SetCells(1);
      g.bucketOfCell.assign(1, nextBucket++);
      continue;
    }
    int levels = 0;
    while (levels < kFineLevels && (int64_t(1) << (2 * levels)) * target < estimate) ++levels;
    levels = std::min(kFineLevels, levels + 3);
    g.SetCells(1 << levels);
    const size_t nCells = size_t(g.cells) * g.cells * g.cells;
    std::vector<int64_t> count(nCells, 0);
    const int shift = kFineLevels - levels;
    for (size_t h = first; h < at; ++h) {
      const int64_t fine = all[h] % (int64_t(kFine) * kFine * kFine);
      const int64_t fx = fine % kFine, fy = (fine / kFine) % kFine, fz = fine / (int64_t(kFine) * kFine);
      count[size_t((((fz >> shift) * g.cells) + (fy >> shift)) * g.cells + (fx >> shift))] += weight;
    }
    // cellAt[m]: the cell of Morton code m (bit 3l + k of m is bit l of coordinate k).
    std::vector<uint32_t> cellAt(nCells);
    for (size_t m = 0; m < nCells; ++m) {
      int64_t c[3] = {0, 0, 0};
      for (int l = 0; l < levels; ++l)
        for (int k = 0; k < 3; ++k) c[k] |= int64_t((m >> (3 * l + k)) & 1) << l;
      cellAt[m] = uint32_t((c[2] * g.cells + c[1]) * g.cells + c[0]);
    }
    std::vector<size_t> full;          // Morton codes of the non-empty cells
    std::vector<int64_t> estimates;    // and their estimated samples
    for (size_t m = 0; m < nCells; ++m)
      if (count[cellAt[m]] > 0) {
        full.push_back(m);
        estimates.push_back(count[cellAt[m]]);
      }
    const std::vector<size_t> starts = CutIntoBuckets(estimates, target, blockSamples);
    // A run owns the Morton codes from its first non-empty cell to the next run's (the empty
    // cells before the first run go to it): every cell has a bucket.
    g.bucketOfCell.assign(nCells, 0);
    size_t run = 0;
    const uint32_t firstBucket = nextBucket;
    for (size_t m = 0; m < nCells; ++m) {
      while (run + 1 < starts.size() && m >= full[starts[run + 1]]) ++run;
      g.bucketOfCell[cellAt[m]] = firstBucket + uint32_t(run);
    }
    nextBucket += uint32_t(std::max<size_t>(starts.size(), 1));
  }
  buckets.objectOfBucket.assign(nextBucket, 0);
  for (size_t o = 0; o < nObjects; ++o)
    for (uint32_t b : buckets.grids[o].bucketOfCell) buckets.objectOfBucket[b] = int(o);
}

// A bucket file's stored samples, as one chunk.
std::vector<UninitVector<uint8_t>> ReadBucket(const std::string& path, int64_t count) {
  std::vector<UninitVector<uint8_t>> bytes;  // emplace_back: see Buckets::Read
  bytes.emplace_back(size_t(count) * kSampleBytes);
  std::ifstream in(path, std::ios::binary);
  in.read(reinterpret_cast<char*>(bytes[0].data()), std::streamsize(bytes[0].size()));
  if (!in || in.gcount() != std::streamsize(bytes[0].size()))
    throw Error("bucket file '{}' is shorter than the {} samples written to it", path, count);
  return bytes;
}

// Reads a bucket file in chunks of the stored form (bounded memory), one record at a time.
template <typename F>
void StreamBucket(const std::string& path, int64_t count, const F& onRecord) {
  std::ifstream in(path, std::ios::binary);
  std::vector<uint8_t> bytes;
  const int64_t chunk = 1 << 16;
  for (int64_t done = 0; done < count; done += chunk) {
    const int64_t n = std::min(chunk, count - done);
    bytes.resize(size_t(n) * kSampleBytes);
    in.read(reinterpret_cast<char*>(bytes.data()), std::streamsize(bytes.size()));
    if (!in) throw Error("bucket file '{}' is shorter than the {} samples written to it", path, count);
    for (int64_t i = 0; i < n; ++i) onRecord(bytes.data() + size_t(i) * kSampleBytes);
  }
}

// Splits a bucket file into octants (at the midpoint of its samples' bounds, written to child
// files in file order) while it holds more than `capacity` samples, recursively, and hands the
// leaf files to onLeaf(path, count) in depth-first octant order. Splitting moves the stored
// records as they are: only their positions are read.
void SplitBucketFile(const std::string& path, int64_t count, int64_t capacity, int depth,
                     const std::function<void(const std::string&, int64_t)>& onLeaf) {
  std::error_code ec;
  if (count <= capacity || depth >= 12) {
    onLeaf(path, count);
    return;
  }
  Bounds3f b;
  StreamBucket(path, count, [&](const uint8_t* r) { b.Extend(EncodedPosition(r)); });
  const Vec3f mid = b.Center();
  std::array<std::ofstream, 8> children;
  std::array<int64_t, 8> childCount{};
  std::array<std::vector<uint8_t>, 8> buffers;
  auto childPath = [&](int c) { return fmt::format("{}.{}", path, c); };
  for (int c = 0; c < 8; ++c) children[size_t(c)].open(childPath(c), std::ios::binary);
  auto flush = [&](int c) {
    children[size_t(c)].write(reinterpret_cast<const char*>(buffers[size_t(c)].data()),
                              std::streamsize(buffers[size_t(c)].size()));
    if (!children[size_t(c)]) throw Error("cannot write bucket file '{}' (disk full?)", childPath(c));
    buffers[size_t(c)].clear();
  };
  StreamBucket(path, count, [&](const uint8_t* r) {
    const Vec3f p = EncodedPosition(r);
    const int c = (p.x() > mid.x() ? 1 : 0) | (p.y() > mid.y() ? 2 : 0) | (p.z() > mid.z() ? 4 : 0);
    auto& buf = buffers[size_t(c)];
    buf.insert(buf.end(), r, r + kSampleBytes);
    ++childCount[size_t(c)];
    if (buf.size() >= (size_t(1) << 20)) flush(c);
  });
  for (int c = 0; c < 8; ++c) {
    flush(c);
    children[size_t(c)].close();
  }
  fs::remove(path, ec);
  for (int c = 0; c < 8; ++c) {
    if (childCount[size_t(c)] == 0) { fs::remove(childPath(c), ec); continue; }
    // All samples in one octant means they share one position: stop splitting (depth limit).
    SplitBucketFile(childPath(c), childCount[size_t(c)], capacity, childCount[size_t(c)] == count ? 12 : depth + 1,
                    onLeaf);
  }
}

}  // namespace

// The padding cost of a bucket of n estimated samples, for BucketLayout: its median-cut tree
// has 2^L leaves, L the least with ceil(n / 2^L) <= blockSamples (MedianCutDepth), each padded
// to blockSamples. L is taken for 6 % more samples than estimated (the sparse pass's error is a
// few per cent for a bucket of tens of thousands of samples; one sample too many doubles the
// leaves), and every bucket costs a quarter block more (a tree, a read), so that equal padding
// prefers fewer buckets.
int64_t BucketPaddingCost(int64_t n, int64_t blockSamples) {
  const int64_t leaves = int64_t(1) << MedianCutDepth(n + n * 6 / 100, blockSamples);
  return leaves * blockSamples - n + blockSamples / 4;
}

std::vector<size_t> CutIntoBuckets(const std::vector<int64_t>& estimates, int64_t target, int64_t blockSamples) {
  // best[j]: least cost of cutting estimates[0, j) into runs; from[j]: where its last run starts.
  const size_t n = estimates.size();
  std::vector<int64_t> best(n + 1, std::numeric_limits<int64_t>::max());
  std::vector<size_t> from(n + 1, 0);
  best[0] = 0;
  for (size_t j = 1; j <= n; ++j) {
    int64_t samples = 0;
    // BucketPaddingCost(samples) without its loop: the run only grows as i goes down, so the
    // median-cut depth only grows; it is the least L with ceil(n' / 2^L) <= blockSamples, i.e.
    // n' <= blockSamples 2^L, n' = samples + 6 % (MedianCutDepth). This DP is serial, before
    // the reprojection starts: it took ~2 % of (a)'s CPU time.
    int depth = 0;
    for (size_t i = j; i-- > 0;) {
      samples += estimates[i];
      if (samples > target && i + 1 < j) break;  // a cell over the target is a run alone
      const int64_t padded = samples + samples * 6 / 100;
      while ((blockSamples << depth) < padded) ++depth;
      const int64_t cost = best[i] + ((int64_t(1) << depth) * blockSamples - samples + blockSamples / 4);
      if (cost < best[j]) {
        best[j] = cost;
        from[j] = i;
      }
    }
  }
  std::vector<size_t> starts;
  for (size_t j = n; j > 0; j = from[j]) starts.push_back(from[j]);
  std::reverse(starts.begin(), starts.end());
  return starts;
}

ViewSamples ReprojectView(const Dataset& ds, int frame, const RayCaster& proxy, const PreprocessParams& params,
                          bool planarDepth, const std::vector<int>& objectMap, bool decode) {
  const Frame& f = ds.frames[frame];
  const Camera& cam = f.camera;
  const bool useDepth = params.depth == DepthSource::Dataset;
  const FrameImages img = LoadFrame(ds, frame, useDepth, useDepth, true, /*strictDepth=*/false, /*bytes=*/true);
  // Colours of an 8-bit image come as bytes: stored colours and miss codes by table (the same
  // values as from floats: ByteToFloat is ReadImage's x / 255).
  const bool bytes = !img.rgb8.empty();
  if (useDepth && img.depthMeters.empty())
    throw Error("{}: frame {} '{}' has no depth map, but --depth dataset needs one", ds.sourceFile, frame, f.filePath);
  const float diag = proxy.scene().Bounds().Diagonal();
  const float tolerance = float(params.objectTolerance) * diag;

  ViewSamples out;
  out.pixels = int64_t(cam.width) * cam.height;
  if (decode) out.samples.reserve(size_t(out.pixels));
  out.encoded.reserve(size_t(out.pixels) * kSampleBytes);
  out.objectIds.reserve(size_t(out.pixels));
  // Sized for every pixel and cut to the misses at the end: written through a pointer, without
  // push_back's capacity check per channel (three quarters of a typical view's pixels miss).
  // An 8-bit image counts its misses' bytes per channel instead, by runs of one colour (a
  // plain background is one long run): no 16-bit codes are written and read back, and the
  // histogram is the same (MissHistogram::AddByteCounts).
  if (!bytes) out.missCodes.resize(3 * size_t(out.pixels));
  uint16_t* missCode = out.missCodes.data();
  uint32_t runColour = 0;
  uint64_t runLength = 0;
  if (bytes) out.missBytes.assign(3 * 256, 0);
  const auto endRun = [&] {
    for (size_t c = 0; c < 3; ++c) out.missBytes[256 * c + ((runColour >> (8 * c)) & 255)] += runLength;
    runLength = 0;
  };
  const Vec3d origin = cam.Center();
  const size_t W = size_t(cam.width);
  std::vector<Vec3d> rowDirs(W), dirs;
  const std::unique_ptr<bool[]> inside(new bool[W]);
  std::vector<int> rayPixel, hitObject(W);
  std::vector<float> hitDistance(W);
  // A row's samples, quantised to their stored form together (EncodeSamples encodes directions
  // side by side) and appended in pixel order. Samples are quantised exactly as SAMPLES stores
  // them as they are produced, so that in-memory and out-of-core runs (which round-trip through
  // bucket files) agree bit for bit; later stages copy these bytes (buckets, blocks).
  // (No Sample per hit: positions, directions and quantised colours go to EncodeSampleArrays; an
  // 8-bit colour is quantised by table, QuantiseColour of its float as ReadImage gives it.)
  // A row has at most W hits: written by index, without push_back's capacity checks.
  std::vector<Vec3f> rowPositions(W), rowDirections(W), rowNormals(W), hitNormal(W);
  std::vector<uint16_t> rowColours(3 * W);
  size_t hits = 0;
  std::array<uint16_t, 256> colourOfByte;
  for (size_t v = 0; v < 256; ++v) colourOfByte[v] = QuantiseColour(ByteToFloat()[v]);
  const auto addSample = [&](const Vec3f& position, const Vec3f& direction, const Vec3f& normal, size_t p, int object) {
    rowPositions[hits] = position;
    rowDirections[hits] = direction;
    rowNormals[hits] = normal;
    uint16_t* colour = rowColours.data() + 3 * hits;
    if (bytes) {
      for (size_t k = 0; k < 3; ++k) colour[k] = colourOfByte[img.rgb8[3 * p + k]];
    } else {
      const Vec3f c = Vec3f(img.rgb[3 * p], img.rgb[3 * p + 1], img.rgb[3 * p + 2]).cwiseMax(0.f).cwiseMin(1.f);
      for (int k = 0; k < 3; ++k) colour[k] = QuantiseColour(c[k]);
    }
    ++hits;
    out.objectIds.push_back(object);
  };
  // Misses of the 8-bit pixels [p0, p1) (a culled span holds most of a view's misses), with the
  // run in registers: through the lambda's captures it went to memory at every pixel, a chain of
  // store-to-load waits.
  const auto addMissSpan = [&](size_t p0, size_t p1) {
    out.skippedMiss += int64_t(p1 - p0);
    uint32_t colour = runColour;
    uint64_t length = runLength;
    for (const uint8_t *c = img.rgb8.data() + 3 * p0, *end = img.rgb8.data() + 3 * p1; c < end; c += 3) {
      const uint32_t v = uint32_t(c[0]) | (uint32_t(c[1]) << 8) | (uint32_t(c[2]) << 16);
      if (v != colour) {
        runColour = colour, runLength = length;
        endRun();
        colour = v, length = 0;
      }
      ++length;
    }
    runColour = colour, runLength = length;
  };
  const auto addMiss = [&](size_t p) {
    if (bytes) return addMissSpan(p, p + 1);
    ++out.skippedMiss;
    for (int k = 0; k < 3; ++k) *missCode++ = MissCode(img.rgb[3 * p + size_t(k)]);
  };
  dirs.reserve(W);
  rayPixel.reserve(W);
  // Pinhole views with proxy depth: a pixel whose centre lies outside the projections of all the
  // objects' bounding boxes cannot hit (a box in front of the camera projects into the bounding
  // rectangle of its projected corners), so its ray is not traced: it is a miss. Rectangles are
  // padded by 2 pixels against rounding; a box not wholly in front of the camera turns the cull
  // off for the view. Misses cost Embree little each, but three quarters of the pixels miss.
  struct Rect {
    double u0, u1, v0, v1;
  };
  std::vector<Rect> rects;
  bool cull = !useDepth && cam.model == CameraModel::Pinhole;
  if (cull) {
    const Mat3d rt = cam.worldFromCamera.topLeftCorner<3, 3>().transpose();
    for (size_t o = 0; o < proxy.scene().objects.size(); ++o) {
      if (proxy.scene().objects[o].mesh.TriangleCount() == 0) continue;
      const Bounds3f& b = proxy.objectBounds()[o];
      Rect r{1e300, -1e300, 1e300, -1e300};
      for (int c = 0; c < 8 && cull; ++c) {
        const Vec3d corner(c & 1 ? b.max.x() : b.min.x(), c & 2 ? b.max.y() : b.min.y(), c & 4 ? b.max.z() : b.min.z());
        const Vec3d local = rt * (corner - origin);
        if (!(local.z() < -1e-9 * (1 + local.norm()))) { cull = false; break; }
        const double u = cam.cx + cam.fx * local.x() / -local.z(), v = cam.cy - cam.fy * local.y() / -local.z();
        r = {std::min(r.u0, u - 2), std::max(r.u1, u + 2), std::min(r.v0, v - 2), std::max(r.v1, v + 2)};
      }
      rects.push_back(r);
    }
  }
  std::vector<uint8_t> reach(W, 1);
  for (int y = 0; y < cam.height; ++y) {
    dirs.clear();
    rayPixel.clear();
    if (cull) {
      // Directions are made only for the span of pixels that can hit (a pinhole camera has every
      // pixel inside its field of view).
      std::fill(reach.begin(), reach.end(), uint8_t(0));
      const double v = y + 0.5;
      int first = cam.width, last = -1;
      for (const Rect& r : rects) {
        if (v < r.v0 || v > r.v1) continue;
        // Pixels x with x + 0.5 in [u0, u1].
        const double a = std::max(0.0, std::ceil(r.u0 - 0.5)), b = std::min(double(W) - 1, std::floor(r.u1 - 0.5));
        if (a > b) continue;
        std::fill(reach.begin() + long(a), reach.begin() + long(b) + 1, uint8_t(1));
        first = std::min(first, int(a));
        last = std::max(last, int(b));
      }
      std::fill(inside.get(), inside.get() + W, true);
      if (first <= last) GenerateRowDirections(cam, y, first, last + 1, rowDirs.data() + first, inside.get() + first);
    } else {
      GenerateRowDirections(cam, y, 0, cam.width, rowDirs.data(), inside.get());
    }
    // Without a mask, a culled pixel is a miss before anything else is asked (inside: a pinhole
    // camera sees every pixel).
    const bool spans = cull && bytes && img.mask.empty();
    for (int x = 0; x < cam.width; ++x) {
      const size_t p = size_t(y) * cam.width + x;
      if (spans && !reach[size_t(x)]) {
        // The span's end: the next pixel that can hit (memchr scans many bytes per step).
        const void* next = std::memchr(reach.data() + x + 1, 1, size_t(cam.width - x - 1));
        const int e = next ? int(static_cast<const uint8_t*>(next) - reach.data()) : cam.width;
        addMissSpan(p, p + size_t(e - x));
        x = e - 1;
        continue;
      }
      if (!img.mask.empty() && img.mask[p] == 0) { ++out.skippedMasked; continue; }
      if (useDepth && !ValidDepth(img.depthMeters[p])) { ++out.skippedInvalidDepth; continue; }
      if (!inside[size_t(x)]) { ++out.skippedOutsideFov; continue; }
      if (!reach[size_t(x)]) {
        addMiss(p);
        continue;
      }
      dirs.push_back(rowDirs[size_t(x)]);
      rayPixel.push_back(x);
    }
    // One row of a camera is a coherent bundle (Embree's COHERENT flag pays off here). With
    // dataset depth the proxy is only asked for the object of pixels without an ID.
    if (!useDepth)
      proxy.IntersectFromOrigin(origin, dirs.data(), dirs.size(), hitDistance.data(), hitObject.data(), hitNormal.data());
    hits = 0;
    for (size_t r = 0; r < dirs.size(); ++r) {
      const int x = rayPixel[r];
      const size_t p = size_t(y) * cam.width + x;
      const Vec3f dirToCamera = (-dirs[r]).cast<float>();
      if (!useDepth) {
        if (hitObject[r] < 0) addMiss(p);
        else addSample((origin + double(hitDistance[r]) * dirs[r]).cast<float>(), dirToCamera, hitNormal[r], p, hitObject[r]);
        continue;
      }
      const double dist = DepthToDistance(cam, Vec2d(x + 0.5, y + 0.5), img.depthMeters[p], planarDepth);
      const Vec3f position = (origin + dist * dirs[r]).cast<float>();
      int object = -1;
      if (!img.objectIds.empty() && img.objectIds[p] > 0) {
        const int id = int(img.objectIds[p]) - 1;
        if (id < int(objectMap.size())) object = objectMap[size_t(id)];
      }
      if (object < 0) {
        const auto near = proxy.NearestObject(position, tolerance);
        if (near) object = *near;
      }
      if (object < 0) addMiss(p);
      else addSample(position, dirToCamera, DepthNormal(cam, img.depthMeters, x, y, planarDepth, dirToCamera), p, object);
    }
    const size_t at = out.encoded.size();
    out.encoded.resize(at + hits * kSampleBytes);
    EncodeSampleArrays(hits, rowPositions.data(), rowDirections.data(), rowNormals.data(), rowColours.data(),
                       out.encoded.data() + at);
    if (decode)
      for (size_t i = 0; i < hits; ++i) out.samples.push_back(DecodeSample(out.encoded.data() + at + i * kSampleBytes));
  }
  if (bytes) endRun();
  else out.missCodes.resize(size_t(missCode - out.missCodes.data()));
  return out;
}

namespace {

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
  // bytes are flushed. (A fixed 176 MiB before 2026-12-19 left a PNG data set at --memory 256M
  // a plan of 80 MiB, and a peak RSS of 66 MiB.)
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
