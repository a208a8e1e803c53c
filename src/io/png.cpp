// PNG files through libpng 1.6's progressive-free "low level" read API (libpng manual, section
// III: png_read_info, transformations, png_read_update_info, png_read_image, png_read_end).
// The simplified API (png_image_*) is not used because it converts to sRGB or linear and
// premultiplies for 16-bit output; smoe wants the stored values. Writing uses png_write_info,
// png_write_image and png_write_end with libpng's default compression.
//
// The common layout (8- or 16-bit grey, grey + alpha, RGB or RGBA, not interlaced, no palette
// or colour key) is read without libpng when the file is well formed: zlib's inflate was ~75 %
// of libpng's decode time, and libdeflate inflates the same data 3.3x faster (169 views of
// 512x512: 0.36-0.43 s against 0.11-0.13 s). Only the container and the row filters are
// handled here (PNG specification, ISO/IEC 15948:2003 / W3C 2nd ed.: sec. 5 chunk layout and
// CRC-32, sec. 9 filter types 0-4 and the Paeth predictor, sec. 11.2.2 IHDR); anything else --
// other layouts, a CRC mismatch on a critical chunk, a truncated file, a bad stream or filter --
// goes to libpng, which decodes it or says what is wrong, so errors read as they always did.
//
// libpng reports errors by longjmp to the jump buffer set with setjmp. A longjmp must not skip
// C++ destructors, so each setjmp lives in a small function whose frame holds only plain data,
// and the C++ objects (file bytes, pixel buffer, row pointers) are owned by the caller.
#include "png.h"

#include <libdeflate.h>
#include <png.h>

#include <algorithm>
#include <cerrno>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>

#include "smoe/core/buffer.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"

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
  RequireRegularFile(path);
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

struct LibpngRead {
  png_structp png = nullptr;
  png_infop info = nullptr;
  LibpngRead() = default;
  LibpngRead(const LibpngRead&) = delete;
  LibpngRead& operator=(const LibpngRead&) = delete;
  ~LibpngRead() { png_destroy_read_struct(&png, info ? &info : nullptr, nullptr); }
};

// A read in progress: the file's bytes, libpng's structures reading them, and the header.
struct PngDecoder {
  std::vector<uint8_t> bytes;
  Source src;
  LibpngRead reader;
  Header header;
};

uint32_t Be32(const uint8_t* p) {
  return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | uint32_t(p[3]);
}

// Reads the file (or its first maxBytes) and its chunks up to the image data, or throws naming
// the file.
void Start(const std::string& path, PngDecoder& d, std::vector<uint8_t>&& bytes) {
  d.bytes = std::move(bytes);
  if (d.bytes.size() < 8 || png_sig_cmp(d.bytes.data(), 0, 8) != 0)
    throw Error("cannot read image '{}': not a PNG file", path);
  d.src.bytes = d.bytes.data();
  d.src.size = d.bytes.size();
  d.reader.png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &d.src, OnError, OnWarning);
  if (!d.reader.png) throw Error("cannot read image '{}': libpng could not start", path);
  d.reader.info = png_create_info_struct(d.reader.png);
  if (!d.reader.info) throw Error("cannot read image '{}': libpng could not start", path);
  png_set_read_fn(d.reader.png, &d.src, ReadBytes);
  // libpng 1.6.39 allocates (and clears) a text chunk's declared length before reading it: a
  // 665-byte file whose tEXt declares 1.9 GB took 1.9 GB and 18 s to reject (found by
  // tests/fuzz/png_fuzz.cpp). Every chunk up to the image data must fit in the bytes there are;
  // ReadPngHeader then reads the whole file when only its prefix was too short.
  for (size_t pos = 8; pos + 8 <= d.bytes.size();) {
    const uint32_t length = Be32(d.bytes.data() + pos);
    const std::string type(reinterpret_cast<const char*>(d.bytes.data()) + pos + 4, 4);
    if (type == "IDAT" || type == "IEND") break;
    if (length > 0x7fffffffu || pos + 12 + uint64_t(length) > d.bytes.size())
      throw Error("cannot read image '{}': file is truncated (chunk at byte {} declares {} bytes)", path, pos, length);
    pos += 12 + size_t(length);
  }
  if (!ReadHeader(d.reader.png, d.reader.info, &d.header)) throw Error("cannot read image '{}': {}", path, d.src.error);
}


