// smoe's OpenImageIO module (libsmoe_oiio.so; interface in src/io/oiio_module.h): header
// queries, float / 16-bit reads, named-channel reads (EXR layers such as Blender's R, G, B, Z)
// and the EXR writer, through OpenImageIO 2.4. This is the only file of smoe that includes
// OpenImageIO (STYLE.md rule 5). It is loaded on demand by src/io/image.cpp; errors are returned
// as messages that name the file.
#include <OpenImageIO/imageio.h>
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <filesystem>
#include <memory>
#include <stdexcept>

#include "../oiio_module.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;

// Refuse images whose buffers would not fit comfortably in memory or in int indices
// (a corrupt header must not make us allocate terabytes).
constexpr int64_t kMaxPixels = int64_t(1) << 28;
constexpr int kMaxChannels = 64;

struct Failure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

template <typename... Args>
[[noreturn]] void Fail(fmt::format_string<Args...> f, Args&&... args) {
  throw Failure(fmt::format(f, std::forward<Args>(args)...));
}

std::string LastOiioError(const std::string& fallback) {
  std::string e = OIIO::geterror();
  std::replace(e.begin(), e.end(), '\n', ' ');
  return e.empty() ? fallback : e;
}

std::string InputError(OIIO::ImageInput& in, const std::string& fallback) {
  std::string e = in.geterror();
  std::replace(e.begin(), e.end(), '\n', ' ');
  return e.empty() ? LastOiioError(fallback) : e;
}

// Opens path for reading, or fails naming the file. Alpha is returned as stored: OIIO would
// otherwise premultiply PNG colours on read, which breaks "straight alpha" compositing.
std::unique_ptr<OIIO::ImageInput> OpenInput(const std::string& path) {
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);
  auto in = OIIO::ImageInput::open(path, &config);
  if (!in) Fail("cannot read image '{}': {}", path, LastOiioError("unknown or corrupt format"));
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.deep) Fail("cannot read image '{}': deep images are not supported", path);
  if (spec.depth > 1) Fail("cannot read image '{}': volume images are not supported", path);
  if (spec.full_width <= 0 || spec.full_height <= 0 || spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0)
    Fail("cannot read image '{}': empty image ({}x{}, {} channels)", path, spec.full_width, spec.full_height,
         spec.nchannels);
  if (int64_t(spec.full_width) * spec.full_height > kMaxPixels || int64_t(spec.width) * spec.height > kMaxPixels ||
      spec.nchannels > kMaxChannels)
    Fail("cannot read image '{}': too large ({}x{}, {} channels)", path, spec.full_width, spec.full_height,
         spec.nchannels);
  return in;
}

std::vector<std::string> ChannelNames(const OIIO::ImageSpec& spec) {
  std::vector<std::string> names(size_t(spec.nchannels));
  for (int c = 0; c < spec.nchannels; ++c)
    names[size_t(c)] = c < int(spec.channelnames.size()) ? spec.channelnames[size_t(c)] : fmt::format("ch{}", c);
  return names;
}

// Reads the data window as `format` and places it in the display window (EXR files may store
// a cropped data window, e.g. Blender border renders); pixels outside the data window are 0.
template <typename T>
std::vector<T> ReadDisplayWindow(OIIO::ImageInput& in, const std::string& path, int chBegin, int chEnd,
                                 OIIO::TypeDesc format) {
  const OIIO::ImageSpec& spec = in.spec();
  const int nc = chEnd - chBegin;
  std::vector<T> data(size_t(spec.width) * spec.height * nc);
  if (!in.read_image(0, 0, chBegin, chEnd, format, data.data()))
    Fail("cannot read image '{}': {}", path, InputError(in, "read failed"));
  if (spec.x == spec.full_x && spec.y == spec.full_y && spec.width == spec.full_width &&
      spec.height == spec.full_height)
    return data;
  std::vector<T> full(size_t(spec.full_width) * spec.full_height * nc, T(0));
  for (int y = 0; y < spec.height; ++y) {
    const int fy = spec.y - spec.full_y + y;
    if (fy < 0 || fy >= spec.full_height) continue;
    for (int x = 0; x < spec.width; ++x) {
      const int fx = spec.x - spec.full_x + x;
      if (fx < 0 || fx >= spec.full_width) continue;
      for (int c = 0; c < nc; ++c)
        full[(size_t(fy) * spec.full_width + fx) * nc + c] = data[(size_t(y) * spec.width + x) * nc + c];
    }
  }
  return full;
}

