#pragma once
/// Shared helpers of the test executables.
#include <functional>
#include <string>

#include "smoe/io/dataset.h"
#include "smoe/scene/scene.h"

namespace smoe::test {

/// ../shared/assets (SMOE_ASSETS_DIR) joined with rel.
std::string AssetPath(const std::string& rel);
/// Folder of the source tree joined with rel (scenes/, tests/data/).
std::string SourcePath(const std::string& rel);
/// A fresh empty temporary folder unique to the calling test; removed at process exit.
std::string TempDir();
/// Path of the built `smoe` executable.
std::string SmoeBinary();
/// Runs f and returns the message of the smoe::Error it throws, or "(no error)" when it throws none.
std::string ErrorOf(const std::function<void()>& f);
/// Runs a shell command, returns its exit status; stdout+stderr go to `output` when given.
int Run(const std::string& command, std::string* output = nullptr);
/// The scene captured (smoe capture: images, depth, object IDs) by `count` inward cameras on a
/// Fibonacci sphere of `radius` around its bounds, res x res pixels, spp samples, into dir.
Dataset CaptureInward(const Scene& scene, int count, double radius, int res, const std::string& dir, int spp = 1);

}  // namespace smoe::test
