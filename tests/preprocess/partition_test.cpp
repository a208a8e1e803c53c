#include "smoe/preprocess/partition.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/core/rng.h"
#include "test_util.h"

namespace smoe {
namespace {
using test::ErrorOf;

// A unit sphere at the origin and the plane y = -1 (|x|, |z| <= 2) with directions uniform in
// the hemisphere around the surface normal: what reprojection gives for an inward rig.
std::vector<Sample> SurfaceSamples(int64_t n, uint64_t seed) {
  Rng rng(seed);
  std::vector<Sample> out;
  out.reserve(size_t(n));
  for (int64_t i = 0; i < n; ++i) {
    Sample s;
    Vec3d normal;
    if (i % 2 == 0) {
      const double z = 2 * rng.UniformDouble() - 1, phi = 2 * kPi * rng.UniformDouble(), r = std::sqrt(1 - z * z);
      normal = Vec3d(r * std::cos(phi), r * std::sin(phi), z);
      s.position = normal.cast<float>();
    } else {
      normal = Vec3d(0, 1, 0);
      s.position = Vec3f(float(4 * rng.UniformDouble() - 2), -1.f, float(4 * rng.UniformDouble() - 2));
    }
    Vec3d d;
    do {
      const double z = 2 * rng.UniformDouble() - 1, phi = 2 * kPi * rng.UniformDouble(), r = std::sqrt(1 - z * z);
      d = Vec3d(r * std::cos(phi), r * std::sin(phi), z);
    } while (d.dot(normal) <= 0);
    s.direction = d.cast<float>();
    s.color = Vec3f(float(i % 251) / 250.f, rng.Uniform(), 0.5f);
    out.push_back(s);
  }
  return out;
}

using Key = std::tuple<float, float, float, float, float, float, float, float, float>;
Key KeyOf(const Sample& s) {
  return {s.position.x(),  s.position.y(),  s.position.z(), s.direction.x(), s.direction.y(),
          s.direction.z(), s.color.x(),     s.color.y(),    s.color.z()};
}

PartitionParams Params(PartitionType type, PartitionSpace space, int64_t blockSamples) {
  PartitionParams p;
  p.type = type;
  p.space = space;
  p.blockSamples = blockSamples;
  p.seed = 17;
  return p;
}

bool SameBlocks(const std::vector<Block>& a, const std::vector<Block>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i].objectId != b[i].objectId || a[i].paddingCount != b[i].paddingCount ||
        a[i].samples.size() != b[i].samples.size())
      return false;
    for (size_t k = 0; k < a[i].samples.size(); ++k)
      if (KeyOf(a[i].samples[k]) != KeyOf(b[i].samples[k]) || a[i].samples[k].repeat != b[i].samples[k].repeat) return false;
  }
  return true;
}

// Structural invariants shared by both trees: a permutation, leaves partition it in tree order,
// children's ranges partition their parent's, every sample lies in the cell of every node holding it.
void CheckTreeStructure(const PartitionTree& tree, const std::vector<Sample>& samples) {
  const int64_t n = int64_t(samples.size());
  ASSERT_EQ(int64_t(tree.order.size()), n);
  std::vector<int> seen(size_t(n), 0);
  for (int64_t i : tree.order) {
    ASSERT_GE(i, 0);
    ASSERT_LT(i, n);
    ++seen[size_t(i)];
  }
  for (int s : seen) ASSERT_EQ(s, 1);
  int64_t next = 0;
  for (int64_t l : tree.leaves) {
    const PartitionNode& leaf = tree.nodes[size_t(l)];
    EXPECT_EQ(leaf.childCount, 0);
    EXPECT_EQ(leaf.begin, next);
    EXPECT_GT(leaf.end, leaf.begin);
    next = leaf.end;
  }
  EXPECT_EQ(next, n);
  for (size_t i = 0; i < tree.nodes.size(); ++i) {
    const PartitionNode& node = tree.nodes[i];
    if (node.childCount > 0) {
      int64_t b = node.begin;
      for (int c = 0; c < node.childCount; ++c) {
        const PartitionNode& child = tree.nodes[size_t(node.firstChild + c)];
        EXPECT_EQ(child.parent, int64_t(i));
        EXPECT_EQ(child.depth, node.depth + 1);
        EXPECT_EQ(child.begin, b);
        b = child.end;
      }
      EXPECT_EQ(b, node.end);
    }
    for (int64_t k = node.begin; k < node.end; ++k) {
      const std::array<float, 6> p = PartitionPoint(samples[size_t(tree.order[size_t(k)])], tree.directionFactor);
      for (int d = 0; d < tree.dims; ++d) {
        ASSERT_GE(double(p[size_t(d)]), node.lo[size_t(d)]) << "node " << i << " dim " << d;
        ASSERT_LE(double(p[size_t(d)]), node.hi[size_t(d)]) << "node " << i << " dim " << d;
      }
    }
  }
}

}  // namespace

