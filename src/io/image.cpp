// Image files: PNG through libpng (png.h), everything else (EXR, HDR, ...) through smoe's
// OpenImageIO module, loaded with dlopen on first use (oiio_module.h says why); and the sRGB
// transfer functions of IEC 61966-2-1:1999 (section 5.2, equations for the encoding and its
// inverse with the 0.0031308 / 0.04045 break points).
#include "smoe/io/image.h"

#include <dlfcn.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <mutex>

#include "oiio_module.h"
#include "png.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"

#ifndef SMOE_OIIO_MODULE_DIR
#define SMOE_OIIO_MODULE_DIR ""
#endif

namespace smoe {
namespace {
namespace fs = std::filesystem;

// Refuse images whose buffers would not fit comfortably in memory or in int indices
// (a corrupt header must not make us allocate terabytes). The module applies the same limit.
constexpr int64_t kMaxPixels = int64_t(1) << 28;
constexpr const char* kOiioModuleName = "libsmoe_oiio.so";

void CheckReadable(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error("cannot read image '{}': no such file", path);
  if (fs::is_directory(path, ec)) throw Error("cannot read image '{}': is a folder", path);
  RequireRegularFile(path);  // a FIFO or /dev/zero would block or never end
}

// The module next to the running executable (smoe, the tests and benchmarks are all built in
// one folder), else in the build folder it was configured for. Loaded once; a missing module is
// reported with the file that needed it, every time.
const OiioModule& Oiio(const std::string& forFile) {
  static std::once_flag once;
  static const OiioModule* module = nullptr;
  static std::string tried;
  std::call_once(once, [] {
    std::vector<std::string> dirs;
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (!ec) dirs.push_back(exe.parent_path().string());
    if (*SMOE_OIIO_MODULE_DIR) dirs.push_back(SMOE_OIIO_MODULE_DIR);
    for (const std::string& d : dirs) {
      const std::string path = (fs::path(d) / kOiioModuleName).string();
      if (!fs::exists(path, ec)) {
        tried += (tried.empty() ? "" : ", ") + path + " (missing)";
        continue;
      }
      void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
      if (!handle) {
        const char* why = dlerror();
        tried += (tried.empty() ? "" : ", ") + path + " (" + (why ? why : "cannot load") + ")";
        continue;
      }
      using Entry = const OiioModule* (*)();
      auto entry = reinterpret_cast<Entry>(dlsym(handle, "smoe_oiio_module"));
      const OiioModule* m = entry ? entry() : nullptr;
      if (!m || m->version != kOiioModuleVersion) {
        tried += (tried.empty() ? "" : ", ") + path + " (from another build of smoe)";
        continue;
      }
      module = m;
      return;
    }
  });
  if (!module)
    throw Error("cannot read or write image '{}': smoe's OpenImageIO module is not usable: {}; rebuild smoe", forFile,
                tried.empty() ? std::string("no folder to look in") : tried);
  return *module;
}

void Check(const std::string& error) {
  if (!error.empty()) throw Error("{}", error);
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

void CheckSize(const std::string& path, int width, int height, int channels, size_t got) {
  if (width <= 0 || height <= 0 || channels <= 0)
    throw Error("cannot write image '{}': invalid size {}x{} with {} channels", path, width, height, channels);
  if (got != size_t(width) * size_t(height) * size_t(channels))
    throw Error("cannot write image '{}': {} values given for {}x{}x{}", path, got, width, height, channels);
}

void WritePngFile(const std::string& path, int width, int height, int channels, int bits, const void* data) {
  if (channels < 1 || channels > 4)
    throw Error("cannot write image '{}': PNG needs 1 to 4 channels, got {}", path, channels);
  WriteAtomically(path, [&](const std::string& tmp) {
    try {
      WritePng(tmp, width, height, channels, bits, data);
    } catch (const Error& e) {
      // Name the file the caller asked for, not the temporary one.
      std::string m = e.what();
      const size_t at = m.find(tmp);
      if (at != std::string::npos) m.replace(at, tmp.size(), path);
      throw Error("{}", m);
    }
  });
}

}  // namespace

ImageInfo ReadImageInfo(const std::string& path) {
  CheckReadable(path);
  ImageInfo info;
  if (IsPngFile(path)) {
    const PngPixels h = ReadPngHeader(path);
    info.width = h.width;
    info.height = h.height;
    info.channels = h.channels;
    info.channelNames = DefaultChannelNames(h.channels);
    info.bitsPerChannel = h.bits;
    info.isFloat = false;
    return info;
  }
  Check(Oiio(path).readInfo(path, info));
  return info;
}

const std::array<float, 256>& ByteToFloat() {
  static const std::array<float, 256> table = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) t[size_t(i)] = float(i) / 255.f;
    return t;
  }();
  return table;
}

