// The `smoe` command's own behaviour (src/cli/main.cpp), beside what each subcommand does.
#include <gtest/gtest.h>

#include <filesystem>
#include <vector>

#include "smoe/core/fs.h"
#include "test_util.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;

// A real SIGINT to a running capture: it stops at its next tile, says why, exits with the
// shell's status for SIGINT (130) and leaves no temporary file, and the data set it was
// replacing stays as it was. The signal is sent once the capture's temporary folder has its
// images/ folder, so the handler (installed before parsing) is in place; `timeout` only bounds
// the test if the interruption did not work (status 137).
TEST(MainCli, SigintStopsARunCleanly) {
  const std::string parent = test::TempDir();
  const std::string dir = parent + "/set";
  std::string out;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " capture tiny --rig sphere --inward --count 3 --res 32x32 --spp 1 --out " + dir, &out),
            0)
      << out;
  const std::string before = ReadFile(dir + "/transforms.json");
  // GNU timeout passes the SIGINT on to smoe and returns smoe's status (--foreground: to smoe
  // alone, not to its process group as well).
  const std::string script = "sh -c 'timeout --foreground -s KILL 120 " + test::SmoeBinary() +
                             " capture still-life --rig sphere --count 4 --res 1024x1024 --spp 64 --out " + dir +
                             " & pid=$!; i=0; while [ -z \"$(ls -d " + parent +
                             "/.set.tmp*/images 2>/dev/null)\" ] && [ $i -lt 1200 ]; do sleep 0.05; i=$((i+1)); done; "
                             "sleep 0.2; kill -INT $pid; wait $pid; echo status=$?'";
  ASSERT_EQ(test::Run(script, &out), 0) << out;
  EXPECT_NE(out.find("status=130"), std::string::npos) << out;
  EXPECT_NE(out.find("smoe: interrupted by SIGINT"), std::string::npos) << out;
  EXPECT_EQ(ReadFile(dir + "/transforms.json"), before);
  for (const auto& e : fs::recursive_directory_iterator(parent))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

// Past a file-size limit (ulimit -f, in KiB) every writer fails with a message and status 1,
// never SIGXFSZ (status 153, no word), and leaves neither the final file nor a temporary one:
// every writer (scene export, capture, proxy, rig, preprocess, fit, render, eval).
TEST(MainCli, FileSizeLimitIsAnErrorLikeAFullDisk) {
  const std::string dir = test::TempDir();
  const std::string s = test::SmoeBinary();
  std::string log;
  ASSERT_EQ(test::Run(s + " capture tiny --rig sphere --inward --count 6 --res 48x48 --spp 1 --out " + dir + "/ds", &log), 0)
      << log;
  ASSERT_EQ(test::Run(s + " proxy tiny --ratio 0.5 --out " + dir + "/proxy.glb", &log), 0) << log;
  ASSERT_EQ(test::Run(s + " preprocess " + dir + "/ds --proxy " + dir + "/proxy.glb --out " + dir + "/s0", &log), 0) << log;
  ASSERT_EQ(test::Run(s + " fit " + dir + "/s0 --kernels 16 --max-iters 2 --final-iters 0 --out " + dir + "/m0.smoe", &log), 0)
      << log;
  ASSERT_EQ(test::Run(s + " render " + dir + "/m0.smoe --proxy " + dir + "/proxy.glb --dataset " + dir +
                          "/ds --split train --out " + dir + "/r0",
                      &log),
            0)
      << log;
  struct Case {
    std::string command, output;
    int kib;  // the limit
  };
  // Every writer: each output is larger than its limit.
  for (const Case& c : std::vector<Case>{
           {" scene export still-life " + dir + "/big.glb", dir + "/big.glb", 16},
           {" preprocess " + dir + "/ds --proxy " + dir + "/proxy.glb --out " + dir + "/s", dir + "/s/index.json", 16},
           {" capture tiny --rig sphere --inward --count 4 --res 48x48 --spp 1 --out " + dir + "/ds2", dir + "/ds2", 1},
           {" proxy tiny --ratio 0.5 --out " + dir + "/p2.glb", dir + "/p2.glb", 1},
           {" rig sphere --out " + dir + "/rig.json", dir + "/rig.json", 1},
           {" fit " + dir + "/s0 --kernels 16 --max-iters 2 --final-iters 0 --out " + dir + "/m.smoe", dir + "/m.smoe", 1},
           {" render " + dir + "/m0.smoe --proxy " + dir + "/proxy.glb --dataset " + dir + "/ds --split train --out " + dir + "/r",
            dir + "/r", 1},
           {" eval " + dir + "/r0 --dataset " + dir + "/ds --split train --out " + dir + "/ev", dir + "/ev", 1},
       }) {
    const int status = test::Run("ulimit -f " + std::to_string(c.kib) + " && " + s + c.command, &log);
    EXPECT_EQ(status, 1) << c.command << ": " << log;
    // The writers' messages: "write failed for 'X' (disk full, or a file-size limit?)", or the
    // system's reason (PNG: "cannot write image 'X': File too large (disk full?)").
    EXPECT_TRUE(log.find("write failed") != std::string::npos || log.find("File too large") != std::string::npos)
        << c.command << ": " << log;
    EXPECT_FALSE(fs::exists(c.output)) << c.output;
  }
  for (const auto& e : fs::recursive_directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

}  // namespace
}  // namespace smoe