TEST(Partition, ParamsValidateNameTheField) {
  PartitionParams p;
  EXPECT_NO_THROW(p.Validate());
  p.blockSamples = 0;
  EXPECT_NE(ErrorOf([&] { p.Validate(); }).find("PartitionParams.blockSamples = 0"), std::string::npos);
  p = PartitionParams();
  p.directionScale = -1;
  EXPECT_NE(ErrorOf([&] { p.Validate(); }).find("PartitionParams.directionScale = -1"), std::string::npos);
  p = PartitionParams();
  p.maxDepth = 65;
  EXPECT_NE(ErrorOf([&] { p.Validate(); }).find("PartitionParams.maxDepth = 65"), std::string::npos);
  EXPECT_EQ(ParsePartitionType("octree"), PartitionType::Octree);
  EXPECT_EQ(ParsePartitionType(PartitionTypeName(PartitionType::MedianCut)), PartitionType::MedianCut);
  EXPECT_EQ(ParsePartitionSpace("6d"), PartitionSpace::Space6D);
  EXPECT_NE(ErrorOf([] { ParsePartitionSpace("9d"); }).find("'9d'"), std::string::npos);
  EXPECT_EQ(PartitionParamsJson(PartitionParams())["partition"], "median");
}

TEST(Partition, MedianCutDepthIsTheSmallestThatFits) {
  EXPECT_EQ(MedianCutDepth(0, 10), 0);
  EXPECT_EQ(MedianCutDepth(10, 10), 0);
  EXPECT_EQ(MedianCutDepth(11, 10), 1);
  EXPECT_EQ(MedianCutDepth(20, 10), 1);
  EXPECT_EQ(MedianCutDepth(21, 10), 2);
  EXPECT_EQ(MedianCutDepth(int64_t(1) << 40, 1), 40);
  for (int64_t n : {1, 7, 100, 4097, 100000})
    for (int64_t b : {1, 3, 64, 4096}) {
      const int L = MedianCutDepth(n, b);
      EXPECT_LE((n + (int64_t(1) << L) - 1) >> L, b);
      if (L > 0) { EXPECT_GT((n + (int64_t(1) << (L - 1)) - 1) >> (L - 1), b); }
    }
}

