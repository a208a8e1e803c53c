#pragma once
/// 8-bit RGB images encoded in memory, for what is sent rather than saved (the viewer's frames):
/// PNG (libpng, src/io/png.cpp) and JPEG (libjpeg-turbo's TurboJPEG API, src/io/jpeg.cpp).
#include <cstdint>
#include <string>

namespace smoe {

/// PNG of width x height x 3 bytes (rows top to bottom); compression 0 (none, fastest) to 9.
std::string EncodePngRgb(int width, int height, const uint8_t* rgb, int compression = 1);
/// Baseline JPEG of width x height x 3 bytes at quality 1-100 (4:2:0 chroma below 90, 4:4:4 from
/// 90 on). Throws smoe::Error on bad sizes or quality.
std::string EncodeJpegRgb(int width, int height, const uint8_t* rgb, int quality = 90);

}  // namespace smoe
