#include "test_util.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cstdio>
#include <filesystem>

#include "smoe/capture/capture.h"
#include "smoe/capture/rig.h"
#include "smoe/core/error.h"

namespace smoe::test {
namespace fs = std::filesystem;

std::string AssetPath(const std::string& rel) { return std::string(SMOE_ASSETS_DIR) + "/" + rel; }
std::string SourcePath(const std::string& rel) { return std::string(SMOE_SOURCE_DIR) + "/" + rel; }
std::string SmoeBinary() { return SMOE_BINARY; }

namespace {
struct TempRoot {
  fs::path root;
  TempRoot() {
    root = fs::temp_directory_path() / ("smoe-test-" + std::to_string(getpid()));
    fs::create_directories(root);
  }
  ~TempRoot() {
    std::error_code ec;
    fs::remove_all(root, ec);
  }
};
TempRoot& Root() {
  static TempRoot r;
  return r;
}
// Tests print no warnings or progress unless they ask for it.
struct QuietByDefault {
  QuietByDefault() { smoe::SetQuiet(true); }
} gQuiet;
}  // namespace

std::string TempDir() {
  static std::atomic<int> counter{0};
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "global";
  fs::path p = Root().root / (name + "-" + std::to_string(counter++));
  fs::create_directories(p);
  return p.string();
}

int Run(const std::string& command, std::string* output) {
  std::string cmd = command + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return -1;
  std::array<char, 4096> buf;
  std::string out;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) out.append(buf.data(), n);
  int status = pclose(pipe);
  if (output) *output = out;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

Dataset CaptureInward(const Scene& scene, int count, double radius, int res, const std::string& dir, int spp) {
  RigParams rig;
  rig.type = RigType::Sphere;
  rig.count = count;
  rig.inward = true;
  rig.radius = radius;
  rig.width = rig.height_px = res;
  CaptureParams cp;
  cp.spp = spp;
  return ReadDataset(CaptureViews(scene, MakeRig(rig, scene.Bounds()), cp, dir).root);
}

}  // namespace smoe::test
