// smoe proxy: approximate geometry for ray casting that keeps every object's path.
// In: a Scene (world space) and ProxyParams. Out: a Scene with the same objects in the same
// order whose meshes are
//  - decimated with OpenMesh's DecimaterT by halfedge collapses ordered by the quadric error
//    metric with boundary constraints (Garland and Heckbert 1997, "Surface Simplification
//    Using Quadric Error Metrics", SIGGRAPH, sections 5 and 6.1), with OpenMesh's
//    normal-flipping guard, on a mesh whose vertices are welded by position (glTF splits
//    vertices at uv seams and hard edges; welding keeps the surface closed). uv seams and
//    material borders are soft constraints (a collapse across one costs a fixed displacement),
//    per-face materials survive as face properties, and each output corner takes the uv0/uv1
//    of an input vertex at its position (the choice of smallest uv perimeter);
//  - or replaced by oriented bounding boxes whose axes are the eigenvectors of the covariance
//    of the surface (uniform density over the triangles, Gottschalk, Lin and Manocha 1996,
//    "OBBTree", SIGGRAPH, section 4), with a few face-normal frames as further candidates for
//    surfaces whose covariance is isotropic (a cube), keeping the smallest box;
//  - then displaced along their area-weighted vertex normals by Gaussian noise, one draw per
//    welded position so that no crack opens.
// Hausdorff distances sample both surfaces uniformly by area (Osada, Funkhouser, Chazelle and
// Dobkin 2002, "Shape Distributions", eq. 1) and find exact nearest points on the other mesh's
// triangles (Ericson 2005, "Real-Time Collision Detection", 5.1.5) through a median-split BVH.
// This is the only file that includes OpenMesh's mesh processing (its IO: scene/mesh_io.cpp).
#include "smoe/preprocess/proxy.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModBaseT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
// After the mesh headers: QuadricT.hh uses their vector_traits without including them.
#include <OpenMesh/Core/Geometry/QuadricT.hh>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <unordered_map>

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/core/progress.h"
#include "smoe/core/rng.h"