// libpng's default limits on a side (png_set_user_limits): past them libpng refuses the file.
constexpr uint32_t kLibpngMaxSide = 1000000;

struct Inflater {
  libdeflate_decompressor* d = libdeflate_alloc_decompressor();
  Inflater() = default;
  Inflater(const Inflater&) = delete;
  Inflater& operator=(const Inflater&) = delete;
  ~Inflater() { libdeflate_free_decompressor(d); }
};

// The Paeth predictor (PNG sec. 9.4): of left a, above b and upper-left c, the one closest to
// a + b - c, ties in the order a, b, c. Written with & and two selects so that it compiles to
// conditional moves: which neighbour wins is data, not a predictable branch.
inline int Paeth(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  const int bc = pb <= pc ? b : c;
  return (int(pa <= pb) & int(pa <= pc)) ? a : bc;
}

// Reverses one row's filter (PNG sec. 9.2): x = filtered + predictor, bytes modulo 256, with
// `prior` the previous unfiltered row (zeros for the first) and B bytes per whole pixel (a
// template, so that the left and upper-left pixels stay in registers).
template <size_t B>
bool UnfilterRow(int type, const uint8_t* in, const uint8_t* prior, size_t n, uint8_t* x) {
  // Left and upper-left bytes of the current pixel, as ints in registers (the k loops unrolled):
  // each byte of Sub, Average and Paeth depends on the one B bytes before it, and a byte array
  // the stores to x may alias kept that chain in memory. bench/image_bench, a 512x512 RGB image
  // of mostly Average rows: 2.69 -> 2.44 ms (libdeflate's inflate is most of the rest).
  unsigned a[B] = {}, c[B] = {};
  switch (type) {
    case 0:
      std::memcpy(x, in, n);
      return true;
    case 1:
      for (size_t i = 0; i < n; i += B) {
#pragma GCC unroll 8
        for (size_t k = 0; k < B; ++k) a[k] = (in[i + k] + a[k]) & 0xFFu;
#pragma GCC unroll 8
        for (size_t k = 0; k < B; ++k) x[i + k] = uint8_t(a[k]);
      }
      return true;
    case 2:
      for (size_t i = 0; i < n; ++i) x[i] = uint8_t(in[i] + prior[i]);
      return true;
    case 3:
      for (size_t i = 0; i < n; i += B) {
#pragma GCC unroll 8
        for (size_t k = 0; k < B; ++k) a[k] = (in[i + k] + ((a[k] + prior[i + k]) >> 1)) & 0xFFu;
#pragma GCC unroll 8
        for (size_t k = 0; k < B; ++k) x[i + k] = uint8_t(a[k]);
      }
      return true;
    case 4:
      for (size_t i = 0; i < n; i += B) {
#pragma GCC unroll 8
        for (size_t k = 0; k < B; ++k) {
          const unsigned b = prior[i + k];
          a[k] = (in[i + k] + unsigned(Paeth(int(a[k]), int(b), int(c[k])))) & 0xFFu;
          c[k] = b;
        }
#pragma GCC unroll 8
        for (size_t k = 0; k < B; ++k) x[i + k] = uint8_t(a[k]);
      }
      return true;
    default:
      return false;
  }
}

