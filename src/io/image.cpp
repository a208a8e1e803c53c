// Image files through OpenImageIO 2.4: header queries, float / 16-bit reads, named-channel
// reads (EXR layers such as Blender's R, G, B, Z), atomic PNG and EXR writers, and the sRGB
// transfer functions of IEC 61966-2-1:1999 (section 5.2, equations for the encoding and its
// inverse with the 0.0031308 / 0.04045 break points).
// This is the only file of smoe that includes OpenImageIO (STYLE.md rule 5); PNG pixels are
// decoded by libpng behind png.cpp (faster for the training views preprocessing decodes).
#include "smoe/io/image.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <limits>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "png.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;

// Refuse images whose buffers would not fit comfortably in memory or in int indices
// (a corrupt header must not make us allocate terabytes).
constexpr int64_t kMaxPixels = int64_t(1) << 28;
constexpr int kMaxChannels = 64;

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

void CheckReadable(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error("cannot read image '{}': no such file", path);
  if (fs::is_directory(path, ec)) throw Error("cannot read image '{}': is a folder", path);
}

// Opens path for reading, or throws naming the file. Alpha is returned as stored: OIIO
// would otherwise premultiply PNG colours on read, which breaks "straight alpha" compositing.
std::unique_ptr<OIIO::ImageInput> OpenInput(const std::string& path) {
  CheckReadable(path);
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);
  auto in = OIIO::ImageInput::open(path, &config);
  if (!in) throw Error("cannot read image '{}': {}", path, LastOiioError("unknown or corrupt format"));
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.deep) throw Error("cannot read image '{}': deep images are not supported", path);
  if (spec.depth > 1) throw Error("cannot read image '{}': volume images are not supported", path);
  if (spec.full_width <= 0 || spec.full_height <= 0 || spec.width <= 0 || spec.height <= 0 ||
      spec.nchannels <= 0)
    throw Error("cannot read image '{}': empty image ({}x{}, {} channels)", path, spec.full_width,
                spec.full_height, spec.nchannels);
  if (int64_t(spec.full_width) * spec.full_height > kMaxPixels || int64_t(spec.width) * spec.height > kMaxPixels ||
      spec.nchannels > kMaxChannels)
    throw Error("cannot read image '{}': too large ({}x{}, {} channels)", path, spec.full_width, spec.full_height,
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
    throw Error("cannot read image '{}': {}", path, InputError(in, "read failed"));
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

void CheckSize(const std::string& path, int width, int height, int channels, size_t got) {
  if (width <= 0 || height <= 0 || channels <= 0)
    throw Error("cannot write image '{}': invalid size {}x{} with {} channels", path, width, height, channels);
  if (got != size_t(width) * size_t(height) * size_t(channels))
    throw Error("cannot write image '{}': {} values given for {}x{}x{}", path, got, width, height, channels);
}

void WriteWithOiio(const std::string& path, const OIIO::ImageSpec& spec, OIIO::TypeDesc format, const void* data) {
  WriteAtomically(path, [&](const std::string& tmp) {
    auto out = OIIO::ImageOutput::create(tmp);
    if (!out) throw Error("cannot write image '{}': {}", path, LastOiioError("no writer for this extension"));
    if (!out->open(tmp, spec))
      throw Error("cannot write image '{}': {}", path, out->geterror().empty() ? "open failed" : out->geterror());
    if (!out->write_image(format, data))
      throw Error("cannot write image '{}': {}", path, out->geterror().empty() ? "write failed" : out->geterror());
    if (!out->close())
      throw Error("cannot write image '{}': {}", path, out->geterror().empty() ? "close failed" : out->geterror());
  });
}

std::vector<std::string> DefaultChannelNames(int channels) {
  switch (channels) {
    case 1: return {"Y"};
    case 2: return {"Y", "A"};
    case 3: return {"R", "G", "B"};
    case 4: return {"R", "G", "B", "A"};
    default: return {};
  }
}

void WritePng(const std::string& path, int width, int height, int channels, OIIO::TypeDesc type, const void* data) {
  if (channels < 1 || channels > 4)
    throw Error("cannot write image '{}': PNG needs 1 to 4 channels, got {}", path, channels);
  OIIO::ImageSpec spec(width, height, channels, type);
  spec.channelnames = DefaultChannelNames(channels);
  if (channels == 2 || channels == 4) spec.alpha_channel = channels - 1;
  // Our RGBA data are straight (unassociated) alpha, as PNG stores them.
  spec.attribute("oiio:UnassociatedAlpha", 1);
  WriteWithOiio(path, spec, type, data);
}

}  // namespace

