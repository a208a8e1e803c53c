// A COLMAP model (io/colmap.cpp) beside images/view0..2.png (8x6): the first byte picks text or
// binary (its lowest bit), then [u16 little-endian n][n bytes of cameras][images]; points3D is
// absent. What is returned must satisfy CheckDataset.
#include <filesystem>

#include "fuzz_util.h"
#include "smoe/io/dataset.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 3) return 0;
  static const std::string dir = [] {
    const std::string d = smoe::fuzz::FreshFolder("colmap");
    smoe::fuzz::WriteTinyViews(d + "/images", 3, 8, 6);
    std::filesystem::create_directories(d + "/sparse/0");
    return d;
  }();
  const std::string ext = data[0] & 1 ? ".bin" : ".txt";
  const size_t n = std::min<size_t>(size - 3, size_t(data[1]) | size_t(data[2]) << 8);
  for (const char* stem : {"cameras", "images"})
    for (const char* e : {".bin", ".txt"}) std::filesystem::remove(dir + "/sparse/0/" + stem + e);
  smoe::fuzz::WriteInput("colmap/sparse/0/cameras" + ext, data + 3, n);
  smoe::fuzz::WriteInput("colmap/sparse/0/images" + ext, data + 3 + n, size - 3 - n);
  smoe::fuzz::Guarded([&] { smoe::fuzz::CheckDataset(smoe::ReadDataset(dir, /*requireImages=*/true)); });
  return 0;
}
