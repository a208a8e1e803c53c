#pragma once
// The parts of smoe proxy (proxy.h) that proxy.cpp (MakeProxy) puts together: welding and
// normals (proxy_weld.cpp), decimation (proxy_decimate.cpp, the only file with OpenMesh's mesh
// processing), oriented boxes (proxy_box.cpp) and noise (proxy_noise.cpp); the Hausdorff
// distance is hausdorff.cpp. Not installed: only src/preprocess/ includes it.
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/core/math.h"
#include "smoe/scene/scene.h"

namespace smoe::proxy_detail {

// Vertices welded by position.
struct Weld {
  std::vector<Vec3d> points;       // Representative position (first vertex met), first-appearance order.
  std::vector<uint32_t> pointOf;   // Per vertex.
};

Weld WeldVertices(const std::vector<Vec3f>& positions);

// Area-weighted vertex normals (the sum of unnormalised face normals). groupOf maps vertices
// that share a normal to one group (welded position, or the vertex itself for flat faces).
void ComputeNormals(TriangleMesh& m, const std::vector<uint32_t>& groupOf, size_t nGroups);

void ComputeWeldedNormals(TriangleMesh& m);

void ComputeFlatNormals(TriangleMesh& m);

// Bad input throws before any work starts, so the parallel part never meets it.
void CheckMesh(const TriangleMesh& m, const std::string& label);

// The mesh decimated to about targetFaces faces (proxy_decimate.cpp); what could not be kept
// is appended to warnings, naming `label`.
TriangleMesh Decimate(const TriangleMesh& in, size_t targetFaces, const std::string& label,
                      std::vector<std::string>& warnings);

// The mesh's smallest oriented bounding box over the candidate frames (proxy_box.cpp), each side
// at least minThickness thick.
TriangleMesh OrientedBox(const TriangleMesh& in, double minThickness);

// Every welded position moves by sigma * N(0, 1) along its area-weighted normal (a random unit
// direction where the normal is undefined), so split vertices move together.
void Displace(TriangleMesh& m, double sigma, uint64_t seed);

}  // namespace smoe::proxy_detail
