// The visual hull of a data set's foreground masks (algorithm and citations in visual_hull.h).
// In: a data set whose frames have masks, object IDs or alpha; out: a one-object Scene.
// Parallelism: voxel slices in parallel (each voxel's vote is independent), nothing else.
#include "smoe/preprocess/visual_hull.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/core/progress.h"
#include "smoe/io/image.h"
#include "smoe/preprocess/proxy.h"
#include "smoe/preprocess/surface_nets.h"
#include "smoe/scene/mesh_gen.h"

namespace smoe {
namespace {

struct MaskView {
  Camera camera;
  std::vector<uint8_t> fg;  // width * height, 1 = foreground
  bool touchesBorder = false;  // foreground on the image's border: the object may extend past it
};

MaskView LoadMask(const Dataset& ds, int frame) {
  const Frame& f = ds.frames[size_t(frame)];
  MaskView v;
  v.camera = f.camera;
  const size_t n = size_t(f.camera.width) * size_t(f.camera.height);
  if (!f.maskPath.empty()) {
    v.fg = LoadFrame(ds, frame, false, false, true).mask;
  } else if (!f.objectIdPath.empty()) {
    const FrameImages img = LoadFrame(ds, frame, false, true, false);
    v.fg.resize(img.objectIds.size());
    for (size_t i = 0; i < v.fg.size(); ++i) v.fg[i] = img.objectIds[i] > 0;
  } else {
    const ImageF img = ReadImage(f.imagePath);
    if (img.channels != 4)
      throw Error("{}: frame '{}' has no mask, object IDs or alpha channel: --from-masks needs one of them", ds.sourceFile,
                  f.filePath);
    v.fg.resize(n);
    for (size_t i = 0; i < n && i < img.pixels.size() / 4; ++i) v.fg[i] = img.pixels[4 * i + 3] > 0.f;
  }
  if (v.fg.size() != n)
    throw Error("{}: frame '{}': its mask has {} pixels, the camera {}x{}", ds.sourceFile, f.filePath, v.fg.size(),
                f.camera.width, f.camera.height);
  const int w = f.camera.width, h = f.camera.height;
  for (int x = 0; x < w && !v.touchesBorder; ++x) v.touchesBorder = v.fg[size_t(x)] || v.fg[size_t(h - 1) * size_t(w) + size_t(x)];
  for (int y = 0; y < h && !v.touchesBorder; ++y)
    v.touchesBorder = v.fg[size_t(y) * size_t(w)] || v.fg[size_t(y) * size_t(w) + size_t(w - 1)];
  return v;
}

// Occupancy of every voxel centre (1 kept, 0 carved), by the vote of visual_hull.h step 2.
std::vector<uint8_t> Carve(const std::vector<MaskView>& views, const VoxelGrid& g, double tolerance) {
  std::vector<uint8_t> occ(size_t(g.nx) * size_t(g.ny) * size_t(g.nz), 0);
  ParallelFor(g.nz, 1, [&](int64_t k0, int64_t k1) {
    for (int64_t k = k0; k < k1; ++k)
      for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i) {
          const Vec3d x = g.Centre(i, j, int(k));
          int in = 0, out = 0;
          for (const MaskView& v : views) {
            const auto px = Project(v.camera, x);
            if (!px || !((*px)[0] >= 0 && (*px)[1] >= 0 && (*px)[0] < v.camera.width && (*px)[1] < v.camera.height)) {
              // Outside the image: background when the whole object is in view, no vote otherwise.
              if (!v.touchesBorder) ++out;
              continue;
            }
            const size_t p = size_t((*px)[1]) * size_t(v.camera.width) + size_t((*px)[0]);
            (v.fg[p] ? in : out)++;
          }
          occ[g.Index(i, j, int(k))] = in + out >= 2 && out <= tolerance * (in + out);
        }
  });
  return occ;
}

// The box of the kept voxels of g, padded by `pad` voxels; empty when none is kept.
Bounds3f KeptBox(const std::vector<uint8_t>& occ, const VoxelGrid& g, int pad) {
  Bounds3f b;
  for (int k = 0; k < g.nz; ++k)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i)
        if (occ[g.Index(i, j, k)]) b.Extend(Vec3f(g.Centre(i, j, k).cast<float>()));
  if (b.Empty()) return b;
  const float r = float((pad + 0.5) * g.voxel);
  b.min.array() -= r;
  b.max.array() += r;
  return b;
}

}  // namespace

void VisualHullParams::Validate() const {
  if (resolution < 16 || resolution > 1024) throw Error("--resolution {} must be in [16, 1024] voxels", resolution);
  if (!(tolerance >= 0 && tolerance < 0.5)) throw Error("--tolerance {} must be in [0, 0.5)", tolerance);
  if (faces < 0 || (faces > 0 && faces < int64_t(kProxyMinFaces)))
    throw Error("--faces {} must be 0 (no decimation) or at least {}", faces, kProxyMinFaces);
  if (objectName.empty() || objectName.find('/') != std::string::npos)
    throw Error("object name '{}' must be non-empty without '/'", objectName);
}

