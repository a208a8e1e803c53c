#include "options.h"

#include <cctype>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <vector>

#include <CLI/CLI.hpp>

#include "smoe/core/error.h"
#include "smoe/io/dataset.h"

namespace smoe::cli {

int64_t ParseBytes(const std::string& text, const std::string& flag) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  std::string suffix(end ? end : "");
  for (char& c : suffix) c = char(std::toupper(static_cast<unsigned char>(c)));
  if (!suffix.empty() && suffix.back() == 'B') suffix.pop_back();
  if (!suffix.empty() && suffix.back() == 'I') suffix.pop_back();
  double mult = 1;
  if (suffix == "K") mult = 1024.0;
  else if (suffix == "M") mult = 1024.0 * 1024;
  else if (suffix == "G") mult = 1024.0 * 1024 * 1024;
  else if (!suffix.empty()) throw Error("{} '{}': unknown size suffix (use K, M or G)", flag, text);
  if (end == text.c_str() || !std::isfinite(v) || v <= 0)
    throw Error("{} '{}' is not a positive size", flag, text);
  // 2^62 bytes (4 EiB): beyond it the product would overflow int64; no machine has that much.
  if (v * mult > 4.6e18) throw Error("{} '{}' is beyond any memory or disk (at most 4 EiB)", flag, text);
  return int64_t(v * mult);
}

Vec3d ParseVec3(const std::string& text, const std::string& flag) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !std::isfinite(x)) throw Error("{} '{}' must be three numbers x,y,z", flag, text);
    v.push_back(x);
  }
  if (v.size() != 3) throw Error("{} '{}' must be three numbers x,y,z", flag, text);
  return Vec3d(v[0], v[1], v[2]);
}

std::pair<int, int> ParseResolution(const std::string& text, const std::string& flag) {
  const auto x = text.find_first_of("xX");
  if (x == std::string::npos) throw Error("{} '{}' must be WxH, e.g. 256x256", flag, text);
  char* e1 = nullptr;
  char* e2 = nullptr;
  const std::string ws = text.substr(0, x), hs = text.substr(x + 1);
  const long w = std::strtol(ws.c_str(), &e1, 10), h = std::strtol(hs.c_str(), &e2, 10);
  if (ws.empty() || hs.empty() || *e1 || *e2 || w < 1 || h < 1 || w > 65536 || h > 65536)
    throw Error("{} '{}' must be WxH with sizes in 1..65536", flag, text);
  return {int(w), int(h)};
}

void AddDatasetOptions(CLI::App* cmd, DatasetOptions& options) {
  cmd->add_option("--downscale", options.downscale,
                  "LLFF, COLMAP: read images_N/ and masks_N/ (default: images/; LLFF without it: the smallest images_N/)");
  cmd->add_option("--holdout-every", options.holdoutEvery,
                  "a data set without a test split: frames 0, N, 2N, ... become it (LLFF, COLMAP: 8 unless given; 0 = none)");
}

}  // namespace smoe::cli
