// The PNG readers behind ReadImage / ReadImageU16 (src/io/png.cpp: libdeflate for the common
// layouts, libpng for the rest). The files are written here chunk by chunk (PNG specification,
// ISO/IEC 15948: signature, IHDR, PLTE, tRNS, IDAT with each row's filter type, IEND; CRC-32 and
// zlib from zlib) so that the layouts smoe's own writer never produces (palette, colour-key
// transparency, 2-bit grey, 16-bit grey + alpha) and every filter type are covered, and each is
// compared with the values it was built from, between the two decoders, and with
// OpenImageIO's reader (ReadImageChannels still reads PNGs through OpenImageIO).
#include <gtest/gtest.h>
#include <zlib.h>

#include <algorithm>

#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "io/png.h"
#include "smoe/core/error.h"
#include "smoe/io/image.h"
#include "smoe/core/rng.h"
#include "test_util.h"

namespace smoe {
namespace {
using test::ErrorOf;

using Bytes = std::vector<uint8_t>;

void Put32(Bytes& b, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) b.push_back(uint8_t(v >> s));
}

void Chunk(Bytes& out, const char* type, const Bytes& data) {
  Put32(out, uint32_t(data.size()));
  Bytes td(type, type + 4);
  td.insert(td.end(), data.begin(), data.end());
  out.insert(out.end(), td.begin(), td.end());
  Put32(out, uint32_t(crc32(0, td.data(), uInt(td.size()))));
}

// The forward filters of PNG sec. 9.2 (the reader reverses them): row filtered with `type`
// against the previous unfiltered row (zeros for the first), bpp bytes per pixel.
Bytes Filter(int type, const Bytes& row, const Bytes& prior, size_t bpp) {
  Bytes f(row.size());
  for (size_t i = 0; i < row.size(); ++i) {
    const int a = i >= bpp ? row[i - bpp] : 0, b = prior[i], c = i >= bpp ? prior[i - bpp] : 0;
    int pred = 0;
    if (type == 1) pred = a;
    if (type == 2) pred = b;
    if (type == 3) pred = (a + b) / 2;
    if (type == 4) {
      const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
      pred = pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
    }
    f[i] = uint8_t(row[i] - pred);
  }
  return f;
}

// How MakePng writes the image data: the filter of row y is filters[y % size], and the zlib
// stream is cut into IDAT chunks of at most idatBytes.
struct Encoding {
  std::vector<int> filters{0};
  size_t idatBytes = SIZE_MAX;
  size_t bpp = 1;  // bytes per pixel, for the filters
};

// rows: the packed samples of each row, without the filter byte.
Bytes MakePng(int w, int h, int depth, int colourType, const std::vector<Bytes>& rows,
              const std::vector<std::pair<const char*, Bytes>>& extra = {}, const Encoding& enc = {}) {
  Bytes out = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  Bytes ihdr;
  Put32(ihdr, uint32_t(w));
  Put32(ihdr, uint32_t(h));
  ihdr.insert(ihdr.end(), {uint8_t(depth), uint8_t(colourType), 0, 0, 0});
  Chunk(out, "IHDR", ihdr);
  for (const auto& [type, data] : extra) Chunk(out, type, data);
  Bytes raw;
  for (size_t y = 0; y < rows.size(); ++y) {
    const int type = enc.filters[y % enc.filters.size()];
    raw.push_back(uint8_t(type));
    const Bytes f = Filter(type, rows[y], y == 0 ? Bytes(rows[y].size(), 0) : rows[y - 1], enc.bpp);
    raw.insert(raw.end(), f.begin(), f.end());
  }
  uLongf n = compressBound(uLong(raw.size()));
  Bytes z(n);
  EXPECT_EQ(compress(z.data(), &n, raw.data(), uLong(raw.size())), Z_OK);
  z.resize(n);
  for (size_t at = 0; at < z.size(); at += std::min(enc.idatBytes, z.size() - at))
    Chunk(out, "IDAT", Bytes(z.begin() + long(at), z.begin() + long(at + std::min(enc.idatBytes, z.size() - at))));
  Chunk(out, "IEND", {});
  return out;
}

std::string Save(const std::string& path, const Bytes& b) {
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
  return path;
}

// ReadImage (libpng) against OpenImageIO's reader of the same file, value for value. OIIO's
// float conversion may differ from x / 255 in the last bit; 1e-6 is far below one 16-bit step.
void ExpectSameAsOiio(const std::string& path, const ImageF& img) {
  const ImageF ref = ReadImageChannels(path, img.channelNames);
  ASSERT_EQ(ref.width, img.width);
  ASSERT_EQ(ref.height, img.height);
  ASSERT_EQ(ref.pixels.size(), img.pixels.size());
  for (size_t i = 0; i < img.pixels.size(); ++i) ASSERT_NEAR(img.pixels[i], ref.pixels[i], 1e-6f) << path << " value " << i;
}

constexpr int W = 5, H = 3;

TEST(Png, PaletteWithTransparencyBecomesRgba) {
  const Bytes plte = {255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 20, 30};
  const Bytes trns = {255, 128, 0};  // entry 3 has no alpha entry: opaque
  std::vector<Bytes> rows(H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) rows[size_t(y)].push_back(uint8_t((x + y) % 4));
  const std::string path =
      Save(test::TempDir() + "/palette.png", MakePng(W, H, 8, 3, rows, {{"PLTE", plte}, {"tRNS", trns}}));
  const ImageF img = ReadImage(path);
  ASSERT_EQ(img.channels, 4);
  EXPECT_EQ(img.channelNames, (std::vector<std::string>{"R", "G", "B", "A"}));
  const int alpha[4] = {255, 128, 0, 255};
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const int i = (x + y) % 4;
      for (int c = 0; c < 3; ++c) EXPECT_EQ(img.at(x, y, c), plte[size_t(i * 3 + c)] / 255.f);
      EXPECT_EQ(img.at(x, y, 3), alpha[i] / 255.f) << x << "," << y;
    }
  ExpectSameAsOiio(path, img);
}

