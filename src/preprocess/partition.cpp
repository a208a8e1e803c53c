// Partition trees over one object's samples, and blocks made from their leaves.
//
// In: the samples of one object and PartitionParams; out: a PartitionTree (nodes, leaves, a
// permutation of the samples) or Blocks (leaves padded to blockSamples and shuffled).
// The 2020 thesis (sec. 4.2.2) splits surface samples with an octree or a median-cut tree so that
// minibatches are balanced, pads blocks by repeating samples, and shuffles every block so any
// prefix is a microbatch of the whole block. Improvements over the thesis:
// - Median cut: at every node the widest dimension of the node's samples (largest extent, lowest
//   dimension on ties) is split at the median, found by Floyd and Rivest's sampling selection
//   (expected linear time, std::nth_element as the fallback; the thesis sorted, which it names
//   as its bottleneck and failure point): the floor(m/2) smallest go left, the ceil(m/2)
//   others right, moved in one stable pass (ties by position). Every node
//   of a level is split, down to the depth L = min{L : ceil(n / 2^L) <= blockSamples}, so all
//   leaves share one depth and hold floor(n / 2^L) or ceil(n / 2^L) samples (repeated halving
//   keeps sizes within one of each other), i.e. between ~blockSamples/2 and blockSamples.
//   (Only blockSamples = 1 can give a leaf of 0 samples, when n < 2^L; such leaves are dropped.)
// - Octree: the cell of a node is split at its midpoint in every dimension: 8 children in 3-D,
//   64 in 6-D (a 2^d-tree: splitting only the positions would ignore the directions, splitting
//   one dimension at a time would be a k-d tree). A sample goes to the upper half of dimension k
//   when its coordinate >= the midpoint. Children tile the parent's cell exactly; empty ones are
//   dropped. Splitting stops at count <= blockSamples or at maxDepth; leaves at maxDepth may
//   exceed blockSamples (duplicate points) and are kept whole, leaves below it are padded (the
//   octree's blocks can be mostly repeats: the thesis accepts this "mild repetition").
// - 6-D: coordinates 3..5 are the unit direction times directionScale x (diagonal of the
//   object's position bounds), so directionScale = 0.25 lets a full flip of one direction
//   component (extent 2) weigh like half the object's size. Only the median cut's choice of the
//   widest dimension depends on the scale; the octree splits every dimension anyway.
// Parallelism: the levels are built one after another; the nodes of a level are independent and
// run through ParallelFor, and large nodes compute extents and scatter in fixed-size chunks whose
// boundaries depend only on the node, so the tree is identical for any thread count.
// Blocks: padding and shuffles use smoe::Rng seeded from SeedFrom(seed, objectId, blockIndex)
// with one stream each; the shuffle is Fisher-Yates (Knuth, TAOCP vol. 2, algorithm 3.4.2 P).
#include "smoe/preprocess/partition.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#if defined(__SSE__)
#include <immintrin.h>
#endif

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/core/rng.h"

