#pragma once
/// Image quality metrics of the evaluation protocol (PIPELINE.md "Evaluation protocol"), on
/// 8-bit RGB images (width * height * 3 bytes, row-major).
#include <cstdint>
#include <vector>

namespace smoe {

/// PSNR = 10 log10(255^2 / MSE) over the RGB values of all pixels (mask == nullptr) or of the
/// pixels whose mask byte is non-zero; identical images (MSE = 0) give 100 dB. Returns NaN when
/// the mask selects no pixel.
double Psnr(const uint8_t* a, const uint8_t* b, int width, int height, const uint8_t* mask = nullptr);

/// SSIM (Wang, Bovik, Sheikh, Simoncelli 2004, "Image quality assessment: from error visibility
/// to structural similarity", eq. 13) on luma Y = 0.299 R + 0.587 G + 0.114 B of the 8-bit values,
/// L = 255, K1 = 0.01, K2 = 0.03, an 11x11 Gaussian window with sigma 1.5 (normalised to sum 1),
/// evaluated at every window position fully inside the image (no padding), mean over them;
/// with a mask, over the windows whose pixels all have a non-zero mask byte (inside a fisheye's
/// image circle). Images smaller than 11x11, or a mask that keeps no window, give NaN.
double Ssim(const uint8_t* a, const uint8_t* b, int width, int height, const uint8_t* mask = nullptr);

/// Per-pixel error heat map: e = sqrt(mean over RGB of (a - b)^2) / 255, scaled so that `full`
/// (default 0.25, a quarter of the range) is the top colour, mapped through a black-red-yellow-white
/// ramp. Returns width * height * 3 bytes.
std::vector<uint8_t> ErrorHeatMap(const uint8_t* a, const uint8_t* b, int width, int height, double full = 0.25);

}  // namespace smoe
