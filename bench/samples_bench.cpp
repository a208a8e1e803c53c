// Sample encoding (the stored 24-byte form of samples.cpp): every preprocessed sample is encoded
// once, when its view is reprojected (EncodeBlock encodes the blocks of other writers), and
// decoded when the fitter or the point renderer reads its block. Random unit directions ("random": a new octahedral cell and fold each
// time, the worst case for branch prediction) and directions that already lie on the lattice
// ("decoded": what re-encoding a read-back sample sees). EncodeSample is EncodeSamples of one.
#include <benchmark/benchmark.h>

#include <vector>

#include "smoe/core/rng.h"
#include "smoe/io/samples.h"

namespace smoe {
namespace {

std::vector<Sample> RandomSamples(int n, bool decoded) {
  Rng rng(7);
  std::vector<Sample> out(static_cast<size_t>(n));
  uint8_t bytes[kSampleBytes];
  for (Sample& s : out) {
    s.position = Vec3f(rng.Uniform(), rng.Uniform(), rng.Uniform());
    s.direction = Vec3f(float(rng.Normal()), float(rng.Normal()), float(rng.Normal())).normalized();
    s.color = Vec3f(rng.Uniform(), rng.Uniform(), rng.Uniform());
    if (decoded) {
      EncodeSample(s, bytes);
      s = DecodeSample(bytes);
    }
  }
  return out;
}

void BM_EncodeSample(benchmark::State& state) {
  const std::vector<Sample> samples = RandomSamples(1 << 16, state.range(0) != 0);
  std::vector<uint8_t> out(samples.size() * kSampleBytes);
  for (auto _ : state) {
    for (size_t i = 0; i < samples.size(); ++i) EncodeSample(samples[i], out.data() + i * kSampleBytes);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(samples.size()));
  state.SetLabel(state.range(0) ? "decoded" : "random");
}
BENCHMARK(BM_EncodeSample)->Arg(0)->Arg(1);

// The same samples through EncodeSamples (directions encoded side by side, as preprocessing and
// EncodeBlock do): the same bytes, per sample.
void BM_EncodeSamples(benchmark::State& state) {
  const std::vector<Sample> samples = RandomSamples(1 << 16, state.range(0) != 0);
  std::vector<uint8_t> out(samples.size() * kSampleBytes);
  for (auto _ : state) {
    EncodeSamples(samples.data(), samples.size(), out.data());
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(samples.size()));
  state.SetLabel(state.range(0) ? "decoded" : "random");
}
BENCHMARK(BM_EncodeSamples)->Arg(0)->Arg(1);

void BM_DecodeSample(benchmark::State& state) {
  const std::vector<Sample> samples = RandomSamples(1 << 16, false);
  std::vector<uint8_t> bytes(samples.size() * kSampleBytes);
  for (size_t i = 0; i < samples.size(); ++i) EncodeSample(samples[i], bytes.data() + i * kSampleBytes);
  std::vector<Sample> out(samples.size());
  for (auto _ : state) {
    for (size_t i = 0; i < samples.size(); ++i) out[i] = DecodeSample(bytes.data() + i * kSampleBytes);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(samples.size()));
}
BENCHMARK(BM_DecodeSample);

}  // namespace
}  // namespace smoe

BENCHMARK_MAIN();
