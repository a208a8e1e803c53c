// JPEG encoding in memory with libjpeg-turbo's TurboJPEG API (the only file that includes it),
// and the PNG counterpart over src/io/png.cpp (encode.h).
#include <turbojpeg.h>

#include <memory>

#include "png.h"
#include "smoe/core/error.h"
#include "smoe/io/encode.h"

namespace smoe {

std::string EncodePngRgb(int width, int height, const uint8_t* rgb, int compression) {
  return EncodePng8(width, height, 3, rgb, compression);
}

std::string EncodeJpegRgb(int width, int height, const uint8_t* rgb, int quality) {
  if (width <= 0 || height <= 0) throw Error("cannot encode a JPEG of {}x{}", width, height);
  if (quality < 1 || quality > 100) throw Error("JPEG quality {} must be in [1, 100]", quality);
  const std::unique_ptr<void, int (*)(tjhandle)> tj(tjInitCompress(), tjDestroy);
  if (!tj) throw Error("cannot encode a JPEG: TurboJPEG could not start");
  unsigned char* buf = nullptr;  // allocated by TurboJPEG, freed below
  unsigned long size = 0;
  const int sampling = quality >= 90 ? TJSAMP_444 : TJSAMP_420;
  const int rc = tjCompress2(tj.get(), rgb, width, 0, height, TJPF_RGB, &buf, &size, sampling, quality, TJFLAG_FASTDCT);
  if (rc != 0) {
    const std::string why = tjGetErrorStr2(tj.get());
    tjFree(buf);
    throw Error("cannot encode a JPEG: {}", why);
  }
  std::string out(reinterpret_cast<const char*>(buf), size);
  tjFree(buf);
  return out;
}

}  // namespace smoe