// The bytes per pixel of the layouts the fast path takes: 1, 2, 3, 4 (8-bit), 2, 4, 6, 8 (16-bit).
bool Unfilter(int type, const uint8_t* in, const uint8_t* prior, size_t n, size_t bpp, uint8_t* x) {
  switch (bpp) {
    case 1: return UnfilterRow<1>(type, in, prior, n, x);
    case 2: return UnfilterRow<2>(type, in, prior, n, x);
    case 3: return UnfilterRow<3>(type, in, prior, n, x);
    case 4: return UnfilterRow<4>(type, in, prior, n, x);
    case 6: return UnfilterRow<6>(type, in, prior, n, x);
    case 8: return UnfilterRow<8>(type, in, prior, n, x);
    default: return false;
  }
}

// The fast path: decodes `bytes` into *out when the file is a well-formed PNG of a layout it
// handles (see the top of this file); false sends the file to libpng.
bool ReadPngFast(const std::vector<uint8_t>& bytes, int64_t maxPixels, PngPixels* out) {
  const size_t n = bytes.size();
  if (n < 8 || png_sig_cmp(bytes.data(), 0, 8) != 0) return false;
  struct Span {
    const uint8_t* data;
    size_t size;
  };
  std::vector<Span> idat;
  uint32_t w = 0, h = 0;
  int depth = 0, colour = -1;
  bool header = false, idatEnded = false;
  for (size_t p = 8;;) {
    if (n - p < 12) return false;  // truncated
    const uint32_t len = Be32(&bytes[p]);
    if (len > 0x7fffffffu || n - p - 12 < len) return false;
    const uint8_t* type = &bytes[p + 4];
    const uint8_t* data = type + 4;
    auto is = [&](const char* t) { return std::memcmp(type, t, 4) == 0; };
    const bool critical = (type[0] & 0x20) == 0;  // upper-case first letter (sec. 5.4)
    // libpng checks critical chunks' CRCs and drops ancillary chunks that fail theirs.
    if (critical && libdeflate_crc32(0, type, size_t(len) + 4) != Be32(data + len)) return false;
    if (!header) {
      if (!is("IHDR") || len != 13) return false;
      w = Be32(data);
      h = Be32(data + 4);
      depth = data[8];
      colour = data[9];
      if (data[10] != 0 || data[11] != 0 || data[12] != 0) return false;  // compression, filter, interlace
      header = true;
    } else if (is("IDAT")) {
      if (idatEnded) return false;
      idat.push_back({data, len});
    } else {
      if (!idat.empty()) idatEnded = true;
      if (is("IEND")) break;
      if (critical || is("tRNS")) return false;  // PLTE, unknown critical chunks, colour keys
    }
    p += 12 + size_t(len);
  }
  const int channels = colour == 0 ? 1 : colour == 4 ? 2 : colour == 2 ? 3 : colour == 6 ? 4 : 0;
  if (idat.empty() || channels == 0 || (depth != 8 && depth != 16) || w == 0 || h == 0 || w > kLibpngMaxSide ||
      h > kLibpngMaxSide || int64_t(w) * int64_t(h) > maxPixels)
    return false;

  const size_t bpp = size_t(channels) * size_t(depth / 8), rowBytes = size_t(w) * bpp;
  const size_t rawBytes = size_t(h) * (rowBytes + 1);  // a filter byte before every row
  std::vector<uint8_t> joined;
  const uint8_t* z = idat[0].data;
  size_t zBytes = idat[0].size;
  if (idat.size() > 1) {
    for (const Span& c : idat) joined.insert(joined.end(), c.data, c.data + c.size);
    z = joined.data();
    zBytes = joined.size();
  }
  // One per call (a few microseconds), not per thread: a thread_local one was freed by TBB's
  // workers as the process exited, which made LeakSanitizer's exit-time tracer crash in about a
  // quarter of the sanitizer runs of a command that reads PNGs on worker threads.
  const Inflater inflater;
  if (!inflater.d) return false;
  UninitVector<uint8_t> raw(rawBytes);  // written in full by the inflate (checked below)
  size_t got = 0;
  if (libdeflate_zlib_decompress(inflater.d, z, zBytes, raw.data(), rawBytes, &got) != LIBDEFLATE_SUCCESS ||
      got != rawBytes)
    return false;

  PngPixels img;
  img.width = int(w);
  img.height = int(h);
  img.channels = channels;
  img.bits = depth;
  uint8_t* base;
  if (depth == 8) {
    img.data8.resize(size_t(w) * h * size_t(channels));
    base = img.data8.data();
  } else {
    img.data16.resize(size_t(w) * h * size_t(channels));
    base = reinterpret_cast<uint8_t*>(img.data16.data());
  }
  const std::vector<uint8_t> zeros(rowBytes, 0);
  for (uint32_t y = 0; y < h; ++y) {
    const uint8_t* in = raw.data() + size_t(y) * (rowBytes + 1);
    uint8_t* row = base + size_t(y) * rowBytes;
    if (!Unfilter(in[0], in + 1, y == 0 ? zeros.data() : row - rowBytes, rowBytes, bpp, row)) return false;
  }
  // Rows are filtered in PNG's big-endian byte order; swap once they all are unfiltered.
  const uint16_t one = 1;
  if (depth == 16 && *reinterpret_cast<const uint8_t*>(&one) == 1)
    for (uint16_t& v : img.data16) v = uint16_t((v >> 8) | (v << 8));
  *out = std::move(img);
  return true;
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
      Start(path, d, FileBytes(path, kPrefix));
      return header(d);
    } catch (const Error&) {
      if (d.bytes.size() < kPrefix) throw;  // that was the whole file
    }
  }
  PngDecoder whole;
  Start(path, whole, FileBytes(path));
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

