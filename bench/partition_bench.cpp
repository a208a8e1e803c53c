// Partition time of the median-cut tree vs the octree, 3-D and 6-D, on 1M and 4M synthetic
// surface samples: a unit sphere and the plane y = -1 (|x|, |z| <= 2), with directions uniform in
// the hemisphere around the normal (what an inward rig reprojects to). BM_PartitionTree times
// the tree alone; BM_PartitionObject also pads, shuffles and gathers the blocks.
#include <benchmark/benchmark.h>

#include <cmath>
#include <map>

#include "smoe/core/rng.h"
#include "smoe/preprocess/partition.h"
#include "smoe/io/samples.h"

namespace smoe {
namespace {

std::vector<Sample> SurfaceSamples(int64_t n, uint64_t seed) {
  Rng rng(seed);
  std::vector<Sample> out(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    Sample& s = out[size_t(i)];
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
    s.color = Vec3f(rng.Uniform(), rng.Uniform(), rng.Uniform());
  }
  return out;
}

// Generated once per size: the 4M set takes a while.
const std::vector<Sample>& Data(int64_t n) {
  static std::map<int64_t, std::vector<Sample>> cache;
  auto it = cache.find(n);
  if (it == cache.end()) it = cache.emplace(n, SurfaceSamples(n, 1)).first;
  return it->second;
}

PartitionParams ParamsOf(const benchmark::State& state) {
  PartitionParams p;
  p.type = state.range(0) == 0 ? PartitionType::MedianCut : PartitionType::Octree;
  p.space = state.range(1) == 3 ? PartitionSpace::Space3D : PartitionSpace::Space6D;
  p.blockSamples = 4096;
  return p;
}

void Label(benchmark::State& state, const PartitionParams& p, int64_t leaves) {
  state.SetLabel(PartitionTypeName(p.type) + " " + PartitionSpaceName(p.space) + ", " + std::to_string(leaves) + " blocks");
  state.SetItemsProcessed(state.iterations() * state.range(2));
}

void BM_PartitionTree(benchmark::State& state) {
  const std::vector<Sample>& samples = Data(state.range(2));
  const PartitionParams p = ParamsOf(state);
  int64_t leaves = 0;
  for (auto _ : state) {
    const PartitionTree tree = BuildPartitionTree(samples, p);
    leaves = int64_t(tree.leaves.size());
    benchmark::DoNotOptimize(tree.order.data());
  }
  Label(state, p, leaves);
}

void BM_PartitionObject(benchmark::State& state) {
  const std::vector<Sample>& samples = Data(state.range(2));
  const PartitionParams p = ParamsOf(state);
  int64_t leaves = 0;
  for (auto _ : state) {
    state.PauseTiming();
    std::vector<Sample> copy = samples;  // PartitionObject consumes its input
    state.ResumeTiming();
    const std::vector<Block> blocks = PartitionObject(std::move(copy), 0, p);
    leaves = int64_t(blocks.size());
    benchmark::DoNotOptimize(blocks.data());
  }
  Label(state, p, leaves);
}

// What preprocessing runs per bucket: the median-cut tree over the stored form, then the blocks
// gathered from it, padded, shuffled and checksummed (PartitionEncoded), on one bucket of the
// in-memory cap (256k samples) or of an out-of-core bucket at --memory 256M (~1M at most).
void BM_PartitionEncoded(benchmark::State& state) {
  const std::vector<Sample>& samples = Data(state.range(0));
  PartitionParams p;
  p.blockSamples = 4096;
  UninitVector<uint8_t> records(samples.size() * kSampleBytes);
  EncodeSamples(samples.data(), samples.size(), records.data());
  int64_t blocks = 0;
  for (auto _ : state) {
    state.PauseTiming();
    std::vector<UninitVector<uint8_t>> copy(1, records);  // PartitionEncoded consumes its input
    state.ResumeTiming();
    blocks = 0;
    PartitionEncoded(std::move(copy), 0, p, [&](EncodedBlock&& b) {
      benchmark::DoNotOptimize(b.bytes.data());
      ++blocks;
    });
  }
  state.SetLabel("median 3d, " + std::to_string(blocks) + " blocks");
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_PartitionEncoded)->Arg(int64_t(1) << 18)->Arg(int64_t(1) << 20)->ArgName("samples")
    ->Unit(benchmark::kMillisecond)->UseRealTime();

// Args: type (0 = median cut, 1 = octree), space (3 or 6), samples.
void Args(benchmark::internal::Benchmark* b) {
  for (int64_t n : {int64_t(1) << 20, int64_t(1) << 22})
    for (int64_t space : {3, 6})
      for (int64_t type : {0, 1}) b->Args({type, space, n});
  b->ArgNames({"octree", "dims", "samples"})->Unit(benchmark::kMillisecond)->UseRealTime();
}

BENCHMARK(BM_PartitionTree)->Apply(Args);
BENCHMARK(BM_PartitionObject)->Apply(Args);

}  // namespace
}  // namespace smoe

BENCHMARK_MAIN();