namespace {

// Step 1 of visual_hull.h: the cameras' centres and the point nearest to all optical axes
// (least squares: sum_i (I - a_i a_i^T) (p - c_i) = 0), with a cube around it of the cameras'
// median distance.
Bounds3f SearchBox(const std::vector<Camera>& cameras) {
  Bounds3f box;
  Mat3d A = Mat3d::Zero();
  Vec3d rhs = Vec3d::Zero();
  for (const Camera& cam : cameras) {
    const Vec3d c = cam.Center(), a = cam.Forward();
    const Mat3d P = Mat3d::Identity() - a * a.transpose();
    A += P, rhs += P * c;
    box.Extend(Vec3f(c.cast<float>()));
  }
  const Eigen::JacobiSVD<Mat3d> svd(A, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Vec3d centre = box.Center().cast<double>();
  if (svd.singularValues()[2] > 1e-6 * svd.singularValues()[0]) centre = svd.solve(rhs);
  std::vector<double> dist;
  for (const Camera& cam : cameras) dist.push_back((cam.Center() - centre).norm());
  std::nth_element(dist.begin(), dist.begin() + long(dist.size() / 2), dist.end());
  const float r = float(std::max(dist[dist.size() / 2], 1e-9));
  box.Extend(Vec3f((centre - Vec3d::Constant(r)).cast<float>()));
  box.Extend(Vec3f((centre + Vec3d::Constant(r)).cast<float>()));
  return box;
}

}  // namespace

Scene BoxFromViews(const Dataset& ds, const std::string& split) {
  const std::vector<int> frames = ds.Split(split);
  if (frames.size() < 2) throw Error("{}: the {} split has {} views; a box needs at least 2", ds.sourceFile, split, frames.size());
  std::vector<Camera> cams;
  for (int f : frames) cams.push_back(ds.frames[size_t(f)].camera);
  const VoxelGrid g = GridOver(SearchBox(cams), 96);
  // The voxel centres inside every view's image (and in front of it).
  std::vector<uint8_t> seen(g.Size(), 0);
  ParallelFor(g.nz, 1, [&](int64_t k0, int64_t k1) {
    for (int64_t k = k0; k < k1; ++k)
      for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i) {
          const Vec3d x = g.Centre(i, j, int(k));
          bool all = true;
          for (const Camera& c : cams) {
            const auto px = Project(c, x);
            all = px && (*px)[0] >= 0 && (*px)[1] >= 0 && (*px)[0] < c.width && (*px)[1] < c.height;
            if (!all) break;
          }
          seen[g.Index(i, j, int(k))] = all;
        }
  });
  const Bounds3f box = KeptBox(seen, g, 1);
  if (box.Empty())
    throw Error("{}: no point is seen by all {} {} views: they share no region (make a proxy from masks or a mesh)",
                ds.sourceFile, cams.size(), split);
  Object o;
  o.path = "object";
  o.mesh = MakeBox(box.max - box.min, 8);
  TransformMesh(o.mesh, TranslationMatrix(box.Center().cast<double>()));
  Scene s;
  s.objects.push_back(std::move(o));
  return s;
}

VisualHullResult VisualHullFromMasks(const Dataset& ds, const VisualHullParams& p) {
  p.Validate();
  const std::vector<int> frames = ds.Split(p.split);
  if (frames.size() < 2) throw Error("{}: the {} split has {} views; a visual hull needs at least 2", ds.sourceFile, p.split, frames.size());
  std::vector<MaskView> views(frames.size());
  Progress progress("proxy: masks", int64_t(frames.size()));
  ParallelForEach(int64_t(frames.size()), [&](int64_t i) {
    views[size_t(i)] = LoadMask(ds, frames[size_t(i)]);
    progress.Add();
  });
  progress.Done();

  // Step 1.
  std::vector<Camera> cams;
  for (const MaskView& v : views) cams.push_back(v.camera);
  const Bounds3f box = SearchBox(cams);
  const VoxelGrid coarse = GridOver(box, 48);
  const Bounds3f kept = KeptBox(Carve(views, coarse, p.tolerance), coarse, 2);
  if (kept.Empty())
    throw Error("{}: no point is foreground in the views that see it: the masks and the poses disagree (or the masks "
                "are empty)",
                ds.sourceFile);
  // Step 2: the fine carving, with one empty voxel on every side so the surface closes.
  VoxelGrid g = GridOver(kept, p.resolution);
  const std::vector<uint8_t> inner = Carve(views, g, p.tolerance);
  VoxelGrid pg = g;
  pg.nx += 2, pg.ny += 2, pg.nz += 2;
  pg.origin -= Vec3d::Constant(g.voxel);
  std::vector<float> f(size_t(pg.nx) * size_t(pg.ny) * size_t(pg.nz), 0.f);
  VisualHullResult res;
  for (int k = 0; k < g.nz; ++k)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i)
        if (inner[g.Index(i, j, k)]) f[pg.Index(i + 1, j + 1, k + 1)] = 1.f, ++res.keptVoxels;
  // Step 3: a 3x3x3 binomial filter, then the 0.5 level.
  BinomialFilter(f, pg);
  Object o;
  o.path = p.objectName;
  o.mesh = SurfaceNets(f, pg, 0.5f);
  if (o.mesh.TriangleCount() == 0) throw Error("{}: the carved hull has no surface", ds.sourceFile);
  Scene hull;
  hull.objects.push_back(std::move(o));
  // Step 4: decimated like any proxy (welding, normals).
  res.scene = ProxyWithFaces(hull, p.faces);
  res.box = kept;
  res.voxel = g.voxel;
  res.views = int(views.size());
  return res;
}

}  // namespace smoe