ImageInfo ReadImageInfo(const std::string& path) {
  auto in = OpenInput(path);
  const OIIO::ImageSpec& spec = in->spec();
  ImageInfo info;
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
  return info;
}

static const std::array<float, 256>& ByteToFloat() {
  static const std::array<float, 256> table = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) t[size_t(i)] = float(i) / 255.f;
    return t;
  }();
  return table;
}

ImageF ReadImage(const std::string& path) {
  CheckReadable(path);
  if (IsPngFile(path)) {
    PngPixels png = ReadPng(path, kMaxPixels);
    ImageF img;
    img.width = png.width;
    img.height = png.height;
    img.channels = png.channels;
    img.channelNames = DefaultChannelNames(png.channels);
    if (png.bits == 8) {
      const std::array<float, 256>& t = ByteToFloat();
      img.pixels.resize(png.data8.size());
      for (size_t i = 0; i < png.data8.size(); ++i) img.pixels[i] = t[png.data8[i]];
    } else {
      img.pixels.resize(png.data16.size());
      for (size_t i = 0; i < png.data16.size(); ++i) img.pixels[i] = float(png.data16[i]) / 65535.f;
    }
    return img;
  }
  auto in = OpenInput(path);
  const OIIO::ImageSpec& spec = in->spec();
  ImageF img;
  img.width = spec.full_width;
  img.height = spec.full_height;
  img.channels = spec.nchannels;
  img.channelNames = ChannelNames(spec);
  // Integer formats become floats normalised by the type's maximum (x / 255, x / 65535). 8-bit
  // files are read as bytes and converted through a table: OIIO's general conversion to float
  // was 3.5 % of preprocessing's time.
  if (spec.format == OIIO::TypeDesc::UINT8 && spec.channelformats.empty()) {
    const std::array<float, 256>& t = ByteToFloat();
    const std::vector<uint8_t> bytes = ReadDisplayWindow<uint8_t>(*in, path, 0, spec.nchannels, OIIO::TypeDesc::UINT8);
    img.pixels.resize(bytes.size());
    for (size_t i = 0; i < bytes.size(); ++i) img.pixels[i] = t[bytes[i]];
    return img;
  }
  img.pixels = ReadDisplayWindow<float>(*in, path, 0, spec.nchannels, OIIO::TypeDesc::FLOAT);
  return img;
}

std::vector<uint16_t> ReadImageU16(const std::string& path, int& width, int& height) {
  CheckReadable(path);
  if (IsPngFile(path)) {
    PngPixels png = ReadPng(path, kMaxPixels);
    // Same rule as below: 8-bit values are never rescaled to 16 bits.
    if (png.bits != 16)
      throw Error("cannot read image '{}': expected 16-bit integer pixels, got uint{}", path, png.bits);
    width = png.width;
    height = png.height;
    if (png.channels == 1) return std::move(png.data16);
    std::vector<uint16_t> first(size_t(width) * height);
    for (size_t p = 0; p < first.size(); ++p) first[p] = png.data16[p * size_t(png.channels)];
    return first;
  }
  auto in = OpenInput(path);
  const OIIO::ImageSpec& spec = in->spec();
  const OIIO::TypeDesc f = spec.channelformats.empty() ? spec.format : spec.channelformats[0];
  // Converting 8-bit or float files would rescale the values (255 -> 65535), which corrupts IDs
  // and depth: insist on raw 16-bit integers.
  if (f.basetype != OIIO::TypeDesc::UINT16)
    throw Error("cannot read image '{}': expected 16-bit integer pixels, got {}", path, f.c_str());
  width = spec.full_width;
  height = spec.full_height;
  return ReadDisplayWindow<uint16_t>(*in, path, 0, 1, OIIO::TypeDesc::UINT16);
}

