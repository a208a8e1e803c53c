// MODEL.smoe reader and writer (format in model_io.h). The only file that includes zstd.
#include "smoe/model/model_io.h"

#include <zstd.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/hash.h"
#include "smoe/core/parallel.h"

namespace smoe {
namespace {

constexpr char kMagic[8] = {'S', 'M', 'O', 'E', 'M', 'O', 'D', 'L'};
constexpr int kColumns = kKernelFloats;  // integers per quantised kernel (model_io.h)
constexpr double kGridLevels = 65535.0;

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

// A kernel in regression form (model_io.h, "quantised").
struct RegressionForm {
  double logPrior = 0;
  Vec9d mean = Vec9d::Zero();
  Mat6d Luu = Mat6d::Identity();
  Eigen::Matrix<double, 3, 6> W = Eigen::Matrix<double, 3, 6>::Zero();
  Mat3d Lc = Mat3d::Identity();
};

// Throws when the covariance or its conditional colour block is not positive definite.
RegressionForm ToRegressionForm(const Kernel& k, const std::string& what) {
  RegressionForm f;
  f.logPrior = std::log(k.prior);
  f.mean = k.mean;
  const Mat6d Suu = k.cov.topLeftCorner<6, 6>();
  Eigen::LLT<Mat6d> llt(Suu);
  if (llt.info() != Eigen::Success) throw Error("{}: input covariance is not positive definite", what);
  f.Luu = llt.matrixL();
  const Eigen::Matrix<double, 6, 3> Suc = k.cov.block<6, 3>(0, 6);
  f.W = llt.solve(Suc).transpose();
  const Mat3d C = k.cov.bottomRightCorner<3, 3>() - f.W * Suc;
  Eigen::LLT<Mat3d> lc(0.5 * (C + C.transpose()));
  if (lc.info() != Eigen::Success) throw Error("{}: conditional colour covariance is not positive definite", what);
  f.Lc = lc.matrixL();
  return f;
}

Kernel FromRegressionForm(const RegressionForm& f) {
  Kernel k;
  k.prior = std::exp(f.logPrior);
  k.mean = f.mean;
  const Mat6d Suu = f.Luu * f.Luu.transpose();
  const Eigen::Matrix<double, 3, 6> Scu = f.W * Suu;
  k.cov.topLeftCorner<6, 6>() = Suu;
  k.cov.block<3, 6>(6, 0) = Scu;
  k.cov.block<6, 3>(0, 6) = Scu.transpose();
  const Mat3d Scc = f.Lc * f.Lc.transpose() + Scu * f.W.transpose();
  k.cov.bottomRightCorner<3, 3>() = 0.5 * (Scc + Scc.transpose());
  return k;
}

// The position grid of one object: the box of its kernels' means, cubed to its largest side.
struct Grid {
  Vec3d min = Vec3d::Zero();
  double step = 1.0;
};
Grid GridOf(const ModelObject& o) {
  Bounds3f b;
  for (const auto* layer : {&o.kernels, &o.residual})
    for (const Kernel& k : *layer) b.Extend(Vec3f(k.mean.head<3>().cast<float>()));
  Grid g;
  if (b.Empty()) return g;
  // Widened by a float rounding of the bounds on either side.
  const Vec3d lo = b.min.cast<double>(), hi = b.max.cast<double>();
  const double extent = std::max((hi - lo).maxCoeff(), 1e-9 * (1 + lo.cwiseAbs().maxCoeff()));
  g.step = extent * (1 + 1e-6) / kGridLevels;
  g.min = lo - Vec3d::Constant(extent * 5e-7);
  return g;
}

// Rounds v / step to an integer, refusing what int32 cannot hold.
int32_t Q(double v, double step, const char* what) {
  const double q = std::round(v / step);
  if (!(std::abs(q) < 2e9)) throw Error("model encoding: {} value {} does not fit its step {}", what, v, step);
  return static_cast<int32_t>(q);
}

// The 55 integers of a kernel (the columns of model_io.h's "quantised" encoding), and the kernel
// they decode to, so that the encoder scales by decoded values exactly as the decoder does.
void QuantiseKernel(const RegressionForm& f, const KernelCodecSteps& s, const Grid& g, int32_t* q) {
  int c = 0;
  q[c++] = Q(f.logPrior, s.logPrior, "log prior");
  for (int j = 0; j < 3; ++j)
    q[c++] = static_cast<int32_t>(std::clamp(std::round((f.mean[j] - g.min[j]) / g.step), 0.0, kGridLevels));
  for (int j = 3; j < 6; ++j) q[c++] = Q(f.mean[j], s.direction, "direction");
  for (int j = 6; j < 9; ++j) q[c++] = Q(f.mean[j], s.colour, "colour");
  double diag[6];
  for (int r = 0; r < 6; ++r) {
    q[c] = Q(std::log(f.Luu(r, r)), s.logScale, "scale");
    diag[r] = std::exp(q[c++] * s.logScale);
  }
  for (int r = 1; r < 6; ++r)
    for (int k = 0; k < r; ++k) q[c++] = Q(f.Luu(r, k) / diag[r], s.shape, "shape");
  // The inputs' standard deviations from the decoded factor (columns 10..30).
  Mat6d L = Mat6d::Zero();
  for (int r = 0; r < 6; ++r) L(r, r) = diag[r];
  for (int r = 1, at = 16; r < 6; ++r)
    for (int k = 0; k < r; ++k) L(r, k) = q[at++] * s.shape * diag[r];
  const Vec6d sigma = (L * L.transpose()).diagonal().cwiseSqrt();
  for (int r = 0; r < 3; ++r)
    for (int j = 0; j < 6; ++j) q[c++] = Q(f.W(r, j) * sigma[j], s.gain, "gain");
  double cdiag[3];
  for (int r = 0; r < 3; ++r) {
    q[c] = Q(std::log(f.Lc(r, r)), s.logColourScale, "colour scale");
    cdiag[r] = std::exp(q[c++] * s.logColourScale);
  }
  for (int r = 1; r < 3; ++r)
    for (int k = 0; k < r; ++k) q[c++] = Q(f.Lc(r, k) / cdiag[r], s.colourShape, "colour shape");
  SMOE_CHECK_EQ(c, kColumns);
}

RegressionForm DequantiseKernel(const int32_t* q, const KernelCodecSteps& s, const Grid& g) {
  RegressionForm f;
  int c = 0;
  f.logPrior = q[c++] * s.logPrior;
  for (int j = 0; j < 3; ++j) f.mean[j] = g.min[j] + q[c++] * g.step;
  for (int j = 3; j < 6; ++j) f.mean[j] = q[c++] * s.direction;
  for (int j = 6; j < 9; ++j) f.mean[j] = q[c++] * s.colour;
  f.Luu.setZero();
  for (int r = 0; r < 6; ++r) f.Luu(r, r) = std::exp(q[c++] * s.logScale);
  for (int r = 1; r < 6; ++r)
    for (int k = 0; k < r; ++k) f.Luu(r, k) = q[c++] * s.shape * f.Luu(r, r);
  const Vec6d sigma = (f.Luu * f.Luu.transpose()).diagonal().cwiseSqrt();
  for (int r = 0; r < 3; ++r)
    for (int j = 0; j < 6; ++j) f.W(r, j) = q[c++] * s.gain / sigma[j];
  f.Lc.setZero();
  for (int r = 0; r < 3; ++r) f.Lc(r, r) = std::exp(q[c++] * s.logColourScale);
  for (int r = 1; r < 3; ++r)
    for (int k = 0; k < r; ++k) f.Lc(r, k) = q[c++] * s.colourShape * f.Lc(r, r);
  return f;
}

uint32_t ZigZag(int32_t v) { return (static_cast<uint32_t>(v) << 1) ^ static_cast<uint32_t>(v >> 31); }
int32_t UnZigZag(uint32_t u) { return static_cast<int32_t>(u >> 1) ^ -static_cast<int32_t>(u & 1); }

// Every kernel of every object in file order (object, then base before residual).
std::vector<const Kernel*> FileOrder(const Model& m) {
  std::vector<const Kernel*> all;
  for (const auto& o : m.objects) {
    for (const Kernel& k : o.kernels) all.push_back(&k);
    for (const Kernel& k : o.residual) all.push_back(&k);
  }
  return all;
}

}  // namespace

nlohmann::json KernelCodecSteps::ToJson() const {
  return {{"log_prior", logPrior}, {"direction", direction}, {"colour", colour},
          {"log_scale", logScale}, {"shape", shape},       {"gain", gain},           {"log_colour_scale", logColourScale},
          {"colour_shape", colourShape}};
}

KernelCodecSteps KernelCodecSteps::FromJson(const nlohmann::json& j, const std::string& origin) {
  KernelCodecSteps s;
  const std::pair<const char*, double*> fields[] = {{"log_prior", &s.logPrior},
                                                    {"direction", &s.direction},  {"colour", &s.colour},
                                                    {"log_scale", &s.logScale},   {"shape", &s.shape},
                                                    {"gain", &s.gain},            {"log_colour_scale", &s.logColourScale},
                                                    {"colour_shape", &s.colourShape}};
  for (const auto& [name, v] : fields) {
    if (!j.is_object() || !j.contains(name) || !j[name].is_number())
      throw Error("{}: header field steps.{} is missing or not a number", origin, name);
    *v = j[name].get<double>();
    if (!(*v > 0) || !std::isfinite(*v)) throw Error("{}: header field steps.{} = {} must be > 0", origin, name, *v);
  }
  return s;
}

void ModelWriteParams::Validate() const {
  if (zstdLevel < 1 || zstdLevel > ZSTD_maxCLevel())
    throw Error("zstd level {} must be in [1, {}]", zstdLevel, ZSTD_maxCLevel());
  KernelCodecSteps::FromJson(steps.ToJson(), "model encoding");
}

std::string EncodeModel(const Model& model, const ModelWriteParams& params) {
  params.Validate();
  const bool quantised = params.encoding == ModelEncoding::kQuantised;
  const std::vector<const Kernel*> all = FileOrder(model);
  const int64_t count = static_cast<int64_t>(all.size());
  nlohmann::json h;
  h["format"] = "smoe-model";
  h["version"] = kModelVersion;
  h["kernel_count"] = count;
  h["kernel_encoding"] = quantised ? "quantised" : "float32";
  nlohmann::json objs = nlohmann::json::array();
  std::vector<Grid> grids;
  int64_t first = 0;
  for (const auto& o : model.objects) {
    nlohmann::json jo = {{"name", o.name},       {"first", first}, {"count", o.kernels.size()},
                         {"residual_count", o.residual.size()}, {"samples", o.samples}, {"bounds", BoundsJson(o.bounds)}};
    grids.push_back(GridOf(o));
    if (quantised)
      jo["position_grid"] = {{"min", {grids.back().min[0], grids.back().min[1], grids.back().min[2]}},
                             {"step", grids.back().step}};
    objs.push_back(jo);
    first += static_cast<int64_t>(o.kernels.size() + o.residual.size());
  }
  h["objects"] = objs;
  h["bounds"] = BoundsJson(model.bounds);
  h["background"] = {model.background[0], model.background[1], model.background[2]};
  h["training_pixels"] = model.trainingPixels;
  h["fit"] = model.fitParams;

  std::string payload;
  if (quantised) {
    // Columns of zigzag integers as byte planes: column c of kernel i at plane 4 c + b, index i.
    std::vector<uint8_t> raw(static_cast<size_t>(count) * kColumns * 4);
    int64_t i = 0;
    for (size_t o = 0; o < model.objects.size(); ++o) {
      const ModelObject& mo = model.objects[o];
      const size_t n = mo.kernels.size() + mo.residual.size();
      ParallelForEach(static_cast<int64_t>(n), [&](int64_t k) {
        const Kernel& kn = size_t(k) < mo.kernels.size() ? mo.kernels[size_t(k)] : mo.residual[size_t(k) - mo.kernels.size()];
        const RegressionForm f = ToRegressionForm(kn, fmt::format("object '{}': kernel {}", mo.name, k));
        int32_t q[kColumns];
        QuantiseKernel(f, params.steps, grids[o], q);
        for (int c = 0; c < kColumns; ++c) {
          const uint32_t u = ZigZag(q[c]);
          for (int b = 0; b < 4; ++b)
            raw[(static_cast<size_t>(4 * c + b) * size_t(count)) + size_t(i + k)] = uint8_t(u >> (8 * b));
        }
      });
      i += static_cast<int64_t>(n);
    }
    payload.resize(ZSTD_compressBound(raw.size()));
    const size_t z = ZSTD_compress(payload.data(), payload.size(), raw.data(), raw.size(), params.zstdLevel);
    if (ZSTD_isError(z)) throw Error("model encoding: zstd failed: {}", ZSTD_getErrorName(z));
    payload.resize(z);
    h["steps"] = params.steps.ToJson();
    h["raw_bytes"] = raw.size();
    h["payload_bytes"] = payload.size();
  } else {
    payload.reserve(static_cast<size_t>(count) * kKernelFloats * 4);
    for (const Kernel* kp : all) {
      const Kernel& k = *kp;
      Put<float>(payload, static_cast<float>(k.prior));
      for (int i = 0; i < 9; ++i) Put<float>(payload, static_cast<float>(k.mean[i]));
      // The Cholesky factor, not the covariance: positive definite by construction and accurate
      // in float32 even for nearly deterministic colours (a covariance rounded to float32 can
      // lose definiteness). A kernel that is not positive definite is stored with a zero factor
      // and rejected on reading.
      Eigen::LLT<Mat9d> llt(k.cov);
      const Mat9d L = llt.info() == Eigen::Success ? Mat9d(llt.matrixL()) : Mat9d(Mat9d::Zero());
      for (int r = 0; r < 9; ++r)
        for (int c = 0; c <= r; ++c) Put<float>(payload, static_cast<float>(L(r, c)));
    }
  }
  const std::string header = h.dump();
  std::string out;
  out.reserve(32 + header.size() + payload.size());
  out.append(kMagic, 8);
  Put<uint32_t>(out, kModelVersion);
  Put<uint32_t>(out, 0);
  Put<uint64_t>(out, header.size());
  out += header;
  out += payload;
  Put<uint64_t>(out, FastChecksum64(out.data(), out.size()));
  return out;
}

namespace {

struct Parsed {
  uint32_t version = 0;
  nlohmann::json header;
  size_t payloadAt = 0, payloadBytes = 0;
  int64_t count = 0;
  bool quantised = false;
};

// Magic, version, sizes, checksum and header of a model file.
Parsed ParseContainer(const std::string& in, const std::string& origin) {
  if (in.size() < 32 || std::memcmp(in.data(), kMagic, 8) != 0)
    throw Error("{}: not a MODEL.smoe file (bad magic or shorter than 32 bytes)", origin);
  Parsed p;
  p.version = Get<uint32_t>(in, 8);
  if (p.version > static_cast<uint32_t>(kModelVersion))
    throw Error("{}: model format version {} is newer than this smoe reads ({}); update smoe", origin, p.version,
                kModelVersion);
  if (p.version < 1) throw Error("{}: model format version {} is invalid", origin, p.version);
  const uint64_t headerBytes = Get<uint64_t>(in, 16);
  if (headerBytes > in.size() - 32) throw Error("{}: truncated (header of {} bytes does not fit)", origin, headerBytes);
  const uint64_t stored = Get<uint64_t>(in, in.size() - 8);
  const uint64_t actual =
      p.version >= 2 ? FastChecksum64(in.data(), in.size() - 8) : Checksum64(in.data(), in.size() - 8);
  try {
    p.header = nlohmann::json::parse(in.begin() + 24, in.begin() + 24 + static_cast<std::ptrdiff_t>(headerBytes));
  } catch (const std::exception& e) {
    throw Error("{}: header is not valid JSON ({})", origin, e.what());
  }
  p.payloadAt = 24 + headerBytes;
  p.payloadBytes = in.size() - 8 - p.payloadAt;
  try {
    const nlohmann::json& h = p.header;
    if (h.at("format").get<std::string>() != "smoe-model") throw Error("{}: header format is not smoe-model", origin);
    p.count = h.at("kernel_count").get<int64_t>();
    if (p.count < 0 || p.count > (int64_t(1) << 40)) throw Error("{}: kernel_count {} is out of range", origin, p.count);
    const std::string enc = p.version >= 2 ? h.at("kernel_encoding").get<std::string>() : "float32";
    if (enc != "float32" && enc != "quantised")
      throw Error("{}: kernel_encoding '{}' is neither float32 nor quantised", origin, enc);
    p.quantised = enc == "quantised";
    const uint64_t expect = p.quantised ? h.at("payload_bytes").get<uint64_t>() : uint64_t(p.count) * kKernelFloats * 4;
    if (p.payloadBytes != expect)
      throw Error("{}: size {} bytes does not match the header ({} kernels, {} payload bytes): truncated or corrupt",
                  origin, in.size(), p.count, expect);
    // A zstd block yields at most 128 KiB from at least 4 bytes (RFC 8878, "Blocks": an RLE block
    // is a 3-byte header and one byte), so a payload holds at most 32768 times its size; a larger
    // kernel_count is corrupt, and is refused before anything of its size is allocated.
    if (p.quantised && double(p.count) * kColumns * 4 > double(p.payloadBytes) * 32768 + 65536)
      throw Error("{}: kernel_count {} is more than {} payload bytes can hold: corrupt header", origin, p.count,
                  p.payloadBytes);
  } catch (const nlohmann::json::exception& e) {
    throw Error("{}: header field missing or of the wrong type ({})", origin, e.what());
  }
  if (stored != actual) throw Error("{}: checksum mismatch: the file is corrupt", origin);
  return p;
}

}  // namespace

Model DecodeModel(const std::string& in, const std::string& origin) {
  const Parsed p = ParseContainer(in, origin);
  const nlohmann::json& h = p.header;
  Model m;
  std::vector<Grid> grids;
  KernelCodecSteps steps;
  try {
    int64_t next = 0;
    for (const auto& jo : h.at("objects")) {
      ModelObject o;
      o.name = jo.at("name").get<std::string>();
      const int64_t first = jo.at("first").get<int64_t>(), nb = jo.at("count").get<int64_t>();
      const int64_t nr = p.version >= 2 ? jo.at("residual_count").get<int64_t>() : 0;
      if (first != next || nb < 0 || nr < 0 || nb > p.count || nr > p.count - nb || first > p.count - nb - nr)
        throw Error("{}: object '{}': kernel range [{}, {} + {}) is inconsistent", origin, o.name, first, nb, nr);
      next = first + nb + nr;
      o.samples = jo.at("samples").get<int64_t>();
      o.bounds = BoundsFrom(jo.at("bounds"));
      o.kernels.resize(size_t(nb));
      o.residual.resize(size_t(nr));
      if (p.quantised) {
        Grid g;
        const auto& jg = jo.at("position_grid");
        for (int i = 0; i < 3; ++i) g.min[i] = jg.at("min").at(i).get<double>();
        g.step = jg.at("step").get<double>();
        if (!g.min.allFinite() || !(g.step > 0) || !std::isfinite(g.step))
          throw Error("{}: object '{}': position_grid is not finite and positive", origin, o.name);
        grids.push_back(g);
      }
      m.objects.push_back(std::move(o));
    }
    if (next != p.count) throw Error("{}: objects hold {} kernels, header says {}", origin, next, p.count);
    m.bounds = BoundsFrom(h.at("bounds"));
    for (int i = 0; i < 3; ++i) m.background[i] = h.at("background").at(i).get<float>();
    m.trainingPixels = h.at("training_pixels").get<int64_t>();
    if (m.trainingPixels < 0) throw Error("{}: training_pixels {} is negative", origin, m.trainingPixels);
    m.fitParams = h.at("fit");
    if (p.quantised) steps = KernelCodecSteps::FromJson(h.at("steps"), origin);
  } catch (const nlohmann::json::exception& e) {
    throw Error("{}: header field missing or of the wrong type ({})", origin, e.what());
  }
  const auto check = [&](ModelObject& o, size_t k, Kernel& kn) {
    const size_t nb = o.kernels.size();
    ValidateKernel(kn, fmt::format("{}: object '{}'{}", origin, o.name, k < nb ? "" : " (residual layer)"),
                   static_cast<int64_t>(k < nb ? k : k - nb));
  };
  if (p.quantised) {
    uint64_t rawBytes = 0;
    try {
      rawBytes = h.at("raw_bytes").get<uint64_t>();
    } catch (const nlohmann::json::exception& e) {
      throw Error("{}: header field raw_bytes missing or of the wrong type ({})", origin, e.what());
    }
    if (rawBytes != uint64_t(p.count) * kColumns * 4)
      throw Error("{}: raw_bytes {} does not match {} kernels of {} columns", origin, rawBytes, p.count, kColumns);
    const unsigned long long frame = ZSTD_getFrameContentSize(in.data() + p.payloadAt, p.payloadBytes);
    if (frame != rawBytes) throw Error("{}: kernel payload is not a zstd frame of {} bytes (corrupt file?)", origin, rawBytes);
    std::vector<uint8_t> raw(rawBytes);
    const size_t got = ZSTD_decompress(raw.data(), raw.size(), in.data() + p.payloadAt, p.payloadBytes);
    if (ZSTD_isError(got) || got != rawBytes)
      throw Error("{}: kernel payload does not decode ({})", origin, ZSTD_isError(got) ? ZSTD_getErrorName(got) : "short");
    int64_t i = 0;
    for (size_t o = 0; o < m.objects.size(); ++o) {
      ModelObject& mo = m.objects[o];
      const size_t nb = mo.kernels.size(), n = nb + mo.residual.size();
      ParallelForEach(static_cast<int64_t>(n), [&](int64_t k) {
        int32_t q[kColumns];
        for (int c = 0; c < kColumns; ++c) {
          uint32_t u = 0;
          for (int b = 0; b < 4; ++b) u |= uint32_t(raw[(static_cast<size_t>(4 * c + b) * size_t(p.count)) + size_t(i + k)]) << (8 * b);
          q[c] = UnZigZag(u);
        }
        Kernel& kn = size_t(k) < nb ? mo.kernels[size_t(k)] : mo.residual[size_t(k) - nb];
        kn = FromRegressionForm(DequantiseKernel(q, steps, grids[o]));
        check(mo, size_t(k), kn);
      });
      i += static_cast<int64_t>(n);
    }
  } else {
    size_t at = p.payloadAt;
    for (auto& o : m.objects) {
      const size_t nb = o.kernels.size();
      for (size_t k = 0; k < nb + o.residual.size(); ++k) {
        Kernel& kn = k < nb ? o.kernels[k] : o.residual[k - nb];
        kn.prior = Get<float>(in, at), at += 4;
        for (int i = 0; i < 9; ++i) kn.mean[i] = Get<float>(in, at), at += 4;
        Mat9d L = Mat9d::Zero();
        for (int r = 0; r < 9; ++r)
          for (int c = 0; c <= r; ++c) L(r, c) = Get<float>(in, at), at += 4;
        if (!L.allFinite() || !(L.diagonal().array() > 0).all())
          throw Error("{}: object '{}'{}: kernel {}: covariance is not positive definite (Cholesky factor with a "
                      "non-positive or non-finite diagonal)",
                      origin, o.name, k < nb ? "" : " (residual layer)", k < nb ? k : k - nb);
        kn.cov = L * L.transpose();
        check(o, k, kn);
      }
    }
  }
  return m;
}

void WriteModel(const std::string& path, const Model& model, const ModelWriteParams& params) {
  WriteFileAtomically(path, EncodeModel(model, params));
}

Model ReadModel(const std::string& path) { return DecodeModel(ReadFile(path), path); }

Model RoundTrip(const Model& model, const ModelWriteParams& params) {
  return DecodeModel(EncodeModel(model, params), "model");
}

ModelFileInfo ReadModelFileInfo(const std::string& path) { return DecodeModelFileInfo(ReadFile(path), path); }

ModelFileInfo DecodeModelFileInfo(const std::string& in, const std::string& path) {
  const Parsed p = ParseContainer(in, path);
  ModelFileInfo info;
  info.version = int(p.version);
  info.encoding = p.quantised ? "quantised" : "float32";
  info.kernels = p.count;
  info.bytes = static_cast<int64_t>(in.size());
  info.payloadBytes = static_cast<int64_t>(p.payloadBytes);
  try {
    for (const auto& jo : p.header.at("objects")) info.residualKernels += jo.value("residual_count", int64_t(0));
  } catch (const nlohmann::json::exception& e) {
    throw Error("{}: header field missing or of the wrong type ({})", path, e.what());
  }
  return info;
}

}  // namespace smoe