namespace smoe {
namespace {

constexpr int64_t kChunk = int64_t(1) << 15;     // fixed chunk of samples for in-node parallelism
constexpr uint64_t kPaddingStream = 1, kShuffleStream = 2;

template <int D>
struct Item {
  float c[D];
  uint32_t index;
};

template <int D>
struct Extent {
  std::array<float, D> lo, hi;
  Extent() {
    lo.fill(std::numeric_limits<float>::infinity());
    hi.fill(-std::numeric_limits<float>::infinity());
  }
  void Extend(const Extent& o) {
    for (int k = 0; k < D; ++k) { lo[k] = std::min(lo[k], o.lo[k]); hi[k] = std::max(hi[k], o.hi[k]); }
  }
};

// Tight bounds of items[begin, end): min/max are exact, so the chunked reduction is exact too.
template <int D>
Extent<D> ComputeExtent(const std::vector<Item<D>>& items, int64_t begin, int64_t end) {
  const int64_t m = end - begin, nChunks = (m + kChunk - 1) / kChunk;
  std::vector<Extent<D>> part(size_t(std::max<int64_t>(nChunks, 1)));
  ParallelFor(m, kChunk, [&](int64_t b, int64_t e) {
#if defined(__SSE__)
    if constexpr (D == 3) {
      // An item is 16 bytes (x, y, z, index): one vector, the last lane ignored. min_ps(v, acc)
      // is (v < acc ? v : acc), what std::min(acc, v) computes, NaN and signed zeros included.
      static_assert(sizeof(Item<3>) == 16);
      const __m128 inf = _mm_set1_ps(std::numeric_limits<float>::infinity()), minf = _mm_set1_ps(-std::numeric_limits<float>::infinity());
      __m128 lo0 = inf, lo1 = inf, hi0 = minf, hi1 = minf;  // two chains, for the latency
      const float* p = items[size_t(begin + b)].c;
      const int64_t n = e - b;
      int64_t i = 0;
      for (; i + 2 <= n; i += 2) {
        const __m128 v0 = _mm_loadu_ps(p + 4 * i), v1 = _mm_loadu_ps(p + 4 * i + 4);
        lo0 = _mm_min_ps(v0, lo0);
        hi0 = _mm_max_ps(v0, hi0);
        lo1 = _mm_min_ps(v1, lo1);
        hi1 = _mm_max_ps(v1, hi1);
      }
      if (i < n) {
        const __m128 v0 = _mm_loadu_ps(p + 4 * i);
        lo0 = _mm_min_ps(v0, lo0);
        hi0 = _mm_max_ps(v0, hi0);
      }
      alignas(16) float l[2][4], h[2][4];
      _mm_store_ps(l[0], lo0);
      _mm_store_ps(l[1], lo1);
      _mm_store_ps(h[0], hi0);
      _mm_store_ps(h[1], hi1);
      Extent<D> x;
      for (int j = 0; j < 2; ++j)
        for (int k = 0; k < 3; ++k) {
          x.lo[k] = std::min(x.lo[k], l[j][k]);
          x.hi[k] = std::max(x.hi[k], h[j][k]);
        }
      part[size_t(b / kChunk)] = x;
      return;
    }
#endif
    // Four independent running extents: one min/max chain per item would wait on its latency.
    Extent<D> x[4];
    int64_t i = begin + b;
    for (; i + 4 <= begin + e; i += 4)
      for (int j = 0; j < 4; ++j)
        for (int k = 0; k < D; ++k) {
          x[j].lo[k] = std::min(x[j].lo[k], items[size_t(i + j)].c[k]);
          x[j].hi[k] = std::max(x[j].hi[k], items[size_t(i + j)].c[k]);
        }
    for (; i < begin + e; ++i)
      for (int k = 0; k < D; ++k) {
        x[0].lo[k] = std::min(x[0].lo[k], items[size_t(i)].c[k]);
        x[0].hi[k] = std::max(x[0].hi[k], items[size_t(i)].c[k]);
      }
    for (int j = 1; j < 4; ++j) x[0].Extend(x[j]);
    part[size_t(b / kChunk)] = x[0];
  });
  Extent<D> r;
  for (const Extent<D>& x : part) r.Extend(x);
  return r;
}

// A child found while splitting a node: its range and cell, before it gets a node index.
struct ChildSpec {
  int64_t begin = 0, end = 0;
  int octant = -1;
  std::array<double, 6> lo{}, hi{};
};

struct SplitResult {
  int splitDim = -1;
  double splitValue = 0;
  std::vector<ChildSpec> children;
};

// The partition order of keys: NaN after +inf, so that the order is total (a NaN coordinate is
// rejected later, when the block is made, but must not break the tree first).
// Written as c < inf ? c : inf, which is one MINSS (it returns its second operand when the first
// is NaN): the NaN test and select took two SSE-to-integer moves and a conditional move, or a
// branch, per key in the median cut's two passes.
inline float OrderKey(float c) {
  constexpr float kInf = std::numeric_limits<float>::infinity();
  return c < kInf ? c : kInf;
}

// The k-th smallest key and how many keys are smaller than it and equal to it.
struct Selected {
  float value = 0;
  int64_t less = 0, equal = 0;
};

Selected CountAround(const float* keys, int64_t m, float v) {
  Selected r;
  r.value = v;
  for (int64_t i = 0; i < m; ++i) {
    r.less += int64_t(keys[i] < v);
    r.equal += int64_t(keys[i] == v);
  }
  return r;
}

// The k-th smallest (0-based) of the m keys key(i), exactly, by Floyd and Rivest's sampling
// selection (CACM 18(3), 1975, "Expected time bounds for selection"): the order statistics of a
// small sample bracket the answer, one pass keeps only the keys inside the bracket, and the
// search goes on among those; if the bracket missed (rare) the whole set falls back to
// std::nth_element. The sample size ~0.5 m^(2/3) and half-width 0.5 sqrt(ln m * s) are the
// paper's. The pass is branch-free (count below, append inside); introselect's comparisons
// were as unpredictable as coin tosses and cost more than the moves. The sample only affects
// speed: the answer is the same for any sample. The counts come from the bracketed keys, so the
// split needs no pass of its own to count.
// A thread's working memory of SelectKth, reused from node to node of a tree (one per thread
// and tree build): all keys or the bracketed ones, and the sample.
struct SelectBuffers {
  std::vector<float> buffer[2], sample;
};

Selected SelectKthOf(std::vector<float> keys, int64_t k, SelectBuffers& buffers);

template <typename Key>
Selected SelectKth(int64_t m, int64_t k, const Key& key, SelectBuffers& buffers) {
  std::vector<float>(&buffer)[2] = buffers.buffer;
  std::vector<float>& sample = buffers.sample;
  auto directly = [&]() {
    std::vector<float>& all = buffer[0];
    all.resize(size_t(m));
    for (int64_t i = 0; i < m; ++i) all[size_t(i)] = key(i);
    std::nth_element(all.begin(), all.begin() + k, all.end());
    return CountAround(all.data(), m, all[size_t(k)]);
  };
  constexpr int64_t kSmall = 2048;
  if (m <= kSmall) return directly();
  const int64_t s = std::min<int64_t>(m / 4, int64_t(0.5 * std::cbrt(double(m) * double(m))));
  const int64_t delta = int64_t(std::ceil(0.5 * std::sqrt(std::log(double(m)) * double(s)))) + 1;
  sample.resize(size_t(s));
  for (int64_t j = 0; j < s; ++j) sample[size_t(j)] = key(j * m / s + int64_t(Mix64(uint64_t(j)) % uint64_t(m / s)));
  std::sort(sample.begin(), sample.end());
  const int64_t r = k * s / m;
  const float lo = sample[size_t(std::max<int64_t>(0, r - delta))];
  const float hi = sample[size_t(std::min<int64_t>(s - 1, r + delta))];
  std::vector<float>& inside = buffer[1];
  inside.resize(size_t(m));
  int64_t below = 0, count = 0;
  for (int64_t i = 0; i < m; ++i) {
    // Bitwise & and |, not && and ||: the compiler must not make these branches.
    const float t = key(i);
    below += int64_t(t < lo);
    inside[size_t(count)] = t;
    count += int64_t(t >= lo) & int64_t(t <= hi);
  }
  if (k < below || k >= below + count) return directly();  // the bracket missed
  // Every key equal to the answer lies in the bracket, and every key below it is either below
  // the bracket or a bracketed key below it.
  Selected inner;
  if (lo == hi) {
    inner.value = lo;  // ties: every bracketed key is the answer
    inner.equal = count;
  } else if (count <= m / 2) {
    // Recurse among the bracketed keys while that halves the work at least (so the depth is
    // logarithmic), else select among them directly.
    inner = SelectKthOf(std::vector<float>(inside.begin(), inside.begin() + count), k - below, buffers);
  } else {
    std::nth_element(inside.begin(), inside.begin() + (k - below), inside.begin() + count);
    inner = CountAround(inside.data(), count, inside[size_t(k - below)]);
  }
  inner.less += below;
  return inner;
}

Selected SelectKthOf(std::vector<float> keys, int64_t k, SelectBuffers& buffers) {
  return SelectKth(int64_t(keys.size()), k, [&](int64_t i) { return keys[size_t(i)]; }, buffers);
}

// The median split of a node along its widest dimension: SelectKth finds the median key v, then
// one stable pass moves the items from src to dst: keys < v and the first
// (floor(m/2) - #keys < v) keys equal to v go left, the rest right. The left child gets exactly
// floor(m/2) items, all <= v, the right the others, all >= v; ties are broken by position in
// src, so the split does not depend on how any selection orders equal keys.
template <int D>
SplitResult SplitMedian(const std::vector<Item<D>>& src, std::vector<Item<D>>& dst, const PartitionNode& node,
                        ThreadLocal<SelectBuffers>& buffers) {
  const Extent<D> x = ComputeExtent(src, node.begin, node.end);
  int dim = 0;
  for (int k = 1; k < D; ++k)
    if (x.hi[k] - x.lo[k] > x.hi[dim] - x.lo[dim]) dim = k;
  const int64_t m = node.end - node.begin, half = m / 2, mid = node.begin + half;
  const Item<D>* in = src.data() + node.begin;
  // The buffers are taken after ComputeExtent: a thread waiting in its loop may split another node.
  const Selected sel = SelectKth(m, half, [&](int64_t i) { return OrderKey(in[i].c[dim]); }, buffers.Get());
  const float v = sel.value;
  const int64_t less = sel.less, equal = sel.equal;
  // Left: every key < v and the first `ties` keys equal to v (less <= half <= less + equal).
  const int64_t ties = half - less;
  Item<D>* out = dst.data();
  int64_t nLeft = 0;
  // Branch-free (a sample's side is a coin toss): a 0/1 flag and a conditional move of the
  // destination. The clamp keeps writes inside the node whatever happens; the check after
  // the loop reports it.
  // (GCC turns a ?: between the two destinations back into a branch; the mask keeps it out.)
  auto place = [&](int64_t i, int64_t toLeft) {
    const int64_t left = node.begin + nLeft, right = std::min(mid + (i - nLeft), node.end - 1);
    out[right + ((left - right) & -toLeft)] = in[i];
    nLeft += toLeft;
  };
  if (ties == 0) {
    // Usual cases (continuous keys: one key equals v): the side follows from the key alone.
    // (OrderKey(c) < v is c < v: a NaN key is below nothing either way.)
    for (int64_t i = 0; i < m; ++i) place(i, int64_t(in[i].c[dim] < v));
  } else if (ties == equal) {
    for (int64_t i = 0; i < m; ++i) place(i, int64_t(OrderKey(in[i].c[dim]) <= v));
  } else {
    int64_t tiesLeft = ties;
    for (int64_t i = 0; i < m; ++i) {
      const float key = OrderKey(in[i].c[dim]);
      const int64_t tie = int64_t(key == v);
      const int64_t toLeft = int64_t(key < v) | (tie & int64_t(tiesLeft > 0));
      tiesLeft -= tie & toLeft;
      place(i, toLeft);
    }
  }
  SMOE_CHECK_EQ(nLeft, half);
  SplitResult r;
  r.splitDim = dim;
  r.splitValue = double(v);
  ChildSpec lo, hi;
  lo.begin = node.begin; lo.end = mid; lo.lo = node.lo; lo.hi = node.hi; lo.hi[size_t(dim)] = r.splitValue;
  hi.begin = mid; hi.end = node.end; hi.lo = node.lo; hi.hi = node.hi; hi.lo[size_t(dim)] = r.splitValue;
  if (lo.end > lo.begin) r.children.push_back(lo);   // empty only when blockSamples = 1
  r.children.push_back(hi);
  return r;
}

// Stable scatter of items[begin, end) by octant code into dst[begin, end), in fixed chunks:
// per-chunk histograms, offsets in (octant, chunk) order, then each chunk writes its own slots.
template <int D>
SplitResult SplitOctree(const std::vector<Item<D>>& items, std::vector<Item<D>>& dst, std::vector<uint8_t>& codes,
                        const PartitionNode& node) {
  constexpr int K = 1 << D;
  std::array<double, D> mid;
  for (int k = 0; k < D; ++k) mid[size_t(k)] = 0.5 * (node.lo[size_t(k)] + node.hi[size_t(k)]);
  const int64_t begin = node.begin, m = node.end - node.begin, nChunks = (m + kChunk - 1) / kChunk;
  std::vector<int64_t> hist(size_t(nChunks * K), 0);
  ParallelFor(m, kChunk, [&](int64_t b, int64_t e) {
    int64_t* h = hist.data() + (b / kChunk) * K;
    for (int64_t i = begin + b; i < begin + e; ++i) {
      int code = 0;
      for (int k = 0; k < D; ++k) code |= (double(items[size_t(i)].c[k]) >= mid[size_t(k)] ? 1 : 0) << k;
      codes[size_t(i)] = uint8_t(code);
      ++h[code];
    }
  });
  std::vector<int64_t> offset(size_t(nChunks * K));
  std::array<int64_t, K + 1> childBegin;
  int64_t run = begin;
  for (int c = 0; c < K; ++c) {
    childBegin[size_t(c)] = run;
    for (int64_t k = 0; k < nChunks; ++k) {
      offset[size_t(k * K + c)] = run;
      run += hist[size_t(k * K + c)];
    }
  }
  childBegin[K] = run;
  ParallelFor(m, kChunk, [&](int64_t b, int64_t e) {
    int64_t* o = offset.data() + (b / kChunk) * K;
    for (int64_t i = begin + b; i < begin + e; ++i) dst[size_t(o[codes[size_t(i)]]++)] = items[size_t(i)];
  });
  SplitResult r;
  for (int c = 0; c < K; ++c) {
    if (childBegin[size_t(c) + 1] == childBegin[size_t(c)]) continue;
    ChildSpec s;
    s.begin = childBegin[size_t(c)];
    s.end = childBegin[size_t(c) + 1];
    s.octant = c;
    s.lo = node.lo;
    s.hi = node.hi;
    for (int k = 0; k < D; ++k) {
      if (c & (1 << k)) s.lo[size_t(k)] = mid[size_t(k)];
      else s.hi[size_t(k)] = mid[size_t(k)];
    }
    r.children.push_back(s);
  }
  return r;
}

// point(i): sample i's partition coordinates (PartitionPoint), from decoded samples or from
// their stored records.
template <int D, typename Point>
PartitionTree BuildTree(int64_t n, const Point& point, const PartitionParams& params, double factor) {
  PartitionTree tree;
  tree.dims = D;
  tree.directionFactor = D == 6 ? factor : 0.0;
  if (n == 0) return tree;

  std::vector<Item<D>> items(static_cast<size_t>(n));
  ParallelFor(n, kChunk, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) {
      const std::array<float, 6> p = point(i);
      for (int k = 0; k < D; ++k) items[size_t(i)].c[k] = p[size_t(k)];
      items[size_t(i)].index = uint32_t(i);
    }
  });