TEST(Partition, MedianCutLeavesShareOneDepthAndDifferByAtMostOne) {
  for (PartitionSpace space : {PartitionSpace::Space3D, PartitionSpace::Space6D}) {
    const std::vector<Sample> samples = SurfaceSamples(30011, 1);
    const PartitionParams p = Params(PartitionType::MedianCut, space, 500);
    const PartitionTree tree = BuildPartitionTree(samples, p);
    CheckTreeStructure(tree, samples);
    const int L = MedianCutDepth(30011, 500);
    EXPECT_EQ(L, 6);
    ASSERT_EQ(tree.leaves.size(), size_t(1) << L);
    int64_t lo = INT64_MAX, hi = 0;
    for (int64_t l : tree.leaves) {
      const PartitionNode& leaf = tree.nodes[size_t(l)];
      EXPECT_EQ(leaf.depth, L);
      lo = std::min(lo, leaf.end - leaf.begin);
      hi = std::max(hi, leaf.end - leaf.begin);
    }
    EXPECT_LE(hi - lo, 1);
    EXPECT_LE(hi, 500);
    EXPECT_GE(lo, 250);
    // Inner nodes: floor / ceil halves, cut along the widest dimension of their samples, and
    // the two cells tile the parent's cell at the split value.
    for (const PartitionNode& node : tree.nodes) {
      if (node.childCount == 0) continue;
      ASSERT_EQ(node.childCount, 2);
      const PartitionNode& a = tree.nodes[size_t(node.firstChild)];
      const PartitionNode& b = tree.nodes[size_t(node.firstChild + 1)];
      const int64_t m = node.end - node.begin;
      EXPECT_EQ(a.end - a.begin, m / 2);
      EXPECT_EQ(b.end - b.begin, m - m / 2);
      std::array<float, 6> mn, mx;
      mn.fill(INFINITY);
      mx.fill(-INFINITY);
      for (int64_t k = node.begin; k < node.end; ++k) {
        const auto q = PartitionPoint(samples[size_t(tree.order[size_t(k)])], tree.directionFactor);
        for (int d = 0; d < tree.dims; ++d) {
          mn[size_t(d)] = std::min(mn[size_t(d)], q[size_t(d)]);
          mx[size_t(d)] = std::max(mx[size_t(d)], q[size_t(d)]);
        }
      }
      for (int d = 0; d < tree.dims; ++d)
        EXPECT_GE(mx[size_t(node.splitDim)] - mn[size_t(node.splitDim)], mx[size_t(d)] - mn[size_t(d)]);
      for (int d = 0; d < tree.dims; ++d) {
        EXPECT_EQ(a.lo[size_t(d)], node.lo[size_t(d)]);
        EXPECT_EQ(b.hi[size_t(d)], node.hi[size_t(d)]);
        if (d == node.splitDim) {
          EXPECT_EQ(a.hi[size_t(d)], node.splitValue);
          EXPECT_EQ(b.lo[size_t(d)], node.splitValue);
        } else {
          EXPECT_EQ(a.hi[size_t(d)], node.hi[size_t(d)]);
          EXPECT_EQ(b.lo[size_t(d)], node.lo[size_t(d)]);
        }
      }
    }
  }
}

// The median cut's sizes and cells stay exact with many samples sharing a coordinate (ties at
// the median) and with one far outlier (the extent, and so the split dimension, is its).
TEST(Partition, MedianCutIsExactWithTiesAndOutliers) {
  for (int kind = 0; kind < 2; ++kind) {
    std::vector<Sample> samples = SurfaceSamples(20011, 3);
    for (size_t i = 0; i < samples.size(); ++i) {
      Vec3f& p = samples[i].position;
      if (kind == 0) p = Vec3f(std::round(p.x() * 2), std::round(p.y()), float(i % 3));  // few distinct values
      if (kind == 1 && i == 7) p = Vec3f(1e6f, 0, 0);                                      // one outlier
    }
    const PartitionTree tree = BuildPartitionTree(samples, Params(PartitionType::MedianCut, PartitionSpace::Space3D, 300));
    CheckTreeStructure(tree, samples);
    int64_t lo = INT64_MAX, hi = 0;
    for (int64_t l : tree.leaves) {
      const PartitionNode& leaf = tree.nodes[size_t(l)];
      lo = std::min(lo, leaf.end - leaf.begin);
      hi = std::max(hi, leaf.end - leaf.begin);
    }
    EXPECT_EQ(tree.leaves.size(), size_t(1) << MedianCutDepth(20011, 300)) << "kind " << kind;
    EXPECT_LE(hi - lo, 1) << "kind " << kind;
  }
}

