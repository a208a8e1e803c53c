#pragma once
// PNG decoding (libdeflate for the common layouts, libpng for the rest) and encoding (libpng), private to the io stage: image.cpp reads PNG files here because
// OpenImageIO's PNG reader took 4.7-5.5 ms per 512x512 RGB image against 2.7-3.1 ms for libpng
// itself (preprocessing decodes every training view; BENCHMARKS.md). src/io/png.cpp is the only
// file that includes libpng.
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/core/buffer.h"

namespace smoe {

/// A decoded PNG as stored: palette expanded to RGB, tRNS to an alpha channel, 1/2/4-bit grey
/// scaled to 8 bits; no gamma or alpha conversion (alpha stays straight, as PNG stores it).
struct PngPixels {
  int width = 0, height = 0;
  int channels = 0;  ///< 1 grey, 2 grey + alpha, 3 RGB, 4 RGBA.
  int bits = 8;      ///< 8 or 16.
  UninitVector<uint8_t> data8;         ///< bits == 8: width * height * channels, rows top to bottom.
  std::vector<uint16_t> data16;  ///< bits == 16: same layout, native byte order.
};

/// True when the file begins with the 8-byte PNG signature (false when it cannot be opened).
bool IsPngFile(const std::string& path);
/// Auto: well-formed 8/16-bit grey, grey + alpha, RGB and RGBA files without interlacing or a
/// colour key are decoded with libdeflate, the rest with libpng. Libpng: always libpng. Fast:
/// only the libdeflate decoder, throwing when it would hand the file to libpng (tests compare
/// the two and check which files the fast decoder takes).
enum class PngReader { Auto, Libpng, Fast };
/// Decodes the whole file; throws smoe::Error naming the file (and libpng's reason) when it is
/// missing, truncated, corrupt (a critical chunk's CRC) or larger than maxPixels.
PngPixels ReadPng(const std::string& path, int64_t maxPixels, PngReader how = PngReader::Auto);
/// The header only: size, channels and bits after the expansions ReadPng applies (data empty).
PngPixels ReadPngHeader(const std::string& path);
/// Writes 8- or 16-bit (native byte order) samples, 1 to 4 channels, to `path` (not atomic:
/// callers write a temporary file and rename it). Alpha is stored straight, as PNG defines it.
/// Throws smoe::Error naming the file.
void WritePng(const std::string& path, int width, int height, int channels, int bits, const void* data);
/// 8-bit samples, 1 to 4 channels, encoded in memory (zlib level `compression`, 0-9).
std::string EncodePng8(int width, int height, int channels, const uint8_t* data, int compression);

}  // namespace smoe