bool ReadPngRgb8(const std::string& path, int& width, int& height, UninitVector<uint8_t>& rgb) {
  CheckReadable(path);
  if (!IsPngFile(path)) return false;
  const PngPixels header = ReadPngHeader(path);
  if (header.bits != 8 || header.channels != 3) return false;
  PngPixels png = ReadPng(path, kMaxPixels);
  width = png.width;
  height = png.height;
  rgb = std::move(png.data8);
  return true;
}

ImageF ReadImage(const std::string& path) {
  CheckReadable(path);
  ImageF img;
  if (IsPngFile(path)) {
    PngPixels png = ReadPng(path, kMaxPixels);
    img.width = png.width;
    img.height = png.height;
    img.channels = png.channels;
    img.channelNames = DefaultChannelNames(png.channels);
    // Integer samples become floats normalised by the type's maximum (x / 255, x / 65535).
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
  Check(Oiio(path).read(path, img));
  return img;
}

std::vector<uint16_t> ReadImageU16(const std::string& path, int& width, int& height) {
  CheckReadable(path);
  if (IsPngFile(path)) {
    PngPixels png = ReadPng(path, kMaxPixels);
    // 8-bit values are never rescaled to 16 bits: that would corrupt IDs and depth.
    if (png.bits != 16)
      throw Error("cannot read image '{}': expected 16-bit integer pixels, got uint{}", path, png.bits);
    width = png.width;
    height = png.height;
    if (png.channels == 1) return std::move(png.data16);
    std::vector<uint16_t> first(size_t(width) * height);
    for (size_t p = 0; p < first.size(); ++p) first[p] = png.data16[p * size_t(png.channels)];
    return first;
  }
  std::vector<uint16_t> out;
  Check(Oiio(path).readU16(path, out, width, height));
  return out;
}

ImageF ReadImageChannels(const std::string& path, const std::vector<std::string>& names) {
  CheckReadable(path);
  ImageF img;
  Check(Oiio(path).readChannels(path, names, img));
  return img;
}

void WritePng8(const std::string& path, int width, int height, int channels, const std::vector<uint8_t>& data) {
  CheckSize(path, width, height, channels, data.size());
  WritePngFile(path, width, height, channels, 8, data.data());
}

void WritePng16(const std::string& path, int width, int height, int channels, const std::vector<uint16_t>& data) {
  CheckSize(path, width, height, channels, data.size());
  WritePngFile(path, width, height, channels, 16, data.data());
}

void WriteExr(const std::string& path, int width, int height, const std::vector<std::string>& channelNames,
              const std::vector<float>& data) {
  const int channels = int(channelNames.size());
  CheckSize(path, width, height, channels, data.size());
  const OiioModule& oiio = Oiio(path);
  WriteAtomically(path, [&](const std::string& tmp) {
    const std::string error = oiio.writeExr(tmp, width, height, channelNames, data);
    if (!error.empty()) throw Error("cannot write image '{}': {}", path, error);
  });
}

int64_t JpegRoundTrip(int width, int height, std::vector<float>& rgb, int quality) {
  if (quality < 1 || quality > 100) throw Error("JPEG quality {} must be in [1, 100]", quality);
  CheckSize("JPEG round trip", width, height, 3, rgb.size());
  std::vector<uint8_t> bytes(rgb.size());
  for (size_t i = 0; i < rgb.size(); ++i) bytes[i] = ToByte(rgb[i]);
  // Through a file of its own (the libjpeg writer of OpenImageIO 2.4 writes to files): a unique
  // name in the temporary folder, removed however this ends.
  static std::atomic<uint64_t> counter{0};
  const fs::path tmp = fs::temp_directory_path() / fmt::format("smoe-jpeg-{}-{}.jpg", getpid(), counter++);
  struct Remove {
    fs::path p;
    ~Remove() {
      std::error_code ec;
      fs::remove(p, ec);
    }
  } remove{tmp};
  const OiioModule& oiio = Oiio(tmp.string());
  const std::string error = oiio.writeJpeg(tmp.string(), width, height, bytes, quality);
  if (!error.empty()) throw Error("cannot JPEG-code an image ({}x{}, quality {}): {}", width, height, quality, error);
  std::error_code ec;
  const int64_t size = int64_t(fs::file_size(tmp, ec));
  if (ec) throw Error("{}: {}", tmp.string(), ec.message());
  const ImageF back = ReadImage(tmp.string());
  if (back.width != width || back.height != height || back.channels < 3)
    throw Error("{}: the decoded JPEG is {}x{} with {} channels, not {}x{} RGB", tmp.string(), back.width, back.height,
                back.channels, width, height);
  for (size_t p = 0; p < size_t(width) * size_t(height); ++p)
    for (size_t c = 0; c < 3; ++c) rgb[3 * p + c] = back.pixels[p * size_t(back.channels) + c];
  return size;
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