TEST(Partition, OctreeChildrenTileTheParentCell) {
  for (PartitionSpace space : {PartitionSpace::Space3D, PartitionSpace::Space6D}) {
    const std::vector<Sample> samples = SurfaceSamples(20000, 2);
    const PartitionParams p = Params(PartitionType::Octree, space, 300);
    const PartitionTree tree = BuildPartitionTree(samples, p);
    CheckTreeStructure(tree, samples);
    const int D = space == PartitionSpace::Space3D ? 3 : 6;
    EXPECT_EQ(tree.dims, D);
    EXPECT_GT(tree.leaves.size(), 20u);
    for (const PartitionNode& node : tree.nodes) {
      const int64_t m = node.end - node.begin;
      if (node.childCount == 0) {
        EXPECT_TRUE(m <= 300 || node.depth == p.maxDepth) << m << " samples at depth " << node.depth;
        continue;
      }
      EXPECT_GT(m, 300);
      EXPECT_LE(node.childCount, 1 << D);
      int lastOctant = -1;
      double childVolume = 0, emptyVolume = 0;
      for (int c = 0; c < node.childCount; ++c) {
        const PartitionNode& child = tree.nodes[size_t(node.firstChild + c)];
        EXPECT_GT(child.octant, lastOctant);  // distinct octants, in octant order
        lastOctant = child.octant;
        double vol = 1;
        for (int d = 0; d < D; ++d) {
          const double mid = 0.5 * (node.lo[size_t(d)] + node.hi[size_t(d)]);
          if (child.octant & (1 << d)) {
            EXPECT_EQ(child.lo[size_t(d)], mid);
            EXPECT_EQ(child.hi[size_t(d)], node.hi[size_t(d)]);
          } else {
            EXPECT_EQ(child.lo[size_t(d)], node.lo[size_t(d)]);
            EXPECT_EQ(child.hi[size_t(d)], mid);
          }
          vol *= child.hi[size_t(d)] - child.lo[size_t(d)];
        }
        childVolume += vol;
      }
      // Dropped octants hold no samples (ranges already partition the parent), and the 2^D
      // cells together have the parent's volume.
      double parentVolume = 1;
      for (int d = 0; d < D; ++d) parentVolume *= node.hi[size_t(d)] - node.lo[size_t(d)];
      emptyVolume = parentVolume * double((1 << D) - node.childCount) / double(1 << D);
      EXPECT_NEAR(childVolume + emptyVolume, parentVolume, 1e-9 * std::max(1.0, parentVolume));
    }
  }
}

TEST(Partition, OctreeKeepsDuplicateClustersWholeAtMaxDepth) {
  std::vector<Sample> samples = SurfaceSamples(3000, 3);
  for (int i = 0; i < 700; ++i) samples.push_back(samples[5]);
  PartitionParams p = Params(PartitionType::Octree, PartitionSpace::Space3D, 100);
  p.maxDepth = 6;
  const PartitionTree tree = BuildPartitionTree(samples, p);
  CheckTreeStructure(tree, samples);
  int64_t biggest = 0;
  for (int64_t l : tree.leaves) {
    const PartitionNode& leaf = tree.nodes[size_t(l)];
    EXPECT_LE(leaf.depth, 6);
    if (leaf.end - leaf.begin > 100) { EXPECT_EQ(leaf.depth, 6); }
    biggest = std::max(biggest, leaf.end - leaf.begin);
  }
  EXPECT_GE(biggest, 701);
  // The oversized leaf becomes one oversized block, no padding, nothing dropped.
  const std::vector<Block> blocks = PartitionObject(std::vector<Sample>(samples), 0, p);
  int64_t total = 0;
  for (const Block& b : blocks) {
    EXPECT_EQ(int64_t(b.samples.size()), std::max<int64_t>(100, int64_t(b.samples.size()) - b.paddingCount));
    total += int64_t(b.samples.size()) - b.paddingCount;
  }
  EXPECT_EQ(total, int64_t(samples.size()));
}

