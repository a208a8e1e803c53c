#pragma once
/// glTF 2.0 reading and writing (.gltf with external or embedded buffers, .glb). The only
/// files that include tinygltf are src/scene/gltf.cpp (read) and src/scene/gltf_write.cpp (write).
#include <string>

#include "smoe/scene/scene.h"

namespace smoe {

/// Loads every triangle primitive of every mesh node of the default scene (or all root nodes
/// when none is set), flattened to world space. Throws smoe::Error naming the file and the
/// element (mesh, primitive, accessor, node) for anything it cannot load faithfully.
Scene LoadGltf(const std::string& path);

/// Writes the scene as glTF (binary when path ends in .glb) atomically. Node names rebuild
/// the object paths (a node per path component, identity transforms, world-space meshes),
/// so LoadGltf(SaveGltf(s)) has the same object paths. Materials, textures (as PNG), lights
/// and cameras are kept.
void SaveGltf(const Scene& scene, const std::string& path);

}  // namespace smoe
