// SMoE regression kernels: one object of K kernels on a plane (kernels spread over a 2 m square,
// directions in the upper hemisphere), evaluated at tiles of 64 coherent points, with the three
// evaluation paths: every kernel (kObject), BVH culling (kBvh) with and without the Lambertian
// fallback. Counters: kernel evaluations per point, and ns per kernel-point evaluation.
#include <benchmark/benchmark.h>

#include <cmath>

#include "smoe/core/rng.h"
#include "smoe/model/regression.h"

namespace smoe {
namespace {

std::vector<Kernel> PlaneKernels(int K, uint64_t seed) {
  Rng rng(seed);
  std::vector<Kernel> ks(K);
  const double spacing = 2.0 / std::sqrt(double(K));
  for (Kernel& k : ks) {
    k.prior = 1.0 / K;
    k.mean << 2 * rng.UniformDouble() - 1, 0, 2 * rng.UniformDouble() - 1, 0, 1, 0, rng.UniformDouble(),
        rng.UniformDouble(), rng.UniformDouble();
    Vec3d d(rng.Normal() * 0.5, 1, rng.Normal() * 0.5);
    k.mean.segment<3>(3) = d.normalized();
    k.cov = Mat9d::Zero();
    for (int i : {0, 2}) k.cov(i, i) = spacing * spacing;
    k.cov(1, 1) = 1e-6;
    for (int i = 3; i < 6; ++i) k.cov(i, i) = 0.09;
    for (int i = 6; i < 9; ++i) k.cov(i, i) = 0.01;
    k.cov(6, 0) = k.cov(0, 6) = 0.3 * spacing * 0.1;
    k.cov(7, 4) = k.cov(4, 7) = 0.3 * 0.3 * 0.1;
  }
  return ks;
}

void Run(benchmark::State& state, CullMode cull, bool lamb) {
  const int K = static_cast<int>(state.range(0));
  RegressionParams p;
  p.cull = cull;
  p.lambertianFallback = lamb;
  const PreparedObject obj = PrepareObject(PlaneKernels(K, 1), p);
  Rng rng(2);
  constexpr int kTiles = 64, kN = 64;
  std::vector<std::vector<float>> tiles(kTiles, std::vector<float>(6 * kN));
  for (auto& t : tiles) {
    const double x0 = 2 * rng.UniformDouble() - 1, z0 = 2 * rng.UniformDouble() - 1;
    for (int i = 0; i < kN; ++i) {
      const double x = x0 + 0.004 * (i % 8), z = z0 + 0.004 * (i / 8);
      const Vec3d d = Vec3d(0.3, 1, 0.2).normalized();
      const double u[6] = {x, 0, z, d[0], d[1], d[2]};
      for (int j = 0; j < 6; ++j) t[j * kN + i] = static_cast<float>(u[j]);
    }
  }
  std::vector<float> rgb(3 * kN);
  RegressionStats st;
  RegressionScratch scratch;  // as a renderer's thread keeps it
  for (auto _ : state) {
    for (const auto& t : tiles) {
      EvaluateObject(obj, PointsSoA{t.data(), kN, kN}, p, Vec3f::Zero(), rgb.data(), &st, &scratch);
      benchmark::DoNotOptimize(rgb.data());
    }
  }
  state.counters["kernels_per_point"] = double(st.kernelEvals) / double(st.points);
  state.counters["ns_per_eval"] =
      benchmark::Counter(double(st.kernelEvals) / double(state.iterations()), benchmark::Counter::kIsRate |
                                                                                  benchmark::Counter::kInvert);
  state.counters["ns_per_eval"] = benchmark::Counter(
      double(st.kernelEvals) * 1e-9 / double(state.iterations()),
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
  state.SetItemsProcessed(state.iterations() * kTiles * kN);
}

void BM_RegressionObject(benchmark::State& s) { Run(s, CullMode::kObject, false); }
void BM_RegressionBvh(benchmark::State& s) { Run(s, CullMode::kBvh, false); }
void BM_RegressionBvhLambertian(benchmark::State& s) { Run(s, CullMode::kBvh, true); }
BENCHMARK(BM_RegressionObject)->Arg(1024)->Arg(4096)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RegressionBvh)->Arg(1024)->Arg(4096)->Arg(16384)->Arg(65536)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RegressionBvhLambertian)->Arg(4096)->Arg(16384)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace smoe

BENCHMARK_MAIN();
