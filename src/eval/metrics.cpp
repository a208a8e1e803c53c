// PSNR, SSIM and error heat maps (definitions in metrics.h).
#include "smoe/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace smoe {

double Psnr(const uint8_t* a, const uint8_t* b, int width, int height, const uint8_t* mask) {
  double se = 0;
  int64_t n = 0;
  const int64_t pixels = static_cast<int64_t>(width) * height;
  for (int64_t i = 0; i < pixels; ++i) {
    if (mask && !mask[i]) continue;
    for (int c = 0; c < 3; ++c) {
      const double d = static_cast<double>(a[3 * i + c]) - b[3 * i + c];
      se += d * d;
    }
    n += 3;
  }
  if (n == 0) return std::numeric_limits<double>::quiet_NaN();
  const double mse = se / static_cast<double>(n);
  return mse > 0 ? 10.0 * std::log10(255.0 * 255.0 / mse) : 100.0;
}

double Ssim(const uint8_t* a, const uint8_t* b, int width, int height, const uint8_t* mask) {
  constexpr int R = 5, N = 2 * R + 1;
  if (width < N || height < N) return std::numeric_limits<double>::quiet_NaN();
  double w[N];
  double sum = 0;
  for (int i = 0; i < N; ++i) sum += (w[i] = std::exp(-0.5 * (i - R) * (i - R) / (1.5 * 1.5)));
  for (double& v : w) v /= sum;
  const int64_t pixels = static_cast<int64_t>(width) * height;
  std::vector<double> ya(pixels), yb(pixels);
  for (int64_t i = 0; i < pixels; ++i) {
    ya[i] = 0.299 * a[3 * i] + 0.587 * a[3 * i + 1] + 0.114 * a[3 * i + 2];
    yb[i] = 0.299 * b[3 * i] + 0.587 * b[3 * i + 1] + 0.114 * b[3 * i + 2];
  }
  // Separable Gaussian: horizontal pass of the five moments, then vertical at valid positions.
  const int ow = width - 2 * R;
  std::vector<double> h[5];
  for (auto& v : h) v.assign(static_cast<size_t>(ow) * height, 0.0);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < ow; ++x) {
      double m[5] = {0, 0, 0, 0, 0};
      for (int k = 0; k < N; ++k) {
        const int64_t i = static_cast<int64_t>(y) * width + x + k;
        const double p = ya[i], q = yb[i];
        m[0] += w[k] * p, m[1] += w[k] * q, m[2] += w[k] * p * p, m[3] += w[k] * q * q, m[4] += w[k] * p * q;
      }
      for (int j = 0; j < 5; ++j) h[j][static_cast<size_t>(y) * ow + x] = m[j];
    }
  const double C1 = (0.01 * 255) * (0.01 * 255), C2 = (0.03 * 255) * (0.03 * 255);
  double total = 0;
  int64_t positions = 0;
  const int oh = height - 2 * R;
  // With a mask, a window counts when all its pixels are inside (a summed-area table of it).
  std::vector<int32_t> sat;
  if (mask) {
    sat.assign(static_cast<size_t>(width + 1) * (height + 1), 0);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x)
        sat[static_cast<size_t>(y + 1) * (width + 1) + x + 1] = (mask[static_cast<int64_t>(y) * width + x] != 0) +
                                                             sat[static_cast<size_t>(y) * (width + 1) + x + 1] +
                                                             sat[static_cast<size_t>(y + 1) * (width + 1) + x] -
                                                             sat[static_cast<size_t>(y) * (width + 1) + x];
  }
  const auto inside = [&](int x, int y) {
    const auto at = [&](int u, int v) { return sat[static_cast<size_t>(v) * (width + 1) + u]; };
    return at(x + N, y + N) - at(x, y + N) - at(x + N, y) + at(x, y) == N * N;
  };
  for (int y = 0; y < oh; ++y)
    for (int x = 0; x < ow; ++x) {
      if (mask && !inside(x, y)) continue;
      ++positions;
      double m[5] = {0, 0, 0, 0, 0};
      for (int k = 0; k < N; ++k)
        for (int j = 0; j < 5; ++j) m[j] += w[k] * h[j][static_cast<size_t>(y + k) * ow + x];
      const double ma = m[0], mb = m[1];
      const double va = m[2] - ma * ma, vb = m[3] - mb * mb, cab = m[4] - ma * mb;
      total += ((2 * ma * mb + C1) * (2 * cab + C2)) / ((ma * ma + mb * mb + C1) * (va + vb + C2));
    }
  if (positions == 0) return std::numeric_limits<double>::quiet_NaN();
  return total / static_cast<double>(positions);
}

std::vector<uint8_t> ErrorHeatMap(const uint8_t* a, const uint8_t* b, int width, int height, double full) {
  const int64_t pixels = static_cast<int64_t>(width) * height;
  std::vector<uint8_t> out(static_cast<size_t>(pixels) * 3);
  for (int64_t i = 0; i < pixels; ++i) {
    double se = 0;
    for (int c = 0; c < 3; ++c) {
      const double d = (static_cast<double>(a[3 * i + c]) - b[3 * i + c]) / 255.0;
      se += d * d;
    }
    const double t = std::clamp(std::sqrt(se / 3.0) / full, 0.0, 1.0);
    // Black -> red -> yellow -> white, each a third of the range.
    const double r = std::clamp(3 * t, 0.0, 1.0), g = std::clamp(3 * t - 1, 0.0, 1.0), bl = std::clamp(3 * t - 2, 0.0, 1.0);
    out[3 * i] = static_cast<uint8_t>(std::lround(255 * r));
    out[3 * i + 1] = static_cast<uint8_t>(std::lround(255 * g));
    out[3 * i + 2] = static_cast<uint8_t>(std::lround(255 * bl));
  }
  return out;
}

}  // namespace smoe