TEST(Partition, BlocksHoldEveryOriginalOnceAndPadWithTheirOwnSamples) {
  for (PartitionType type : {PartitionType::MedianCut, PartitionType::Octree})
    for (PartitionSpace space : {PartitionSpace::Space3D, PartitionSpace::Space6D}) {
      SCOPED_TRACE(PartitionTypeName(type) + " " + PartitionSpaceName(space));
      const std::vector<Sample> samples = SurfaceSamples(12000, 4);
      const PartitionParams p = Params(type, space, 300);
      const std::vector<Block> blocks = PartitionObject(std::vector<Sample>(samples), 3, p);
      const PartitionTree tree = BuildPartitionTree(samples, p);
      ASSERT_EQ(blocks.size(), tree.leaves.size());
      std::vector<Key> originals;
      for (size_t bi = 0; bi < blocks.size(); ++bi) {
        const Block& b = blocks[bi];
        EXPECT_EQ(b.objectId, 3);
        const int64_t leafSize = tree.nodes[size_t(tree.leaves[bi])].end - tree.nodes[size_t(tree.leaves[bi])].begin;
        EXPECT_EQ(int64_t(b.samples.size()), std::max<int64_t>(leafSize, 300));
        if (type == PartitionType::MedianCut) { EXPECT_EQ(b.samples.size(), 300u); }
        std::map<Key, int> own, copies;
        Bounds3f bounds;
        int64_t repeats = 0;
        for (const Sample& s : b.samples) {
          (s.repeat ? copies : own)[KeyOf(s)]++;
          repeats += s.repeat ? 1 : 0;
          bounds.Extend(s.position);
          if (!s.repeat) originals.push_back(KeyOf(s));
        }
        EXPECT_EQ(repeats, b.paddingCount);
        EXPECT_EQ(int64_t(b.samples.size()) - repeats, leafSize);
        EXPECT_EQ(bounds.min, b.bounds.min);
        EXPECT_EQ(bounds.max, b.bounds.max);
        // Repeats copy originals of this block, spread without replacement: counts differ by <= 1.
        int minCopies = INT32_MAX, maxCopies = 0;
        for (const auto& [key, count] : own) {
          const auto it = copies.find(key);
          const int c = it == copies.end() ? 0 : it->second;
          minCopies = std::min(minCopies, c);
          maxCopies = std::max(maxCopies, c);
        }
        for (const auto& [key, count] : copies) EXPECT_TRUE(own.count(key)) << "repeat of a sample from another block";
        EXPECT_LE(maxCopies - minCopies, 1);
      }
      std::vector<Key> expected;
      for (const Sample& s : samples) expected.push_back(KeyOf(s));
      std::sort(originals.begin(), originals.end());
      std::sort(expected.begin(), expected.end());
      EXPECT_TRUE(originals == expected) << "originals are not the input multiset";
    }
}

TEST(Partition, SixDimensionsSeparateDirectionsThatThreeDimensionsMix) {
  // A plane seen from two opposite sides of x at the same points: only 6-D can tell them apart.
  Rng rng(5);
  std::vector<Sample> samples;
  for (int i = 0; i < 8000; ++i) {
    Sample s;
    s.position = Vec3f(rng.Uniform(), 0.f, rng.Uniform());
    const float sgn = i % 2 ? 1.f : -1.f;
    s.direction = Vec3f(sgn * 0.8f, 0.6f, 0.f);
    s.color = Vec3f(sgn > 0 ? 1.f : 0.f, 0.f, 0.f);
    samples.push_back(s);
  }
  for (PartitionType type : {PartitionType::MedianCut, PartitionType::Octree}) {
    SCOPED_TRACE(PartitionTypeName(type));
    auto mixedBlocks = [&](PartitionSpace space) {
      PartitionParams p = Params(type, space, 500);
      p.directionScale = 1.0;
      int mixed = 0;
      for (const Block& b : PartitionObject(std::vector<Sample>(samples), 0, p)) {
        int pos = 0;
        for (const Sample& s : b.samples) pos += s.direction.x() > 0 ? 1 : 0;
        mixed += (pos > 0 && pos < int(b.samples.size())) ? 1 : 0;
      }
      return mixed;
    };
    EXPECT_EQ(mixedBlocks(PartitionSpace::Space6D), 0);
    EXPECT_GT(mixedBlocks(PartitionSpace::Space3D), 0);
  }
  // The tree's first median cut is on a direction dimension when directions weigh enough.
  PartitionParams p = Params(PartitionType::MedianCut, PartitionSpace::Space6D, 500);
  p.directionScale = 1.0;
  EXPECT_EQ(BuildPartitionTree(samples, p).nodes[0].splitDim, 3);
  p.directionScale = 0.1;  // 1.6 x 0.1 x sqrt(2) < 1: positions win
  EXPECT_LT(BuildPartitionTree(samples, p).nodes[0].splitDim, 3);
}

