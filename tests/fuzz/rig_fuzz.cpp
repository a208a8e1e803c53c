// A RIG.json given as a file (capture --rig, render --dataset): ReadDataset on the file itself,
// which tells the add-on's lightfield.json from a transforms.json by content; what is returned
// must satisfy CheckDataset.
#include "fuzz_util.h"
#include "smoe/io/dataset.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = smoe::fuzz::WriteInput("RIG.json", data, size);
  smoe::fuzz::Guarded([&] { smoe::fuzz::CheckDataset(smoe::ReadDataset(path, /*requireImages=*/false)); });
  return 0;
}