  PartitionNode root;
  root.begin = 0;
  root.end = n;
  const Extent<D> x = ComputeExtent(items, 0, n);
  for (int k = 0; k < D; ++k) { root.lo[size_t(k)] = x.lo[size_t(k)]; root.hi[size_t(k)] = x.hi[size_t(k)]; }
  tree.nodes.push_back(root);

  const bool median = params.type == PartitionType::MedianCut;
  const int medianDepth = median ? MedianCutDepth(n, params.blockSamples) : 0;
  // Each level is scattered into the other buffer (ping-pong): a node's items live in
  // buffer[depth & 1]; so does the median cut, which moves each node's items once.
  std::vector<Item<D>> scratch(static_cast<size_t>(n));
  std::vector<uint8_t> codes;
  if (!median) codes.resize(size_t(n));
  std::vector<Item<D>>* buffer[2] = {&items, &scratch};

  ThreadLocal<SelectBuffers> selectBuffers;  // for the median cut
  std::vector<int64_t> level{0};
  for (int depth = 0; !level.empty(); ++depth) {
    std::vector<SplitResult> splits(level.size());
    ParallelFor(int64_t(level.size()), 1, [&](int64_t b, int64_t e) {
      for (int64_t i = b; i < e; ++i) {
        const PartitionNode& node = tree.nodes[size_t(level[size_t(i)])];
        const int64_t m = node.end - node.begin;
        if (median) {
          if (depth < medianDepth)
            splits[size_t(i)] = SplitMedian(*buffer[depth & 1], *buffer[(depth + 1) & 1], node, selectBuffers);
        } else if (m > params.blockSamples && depth < params.maxDepth) {
          splits[size_t(i)] = SplitOctree(*buffer[depth & 1], *buffer[(depth + 1) & 1], codes, node);
        }
      }
    });
    // Children are appended in parent order, so node indices do not depend on scheduling.
    std::vector<int64_t> next;
    for (size_t i = 0; i < level.size(); ++i) {
      SplitResult& s = splits[i];
      if (s.children.empty()) continue;
      const int64_t parent = level[i];
      tree.nodes[size_t(parent)].firstChild = int64_t(tree.nodes.size());
      tree.nodes[size_t(parent)].childCount = int(s.children.size());
      tree.nodes[size_t(parent)].splitDim = s.splitDim;
      tree.nodes[size_t(parent)].splitValue = s.splitValue;
      for (const ChildSpec& c : s.children) {
        PartitionNode child;
        child.depth = depth + 1;
        child.parent = parent;
        child.begin = c.begin;
        child.end = c.end;
        child.octant = c.octant;
        child.lo = c.lo;
        child.hi = c.hi;
        next.push_back(int64_t(tree.nodes.size()));
        tree.nodes.push_back(child);
      }
    }
    level.swap(next);
  }

