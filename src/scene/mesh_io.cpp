// OBJ, PLY, STL and OFF meshes through OpenMesh's IO (conventions in mesh_io.h).
// In: a mesh file; out: a one-object Scene. Serial.
#include "smoe/scene/mesh_io.h"

// GCC 12 reports -Wmaybe-uninitialized inside OpenMesh's property vectors (VectorT's
// default constructor leaves its values unset by design); the warning is about OpenMesh, not
// this file.
#if !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
// OpenMesh's readers register themselves when MeshIO.hh is included before a mesh kernel.
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <cmath>
#include <filesystem>
#include <mutex>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "mesh_check.h"

namespace smoe {
namespace {
using OmMesh = OpenMesh::TriMesh_ArrayKernelT<>;

// OpenMesh reports parse problems on its global omerr/omlog streams (to std::cerr), a line per
// problem and sometimes thousands; smoe's one-line error replaces them, so the streams are
// silenced while a mesh is read (disable(), not disconnect(): OpenMesh 9.0 leaks a target it
// disconnects). They are global, so reads are serialised.
class QuietOpenMesh {
 public:
  QuietOpenMesh() : lock_(Mutex()) {
    for (auto* s : {&omerr(), &omlog(), &omout()}) s->disable();
  }
  ~QuietOpenMesh() {
    for (auto* s : {&omerr(), &omlog(), &omout()}) s->enable();
  }

 private:
  static std::mutex& Mutex() {
    static std::mutex m;
    return m;
  }
  std::lock_guard<std::mutex> lock_;
};

}  // namespace

bool IsMeshFile(const std::string& path) {
  const std::string ext = LowerExtension(path);
  return ext == ".obj" || ext == ".ply" || ext == ".stl" || ext == ".off";
}

Scene LoadMeshFile(const std::string& path) {
  if (!IsMeshFile(path)) throw Error("{}: not an OBJ, PLY, STL or OFF file (by its extension)", path);
  RequireRegularFile(path);
  OmMesh om;
  om.request_vertex_normals();
  // OpenMesh's readers abort or hang on some malformed files: each is checked first.
  const std::string ext = LowerExtension(path);
  if (ext == ".obj") mesh_check::CheckObj(path);
  if (ext == ".ply") mesh_check::CheckPly(path);
  if (ext == ".stl") mesh_check::CheckStl(path);
  if (ext == ".off") mesh_check::CheckOff(path);
  OpenMesh::IO::Options opt = OpenMesh::IO::Options::VertexNormal;
  bool ok = false;
  {
    QuietOpenMesh quiet;
    try {
      ok = OpenMesh::IO::read_mesh(om, path, opt);
    } catch (const std::exception& e) {
      throw Error("{}: cannot read the mesh: {}", path, e.what());
    }
  }
  if (!ok) throw Error("{}: cannot read the mesh (OpenMesh could not parse it as {})", path, LowerExtension(path).substr(1));
  if (om.n_faces() == 0) throw Error("{}: the mesh has no faces", path);
  // Normals as read only when the format has vertex normals (STL has facet normals only, which
  // OpenMesh does not turn into vertex normals) and every one is a unit vector; else all are
  // computed. OpenMesh's vertex normal is the sum of the unnormalised face normals: area weighted.
  bool readNormals = opt.check(OpenMesh::IO::Options::VertexNormal) && LowerExtension(path) != ".stl";
  for (const auto v : om.vertices()) {
    if (!readNormals) break;
    const auto n = om.normal(v);
    const float len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    readNormals = std::isfinite(len) && len > 0.5f && len < 2.f;
  }
  if (!readNormals) {
    om.request_face_normals();
    om.update_normals();
  }
  Object o;
  o.path = std::filesystem::path(path).stem().string();
  if (o.path.empty()) o.path = "mesh";
  TriangleMesh& m = o.mesh;
  m.positions.reserve(om.n_vertices());
  for (const auto v : om.vertices()) {
    const auto p = om.point(v);
    const Vec3f q(p[0], p[1], p[2]);
    if (!q.allFinite()) throw Error("{}: vertex {} ({}, {}, {}) is not finite", path, v.idx(), p[0], p[1], p[2]);
    m.positions.push_back(q);
    const auto n = om.normal(v);
    Vec3f nn(n[0], n[1], n[2]);
    const float len = nn.norm();
    m.normals.push_back(len > 0 && std::isfinite(len) ? Vec3f(nn / len) : Vec3f(0, 0, 1));
  }
  for (const auto f : om.faces()) {
    for (const auto v : om.fv_range(f)) m.indices.push_back(uint32_t(v.idx()));
    m.triangleMaterial.push_back(-1);
  }
  if (m.indices.size() != 3 * m.triangleMaterial.size()) throw Error("{}: a face is not a triangle after splitting", path);
  Scene s;
  s.sourcePath = path;
  s.objects.push_back(std::move(o));
  return s;
}

}  // namespace smoe
