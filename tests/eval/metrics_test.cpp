#include "smoe/eval/metrics.h"

#include <gtest/gtest.h>

#include <cmath>

#include "smoe/core/rng.h"

namespace smoe {
namespace {

std::vector<uint8_t> Gray(int w, int h, uint8_t v) { return std::vector<uint8_t>(size_t(w) * h * 3, v); }

TEST(Metrics, IdenticalImages) {
  Rng rng(1);
  std::vector<uint8_t> a(32 * 24 * 3);
  for (auto& v : a) v = uint8_t(rng.UniformInt(256));
  EXPECT_DOUBLE_EQ(Psnr(a.data(), a.data(), 32, 24), 100.0);
  EXPECT_NEAR(Ssim(a.data(), a.data(), 32, 24), 1.0, 1e-12);
}

TEST(Metrics, UniformErrorGivesTheKnownPsnr) {
  const auto a = Gray(20, 10, 100), b = Gray(20, 10, 105);
  // MSE = 25: 10 log10(65025 / 25) = 34.1514 dB.
  EXPECT_NEAR(Psnr(a.data(), b.data(), 20, 10), 10 * std::log10(65025.0 / 25.0), 1e-12);
  EXPECT_NEAR(Psnr(a.data(), b.data(), 20, 10), 34.1514, 1e-4);
}

TEST(Metrics, MaskSelectsPixels) {
  auto a = Gray(4, 4, 50), b = Gray(4, 4, 50);
  std::vector<uint8_t> mask(16, 0);
  b[0] = 60;  // pixel 0, red: error 10
  mask[0] = 1;
  mask[1] = 1;
  // Over the mask: 6 values, one with error 10: MSE = 100 / 6.
  EXPECT_NEAR(Psnr(a.data(), b.data(), 4, 4, mask.data()), 10 * std::log10(65025.0 * 6 / 100), 1e-12);
  // Over all pixels: 48 values.
  EXPECT_NEAR(Psnr(a.data(), b.data(), 4, 4), 10 * std::log10(65025.0 * 48 / 100), 1e-12);
  std::vector<uint8_t> none(16, 0);
  EXPECT_TRUE(std::isnan(Psnr(a.data(), b.data(), 4, 4, none.data())));
}

// With a mask (a fisheye's image circle) SSIM averages only the windows wholly inside it: an
// error outside leaves it at 1.
TEST(Metrics, SsimMaskKeepsTheWindowsInside) {
  auto a = Gray(32, 32, 100), b = Gray(32, 32, 100);
  std::vector<uint8_t> mask(32 * 32, 0);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 16; ++x) mask[size_t(y) * 32 + size_t(x)] = 1;
  for (int y = 0; y < 32; ++y)
    for (int x = 16; x < 32; ++x)
      for (int c = 0; c < 3; ++c) b[3 * (size_t(y) * 32 + size_t(x)) + size_t(c)] = 200;
  EXPECT_NEAR(Ssim(a.data(), b.data(), 32, 32, mask.data()), 1.0, 1e-12);
  EXPECT_LT(Ssim(a.data(), b.data(), 32, 32), 0.9);
  std::vector<uint8_t> none(32 * 32, 0);
  EXPECT_TRUE(std::isnan(Ssim(a.data(), b.data(), 32, 32, none.data())));
}

TEST(Metrics, SsimOfConstantImagesMatchesTheFormula) {
  // Constant grey images 100 and 110: no variance, so SSIM = (2 mu_a mu_b + C1) / (mu_a^2 + mu_b^2 + C1)
  // with C1 = (0.01 * 255)^2 = 6.5025: 22006.5025 / 22106.5025 = 0.9954764...
  const auto a = Gray(16, 16, 100), b = Gray(16, 16, 110);
  EXPECT_NEAR(Ssim(a.data(), b.data(), 16, 16), 22006.5025 / 22106.5025, 1e-12);
  EXPECT_TRUE(std::isnan(Ssim(a.data(), b.data(), 10, 16)));
}

TEST(Metrics, SsimOfAStepEdgeWithAnOffset) {
  // An 11x11 image (one window) with a vertical edge 0 | 200 against the same plus 10: the window
  // statistics are computable by hand from the Gaussian weights; here checked against a direct
  // evaluation of eq. 13 with the normalised 11x11 window.
  const int n = 11;
  std::vector<uint8_t> a(n * n * 3), b(n * n * 3);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x)
      for (int c = 0; c < 3; ++c) a[(y * n + x) * 3 + c] = x < 5 ? 0 : 200, b[(y * n + x) * 3 + c] = x < 5 ? 10 : 210;
  double w[11], s = 0;
  for (int i = 0; i < 11; ++i) s += (w[i] = std::exp(-0.5 * (i - 5) * (i - 5) / 2.25));
  double ma = 0, mb = 0, saa = 0, sbb = 0, sab = 0;
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const double wt = w[x] * w[y] / (s * s), p = a[(y * n + x) * 3], q = b[(y * n + x) * 3];
      ma += wt * p, mb += wt * q, saa += wt * p * p, sbb += wt * q * q, sab += wt * p * q;
    }
  const double C1 = 6.5025, C2 = 58.5225;
  const double want = ((2 * ma * mb + C1) * (2 * (sab - ma * mb) + C2)) /
                      ((ma * ma + mb * mb + C1) * (saa - ma * ma + sbb - mb * mb + C2));
  EXPECT_NEAR(Ssim(a.data(), b.data(), n, n), want, 1e-9);
  EXPECT_LT(want, 1.0);
  EXPECT_GT(want, 0.9);
}

TEST(Metrics, HeatMapIsBlackForNoErrorAndWhiteAtFullScale) {
  const auto a = Gray(2, 1, 0), b = Gray(2, 1, 255);
  const auto same = ErrorHeatMap(a.data(), a.data(), 2, 1);
  for (uint8_t v : same) EXPECT_EQ(v, 0);
  const auto full = ErrorHeatMap(a.data(), b.data(), 2, 1);
  for (uint8_t v : full) EXPECT_EQ(v, 255);
}

}  // namespace
}  // namespace smoe
