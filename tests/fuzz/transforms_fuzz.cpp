// transforms.json (io/dataset.cpp) in a folder that holds images/view0.png .. view3.png (8x6):
// read with every file check (as preprocess does) and without (as a RIG.json is); what is
// returned must satisfy CheckDataset.
#include "fuzz_util.h"
#include "smoe/io/dataset.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string dir = [] {
    const std::string d = smoe::fuzz::FreshFolder("transforms");
    smoe::fuzz::WriteTinyViews(d + "/images", 4, 8, 6);
    return d;
  }();
  smoe::fuzz::WriteInput("transforms/transforms.json", data, size);
  smoe::fuzz::Guarded([&] { smoe::fuzz::CheckDataset(smoe::ReadDataset(dir, /*requireImages=*/true)); });
  smoe::fuzz::Guarded([&] { smoe::fuzz::CheckDataset(smoe::ReadDataset(dir, /*requireImages=*/false)); });
  return 0;
}