// Exact name first; else a unique layered name ending in ".<name>" (Blender multilayer EXR:
// "ViewLayer.Depth.Z"). -1 when absent or ambiguous.
int FindChannel(const std::vector<std::string>& names, const std::string& want) {
  for (size_t i = 0; i < names.size(); ++i)
    if (names[i] == want) return int(i);
  int found = -1;
  const std::string suffix = "." + want;
  for (size_t i = 0; i < names.size(); ++i) {
    const std::string& n = names[i];
    if (n.size() > suffix.size() && n.compare(n.size() - suffix.size(), suffix.size(), suffix) == 0) {
      if (found >= 0) return -1;
      found = int(i);
    }
  }
  return found;
}

// Runs f, turning any failure into its message ("" when it succeeded).
template <typename F>
std::string Guard(const F& f) {
  try {
    f();
    return "";
  } catch (const std::exception& e) {
    return e.what();
  } catch (...) {
    return "unknown error in the OpenImageIO module";
  }
}

std::string OiioReadInfo(const std::string& path, ImageInfo& info) {
  return Guard([&] {
    auto in = OpenInput(path);
    const OIIO::ImageSpec& spec = in->spec();
    info = ImageInfo();
    info.width = spec.full_width;
    info.height = spec.full_height;
    info.channels = spec.nchannels;
    info.channelNames = ChannelNames(spec);
    // Per-channel formats (Blender: R, G, B half and Z float): report the widest.
    size_t bytes = spec.format.size();
    bool isFloat = spec.format.is_floating_point();
    for (const auto& f : spec.channelformats) {
      bytes = std::max(bytes, f.size());
      isFloat = isFloat || f.is_floating_point();
    }
    info.bitsPerChannel = int(bytes * 8);
    info.isFloat = isFloat;
  });
}

std::string OiioRead(const std::string& path, ImageF& img) {
  return Guard([&] {
    auto in = OpenInput(path);
    const OIIO::ImageSpec& spec = in->spec();
    img = ImageF();
    img.width = spec.full_width;
    img.height = spec.full_height;
    img.channels = spec.nchannels;
    img.channelNames = ChannelNames(spec);
    // Integer formats become floats normalised by the type's maximum (x / 255, x / 65535); 8-bit
    // files are read as bytes and converted through a table (OIIO's general conversion to float
    // was 3.5 % of preprocessing's time when PNGs were read here).
    if (spec.format == OIIO::TypeDesc::UINT8 && spec.channelformats.empty()) {
      static const std::array<float, 256> table = [] {
        std::array<float, 256> t{};
        for (int i = 0; i < 256; ++i) t[size_t(i)] = float(i) / 255.f;
        return t;
      }();
      const std::vector<uint8_t> bytes = ReadDisplayWindow<uint8_t>(*in, path, 0, spec.nchannels, OIIO::TypeDesc::UINT8);
      img.pixels.resize(bytes.size());
      for (size_t i = 0; i < bytes.size(); ++i) img.pixels[i] = table[bytes[i]];
      return;
    }
    img.pixels = ReadDisplayWindow<float>(*in, path, 0, spec.nchannels, OIIO::TypeDesc::FLOAT);
  });
}

std::string OiioReadU16(const std::string& path, std::vector<uint16_t>& out, int& width, int& height) {
  return Guard([&] {
    auto in = OpenInput(path);
    const OIIO::ImageSpec& spec = in->spec();
    const OIIO::TypeDesc f = spec.channelformats.empty() ? spec.format : spec.channelformats[0];
    // Converting 8-bit or float files would rescale the values (255 -> 65535), which corrupts IDs
    // and depth: insist on raw 16-bit integers.
    if (f.basetype != OIIO::TypeDesc::UINT16)
      Fail("cannot read image '{}': expected 16-bit integer pixels, got {}", path, f.c_str());
    width = spec.full_width;
    height = spec.full_height;
    out = ReadDisplayWindow<uint16_t>(*in, path, 0, 1, OIIO::TypeDesc::UINT16);
  });
}

