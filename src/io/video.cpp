// ffmpeg behind one file (video.h): spawned with an argument vector, fed PNG bytes on stdin.
#include "smoe/io/video.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>

#include "png.h"

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/interrupt.h"
#include "smoe/io/image.h"

extern char** environ;

namespace smoe {

void VideoParams::Validate() const {
  if (!(fps > 0 && fps <= 240)) throw Error("video frame rate {} must be in (0, 240]", fps);
  if (crf < 0 || crf > 51) throw Error("video quality (x264 CRF) {} must be in [0, 51]", crf);
}

bool HaveFfmpeg() {
  const char* path = std::getenv("PATH");
  if (!path) return false;
  const std::string p = path;
  size_t start = 0;
  while (start <= p.size()) {
    const size_t end = std::min(p.find(':', start), p.size());
    const std::string dir = end > start ? p.substr(start, end - start) : ".";
    if (::access((dir + "/ffmpeg").c_str(), X_OK) == 0) return true;
    start = end + 1;
  }
  return false;
}

namespace {

// Writes all of bytes to fd; false on a broken pipe (ffmpeg stopped reading).
bool WriteAll(int fd, const std::string& bytes) {
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    done += size_t(n);
  }
  return true;
}

std::string LastLine(const std::string& text) {
  std::string t = text;
  while (!t.empty() && (t.back() == '\n' || t.back() == '\r')) t.pop_back();
  const size_t nl = t.find_last_of('\n');
  return nl == std::string::npos ? t : t.substr(nl + 1);
}

}  // namespace

void EncodeMp4(const std::vector<std::string>& frames, const std::string& out, const VideoParams& params) {
  params.Validate();
  if (frames.empty()) throw Error("{}: no frames to encode", out);
  if (LowerExtension(out) != ".mp4") throw Error("video '{}' must end in .mp4", out);
  if (!HaveFfmpeg())
    throw Error("{}: ffmpeg is not installed (scripts/install-deps.sh installs it; or apt-get install ffmpeg)", out);
  // ffmpeg skips a frame it cannot decode and still succeeds: every frame is checked here first
  // (a PNG, all of one size), so none is dropped silently.
  int width = 0, height = 0;
  for (const std::string& f : frames) {
    RequireRegularFile(f);
    if (LowerExtension(f) != ".png") throw Error("{}: video frames must be PNG files", f);
    // Checked here, not by ReadImageInfo's fallback: ffmpeg's PNG pipe takes nothing else, and the
    // fallback would load the OpenImageIO module only to refuse the file.
    if (!IsPngFile(f)) throw Error("{}: not a PNG file (video frames must be PNG files)", f);
    const ImageInfo info = ReadImageInfo(f);
    if (width == 0) width = info.width, height = info.height;
    if (info.width != width || info.height != height)
      throw Error("{}: {}x{}, but the first frame {} is {}x{} (a video's frames share one size)", f, info.width,
                  info.height, frames[0], width, height);
  }
  WriteAtomically(out, [&](const std::string& tmp) {
    const std::string log = tmp + ".log";
    const std::string fps = fmt::format("{}", params.fps), crf = fmt::format("{}", params.crf);
    std::vector<std::string> args = {"ffmpeg", "-nostdin", "-hide_banner", "-loglevel", "error", "-y",
                                     "-f", "image2pipe", "-framerate", fps, "-c:v", "png", "-i", "pipe:0",
                                     "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-crf", crf,
                                     "-pix_fmt", "yuv420p", "-movflags", "+faststart", "-f", "mp4", tmp};
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    int pipeFd[2];
    if (::pipe2(pipeFd, O_CLOEXEC) != 0) throw Error("{}: cannot make a pipe to ffmpeg: {}", out, std::strerror(errno));
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, pipeFd[0], 0);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    pid_t pid = 0;
    const int rc = posix_spawnp(&pid, "ffmpeg", &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    ::close(pipeFd[0]);
    if (rc != 0) {
      ::close(pipeFd[1]);
      throw Error("{}: cannot run ffmpeg: {}", out, std::strerror(rc));
    }
    // A write to a pipe ffmpeg closed must give EPIPE, not kill smoe.
    struct sigaction ignore = {}, old = {};
    ignore.sa_handler = SIG_IGN;
    ::sigaction(SIGPIPE, &ignore, &old);
    std::string failure;
    for (size_t i = 0; i < frames.size() && failure.empty(); ++i) {
      if (InterruptSignal() != 0) {
        failure = "interrupted";
        break;
      }
      if (!WriteAll(pipeFd[1], ReadFile(frames[i]))) failure = fmt::format("ffmpeg stopped reading at frame {}", frames[i]);
    }
    ::close(pipeFd[1]);
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    ::sigaction(SIGPIPE, &old, nullptr);
    std::string message;
    try {
      message = LastLine(ReadFile(log));
    } catch (const Error&) {
    }
    std::remove(log.c_str());
    if (failure == "interrupted") ThrowIfInterrupted();
    if (!failure.empty() || !WIFEXITED(status) || WEXITSTATUS(status) != 0)
      throw Error("{}: ffmpeg failed{}{}", out, failure.empty() ? "" : " (" + failure + ")",
                  message.empty() ? "" : ": " + message);
  });
}

std::string EncodeFolderMp4(const std::string& folder, const std::vector<std::string>& frameStems,
                            const VideoParams& params) {
  namespace fs = std::filesystem;
  std::string dir = fs::path(folder).lexically_normal().string();
  while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
  std::vector<std::string> frames;
  for (const std::string& stem : frameStems) frames.push_back((fs::path(dir) / (stem + ".png")).string());
  const std::string out = dir + ".mp4";
  EncodeMp4(frames, out, params);
  return out;
}

}  // namespace smoe