namespace smoe {

void ProxyParams::Validate() const {
  if (!(ratio > 0.0 && ratio <= 1.0)) throw Error("proxy: ratio must be in (0, 1], got {}", ratio);
  if (!(noise >= 0.0) || !std::isfinite(noise)) throw Error("proxy: noise must be finite and >= 0, got {}", noise);
}

size_t ProxyTargetFaces(size_t nFaces, double ratio) {
  if (!(ratio < 1.0)) return nFaces;
  const size_t target = std::max(kProxyMinFaces, size_t(std::llround(ratio * double(nFaces))));
  return std::min(target, nFaces);
}

namespace {

using OmMesh = OpenMesh::TriMesh_ArrayKernelT<>;

// Positions closer than this fraction of the object's diagonal are one vertex: exporters often
// write seam duplicates a few ulps apart (sin(2 pi) != 0), which exact matching would leave open.
constexpr double kWeldTolerance = 1e-6;
// Thickness of boxes around flat (or point-like) objects, relative to the scene diagonal.
constexpr double kBoxMinThickness = 1e-4;
// Corner texture-coordinate combinations tried exhaustively per decimated face (more: greedy).
constexpr size_t kMaxUvCombinations = 64;

std::string ObjectLabel(const Scene& scene, const Object& object) {
  return scene.sourcePath.empty() ? fmt::format("object '{}'", object.path)
                                  : fmt::format("{}: object '{}'", scene.sourcePath, object.path);
}

// Bad input throws before any work starts, so the parallel part never meets it.
void CheckMesh(const TriangleMesh& m, const std::string& label) {
  const size_t nv = m.positions.size();
  if (m.indices.size() % 3 != 0) throw Error("{}: {} indices is not a multiple of 3", label, m.indices.size());
  for (size_t i = 0; i < m.indices.size(); ++i)
    if (m.indices[i] >= nv)
      throw Error("{}: triangle {} refers to vertex {} of {}", label, i / 3, m.indices[i], nv);
  for (size_t v = 0; v < nv; ++v)
    if (!m.positions[v].allFinite()) throw Error("{}: vertex {} position is not finite", label, v);
  auto checkSize = [&](size_t n, size_t expected, const char* what) {
    if (n != 0 && n != expected) throw Error("{}: {} has {} entries for {} elements", label, what, n, expected);
  };
  checkSize(m.normals.size(), nv, "normals");
  checkSize(m.uv0.size(), nv, "uv0");
  checkSize(m.uv1.size(), nv, "uv1");
  checkSize(m.triangleMaterial.size(), m.TriangleCount(), "triangleMaterial");
}

// ---------------------------------------------------------------------------------------------
// Welding

struct Weld {
  std::vector<Vec3d> points;       // Representative position (first vertex met), first-appearance order.
  std::vector<uint32_t> pointOf;   // Per vertex.
};

struct CellKey {
  int64_t x, y, z;
  bool operator==(const CellKey& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct CellHash {
  size_t operator()(const CellKey& k) const { return size_t(SeedFrom(uint64_t(k.x), uint64_t(k.y), uint64_t(k.z))); }
};

Weld WeldVertices(const std::vector<Vec3f>& positions) {
  Weld w;
  w.pointOf.resize(positions.size());
  Bounds3f bounds;
  double maxAbs = 0.0;
  for (const Vec3f& p : positions) {
    bounds.Extend(p);
    maxAbs = std::max(maxAbs, double(p.cwiseAbs().maxCoeff()));
  }
  const double eps = kWeldTolerance * double(bounds.Diagonal());
  // Cells at least eps wide so neighbours within eps lie in adjacent cells; never so small
  // that cell coordinates overflow.
  const double cell = std::max({eps, maxAbs * 1e-12, 1e-30});
  std::unordered_map<CellKey, std::vector<uint32_t>, CellHash> grid;
  grid.reserve(positions.size());
  for (size_t v = 0; v < positions.size(); ++v) {
    const Vec3d p = positions[v].cast<double>();
    const CellKey k{int64_t(std::floor(p.x() / cell)), int64_t(std::floor(p.y() / cell)),
                    int64_t(std::floor(p.z() / cell))};
    uint32_t found = std::numeric_limits<uint32_t>::max();
    for (int64_t dx = -1; dx <= 1; ++dx)
      for (int64_t dy = -1; dy <= 1; ++dy)
        for (int64_t dz = -1; dz <= 1; ++dz) {
          auto it = grid.find(CellKey{k.x + dx, k.y + dy, k.z + dz});
          if (it == grid.end()) continue;
          for (uint32_t q : it->second)
            if (q < found && (w.points[q] - p).squaredNorm() <= eps * eps) found = q;
        }
    if (found == std::numeric_limits<uint32_t>::max()) {
      found = uint32_t(w.points.size());
      w.points.push_back(p);
      grid[k].push_back(found);
    }
    w.pointOf[v] = found;
  }
  return w;
}

// ---------------------------------------------------------------------------------------------
// Normals

// Area-weighted vertex normals (the sum of unnormalised face normals). groupOf maps vertices
// that share a normal to one group (welded position, or the vertex itself for flat faces).
void ComputeNormals(TriangleMesh& m, const std::vector<uint32_t>& groupOf, size_t nGroups) {
  std::vector<Vec3d> sum(nGroups, Vec3d::Zero());
  for (size_t t = 0; t < m.TriangleCount(); ++t) {
    const uint32_t a = m.indices[3 * t], b = m.indices[3 * t + 1], c = m.indices[3 * t + 2];
    const Vec3d pa = m.positions[a].cast<double>(), pb = m.positions[b].cast<double>(),
                pc = m.positions[c].cast<double>();
    const Vec3d n = (pb - pa).cross(pc - pa);
    sum[groupOf[a]] += n;
    sum[groupOf[b]] += n;
    sum[groupOf[c]] += n;
  }
  m.normals.resize(m.positions.size());
  for (size_t v = 0; v < m.positions.size(); ++v) {
    const Vec3d& s = sum[groupOf[v]];
    const double len = s.norm();
    // A vertex of degenerate faces only: any unit vector keeps the "unit normal" contract.
    m.normals[v] = len > 0.0 && std::isfinite(len) ? (s / len).cast<float>() : Vec3f(0, 0, 1);
  }
}

void ComputeWeldedNormals(TriangleMesh& m) {
  const Weld w = WeldVertices(m.positions);
  ComputeNormals(m, w.pointOf, w.points.size());
}

void ComputeFlatNormals(TriangleMesh& m) {
  std::vector<uint32_t> self(m.positions.size());
  for (size_t v = 0; v < self.size(); ++v) self[v] = uint32_t(v);
  ComputeNormals(m, self, self.size());
}

// ---------------------------------------------------------------------------------------------
// Decimation

// OpenMesh reports add_face failures on its own stream; they are counted and warned instead.
void SilenceOpenMesh() {
  static std::once_flag once;
  std::call_once(once, [] { omerr().disable(); });
}

// The texture coordinates of a welded position: one representative original vertex per
// distinct (uv0, uv1) pair.
struct CornerClasses {
  std::vector<std::vector<uint32_t>> ofPoint;  // Per welded point: representative vertices.
  std::vector<uint32_t> rep;                   // Per original vertex: its representative.
};

CornerClasses ClassifyCorners(const TriangleMesh& in, const Weld& w) {
  CornerClasses c;
  c.ofPoint.resize(w.points.size());
  c.rep.resize(in.positions.size());
  const bool hasUv0 = !in.uv0.empty(), hasUv1 = !in.uv1.empty();
  for (size_t v = 0; v < in.positions.size(); ++v) {
    auto& reps = c.ofPoint[w.pointOf[v]];
    uint32_t match = std::numeric_limits<uint32_t>::max();
    for (uint32_t r : reps)
      if ((!hasUv0 || in.uv0[r] == in.uv0[v]) && (!hasUv1 || in.uv1[r] == in.uv1[v])) {
        match = r;
        break;
      }
    if (match == std::numeric_limits<uint32_t>::max()) {
      match = uint32_t(v);
      reps.push_back(match);
    }
    c.rep[v] = match;
  }
  return c;
}

// Per corner of a decimated face, the original vertex whose texture coordinates it takes. A
// welded position on a seam (or a pole) has several; the face takes the combination with the
// smallest uv perimeter, which is the one from its own chart (charts are far apart in uv,
// triangles small). Too many combinations: corners with fewer choices are fixed first and each
// further corner takes the choice nearest (in uv) to those already fixed.
std::array<uint32_t, 3> ChooseCorners(const TriangleMesh& in, const CornerClasses& classes,
                                      const std::array<uint32_t, 3>& points) {
  const std::array<const std::vector<uint32_t>*, 3> choices{
      &classes.ofPoint[points[0]], &classes.ofPoint[points[1]], &classes.ofPoint[points[2]]};
  std::array<uint32_t, 3> best{(*choices[0])[0], (*choices[1])[0], (*choices[2])[0]};
  const size_t nCombos = choices[0]->size() * choices[1]->size() * choices[2]->size();
  if (nCombos == 1) return best;
  auto uvOf = [&](uint32_t v) {
    Vec2d uv = Vec2d::Zero();
    if (!in.uv0.empty()) uv += in.uv0[v].cast<double>();
    if (!in.uv1.empty()) uv += in.uv1[v].cast<double>();
    return uv;
  };
  if (nCombos <= kMaxUvCombinations) {
    double bestCost = std::numeric_limits<double>::infinity();
    for (uint32_t a : *choices[0])
      for (uint32_t b : *choices[1])
        for (uint32_t c : *choices[2]) {
          const Vec2d ua = uvOf(a), ub = uvOf(b), uc = uvOf(c);
          const double cost = (ua - ub).norm() + (ub - uc).norm() + (uc - ua).norm();
          if (cost < bestCost) {
            bestCost = cost;
            best = {a, b, c};
          }
        }
    return best;
  }
  std::array<int, 3> order{0, 1, 2};
  std::stable_sort(order.begin(), order.end(),
                   [&](int x, int y) { return choices[x]->size() < choices[y]->size(); });
  std::vector<Vec2d> fixed;
  for (int k : order) {
    double bestCost = std::numeric_limits<double>::infinity();
    for (uint32_t c : *choices[k]) {
      double cost = 0.0;
      for (const Vec2d& f : fixed) cost += (uvOf(c) - f).norm();
      if (cost < bestCost) {
        bestCost = cost;
        best[k] = c;
      }
    }
    fixed.push_back(uvOf(best[k]));
  }
  return best;
}

// Collapse priority: the quadric error metric (Garland and Heckbert 1997, section 5: per-vertex
// sums of area-weighted squared distances to the planes of its faces, summed on collapse) with
// their section 6.1 boundary constraints (every boundary edge adds the plane through it
// perpendicular to its face, weighted by kBoundaryWeight times its squared length; OpenMesh's
// ModQuadricT has no such term, so a floor's outline costs nothing and its corners get cut),
// plus a soft seam constraint: a collapse that moves a seam vertex (uv or material border) off
// its seam, or moves a seam junction at all, costs as much as displacing v0's faces by
// seamTolerance. Borders so stay where the geometry allows and give way only when keeping them
// would cost more geometric error than that.
constexpr double kBoundaryWeight = 100.0;
// Geometric error a uv seam is worth, as a fraction of the object's diagonal.
constexpr double kSeamTolerance = 0.01;

enum SeamKind : uint8_t { kNoSeam = 0, kSeam = 1, kSeamJunction = 2 };

template <class MeshT>
class ModBoundedQuadricT : public OpenMesh::Decimater::ModBaseT<MeshT> {
 public:
  DECIMATING_MODULE(ModBoundedQuadricT, MeshT, BoundedQuadric);

  explicit ModBoundedQuadricT(MeshT& mesh) : Base(mesh, false) { Base::mesh().add_property(quadrics_); }
  ~ModBoundedQuadricT() override { Base::mesh().remove_property(quadrics_); }

  /// Seam classification of vertices and edges (properties owned by the caller) and the
  /// displacement a broken seam is worth.
  void SetSeams(OpenMesh::VPropHandleT<uint8_t> vertexSeam, OpenMesh::EPropHandleT<bool> edgeSeam,
                double seamTolerance) {
    vertexSeam_ = vertexSeam;
    edgeSeam_ = edgeSeam;
    seamTolerance2_ = seamTolerance * seamTolerance;
  }

  void initialize() override {
    using Quadric = OpenMesh::Geometry::Quadricd;
    MeshT& m = Base::mesh();
    for (const auto v : m.vertices()) m.property(quadrics_, v).clear();
    for (const auto f : m.faces()) {
      auto h = m.halfedge_handle(f);
      const auto v0 = m.from_vertex_handle(h), v1 = m.to_vertex_handle(h);
      const auto v2 = m.to_vertex_handle(m.next_halfedge_handle(h));
      const Vec3d p0 = Point(v0), p1 = Point(v1), p2 = Point(v2);
      const Vec3d cross = (p1 - p0).cross(p2 - p0);
      const double len = cross.norm();
      if (!(len > 0.0)) continue;
      const Vec3d n = cross / len;
      Quadric q(n.x(), n.y(), n.z(), -n.dot(p0));
      q *= 0.5 * len;
      m.property(quadrics_, v0) += q;
      m.property(quadrics_, v1) += q;
      m.property(quadrics_, v2) += q;
      for (int k = 0; k < 3; ++k, h = m.next_halfedge_handle(h)) {
        if (!m.is_boundary(m.opposite_halfedge_handle(h))) continue;
        const Vec3d a = Point(m.from_vertex_handle(h)), b = Point(m.to_vertex_handle(h));
        Vec3d side = (b - a).cross(n);
        const double sideLen = side.norm();
        if (!(sideLen > 0.0)) continue;
        side /= sideLen;
        Quadric c(side.x(), side.y(), side.z(), -side.dot(a));
        c *= kBoundaryWeight * (b - a).squaredNorm();
        m.property(quadrics_, m.from_vertex_handle(h)) += c;
        m.property(quadrics_, m.to_vertex_handle(h)) += c;
      }
    }
  }

  float collapse_priority(const CollapseInfo& ci) override {
    MeshT& m = Base::mesh();
    auto q = m.property(quadrics_, ci.v0);
    q += m.property(quadrics_, ci.v1);
    // Rounding can make a zero error slightly negative, which OpenMesh would read as illegal.
    double error = std::max(0.0, q(ci.p1));
    if (vertexSeam_.is_valid()) {
      const uint8_t kind = m.property(vertexSeam_, ci.v0);
      if (kind == kSeamJunction || (kind == kSeam && !m.property(edgeSeam_, m.edge_handle(ci.v0v1)))) {
        double area = 0.0;
        const Vec3d p0 = Point(ci.v0);
        for (auto h : m.voh_range(ci.v0)) {
          if (m.is_boundary(h)) continue;
          const Vec3d a = Point(m.to_vertex_handle(h)), b = Point(m.to_vertex_handle(m.next_halfedge_handle(h)));
          area += 0.5 * (a - p0).cross(b - p0).norm();
        }
        error += area * seamTolerance2_;
      }
    }
    return float(error);
  }

  void postprocess_collapse(const CollapseInfo& ci) override {
    Base::mesh().property(quadrics_, ci.v1) += Base::mesh().property(quadrics_, ci.v0);
  }

 private:
  Vec3d Point(typename MeshT::VertexHandle v) {
    const auto& p = Base::mesh().point(v);
    return Vec3d(p[0], p[1], p[2]);
  }

  OpenMesh::VPropHandleT<OpenMesh::Geometry::Quadricd> quadrics_;
  OpenMesh::VPropHandleT<uint8_t> vertexSeam_;
  OpenMesh::EPropHandleT<bool> edgeSeam_;
  double seamTolerance2_ = 0.0;
};

TriangleMesh Decimate(const TriangleMesh& in, size_t targetFaces, const std::string& label,
                      std::vector<std::string>& warnings) {
  SilenceOpenMesh();
  const Weld w = WeldVertices(in.positions);
  const CornerClasses classes = ClassifyCorners(in, w);
  const size_t nTris = in.TriangleCount();

  OmMesh om;
  om.request_vertex_status();
  om.request_edge_status();
  om.request_face_status();
  OpenMesh::VPropHandleT<uint32_t> vPoint;
  OpenMesh::FPropHandleT<int32_t> fMaterial;
  OpenMesh::FPropHandleT<uint32_t> fTriangle;  // The input triangle a face came from.
  om.add_property(vPoint);
  om.add_property(fMaterial);
  om.add_property(fTriangle);
  std::vector<OmMesh::VertexHandle> handles(w.points.size());
  for (size_t q = 0; q < w.points.size(); ++q) {
    const Vec3d& p = w.points[q];
    handles[q] = om.add_vertex(OmMesh::Point(float(p.x()), float(p.y()), float(p.z())));
    om.property(vPoint, handles[q]) = uint32_t(q);
  }
  std::vector<size_t> rejected;  // Triangles OpenMesh cannot hold (complex edge or vertex).
  size_t degenerate = 0;
  for (size_t t = 0; t < nTris; ++t) {
    const uint32_t a = w.pointOf[in.indices[3 * t]], b = w.pointOf[in.indices[3 * t + 1]],
                   c = w.pointOf[in.indices[3 * t + 2]];
    if (a == b || b == c || c == a) {
      ++degenerate;  // Collapsed by welding: no area, nothing to ray cast.
      continue;
    }
    const OmMesh::FaceHandle f = om.add_face(handles[a], handles[b], handles[c]);
    if (!f.is_valid()) {
      rejected.push_back(t);
      continue;
    }
    om.property(fMaterial, f) = in.triangleMaterial.empty() ? -1 : in.triangleMaterial[t];
    om.property(fTriangle, f) = uint32_t(t);
  }

  // Rejected triangles are kept as they are, so the target is for the faces OpenMesh holds.
  const size_t omTarget = targetFaces > rejected.size() ? targetFaces - rejected.size() : 1;
  if (om.n_faces() > omTarget) {
    // Seams: an edge is a seam where the texture coordinates or the material change across
    // it; a vertex is on a seam when its faces see several corner classes or materials, and a
    // junction unless exactly two seam edges meet there (corners of charts, poles).
    auto cornerClass = [&](OmMesh::FaceHandle f, OmMesh::VertexHandle v) {
      const uint32_t t = om.property(fTriangle, f), point = om.property(vPoint, v);
      for (int k = 0; k < 3; ++k)
        if (w.pointOf[in.indices[3 * t + k]] == point) return classes.rep[in.indices[3 * t + k]];
      SMOE_CHECK(false);
      return uint32_t(0);
    };
    OpenMesh::VPropHandleT<uint8_t> vSeam;
    OpenMesh::EPropHandleT<bool> eSeam;
    om.add_property(vSeam);
    om.add_property(eSeam);
    for (const OmMesh::EdgeHandle e : om.edges()) {
      om.property(eSeam, e) = false;
      if (om.is_boundary(e)) continue;
      const OmMesh::HalfedgeHandle h0 = om.halfedge_handle(e, 0), h1 = om.halfedge_handle(e, 1);
      const OmMesh::FaceHandle f0 = om.face_handle(h0), f1 = om.face_handle(h1);
      const OmMesh::VertexHandle p = om.to_vertex_handle(h0), q = om.from_vertex_handle(h0);
      om.property(eSeam, e) = om.property(fMaterial, f0) != om.property(fMaterial, f1) ||
                              cornerClass(f0, p) != cornerClass(f1, p) || cornerClass(f0, q) != cornerClass(f1, q);
    }
    for (const OmMesh::VertexHandle v : om.vertices()) {
      bool seam = false, first = true;
      uint32_t firstClass = 0;
      int32_t firstMaterial = 0;
      for (const OmMesh::FaceHandle f : om.vf_range(v)) {
        const uint32_t c = cornerClass(f, v);
        const int32_t m = om.property(fMaterial, f);
        if (first) {
          firstClass = c;
          firstMaterial = m;
          first = false;
        } else if (c != firstClass || m != firstMaterial) {
          seam = true;
        }
      }
      int nSeamEdges = 0;
      for (const OmMesh::EdgeHandle e : om.ve_range(v)) nSeamEdges += om.property(eSeam, e) ? 1 : 0;
      om.property(vSeam, v) = !seam ? kNoSeam : nSeamEdges == 2 ? kSeam : kSeamJunction;
    }
    Bounds3f bounds;
    for (const Vec3d& p : w.points) bounds.Extend(p.cast<float>());

    om.request_face_normals();
    om.update_face_normals();
    OpenMesh::Decimater::DecimaterT<OmMesh> decimater(om);
    ModBoundedQuadricT<OmMesh>::Handle quadric;
    OpenMesh::Decimater::ModNormalFlippingT<OmMesh>::Handle flipping;
    decimater.add(quadric);
    decimater.module(quadric).SetSeams(vSeam, eSeam, kSeamTolerance * double(bounds.Diagonal()));
    decimater.add(flipping);
    if (decimater.initialize()) {
      decimater.decimate_to_faces(0, omTarget);
      om.garbage_collection();
    } else {
      warnings.push_back(fmt::format("{}: OpenMesh decimater did not initialise; kept undecimated", label));
    }
  }

  TriangleMesh out;
  std::vector<uint32_t> outIndexOf(in.positions.size(), std::numeric_limits<uint32_t>::max());
  std::vector<uint32_t> outPoint;  // Welded point of every output vertex, for the normals.
  auto emit = [&](uint32_t rep, uint32_t point) {
    uint32_t& index = outIndexOf[rep];
    if (index == std::numeric_limits<uint32_t>::max()) {
      index = uint32_t(out.positions.size());
      out.positions.push_back(w.points[point].cast<float>());
      if (!in.uv0.empty()) out.uv0.push_back(in.uv0[rep]);
      if (!in.uv1.empty()) out.uv1.push_back(in.uv1[rep]);
      outPoint.push_back(point);
    }
    out.indices.push_back(index);
  };
  for (const OmMesh::FaceHandle f : om.faces()) {
    if (om.status(f).deleted()) continue;
    std::array<uint32_t, 3> points{};
    int k = 0;
    for (const OmMesh::VertexHandle v : om.fv_range(f)) {
      if (k < 3) points[k] = om.property(vPoint, v);
      ++k;
    }
    SMOE_CHECK_EQ(k, 3);
    const std::array<uint32_t, 3> corners = ChooseCorners(in, classes, points);
    for (int i = 0; i < 3; ++i) emit(corners[i], points[i]);
    out.triangleMaterial.push_back(om.property(fMaterial, f));
  }
  for (size_t t : rejected) {
    for (int i = 0; i < 3; ++i) {
      const uint32_t v = in.indices[3 * t + i];
      emit(classes.rep[v], w.pointOf[v]);
    }
    out.triangleMaterial.push_back(in.triangleMaterial.empty() ? -1 : in.triangleMaterial[t]);
  }
  ComputeNormals(out, outPoint, w.points.size());

  if (!rejected.empty())
    warnings.push_back(fmt::format("{}: {} triangles on non-manifold edges or vertices kept undecimated", label,
                                   rejected.size()));
  if (degenerate > 0)
    warnings.push_back(fmt::format("{}: {} degenerate triangles (repeated vertices) dropped", label, degenerate));
  const size_t after = out.TriangleCount();
  if (after > targetFaces + std::max<size_t>(4, targetFaces / 10))
    warnings.push_back(
        fmt::format("{}: decimation stopped at {} faces (target {}): no further legal collapse", label, after, targetFaces));
  return out;
}

// ---------------------------------------------------------------------------------------------
// Oriented bounding boxes

// Smallest-volume box over the candidate frames; thin sides count with minThickness so flat
// objects still compare by area.
struct BoxFit {
  Mat3d axes = Mat3d::Identity();
  Vec3d lo = Vec3d::Zero(), hi = Vec3d::Zero();
  double volume = std::numeric_limits<double>::infinity();
};

BoxFit FitInFrame(const std::vector<Vec3d>& points, const Mat3d& axes, double minThickness) {
  BoxFit fit;
  fit.axes = axes;
  fit.lo = Vec3d::Constant(std::numeric_limits<double>::infinity());
  fit.hi = -fit.lo;
  for (const Vec3d& p : points) {
    const Vec3d q = axes.transpose() * p;
    fit.lo = fit.lo.cwiseMin(q);
    fit.hi = fit.hi.cwiseMax(q);
  }
  fit.volume = 1.0;
  for (int i = 0; i < 3; ++i) fit.volume *= std::max(fit.hi[i] - fit.lo[i], minThickness);
  return fit;
}

// Completes a unit vector n and a direction u (not parallel to n) to an orthonormal frame.
std::optional<Mat3d> FrameFrom(const Vec3d& n, const Vec3d& u) {
  Vec3d e1 = u - u.dot(n) * n;
  if (!(e1.norm() > 1e-9)) return std::nullopt;
  e1.normalize();
  Mat3d axes;
  axes.col(0) = n;
  axes.col(1) = e1;
  axes.col(2) = n.cross(e1);
  return axes;
}

TriangleMesh OrientedBox(const TriangleMesh& in, double minThickness) {
  TriangleMesh out;
  // Points of the surface (vertices of triangles), or all vertices of a triangle-free mesh.
  std::vector<Vec3d> points;
  if (in.indices.empty()) {
    for (const Vec3f& p : in.positions) points.push_back(p.cast<double>());
  } else {
    std::vector<bool> used(in.positions.size(), false);
    for (uint32_t i : in.indices) used[i] = true;
    for (size_t v = 0; v < in.positions.size(); ++v)
      if (used[v]) points.push_back(in.positions[v].cast<double>());
  }
  if (points.empty()) return out;
  // Moments about the first point keep the covariance accurate far from the origin.
  const Vec3d origin = points[0];

  // Covariance of the uniform density on the triangles (Gottschalk et al. 1996, eq. 2-4 in
  // second-moment form): for a triangle with corners p_i, centroid-free sum s = p0 + p1 + p2,
  // E[x x^T] = (sum_i p_i p_i^T + s s^T) / 12 and E[x] = s / 3.
  double totalArea = 0.0;
  Vec3d first = Vec3d::Zero();
  Mat3d second = Mat3d::Zero();
  std::vector<std::pair<double, size_t>> trianglesByArea;
  std::map<int32_t, double> materialArea;
  for (size_t t = 0; t < in.TriangleCount(); ++t) {
    const Vec3d a = in.positions[in.indices[3 * t]].cast<double>() - origin;
    const Vec3d b = in.positions[in.indices[3 * t + 1]].cast<double>() - origin;
    const Vec3d c = in.positions[in.indices[3 * t + 2]].cast<double>() - origin;
    const double area = 0.5 * (b - a).cross(c - a).norm();
    const Vec3d s = a + b + c;
    totalArea += area;
    first += area * s / 3.0;
    second += area * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose()) / 12.0;
    trianglesByArea.emplace_back(area, t);
    materialArea[in.triangleMaterial.empty() ? -1 : in.triangleMaterial[t]] += area;
  }
  Mat3d covariance;
  if (totalArea > 0.0 && std::isfinite(totalArea)) {
    const Vec3d mean = first / totalArea;
    covariance = second / totalArea - mean * mean.transpose();
  } else {
    // No area (lines, points): the covariance of the vertices.
    Vec3d mean = Vec3d::Zero();
    for (const Vec3d& p : points) mean += p - origin;
    mean /= double(points.size());
    covariance = Mat3d::Zero();
    for (const Vec3d& p : points) covariance += (p - origin - mean) * (p - origin - mean).transpose();
    covariance /= double(points.size());
  }

  // Candidates: the world axes (first, so an axis-aligned box wins ties and comes out exact),
  // the principal axes, and frames from the normals of the largest triangles (an isotropic
  // covariance, as for a cube, leaves the principal axes arbitrary).
  std::vector<Mat3d> candidates{Mat3d::Identity()};
  Eigen::SelfAdjointEigenSolver<Mat3d> solver(covariance);
  if (solver.info() == Eigen::Success && solver.eigenvectors().allFinite()) candidates.push_back(solver.eigenvectors());
  std::sort(trianglesByArea.begin(), trianglesByArea.end(),
            [](const auto& x, const auto& y) { return x.first > y.first || (x.first == y.first && x.second < y.second); });
  std::vector<Vec3d> normalsUsed;
  for (const auto& [area, t] : trianglesByArea) {
    if (normalsUsed.size() >= 8 || !(area > 0.0)) break;
    const Vec3d a = in.positions[in.indices[3 * t]].cast<double>();
    const Vec3d b = in.positions[in.indices[3 * t + 1]].cast<double>();
    const Vec3d c = in.positions[in.indices[3 * t + 2]].cast<double>();
    const Vec3d n = (b - a).cross(c - a).normalized();
    if (!n.allFinite()) continue;
    bool seen = false;
    for (const Vec3d& m : normalsUsed) seen = seen || std::abs(m.dot(n)) > 0.9999;
    if (seen) continue;
    normalsUsed.push_back(n);
    // In-plane axis: each edge (a box face's triangle has two along the box's axes), and the
    // principal direction of the projected covariance.
    for (const Vec3d& edge : std::initializer_list<Vec3d>{b - a, c - b, a - c})
      if (auto f = FrameFrom(n, edge)) candidates.push_back(*f);
    const Mat3d project = Mat3d::Identity() - n * n.transpose();
    Eigen::SelfAdjointEigenSolver<Mat3d> planar(project * covariance * project);
    if (planar.info() == Eigen::Success)
      if (auto f = FrameFrom(n, planar.eigenvectors().col(2))) candidates.push_back(*f);
  }

  std::vector<Vec3d> local(points.size());
  for (size_t i = 0; i < points.size(); ++i) local[i] = points[i] - origin;
  BoxFit best;
  for (const Mat3d& axes : candidates) {
    const BoxFit fit = FitInFrame(local, axes, minThickness);
    if (fit.volume < best.volume * (1.0 - 1e-9)) best = fit;
  }

  Vec3d center = 0.5 * (best.lo + best.hi);
  Vec3d half = 0.5 * (best.hi - best.lo);
  for (int i = 0; i < 3; ++i) half[i] = std::max(half[i], 0.5 * minThickness);
  center = origin + best.axes * center;

  // Majority material by area (ties to the smaller index); a box has one material.
  int32_t material = -1;
  double materialBest = -1.0;
  for (const auto& [m, area] : materialArea)
    if (area > materialBest) {
      materialBest = area;
      material = m;
    }

  const bool withUv0 = !in.uv0.empty(), withUv1 = !in.uv1.empty();
  const std::array<Vec2f, 4> quadUv{Vec2f(0, 1), Vec2f(1, 1), Vec2f(1, 0), Vec2f(0, 0)};
  for (int axis = 0; axis < 3; ++axis)
    for (int sign = -1; sign <= 1; sign += 2) {
      const int j = (axis + 1) % 3, k = (axis + 2) % 3;
      const Vec3d n = double(sign) * best.axes.col(axis);
      const Vec3d fc = center + n * half[axis];
      const Vec3d ej = best.axes.col(j) * half[j], ek = best.axes.col(k) * half[k];
      std::array<Vec3d, 4> corners{fc - ej - ek, fc + ej - ek, fc + ej + ek, fc - ej + ek};
      // Counter-clockwise seen from outside (glTF front faces).
      if ((corners[1] - corners[0]).cross(corners[2] - corners[0]).dot(n) < 0.0) std::swap(corners[1], corners[3]);
      const uint32_t base = uint32_t(out.positions.size());
      for (int c = 0; c < 4; ++c) {
        out.positions.push_back(corners[c].cast<float>());
        out.normals.push_back(n.cast<float>());
        if (withUv0) out.uv0.push_back(quadUv[c]);
        if (withUv1) out.uv1.push_back(quadUv[c]);
      }
      out.indices.insert(out.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
      out.triangleMaterial.insert(out.triangleMaterial.end(), {material, material});
    }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Noise

// Every welded position moves by sigma * N(0, 1) along its area-weighted normal (a random unit
// direction where the normal is undefined), so split vertices move together.
void Displace(TriangleMesh& m, double sigma, uint64_t seed) {
  const Weld w = WeldVertices(m.positions);
  std::vector<Vec3d> normal(w.points.size(), Vec3d::Zero());
  for (size_t t = 0; t < m.TriangleCount(); ++t) {
    const uint32_t a = w.pointOf[m.indices[3 * t]], b = w.pointOf[m.indices[3 * t + 1]],
                   c = w.pointOf[m.indices[3 * t + 2]];
    const Vec3d n = (w.points[b] - w.points[a]).cross(w.points[c] - w.points[a]);
    normal[a] += n;
    normal[b] += n;
    normal[c] += n;
  }
  Rng rng(seed);
  std::vector<Vec3f> moved(w.points.size());
  for (size_t q = 0; q < w.points.size(); ++q) {
    const double amount = sigma * rng.Normal();
    Vec3d dir = normal[q];
    if (!(dir.norm() > 0.0) || !dir.allFinite()) {
      do {
        dir = Vec3d(rng.Normal(), rng.Normal(), rng.Normal());
      } while (!(dir.norm() > 1e-12));
    }
    moved[q] = (w.points[q] + amount * dir.normalized()).cast<float>();
  }
  for (size_t v = 0; v < m.positions.size(); ++v) m.positions[v] = moved[w.pointOf[v]];
}

// ---------------------------------------------------------------------------------------------
// Hausdorff distance

// Closest point on triangle abc to p (Ericson 2005, 5.1.5, ClosestPtPointTriangle), by
// Voronoi regions. Degenerate triangles fall back to their edges.
Vec3d ClosestOnSegment(const Vec3d& p, const Vec3d& a, const Vec3d& b) {
  const Vec3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return a + t * ab;
}

Vec3d ClosestOnTriangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  const Vec3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const Vec3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double den = d1 - d3;
    return a + (den > 0.0 ? d1 / den : 0.0) * ab;
  }
  const Vec3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double den = d2 - d6;
    return a + (den > 0.0 ? d2 / den : 0.0) * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double den = (d4 - d3) + (d5 - d6);
    return b + (den > 0.0 ? (d4 - d3) / den : 0.0) * (c - b);
  }
  const double sum = va + vb + vc;
  if (!(sum > 0.0)) {
    // Zero area: the nearest of the three edges.
    const Vec3d q0 = ClosestOnSegment(p, a, b), q1 = ClosestOnSegment(p, b, c), q2 = ClosestOnSegment(p, c, a);
    const double e0 = (q0 - p).squaredNorm(), e1 = (q1 - p).squaredNorm(), e2 = (q2 - p).squaredNorm();
    return e0 <= e1 && e0 <= e2 ? q0 : (e1 <= e2 ? q1 : q2);
  }
  const double v = vb / sum, w = vc / sum;
  return a + v * ab + w * ac;
}

// Median-split bounding-volume hierarchy over a mesh's triangles for nearest-point queries.
class TriangleBvh {
 public:
  explicit TriangleBvh(const TriangleMesh& mesh) {
    const size_t n = mesh.TriangleCount();
    tris_.resize(n);
    for (size_t t = 0; t < n; ++t)
      for (int i = 0; i < 3; ++i) tris_[t][i] = mesh.positions[mesh.indices[3 * t + i]].cast<double>();
    if (n == 0) return;
    std::vector<uint32_t> order(n);
    for (size_t t = 0; t < n; ++t) order[t] = uint32_t(t);
    nodes_.reserve(2 * n / kLeafSize + 2);
    Build(order, 0, n);
    std::vector<std::array<Vec3d, 3>> sorted(n);
    for (size_t i = 0; i < n; ++i) sorted[i] = tris_[order[i]];
    tris_.swap(sorted);
  }

