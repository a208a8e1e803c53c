#include "smoe/io/video.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/io/image.h"
#include "test_util.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;
using test::ErrorOf;

// Frames of an odd size (the encoder pads them to even), a bright square moving right.
std::vector<std::string> Frames(const std::string& dir, int n) {
  std::vector<std::string> paths;
  const int w = 33, h = 17;
  for (int i = 0; i < n; ++i) {
    std::vector<uint8_t> rgb(size_t(w) * h * 3, 20);
    for (int y = 4; y < 12; ++y)
      for (int x = 2 + 3 * i; x < 10 + 3 * i && x < w; ++x)
        for (int c = 0; c < 3; ++c) rgb[(size_t(y) * w + size_t(x)) * 3 + size_t(c)] = 230;
    paths.push_back(dir + fmt::format("/view_{}.png", i));
    WritePng8(paths.back(), w, h, 3, rgb);
  }
  return paths;
}

TEST(Video, EncodesAnMp4FromFramesInTheGivenOrder) {
  ASSERT_TRUE(HaveFfmpeg()) << "ffmpeg is missing: scripts/install-deps.sh installs it";
  const std::string dir = test::TempDir();
  const std::vector<std::string> frames = Frames(dir, 5);
  const std::string out = dir + "/clip.mp4";
  EncodeMp4(frames, out);
  const std::string bytes = ReadFile(out);
  ASSERT_GT(bytes.size(), 100u);
  EXPECT_EQ(bytes.substr(4, 4), "ftyp");  // ISO BMFF: the first box is the file type
  // ffprobe agrees: H.264, padded to 34x18, five frames.
  std::string probe;
  ASSERT_EQ(test::Run("ffprobe -v error -count_frames -select_streams v:0 -show_entries "
                      "stream=codec_name,width,height,nb_read_frames -of csv=p=0 " + out, &probe), 0) << probe;
  EXPECT_EQ(probe, "h264,34,18,5\n");
  // Nothing beside it: no temporary, no ffmpeg log.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.path().extension() != ".png";
  EXPECT_EQ(files, 1);
}

TEST(Video, AFolderOfFramesGivesTheVideoBesideIt) {
  ASSERT_TRUE(HaveFfmpeg()) << "ffmpeg is missing: scripts/install-deps.sh installs it";
  const std::string dir = test::TempDir() + "/RENDERS";
  MakeDirectories(dir);
  Frames(dir, 3);
  const std::string out = EncodeFolderMp4(dir + "//", {"view_2", "view_0"});
  EXPECT_EQ(out, dir + ".mp4");
  std::string probe;
  ASSERT_EQ(test::Run("ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames -of "
                      "csv=p=0 " + out, &probe), 0) << probe;
  EXPECT_EQ(probe, "2\n");
  EXPECT_NE(ErrorOf([&] { EncodeFolderMp4(dir, {"view_9"}); }).find("view_9.png"), std::string::npos);
}

TEST(Video, ErrorsNameTheFrameOrTheOutputAndLeaveNoFile) {
  const std::string dir = test::TempDir();
  std::vector<std::string> frames = Frames(dir, 3);
  const std::string out = dir + "/clip.mp4";
  EXPECT_NE(ErrorOf([&] { EncodeMp4(frames, dir + "/clip.avi"); }).find("must end in .mp4"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { EncodeMp4({}, out); }).find("no frames"), std::string::npos);
  frames.push_back(dir + "/missing.png");
  EXPECT_NE(ErrorOf([&] { EncodeMp4(frames, out); }).find("missing.png"), std::string::npos);
  frames.pop_back();
  // A frame of another size, or not a PNG (ffmpeg would skip it and succeed): refused, named.
  WritePng8(frames[2], 8, 8, 3, std::vector<uint8_t>(8 * 8 * 3, 0));
  std::string e = ErrorOf([&] { EncodeMp4(frames, out); });
  EXPECT_NE(e.find("view_2.png: 8x8, but the first frame"), std::string::npos) << e;
  WriteFileAtomically(frames[1], "not a png");
  e = ErrorOf([&] { EncodeMp4(frames, out); });
  EXPECT_NE(e.find("view_1.png"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(out));
  VideoParams bad;
  bad.fps = 0;
  EXPECT_NE(ErrorOf([&] { EncodeMp4(frames, out, bad); }).find("frame rate"), std::string::npos);
}

TEST(Video, WithoutFfmpegTheMessageSaysHowToGetIt) {
  const std::string empty = test::TempDir();
  const char* old = std::getenv("PATH");
  const std::string saved = old ? old : "";
  setenv("PATH", empty.c_str(), 1);
  EXPECT_FALSE(HaveFfmpeg());
  const std::string e = ErrorOf([&] { EncodeMp4(Frames(empty, 1), empty + "/c.mp4"); });
  setenv("PATH", saved.c_str(), 1);
  EXPECT_NE(e.find("install-deps.sh"), std::string::npos) << e;
}

}  // namespace
}  // namespace smoe
