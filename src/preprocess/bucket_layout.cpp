// The bucket layout of preprocessing: where the samples will land, from a sparse first pass of
// rays (BucketLayout), and the cells cut into buckets that make full blocks by a dynamic
// programme over their padding cost (CutIntoBuckets, BucketPaddingCost in preprocess.h). In: the
// training views' cameras and the proxy; out: Buckets::grids.
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "preprocess_internal.h"
#include "smoe/core/parallel.h"
#include "smoe/preprocess/partition.h"

namespace smoe {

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

namespace preprocess_detail {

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

}  // namespace preprocess_detail
}  // namespace smoe
