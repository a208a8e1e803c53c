#include "smoe/core/fs.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "smoe/core/error.h"

namespace smoe {
namespace fs = std::filesystem;

void MakeDirectories(const std::string& path) {
  if (path.empty()) return;
  std::error_code ec;
  fs::create_directories(path, ec);
  if (ec) throw Error("cannot create folder '{}': {}", path, ec.message());
}

void WriteAtomically(const std::string& path, const std::function<void(const std::string&)>& write) {
  static std::atomic<uint64_t> counter{0};
  const fs::path target(path);
  if (target.has_parent_path()) MakeDirectories(target.parent_path().string());
  // Hidden temporary in the same folder (rename is atomic only within a file system);
  // it keeps the extension so that image writers pick the right format.
  const fs::path tmp = target.parent_path() /
                       fmt::format(".{}.tmp{}-{}{}", target.stem().string(), getpid(), counter++, target.extension().string());
  try {
    write(tmp.string());
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
  std::error_code ec;
  fs::rename(tmp, target, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw Error("cannot write '{}': {}", path, ec.message());
  }
}

void WriteFileAtomically(const std::string& path, const std::string& bytes) {
  WriteAtomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw Error("cannot open '{}' for writing", tmp);
    out.write(bytes.data(), std::streamsize(bytes.size()));
    out.close();
    if (!out) throw Error("write failed for '{}' (disk full, or a file-size limit?)", path);
  });
}

void RequireRegularFile(const std::string& path) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) throw Error("cannot open '{}': no such file", path);
  if (!fs::is_regular_file(st))
    throw Error("cannot read '{}': not a regular file ({}); smoe reads only regular files", path,
                fs::is_directory(st) ? "a folder" : fs::is_fifo(st) ? "a FIFO" : fs::is_character_file(st) ? "a character device"
                : fs::is_block_file(st) ? "a block device" : fs::is_socket(st) ? "a socket" : "not a file");
}

std::string ReadFile(const std::string& path) {
  RequireRegularFile(path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open '{}': not readable", path);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string LowerExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

bool DiscardFileRanges(const std::string& path, const std::vector<std::pair<int64_t, int64_t>>& ranges) {
#if defined(__linux__) && defined(FALLOC_FL_PUNCH_HOLE)
  const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) return false;
  bool ok = true;
  for (const auto& [offset, length] : ranges)
    if (length > 0 && ::fallocate(fd, FALLOC_FL_PUNCH_HOLE | FALLOC_FL_KEEP_SIZE, off_t(offset), off_t(length)) != 0) {
      ok = false;
      break;
    }
  ::close(fd);
  return ok;
#else
  (void)path;
  (void)ranges;
  return false;
#endif
}

}  // namespace smoe
