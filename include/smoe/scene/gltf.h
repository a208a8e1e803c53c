#pragma once
/// glTF 2.0 reading and writing (.gltf with external or embedded buffers, .glb). The only
/// files that include tinygltf are src/scene/gltf.cpp (read) and src/scene/gltf_write.cpp (write).
#include <string>

#include "smoe/scene/scene.h"

namespace smoe {

/// Loads every triangle primitive (strips and fans converted to lists) of every mesh node of
/// the default scene (else scene 0, else all root nodes), flattened to world space; also the
/// KHR_lights_punctual lights and cameras of that scene, and base colour, metallic-roughness
/// and emissive textures as RGBA8. Duplicate object paths get "#2", "#3"... (warned). Throws
/// smoe::Error (one line, naming the file and the element: mesh, primitive, accessor, node,
/// material, texture, image) for anything it cannot load faithfully; never reads out of bounds.
/// Refused before parsing: anything but a regular file, files of 4 GiB or more, JSON nested
/// deeper than 128 levels, and indices or offsets that are not non-negative integers; after:
/// node hierarchies deeper than 1000 levels and (without scenes) nodes on a cycle.
Scene LoadGltf(const std::string& path);

/// Writes the scene as glTF (binary when path ends in .glb, else .gltf with data: URIs; both
/// self-contained) atomically. Node names rebuild the object paths (a node per path component,
/// identity transforms, world-space meshes), so LoadGltf(SaveGltf(s)) has the same object
/// paths (object order may change), vertex data, materials, textures (as PNG), lights and
/// cameras. Throws smoe::Error naming the object for inconsistent meshes or duplicate paths.
void SaveGltf(const Scene& scene, const std::string& path);

}  // namespace smoe
