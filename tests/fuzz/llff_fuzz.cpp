// LLFF's poses_bounds.npy (io/llff.cpp) beside images/view0.png .. view2.png (8x6): the .npy
// header and its rows; what is returned must satisfy CheckDataset.
#include "fuzz_util.h"
#include "smoe/io/dataset.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string dir = [] {
    const std::string d = smoe::fuzz::FreshFolder("llff");
    smoe::fuzz::WriteTinyViews(d + "/images", 3, 8, 6);
    return d;
  }();
  smoe::fuzz::WriteInput("llff/poses_bounds.npy", data, size);
  smoe::fuzz::Guarded([&] { smoe::fuzz::CheckDataset(smoe::ReadDataset(dir, /*requireImages=*/true)); });
  return 0;
}
