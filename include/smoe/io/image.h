#pragma once
/// Image files: PNG through libpng (src/io/png.cpp), other formats (EXR, HDR, ...) through
/// OpenImageIO in a module loaded on first use (src/io/oiio_module.h, src/io/oiio/).
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/core/buffer.h"

namespace smoe {

/// Interleaved float image, rows top to bottom.
struct ImageF {
  int width = 0, height = 0, channels = 0;
  std::vector<float> pixels;  ///< width * height * channels.
  std::vector<std::string> channelNames;
  float& at(int x, int y, int c) { return pixels[(size_t(y) * width + x) * channels + c]; }
  float at(int x, int y, int c) const { return pixels[(size_t(y) * width + x) * channels + c]; }
};

/// Information read from a file's header.
struct ImageInfo {
  int width = 0, height = 0, channels = 0;
  std::vector<std::string> channelNames;
  int bitsPerChannel = 8;  ///< 8, 16 (uint16 or half), 32.
  bool isFloat = false;    ///< half/float pixels (EXR), else integer formats.
};

/// Header only; throws smoe::Error naming the file when it is missing or unreadable.
ImageInfo ReadImageInfo(const std::string& path);
/// Reads all channels. Integer formats are normalised to [0, 1] (8-bit / 255, 16-bit / 65535);
/// float formats are returned as stored, and so is alpha (PNG: straight, EXR: premultiplied).
/// Throws smoe::Error naming the file.
ImageF ReadImage(const std::string& path);
/// An 8-bit RGB PNG file's samples as stored (width * height * 3 bytes, rows top to bottom), for
/// callers that would turn ReadImage's x / 255 straight back into integers (preprocessing
/// quantises every colour): false, with only the header read, when the file is anything else
/// (read it with ReadImage then). Throws smoe::Error naming the file when it cannot be read.
bool ReadPngRgb8(const std::string& path, int& width, int& height, UninitVector<uint8_t>& rgb);
/// x / 255 for x = 0..255: the floats ReadImage returns for 8-bit samples.
const std::array<float, 256>& ByteToFloat();
/// Reads a 16-bit integer image's first channel as raw values (object IDs, PNG depth); throws
/// naming the file for any other pixel type (it never rescales 8-bit values).
std::vector<uint16_t> ReadImageU16(const std::string& path, int& width, int& height);
/// Reads named channels of an image (e.g. {"R","G","B"} or {"Z"} of an EXR; a unique layered
/// name such as "ViewLayer.Depth.Z" also matches "Z"); throws naming the file and the channel.
ImageF ReadImageChannels(const std::string& path, const std::vector<std::string>& names);

/// Writes 8-bit data (channels 1..4) as PNG, atomically.
void WritePng8(const std::string& path, int width, int height, int channels, const std::vector<uint8_t>& data);
/// Writes 16-bit data as PNG, atomically.
void WritePng16(const std::string& path, int width, int height, int channels, const std::vector<uint16_t>& data);
/// Writes float32 channels as EXR (channel names given, e.g. {"Z"} or {"R","G","B"}), atomically.
void WriteExr(const std::string& path, int width, int height, const std::vector<std::string>& channelNames,
              const std::vector<float>& data);

/// Codes an image as a JPEG file would hold it: 8-bit RGB (rgb: display sRGB floats, w x h x 3)
/// encoded at `quality` (1-100, OpenImageIO's libjpeg writer, 4:2:0) and decoded again into rgb.
/// Returns the JPEG's bytes (what a data set of such files would store). Throws smoe::Error on a
/// bad quality or an encoder failure.
int64_t JpegRoundTrip(int width, int height, std::vector<float>& rgb, int quality);

/// sRGB transfer function (IEC 61966-2-1) and its inverse, on [0, 1].
float LinearToSrgb(float linear);
float SrgbToLinear(float srgb);
/// Display sRGB float in [0,1] (clamped) to 8 bits, rounded to nearest.
uint8_t ToByte(float v);

}  // namespace smoe