TEST(Png, TwoBitGreyIsScaledToFullRange) {
  std::vector<Bytes> rows(H);
  std::vector<int> v(size_t(W * H));
  for (int y = 0; y < H; ++y) {
    int packed = 0, n = 0;
    for (int x = 0; x < W; ++x) {
      v[size_t(y * W + x)] = (2 * x + y) % 4;
      packed = packed << 2 | v[size_t(y * W + x)];
      if (++n == 4 || x == W - 1) {
        rows[size_t(y)].push_back(uint8_t(packed << 2 * (4 - n)));
        packed = n = 0;
      }
    }
  }
  const std::string path = Save(test::TempDir() + "/grey2.png", MakePng(W, H, 2, 0, rows));
  const ImageF img = ReadImage(path);
  ASSERT_EQ(img.channels, 1);
  EXPECT_EQ(img.channelNames, std::vector<std::string>{"Y"});
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) EXPECT_EQ(img.at(x, y, 0), float(v[size_t(y * W + x)] * 85) / 255.f);
  ExpectSameAsOiio(path, img);
}

TEST(Png, SixteenBitGreyAlphaKeepsEveryValue) {
  std::vector<Bytes> rows(H);
  auto grey = [](int x, int y) { return 1000 * x + 7 * y + 256; };
  auto alpha = [](int x, int y) { return 65535 - 300 * x - y; };
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      for (int v : {grey(x, y), alpha(x, y)}) rows[size_t(y)].insert(rows[size_t(y)].end(), {uint8_t(v >> 8), uint8_t(v)});
  const std::string path = Save(test::TempDir() + "/ga16.png", MakePng(W, H, 16, 4, rows));
  const ImageF img = ReadImage(path);
  ASSERT_EQ(img.channels, 2);
  EXPECT_EQ(img.channelNames, (std::vector<std::string>{"Y", "A"}));
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      EXPECT_EQ(img.at(x, y, 0), float(grey(x, y)) / 65535.f);
      EXPECT_EQ(img.at(x, y, 1), float(alpha(x, y)) / 65535.f);
    }
  ExpectSameAsOiio(path, img);
  // The raw 16-bit reader returns the first channel exactly (object IDs and depth).
  int w = 0, h = 0;
  const std::vector<uint16_t> raw = ReadImageU16(path, w, h);
  ASSERT_EQ(w, W);
  ASSERT_EQ(h, H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) EXPECT_EQ(raw[size_t(y * W + x)], grey(x, y));
}

