// OBJ, PLY, STL and OFF through OpenMesh (scene/mesh_io.cpp): the first byte picks the extension
// (its value mod 4), the rest is the file; a loaded scene must satisfy CheckScene.
#include "fuzz_util.h"
#include "smoe/scene/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const char* kNames[4] = {"input.obj", "input.ply", "input.stl", "input.off"};
  const std::string path = smoe::fuzz::WriteInput(kNames[data[0] % 4], data + 1, size - 1);
  smoe::fuzz::Guarded([&] { smoe::fuzz::CheckScene(smoe::LoadMeshFile(path)); });
  return 0;
}