  bool Empty() const { return tris_.empty(); }

  /// Squared distance from p to the nearest triangle (+inf when there is none).
  double SquaredDistance(const Vec3d& p) const {
    double best = std::numeric_limits<double>::infinity();
    if (nodes_.empty()) return best;
    std::array<uint32_t, 128> stack;
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const uint32_t nodeIndex = stack[--top];
      const Node& node = nodes_[nodeIndex];
      if (BoxDistance2(node, p) >= best) continue;
      if (node.count > 0) {
        for (uint32_t i = node.start; i < node.start + node.count; ++i) {
          const auto& t = tris_[i];
          best = std::min(best, (ClosestOnTriangle(p, t[0], t[1], t[2]) - p).squaredNorm());
        }
        continue;
      }
      // Nearer child last, so it is visited first.
      const uint32_t left = nodeIndex + 1, right = node.right;
      const double dl = BoxDistance2(nodes_[left], p), dr = BoxDistance2(nodes_[right], p);
      SMOE_CHECK_LE(top + 2, int(stack.size()));
      if (dl <= dr) {
        if (dr < best) stack[top++] = right;
        if (dl < best) stack[top++] = left;
      } else {
        if (dl < best) stack[top++] = left;
        if (dr < best) stack[top++] = right;
      }
    }
    return best;
  }