TEST(Partition, DeterministicForSeedAndThreadCount) {
  // > 32768 samples, so the root is split in several fixed chunks (the in-node parallel path).
  const std::vector<Sample> samples = SurfaceSamples(40000, 6);
  const std::vector<Sample> few(samples.begin(), samples.begin() + 8000);
  for (PartitionType type : {PartitionType::MedianCut, PartitionType::Octree})
    for (PartitionSpace space : {PartitionSpace::Space3D, PartitionSpace::Space6D}) {
      SCOPED_TRACE(PartitionTypeName(type) + " " + PartitionSpaceName(space));
      const PartitionParams p = Params(type, space, 700);
      std::vector<Block> one, two;
      {
        ThreadLimit limit(1);
        one = PartitionObject(std::vector<Sample>(samples), 1, p);
      }
      {
        ThreadLimit limit(2);
        two = PartitionObject(std::vector<Sample>(samples), 1, p);
      }
      EXPECT_TRUE(SameBlocks(one, two));
      // The streaming form gives the same blocks.
      const std::vector<Block> base = PartitionObject(std::vector<Sample>(few), 1, p);
      std::vector<Block> streamed;
      PartitionObject(std::vector<Sample>(few), 1, p, [&](Block&& b) { streamed.push_back(std::move(b)); });
      EXPECT_TRUE(SameBlocks(base, streamed));
      // Another seed or object ID shuffles differently but keeps the leaves.
      PartitionParams q = p;
      q.seed = 18;
      const std::vector<Block> other = PartitionObject(std::vector<Sample>(few), 1, q);
      const std::vector<Block> otherObject = PartitionObject(std::vector<Sample>(few), 2, p);
      EXPECT_FALSE(SameBlocks(base, other));
      ASSERT_EQ(other.size(), base.size());
      ASSERT_EQ(otherObject.size(), base.size());
      EXPECT_NE(KeyOf(base[0].samples[0]), KeyOf(otherObject[0].samples[0]));
      for (size_t b = 0; b < base.size(); ++b) EXPECT_EQ(base[b].bounds.min, other[b].bounds.min);
    }
}

// PartitionEncoded works on the stored records; it must give the bytes of encoding
// PartitionObject's blocks of the decoded samples, for both trees and spaces, any chunking of the
// records, and a sample already flagged as a repeat.
TEST(Partition, EncodedRecordsGiveTheSameBlocksAsDecodedSamples) {
  std::vector<Sample> samples = SurfaceSamples(9000, 12);
  samples[17].repeat = true;
  std::vector<uint8_t> all(samples.size() * kSampleBytes);
  for (size_t i = 0; i < samples.size(); ++i) {
    EncodeSample(samples[i], all.data() + i * kSampleBytes);
    samples[i] = DecodeSample(all.data() + i * kSampleBytes);
  }
  for (PartitionType type : {PartitionType::MedianCut, PartitionType::Octree})
    for (PartitionSpace space : {PartitionSpace::Space3D, PartitionSpace::Space6D}) {
      SCOPED_TRACE(PartitionTypeName(type) + " " + PartitionSpaceName(space));
      const PartitionParams p = Params(type, space, 700);
      std::vector<EncodedBlock> want;
      for (const Block& b : PartitionObject(std::vector<Sample>(samples), 3, p)) want.push_back(EncodeBlock(b));
      const size_t cut = 1234 * kSampleBytes;
      std::vector<UninitVector<uint8_t>> chunks = {UninitVector<uint8_t>(all.begin(), all.begin() + long(cut)),
                                                   UninitVector<uint8_t>(all.begin() + long(cut), all.end())};
      std::vector<EncodedBlock> got;
      PartitionEncoded(std::move(chunks), 3, p, [&](EncodedBlock&& b) { got.push_back(std::move(b)); });
      ASSERT_EQ(got.size(), want.size());
      int64_t padding = 0;
      for (size_t b = 0; b < got.size(); ++b) {
        EXPECT_EQ(got[b].error, "");
        EXPECT_EQ(got[b].bytes, want[b].bytes) << "block " << b;
        EXPECT_EQ(got[b].info.checksum, want[b].info.checksum);
        EXPECT_EQ(got[b].info.count, want[b].info.count);
        EXPECT_EQ(got[b].info.paddingCount, want[b].info.paddingCount);
        EXPECT_EQ(got[b].info.objectId, 3);
        EXPECT_EQ(got[b].info.bounds.min, want[b].info.bounds.min);
        EXPECT_EQ(got[b].info.bounds.max, want[b].info.bounds.max);
        padding += got[b].info.paddingCount;
      }
      EXPECT_GT(padding, 1);  // the padding path is exercised
    }
}

