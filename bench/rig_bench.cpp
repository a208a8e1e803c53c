// Rig creation speed: RigPoses for 1,000,000 viewpoints of the sphere (Fibonacci lattice),
// random, cylinder and plane rigs, against the 0.789 s the Blender add-on needs for a
// million-camera configuration (De Pauw 2020, thesis section 5.1.1); and MakeRig for 10,000
// cameras, which adds the per-frame strings and data-set structs.
#include <benchmark/benchmark.h>

#include "smoe/capture/rig.h"
#include "smoe/core/error.h"
#include "smoe/core/parallel.h"

namespace smoe {
namespace {

RigParams MillionCameraRig(RigType type) {
  RigParams p;
  p.type = type;
  p.inward = true;
  p.rotationDeg = Vec3d(10, 20, 30);
  p.center = Vec3d(0.1, 0.2, 0.3);
  switch (type) {
    case RigType::Sphere:
    case RigType::Random:
    case RigType::Orbit: p.count = 1000000; break;
    case RigType::Cylinder: p.rings = 1000, p.perRing = 1000; break;
    case RigType::Plane:
    case RigType::Cuboid: p.gridX = p.gridY = 1000; break;
  }
  return p;
}

void BM_RigPoses(benchmark::State& state, RigType type) {
  SetQuiet(true);
  const RigParams p = MillionCameraRig(type);
  ThreadLimit threads(int(state.range(0)));
  for (auto _ : state) {
    auto poses = RigPoses(p, std::nullopt, false);
    benchmark::DoNotOptimize(poses.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * 1000000);
}

void BM_MakeRig(benchmark::State& state) {
  SetQuiet(true);
  RigParams p;
  p.type = RigType::Sphere;
  p.count = 10000;
  p.inward = true;
  for (auto _ : state) {
    Dataset ds = MakeRig(p);
    benchmark::DoNotOptimize(ds.frames.data());
  }
  state.SetItemsProcessed(state.iterations() * 10000);
}

// Arg: worker threads (0 = all cores).
BENCHMARK_CAPTURE(BM_RigPoses, sphere_fibonacci, RigType::Sphere)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_RigPoses, random, RigType::Random)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_RigPoses, cylinder, RigType::Cylinder)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_RigPoses, plane, RigType::Plane)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MakeRig)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace smoe

BENCHMARK_MAIN();