 private:
  static constexpr size_t kLeafSize = 4;
  struct Node {
    Vec3d lo, hi;
    uint32_t start = 0, count = 0;  // Leaf: triangles [start, start + count).
    uint32_t right = 0;             // Inner: left child is the next node.
  };
  static double BoxDistance2(const Node& n, const Vec3d& p) {
    const Vec3d d = (n.lo - p).cwiseMax(p - n.hi).cwiseMax(0.0);
    return d.squaredNorm();
  }

  uint32_t Build(std::vector<uint32_t>& order, size_t begin, size_t end) {
    const uint32_t index = uint32_t(nodes_.size());
    nodes_.emplace_back();
    Vec3d lo = Vec3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    Vec3d clo = lo, chi = hi;
    for (size_t i = begin; i < end; ++i) {
      const auto& t = tris_[order[i]];
      for (int k = 0; k < 3; ++k) {
        lo = lo.cwiseMin(t[k]);
        hi = hi.cwiseMax(t[k]);
      }
      const Vec3d centroid = (t[0] + t[1] + t[2]) / 3.0;
      clo = clo.cwiseMin(centroid);
      chi = chi.cwiseMax(centroid);
    }
    nodes_[index].lo = lo;
    nodes_[index].hi = hi;
    if (end - begin <= kLeafSize) {
      nodes_[index].start = uint32_t(begin);
      nodes_[index].count = uint32_t(end - begin);
      return index;
    }
    int axis = 0;
    (chi - clo).maxCoeff(&axis);
    const size_t mid = begin + (end - begin) / 2;
    // Ties broken by triangle index keep the tree independent of the sort implementation.
    std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end, [&](uint32_t x, uint32_t y) {
      const double cx = tris_[x][0][axis] + tris_[x][1][axis] + tris_[x][2][axis];
      const double cy = tris_[y][0][axis] + tris_[y][1][axis] + tris_[y][2][axis];
      return cx < cy || (cx == cy && x < y);
    });
    Build(order, begin, mid);
    const uint32_t right = Build(order, mid, end);
    nodes_[index].right = right;
    return index;
  }

