// The IDLab add-on's lightfield.json (io/lightfield.cpp), read as a folder without its EXR views
// (the poses and the rig are what is parsed); what is returned must satisfy CheckDataset.
#include "fuzz_util.h"
#include "smoe/io/dataset.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string dir = smoe::fuzz::FreshFolder("lightfield");
  smoe::fuzz::WriteInput("lightfield/lightfield.json", data, size);
  smoe::fuzz::Guarded([&] { smoe::fuzz::CheckDataset(smoe::ReadDataset(dir, /*requireImages=*/false)); });
  return 0;
}
