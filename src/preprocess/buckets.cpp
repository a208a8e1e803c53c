// The spatial buckets of out-of-core preprocessing (Buckets in preprocess_internal.h): samples
// appended per bucket in view order, flushed to one spill file and read back per bucket, a
// view's samples grouped by bucket (GroupForBuckets), and buckets too large for memory split
// into octant files (SplitBucketFile). In: encoded samples (samples.h); out: each bucket's
// samples in view and pixel order.
#include <algorithm>
#include <array>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <utility>

#include "preprocess_internal.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"

namespace smoe::preprocess_detail {
namespace fs = std::filesystem;

void Buckets::Flush() {
  if (!spill.is_open()) {
    spill.open(SpillPath(), std::ios::binary | std::ios::trunc);
    if (!spill) throw Error("cannot create the bucket spill file '{}'", SpillPath());
  }
  for (int64_t key : dirty) {
    std::vector<Run>& runs = pending[size_t(key)];
    Segment seg{spillBytes, 0};
    for (const Run& r : runs) {
      spill.write(reinterpret_cast<const char*>(r.bytes), std::streamsize(r.count * kSampleBytes));
      seg.bytes += r.count * kSampleBytes;
    }
    spillBytes += seg.bytes;
    segments[size_t(key)].push_back(seg);
    std::vector<Run>().swap(runs);
  }
  spill.flush();
  if (!spill) throw Error("cannot write the bucket spill file '{}' (disk full?)", SpillPath());
  dirty.clear();
  pendingBytes = 0;
}

void Buckets::CloseSpill() {
  if (!spill.is_open()) return;
  spill.close();
  if (!spill) throw Error("cannot write the bucket spill file '{}' (disk full?)", SpillPath());
}

template <typename Dest>
void Buckets::ReadSegments(int64_t key, const Dest& dest, int64_t pendingBytes) const {
  const int64_t flushed = counts[size_t(key)] * kSampleBytes - pendingBytes;
  std::ifstream in;
  if (!segments[size_t(key)].empty()) in.open(SpillPath(), std::ios::binary);
  int64_t at = 0;
  for (const Segment& seg : segments[size_t(key)]) {
    if (at + seg.bytes > flushed) break;
    in.seekg(seg.offset);
    in.read(reinterpret_cast<char*>(dest(seg.bytes)), std::streamsize(seg.bytes));
    if (!in) break;
    at += seg.bytes;
  }
  if ((!segments[size_t(key)].empty() && !in) || at != flushed)
    throw Error("bucket spill file '{}' is shorter than the {} samples written to bucket {}", SpillPath(),
                counts[size_t(key)], key);
}

std::vector<UninitVector<uint8_t>> Buckets::Read(int64_t key) {
  // emplace_back, not the (1, chunk) constructor: that copies a temporary chunk, which cost a
  // memcpy of every sample and twice the bucket's memory for a moment.
  std::vector<UninitVector<uint8_t>> bytes;
  bytes.emplace_back(size_t(counts[size_t(key)]) * kSampleBytes);
  uint8_t* next = bytes[0].data();
  ReadSegments(key, [&](int64_t n) { return std::exchange(next, next + n); }, PendingBytesOf(key));
  MoveRuns(pending[size_t(key)], next);
  return bytes;
}

void Buckets::CopyToFile(int64_t key, const std::string& path) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  std::vector<uint8_t> seg;
  ReadSegments(key, [&](int64_t n) {
    if (!seg.empty()) out.write(reinterpret_cast<const char*>(seg.data()), std::streamsize(seg.size()));
    seg.resize(size_t(n));
    return seg.data();
  }, PendingBytesOf(key));
  out.write(reinterpret_cast<const char*>(seg.data()), std::streamsize(seg.size()));
  for (const Run& r : pending[size_t(key)])
    out.write(reinterpret_cast<const char*>(r.bytes), std::streamsize(r.count * kSampleBytes));
  std::vector<Run>().swap(pending[size_t(key)]);
  out.close();
  if (!out) throw Error("cannot write bucket file '{}' (disk full?)", path);
}

void Buckets::Discard(int64_t key) const {
  std::vector<std::pair<int64_t, int64_t>> ranges;
  for (const Segment& seg : segments[size_t(key)]) ranges.push_back({seg.offset, seg.bytes});
  DiscardFileRanges(SpillPath(), ranges);
}

