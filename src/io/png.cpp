// PNG files through libpng 1.6's progressive-free "low level" read API (libpng manual, section
// III: png_read_info, transformations, png_read_update_info, png_read_image, png_read_end).
// The simplified API (png_image_*) is not used because it converts to sRGB or linear and
// premultiplies for 16-bit output; smoe wants the stored values. Writing uses png_write_info,
// png_write_image and png_write_end with libpng's default compression.
//
// libpng reports errors by longjmp to the jump buffer set with setjmp. A longjmp must not skip
// C++ destructors, so each setjmp lives in a small function whose frame holds only plain data,
// and the C++ objects (file bytes, pixel buffer, row pointers) are owned by the caller.
#include "png.h"

#include <png.h>

#include <cerrno>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "smoe/core/error.h"

namespace smoe {
namespace {

struct Source {
  const uint8_t* bytes = nullptr;
  size_t size = 0, pos = 0;
  char error[256] = {0};
};

void ReadBytes(png_structp png, png_bytep out, size_t n) {
  auto* s = static_cast<Source*>(png_get_io_ptr(png));
  if (s->size - s->pos < n) png_error(png, "file is truncated");
  std::memcpy(out, s->bytes + s->pos, n);
  s->pos += n;
}

void OnError(png_structp png, png_const_charp message) {
  auto* s = static_cast<Source*>(png_get_error_ptr(png));
  std::snprintf(s->error, sizeof(s->error), "%s", message ? message : "corrupt PNG");
  png_longjmp(png, 1);
}

void OnWarning(png_structp, png_const_charp) {}  // ancillary-chunk problems do not stop a read

struct Header {
  png_uint_32 width = 0, height = 0;
  int channels = 0, bits = 0;
  size_t rowBytes = 0;
};

// Reads the chunks before the image data and sets the transformations; false on a libpng error.
bool ReadHeader(png_structp png, png_infop info, Header* h) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_read_info(png, info);
  const int colour = png_get_color_type(png, info);
  const int depth = png_get_bit_depth(png, info);
  if (colour == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (colour == PNG_COLOR_TYPE_GRAY && depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png);
  // PNG stores 16-bit samples big-endian; smoe's buffers are native (little-endian on x86-64).
  const uint16_t one = 1;
  if (depth == 16 && *reinterpret_cast<const uint8_t*>(&one) == 1) png_set_swap(png);
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  h->width = png_get_image_width(png, info);
  h->height = png_get_image_height(png, info);
  h->channels = png_get_channels(png, info);
  h->bits = png_get_bit_depth(png, info);
  h->rowBytes = png_get_rowbytes(png, info);
  return true;
}

bool ReadRows(png_structp png, png_infop info, png_bytepp rows) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_read_image(png, rows);
  png_read_end(png, info);
  return true;
}

// The file's bytes, or only its first maxBytes (the whole file when it is shorter).
std::vector<uint8_t> FileBytes(const std::string& path, size_t maxBytes = SIZE_MAX) {
  std::ifstream f(path, std::ios::binary | std::ios::ate);
  if (!f) throw Error("cannot read image '{}': cannot open the file", path);
  const std::streamoff n = f.tellg();
  if (n < 0) throw Error("cannot read image '{}': cannot read the file", path);
  std::vector<uint8_t> bytes(std::min(static_cast<size_t>(n), maxBytes));
  f.seekg(0);
  if (!bytes.empty() && !f.read(reinterpret_cast<char*>(bytes.data()), std::streamsize(bytes.size())))
    throw Error("cannot read image '{}': cannot read the file", path);
  return bytes;
}

struct PngReader {
  png_structp png = nullptr;
  png_infop info = nullptr;
  PngReader() = default;
  PngReader(const PngReader&) = delete;
  PngReader& operator=(const PngReader&) = delete;
  ~PngReader() { png_destroy_read_struct(&png, info ? &info : nullptr, nullptr); }
};

// A read in progress: the file's bytes, libpng's structures reading them, and the header.
struct PngDecoder {
  std::vector<uint8_t> bytes;
  Source src;
  PngReader reader;
  Header header;
};

// Reads the file (or its first maxBytes) and its chunks up to the image data, or throws naming
// the file.
void Start(const std::string& path, PngDecoder& d, size_t maxBytes = SIZE_MAX) {
  d.bytes = FileBytes(path, maxBytes);
  if (d.bytes.size() < 8 || png_sig_cmp(d.bytes.data(), 0, 8) != 0)
    throw Error("cannot read image '{}': not a PNG file", path);
  d.src.bytes = d.bytes.data();
  d.src.size = d.bytes.size();
  d.reader.png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &d.src, OnError, OnWarning);
  if (!d.reader.png) throw Error("cannot read image '{}': libpng could not start", path);
  d.reader.info = png_create_info_struct(d.reader.png);
  if (!d.reader.info) throw Error("cannot read image '{}': libpng could not start", path);
  png_set_read_fn(d.reader.png, &d.src, ReadBytes);
  if (!ReadHeader(d.reader.png, d.reader.info, &d.header)) throw Error("cannot read image '{}': {}", path, d.src.error);
}