TEST(Png, ColourKeyBecomesAlpha) {
  std::vector<Bytes> rows(H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      rows[size_t(y)].insert(rows[size_t(y)].end(), {uint8_t(x * 50), uint8_t(y * 80), uint8_t((x + y) * 30)});
  const Bytes key = {0, 0, 0, 0, 0, 0};  // RGB (0, 0, 0) is transparent: pixel (0, 0)
  const std::string path = Save(test::TempDir() + "/key.png", MakePng(W, H, 8, 2, rows, {{"tRNS", key}}));
  const ImageF img = ReadImage(path);
  ASSERT_EQ(img.channels, 4);
  EXPECT_EQ(img.at(0, 0, 3), 0.f);
  EXPECT_EQ(img.at(1, 0, 3), 1.f);
  EXPECT_EQ(img.at(2, 1, 0), 100 / 255.f);
  ExpectSameAsOiio(path, img);
}

// smoe's PNG writer (libpng) against OpenImageIO's reader: every layout WritePng8/16 accept.
TEST(Png, WrittenFilesReadTheSameThroughOpenImageIO) {
  const std::string dir = test::TempDir();
  for (int channels : {1, 2, 3, 4}) {
    std::vector<uint8_t> d8(size_t(W * H * channels));
    std::vector<uint16_t> d16(d8.size());
    for (size_t i = 0; i < d8.size(); ++i) {
      d8[i] = uint8_t((i * 37 + 11) % 256);
      d16[i] = uint16_t((i * 7919 + 3) % 65536);
    }
    const std::string p8 = dir + "/w8-" + std::to_string(channels) + ".png";
    const std::string p16 = dir + "/w16-" + std::to_string(channels) + ".png";
    WritePng8(p8, W, H, channels, d8);
    WritePng16(p16, W, H, channels, d16);
    const ImageF a = ReadImage(p8), b = ReadImage(p16);
    ASSERT_EQ(a.channels, channels);
    for (size_t i = 0; i < d8.size(); ++i) {
      ASSERT_EQ(a.pixels[i], d8[i] / 255.f);
      ASSERT_EQ(b.pixels[i], float(d16[i]) / 65535.f);
    }
    ExpectSameAsOiio(p8, a);
    ExpectSameAsOiio(p16, b);
    const ImageInfo info = ReadImageInfo(p16);
    EXPECT_EQ(info.bitsPerChannel, 16);
    EXPECT_EQ(info.channelNames, a.channelNames);
  }
}

bool OpenImageIOIsMapped() {
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line))
    if (line.find("libOpenImageIO") != std::string::npos) return true;
  return false;
}

// PNG files never need OpenImageIO: its module (and its ~260 libraries) is loaded only for
// another format. Each test runs in its own process under ctest; run alone, an earlier test may
// have loaded it already.
TEST(Png, OpenImageIOIsLoadedOnlyForOtherFormats) {
  if (OpenImageIOIsMapped()) GTEST_SKIP() << "OpenImageIO was loaded by an earlier test of this process";
  const std::string dir = test::TempDir();
  WritePng8(dir + "/a.png", W, H, 3, std::vector<uint8_t>(size_t(W * H * 3), 7));
  WritePng16(dir + "/b.png", W, H, 1, std::vector<uint16_t>(size_t(W * H), 700));
  EXPECT_EQ(ReadImageInfo(dir + "/a.png").channels, 3);
  EXPECT_EQ(ReadImage(dir + "/a.png").pixels[0], 7 / 255.f);
  int w = 0, h = 0;
  EXPECT_EQ(ReadImageU16(dir + "/b.png", w, h)[0], 700);
  EXPECT_FALSE(OpenImageIOIsMapped());
  WriteExr(dir + "/c.exr", W, H, {"Z"}, std::vector<float>(size_t(W * H), 2.5f));
  EXPECT_TRUE(OpenImageIOIsMapped());
  EXPECT_EQ(ReadImage(dir + "/c.exr").pixels[3], 2.5f);
}

