// The `smoe` command's own behaviour (src/cli/main.cpp), beside what each subcommand does.
#include <gtest/gtest.h>

#include <filesystem>

#include "test_util.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;

// A real SIGINT to a running capture: it stops at its next tile, says why, exits with the
// shell's status for SIGINT (130) and leaves no temporary file. The signal is sent once the
// output folder exists, so the handler (installed before parsing) is in place; `timeout` only
// bounds the test if the interruption did not work (status 137).
TEST(MainCli, SigintStopsARunCleanly) {
  const std::string dir = test::TempDir() + "/set";
  // GNU timeout passes the SIGINT on to smoe and returns smoe's status (--foreground: to smoe
  // alone, not to its process group as well).
  const std::string script = "sh -c 'timeout --foreground -s KILL 120 " + test::SmoeBinary() +
                             " capture still-life --rig sphere --count 4 --res 1024x1024 --spp 64 --out " + dir +
                             " & pid=$!; i=0; while [ ! -d " + dir +
                             "/images ] && [ $i -lt 1200 ]; do sleep 0.05; i=$((i+1)); done; "
                             "sleep 0.2; kill -INT $pid; wait $pid; echo status=$?'";
  std::string out;
  ASSERT_EQ(test::Run(script, &out), 0) << out;
  EXPECT_NE(out.find("status=130"), std::string::npos) << out;
  EXPECT_NE(out.find("smoe: interrupted by SIGINT"), std::string::npos) << out;
  ASSERT_TRUE(fs::is_directory(dir)) << out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

}  // namespace
}  // namespace smoe