  for (size_t i = 0; i < tree.nodes.size(); ++i)
    if (tree.nodes[i].childCount == 0) tree.leaves.push_back(int64_t(i));
  tree.order.resize(size_t(n));
  ParallelFor(int64_t(tree.leaves.size()), 16, [&](int64_t b, int64_t e) {
    for (int64_t l = b; l < e; ++l) {
      const PartitionNode& leaf = tree.nodes[size_t(tree.leaves[size_t(l)])];
      const std::vector<Item<D>>& src = *buffer[leaf.depth & 1];
      for (int64_t i = leaf.begin; i < leaf.end; ++i) tree.order[size_t(i)] = int64_t(src[size_t(i)].index);
    }
  });
  // Leaf ranges are disjoint and laid out depth first, so their begins give tree order.
  std::sort(tree.leaves.begin(), tree.leaves.end(),
            [&](int64_t a, int64_t b) { return tree.nodes[size_t(a)].begin < tree.nodes[size_t(b)].begin; });
  return tree;
}

std::vector<std::vector<int64_t>> LeafLists(const PartitionTree& tree) {
  std::vector<std::vector<int64_t>> r;
  r.reserve(tree.leaves.size());
  for (int64_t l : tree.leaves) {
    const PartitionNode& node = tree.nodes[size_t(l)];
    r.emplace_back(tree.order.begin() + node.begin, tree.order.begin() + node.end);
  }
  return r;
}

}  // namespace