struct PngWriter {
  png_structp png = nullptr;
  png_infop info = nullptr;
  FILE* file = nullptr;
  PngWriter() = default;
  PngWriter(const PngWriter&) = delete;
  PngWriter& operator=(const PngWriter&) = delete;
  ~PngWriter() {
    png_destroy_write_struct(&png, info ? &info : nullptr);
    if (file) std::fclose(file);
  }
};

bool WriteRows(png_structp png, png_infop info, png_uint_32 w, png_uint_32 h, int bits, int colourType,
               png_bytepp rows) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_set_IHDR(png, info, w, h, bits, colourType, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  const uint16_t one = 1;
  if (bits == 16 && *reinterpret_cast<const uint8_t*>(&one) == 1) png_set_swap(png);
  png_write_image(png, rows);
  png_write_end(png, nullptr);
  return true;
}

}  // namespace

bool IsPngFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  uint8_t sig[8];
  return f.read(reinterpret_cast<char*>(sig), 8) && png_sig_cmp(sig, 0, 8) == 0;
}

PngPixels ReadPngHeader(const std::string& path) {
  auto header = [](const PngDecoder& d) {
    PngPixels out;
    out.width = int(d.header.width);
    out.height = int(d.header.height);
    out.channels = d.header.channels;
    out.bits = d.header.bits;
    return out;
  };
  // The chunks before the image data are usually a few hundred bytes: read a prefix, and the
  // whole file only when the prefix ends before the first image data chunk.
  constexpr size_t kPrefix = 64 << 10;
  {
    PngDecoder d;
    try {
      Start(path, d, kPrefix);
      return header(d);
    } catch (const Error&) {
      if (d.bytes.size() < kPrefix) throw;  // that was the whole file
    }
  }
  PngDecoder whole;
  Start(path, whole);
  return header(whole);
}

void WritePng(const std::string& path, int width, int height, int channels, int bits, const void* data) {
  if (width <= 0 || height <= 0 || channels < 1 || channels > 4 || (bits != 8 && bits != 16))
    throw Error("cannot write image '{}': PNG needs 1 to 4 channels of 8 or 16 bits, got {}x{}x{} of {} bits", path,
                width, height, channels, bits);
  Source err;  // only its error buffer is used
  PngWriter w;
  w.png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &err, OnError, OnWarning);
  if (!w.png) throw Error("cannot write image '{}': libpng could not start", path);
  w.info = png_create_info_struct(w.png);
  if (!w.info) throw Error("cannot write image '{}': libpng could not start", path);
  w.file = std::fopen(path.c_str(), "wb");
  if (!w.file) throw Error("cannot write image '{}': {}", path, std::strerror(errno));
  png_init_io(w.png, w.file);
  static const int kColourType[5] = {0, PNG_COLOR_TYPE_GRAY, PNG_COLOR_TYPE_GRAY_ALPHA, PNG_COLOR_TYPE_RGB,
                                     PNG_COLOR_TYPE_RGB_ALPHA};
  const size_t rowBytes = size_t(width) * size_t(channels) * size_t(bits / 8);
  std::vector<png_bytep> rows(static_cast<size_t>(height));
  // libpng's row pointers are not const; it does not write through them when writing.
  auto* base = static_cast<png_bytep>(const_cast<void*>(data));
  for (int y = 0; y < height; ++y) rows[size_t(y)] = base + size_t(y) * rowBytes;
  if (!WriteRows(w.png, w.info, png_uint_32(width), png_uint_32(height), bits, kColourType[channels], rows.data()))
    throw Error("cannot write image '{}': {}", path, err.error);
  const int closed = std::fclose(w.file);
  w.file = nullptr;
  if (closed != 0) throw Error("cannot write image '{}': {} (disk full?)", path, std::strerror(errno));
}

PngPixels ReadPng(const std::string& path, int64_t maxPixels) {
  PngDecoder d;
  Start(path, d);
  const Header& h = d.header;
  if (h.width == 0 || h.height == 0 || h.channels < 1 || h.channels > 4 || (h.bits != 8 && h.bits != 16))
    throw Error("cannot read image '{}': unsupported PNG layout ({}x{}, {} channels of {} bits)", path, h.width,
                h.height, h.channels, h.bits);
  if (int64_t(h.width) * int64_t(h.height) > maxPixels)
    throw Error("cannot read image '{}': too large ({}x{})", path, h.width, h.height);
  PngPixels out;
  out.width = int(h.width);
  out.height = int(h.height);
  out.channels = h.channels;
  out.bits = h.bits;
  const size_t values = size_t(h.width) * h.height * size_t(h.channels);
  uint8_t* base;
  if (h.bits == 8) {
    out.data8.resize(values);
    base = out.data8.data();
  } else {
    out.data16.resize(values);
    base = reinterpret_cast<uint8_t*>(out.data16.data());
  }
  if (h.rowBytes != size_t(h.width) * size_t(h.channels) * size_t(h.bits / 8))
    throw Error("cannot read image '{}': unexpected PNG row size {}", path, h.rowBytes);
  std::vector<png_bytep> rows(h.height);
  for (png_uint_32 y = 0; y < h.height; ++y) rows[y] = base + size_t(y) * h.rowBytes;
  if (!ReadRows(d.reader.png, d.reader.info, rows.data())) throw Error("cannot read image '{}': {}", path, d.src.error);
  return out;
}

}  // namespace smoe