// Every layout the fast path takes (grey, grey + alpha, RGB, RGBA at 8 and 16 bits), every
// filter type alone and mixed row by row, one IDAT or many: the pixels are the values written,
// and the same through libpng. The odd width puts pixels at the start of a row (no left
// neighbour) in every filter.
TEST(Png, FastDecoderMatchesTheWrittenValuesAndLibpng) {
  const std::string dir = test::TempDir();
  const int w = 13, h = 7;
  Rng rng(5);
  const std::vector<std::vector<int>> filterSets = {{0}, {1}, {2}, {3}, {4}, {4, 0, 3, 1, 2}};
  for (int colour : {0, 4, 2, 6})
    for (int depth : {8, 16})
      for (size_t fs = 0; fs < filterSets.size(); ++fs)
        for (size_t idat : {SIZE_MAX, size_t(17)}) {
          const int channels = colour == 0 ? 1 : colour == 4 ? 2 : colour == 2 ? 3 : 4;
          Encoding enc;
          enc.filters = filterSets[fs];
          enc.idatBytes = idat;
          enc.bpp = size_t(channels * depth / 8);
          // Smooth ramps plus noise, so that the predictors matter and all of Paeth's cases occur.
          std::vector<Bytes> rows(h);
          std::vector<int> values;
          for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x)
              for (int c = 0; c < channels; ++c) {
                const int max = depth == 8 ? 255 : 65535;
                const int v = std::clamp(int((x * 9 + y * 5 + c * 40) * max / 200) + int(rng.UniformInt(uint32_t(max / 8))) - max / 16, 0, max);
                values.push_back(v);
                if (depth == 16) rows[size_t(y)].push_back(uint8_t(v >> 8));
                rows[size_t(y)].push_back(uint8_t(v & 0xff));
              }
          const std::string path = Save(dir + "/f" + std::to_string(colour) + "_" + std::to_string(depth) + "_" +
                                            std::to_string(fs) + "_" + std::to_string(idat == 17) + ".png",
                                        MakePng(w, h, depth, colour, rows, {{"tEXt", Bytes{'a', 0, 'b'}}}, enc));
          const PngPixels fast = ReadPng(path, 1 << 20, PngReader::Fast), lib = ReadPng(path, 1 << 20, PngReader::Libpng);
          ASSERT_EQ(fast.width, w);
          ASSERT_EQ(fast.height, h);
          ASSERT_EQ(fast.channels, channels);
          ASSERT_EQ(fast.bits, depth);
          for (size_t i = 0; i < values.size(); ++i) {
            const int got = depth == 8 ? fast.data8[i] : fast.data16[i];
            ASSERT_EQ(got, values[i]) << path << " value " << i;
          }
          EXPECT_EQ(fast.data8, lib.data8) << path;
          EXPECT_EQ(fast.data16, lib.data16) << path;
        }
}