std::string PartitionTypeName(PartitionType t) { return t == PartitionType::Octree ? "octree" : "median"; }
std::string PartitionSpaceName(PartitionSpace s) { return s == PartitionSpace::Space3D ? "3d" : "6d"; }

PartitionType ParsePartitionType(const std::string& name) {
  if (name == "octree") return PartitionType::Octree;
  if (name == "median" || name == "median-cut") return PartitionType::MedianCut;
  throw Error("partition type '{}': expected octree or median", name);
}

PartitionSpace ParsePartitionSpace(const std::string& name) {
  if (name == "3d" || name == "3D") return PartitionSpace::Space3D;
  if (name == "6d" || name == "6D") return PartitionSpace::Space6D;
  throw Error("partition space '{}': expected 3d or 6d", name);
}

void PartitionParams::Validate() const {
  if (blockSamples < 1 || blockSamples > std::numeric_limits<int32_t>::max())
    throw Error("PartitionParams.blockSamples = {}: must be in [1, {}]", blockSamples, std::numeric_limits<int32_t>::max());
  if (!std::isfinite(directionScale) || directionScale < 0)
    throw Error("PartitionParams.directionScale = {}: must be finite and >= 0", directionScale);
  if (maxDepth < 0 || maxDepth > 64) throw Error("PartitionParams.maxDepth = {}: must be in [0, 64]", maxDepth);
}

