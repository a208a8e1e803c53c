// The SAMPLES folder: sample encoding, block files and index.json (format in samples.h).
//
// In: blocks of samples (one object each) and the index fields; out: blocks-NNN.bin + index.json.
// Encoding of one sample, 28 bytes little-endian (24 before version 3, without the normal):
//   position  3 x float32, exact;
//   direction octahedral map of Cigolle, Donow, Evangelakos, Mara, McGuire, Meyer 2014 ("A Survey
//             of Efficient Representations for Independent Unit Vectors", JCGT 3(2), listings 1-2
//             and the "precise" variant of sec. 3.2): v / |v|_1 projects the sphere onto the
//             octahedron |x|+|y|+|z| = 1, the lower half is folded onto the corners of the square,
//             and the square's coordinates are stored as int16 snorm (q / 32767);
//   colour    3 x uint16 unorm (q / 65535), round to nearest, error <= 0.5 / 65535;
//   flags     uint16, bit 0 = repeat;
//   normal    as the direction (since version 3).
// Direction error bound: each stored coordinate is off by at most h = 0.5 / 32767. The decode
// map from the square onto the octahedron is piecewise linear with Jacobian columns
// (1, 0, +-1), (0, 1, +-1) (or their folded versions), so a coordinate error (ex, ey) with
// |ex|, |ey| <= h moves the point by at most sqrt(ex^2 + ey^2 + (|ex| + |ey|)^2) <= sqrt(6) h
// along the surface; the octahedron stays at least 1/sqrt(3) from the origin, so the angle is at
// most sqrt(6) h / (1 / sqrt(3)) = 3 sqrt(2) h = 6.47e-5 rad (reached near the face centres when
// plain rounding is used; the precise variant never does worse).
// Blocks: appended to blocks-000.bin, blocks-001.bin, ... (new file past maxFileBytes), each with
// its byte offset, byte count and checksum in index.json: XXH3 64 (core/hash.h) since version 2;
// version 1 folders, still read, carry FNV-1a 64 (Fowler, Noll, Vo; offset basis
// 0xcbf29ce484222325, prime 0x100000001b3). Block files are written under temporary
// names and renamed at Finish; index.json is written last, atomically, so a folder with an index
// is complete. Reads use std::ifstream with explicit bounds: the index is checked against the file
// sizes before any block is read, and a full block read verifies the checksum.
#include "smoe/io/samples.h"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>

#include "json_fields.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/parallel.h"

