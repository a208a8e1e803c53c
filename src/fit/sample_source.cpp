// The fitter's samples (fit_internal.h): the non-repeat samples of SAMPLES blocks, decoded once
// into memory when they fit (FitParams::memory), else read again at every use; in the base
// layer's space (x, d, c) or, after UseResidualSpace, the residual layer's (x, r, c'), with
// r = 2 (n.d) n - d and c' = (c - base(x, d) + 1) / 2 (regression.h, "Layers").
#include <algorithm>
#include <cmath>

#include "fit_internal.h"
#include "smoe/core/parallel.h"

namespace smoe::fit {

namespace {

void Append(const Sample& s, std::vector<float>& out, std::vector<float>* normals) {
  out.insert(out.end(), s.position.data(), s.position.data() + 3);
  out.insert(out.end(), s.direction.data(), s.direction.data() + 3);
  out.insert(out.end(), s.color.data(), s.color.data() + 3);
  if (normals) normals->insert(normals->end(), s.normal.data(), s.normal.data() + 3);
}

}  // namespace

void Center(std::vector<float>& y, const Vec3d& origin) {
  for (size_t i = 0; i + kY <= y.size(); i += kY)
    for (int j = 0; j < 3; ++j) y[i + j] = static_cast<float>(y[i + j] - origin[j]);
}

SampleSource::SampleSource(std::string folder, const SamplesIndex& index, bool cache)
    : folder_(std::move(folder)), index_(index), cached_(cache) {
  if (!cache) {
    // Window reads cannot check a block's checksum, so every block is read whole once first:
    // a corrupted or misplaced block is refused whatever --memory allows to cache.
    ParallelForEach(static_cast<int64_t>(index.blocks.size()),
                    [&](int64_t b) { (void)ReadBlock(folder_, index_, static_cast<int>(b)); });
    return;
  }
  blocks_.resize(index.blocks.size());
  ParallelForEach(static_cast<int64_t>(index.blocks.size()), [&](int64_t b) {
    const Block blk = ReadBlock(folder_, index_, static_cast<int>(b));
    BlockCache& c = blocks_[size_t(b)];
    for (size_t i = 0; i < blk.samples.size(); ++i) {
      if (blk.samples[i].repeat) continue;
      Append(blk.samples[i], c.y, &c.n);
      c.stored.push_back(static_cast<int64_t>(i));
    }
  });
}

void SampleSource::Read(int block, int64_t a, int64_t b, std::vector<float>& out, std::vector<float>* normals) const {
  if (b <= a) return;
  const size_t at = out.size();
  const float* n = nullptr;
  const float* base = nullptr;
  std::vector<float> rn, rbase;
  if (cached_) {
    const BlockCache& c = blocks_[size_t(block)];
    const auto lo = std::lower_bound(c.stored.begin(), c.stored.end(), a) - c.stored.begin();
    const auto hi = std::lower_bound(c.stored.begin(), c.stored.end(), b) - c.stored.begin();
    out.insert(out.end(), c.y.begin() + lo * kY, c.y.begin() + hi * kY);
    if (normals) normals->insert(normals->end(), c.n.begin() + lo * 3, c.n.begin() + hi * 3);
    n = c.n.data() + lo * 3;
    if (base_) base = c.base.data() + lo * 3;
  } else if (!base_) {
    for (const Sample& s : ReadBlockSamples(folder_, index_, block, a, b - a))
      if (!s.repeat) Append(s, out, &rn);
    if (normals) normals->insert(normals->end(), rn.begin(), rn.end());
  } else {
    // The base colour is evaluated in the groups the cached path uses (kBaseGroup stored
    // indices), so the samples of the window are read with their whole groups.
    const int64_t a0 = a / kBaseGroup * kBaseGroup, b0 = (b + kBaseGroup - 1) / kBaseGroup * kBaseGroup;
    std::vector<float> y;
    std::vector<int64_t> stored;
    const std::vector<Sample> read = ReadBlockSamples(folder_, index_, block, a0, b0 - a0);
    for (size_t i = 0; i < read.size(); ++i)
      if (!read[i].repeat) Append(read[i], y, &rn), stored.push_back(a0 + int64_t(i));
    rbase.resize(stored.size() * 3);
    RegressionScratch scratch;
    BaseColour(index_.blocks[size_t(block)].objectId, y.data(), stored.data(), int64_t(stored.size()), rbase.data(),
               scratch);
    const auto lo = std::lower_bound(stored.begin(), stored.end(), a) - stored.begin();
    const auto hi = std::lower_bound(stored.begin(), stored.end(), b) - stored.begin();
    out.insert(out.end(), y.begin() + lo * kY, y.begin() + hi * kY);
    if (normals) normals->insert(normals->end(), rn.begin() + lo * 3, rn.begin() + hi * 3);
    n = rn.data() + lo * 3;
    base = rbase.data() + lo * 3;
  }
  if (base_) ToResidual(out.data() + at, n, base, int64_t((out.size() - at) / kY));
}

void SampleSource::BaseColour(int objectId, const float* y, const int64_t* stored, int64_t count, float* rgb,
                              RegressionScratch& scratch) const {
  const PreparedObject& po = (*base_)[size_t(objectId)];
  const Vec3d& origin = origin_[size_t(objectId)];
  const RegressionParams rp;
  // A group is the samples of kBaseGroup consecutive stored indices: close together (a leaf of
  // the partition), so they share one BVH query of the base layer, and the same whether the
  // block is cached or read window by window (the culled regression depends on the group).
  float u[6 * kBaseGroup];
  for (int64_t g = 0; g < count;) {
    int m = 1;
    while (g + m < count && stored[g + m] / kBaseGroup == stored[g] / kBaseGroup) ++m;
    for (int i = 0; i < m; ++i) {
      const float* ys = y + (g + i) * kY;
      for (int j = 0; j < 3; ++j) u[j * m + i] = static_cast<float>(ys[j] - origin[j]);
      for (int j = 3; j < 6; ++j) u[j * m + i] = ys[j];
    }
    EvaluateObject(po, PointsSoA{u, m, m}, rp, Vec3f::Zero(), rgb + 3 * g, nullptr, &scratch);
    g += m;
  }
}

void SampleSource::ToResidual(float* y, const float* n, const float* base, int64_t count) {
  for (int64_t i = 0; i < count; ++i) {
    float* ys = y + i * kY;
    const float* ns = n + i * 3;
    const float t = 2.f * (ns[0] * ys[3] + ns[1] * ys[4] + ns[2] * ys[5]);
    float r[3];
    for (int j = 0; j < 3; ++j) r[j] = t * ns[j] - ys[3 + j];
    const float l = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    for (int j = 0; j < 3; ++j) ys[3 + j] = l > 0 ? r[j] / l : ys[3 + j];
    for (int c = 0; c < 3; ++c) ys[6 + c] = std::clamp(0.5f * (ys[6 + c] - base[3 * i + c] + 1.f), 0.f, 1.f);
  }
}

void SampleSource::UseResidualSpace(const std::vector<PreparedObject>& base, const std::vector<Vec3d>& origin) {
  base_ = &base;
  origin_ = origin;
  if (!cached_) return;
  ThreadLocal<RegressionScratch> scratch;
  ParallelForEach(static_cast<int64_t>(blocks_.size()), [&](int64_t b) {
    BlockCache& c = blocks_[size_t(b)];
    c.base.resize(c.y.size() / kY * 3);
    BaseColour(index_.blocks[size_t(b)].objectId, c.y.data(), c.stored.data(), int64_t(c.stored.size()), c.base.data(),
               scratch.Get());
  });
}

}  // namespace smoe::fit
