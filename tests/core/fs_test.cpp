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

// The spill file of out-of-core preprocessing drops what it has read: the ranges read back as
// zeros afterwards (whole 4 KiB blocks are freed, the rest zeroed), the other bytes and the size
// stay.
TEST(Fs, DiscardedRangesReadAsZerosAndTheRestStays) {
  const std::string path = test::TempDir() + "/spill.bin";
  std::string bytes(5 * 4096 + 100, '\0');
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = char(1 + i % 250);
  WriteFileAtomically(path, bytes);
  if (!DiscardFileRanges(path, {{4096, 8192}, {4 * 4096 + 10, 50}}))
    GTEST_SKIP() << "this file system cannot punch holes";
  const std::string after = ReadFile(path);
  ASSERT_EQ(after.size(), bytes.size());
  for (size_t i = 0; i < bytes.size(); ++i) {
    const bool dropped = (i >= 4096 && i < 3 * 4096) || (i >= 4 * 4096 + 10 && i < 4 * 4096 + 60);
    ASSERT_EQ(after[i], dropped ? '\0' : bytes[i]) << "byte " << i;
  }
  EXPECT_FALSE(DiscardFileRanges(test::TempDir() + "/missing.bin", {{0, 10}}));
}

}  // namespace smoe