  std::vector<std::array<Vec3d, 3>> tris_;
  std::vector<Node> nodes_;
};

constexpr int64_t kSampleChunk = 1024;

// Largest squared distance from the vertices and area-uniform samples of `from` to `to`.
double DirectedHausdorff2(const TriangleMesh& from, const TriangleBvh& to, int nSamples, uint64_t seed) {
  const size_t nTris = from.TriangleCount();
  auto corner = [&](size_t t, int i) { return from.positions[from.indices[3 * t + i]].cast<double>(); };
  // Every vertex of a triangle once, then area-uniform samples; per-chunk maxima are reduced
  // in chunk order (the maximum is order-free anyway).
  std::vector<uint32_t> vertices;
  {
    std::vector<bool> used(from.positions.size(), false);
    for (uint32_t i : from.indices)
      if (!used[i]) {
        used[i] = true;
        vertices.push_back(i);
      }
  }
  const int64_t nVertices = int64_t(vertices.size());
  std::vector<double> vertexMax(size_t((nVertices + kSampleChunk - 1) / kSampleChunk), 0.0);
  ParallelFor(nVertices, kSampleChunk, [&](int64_t begin, int64_t end) {
    double m = 0.0;
    for (int64_t i = begin; i < end; ++i)
      m = std::max(m, to.SquaredDistance(from.positions[vertices[size_t(i)]].cast<double>()));
    vertexMax[size_t(begin / kSampleChunk)] = m;
  });
  double result = 0.0;
  for (double m : vertexMax) result = std::max(result, m);

  std::vector<double> cdf(nTris);
  double total = 0.0;
  for (size_t t = 0; t < nTris; ++t) {
    total += 0.5 * (corner(t, 1) - corner(t, 0)).cross(corner(t, 2) - corner(t, 0)).norm();
    cdf[t] = total;
  }
  if (!(total > 0.0) || !std::isfinite(total) || nSamples <= 0) return result;
  std::vector<double> sampleMax(size_t((nSamples + kSampleChunk - 1) / kSampleChunk), 0.0);
  ParallelFor(nSamples, kSampleChunk, [&](int64_t begin, int64_t end) {
    const uint64_t chunk = uint64_t(begin / kSampleChunk);
    Rng rng(SeedFrom(seed, chunk));
    double m = 0.0;
    for (int64_t s = begin; s < end; ++s) {
      const double u = rng.UniformDouble() * total;
      const size_t t = std::min(size_t(std::upper_bound(cdf.begin(), cdf.end(), u) - cdf.begin()), nTris - 1);
      // Osada et al. 2002, eq. 1: uniform on the triangle.
      const double r1 = std::sqrt(rng.UniformDouble()), r2 = rng.UniformDouble();
      const Vec3d p = (1.0 - r1) * corner(t, 0) + r1 * (1.0 - r2) * corner(t, 1) + r1 * r2 * corner(t, 2);
      m = std::max(m, to.SquaredDistance(p));
    }
    sampleMax[chunk] = m;
  });
  for (double m : sampleMax) result = std::max(result, m);
  return result;
}

