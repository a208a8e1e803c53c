// MODEL.smoe reader and writer (format in model_io.h).
#include "smoe/model/model_io.h"

#include <Eigen/Cholesky>
#include <cstring>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/hash.h"

namespace smoe {
namespace {

constexpr char kMagic[8] = {'S', 'M', 'O', 'E', 'M', 'O', 'D', 'L'};

template <typename T>
void Put(std::string& out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // x86-64 and aarch64 are little-endian, as the format is
  out.append(b, sizeof(T));
}
template <typename T>
T Get(const std::string& in, size_t at) {
  T v;
  std::memcpy(&v, in.data() + at, sizeof(T));
  return v;
}

nlohmann::json BoundsJson(const Bounds3f& b) {
  if (b.Empty()) return nullptr;
  return {{"min", {b.min[0], b.min[1], b.min[2]}}, {"max", {b.max[0], b.max[1], b.max[2]}}};
}
Bounds3f BoundsFrom(const nlohmann::json& j) {
  Bounds3f b;
  if (j.is_null()) return b;
  for (int i = 0; i < 3; ++i) b.min[i] = j.at("min").at(i).get<float>(), b.max[i] = j.at("max").at(i).get<float>();
  return b;
}

}  // namespace

std::string EncodeModel(const Model& model) {
  nlohmann::json h;
  h["format"] = "smoe-model";
  h["version"] = kModelVersion;
  h["kernel_count"] = model.KernelCount();
  h["kernel_encoding"] = "55 x float32: prior, mean[9], Cholesky factor L of the covariance (lower triangle by rows)";
  nlohmann::json objs = nlohmann::json::array();
  int64_t first = 0;
  for (const auto& o : model.objects) {
    objs.push_back({{"name", o.name}, {"first", first}, {"count", o.kernels.size()}, {"samples", o.samples},
                    {"bounds", BoundsJson(o.bounds)}});
    first += static_cast<int64_t>(o.kernels.size());
  }
  h["objects"] = objs;
  h["bounds"] = BoundsJson(model.bounds);
  h["background"] = {model.background[0], model.background[1], model.background[2]};
  h["training_pixels"] = model.trainingPixels;
  h["fit"] = model.fitParams;
  const std::string header = h.dump();
  std::string out;
  out.reserve(32 + header.size() + static_cast<size_t>(first) * kKernelFloats * 4);
  out.append(kMagic, 8);
  Put<uint32_t>(out, kModelVersion);
  Put<uint32_t>(out, 0);
  Put<uint64_t>(out, header.size());
  out += header;
  for (const auto& o : model.objects) {
    for (const Kernel& k : o.kernels) {
      Put<float>(out, static_cast<float>(k.prior));
      for (int i = 0; i < 9; ++i) Put<float>(out, static_cast<float>(k.mean[i]));
      // The Cholesky factor, not the covariance: positive definite by construction and accurate
      // in float32 even for nearly deterministic colours (a covariance rounded to float32 can
      // lose definiteness). A kernel that is not positive definite is stored with a zero factor
      // and rejected on reading.
      Eigen::LLT<Mat9d> llt(k.cov);
      const Mat9d L = llt.info() == Eigen::Success ? Mat9d(llt.matrixL()) : Mat9d(Mat9d::Zero());
      for (int r = 0; r < 9; ++r)
        for (int c = 0; c <= r; ++c) Put<float>(out, static_cast<float>(L(r, c)));
    }
  }
  Put<uint64_t>(out, Checksum64(out.data(), out.size()));
  return out;
}

Model DecodeModel(const std::string& in, const std::string& origin) {
  if (in.size() < 32 || std::memcmp(in.data(), kMagic, 8) != 0)
    throw Error("{}: not a MODEL.smoe file (bad magic or shorter than 32 bytes)", origin);
  const uint32_t version = Get<uint32_t>(in, 8);
  if (version > static_cast<uint32_t>(kModelVersion))
    throw Error("{}: model format version {} is newer than this smoe reads ({}); update smoe", origin, version,
                kModelVersion);
  if (version < 1) throw Error("{}: model format version {} is invalid", origin, version);
  const uint64_t headerBytes = Get<uint64_t>(in, 16);
  if (headerBytes > in.size() - 32) throw Error("{}: truncated (header of {} bytes does not fit)", origin, headerBytes);
  const uint64_t stored = Get<uint64_t>(in, in.size() - 8);
  const uint64_t actual = Checksum64(in.data(), in.size() - 8);
  nlohmann::json h;
  try {
    h = nlohmann::json::parse(in.begin() + 24, in.begin() + 24 + static_cast<std::ptrdiff_t>(headerBytes));
  } catch (const std::exception& e) {
    throw Error("{}: header is not valid JSON ({})", origin, e.what());
  }
  Model m;
  int64_t count = 0;
  try {
    if (h.at("format").get<std::string>() != "smoe-model") throw Error("{}: header format is not smoe-model", origin);
    count = h.at("kernel_count").get<int64_t>();
    if (count < 0) throw Error("{}: kernel_count {} is negative", origin, count);
    const uint64_t expect = 24 + headerBytes + static_cast<uint64_t>(count) * kKernelFloats * 4 + 8;
    if (in.size() != expect)
      throw Error("{}: size {} bytes does not match the header ({} kernels need {} bytes): truncated or corrupt", origin,
                  in.size(), count, expect);
    if (stored != actual) throw Error("{}: checksum mismatch: the file is corrupt", origin);
    int64_t next = 0;
    for (const auto& jo : h.at("objects")) {
      ModelObject o;
      o.name = jo.at("name").get<std::string>();
      const int64_t first = jo.at("first").get<int64_t>(), n = jo.at("count").get<int64_t>();
      if (first != next || n < 0 || first + n > count)
        throw Error("{}: object '{}': kernel range [{}, {}) is inconsistent", origin, o.name, first, first + n);
      next = first + n;
      o.samples = jo.at("samples").get<int64_t>();
      o.bounds = BoundsFrom(jo.at("bounds"));
      o.kernels.resize(n);
      m.objects.push_back(std::move(o));
    }
    if (next != count) throw Error("{}: objects hold {} kernels, header says {}", origin, next, count);
    m.bounds = BoundsFrom(h.at("bounds"));
    for (int i = 0; i < 3; ++i) m.background[i] = h.at("background").at(i).get<float>();
    m.trainingPixels = h.at("training_pixels").get<int64_t>();
    m.fitParams = h.at("fit");
  } catch (const nlohmann::json::exception& e) {
    throw Error("{}: header field missing or of the wrong type ({})", origin, e.what());
  }
  size_t at = 24 + headerBytes;
  for (auto& o : m.objects) {
    for (size_t k = 0; k < o.kernels.size(); ++k) {
      Kernel& kn = o.kernels[k];
      kn.prior = Get<float>(in, at), at += 4;
      for (int i = 0; i < 9; ++i) kn.mean[i] = Get<float>(in, at), at += 4;
      Mat9d L = Mat9d::Zero();
      for (int r = 0; r < 9; ++r)
        for (int c = 0; c <= r; ++c) L(r, c) = Get<float>(in, at), at += 4;
      if (!L.allFinite() || !(L.diagonal().array() > 0).all())
        throw Error("{}: object '{}': kernel {}: covariance is not positive definite (Cholesky factor with a "
                    "non-positive or non-finite diagonal)", origin, o.name, k);
      kn.cov = L * L.transpose();
      ValidateKernel(kn, origin + ": object '" + o.name + "'", static_cast<int64_t>(k));
    }
  }
  return m;
}

void WriteModel(const std::string& path, const Model& model) { WriteFileAtomically(path, EncodeModel(model)); }

Model ReadModel(const std::string& path) { return DecodeModel(ReadFile(path), path); }

Model RoundTripFloat(const Model& model) { return DecodeModel(EncodeModel(model), "model"); }

}  // namespace smoe
