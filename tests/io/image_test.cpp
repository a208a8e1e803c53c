#include "smoe/io/image.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "test_util.h"

namespace smoe {
namespace {
using test::ErrorOf;
namespace fs = std::filesystem;

int FilesIn(const std::string& dir) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.is_regular_file();
  return n;
}

TEST(Image, Png8RoundTripRgbAndRgba) {
  const std::string dir = test::TempDir();
  const int w = 5, h = 3;
  for (int channels : {1, 2, 3, 4}) {
    std::vector<uint8_t> data(size_t(w) * h * channels);
    for (size_t i = 0; i < data.size(); ++i) data[i] = uint8_t((i * 37 + 11) % 256);
    // Transparent pixels keep their colour: PNG stores straight alpha and we read it as stored.
    if (channels == 4) data[3] = 0;
    const std::string path = dir + "/c" + std::to_string(channels) + ".png";
    WritePng8(path, w, h, channels, data);
    const ImageInfo info = ReadImageInfo(path);
    EXPECT_EQ(info.width, w);
    EXPECT_EQ(info.height, h);
    EXPECT_EQ(info.channels, channels);
    EXPECT_EQ(info.bitsPerChannel, 8);
    EXPECT_FALSE(info.isFloat);
    const ImageF img = ReadImage(path);
    ASSERT_EQ(img.pixels.size(), data.size());
    for (size_t i = 0; i < data.size(); ++i) ASSERT_EQ(ToByte(img.pixels[i]), data[i]) << "value " << i;
    EXPECT_FLOAT_EQ(img.at(1, 2, channels - 1), data[(size_t(2) * w + 1) * channels + channels - 1] / 255.f);
  }
  EXPECT_EQ(FilesIn(dir), 4);  // no temporary files left behind
}

TEST(Image, Png16RoundTripIsExact) {
  const std::string dir = test::TempDir();
  const int w = 4, h = 4;
  std::vector<uint16_t> data(size_t(w) * h);
  for (size_t i = 0; i < data.size(); ++i) data[i] = uint16_t(i * 4099 + 1);
  data[5] = 65535;
  data[6] = 0;
  const std::string path = dir + "/d.png";
  WritePng16(path, w, h, 1, data);
  const ImageInfo info = ReadImageInfo(path);
  EXPECT_EQ(info.bitsPerChannel, 16);
  EXPECT_FALSE(info.isFloat);
  int rw = 0, rh = 0;
  EXPECT_EQ(ReadImageU16(path, rw, rh), data);
  EXPECT_EQ(rw, w);
  EXPECT_EQ(rh, h);
  const ImageF f = ReadImage(path);
  EXPECT_FLOAT_EQ(f.pixels[5], 1.f);
  EXPECT_NEAR(f.pixels[1], data[1] / 65535.f, 1e-7);

  // 16-bit RGB too.
  std::vector<uint16_t> rgb(size_t(w) * h * 3);
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = uint16_t(i * 1000);
  WritePng16(dir + "/rgb.png", w, h, 3, rgb);
  const ImageF g = ReadImage(dir + "/rgb.png");
  ASSERT_EQ(g.channels, 3);
  EXPECT_NEAR(g.at(3, 3, 2), rgb.back() / 65535.f, 1e-7);
}

TEST(Image, ExrRoundTripKeepsFloatsAndChannelNames) {
  const std::string dir = test::TempDir();
  const int w = 3, h = 2;
  std::vector<float> data;
  for (int i = 0; i < w * h; ++i) {
    data.push_back(0.25f * i);   // R
    data.push_back(-1.5f + i);   // G (negative values survive)
    data.push_back(1e-3f * i);   // B
    data.push_back(1e10f);       // Z (Blender background)
  }
  const std::string path = dir + "/x.exr";
  WriteExr(path, w, h, {"R", "G", "B", "Z"}, data);
  const ImageInfo info = ReadImageInfo(path);
  EXPECT_TRUE(info.isFloat);
  EXPECT_EQ(info.bitsPerChannel, 32);
  EXPECT_EQ(info.channels, 4);

  const ImageF z = ReadImageChannels(path, {"Z"});
  ASSERT_EQ(z.channels, 1);
  for (float v : z.pixels) EXPECT_EQ(v, 1e10f);
  // Selected in the order asked for, whatever the order in the file.
  const ImageF bgr = ReadImageChannels(path, {"B", "G", "R"});
  for (int i = 0; i < w * h; ++i) {
    EXPECT_EQ(bgr.pixels[size_t(i) * 3 + 0], data[size_t(i) * 4 + 2]);
    EXPECT_EQ(bgr.pixels[size_t(i) * 3 + 1], data[size_t(i) * 4 + 1]);
    EXPECT_EQ(bgr.pixels[size_t(i) * 3 + 2], data[size_t(i) * 4 + 0]);
  }
  const ImageF all = ReadImage(path);
  ASSERT_EQ(all.channels, 4);
  for (int c = 0; c < 4; ++c) {
    const std::string name = all.channelNames[size_t(c)];
    const int src = name == "R" ? 0 : name == "G" ? 1 : name == "B" ? 2 : 3;
    EXPECT_EQ(all.at(2, 1, c), data[(size_t(1) * w + 2) * 4 + src]) << name;
  }

  // A single depth channel.
  WriteExr(dir + "/z.exr", w, h, {"Z"}, std::vector<float>(size_t(w) * h, 2.5f));
  EXPECT_EQ(ReadImage(dir + "/z.exr").pixels, std::vector<float>(size_t(w) * h, 2.5f));
}

TEST(Image, SrgbTransferFunction) {
  // Values of IEC 61966-2-1: both ends, the linear segment, and continuity at the break point.
  EXPECT_EQ(LinearToSrgb(0.f), 0.f);
  EXPECT_FLOAT_EQ(LinearToSrgb(1.f), 1.f);
  EXPECT_NEAR(LinearToSrgb(0.001f), 0.01292f, 1e-7);
  EXPECT_NEAR(LinearToSrgb(0.18f), 0.46135f, 1e-4);
  EXPECT_NEAR(LinearToSrgb(0.5f), 0.73536f, 1e-4);
  EXPECT_NEAR(LinearToSrgb(0.0031308f), 0.0031308f * 12.92f, 1e-6);
  EXPECT_NEAR(SrgbToLinear(0.5f), 0.21404f, 1e-4);
  EXPECT_NEAR(SrgbToLinear(0.04045f), 0.04045f / 12.92f, 1e-6);
  // Clamped outside [0, 1], NaN to 0.
  EXPECT_EQ(LinearToSrgb(-1.f), 0.f);
  EXPECT_EQ(LinearToSrgb(7.f), 1.f);
  EXPECT_EQ(LinearToSrgb(std::nanf("")), 0.f);
  for (int i = 0; i <= 1000; ++i) {
    const float v = i / 1000.f;
    ASSERT_NEAR(SrgbToLinear(LinearToSrgb(v)), v, 2e-6) << v;
    ASSERT_NEAR(LinearToSrgb(SrgbToLinear(v)), v, 2e-6) << v;
  }
  // Every 8-bit code survives byte -> linear -> byte.
  for (int b = 0; b < 256; ++b) ASSERT_EQ(ToByte(LinearToSrgb(SrgbToLinear(b / 255.f))), b);
  EXPECT_EQ(ToByte(-0.2f), 0);
  EXPECT_EQ(ToByte(1.5f), 255);
  EXPECT_EQ(ToByte(0.5f), 128);  // 127.5 rounds to nearest (away from zero)
  EXPECT_EQ(ToByte(std::nanf("")), 0);
}

TEST(Image, ErrorsNameTheFile) {
  const std::string dir = test::TempDir();
  const std::string missing = dir + "/nothing_here.png";
  EXPECT_NE(ErrorOf([&] { ReadImage(missing); }).find("nothing_here.png"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { ReadImageInfo(missing); }).find("no such file"), std::string::npos);
  int w, h;
  EXPECT_NE(ErrorOf([&] { ReadImageU16(missing, w, h); }).find("nothing_here.png"), std::string::npos);

  // Not an image at all.
  const std::string garbage = dir + "/garbage.png";
  std::ofstream(garbage) << "this is not a PNG file";
  const std::string e = ErrorOf([&] { ReadImage(garbage); });
  EXPECT_NE(e.find("garbage.png"), std::string::npos) << e;

  // A truncated file (an interrupted copy) fails with the file's name. (Only EXR here: OIIO 2.4
  // leaks a string when libpng aborts a truncated PNG, which LeakSanitizer would report.)
  {
    const std::string whole = dir + "/whole.exr", cut = dir + "/cut.exr";
    std::vector<float> noise(64 * 64 * 3);
    for (size_t i = 0; i < noise.size(); ++i) noise[i] = float((i * 7919) % 1000) / 1000.f;
    WriteExr(whole, 64, 64, {"R", "G", "B"}, noise);
    const std::string bytes = ReadFile(whole);
    std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
    const std::string et = ErrorOf([&] { ReadImage(cut); });
    EXPECT_NE(et.find("cut.exr"), std::string::npos) << et;
  }

  // Missing channel names the file and the channel.
  WriteExr(dir + "/rgb.exr", 2, 2, {"R", "G", "B"}, std::vector<float>(12, 0.5f));
  const std::string ec = ErrorOf([&] { ReadImageChannels(dir + "/rgb.exr", {"Z"}); });
  EXPECT_NE(ec.find("rgb.exr"), std::string::npos) << ec;
  EXPECT_NE(ec.find("'Z'"), std::string::npos) << ec;

  // 16-bit reads refuse 8-bit files instead of rescaling their values.
  WritePng8(dir + "/ids8.png", 2, 2, 1, {0, 1, 2, 3});
  const std::string e8 = ErrorOf([&] { ReadImageU16(dir + "/ids8.png", w, h); });
  EXPECT_NE(e8.find("ids8.png"), std::string::npos) << e8;
  EXPECT_NE(e8.find("16-bit"), std::string::npos) << e8;
}

TEST(Image, WritersRejectBadSizesAndLeaveNoFile) {
  const std::string dir = test::TempDir();
  EXPECT_NE(ErrorOf([&] { WritePng8(dir + "/a.png", 2, 2, 3, std::vector<uint8_t>(5)); }).find("a.png"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { WritePng8(dir + "/b.png", 1, 1, 5, std::vector<uint8_t>(5)); }).find("b.png"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { WriteExr(dir + "/c.exr", 2, 1, {"Z"}, std::vector<float>(3)); }).find("c.exr"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { WritePng16(dir + "/d.png", 0, 1, 1, {}); }).find("d.png"), std::string::npos);
  EXPECT_EQ(FilesIn(dir), 0);
}

TEST(Image, OverwriteReplacesFileAtomically) {
  const std::string dir = test::TempDir();
  const std::string path = dir + "/o.png";
  WritePng8(path, 1, 1, 1, {10});
  WritePng8(path, 2, 1, 1, {20, 30});
  const ImageF img = ReadImage(path);
  EXPECT_EQ(img.width, 2);
  EXPECT_EQ(ToByte(img.pixels[1]), 30);
  EXPECT_EQ(FilesIn(dir), 1);
}

// The JPEG baseline's coding: smaller at lower quality, close to the input at high quality, and
// the decoded image replaces the input; a bad quality is refused.
TEST(Image, JpegRoundTripCodesAndDecodes) {
  const int w = 64, h = 48;
  std::vector<float> rgb(size_t(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        rgb[(size_t(y) * w + size_t(x)) * 3 + size_t(c)] = 0.5f + 0.4f * std::sin(0.2f * x + 0.3f * y + c);
  std::vector<float> hi = rgb, lo = rgb;
  const int64_t bytesHi = JpegRoundTrip(w, h, hi, 95), bytesLo = JpegRoundTrip(w, h, lo, 10);
  EXPECT_GT(bytesHi, bytesLo);
  EXPECT_GT(bytesLo, 100);
  double errHi = 0, errLo = 0;
  for (size_t i = 0; i < rgb.size(); ++i) errHi += std::abs(hi[i] - rgb[i]), errLo += std::abs(lo[i] - rgb[i]);
  EXPECT_LT(errHi / double(rgb.size()), 0.02);  // 4:2:0 chroma on a colourful pattern
  EXPECT_GT(errLo, errHi);
  EXPECT_THROW(JpegRoundTrip(w, h, hi, 0), Error);
  EXPECT_THROW(JpegRoundTrip(w, h + 1, hi, 50), Error);
}

}  // namespace
}  // namespace smoe
