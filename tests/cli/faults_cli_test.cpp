// Faults injected into whole runs (issue 26, PIPELINE.md "Outputs"): a SIGKILL at any moment of
// preprocess, fit or render over an existing output leaves the old output or the complete new
// one under its name, never a mix and never neither. SIGKILL cannot be caught, so this holds only
// because every output is built beside its name and swapped in by one rename.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <regex>
#include <filesystem>
#include <map>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "smoe/core/fs.h"
#include "smoe/core/hash.h"
#include "test_util.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;

// Every regular file under path (or path itself) by relative name, with its bytes; files whose
// name is in `timed` (wall-clock figures) by name only.
std::map<std::string, std::string> Snapshot(const std::string& path, const std::vector<std::string>& timed = {}) {
  std::map<std::string, std::string> s;
  const auto add = [&](const fs::path& p, const std::string& rel) {
    const bool t = std::find(timed.begin(), timed.end(), p.filename().string()) != timed.end();
    s[rel] = t ? std::string("(timed)") : ReadFile(p.string());
  };
  if (fs::is_regular_file(path)) {
    add(path, ".");
  } else if (fs::is_directory(path)) {
    for (const auto& e : fs::recursive_directory_iterator(path))
      if (e.is_regular_file()) add(e.path(), fs::relative(e.path(), path).string());
  }
  return s;
}

void Restore(const std::string& from, const std::string& to) {
  fs::remove_all(to);
  fs::copy(from, to, fs::copy_options::recursive);
}

struct KillCase {
  std::string name;
  std::string command;            // writes the new output to OUT
  std::string output;             // the output path the command replaces
  std::vector<std::string> timed; // files holding wall-clock figures (compared by name)
  std::function<void(const std::string&)> check = nullptr;  // more checks of the output after each kill
};

// Runs the command once into a reference folder (the new output, and the run's duration D),
// then over a copy of the old output SIGKILLed after 0.2 D .. 1.2 D (most late, when it writes): each time the output must
// be, file for file, the old one or the new one.
void KillAtSeveralPoints(const KillCase& c, const std::string& old, const std::string& dir) {
  const std::string ref = dir + "/ref-" + c.name;
  std::string log;
  const auto t0 = std::chrono::steady_clock::now();
  const std::string refCommand = std::regex_replace(c.command, std::regex("OUT"), ref);
  ASSERT_EQ(test::Run(refCommand, &log), 0) << log;
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto oldSnap = Snapshot(old, c.timed), newSnap = Snapshot(ref, c.timed);
  ASSERT_FALSE(oldSnap.empty());
  ASSERT_NE(oldSnap, newSnap) << c.name << ": the new output must differ from the old for the test to tell them apart";
  int sawOld = 0, sawNew = 0;
  for (double f : {0.2, 0.5, 0.7, 0.8, 0.9, 0.95, 1.0, 1.05, 1.2}) {
    Restore(old, c.output);
    const std::string run = std::regex_replace(c.command, std::regex("OUT"), c.output);
    const std::string script = fmt::format("sh -c '{} >/dev/null 2>&1 & pid=$!; sleep {:.3f}; kill -KILL $pid 2>/dev/null; wait $pid; true'",
                                           run, f * seconds);
    ASSERT_EQ(test::Run(script, &log), 0) << log;
    if (c.check) c.check(c.output);
    const auto now = Snapshot(c.output, c.timed);
    if (now == oldSnap) {
      ++sawOld;
    } else if (now == newSnap) {
      ++sawNew;
    } else {
      ADD_FAILURE() << c.name << " killed after " << f * seconds << " s of " << seconds
                    << " s: the output is neither the old one nor the new one (" << now.size() << " files, old "
                    << oldSnap.size() << ", new " << newSnap.size() << ")";
    }
  }
  // Run to the end over the old output: the new one.
  Restore(old, c.output);
  ASSERT_EQ(test::Run(std::regex_replace(c.command, std::regex("OUT"), c.output), &log), 0) << log;
  if (c.check) c.check(c.output);
  EXPECT_EQ(Snapshot(c.output, c.timed), newSnap) << c.name << " run to the end over the old output";
  // Not asserted (timing decides): how often each outcome was seen.
  std::printf("%s (%.2f s): old output %d times, new output %d times\n", c.name.c_str(), seconds, sawOld, sawNew);
}

