// The background estimate of preprocessing: the exact per-channel median of the colours of the
// pixels whose rays miss the proxy, from 16-bit histograms (MissHistogram in
// preprocess_internal.h). In: the reprojection's miss codes or byte counts per view; out: the
// SAMPLES background colour.
#include <array>
#include <cstdint>
#include <vector>

#include "preprocess_internal.h"
#include "smoe/io/image.h"

namespace smoe::preprocess_detail {

const std::array<uint16_t, 256>& MissCodeOfByte() {
  static const std::array<uint16_t, 256> table = [] {
    std::array<uint16_t, 256> t;
    for (int v = 0; v < 256; ++v) t[size_t(v)] = MissCode(ByteToFloat()[size_t(v)]);
    return t;
  }();
  return table;
}

void MissHistogram::AddCodes(const UninitVector<uint16_t>& codes) {
  // One pass over the (r, g, b) triples; per channel, a run of one code (a plain background)
  // is added once: one increment per pixel of the same bin would wait on the previous one.
  const size_t n = codes.size() / 3 * 3;
  if (n == 0) return;
  uint16_t code[3] = {codes[0], codes[1], codes[2]};
  uint64_t run[3] = {0, 0, 0};
  for (size_t i = 0; i < n; i += 3)
    for (size_t c = 0; c < 3; ++c) {
      if (codes[i + c] != code[c]) {
        bins[c * 65536 + code[c]] += run[c];
        code[c] = codes[i + c];
        run[c] = 0;
      }
      ++run[c];
    }
  for (size_t c = 0; c < 3; ++c) bins[c * 65536 + code[c]] += run[c];
  count += int64_t(n / 3);
}

void MissHistogram::AddByteCounts(const std::vector<uint64_t>& counts, const std::array<uint16_t, 256>& codeOfByte) {
  if (counts.size() != 3 * 256) return;
  uint64_t pixels = 0;
  for (size_t c = 0; c < 3; ++c)
    for (size_t v = 0; v < 256; ++v) {
      bins[c * 65536 + codeOfByte[v]] += counts[c * 256 + v];
      if (c == 0) pixels += counts[v];
    }
  count += int64_t(pixels);
}

void MissHistogram::Add(const MissHistogram& o) {
  for (size_t i = 0; i < bins.size(); ++i) bins[i] += o.bins[i];
  count += o.count;
}

Vec3f MissHistogram::Median() const {
  Vec3f m = Vec3f::Zero();
  if (count == 0) return m;
  for (int k = 0; k < 3; ++k) {
    int64_t acc = 0;
    for (int v = 0; v < 65536; ++v) {
      acc += int64_t(bins[size_t(k) * 65536 + v]);
      if (2 * acc >= count) { m[k] = float(v) / 65535.f; break; }
    }
  }
  return m;
}

}  // namespace smoe::preprocess_detail