namespace {
void AppendToString(png_structp png, png_bytep data, png_size_t n) {
  static_cast<std::string*>(png_get_io_ptr(png))->append(reinterpret_cast<const char*>(data), n);
}
void FlushNothing(png_structp) {}
}  // namespace

std::string EncodePng8(int width, int height, int channels, const uint8_t* data, int compression) {
  if (width <= 0 || height <= 0 || channels < 1 || channels > 4)
    throw Error("cannot encode a PNG of {}x{} with {} channels", width, height, channels);
  Source err;  // only its error buffer is used
  PngWriter w;
  w.png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &err, OnError, OnWarning);
  if (!w.png) throw Error("cannot encode a PNG: libpng could not start");
  w.info = png_create_info_struct(w.png);
  if (!w.info) throw Error("cannot encode a PNG: libpng could not start");
  std::string out;
  png_set_write_fn(w.png, &out, AppendToString, FlushNothing);
  png_set_compression_level(w.png, std::clamp(compression, 0, 9));
  static const int kColourType[5] = {0, PNG_COLOR_TYPE_GRAY, PNG_COLOR_TYPE_GRAY_ALPHA, PNG_COLOR_TYPE_RGB,
                                     PNG_COLOR_TYPE_RGB_ALPHA};
  const size_t rowBytes = size_t(width) * size_t(channels);
  std::vector<png_bytep> rows(static_cast<size_t>(height));
  auto* base = const_cast<png_bytep>(data);  // libpng does not write through row pointers when writing
  for (int y = 0; y < height; ++y) rows[size_t(y)] = base + size_t(y) * rowBytes;
  if (!WriteRows(w.png, w.info, png_uint_32(width), png_uint_32(height), 8, kColourType[channels], rows.data()))
    throw Error("cannot encode a PNG: {}", err.error);
  return out;
}

PngPixels ReadPng(const std::string& path, int64_t maxPixels, PngReader how) {
  std::vector<uint8_t> bytes = FileBytes(path);
  if (how != PngReader::Libpng) {
    PngPixels fast;
    if (ReadPngFast(bytes, maxPixels, &fast)) return fast;
    if (how == PngReader::Fast) throw Error("cannot read image '{}' without libpng", path);
  }
  PngDecoder d;
  Start(path, d, std::move(bytes));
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
