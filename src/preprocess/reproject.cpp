// Reprojection (PIPELINE.md "Stages", preprocess): one training view's pixels become samples on
// the proxy (ReprojectView: cast each pixel's ray, or unproject the data set's depth), with the
// depth convention decided from the views (DecidePlanar) and data-set objects mapped to proxy
// objects (MapObjects). In: a data set's frame and the proxy's ray caster; out: ViewSamples.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <optional>
#include <utility>

#include "preprocess_internal.h"
#include "smoe/core/error.h"
#include "smoe/io/image.h"

namespace smoe {
namespace preprocess_detail {
namespace {

// The surface normal at pixel (x, y) of a depth map (--depth dataset, where no proxy hit gives
// one): the cross product of central differences of the unprojected neighbours (one-sided where a
// neighbour has no depth), turned towards the camera; toCamera when the neighbours give none.
Vec3f DepthNormal(const Camera& cam, const std::vector<float>& depth, int x, int y, bool planar, const Vec3f& toCamera) {
  const auto at = [&](int u, int v) -> std::optional<Vec3d> {
    if (u < 0 || v < 0 || u >= cam.width || v >= cam.height) return std::nullopt;
    const float d = depth[size_t(v) * size_t(cam.width) + size_t(u)];
    if (!ValidDepth(d)) return std::nullopt;
    const Vec2d px(u + 0.5, v + 0.5);
    const auto ray = GenerateRay(cam, px);
    if (!ray) return std::nullopt;
    return ray->origin + DepthToDistance(cam, px, d, planar) * ray->direction;
  };
  const auto centre = at(x, y);
  const auto diff = [&](int dx, int dy) -> std::optional<Vec3d> {
    const auto a = at(x + dx, y + dy), b = at(x - dx, y - dy);
    if (a && b) return *a - *b;
    if (a && centre) return *a - *centre;
    if (b && centre) return *centre - *b;
    return std::nullopt;
  };
  const auto du = diff(1, 0), dv = diff(0, 1);
  if (!du || !dv) return toCamera;
  Vec3f n = du->cross(*dv).cast<float>();
  if (!(n.squaredNorm() > 0.f) || !n.allFinite()) return toCamera;
  n.normalize();
  return n.dot(toCamera) < 0.f ? Vec3f(-n) : n;
}

// Reprojection agreement of one depth convention between two overlapping views: median relative
// error between the depth predicted in view j from view i's unprojected pixels and view j's own.
double ReprojectionError(const Dataset& ds, int fi, int fj, const FrameImages& a, const FrameImages& b,
                         bool planar, int64_t& used) {
  const Camera& ci = ds.frames[fi].camera;
  const Camera& cj = ds.frames[fj].camera;
  const Mat3d rj = cj.worldFromCamera.topLeftCorner<3, 3>();
  std::vector<double> errs;
  const int step = std::max(1, std::min(a.width, a.height) / 64);
  for (int y = 0; y < a.height; y += step)
    for (int x = 0; x < a.width; x += step) {
      const float d = a.depthMeters[size_t(y) * a.width + x];
      if (!ValidDepth(d)) continue;
      const Vec2d px(x + 0.5, y + 0.5);
      const auto ray = GenerateRay(ci, px);
      if (!ray) continue;
      const Vec3d p = ray->origin + DepthToDistance(ci, px, d, planar) * ray->direction;
      const auto q = Project(cj, p);
      if (!q || q->x() < 0 || q->y() < 0 || q->x() >= cj.width || q->y() >= cj.height) continue;
      const int qx = int(q->x()), qy = int(q->y());
      const float stored = b.depthMeters[size_t(qy) * b.width + qx];
      if (!ValidDepth(stored)) continue;
      const Vec3d local = rj.transpose() * (p - cj.Center());
      const double predicted = planar ? -local.z() : local.norm();
      errs.push_back(std::abs(predicted - stored) / stored);
    }
  used += int64_t(errs.size());
  if (errs.empty()) return std::numeric_limits<double>::infinity();
  std::nth_element(errs.begin(), errs.begin() + errs.size() / 2, errs.end());
  return errs[errs.size() / 2];
}

}  // namespace

bool DecidePlanar(const Dataset& ds, const std::vector<int>& frames, std::string& note) {
  std::vector<std::pair<int, int>> pairs;
  for (size_t i = 0; i < frames.size() && pairs.size() < 6; i += std::max<size_t>(1, frames.size() / 6)) {
    int best = -1;
    double bestD = 1e300;
    for (size_t j = 0; j < frames.size(); ++j) {
      if (j == i) continue;
      const double dist = (ds.frames[frames[i]].camera.Center() - ds.frames[frames[j]].camera.Center()).norm();
      if (dist < bestD) { bestD = dist; best = int(j); }
    }
    if (best >= 0) pairs.push_back({frames[i], frames[best]});
  }
  double errPlanar = 0, errEuclid = 0;
  int64_t usedP = 0, usedE = 0;
  int nPairs = 0;
  for (auto [i, j] : pairs) {
    const FrameImages a = LoadFrame(ds, i, true, false, false, false), b = LoadFrame(ds, j, true, false, false, false);
    if (a.depthMeters.empty() || b.depthMeters.empty()) continue;
    const double ep = ReprojectionError(ds, i, j, a, b, true, usedP);
    const double ee = ReprojectionError(ds, i, j, a, b, false, usedE);
    if (!std::isfinite(ep) || !std::isfinite(ee)) continue;
    errPlanar += ep;
    errEuclid += ee;
    ++nPairs;
  }
  const bool declared = ds.depthType == DepthType::Planar;
  if (nPairs == 0) {
    note = fmt::format("depth type: auto found no overlapping views with depth; using the declared {}",
                       declared ? "planar" : "euclidean");
    return declared;
  }
  const bool planar = errPlanar <= errEuclid;
  note = fmt::format("depth type: auto chose {} (median relative reprojection error {:.2e} planar vs {:.2e} "
                     "euclidean over {} view pairs)",
                     planar ? "planar" : "euclidean", errPlanar / nPairs, errEuclid / nPairs, nPairs);
  return planar;
}

std::vector<int> MapObjects(const Dataset& ds, const Scene& proxy) {
  std::vector<int> map(ds.objects.size(), -1);
  for (size_t i = 0; i < ds.objects.size(); ++i) {
    map[i] = proxy.FindObject(ds.objects[i]);
    if (map[i] < 0) Warn("data-set object '{}' is not in the proxy; its pixels use the nearest proxy object", ds.objects[i]);
  }
  return map;
}

}  // namespace preprocess_detail

using namespace preprocess_detail;

ViewSamples ReprojectView(const Dataset& ds, int frame, const RayCaster& proxy, const PreprocessParams& params,
                          bool planarDepth, const std::vector<int>& objectMap, bool decode) {
  const Frame& f = ds.frames[frame];
  const Camera& cam = f.camera;
  const bool useDepth = params.depth == DepthSource::Dataset;
  const FrameImages img = LoadFrame(ds, frame, useDepth, useDepth, true, /*strictDepth=*/false, /*bytes=*/true);
  // Colours of an 8-bit image come as bytes: stored colours and miss codes by table (the same
  // values as from floats: ByteToFloat is ReadImage's x / 255).
  const bool bytes = !img.rgb8.empty();
  if (useDepth && img.depthMeters.empty())
    throw Error("{}: frame {} '{}' has no depth map, but --depth dataset needs one", ds.sourceFile, frame, f.filePath);
  const float diag = proxy.scene().Bounds().Diagonal();
  const float tolerance = float(params.objectTolerance) * diag;

  ViewSamples out;
  out.pixels = int64_t(cam.width) * cam.height;
  if (decode) out.samples.reserve(size_t(out.pixels));
  out.encoded.reserve(size_t(out.pixels) * kSampleBytes);
  out.objectIds.reserve(size_t(out.pixels));
  // Sized for every pixel and cut to the misses at the end: written through a pointer, without
  // push_back's capacity check per channel (three quarters of a typical view's pixels miss).
  // An 8-bit image counts its misses' bytes per channel instead, by runs of one colour (a
  // plain background is one long run): no 16-bit codes are written and read back, and the
  // histogram is the same (MissHistogram::AddByteCounts).
  if (!bytes) out.missCodes.resize(3 * size_t(out.pixels));
  uint16_t* missCode = out.missCodes.data();
  uint32_t runColour = 0;
  uint64_t runLength = 0;
  if (bytes) out.missBytes.assign(3 * 256, 0);
  const auto endRun = [&] {
    for (size_t c = 0; c < 3; ++c) out.missBytes[256 * c + ((runColour >> (8 * c)) & 255)] += runLength;
    runLength = 0;
  };
  const Vec3d origin = cam.Center();
  const size_t W = size_t(cam.width);
  std::vector<Vec3d> rowDirs(W), dirs;
  const std::unique_ptr<bool[]> inside(new bool[W]);
  std::vector<int> rayPixel, hitObject(W);
  std::vector<float> hitDistance(W);
  // A row's samples, quantised to their stored form together (EncodeSamples encodes directions
  // side by side) and appended in pixel order. Samples are quantised exactly as SAMPLES stores
  // them as they are produced, so that in-memory and out-of-core runs (which round-trip through
  // bucket files) agree bit for bit; later stages copy these bytes (buckets, blocks).
  // (No Sample per hit: positions, directions and quantised colours go to EncodeSampleArrays; an
  // 8-bit colour is quantised by table, QuantiseColour of its float as ReadImage gives it.)
  // A row has at most W hits: written by index, without push_back's capacity checks.
  std::vector<Vec3f> rowPositions(W), rowDirections(W), rowNormals(W), hitNormal(W);
  std::vector<uint16_t> rowColours(3 * W);
  size_t hits = 0;
  std::array<uint16_t, 256> colourOfByte;
  for (size_t v = 0; v < 256; ++v) colourOfByte[v] = QuantiseColour(ByteToFloat()[v]);
  const auto addSample = [&](const Vec3f& position, const Vec3f& direction, const Vec3f& normal, size_t p, int object) {
    rowPositions[hits] = position;
    rowDirections[hits] = direction;
    rowNormals[hits] = normal;
    uint16_t* colour = rowColours.data() + 3 * hits;
    if (bytes) {
      for (size_t k = 0; k < 3; ++k) colour[k] = colourOfByte[img.rgb8[3 * p + k]];
    } else {
      const Vec3f c = Vec3f(img.rgb[3 * p], img.rgb[3 * p + 1], img.rgb[3 * p + 2]).cwiseMax(0.f).cwiseMin(1.f);
      for (int k = 0; k < 3; ++k) colour[k] = QuantiseColour(c[k]);
    }
    ++hits;
    out.objectIds.push_back(object);
  };
  // Misses of the 8-bit pixels [p0, p1) (a culled span holds most of a view's misses), with the
  // run in registers: through the lambda's captures it went to memory at every pixel, a chain of
  // store-to-load waits.
  const auto addMissSpan = [&](size_t p0, size_t p1) {
    out.skippedMiss += int64_t(p1 - p0);
    uint32_t colour = runColour;
    uint64_t length = runLength;
    for (const uint8_t *c = img.rgb8.data() + 3 * p0, *end = img.rgb8.data() + 3 * p1; c < end; c += 3) {
      const uint32_t v = uint32_t(c[0]) | (uint32_t(c[1]) << 8) | (uint32_t(c[2]) << 16);
      if (v != colour) {
        runColour = colour, runLength = length;
        endRun();
        colour = v, length = 0;
      }
      ++length;
    }
    runColour = colour, runLength = length;
  };
  const auto addMiss = [&](size_t p) {
    if (bytes) return addMissSpan(p, p + 1);
    ++out.skippedMiss;
    for (int k = 0; k < 3; ++k) *missCode++ = MissCode(img.rgb[3 * p + size_t(k)]);
  };
  dirs.reserve(W);
  rayPixel.reserve(W);
  // Pinhole views with proxy depth: a pixel whose centre lies outside the projections of all the
  // objects' bounding boxes cannot hit (a box in front of the camera projects into the bounding
  // rectangle of its projected corners), so its ray is not traced: it is a miss. Rectangles are
  // padded by 2 pixels against rounding; a box not wholly in front of the camera turns the cull
  // off for the view. Misses cost Embree little each, but three quarters of the pixels miss.
  struct Rect {
    double u0, u1, v0, v1;
  };
  std::vector<Rect> rects;
  bool cull = !useDepth && cam.model == CameraModel::Pinhole;
  if (cull) {
    const Mat3d rt = cam.worldFromCamera.topLeftCorner<3, 3>().transpose();
    for (size_t o = 0; o < proxy.scene().objects.size(); ++o) {
      if (proxy.scene().objects[o].mesh.TriangleCount() == 0) continue;
      const Bounds3f& b = proxy.objectBounds()[o];
      Rect r{1e300, -1e300, 1e300, -1e300};
      for (int c = 0; c < 8 && cull; ++c) {
        const Vec3d corner(c & 1 ? b.max.x() : b.min.x(), c & 2 ? b.max.y() : b.min.y(), c & 4 ? b.max.z() : b.min.z());
        const Vec3d local = rt * (corner - origin);
        if (!(local.z() < -1e-9 * (1 + local.norm()))) { cull = false; break; }
        const double u = cam.cx + cam.fx * local.x() / -local.z(), v = cam.cy - cam.fy * local.y() / -local.z();
        r = {std::min(r.u0, u - 2), std::max(r.u1, u + 2), std::min(r.v0, v - 2), std::max(r.v1, v + 2)};
      }
      rects.push_back(r);
    }
  }
  std::vector<uint8_t> reach(W, 1);
  for (int y = 0; y < cam.height; ++y) {
    dirs.clear();
    rayPixel.clear();
    if (cull) {
      // Directions are made only for the span of pixels that can hit (a pinhole camera has every
      // pixel inside its field of view).
      std::fill(reach.begin(), reach.end(), uint8_t(0));
      const double v = y + 0.5;
      int first = cam.width, last = -1;
      for (const Rect& r : rects) {
        if (v < r.v0 || v > r.v1) continue;
        // Pixels x with x + 0.5 in [u0, u1].
        const double a = std::max(0.0, std::ceil(r.u0 - 0.5)), b = std::min(double(W) - 1, std::floor(r.u1 - 0.5));
        if (a > b) continue;
        std::fill(reach.begin() + long(a), reach.begin() + long(b) + 1, uint8_t(1));
        first = std::min(first, int(a));
        last = std::max(last, int(b));
      }
      std::fill(inside.get(), inside.get() + W, true);
      if (first <= last) GenerateRowDirections(cam, y, first, last + 1, rowDirs.data() + first, inside.get() + first);
    } else {
      GenerateRowDirections(cam, y, 0, cam.width, rowDirs.data(), inside.get());
    }
    // Without a mask, a culled pixel is a miss before anything else is asked (inside: a pinhole
    // camera sees every pixel).
    const bool spans = cull && bytes && img.mask.empty();
    for (int x = 0; x < cam.width; ++x) {
      const size_t p = size_t(y) * cam.width + x;
      if (spans && !reach[size_t(x)]) {
        // The span's end: the next pixel that can hit (memchr scans many bytes per step).
        const void* next = std::memchr(reach.data() + x + 1, 1, size_t(cam.width - x - 1));
        const int e = next ? int(static_cast<const uint8_t*>(next) - reach.data()) : cam.width;
        addMissSpan(p, p + size_t(e - x));
        x = e - 1;
        continue;
      }
      if (!img.mask.empty() && img.mask[p] == 0) { ++out.skippedMasked; continue; }
      if (useDepth && !ValidDepth(img.depthMeters[p])) { ++out.skippedInvalidDepth; continue; }
      if (!inside[size_t(x)]) { ++out.skippedOutsideFov; continue; }
      if (!reach[size_t(x)]) {
        addMiss(p);
        continue;
      }
      dirs.push_back(rowDirs[size_t(x)]);
      rayPixel.push_back(x);
    }
    // One row of a camera is a coherent bundle (Embree's COHERENT flag pays off here). With
    // dataset depth the proxy is only asked for the object of pixels without an ID.
    if (!useDepth)
      proxy.IntersectFromOrigin(origin, dirs.data(), dirs.size(), hitDistance.data(), hitObject.data(), hitNormal.data());
    hits = 0;
    for (size_t r = 0; r < dirs.size(); ++r) {
      const int x = rayPixel[r];
      const size_t p = size_t(y) * cam.width + x;
      const Vec3f dirToCamera = (-dirs[r]).cast<float>();
      if (!useDepth) {
        if (hitObject[r] < 0) addMiss(p);
        else addSample((origin + double(hitDistance[r]) * dirs[r]).cast<float>(), dirToCamera, hitNormal[r], p, hitObject[r]);
        continue;
      }
      const double dist = DepthToDistance(cam, Vec2d(x + 0.5, y + 0.5), img.depthMeters[p], planarDepth);
      const Vec3f position = (origin + dist * dirs[r]).cast<float>();
      int object = -1;
      if (!img.objectIds.empty() && img.objectIds[p] > 0) {
        const int id = int(img.objectIds[p]) - 1;
        if (id < int(objectMap.size())) object = objectMap[size_t(id)];
      }
      if (object < 0) {
        const auto near = proxy.NearestObject(position, tolerance);
        if (near) object = *near;
      }
      if (object < 0) addMiss(p);
      else addSample(position, dirToCamera, DepthNormal(cam, img.depthMeters, x, y, planarDepth, dirToCamera), p, object);
    }
    const size_t at = out.encoded.size();
    out.encoded.resize(at + hits * kSampleBytes);
    EncodeSampleArrays(hits, rowPositions.data(), rowDirections.data(), rowNormals.data(), rowColours.data(),
                       out.encoded.data() + at);
    if (decode)
      for (size_t i = 0; i < hits; ++i) out.samples.push_back(DecodeSample(out.encoded.data() + at + i * kSampleBytes));
  }
  if (bytes) endRun();
  else out.missCodes.resize(size_t(missCode - out.missCodes.data()));
  return out;
}

}  // namespace smoe