uint64_t FloatBits(float f) {
  uint32_t bits;
  std::memcpy(&bits, &f, sizeof(bits));
  return bits;
}

// Hash of the triangles' corner positions (what the Hausdorff distance sees).
uint64_t MeshHash(const TriangleMesh& m) {
  uint64_t h = Mix64(m.indices.size());
  for (uint32_t i : m.indices) {
    const Vec3f& p = m.positions[i];
    h = Mix64(h ^ (FloatBits(p.x()) | (FloatBits(p.y()) << 32)));
    h = Mix64(h ^ FloatBits(p.z()));
  }
  return h;
}

struct ObjectProxy {
  TriangleMesh mesh;
  std::vector<std::string> warnings;
};

ObjectProxy ProxyObject(const Object& object, const std::string& label, const ProxyParams& params,
                        double sceneDiagonal, size_t objectIndex) {
  ObjectProxy r;
  const TriangleMesh& in = object.mesh;
  bool flat = false;
  if (params.boxes) {
    r.mesh = OrientedBox(in, std::max(kBoxMinThickness * sceneDiagonal, 1e-6));
    flat = true;
  } else {
    const size_t target = ProxyTargetFaces(in.TriangleCount(), params.ratio);
    r.mesh = target < in.TriangleCount() ? Decimate(in, target, label, r.warnings) : in;
  }
  const double sigma = params.noise * sceneDiagonal;
  if (sigma > 0.0 && !r.mesh.positions.empty()) {
    Displace(r.mesh, sigma, SeedFrom(params.seed, objectIndex));
    if (flat)
      ComputeFlatNormals(r.mesh);
    else
      ComputeWeldedNormals(r.mesh);
  }
  if (r.mesh.triangleMaterial.empty()) r.mesh.triangleMaterial.assign(r.mesh.TriangleCount(), -1);
  return r;
}

}  // namespace

