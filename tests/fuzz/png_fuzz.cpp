// The project's PNG decoder (io/png.cpp): every file is read with libpng and, where it takes the
// file, with the libdeflate fast path; when both decode it they must give the same pixels.
#include <algorithm>
#include <optional>

#include "fuzz_util.h"
#include "io/png.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = smoe::fuzz::WriteInput("input.png", data, size);
  constexpr int64_t kMaxPixels = 1 << 20;  // a bounded decode: 4 MB per image at most
  std::optional<smoe::PngPixels> slow, fast;
  smoe::fuzz::Guarded([&] { slow = smoe::ReadPng(path, kMaxPixels, smoe::PngReader::Libpng); });
  smoe::fuzz::Guarded([&] { fast = smoe::ReadPng(path, kMaxPixels, smoe::PngReader::Fast); });
  smoe::fuzz::Guarded([&] { (void)smoe::ReadPng(path, kMaxPixels, smoe::PngReader::Auto); });
  smoe::fuzz::Guarded([&] { (void)smoe::ReadPngHeader(path); });
  if (slow && fast) {
    smoe::fuzz::Expect(slow->width == fast->width && slow->height == fast->height &&
                           slow->channels == fast->channels && slow->bits == fast->bits,
                       "the two PNG decoders disagree on the header");
    smoe::fuzz::Expect(std::equal(slow->data8.begin(), slow->data8.end(), fast->data8.begin(), fast->data8.end()) &&
                           slow->data16 == fast->data16,
                       "the two PNG decoders disagree on the pixels");
  }
  return 0;
}