ImageF ReadImageChannels(const std::string& path, const std::vector<std::string>& names) {
  auto in = OpenInput(path);
  const OIIO::ImageSpec& spec = in->spec();
  const std::vector<std::string> have = ChannelNames(spec);
  std::vector<int> index;
  for (const auto& n : names) {
    const int i = FindChannel(have, n);
    if (i < 0) {
      std::string list;
      for (const auto& h : have) list += (list.empty() ? "" : ",") + h;
      throw Error("image '{}' has no channel '{}' (channels: {})", path, n, list);
    }
    index.push_back(i);
  }
  const std::vector<float> all = ReadDisplayWindow<float>(*in, path, 0, spec.nchannels, OIIO::TypeDesc::FLOAT);
  ImageF img;
  img.width = spec.full_width;
  img.height = spec.full_height;
  img.channels = int(names.size());
  img.channelNames = names;
  img.pixels.resize(size_t(img.width) * img.height * img.channels);
  const size_t nPix = size_t(img.width) * img.height;
  for (size_t p = 0; p < nPix; ++p)
    for (size_t c = 0; c < index.size(); ++c)
      img.pixels[p * index.size() + c] = all[p * size_t(spec.nchannels) + size_t(index[c])];
  return img;
}

void WritePng8(const std::string& path, int width, int height, int channels, const std::vector<uint8_t>& data) {
  CheckSize(path, width, height, channels, data.size());
  WritePng(path, width, height, channels, OIIO::TypeDesc::UINT8, data.data());
}

void WritePng16(const std::string& path, int width, int height, int channels, const std::vector<uint16_t>& data) {
  CheckSize(path, width, height, channels, data.size());
  WritePng(path, width, height, channels, OIIO::TypeDesc::UINT16, data.data());
}

void WriteExr(const std::string& path, int width, int height, const std::vector<std::string>& channelNames,
              const std::vector<float>& data) {
  const int channels = int(channelNames.size());
  CheckSize(path, width, height, channels, data.size());
  OIIO::ImageSpec spec(width, height, channels, OIIO::TypeDesc::FLOAT);
  spec.channelnames = channelNames;
  spec.alpha_channel = FindChannel(channelNames, "A");
  spec.z_channel = FindChannel(channelNames, "Z");
  spec.attribute("compression", "zip");
  WriteWithOiio(path, spec, OIIO::TypeDesc::FLOAT, data.data());
}

float LinearToSrgb(float linear) {
  if (!(linear > 0.f)) return 0.f;  // also maps NaN to 0
  if (linear >= 1.f) return 1.f;
  // IEC 61966-2-1: V = 12.92 L for L <= 0.0031308, else 1.055 L^(1/2.4) - 0.055.
  return linear <= 0.0031308f ? 12.92f * linear : 1.055f * std::pow(linear, 1.f / 2.4f) - 0.055f;
}

float SrgbToLinear(float srgb) {
  if (!(srgb > 0.f)) return 0.f;
  if (srgb >= 1.f) return 1.f;
  // Inverse: L = V / 12.92 for V <= 0.04045, else ((V + 0.055) / 1.055)^2.4.
  return srgb <= 0.04045f ? srgb / 12.92f : std::pow((srgb + 0.055f) / 1.055f, 2.4f);
}

uint8_t ToByte(float v) {
  if (!(v > 0.f)) return 0;
  if (v >= 1.f) return 255;
  // lround without the libm call (once per pixel and channel): the float product is exact in
  // double, where adding 0.5 and truncating rounds half up as lround does for values >= 0.
  return uint8_t(double(v * 255.f) + 0.5);
}

}  // namespace smoe
