// PLY export of models and samples (ply.h documents the layout and the 3DGS correspondence).
#include "smoe/export/ply.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <fmt/format.h>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/interrupt.h"
#include "smoe/io/samples.h"

namespace smoe {
namespace {

// Degree-0 real spherical harmonic, Y_0^0 = 1 / (2 sqrt(pi)) (3DGS's SH_C0).
constexpr double kShC0 = 0.28209479177387814;
// The opacity written for every kernel: logit(0.99) (ply.h: not a fitted quantity).
const float kOpaqueLogit = float(std::log(0.99 / 0.01));

// Little-endian byte appends (x86-64 and every target smoe builds for are little-endian; the
// static_assert below keeps it honest).
static_assert(sizeof(float) == 4 && sizeof(double) == 8, "IEEE-754 float and double expected");
template <typename T>
void Put(std::string& out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  out.append(b, sizeof(T));
}

// Object paths go into comment lines: a line break would end the header early.
std::string CommentSafe(const std::string& s) {
  std::string r = s;
  for (char& c : r)
    if (c == '\n' || c == '\r' || c == '\0') c = ' ';
  return r;
}

std::string Header(const std::string& what, const std::vector<std::string>& objects, int64_t vertices,
                   const std::vector<std::string>& properties) {
  std::string h = "ply\nformat binary_little_endian 1.0\n";
  h += fmt::format("comment smoe {}\n", what);
  for (size_t i = 0; i < objects.size(); ++i) h += fmt::format("comment object {} {}\n", i, CommentSafe(objects[i]));
  h += fmt::format("element vertex {}\n", vertices);
  for (const std::string& p : properties) h += "property " + p + "\n";
  h += "end_header\n";
  return h;
}

// Writes the header, then chunks produced by next(chunk) until it returns false, atomically.
template <typename Next>
int64_t WritePly(const std::string& path, const std::string& header, Next next) {
  int64_t bytes = 0;
  WriteAtomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw Error("cannot open '{}' for writing", path);
    out.write(header.data(), std::streamsize(header.size()));
    bytes = int64_t(header.size());
    std::string chunk;
    while (true) {
      chunk.clear();
      const bool more = next(chunk);
      out.write(chunk.data(), std::streamsize(chunk.size()));
      bytes += int64_t(chunk.size());
      if (!out) break;
      if (!more) break;
    }
    out.close();
    if (!out) throw Error("write failed for '{}' (disk full, or a file-size limit?)", path);
  });
  return bytes;
}

}  // namespace

void SamplesPlyParams::Validate() const {
  if (maxPoints < 0) throw Error("--max-points must be >= 0 (0 = all), got {}", maxPoints);
}

void CovarianceToScaleRotation(const Eigen::Matrix3d& cov, Eigen::Vector3d* logScale, Eigen::Vector4d* wxyz) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  Eigen::Matrix3d r = es.eigenvectors();  // columns: unit eigenvectors, ascending eigenvalues
  if (r.determinant() < 0) r.col(2) = -r.col(2);  // a proper rotation (det +1)
  for (int i = 0; i < 3; ++i) (*logScale)[i] = 0.5 * std::log(std::max(es.eigenvalues()[i], 1e-300));
  Eigen::Quaterniond q(r);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();  // one of the two equal quaternions, w >= 0
  *wxyz = Eigen::Vector4d(q.w(), q.x(), q.y(), q.z());
}