Scene MakeProxy(const Scene& scene, const ProxyParams& params) {
  params.Validate();
  std::vector<std::string> labels(scene.objects.size());
  size_t totalFaces = 0;
  for (size_t i = 0; i < scene.objects.size(); ++i) {
    labels[i] = ObjectLabel(scene, scene.objects[i]);
    CheckMesh(scene.objects[i].mesh, labels[i]);
    totalFaces += scene.objects[i].mesh.TriangleCount();
  }
  Scene out;
  out.sourcePath = scene.sourcePath;
  out.materials = scene.materials;
  out.textures = scene.textures;
  out.lights = scene.lights;
  out.cameras = scene.cameras;
  out.objects.resize(scene.objects.size());
  const double diagonal = double(scene.Bounds().Diagonal());
  std::vector<std::vector<std::string>> warnings(scene.objects.size());
  Progress progress("proxy", int64_t(totalFaces));
  // One object per task: decimation of one mesh is sequential, objects are independent.
  ParallelFor(int64_t(scene.objects.size()), 1, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      const Object& src = scene.objects[size_t(i)];
      ObjectProxy r = ProxyObject(src, labels[size_t(i)], params, diagonal, size_t(i));
      Object& dst = out.objects[size_t(i)];
      dst.path = src.path;
      dst.nodeIndex = src.nodeIndex;
      dst.mesh = std::move(r.mesh);
      warnings[size_t(i)] = std::move(r.warnings);
      progress.Add(int64_t(src.mesh.TriangleCount()));
    }
  });
  progress.Done();
  for (const auto& list : warnings)
    for (const std::string& w : list) Warn(w);
  return out;
}

