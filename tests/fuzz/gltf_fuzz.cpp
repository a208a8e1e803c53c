// glTF and GLB (scene/gltf.cpp): the bytes as a .glb when they begin with the GLB magic, else as
// a .gltf; a loaded scene must satisfy CheckScene.
#include "fuzz_util.h"
#include "smoe/scene/gltf.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const bool glb = size >= 4 && data[0] == 'g' && data[1] == 'l' && data[2] == 'T' && data[3] == 'F';
  const std::string path = smoe::fuzz::WriteInput(glb ? "input.glb" : "input.gltf", data, size);
  smoe::fuzz::Guarded([&] { smoe::fuzz::CheckScene(smoe::LoadGltf(path)); });
  return 0;
}