std::string OiioReadChannels(const std::string& path, const std::vector<std::string>& names, ImageF& img) {
  return Guard([&] {
    auto in = OpenInput(path);
    const OIIO::ImageSpec& spec = in->spec();
    const std::vector<std::string> have = ChannelNames(spec);
    std::vector<int> index;
    for (const auto& n : names) {
      const int i = FindChannel(have, n);
      if (i < 0) {
        std::string list;
        for (const auto& h : have) list += (list.empty() ? "" : ",") + h;
        Fail("image '{}' has no channel '{}' (channels: {})", path, n, list);
      }
      index.push_back(i);
    }
    const std::vector<float> all = ReadDisplayWindow<float>(*in, path, 0, spec.nchannels, OIIO::TypeDesc::FLOAT);
    img = ImageF();
    img.width = spec.full_width;
    img.height = spec.full_height;
    img.channels = int(names.size());
    img.channelNames = names;
    img.pixels.resize(size_t(img.width) * img.height * img.channels);
    const size_t nPix = size_t(img.width) * img.height;
    for (size_t p = 0; p < nPix; ++p)
      for (size_t c = 0; c < index.size(); ++c)
        img.pixels[p * index.size() + c] = all[p * size_t(spec.nchannels) + size_t(index[c])];
  });
}

std::string OiioWriteExr(const std::string& path, int width, int height, const std::vector<std::string>& names,
                     const std::vector<float>& data) {
  return Guard([&] {
    OIIO::ImageSpec spec(width, height, int(names.size()), OIIO::TypeDesc::FLOAT);
    spec.channelnames = names;
    spec.alpha_channel = FindChannel(names, "A");
    spec.z_channel = FindChannel(names, "Z");
    spec.attribute("compression", "zip");
    auto out = OIIO::ImageOutput::create(path);
    if (!out) Fail("{}", LastOiioError("no writer for this extension"));
    if (!out->open(path, spec)) Fail("{}", out->geterror().empty() ? "open failed" : out->geterror());
    if (!out->write_image(OIIO::TypeDesc::FLOAT, data.data()))
      Fail("{}", out->geterror().empty() ? "write failed" : out->geterror());
    if (!out->close()) Fail("{}", out->geterror().empty() ? "close failed" : out->geterror());
  });
}

std::string OiioWriteJpeg(const std::string& path, int width, int height, const std::vector<uint8_t>& rgb, int quality) {
  return Guard([&] {
    OIIO::ImageSpec spec(width, height, 3, OIIO::TypeDesc::UINT8);
    // OpenImageIO's JPEG writer reads the quality from "compression" ("jpeg:Q"), with its
    // default chroma subsampling (4:2:0), as a typical encoder would code the views.
    spec.attribute("compression", fmt::format("jpeg:{}", quality));
    auto out = OIIO::ImageOutput::create("jpg");
    if (!out) Fail("{}", LastOiioError("no JPEG writer"));
    if (!out->open(path, spec)) Fail("{}", out->geterror().empty() ? "open failed" : out->geterror());
    if (!out->write_image(OIIO::TypeDesc::UINT8, rgb.data()))
      Fail("{}", out->geterror().empty() ? "write failed" : out->geterror());
    if (!out->close()) Fail("{}", out->geterror().empty() ? "close failed" : out->geterror());
  });
}

}  // namespace
}  // namespace smoe

extern "C" __attribute__((visibility("default"))) const smoe::OiioModule* smoe_oiio_module() {
  static const smoe::OiioModule module = [] {
    smoe::OiioModule m;
    m.version = smoe::kOiioModuleVersion;
    m.readInfo = smoe::OiioReadInfo;
    m.read = smoe::OiioRead;
    m.readU16 = smoe::OiioReadU16;
    m.readChannels = smoe::OiioReadChannels;
    m.writeExr = smoe::OiioWriteExr;
    m.writeJpeg = smoe::OiioWriteJpeg;
    return m;
  }();
  return &module;
}