TEST(Partition, ShuffledPrefixIsAUniformMicrobatch) {
  // Raster-ordered plane samples, as they come from an image: unshuffled, a prefix would be one edge.
  std::vector<Sample> samples;
  for (int y = 0; y < 200; ++y)
    for (int x = 0; x < 200; ++x) {
      Sample s;
      s.position = Vec3f(float(x) * 0.01f, float(y) * 0.01f, 0.f);
      s.direction = Vec3f(0, 0, 1);
      s.color = Vec3f(0.5f, 0.5f, 0.5f);
      samples.push_back(s);
    }
  for (PartitionType type : {PartitionType::MedianCut, PartitionType::Octree}) {
    SCOPED_TRACE(PartitionTypeName(type));
    const std::vector<Block> blocks = PartitionObject(std::vector<Sample>(samples), 0, Params(type, PartitionSpace::Space3D, 4000));
    ASSERT_GE(blocks.size(), 8u);
    for (const Block& b : blocks) {
      const size_t k = b.samples.size() / 10;
      Bounds3f prefix;
      for (size_t i = 0; i < k; ++i) prefix.Extend(b.samples[i].position);
      const Vec3f full = b.bounds.Extent(), part = prefix.Extent();
      for (int d = 0; d < 2; ++d)
        if (full[d] > 0) { EXPECT_GE(part[d], 0.8f * full[d]) << "dim " << d; }
      // Not sorted: consecutive samples do not march along the raster.
      int increasing = 0;
      for (size_t i = 1; i < k; ++i) {
        const Vec3f& a = b.samples[i - 1].position;
        const Vec3f& c = b.samples[i].position;
        increasing += (c.y() > a.y() || (c.y() == a.y() && c.x() > a.x())) ? 1 : 0;
      }
      EXPECT_GT(increasing, int(0.3 * double(k)));
      EXPECT_LT(increasing, int(0.7 * double(k)));
    }
  }
}

TEST(Partition, SmallAndEmptyObjects) {
  const PartitionParams p = Params(PartitionType::MedianCut, PartitionSpace::Space6D, 64);
  EXPECT_TRUE(PartitionObject({}, 0, p).empty());
  EXPECT_TRUE(BuildPartitionTree({}, p).nodes.empty());
  const std::vector<Block> one = PartitionObject(SurfaceSamples(5, 7), 0, p);
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0].samples.size(), 64u);
  EXPECT_EQ(one[0].paddingCount, 59);
  // blockSamples = 1: every block is one sample; no empty blocks.
  const std::vector<Block> singles =
      PartitionObject(SurfaceSamples(37, 8), 0, Params(PartitionType::MedianCut, PartitionSpace::Space3D, 1));
  EXPECT_EQ(singles.size(), 37u);
  for (const Block& b : singles) EXPECT_EQ(b.samples.size(), 1u);
  const auto leaves = PartitionOctree(SurfaceSamples(1000, 9), Params(PartitionType::MedianCut, PartitionSpace::Space3D, 100));
  size_t total = 0;
  for (const auto& l : leaves) total += l.size();
  EXPECT_EQ(total, 1000u);
  EXPECT_EQ(PartitionMedianCut(SurfaceSamples(1000, 9), Params(PartitionType::Octree, PartitionSpace::Space3D, 100)).size(), 16u);
}

}  // namespace smoe
