#pragma once
/// Parsing helpers shared by the subcommands: sizes, vectors, resolutions.
#include <optional>
#include <string>

#include "smoe/core/math.h"

namespace CLI {
class App;
}
namespace smoe {
struct DatasetOptions;
}

namespace smoe::cli {

/// Adds --downscale and --holdout-every (DatasetOptions) to a command that reads a data set.
void AddDatasetOptions(CLI::App* cmd, DatasetOptions& options);

/// "1G", "256M", "512k", "1000" (bytes; binary multiples). Throws smoe::Error naming the flag.
int64_t ParseBytes(const std::string& text, const std::string& flag);
/// "x,y,z" -> vector. Throws smoe::Error naming the flag.
Vec3d ParseVec3(const std::string& text, const std::string& flag);
/// "WxH" -> (W, H), both >= 1. Throws smoe::Error naming the flag.
std::pair<int, int> ParseResolution(const std::string& text, const std::string& flag);

}  // namespace smoe::cli