PlyExportStats WriteModelPly(const Model& model, const std::string& path, const ModelPlyParams& params) {
  params.Validate();
  std::vector<std::string> props = {"float x", "float y", "float z", "float nx", "float ny", "float nz",
                                    "float f_dc_0", "float f_dc_1", "float f_dc_2", "float opacity",
                                    "float scale_0", "float scale_1", "float scale_2",
                                    "float rot_0", "float rot_1", "float rot_2", "float rot_3",
                                    "double prior", "int object", "uchar layer"};
  for (int i = 0; i < 9; ++i) props.push_back(fmt::format("double mean_{}", i));
  for (int i = 0; i < 45; ++i) props.push_back(fmt::format("double cov_{}", i));
  std::vector<std::string> names;
  int64_t vertices = 0;
  for (const ModelObject& o : model.objects) {
    names.push_back(o.name);
    vertices += int64_t(o.kernels.size()) + (params.residual ? int64_t(o.residual.size()) : 0);
  }
  const std::string header = Header(fmt::format("model: {} kernels ({} layer{})", vertices,
                                                params.residual ? "base and residual" : "base",
                                                params.residual ? "s" : ""),
                                    names, vertices, props);
  size_t object = 0;
  const int64_t bytes = WritePly(path, header, [&](std::string& out) {
    if (object >= model.objects.size()) return false;
    const ModelObject& o = model.objects[object];
    for (int layer = 0; layer < (params.residual ? 2 : 1); ++layer) {
      for (const Kernel& k : layer == 0 ? o.kernels : o.residual) {
        Eigen::Vector3d logScale;
        Eigen::Vector4d q;
        CovarianceToScaleRotation(k.cov.topLeftCorner<3, 3>(), &logScale, &q);
        for (int i = 0; i < 3; ++i) Put(out, float(k.mean[i]));
        for (int i = 0; i < 3; ++i) Put(out, 0.0f);
        for (int i = 0; i < 3; ++i) Put(out, float((k.mean[6 + i] - 0.5) / kShC0));
        Put(out, kOpaqueLogit);
        for (int i = 0; i < 3; ++i) Put(out, float(logScale[i]));
        for (int i = 0; i < 4; ++i) Put(out, float(q[i]));
        Put(out, k.prior);
        Put(out, int32_t(object));
        Put(out, uint8_t(layer));
        for (int i = 0; i < 9; ++i) Put(out, k.mean[i]);
        for (int i = 0; i < 9; ++i)
          for (int j = i; j < 9; ++j) Put(out, k.cov(i, j));
      }
    }
    ++object;
    return object < model.objects.size();
  });
  return {vertices, bytes};
}

PlyExportStats WriteSamplesPly(const std::string& samplesFolder, const std::string& path, const SamplesPlyParams& params) {
  params.Validate();
  const SamplesIndex index = ReadSamplesIndex(samplesFolder);
  // Points per block: the same fraction of every block's originals, rounded down, so the total
  // never exceeds maxPoints (and the choice depends on nothing but the index).
  std::vector<int64_t> take(index.blocks.size(), 0);
  int64_t total = 0;
  for (size_t b = 0; b < index.blocks.size(); ++b) {
    const BlockInfo& info = index.blocks[b];
    if (info.validation && !params.validation) continue;
    take[b] = info.count - info.paddingCount;
    total += take[b];
  }
  if (params.maxPoints > 0 && total > params.maxPoints) {
    const double fraction = double(params.maxPoints) / double(total);
    total = 0;
    for (int64_t& t : take) {
      t = int64_t(std::floor(double(t) * fraction));
      total += t;
    }
  }
  const std::vector<std::string> props = {"float x",     "float y",     "float z",     "float nx",  "float ny",
                                          "float nz",    "uchar red",   "uchar green", "uchar blue",
                                          "float dir_x", "float dir_y", "float dir_z", "int object",
                                          "uchar validation"};
  const std::string header =
      Header(fmt::format("samples: {} of {} original samples, from {}", total,
                         index.StoredSamples() - index.PaddingSamples(), CommentSafe(samplesFolder)),
             index.objects, total, props);
  size_t block = 0;
  int64_t written = 0;
  const int64_t bytes = WritePly(path, header, [&](std::string& out) {
    while (block < index.blocks.size() && take[block] == 0) ++block;
    if (block >= index.blocks.size()) return false;
    ThrowIfInterrupted();
    const Block b = ReadBlock(samplesFolder, index, int(block));  // whole block: checksum verified
    int64_t left = take[block];
    for (const Sample& s : b.samples) {
      if (left == 0) break;
      if (s.repeat) continue;
      for (int i = 0; i < 3; ++i) Put(out, s.position[i]);
      for (int i = 0; i < 3; ++i) Put(out, s.normal[i]);
      for (int i = 0; i < 3; ++i)
        Put(out, uint8_t(std::lround(std::clamp(double(s.color[i]), 0.0, 1.0) * 255.0)));
      for (int i = 0; i < 3; ++i) Put(out, s.direction[i]);
      Put(out, int32_t(b.objectId));
      Put(out, uint8_t(b.validation ? 1 : 0));
      --left;
      ++written;
    }
    if (left != 0)
      throw Error("{}: block {} holds fewer original samples than its index entry says", samplesFolder, block);
    ++block;
    return true;
  });
  return {written, bytes};
}

}  // namespace smoe
