// smoe proxy: approximate geometry for ray casting that keeps every object's path.
// In: a Scene (world space) and ProxyParams. Out: a Scene with the same objects in the same
// order whose meshes are decimated (proxy_decimate.cpp) or replaced by oriented bounding boxes
// (proxy_box.cpp), then displaced by noise (proxy_noise.cpp); objects in parallel, warnings in
// object order. The Hausdorff distance that bench/proxy.sh reports is hausdorff.cpp.
#include "smoe/preprocess/proxy.h"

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
#include "proxy_internal.h"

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

namespace proxy_detail {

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

}  // namespace proxy_detail

namespace {
using namespace proxy_detail;

// Thickness of boxes around flat (or point-like) objects, relative to the scene diagonal.
constexpr double kBoxMinThickness = 1e-4;

std::string ObjectLabel(const Scene& scene, const Object& object) {
  return scene.sourcePath.empty() ? fmt::format("object '{}'", object.path)
                                  : fmt::format("{}: object '{}'", scene.sourcePath, object.path);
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

Scene ProxyWithFaces(const Scene& scene, int64_t faces) {
  const size_t total = scene.TriangleCount();
  ProxyParams pp;
  pp.ratio = faces > 0 && size_t(faces) < total ? double(faces) / double(total) : 1.0;
  return MakeProxy(scene, pp);
}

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

}  // namespace smoe