TEST(FaultsCli, SigkillLeavesTheOldOutputOrTheNewNeverAMix) {
  const std::string dir = test::TempDir();
  const std::string s = test::SmoeBinary();
  std::string log;
  const std::string ds = dir + "/ds", proxy = dir + "/proxy.glb";
  ASSERT_EQ(test::Run(s + " capture tiny --rig sphere --inward --count 24 --holdout 3 --res 192x192 --spp 1 --out " + ds, &log), 0)
      << log;
  ASSERT_EQ(test::Run(s + " proxy tiny --ratio 0.5 --out " + proxy, &log), 0) << log;
  // The old outputs, made with other settings than the runs that will replace them.
  const std::string samples = dir + "/samples", model = dir + "/model.smoe", renders = dir + "/renders";
  ASSERT_EQ(test::Run(s + " preprocess " + ds + " --proxy " + proxy + " --block-samples 1024 --out " + samples, &log), 0) << log;
  ASSERT_EQ(test::Run(s + " fit " + samples + " --kernels 24 --max-iters 4 --refine 1 --refine-samples 4000 --threads 1 --out " + model, &log), 0) << log;
  ASSERT_EQ(test::Run(s + " render " + model + " --proxy " + proxy + " --dataset " + ds + " --out " + renders, &log), 0) << log;
  const std::string oldSamples = dir + "/old-samples", oldModel = dir + "/old-model", oldRenders = dir + "/old-renders";
  Restore(samples, oldSamples);
  Restore(renders, oldRenders);
  fs::create_directories(oldModel);
  fs::copy_file(model, oldModel + "/model.smoe");
  fs::copy_file(model + ".fit.json", oldModel + "/model.smoe.fit.json");

  KillAtSeveralPoints({"preprocess", s + " preprocess " + ds + " --proxy " + proxy + " --block-samples 512 --out OUT", samples, {}},
                      oldSamples, dir);
  KillAtSeveralPoints({"render", s + " render " + model + " --proxy " + proxy + " --dataset " + ds + " --split all --res 128x128 --out OUT",
                       renders, {"timing.json"}},
                      oldRenders, dir);
  // fit writes MODEL.smoe, then its log MODEL.smoe.fit.json, each atomically: the model is the
  // old one or the new one; the log may lag behind it, which `smoe info` then reports (the log
  // names its model's checksum).
  const auto logIsOwnOrSaidNotToBe = [&](const std::string& folder) {
    const std::string m = folder + "/model.smoe";
    std::string info;
    ASSERT_EQ(test::Run(s + " info " + m, &info), 0) << info;
    const std::string bytes = ReadFile(m);
    const std::string sum = fmt::format("{:016x}", FastChecksum64(bytes.data(), bytes.size()));
    const auto j = nlohmann::json::parse(ReadFile(m + ".fit.json"));
    if (j.value("model_checksum", std::string()) != sum) {
      EXPECT_NE(info.find("belongs to another fit"), std::string::npos) << info;
    }
  };
  const std::string modelDir = dir + "/model";
  // One short refinement epoch (the default six made this test run for minutes under the sanitizers).
  KillAtSeveralPoints({"fit", s + " fit " + samples + " --kernels 32 --max-iters 4 --final-iters 0 --tol 0 --refine 1 --refine-samples 4000 --threads 1 --out OUT/model.smoe", modelDir,
                       {"model.smoe.fit.json"}, logIsOwnOrSaidNotToBe},
                      oldModel, dir);
}

}  // namespace
}  // namespace smoe