// A file that is not well formed reads through libpng, which names the problem; the fast
// decoder must not take it silently. Cases it would otherwise accept: a wrong IDAT CRC, a row
// with filter type 5, image data one row short, and an IDAT after another chunk.
TEST(Png, MalformedFilesAreLeftToLibpng) {
  const std::string dir = test::TempDir();
  const int w = 8, h = 4;
  std::vector<Bytes> rows(h, Bytes(w * 3));
  for (int y = 0; y < h; ++y)
    for (int i = 0; i < w * 3; ++i) rows[size_t(y)][size_t(i)] = uint8_t(y * 31 + i * 7);
  const Bytes good = MakePng(w, h, 8, 2, rows);
  ASSERT_NO_THROW(ReadPng(Save(dir + "/good.png", good), 1 << 20, PngReader::Fast));
  auto declined = [](const std::string& path) {
    return ErrorOf([&] { ReadPng(path, 1 << 20, PngReader::Fast); }).find("without libpng") != std::string::npos;
  };
  // IDAT starts after the signature (8) and IHDR (25 bytes): its CRC is the last 4 bytes before IEND (12).
  Bytes badCrc = good;
  badCrc[badCrc.size() - 13] ^= 1;
  const std::string crc = Save(dir + "/crc.png", badCrc);
  EXPECT_NE(ErrorOf([&] { ReadImage(crc); }).find("crc.png"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadPng(crc, 1 << 20); }).find("CRC"), std::string::npos);
  EXPECT_TRUE(declined(crc));

  auto withRaw = [&](const Bytes& raw, int height) {
    Bytes out(good.begin(), good.begin() + 8);
    Bytes ihdr;
    Put32(ihdr, uint32_t(w));
    Put32(ihdr, uint32_t(height));
    ihdr.insert(ihdr.end(), {8, 2, 0, 0, 0});
    Chunk(out, "IHDR", ihdr);
    uLongf n = compressBound(uLong(raw.size()));
    Bytes z(n);
    EXPECT_EQ(compress(z.data(), &n, raw.data(), uLong(raw.size())), Z_OK);
    z.resize(n);
    Chunk(out, "IDAT", z);
    Chunk(out, "IEND", {});
    return out;
  };
  Bytes raw;
  for (const Bytes& r : rows) {
    raw.push_back(0);
    raw.insert(raw.end(), r.begin(), r.end());
  }
  Bytes badFilter = raw;
  badFilter[size_t(2 * (w * 3 + 1))] = 5;
  const std::string filter = Save(dir + "/filter.png", withRaw(badFilter, h));
  EXPECT_NE(ErrorOf([&] { ReadPng(filter, 1 << 20); }).find("filter.png"), std::string::npos);
  EXPECT_TRUE(declined(filter));
  const std::string shortData = Save(dir + "/short.png", withRaw(raw, h + 1));
  EXPECT_NE(ErrorOf([&] { ReadPng(shortData, 1 << 20); }).find("short.png"), std::string::npos);
  EXPECT_TRUE(declined(shortData));
  // One byte of image data too many: libpng's call as well.
  Bytes extra = raw;
  extra.push_back(0);
  EXPECT_TRUE(declined(Save(dir + "/long.png", withRaw(extra, h))));
  // Split IDAT: a tEXt chunk between two image data chunks; libpng decides (it reads it).
  Encoding split;
  split.idatBytes = 20;
  Bytes twoParts = MakePng(w, h, 8, 2, rows, {}, split);
  const size_t firstIdatEnd = 8 + 25 + 12 + 20;
  Bytes text;
  Chunk(text, "tEXt", Bytes{'k', 0, 'v'});
  twoParts.insert(twoParts.begin() + long(firstIdatEnd), text.begin(), text.end());
  const std::string interleaved = Save(dir + "/interleaved.png", twoParts);
  const std::string e = ErrorOf([&] {
    const PngPixels a = ReadPng(interleaved, 1 << 20), b = ReadPng(interleaved, 1 << 20, PngReader::Libpng);
    EXPECT_EQ(a.data8, b.data8);
  });
  EXPECT_EQ(e, ErrorOf([&] { ReadPng(interleaved, 1 << 20, PngReader::Libpng); }));
  EXPECT_TRUE(declined(interleaved));
  // Truncated: declined, and libpng says so.
  const std::string cut = Save(dir + "/cut.png", Bytes(good.begin(), good.end() - 6));
  EXPECT_TRUE(declined(cut));
  EXPECT_NE(ErrorOf([&] { ReadPng(cut, 1 << 20); }).find("truncated"), std::string::npos);
}

TEST(Png, TruncatedOrCorruptFilesNameTheFile) {
  const std::string dir = test::TempDir();
  std::vector<Bytes> rows(64, Bytes(64 * 3));
  for (size_t y = 0; y < rows.size(); ++y)
    for (size_t i = 0; i < rows[y].size(); ++i) rows[y][i] = uint8_t((y * 7919 + i * 104729) % 251);
  const Bytes whole = MakePng(64, 64, 8, 2, rows);
  ASSERT_NO_THROW(ReadImage(Save(dir + "/whole.png", whole)));
  // Cut inside the image data, and cut before IEND: both are interrupted copies.
  for (size_t keep : {whole.size() / 2, whole.size() - 6}) {
    const std::string cut = Save(dir + "/cut" + std::to_string(keep) + ".png", Bytes(whole.begin(), whole.begin() + long(keep)));
    const std::string e = ErrorOf([&] { ReadImage(cut); });
    EXPECT_NE(e.find(cut), std::string::npos) << e;
    EXPECT_NE(e.find("truncated"), std::string::npos) << e;
  }
  // A flipped byte in the header fails its CRC; one in the image data breaks the deflate stream.
  for (size_t at : {size_t(16), whole.size() / 2}) {
    Bytes flipped = whole;
    flipped[at] ^= 0xff;
    const std::string bad = Save(dir + "/flipped" + std::to_string(at) + ".png", flipped);
    const std::string e = ErrorOf([&] { ReadImage(bad); });
    EXPECT_NE(e.find(bad), std::string::npos) << e;
    if (at == 16) {
      EXPECT_NE(e.find("CRC"), std::string::npos) << e;
    }
  }
  // Only the signature: no header.
  const std::string sig = Save(dir + "/sig.png", Bytes(whole.begin(), whole.begin() + 8));
  EXPECT_NE(ErrorOf([&] { ReadImage(sig); }).find("sig.png"), std::string::npos);
}

}  // namespace
}  // namespace smoe
