#pragma once
/// Meshes in the formats people have besides glTF: OBJ, PLY, STL and OFF, read by OpenMesh's IO
/// (src/scene/mesh_io.cpp is the only file that includes it). A file is one object, named by the
/// file's stem; polygons are split into triangles, vertex normals are read when the file has
/// them and area-weighted otherwise; there are no materials or textures (the proxy tools and the
/// renderers need none).
#include <string>

#include "smoe/scene/scene.h"

namespace smoe {

/// True for the extensions LoadMeshFile reads (.obj, .ply, .stl, .off; any case).
bool IsMeshFile(const std::string& path);

/// Throws smoe::Error naming the file when it is not a regular file, cannot be parsed, has no
/// triangles or has a non-finite vertex.
Scene LoadMeshFile(const std::string& path);

}  // namespace smoe
