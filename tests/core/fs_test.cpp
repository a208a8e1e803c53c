#include "smoe/core/fs.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "smoe/core/error.h"
#include "test_util.h"

namespace smoe {
namespace fs = std::filesystem;

TEST(Fs, AtomicWriteLeavesNoTemporaryAndKeepsOldFileOnFailure) {
  const std::string dir = test::TempDir();
  const std::string path = dir + "/sub/a.txt";
  WriteFileAtomically(path, "hello");
  EXPECT_EQ(ReadFile(path), "hello");
  EXPECT_THROW(WriteAtomically(path, [](const std::string& tmp) {
                 WriteFileAtomically(tmp, "partial");
                 throw Error("interrupted");
               }),
               Error);
  EXPECT_EQ(ReadFile(path), "hello");
  int n = 0;
  for (auto& e : fs::directory_iterator(dir + "/sub")) { (void)e; ++n; }
  EXPECT_EQ(n, 1);
}

TEST(Fs, ReadMissingFileNamesIt) {
  try {
    ReadFile("/nonexistent/x.bin");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/x.bin"), std::string::npos);
  }
}

}  // namespace smoe