nlohmann::json PartitionParamsJson(const PartitionParams& p) {
  return {{"partition", PartitionTypeName(p.type)}, {"space", PartitionSpaceName(p.space)},
          {"block_samples", p.blockSamples},        {"direction_scale", p.directionScale},
          {"max_depth", p.maxDepth},                {"seed", p.seed}};
}

std::array<float, 6> PartitionPoint(const Sample& s, double directionFactor) {
  return {s.position.x(),
          s.position.y(),
          s.position.z(),
          float(double(s.direction.x()) * directionFactor),
          float(double(s.direction.y()) * directionFactor),
          float(double(s.direction.z()) * directionFactor)};
}

namespace {

template <typename Position>
double DirectionFactorOf(int64_t n, const Position& position, double directionScale) {
  Vec3d lo = Vec3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (int64_t i = 0; i < n; ++i) {
    const Vec3d p = position(i).template cast<double>();
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double diagonal = n == 0 ? 0.0 : (hi - lo).norm();
  return diagonal > 0 && std::isfinite(diagonal) ? directionScale * diagonal : directionScale;
}

void CheckTreeSize(size_t n) {
  if (n > size_t(std::numeric_limits<uint32_t>::max()))
    throw Error("partition: {} samples in one object; at most {} are supported", n,
                std::numeric_limits<uint32_t>::max());
}

// The tree over stored records (kSampleBytes each): the same as BuildPartitionTree over the
// decoded samples, since positions are stored exactly and PartitionPoint reads the decoded
// direction.
PartitionTree BuildTreeOfRecords(const uint8_t* record, int64_t n, const PartitionParams& params) {
  params.Validate();
  CheckTreeSize(size_t(n));
  auto position = [&](int64_t i) { return EncodedPosition(record + i * kSampleBytes); };
  if (params.space == PartitionSpace::Space3D) {
    return BuildTree<3>(n, [&](int64_t i) {
      const Vec3f p = position(i);
      return std::array<float, 6>{p.x(), p.y(), p.z(), 0.f, 0.f, 0.f};
    }, params, 0.0);
  }
  const double factor = DirectionFactorOf(n, position, params.directionScale);
  return BuildTree<6>(n, [&](int64_t i) { return PartitionPoint(DecodeSample(record + i * kSampleBytes), factor); },
                      params, factor);
}

}  // namespace

double DirectionFactor(const std::vector<Sample>& samples, double directionScale) {
  return DirectionFactorOf(int64_t(samples.size()), [&](int64_t i) { return samples[size_t(i)].position; },
                           directionScale);
}

int MedianCutDepth(int64_t n, int64_t blockSamples) {
  SMOE_CHECK_GE(blockSamples, int64_t(1));
  int depth = 0;
  // ceil(n / 2^L) without overflow: (n - 1) / 2^L + 1 for n > 0.
  while (n > 0 && ((n - 1) >> depth) + 1 > blockSamples) ++depth;
  return depth;
}

PartitionTree BuildPartitionTree(const std::vector<Sample>& samples, const PartitionParams& params) {
  params.Validate();
  CheckTreeSize(samples.size());
  const int64_t n = int64_t(samples.size());
  const double factor = params.space == PartitionSpace::Space6D ? DirectionFactor(samples, params.directionScale) : 0.0;
  auto point = [&](int64_t i) { return PartitionPoint(samples[size_t(i)], factor); };
  if (params.space == PartitionSpace::Space3D) return BuildTree<3>(n, point, params, 0.0);
  return BuildTree<6>(n, point, params, factor);
}

std::vector<std::vector<int64_t>> PartitionOctree(const std::vector<Sample>& samples, const PartitionParams& params) {
  PartitionParams p = params;
  p.type = PartitionType::Octree;
  return LeafLists(BuildPartitionTree(samples, p));
}

std::vector<std::vector<int64_t>> PartitionMedianCut(const std::vector<Sample>& samples, const PartitionParams& params) {
  PartitionParams p = params;
  p.type = PartitionType::MedianCut;
  return LeafLists(BuildPartitionTree(samples, p));
}

namespace {

// A block slot: the leaf-local index of its sample, with kRepeatSlot set for a padding copy.
constexpr uint64_t kRepeatSlot = uint64_t(1) << 63;

// The slots of the block made from a leaf of m samples: padded (without replacement while
// possible: whole rounds of every sample, then a random subset, so no original is repeated more
// than once more than any other) and shuffled (Fisher-Yates). Only the indices move, so the
// samples can be gathered from either their decoded or their stored form.
std::vector<uint64_t> BlockSlots(int64_t m, int objectId, int64_t blockIndex, const PartitionParams& params) {
  SMOE_CHECK_GE(m, int64_t(1));
  const uint64_t seed = SeedFrom(params.seed, uint64_t(int64_t(objectId)), uint64_t(blockIndex));
  std::vector<uint64_t> s(static_cast<size_t>(m));
  for (int64_t i = 0; i < m; ++i) s[size_t(i)] = uint64_t(i);
  if (m < params.blockSamples) {
    Rng rng(seed, kPaddingStream);
    const int64_t pad = params.blockSamples - m, rounds = pad / m, rest = pad % m;
    s.reserve(size_t(params.blockSamples));
    for (int64_t r = 0; r < rounds; ++r)
      for (int64_t i = 0; i < m; ++i) s.push_back(uint64_t(i) | kRepeatSlot);
    std::vector<uint32_t> pick(static_cast<size_t>(m));
    for (int64_t i = 0; i < m; ++i) pick[size_t(i)] = uint32_t(i);
    for (int64_t i = 0; i < rest; ++i) {
      const int64_t j = i + int64_t(rng.UniformInt(uint32_t(m - i)));
      std::swap(pick[size_t(i)], pick[size_t(j)]);
      s.push_back(uint64_t(pick[size_t(i)]) | kRepeatSlot);
    }
  }
  Rng rng(seed, kShuffleStream);
  for (int64_t i = int64_t(s.size()) - 1; i > 0; --i) std::swap(s[size_t(i)], s[rng.UniformInt(uint32_t(i + 1))]);
  return s;
}

// Leaves are made into blocks (make(leaf node, block index)) in parallel batches of ~2M samples
// (memory bound) and handed to emit in tree order; a block depends only on its leaf and seed,
// so batching changes nothing.
template <typename B, typename Make>
void EmitBlocks(const PartitionTree& tree, const PartitionParams& params, const Make& make,
                const std::function<void(B&&)>& emit) {
  constexpr int64_t kBatchSamples = int64_t(1) << 21;
  const int64_t nLeaves = int64_t(tree.leaves.size());
  for (int64_t first = 0; first < nLeaves;) {
    int64_t last = first, batchSamples = 0;
    while (last < nLeaves && (last == first || batchSamples < kBatchSamples)) {
      const PartitionNode& node = tree.nodes[size_t(tree.leaves[size_t(last)])];
      batchSamples += std::max(node.end - node.begin, params.blockSamples);
      ++last;
    }
    std::vector<B> blocks(size_t(last - first));
    ParallelFor(last - first, 1, [&](int64_t b, int64_t e) {
      for (int64_t i = b; i < e; ++i)
        blocks[size_t(i)] = make(tree.nodes[size_t(tree.leaves[size_t(first + i)])], first + i);
    });
    for (B& b : blocks) emit(std::move(b));
    first = last;
  }
}

}  // namespace

Block MakeBlock(std::vector<Sample>&& leaf, int objectId, int64_t blockIndex, const PartitionParams& params) {
  SMOE_CHECK(!leaf.empty());
  const std::vector<uint64_t> slots = BlockSlots(int64_t(leaf.size()), objectId, blockIndex, params);
  Block block;
  block.objectId = objectId;
  block.samples.resize(slots.size());
  for (size_t k = 0; k < slots.size(); ++k) {
    Sample& x = block.samples[k];
    x = leaf[size_t(slots[k] & ~kRepeatSlot)];
    if (slots[k] & kRepeatSlot) x.repeat = true;
    block.bounds.Extend(x.position);
    block.paddingCount += x.repeat ? 1 : 0;
  }
  return block;
}

void PartitionObject(std::vector<Sample>&& samples, int objectId, const PartitionParams& params,
                     const std::function<void(Block&&)>& emit) {
  const PartitionTree tree = BuildPartitionTree(samples, params);
  EmitBlocks<Block>(tree, params, [&](const PartitionNode& node, int64_t blockIndex) {
    std::vector<Sample> leaf;
    leaf.reserve(size_t(node.end - node.begin));
    for (int64_t k = node.begin; k < node.end; ++k) leaf.push_back(samples[size_t(tree.order[size_t(k)])]);
    return MakeBlock(std::move(leaf), objectId, blockIndex, params);
  }, emit);
  std::vector<Sample>().swap(samples);
}

void PartitionEncoded(std::vector<UninitVector<uint8_t>>&& records, int objectId, const PartitionParams& params,
                      const std::function<void(EncodedBlock&&)>& emit) {
  // One contiguous array of records (each chunk released once copied).
  UninitVector<uint8_t> all;
  if (records.size() == 1) {
    all = std::move(records[0]);
  } else {
    size_t bytes = 0;
    for (const UninitVector<uint8_t>& c : records) bytes += c.size();
    all.reserve(bytes);
    for (UninitVector<uint8_t>& c : records) {
      all.insert(all.end(), c.begin(), c.end());
      UninitVector<uint8_t>().swap(c);
    }
  }
  std::vector<UninitVector<uint8_t>>().swap(records);
  SMOE_CHECK_EQ(all.size() % kSampleBytes, size_t(0));
  const int64_t n = int64_t(all.size() / kSampleBytes);
  const uint8_t* record = all.data();
  const PartitionTree tree = BuildTreeOfRecords(record, n, params);
  EmitBlocks<EncodedBlock>(tree, params, [&](const PartitionNode& node, int64_t blockIndex) {
    EncodedBlock e;
    // The leaf's records, gathered once (the only accesses spread over the whole bucket); the
    // block's slots then index this small buffer. The flags become what EncodeSample writes:
    // the repeat bit alone.
    // The reads miss the caches (a bucket is megabytes): each record is prefetched
    // kGatherAhead samples before it is copied, so that several misses are in flight.
    const int64_t m = node.end - node.begin;
    UninitVector<uint8_t> leaf(size_t(m) * kSampleBytes);
    const int64_t* order = tree.order.data() + node.begin;
    constexpr int64_t kGatherAhead = 16;
    for (int64_t k = 0; k < m; ++k) {
      if (k + kGatherAhead < m) __builtin_prefetch(record + order[k + kGatherAhead] * kSampleBytes);
      uint8_t* out = leaf.data() + k * kSampleBytes;
      std::memcpy(out, record + order[k] * kSampleBytes, kSampleBytes);
      out[22] = (EncodedSampleFlags(out) & kSampleFlagRepeat) ? uint8_t(kSampleFlagRepeat) : 0;
      out[23] = 0;
    }
    const std::vector<uint64_t> slots = BlockSlots(m, objectId, blockIndex, params);
    e.info.objectId = objectId;
    e.info.count = int64_t(slots.size());
    e.info.bytes = e.info.count * kSampleBytes;
    e.bytes.resize(size_t(e.info.bytes));
    // Bounds and padding count in locals: through e.info they stayed in memory (the byte stores
    // may alias them), a chain of store-to-load waits per sample.
    Bounds3f bounds;
    int64_t padding = 0;
    for (size_t k = 0; k < slots.size(); ++k) {
      uint8_t* out = e.bytes.data() + k * kSampleBytes;
      std::memcpy(out, leaf.data() + (slots[k] & ~kRepeatSlot) * kSampleBytes, kSampleBytes);
      if (slots[k] & kRepeatSlot) out[22] = uint8_t(kSampleFlagRepeat);
      const Vec3f p = EncodedPosition(out);
      if (!p.allFinite()) {
        e.error = fmt::format("sample {} has a non-finite position", k);
        return e;
      }
      bounds.Extend(p);
      padding += out[22] & kSampleFlagRepeat;
    }
    e.info.bounds = bounds;
    e.info.paddingCount = padding;
    e.info.checksum = BlockChecksum(kSamplesVersion, e.bytes.data(), e.bytes.size());
    return e;
  }, emit);
}

std::vector<Block> PartitionObject(std::vector<Sample>&& samples, int objectId, const PartitionParams& params) {
  std::vector<Block> blocks;
  PartitionObject(std::move(samples), objectId, params, [&](Block&& b) { blocks.push_back(std::move(b)); });
  return blocks;
}

}  // namespace smoe