double HausdorffDistance(const TriangleMesh& a, const TriangleMesh& b, int samplesPerMesh, uint64_t seed) {
  if (samplesPerMesh < 0) throw Error("HausdorffDistance: samplesPerMesh must be >= 0, got {}", samplesPerMesh);
  CheckMesh(a, "HausdorffDistance: mesh a");
  CheckMesh(b, "HausdorffDistance: mesh b");
  const bool emptyA = a.TriangleCount() == 0, emptyB = b.TriangleCount() == 0;
  if (emptyA && emptyB) return 0.0;
  if (emptyA || emptyB) return std::numeric_limits<double>::infinity();
  const TriangleBvh bvhA(a), bvhB(b);
  // Each mesh's samples are seeded by its content, not its argument position, so that
  // HausdorffDistance(a, b) == HausdorffDistance(b, a) exactly.
  const uint64_t hashA = MeshHash(a), hashB = MeshHash(b);
  const double ab = DirectedHausdorff2(a, bvhB, samplesPerMesh, SeedFrom(seed, hashA));
  const double ba = DirectedHausdorff2(b, bvhA, samplesPerMesh, SeedFrom(seed, hashB));
  return std::sqrt(std::max(ab, ba));
}

std::vector<double> ObjectHausdorff(const Scene& proxy, const Scene& original, int samplesPerMesh, uint64_t seed) {
  std::unordered_map<std::string, size_t> byPath;
  for (size_t i = 0; i < original.objects.size(); ++i) byPath.emplace(original.objects[i].path, i);
  std::vector<double> result(proxy.objects.size(), std::numeric_limits<double>::quiet_NaN());
  for (size_t i = 0; i < proxy.objects.size(); ++i) {
    auto it = byPath.find(proxy.objects[i].path);
    if (it == byPath.end()) continue;
    result[i] = HausdorffDistance(proxy.objects[i].mesh, original.objects[it->second].mesh, samplesPerMesh,
                                  SeedFrom(seed, i));
  }
  return result;
}

}  // namespace smoe
