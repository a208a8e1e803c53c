#pragma once
/// H.264 MP4 from rendered frames, by the ffmpeg program (Debian's ffmpeg, installed by
/// scripts/install-deps.sh). ffmpeg runs with an argument vector (posix_spawnp, no shell) and
/// reads the PNG files' bytes from a pipe in the order given (image2pipe), so frame names need
/// no pattern and no glob.
#include <string>
#include <vector>

namespace smoe {

struct VideoParams {
  double fps = 30;
  int crf = 18;        ///< x264 constant rate factor: 0 lossless ... 51; 18 is visually lossless.
  void Validate() const;
};

/// True when an executable named ffmpeg is on PATH.
bool HaveFfmpeg();

/// Encodes the PNG frames (all the same size) into out (.mp4, written atomically: a failed or
/// interrupted encode leaves no file). Odd sizes are padded to even (yuv420p needs it). Throws
/// smoe::Error naming the frame or the output, with ffmpeg's last message, on failure.
void EncodeMp4(const std::vector<std::string>& pngFrames, const std::string& out, const VideoParams& params = {});

/// Encodes folder/<stem>.png, in the order of frameStems, into the video beside the folder
/// (FOLDER.mp4; trailing slashes of folder ignored) and returns that path. Throws as EncodeMp4.
std::string EncodeFolderMp4(const std::string& folder, const std::vector<std::string>& frameStems,
                            const VideoParams& params = {});

}  // namespace smoe
