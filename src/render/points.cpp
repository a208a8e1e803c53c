// Point-splat viewer of SAMPLES (2020 thesis, section 5.3 "visualisation tool"; PIPELINE.md
// `render --method points`). A sample (x, d, c) is visible from a viewer at e when
// angle(d, (e - x) / |e - x|) <= --angle: it is one ray of the surface light field that (nearly)
// reaches the viewer. Splats are depth tested by distance to the camera.
#include "smoe/render/points.h"

#include <chrono>
#include <cmath>
#include <limits>

#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/io/image.h"

namespace smoe {

void PointsParams::Validate() const {
  if (!(angleDeg > 0 && angleDeg <= 180)) throw Error("--angle {} must be in (0, 180] degrees", angleDeg);
  if (splatRadius < 0 || splatRadius > 16) throw Error("splat radius {} must be in 0..16 pixels", splatRadius);
  if (flattenAxis < -1 || flattenAxis > 2) throw Error("--flatten axis {} must be x, y or z", flattenAxis);
  if (!std::isfinite(flattenValue)) throw Error("flatten plane value must be finite");
  for (int k = 0; k < 3; ++k)
    if (!(background[k] >= 0 && background[k] <= 1)) throw Error("--background must be in [0, 1]");
}

PointCloud LoadPointCloud(const std::string& folder, const SamplesIndex& index, const PointsParams& params) {
  params.Validate();
  PointCloud cloud;
  for (size_t b = 0; b < index.blocks.size(); ++b) {
    Block block = ReadBlock(folder, index, int(b));
    std::vector<Sample> kept;
    kept.reserve(block.samples.size());
    Bounds3f bounds;
    for (Sample& s : block.samples) {
      if (s.repeat) continue;
      if (params.flattenAxis >= 0) {
        // Move along the ray the sample represents onto the plane: a flattened surface light
        // field is a planar light field whose focus plane is that plane (thesis, fig. 5.8).
        const float dk = s.direction[params.flattenAxis];
        if (std::abs(dk) < 1e-6f) continue;
        const float t = (float(params.flattenValue) - s.position[params.flattenAxis]) / dk;
        s.position += t * s.direction;
        s.position[params.flattenAxis] = float(params.flattenValue);
      }
      bounds.Extend(s.position);
      kept.push_back(s);
    }
    BlockInfo info = index.blocks[b];
    info.bounds = bounds;
    cloud.blocks.push_back(info);
    cloud.samples.push_back(std::move(kept));
  }
  return cloud;
}

namespace {

// Conservative frustum test: a block is outside when all 8 corners lie beyond one side of the
// image (pinhole) or behind the camera. Fisheye cameras only cull blocks fully behind them.
bool OutsideView(const Camera& cam, const Bounds3f& b) {
  if (b.Empty()) return true;
  const Mat3d r = cam.worldFromCamera.topLeftCorner<3, 3>().transpose();
  const Vec3d c = cam.Center();
  int behind = 0, left = 0, right = 0, top = 0, bottom = 0;
  for (int i = 0; i < 8; ++i) {
    const Vec3d p((i & 1) ? b.max.x() : b.min.x(), (i & 2) ? b.max.y() : b.min.y(), (i & 4) ? b.max.z() : b.min.z());
    const Vec3d q = r * (p - c);
    if (q.z() >= 0) { ++behind; continue; }
    if (cam.model != CameraModel::Pinhole) continue;
    const double x = cam.cx + cam.fx * q.x() / -q.z(), y = cam.cy - cam.fy * q.y() / -q.z();
    left += x < 0;
    right += x >= cam.width;
    top += y < 0;
    bottom += y >= cam.height;
  }
  if (behind == 8) return true;
  if (cam.model != CameraModel::Pinhole || behind > 0) return false;
  return left == 8 || right == 8 || top == 8 || bottom == 8;
}

struct Buffer {
  std::vector<float> depth;
  std::vector<Vec3f> color;
  int64_t drawn = 0;
};

void DrawLine(const Camera& cam, const Vec3d& a, const Vec3d& b, const Vec3f& color, Buffer& buf) {
  const int steps = 256;
  for (int i = 0; i <= steps; ++i) {
    const Vec3d p = a + (b - a) * (double(i) / steps);
    const auto px = Project(cam, p);
    if (!px) continue;
    const int x = int(std::floor(px->x())), y = int(std::floor(px->y()));
    if (x < 0 || y < 0 || x >= cam.width || y >= cam.height) continue;
    const size_t k = size_t(y) * cam.width + x;
    buf.depth[k] = 0;  // wireframe on top
    buf.color[k] = color;
  }
}

}  // namespace

PointsImage RenderPoints(const PointCloud& cloud, const Camera& cam, const PointsParams& params) {
  params.Validate();
  const auto start = std::chrono::steady_clock::now();
  const size_t nPix = size_t(cam.width) * cam.height;
  const float cosAngle = float(std::cos(params.angleDeg * kPi / 180.0));
  const Vec3f eye = cam.Center().cast<float>();
  const Mat3f camFromWorld = cam.worldFromCamera.topLeftCorner<3, 3>().transpose().cast<float>();
  std::vector<char> culled(cloud.blocks.size());
  int64_t nCulled = 0;
  for (size_t b = 0; b < cloud.blocks.size(); ++b) nCulled += (culled[b] = OutsideView(cam, cloud.blocks[b].bounds));

  // A fixed number of block chunks, each with its own depth buffer: chunk boundaries do not
  // depend on the thread count and buffers merge in chunk order, so output is deterministic.
  const int64_t nChunks = std::min<int64_t>(8, std::max<int64_t>(1, int64_t(cloud.blocks.size())));
  std::vector<Buffer> buffers(static_cast<size_t>(nChunks));
  const int64_t perChunk = (int64_t(cloud.blocks.size()) + nChunks - 1) / nChunks;
  ParallelFor(nChunks, 1, [&](int64_t c0, int64_t c1) {
    for (int64_t c = c0; c < c1; ++c) {
      Buffer& buf = buffers[size_t(c)];
      buf.depth.assign(nPix, std::numeric_limits<float>::infinity());
      buf.color.assign(nPix, Vec3f::Zero());
      const size_t b1 = size_t(std::min<int64_t>((c + 1) * perChunk, int64_t(cloud.blocks.size())));
      for (size_t b = size_t(c * perChunk); b < b1; ++b) {
        if (culled[b]) continue;
        for (const Sample& s : cloud.samples[b]) {
          const Vec3f toEye = eye - s.position;
          const float dist = toEye.norm();
          if (!(dist > 0) || s.direction.dot(toEye) < cosAngle * dist) continue;
          std::optional<Vec2d> px;
          const Vec3f local = camFromWorld * (s.position - eye);
          if (cam.model == CameraModel::Pinhole) {
            if (!(local.z() < 0)) continue;
            px = Vec2d(cam.cx + cam.fx * local.x() / -local.z(), cam.cy - cam.fy * local.y() / -local.z());
          } else {
            px = ProjectDirection(cam, local.cast<double>());
            if (!px) continue;
          }
          const int x = int(std::floor(px->x())), y = int(std::floor(px->y()));
          if (x < -params.splatRadius || y < -params.splatRadius || x >= cam.width + params.splatRadius ||
              y >= cam.height + params.splatRadius)
            continue;
          bool any = false;
          for (int yy = std::max(0, y - params.splatRadius); yy <= std::min(cam.height - 1, y + params.splatRadius); ++yy)
            for (int xx = std::max(0, x - params.splatRadius); xx <= std::min(cam.width - 1, x + params.splatRadius); ++xx) {
              const size_t k = size_t(yy) * cam.width + xx;
              if (dist < buf.depth[k]) {
                buf.depth[k] = dist;
                buf.color[k] = s.color;
              }
              any = true;
            }
          buf.drawn += any;
        }
      }
    }
  });
  Buffer out;
  out.depth.assign(nPix, std::numeric_limits<float>::infinity());
  out.color.assign(nPix, params.background);
  for (const Buffer& buf : buffers) {
    out.drawn += buf.drawn;
    for (size_t k = 0; k < nPix; ++k)
      if (buf.depth[k] < out.depth[k]) {
        out.depth[k] = buf.depth[k];
        out.color[k] = buf.color[k];
      }
  }
  if (params.showBlocks) {
    for (const BlockInfo& b : cloud.blocks) {
      if (b.bounds.Empty()) continue;
      const Vec3d lo = b.bounds.min.cast<double>(), hi = b.bounds.max.cast<double>();
      for (int e = 0; e < 12; ++e) {
        // The 12 box edges: 4 along each axis.
        const int axis = e / 4, i = e % 4;
        Vec3d a = lo, c = lo;
        const int u = (axis + 1) % 3, v = (axis + 2) % 3;
        a[u] = c[u] = (i & 1) ? hi[u] : lo[u];
        a[v] = c[v] = (i & 2) ? hi[v] : lo[v];
        a[axis] = lo[axis];
        c[axis] = hi[axis];
        DrawLine(cam, a, c, params.blockColor, out);
      }
    }
  }
  PointsImage img;
  img.width = cam.width;
  img.height = cam.height;
  img.rgb.resize(3 * nPix);
  for (size_t k = 0; k < nPix; ++k)
    for (int ch = 0; ch < 3; ++ch) img.rgb[3 * k + ch] = ToByte(out.color[k][ch]);
  img.pointsDrawn = out.drawn;
  img.blocksCulled = nCulled;
  img.splatMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return img;
}

}  // namespace smoe
