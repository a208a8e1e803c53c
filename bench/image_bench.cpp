// PNG decoding as preprocessing does it: ReadPngRgb8 (libdeflate, then the PNG filters reversed
// in png.cpp) of a 512x512 8-bit RGB image, the size of BENCHMARKS.md's preprocessing views. The
// image is smooth shading with a little noise, written by WritePng8 (libpng's adaptive filter
// choice), so that its rows use a mix of the five filter types as rendered views do.
#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "smoe/core/rng.h"
#include "smoe/io/image.h"

namespace smoe {
namespace {

const std::string& TestImage() {
  static const std::string path = [] {
    const std::string p = (std::filesystem::temp_directory_path() / "smoe-image-bench.png").string();
    const int w = 512, h = 512;
    std::vector<uint8_t> rgb(size_t(w) * h * 3);
    Rng rng(3);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int c = 0; c < 3; ++c) {
          const double shade = 0.5 + 0.4 * std::sin(0.013 * x * (c + 1)) * std::cos(0.017 * y);
          const double v = 255 * shade + 6 * (rng.Uniform() - 0.5);
          rgb[(size_t(y) * w + x) * 3 + size_t(c)] = uint8_t(std::clamp(v, 0.0, 255.0));
        }
    WritePng8(p, w, h, 3, rgb);
    return p;
  }();
  return path;
}

void BM_ReadPngRgb8(benchmark::State& state) {
  const std::string& path = TestImage();
  UninitVector<uint8_t> rgb;
  int w = 0, h = 0;
  for (auto _ : state) {
    if (!ReadPngRgb8(path, w, h, rgb)) state.SkipWithError("not read as 8-bit RGB");
    benchmark::DoNotOptimize(rgb.data());
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * w * h);
  state.SetLabel("512x512 RGB");
}
BENCHMARK(BM_ReadPngRgb8)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace smoe

BENCHMARK_MAIN();