void GroupForBuckets(const Buckets& buckets, ViewSamples& v) {
  const size_t n = v.objectIds.size();
  std::vector<uint32_t> keys(n);
  for (size_t s = 0; s < n; ++s)
    keys[s] = uint32_t(buckets.Key(v.objectIds[s], EncodedPosition(v.encoded.data() + s * kSampleBytes)));
  // Neighbouring pixels mostly land in one bucket: keys are counted and moved a run at a time.
  std::vector<int64_t> next(size_t(buckets.KeyCount()) + 1, 0);
  ForEachRun(keys.data(), n, [&](size_t s, size_t e) { next[size_t(keys[s]) + 1] += int64_t(e - s); });
  v.runKeys.clear();
  v.runStarts.assign(1, 0);
  for (size_t k = 0; k + 1 < next.size(); ++k) {
    if (next[k + 1] == 0) continue;
    v.runKeys.push_back(int64_t(k));
    v.runStarts.push_back(v.runStarts.back() + next[k + 1]);
  }
  for (size_t k = 1; k < next.size(); ++k) next[k] += next[k - 1];
  UninitVector<uint8_t> grouped(n * kSampleBytes);
  ForEachRun(keys.data(), n, [&](size_t s, size_t e) {
    std::memcpy(grouped.data() + size_t(next[keys[s]]) * kSampleBytes, v.encoded.data() + s * kSampleBytes,
                (e - s) * kSampleBytes);
    next[keys[s]] += int64_t(e - s);
  });
  v.encoded = std::move(grouped);
}

std::vector<UninitVector<uint8_t>> ReadBucket(const std::string& path, int64_t count) {
  std::vector<UninitVector<uint8_t>> bytes;  // emplace_back: see Buckets::Read
  bytes.emplace_back(size_t(count) * kSampleBytes);
  std::ifstream in(path, std::ios::binary);
  in.read(reinterpret_cast<char*>(bytes[0].data()), std::streamsize(bytes[0].size()));
  if (!in || in.gcount() != std::streamsize(bytes[0].size()))
    throw Error("bucket file '{}' is shorter than the {} samples written to it", path, count);
  return bytes;
}

namespace {

// Reads a bucket file in chunks of the stored form (bounded memory), one record at a time.
template <typename F>
void StreamBucket(const std::string& path, int64_t count, const F& onRecord) {
  std::ifstream in(path, std::ios::binary);
  std::vector<uint8_t> bytes;
  const int64_t chunk = 1 << 16;
  for (int64_t done = 0; done < count; done += chunk) {
    const int64_t n = std::min(chunk, count - done);
    bytes.resize(size_t(n) * kSampleBytes);
    in.read(reinterpret_cast<char*>(bytes.data()), std::streamsize(bytes.size()));
    if (!in) throw Error("bucket file '{}' is shorter than the {} samples written to it", path, count);
    for (int64_t i = 0; i < n; ++i) onRecord(bytes.data() + size_t(i) * kSampleBytes);
  }
}

}  // namespace

void SplitBucketFile(const std::string& path, int64_t count, int64_t capacity, int depth,
                     const std::function<void(const std::string&, int64_t)>& onLeaf) {
  std::error_code ec;
  if (count <= capacity || depth >= 12) {
    onLeaf(path, count);
    return;
  }
  Bounds3f b;
  StreamBucket(path, count, [&](const uint8_t* r) { b.Extend(EncodedPosition(r)); });
  const Vec3f mid = b.Center();
  std::array<std::ofstream, 8> children;
  std::array<int64_t, 8> childCount{};
  std::array<std::vector<uint8_t>, 8> buffers;
  auto childPath = [&](int c) { return fmt::format("{}.{}", path, c); };
  for (int c = 0; c < 8; ++c) children[size_t(c)].open(childPath(c), std::ios::binary);
  auto flush = [&](int c) {
    children[size_t(c)].write(reinterpret_cast<const char*>(buffers[size_t(c)].data()),
                              std::streamsize(buffers[size_t(c)].size()));
    if (!children[size_t(c)]) throw Error("cannot write bucket file '{}' (disk full?)", childPath(c));
    buffers[size_t(c)].clear();
  };
  StreamBucket(path, count, [&](const uint8_t* r) {
    const Vec3f p = EncodedPosition(r);
    const int c = (p.x() > mid.x() ? 1 : 0) | (p.y() > mid.y() ? 2 : 0) | (p.z() > mid.z() ? 4 : 0);
    auto& buf = buffers[size_t(c)];
    buf.insert(buf.end(), r, r + kSampleBytes);
    ++childCount[size_t(c)];
    if (buf.size() >= (size_t(1) << 20)) flush(c);
  });
  for (int c = 0; c < 8; ++c) {
    flush(c);
    children[size_t(c)].close();
  }
  fs::remove(path, ec);
  for (int c = 0; c < 8; ++c) {
    if (childCount[size_t(c)] == 0) { fs::remove(childPath(c), ec); continue; }
    // All samples in one octant means they share one position: stop splitting (depth limit).
    SplitBucketFile(childPath(c), childCount[size_t(c)], capacity, childCount[size_t(c)] == count ? 12 : depth + 1,
                    onLeaf);
  }
}

}  // namespace smoe::preprocess_detail