namespace smoe {
namespace fs = std::filesystem;
using nlohmann::json;
using namespace io_detail;  // the index.json field readers (json_fields.h)

namespace {

constexpr const char* kFormatName = "smoe-samples";

void PutU16(uint8_t* p, uint16_t v) {
  p[0] = uint8_t(v & 0xff);
  p[1] = uint8_t(v >> 8);
}
uint16_t GetU16(const uint8_t* p) { return uint16_t(p[0] | (uint16_t(p[1]) << 8)); }
void PutF32(uint8_t* p, float f) {
  uint32_t v;
  std::memcpy(&v, &f, 4);
  for (int i = 0; i < 4; ++i) p[i] = uint8_t(v >> (8 * i));
}

double SignNotZero(double x) { return x >= 0 ? 1.0 : -1.0; }

// Square [-1,1]^2 -> direction on the octahedron |x| + |y| + |z| = 1 (Cigolle et al. 2014,
// listing 2, before normalisation).
Vec3d OctDecodeUnnormalised(double u, double v) {
  const double z = 1.0 - std::abs(u) - std::abs(v);
  const bool lower = z < 0;  // selects, not a branch: half of all directions fold
  return Vec3d(lower ? (1.0 - std::abs(v)) * SignNotZero(u) : u, lower ? (1.0 - std::abs(u)) * SignNotZero(v) : v, z);
}

// Square [-1,1]^2 -> unit vector.
Vec3d OctDecode(double u, double v) { return OctDecodeUnnormalised(u, v).normalized(); }

double SnormToDouble(int16_t q) { return std::max(-1.0, double(q) / 32767.0); }

// On the outer edge of the octahedral square two lattice points name one direction: (u, +-1)
// and (-u, +-1) both decode to x = 0 (1 - |v| = 0 times either sign), and (+-1, v), (+-1, -v)
// to y = 0. The encoder keeps the one with the non-negative free coordinate, which is also what
// encoding the decoded direction gives (SignNotZero(+-0) = +1), so decoding and encoding a stored
// sample is exact everywhere and stored records can be copied instead of re-encoded (the
// canonical seam, applied at the end of OctEncodeArrays).

// Unit vectors -> two snorm16 each (listing 1, then the precise variant: of the 4 lattice points
// around the continuous solution, keep the one whose decoded direction is closest). It runs once
// per sample when a view is reprojected, so it works on arrays: the loop body has no branches
// (the fold onto the lower half, the candidates and the choice are selects), so the compiler
// vectorises it across samples, 8 at a time in the AVX-512 clone (4 in AVX2, where std::floor is
// one vroundpd). The clones compute the same bits: samples.cpp is built with -ffp-contract=off
// (CMakeLists.txt), so no clone fuses a multiply and an add that another rounds twice.
__attribute__((target_clones("avx512f", "avx2", "default")))
void OctEncodeArrays(const float* xs, const float* ys, const float* zs, size_t n, int16_t* qus, int16_t* qvs) {
  for (size_t i = 0; i < n; ++i) {
    double x = xs[i], y = ys[i], z = zs[i];
    const double l1 = std::abs(x) + std::abs(y) + std::abs(z);
    // A zero, NaN or infinite input is stored as +Z.
    const bool ok = l1 > 0 && l1 <= std::numeric_limits<double>::max();
    const double inv = 1.0 / l1;
    x = ok ? x * inv : 0.0;
    y = ok ? y * inv : 0.0;
    z = ok ? z * inv : 1.0;
    const bool lower = z < 0;
    const double u = lower ? (1.0 - std::abs(y)) * (x >= 0 ? 1.0 : -1.0) : x;
    const double v = lower ? (1.0 - std::abs(x)) * (y >= 0 ? 1.0 : -1.0) : y;
    const double su = std::min(std::max(u, -1.0), 1.0) * 32767.0;
    const double sv = std::min(std::max(v, -1.0), 1.0) * 32767.0;
    const double fu = std::floor(su), fv = std::floor(sv);
    const double fu1 = std::min(fu + 1, 32767.0), fv1 = std::min(fv + 1, 32767.0);
    // Cosine of candidate c with the direction: dot(c, d) / (|c| |d|). The four candidates lie
    // within 1e-4 rad of d, so every dot is positive and, |d| being common, the largest cosine
    // has the largest dot^2 / |c|^2. Each candidate is decoded as OctDecodeUnnormalised does.
    const auto key = [&](double cu, double cv) {
      const double a = cu * (1.0 / 32767.0), b = cv * (1.0 / 32767.0);
      const double absA = std::abs(a), absB = std::abs(b);
      const double cz = 1.0 - absA - absB;
      const double cx = cz < 0 ? (1.0 - absB) * (a >= 0 ? 1.0 : -1.0) : a;
      const double cy = cz < 0 ? (1.0 - absA) * (b >= 0 ? 1.0 : -1.0) : b;
      const double dot = cx * x + cy * y + cz * z;
      return dot * dot / (cx * cx + cy * cy + cz * cz);
    };
    const double k0 = key(fu, fv), k1 = key(fu1, fv), k2 = key(fu, fv1), k3 = key(fu1, fv1);
    // Ties keep the first, in the order (fu, fv), (fu + 1, fv), (fu, fv + 1), (fu + 1, fv + 1).
    double bu = fu, bv = fv, best = k0;
    bu = k1 > best ? fu1 : bu, best = k1 > best ? k1 : best;
    bu = k2 > best ? fu : bu, bv = k2 > best ? fv1 : bv, best = k2 > best ? k2 : best;
    bu = k3 > best ? fu1 : bu, bv = k3 > best ? fv1 : bv;
    // The canonical seam (above), as selects, in double: mixing double and int32 lanes in one
    // loop keeps GCC 12 from vectorising it.
    const double qu = std::abs(bv) == 32767.0 ? std::abs(bu) : bu;
    const double qv = std::abs(qu) == 32767.0 ? std::abs(bv) : bv;
    qus[i] = int16_t(qu);
    qvs[i] = int16_t(qv);
  }
}


std::string IndexPath(const std::string& folder) { return (fs::path(folder) / "index.json").string(); }
std::string FilePath(const std::string& folder, const std::string& name) { return (fs::path(folder) / name).string(); }

std::string Hex64(uint64_t v) { return fmt::format("{:016x}", v); }

bool AllOf(const std::string& s, int (*pred)(int)) {
  return std::all_of(s.begin(), s.end(), [pred](char c) { return pred(static_cast<unsigned char>(c)) != 0; });
}

// k for a name "blocks-<k>.bin" exactly as BlockFileName(k) spells it.
std::optional<int64_t> BlockFileNumber(const std::string& name) {
  if (name.size() < 14 || name.size() > 20 || name.rfind("blocks-", 0) != 0 || name.substr(name.size() - 4) != ".bin")
    return std::nullopt;
  const std::string digits = name.substr(7, name.size() - 11);
  if (!AllOf(digits, ::isdigit)) return std::nullopt;
  const int64_t k = std::stoll(digits);
  if (BlockFileName(int(k)) != name) return std::nullopt;
  return k;
}

bool PlainFileName(const std::string& name) {
  return !name.empty() && name != "." && name != ".." && name.find('/') == std::string::npos &&
         name.find('\\') == std::string::npos;
}

// Decodes n encoded samples and checks what a checksum cannot (prefix reads) or must not let
// through (a consistent but hand-edited file): finite positions, known flags.
void DecodeChecked(const uint8_t* bytes, int64_t n, int recordBytes, int64_t firstIndex, const std::string& what,
                   std::vector<Sample>& out) {
  out.resize(size_t(n));
  for (int64_t i = 0; i < n; ++i) {
    const uint8_t* p = bytes + i * recordBytes;
    const uint16_t flags = EncodedSampleFlags(p);
    if (flags & ~kSampleFlagRepeat)
      throw Error("{}: sample {} has unknown flags 0x{:04x} (corrupted file?)", what, firstIndex + i, flags);
    out[size_t(i)] = DecodeSample(p, recordBytes);
    if (!out[size_t(i)].position.allFinite())
      throw Error("{}: sample {} has a non-finite position (corrupted file?)", what, firstIndex + i);
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------

int64_t SamplesIndex::StoredSamples() const {
  int64_t n = 0;
  for (const BlockInfo& b : blocks) n += b.count;
  return n;
}
int64_t SamplesIndex::PaddingSamples() const {
  int64_t n = 0;
  for (const BlockInfo& b : blocks) n += b.paddingCount;
  return n;
}

namespace {

// The records of samples [0, n): position(i), direction(i) and normal(i) give a sample's Vec3f,
// tail(i, o) writes bytes 16..23 (colour and flags) of its record at o. Directions and normals
// go through OctEncodeArrays in structure-of-arrays chunks (small enough for the stack).
template <typename Position, typename Direction, typename Normal, typename Tail>
void EncodeChunks(size_t n, const Position& position, const Direction& direction, const Normal& normal,
                  const Tail& tail, uint8_t* out) {
  constexpr size_t kChunk = 256;
  float x[kChunk], y[kChunk], z[kChunk];
  int16_t qu[kChunk], qv[kChunk], nu[kChunk], nv[kChunk];
  for (size_t c0 = 0; c0 < n; c0 += kChunk) {
    const size_t m = std::min(kChunk, n - c0);
    for (size_t i = 0; i < m; ++i) {
      const Vec3f& d = direction(c0 + i);
      x[i] = d.x(), y[i] = d.y(), z[i] = d.z();
    }
    OctEncodeArrays(x, y, z, m, qu, qv);
    for (size_t i = 0; i < m; ++i) {
      const Vec3f& d = normal(c0 + i);
      x[i] = d.x(), y[i] = d.y(), z[i] = d.z();
    }
    OctEncodeArrays(x, y, z, m, nu, nv);
    for (size_t i = 0; i < m; ++i) {
      uint8_t* o = out + (c0 + i) * kSampleBytes;
      const Vec3f& p = position(c0 + i);
      for (int k = 0; k < 3; ++k) PutF32(o + 4 * k, p[k]);
      PutU16(o + 12, uint16_t(qu[i]));
      PutU16(o + 14, uint16_t(qv[i]));
      tail(c0 + i, o);
      PutU16(o + 24, uint16_t(nu[i]));
      PutU16(o + 26, uint16_t(nv[i]));
    }
  }
}

}  // namespace

uint16_t QuantiseColour(float c) {
  if (!(c > 0)) return 0;  // also NaN
  if (c >= 1) return 65535;
  // Round half away from zero, as lround, without the libm call: x = double(c) * 65535 is exact
  // (24 + 16 bits), so x + 0.5 is exact whenever x has a fractional part near 1/2, and truncation
  // gives lround's answer.
  return uint16_t(double(c) * 65535.0 + 0.5);
}

void EncodeSamples(const Sample* samples, size_t n, uint8_t* out) {
  EncodeChunks(
      n, [&](size_t i) -> const Vec3f& { return samples[i].position; },
      [&](size_t i) -> const Vec3f& { return samples[i].direction; },
      [&](size_t i) -> const Vec3f& { return samples[i].normal; },
      [&](size_t i, uint8_t* o) {
        const Sample& s = samples[i];
        for (int k = 0; k < 3; ++k) PutU16(o + 16 + 2 * k, QuantiseColour(s.color[k]));
        PutU16(o + 22, s.repeat ? kSampleFlagRepeat : 0);
      },
      out);
}

void EncodeSampleArrays(size_t n, const Vec3f* positions, const Vec3f* directions, const Vec3f* normals,
                        const uint16_t* colours, uint8_t* out) {
  EncodeChunks(
      n, [&](size_t i) -> const Vec3f& { return positions[i]; }, [&](size_t i) -> const Vec3f& { return directions[i]; },
      [&](size_t i) -> const Vec3f& { return normals[i]; },
      [&](size_t i, uint8_t* o) {
        for (int k = 0; k < 3; ++k) PutU16(o + 16 + 2 * k, colours[3 * i + size_t(k)]);
        PutU16(o + 22, 0);
      },
      out);
}

void EncodeSample(const Sample& s, uint8_t* out) { EncodeSamples(&s, 1, out); }

Sample DecodeSample(const uint8_t* in, int recordBytes) {
  Sample s;
  s.position = EncodedPosition(in);
  s.direction = OctDecode(SnormToDouble(int16_t(GetU16(in + 12))), SnormToDouble(int16_t(GetU16(in + 14)))).cast<float>();
  for (int i = 0; i < 3; ++i) s.color[i] = float(GetU16(in + 16 + 2 * i) * (1.0 / 65535.0));
  s.repeat = (EncodedSampleFlags(in) & kSampleFlagRepeat) != 0;
  if (recordBytes >= kSampleBytes)
    s.normal = OctDecode(SnormToDouble(int16_t(GetU16(in + 24))), SnormToDouble(int16_t(GetU16(in + 26)))).cast<float>();
  return s;
}



std::string BlockFileName(int i) { return fmt::format("blocks-{:03d}.bin", i); }

// ---------------------------------------------------------------------------------------------
// SamplesWriter

struct SamplesWriter::State {
  std::string folder;
  int64_t maxFileBytes = kMaxBlockFileBytes;
  std::vector<BlockInfo> blocks;
  std::vector<std::string> tmpFiles;     // temporary path of every block file, in file order
  std::vector<int64_t> fileBytes;        // bytes written into each
  std::ofstream out;                     // the last file, while open
  bool finished = false;

  std::string CurrentName() const { return BlockFileName(int(tmpFiles.size()) - 1); }

  void CloseCurrent() {
    if (!out.is_open()) return;
    out.close();
    if (!out) throw Error("{}: write failed (disk full?)", FilePath(folder, CurrentName()));
  }

  void StartFile() {
    CloseCurrent();
    const int i = int(tmpFiles.size());
    const std::string tmp = FilePath(folder, fmt::format(".{}.tmp{}", BlockFileName(i), getpid()));
    tmpFiles.push_back(tmp);
    fileBytes.push_back(0);
    out.open(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error("{}: cannot open for writing", FilePath(folder, BlockFileName(i)));
  }

  void Discard() noexcept {
    if (out.is_open()) out.close();
    std::error_code ec;
    for (const std::string& t : tmpFiles) fs::remove(t, ec);
    tmpFiles.clear();
  }
};

SamplesWriter::SamplesWriter() = default;
SamplesWriter::SamplesWriter(const std::string& folder, int64_t maxFileBytes) { Open(folder, maxFileBytes); }
SamplesWriter::~SamplesWriter() {
  if (state_ && !state_->finished) state_->Discard();
}

void SamplesWriter::Open(const std::string& folder, int64_t maxFileBytes) {
  if (state_ && !state_->finished) throw Error("{}: SamplesWriter is already open", state_->folder);
  if (folder.empty()) throw Error("SamplesWriter: empty SAMPLES folder name");
  if (maxFileBytes < kSampleBytes) throw Error("SamplesWriter: maxFileBytes must be >= {}, got {}", kSampleBytes, maxFileBytes);
  if (fs::exists(folder) && !fs::is_directory(folder)) throw Error("{}: exists and is not a folder", folder);
  MakeDirectories(folder);
  state_ = std::make_unique<State>();
  state_->folder = folder;
  state_->maxFileBytes = maxFileBytes;
}

const std::vector<BlockInfo>& SamplesWriter::Blocks() const {
  static const std::vector<BlockInfo> kNone;
  return state_ ? state_->blocks : kNone;
}

uint64_t BlockChecksum(int version, const void* data, size_t bytes) {
  return version >= 2 ? FastChecksum64(data, bytes) : Checksum64(data, bytes);
}

EncodedBlock EncodeBlock(const Block& block) {
  EncodedBlock e;
  if (block.samples.empty()) { e.error = "has no samples"; return e; }
  if (block.objectId < 0) { e.error = fmt::format("has object ID {}", block.objectId); return e; }
  const int64_t n = int64_t(block.samples.size());
  e.info.objectId = block.objectId;
  e.info.validation = block.validation;
  e.info.count = n;
  e.info.bytes = n * kSampleBytes;
  e.bytes.resize(size_t(e.info.bytes));
  for (int64_t i = 0; i < n; ++i) {
    const Sample& s = block.samples[size_t(i)];
    if (!s.position.allFinite()) { e.error = fmt::format("sample {} has a non-finite position", i); return e; }
    e.info.bounds.Extend(s.position);
    e.info.paddingCount += s.repeat ? 1 : 0;
  }
  EncodeSamples(block.samples.data(), size_t(n), e.bytes.data());
  e.info.checksum = BlockChecksum(kSamplesVersion, e.bytes.data(), e.bytes.size());
  return e;
}

int SamplesWriter::AddBlock(const Block& block) {
  return AddBlocks(&block, 1);
}

int SamplesWriter::AddBlocks(const Block* blocks, int64_t count) {
  if (!state_ || state_->finished) throw Error("SamplesWriter::AddBlock: writer is not open");
  const int first = int(state_->blocks.size());
  // Encoded in groups, so the stored copies held at once stay a few MiB beside the blocks.
  constexpr int64_t kGroup = 32;
  std::vector<EncodedBlock> encoded;
  for (int64_t g = 0; g < count; g += kGroup) {
    const int64_t n = std::min(kGroup, count - g);
    encoded.assign(size_t(n), EncodedBlock{});
    ParallelFor(n, 1, [&](int64_t b, int64_t e) {
      for (int64_t i = b; i < e; ++i) encoded[size_t(i)] = EncodeBlock(blocks[g + i]);
    });
    AddEncoded(encoded);
  }
  return first;
}

int SamplesWriter::AddEncoded(std::vector<EncodedBlock>& encoded) {
  if (!state_ || state_->finished) throw Error("SamplesWriter::AddBlock: writer is not open");
  State& st = *state_;
  const int first = int(st.blocks.size());
  if (int64_t(st.blocks.size()) + int64_t(encoded.size()) > int64_t(std::numeric_limits<int>::max()))
    throw Error("{}: too many blocks", st.folder);
  for (EncodedBlock& e : encoded) {
    const int index = int(st.blocks.size());
    if (!e.error.empty()) throw Error("{}: block {} {}", st.folder, index, e.error);
    BlockInfo& info = e.info;
    if (st.tmpFiles.empty() || (st.fileBytes.back() > 0 && st.fileBytes.back() + info.bytes > st.maxFileBytes))
      st.StartFile();
    info.file = st.CurrentName();
    info.offset = st.fileBytes.back();
    st.out.write(reinterpret_cast<const char*>(e.bytes.data()), std::streamsize(e.bytes.size()));
    if (!st.out) throw Error("{}: write failed at block {} (disk full?)", FilePath(st.folder, info.file), index);
    st.fileBytes.back() += info.bytes;
    st.blocks.push_back(std::move(info));
    e.bytes = UninitVector<uint8_t>();
  }
  return first;
}

SamplesIndex SamplesWriter::Finish(SamplesIndex index) {
  if (!state_ || state_->finished) throw Error("SamplesWriter::Finish: writer is not open");
  State& st = *state_;
  const std::string indexPath = IndexPath(st.folder);
  for (size_t b = 0; b < st.blocks.size(); ++b)
    if (st.blocks[b].objectId >= int(index.objects.size()))
      throw Error("{}: block {} has object ID {} but the index names {} objects", indexPath, b, st.blocks[b].objectId,
                  index.objects.size());
  if (!index.background.allFinite()) throw Error("{}: background colour is not finite", indexPath);
  if (!index.stats.samplesPerObject.empty() && index.stats.samplesPerObject.size() != index.objects.size())
    throw Error("{}: stats.samplesPerObject has {} entries for {} objects", indexPath,
                index.stats.samplesPerObject.size(), index.objects.size());
  index.version = kSamplesVersion;
  index.blocks = st.blocks;
  if (index.stats.samplesPerObject.empty()) {
    index.stats.samplesPerObject.assign(index.objects.size(), 0);
    for (const BlockInfo& b : index.blocks) index.stats.samplesPerObject[size_t(b.objectId)] += b.count - b.paddingCount;
  }
  st.CloseCurrent();

  json j;
  j["format"] = kFormatName;
  j["version"] = kSamplesVersion;
  j["sample_bytes"] = kSampleBytes;
  j["objects"] = index.objects;
  if (!index.validationViews.empty()) j["validation_views"] = index.validationViews;
  j["background"] = {index.background.x(), index.background.y(), index.background.z()};
  const int64_t stored = index.StoredSamples(), padding = index.PaddingSamples();
  j["counts"] = {{"blocks", index.blocks.size()}, {"samples", stored}, {"padding", padding}, {"original", stored - padding}};
  json files = json::array();
  for (size_t f = 0; f < st.tmpFiles.size(); ++f) files.push_back({{"name", BlockFileName(int(f))}, {"bytes", st.fileBytes[f]}});
  j["files"] = files;
  // The blocks array is written as text, one block per line, and put in place of a placeholder:
  // as nlohmann::json objects, 3019 blocks took 14 ms to build and 10 ms to dump (676 views,
  // 12027 blocks: 80 ms), serial at the end of preprocessing. Numbers are the same: a bound is
  // the double of its float in shortest round-trip form (fmt, as nlohmann's dump), read back
  // exactly; file names are BlockFileName's (nothing to escape).
  const std::string placeholder = "\\u0001blocks\\u0001";
  j["blocks"] = "\x01" "blocks" "\x01";  // two literals: \x01b would be one hex escape
  const SampleStats& s = index.stats;
  j["stats"] = {{"samples_per_object", s.samplesPerObject},
                {"training_pixels", s.trainingPixels},
                {"held_out_pixels", s.heldOutPixels},
                {"skipped",
                 {{"miss", s.skippedMiss}, {"masked", s.skippedMasked}, {"invalid_depth", s.skippedInvalidDepth},
                  {"outside_fov", s.skippedOutsideFov}}},
                {"directions_per_area", s.directionsPerArea}};
  if (index.params.is_null()) index.params = json::object();
  j["params"] = index.params;
  std::string text = j.dump(1) + "\n";
  {
    const auto number = [](float v) {
      std::string t = fmt::format("{}", double(v));
      if (t.find_first_of(".e") == std::string::npos) t += ".0";
      return t;
    };
    fmt::memory_buffer out;
    out.push_back('[');
    for (size_t b = 0; b < index.blocks.size(); ++b) {
      const BlockInfo& x = index.blocks[b];
      fmt::format_to(std::back_inserter(out),
                     "{}\n  {{\"bounds\": {{\"max\": [{}, {}, {}], \"min\": [{}, {}, {}]}}, \"bytes\": {}, \"checksum\": \"{}\", "
                     "\"count\": {}, \"file\": \"{}\", \"object\": {}, \"offset\": {}, \"padding\": {}{}}}",
                     b == 0 ? "" : ",", number(x.bounds.max.x()), number(x.bounds.max.y()), number(x.bounds.max.z()),
                     number(x.bounds.min.x()), number(x.bounds.min.y()), number(x.bounds.min.z()), x.bytes, Hex64(x.checksum),
                     x.count, x.file, x.objectId, x.offset, x.paddingCount, x.validation ? ", \"validation\": true" : "");
    }
    fmt::format_to(std::back_inserter(out), "{}]", index.blocks.empty() ? "" : "\n ");
    const size_t at = text.find("\"" + placeholder + "\"");
    SMOE_CHECK(at != std::string::npos);
    text.replace(at, placeholder.size() + 2, fmt::to_string(out));
  }

  // An old index must not outlive the block files it describes: drop it before renaming.
  std::error_code ec;
  fs::remove(indexPath, ec);
  if (ec) throw Error("{}: cannot remove the previous index: {}", indexPath, ec.message());
  for (size_t f = 0; f < st.tmpFiles.size(); ++f) {
    fs::rename(st.tmpFiles[f], FilePath(st.folder, BlockFileName(int(f))), ec);
    if (ec) throw Error("{}: cannot rename block file: {}", FilePath(st.folder, BlockFileName(int(f))), ec.message());
  }
  const size_t nFiles = st.tmpFiles.size();
  st.tmpFiles.clear();
  // Block files of an earlier, larger run would be orphans.
  for (const auto& e : fs::directory_iterator(st.folder, ec)) {
    const std::string name = e.path().filename().string();
    const auto k = BlockFileNumber(name);
    if (k && *k >= int64_t(nFiles)) fs::remove(e.path(), ec);
  }
  WriteFileAtomically(indexPath, text);
  st.finished = true;
  return index;
}

void WriteSamples(const std::string& folder, const std::vector<Block>& blocks, SamplesIndex index, int64_t maxFileBytes) {
  SamplesWriter writer(folder, maxFileBytes);
  writer.AddBlocks(blocks.data(), int64_t(blocks.size()));
  writer.Finish(std::move(index));
}

// ---------------------------------------------------------------------------------------------
// Reading

SamplesIndex ReadSamplesIndex(const std::string& folder) {
  const std::string path = IndexPath(folder);
  if (!fs::exists(path))
    throw Error("{}: no such file (not a SAMPLES folder, or preprocessing did not finish)", path);
  json j;
  try {
    j = json::parse(ReadFile(path));
  } catch (const json::exception& e) {  // parse_error, and out_of_range for numbers beyond double
    throw Error("{}: malformed JSON: {}", path, e.what());
  }
  if (!j.is_object()) throw Error("{}: not a JSON object", path);
  if (!j.contains("format") || !j["format"].is_string() || j["format"].get<std::string>() != kFormatName)
    throw Error("{}: not a smoe SAMPLES index (field 'format' must be \"{}\")", path, kFormatName);
  const int64_t version = JsonInt(j, "version", path, 1, std::numeric_limits<int>::max());
  if (version > kSamplesVersion)
    throw Error("{}: format version {} is newer than this smoe ({})", path, version, kSamplesVersion);
  const int recordBytes = version >= 3 ? kSampleBytes : kSampleBytesV2;
  if (const auto given = JsonOptInt(j, "sample_bytes", path); given && *given != recordBytes)
    throw Error("{}: field 'sample_bytes' = {} but version {} stores {} bytes per sample", path, *given, version,
                recordBytes);

  SamplesIndex index;
  index.version = int(version);
  index.sampleBytes = recordBytes;
  if (JsonFind(j, "validation_views", path)) index.validationViews = JsonStringArray(j, "validation_views", path);
  index.objects = JsonStringArray(j, "objects", path);
  index.background = JsonVec3(j, "background", path).cast<float>();

  const json& blocks = JsonField(j, "blocks", path);
  if (!blocks.is_array()) throw Error("{}: field 'blocks' must be an array", path);
  if (blocks.size() > size_t(std::numeric_limits<int>::max())) throw Error("{}: too many blocks", path);
  std::map<std::string, int64_t> fileSizes;
  for (size_t b = 0; b < blocks.size(); ++b) {
    const std::string where = fmt::format("{}: block {}", path, b);
    const json& jb = blocks[b];
    BlockInfo info;
    info.objectId = int(JsonInt(jb, "object", where, 0, std::numeric_limits<int>::max()));
    if (info.objectId >= int(index.objects.size()))
      throw Error("{}: object ID {} is out of range (the index names {} objects)", where, info.objectId,
                  index.objects.size());
    const json& jbounds = JsonField(jb, "bounds", where);
    info.bounds.min = JsonVec3(jbounds, "min", where + ": bounds").cast<float>();
    info.bounds.max = JsonVec3(jbounds, "max", where + ": bounds").cast<float>();
    if (info.bounds.Empty()) throw Error("{}: bounds min > max", where);
    const int64_t kMaxCount = std::numeric_limits<int64_t>::max() / recordBytes;
    info.count = JsonInt(jb, "count", where, 1, kMaxCount);
    info.paddingCount = JsonInt(jb, "padding", where, 0, info.count);
    const json& jfile = JsonField(jb, "file", where);
    if (!jfile.is_string() || !PlainFileName(jfile.get<std::string>()))
      throw Error("{}: field 'file' must be a file name inside the SAMPLES folder, got {}", where, jfile.dump());
    info.file = jfile.get<std::string>();
    info.offset = JsonInt(jb, "offset", where);
    info.bytes = JsonInt(jb, "bytes", where);
    if (info.bytes != info.count * recordBytes)
      throw Error("{}: {} bytes for {} samples (expected {} x {} = {})", where, info.bytes, info.count, info.count,
                  recordBytes, info.count * recordBytes);
    if (const json* v = JsonFind(jb, "validation", where)) {
      if (!v->is_boolean()) throw Error("{}: field 'validation' must be true or false, got {}", where, JsonAbbrev(*v));
      info.validation = v->get<bool>();
    }
    const json& jsum = JsonField(jb, "checksum", where);
    const std::string sum = jsum.is_string() ? jsum.get<std::string>() : std::string();
    if (sum.size() != 16 || !AllOf(sum, ::isxdigit))
      throw Error("{}: field 'checksum' must be 16 hex digits, got {}", where, jsum.dump());
    info.checksum = std::stoull(sum, nullptr, 16);

    auto it = fileSizes.find(info.file);
    if (it == fileSizes.end()) {
      const std::string fp = FilePath(folder, info.file);
      std::error_code ec;
      if (!fs::is_regular_file(fp, ec)) throw Error("{}: missing block file (listed by block {})", fp, b);
      const auto size = fs::file_size(fp, ec);
      if (ec) throw Error("{}: cannot read the size: {}", fp, ec.message());
      it = fileSizes.emplace(info.file, int64_t(size)).first;
    }
    if (info.offset > it->second || info.bytes > it->second - info.offset)
      throw Error("{}: truncated file: {} bytes, block {} needs bytes [{}, {})", FilePath(folder, info.file), it->second, b,
                  info.offset, info.offset + info.bytes);
    index.blocks.push_back(info);
  }

  if (const json* counts = JsonFind(j, "counts", path)) {
    const json& c = *counts;
    const std::string where = path + ": counts";
    const int64_t stored = index.StoredSamples(), padding = index.PaddingSamples();
    if (JsonInt(c, "blocks", where) != int64_t(index.blocks.size()) || JsonInt(c, "samples", where) != stored ||
        JsonInt(c, "padding", where) != padding)
      throw Error("{} disagree with the blocks ({} blocks, {} samples, {} padding)", where, index.blocks.size(), stored,
                  padding);
  }

  if (const json* stats = JsonFind(j, "stats", path)) {
    const json& s = *stats;
    const std::string where = path + ": stats";
    SampleStats& st = index.stats;
    if (JsonFind(s, "samples_per_object", where)) {
      st.samplesPerObject = JsonIntArray(s, "samples_per_object", where);
      if (!st.samplesPerObject.empty() && st.samplesPerObject.size() != index.objects.size())
        throw Error("{}: samples_per_object has {} entries for {} objects", where, st.samplesPerObject.size(),
                    index.objects.size());
    }
    if (auto n = JsonOptInt(s, "training_pixels", where)) st.trainingPixels = *n;
    if (auto n = JsonOptInt(s, "held_out_pixels", where)) st.heldOutPixels = *n;
    if (const json* k = JsonFind(s, "skipped", where)) {
      const std::string w = where + ": skipped";
      if (auto n = JsonOptInt(*k, "miss", w)) st.skippedMiss = *n;
      if (auto n = JsonOptInt(*k, "masked", w)) st.skippedMasked = *n;
      if (auto n = JsonOptInt(*k, "invalid_depth", w)) st.skippedInvalidDepth = *n;
      if (auto n = JsonOptInt(*k, "outside_fov", w)) st.skippedOutsideFov = *n;
    }
    if (JsonFind(s, "directions_per_area", where))
      st.directionsPerArea = JsonNumberArray(s, "directions_per_area", where);
  }
  if (const json* params = JsonFind(j, "params", path)) index.params = *params;
  return index;
}

namespace {

// Reads bytes [offset, offset + bytes) of a block file, which ReadSamplesIndex found long enough;
// the size is checked again because the file may have changed since.
std::vector<uint8_t> ReadRange(const std::string& folder, const BlockInfo& info, int block, int64_t offset, int64_t bytes) {
  const std::string fp = FilePath(folder, info.file);
  std::ifstream in(fp, std::ios::binary);
  if (!in) throw Error("{}: cannot open (block {})", fp, block);
  in.seekg(0, std::ios::end);
  const int64_t size = int64_t(in.tellg());
  if (size < 0 || offset > size || bytes > size - offset)
    throw Error("{}: truncated file: {} bytes, block {} needs bytes [{}, {})", fp, std::max<int64_t>(size, 0), block, offset,
                offset + bytes);
  std::vector<uint8_t> buf(static_cast<size_t>(bytes));
  in.seekg(offset, std::ios::beg);
  in.read(reinterpret_cast<char*>(buf.data()), std::streamsize(bytes));
  if (!in || in.gcount() != std::streamsize(bytes)) throw Error("{}: read failed in block {} (truncated file?)", fp, block);
  return buf;
}

const BlockInfo& CheckedBlock(const std::string& folder, const SamplesIndex& index, int block) {
  if (block < 0 || size_t(block) >= index.blocks.size())
    throw Error("{}: no block {} (the index has {} blocks)", IndexPath(folder), block, index.blocks.size());
  return index.blocks[size_t(block)];
}

}  // namespace

Block ReadBlock(const std::string& folder, const SamplesIndex& index, int block, int64_t maxSamples) {
  const BlockInfo& info = CheckedBlock(folder, index, block);
  const int rb = index.sampleBytes;
  if (info.count <= 0 || info.bytes != info.count * rb || info.offset < 0)
    throw Error("{}: block {} has inconsistent counts ({} samples, {} bytes)", IndexPath(folder), block, info.count, info.bytes);
  const std::string fp = FilePath(folder, info.file);
  const bool full = maxSamples <= 0 || maxSamples >= info.count;
  const int64_t n = full ? info.count : maxSamples;
  const std::vector<uint8_t> buf = ReadRange(folder, info, block, info.offset, n * rb);
  if (full && BlockChecksum(index.version, buf.data(), buf.size()) != info.checksum)
    throw Error("{}: block {} checksum mismatch (corrupted file)", fp, block);
  Block out;
  out.objectId = info.objectId;
  out.bounds = info.bounds;
  out.validation = info.validation;
  DecodeChecked(buf.data(), n, rb, 0, fmt::format("{}: block {}", fp, block), out.samples);
  for (const Sample& s : out.samples) out.paddingCount += s.repeat ? 1 : 0;
  if (full && out.paddingCount != info.paddingCount)
    throw Error("{}: block {} holds {} repeats but the index says {}", fp, block, out.paddingCount, info.paddingCount);
  return out;
}

std::vector<Sample> ReadBlockSamples(const std::string& folder, const SamplesIndex& index, int block, int64_t first,
                                     int64_t count) {
  const BlockInfo& info = CheckedBlock(folder, index, block);
  const int rb = index.sampleBytes;
  if (info.count <= 0 || info.bytes != info.count * rb || info.offset < 0)
    throw Error("{}: block {} has inconsistent counts ({} samples, {} bytes)", IndexPath(folder), block, info.count, info.bytes);
  first = std::clamp<int64_t>(first, 0, info.count);
  count = std::clamp<int64_t>(count, 0, info.count - first);
  std::vector<Sample> out;
  if (count == 0) return out;
  const std::vector<uint8_t> buf =
      ReadRange(folder, info, block, info.offset + first * rb, count * rb);
  DecodeChecked(buf.data(), count, rb, first, fmt::format("{}: block {}", FilePath(folder, info.file), block), out);
  return out;
}

}  // namespace smoe
