// Decimation for smoe proxy (proxy_internal.h): OpenMesh's DecimaterT by halfedge collapses
// ordered by the quadric error metric with boundary constraints (Garland and Heckbert 1997,
// "Surface Simplification Using Quadric Error Metrics", SIGGRAPH, sections 5 and 6.1), with
// OpenMesh's normal-flipping guard, on a mesh whose vertices are welded by position. uv seams and
// material borders are soft constraints (a collapse across one costs a fixed displacement),
// per-face materials survive as face properties, and each output corner takes the uv0/uv1 of an
// input vertex at its position (the choice of smallest uv perimeter).
// This is the only file that includes OpenMesh's mesh processing (its IO: scene/mesh_io.cpp).
// After the mesh headers: QuadricT.hh uses their vector_traits without including them.
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModBaseT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
// After the mesh headers: QuadricT.hh uses their vector_traits without including them.
#include <OpenMesh/Core/Geometry/QuadricT.hh>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <mutex>

#include "proxy_internal.h"
#include "smoe/core/error.h"

namespace smoe::proxy_detail {
namespace {

using OmMesh = OpenMesh::TriMesh_ArrayKernelT<>;

// Corner texture-coordinate combinations tried exhaustively per decimated face (more: greedy).
constexpr size_t kMaxUvCombinations = 64;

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

}  // namespace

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

}  // namespace smoe::proxy_detail
