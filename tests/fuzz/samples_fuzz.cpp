// A SAMPLES folder (io/samples.cpp): the input is [u16 little-endian n][n bytes of
// index.json][blocks-000.bin]. The index is read, then every block whole (checksummed), as a
// one-sample prefix and as a window (both unverified); samples returned must be finite, with
// colours in [0, 1], unit directions and unit or zero normals.
#include <cmath>

#include "fuzz_util.h"
#include "smoe/io/samples.h"

namespace {
void CheckSamples(const std::vector<smoe::Sample>& samples) {
  for (const smoe::Sample& s : samples) {
    smoe::fuzz::Expect(s.position.allFinite() && s.direction.allFinite() && s.color.allFinite() && s.normal.allFinite(),
                       "a decoded sample is not finite");
    smoe::fuzz::Expect(s.color.minCoeff() >= 0.f && s.color.maxCoeff() <= 1.f, "a decoded colour is outside [0, 1]");
    smoe::fuzz::Expect(std::abs(s.direction.norm() - 1.f) < 1e-3f, "a decoded direction is not unit");
    const float n = s.normal.norm();
    smoe::fuzz::Expect(n == 0.f || std::abs(n - 1.f) < 1e-3f, "a decoded normal is neither unit nor zero");
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 2) return 0;
  const size_t n = std::min<size_t>(size - 2, size_t(data[0]) | size_t(data[1]) << 8);
  const std::string dir = smoe::fuzz::FreshFolder("samples");
  smoe::fuzz::WriteInput("samples/index.json", data + 2, n);
  smoe::fuzz::WriteInput("samples/blocks-000.bin", data + 2 + n, size - 2 - n);
  smoe::fuzz::Guarded([&] {
    const smoe::SamplesIndex index = smoe::ReadSamplesIndex(dir);
    for (int b = 0; b < int(index.blocks.size()) && b < 64; ++b) {
      smoe::fuzz::Guarded([&] { CheckSamples(smoe::ReadBlock(dir, index, b).samples); });
      smoe::fuzz::Guarded([&] { CheckSamples(smoe::ReadBlock(dir, index, b, 1).samples); });
      smoe::fuzz::Guarded([&] { CheckSamples(smoe::ReadBlockSamples(dir, index, b, 1, 3)); });
    }
  });
  return 0;
}
