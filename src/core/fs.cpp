#include "smoe/core/fs.h"

#include <fcntl.h>  // AT_FDCWD
#include <stdio.h>  // renameat2, RENAME_EXCHANGE (glibc with _GNU_SOURCE, which g++ defines)
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "smoe/core/error.h"
#include "smoe/core/interrupt.h"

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
    // The reason first: removing the temporary file reuses ec.
    const std::string why = fs::is_directory(target) ? "a folder of that name exists" : ec.message();
    fs::remove(tmp, ec);
    throw Error("cannot write '{}': {}", path, why);
  }
}

void BuildFolderAtomically(const std::string& path, const std::string& what,
                           const std::function<bool(const std::string&, bool)>& ours,
                           const std::function<void(const std::string&)>& build) {
  static std::atomic<uint64_t> counter{0};
  std::string norm = fs::path(path).lexically_normal().string();
  while (norm.size() > 1 && norm.back() == '/') norm.pop_back();
  const fs::path target(norm);
  std::error_code ec;
  if (target.filename() == "." || target.filename() == ".." || target.filename().empty())
    throw Error("{} {}: name a folder of its own (not . or ..)", what, path);
  if (fs::exists(target, ec)) {
    if (!fs::is_directory(target, ec)) throw Error("{} {} exists and is not a folder", what, path);
    for (const auto& e : fs::directory_iterator(target, ec)) {
      const std::string name = e.path().filename().string();
      if (!ours(name, e.is_directory(ec)))
        throw Error("{} {} exists and holds '{}', which smoe did not write there: choose a new or empty folder (nothing "
                    "was changed)",
                    what, path, name);
    }
  }
  if (target.has_parent_path()) MakeDirectories(target.parent_path().string());
  const std::string tag = fmt::format("{}-{}", getpid(), counter++);
  const fs::path tmp = target.parent_path() / fmt::format(".{}.tmp{}", target.filename().string(), tag);
  const fs::path old = target.parent_path() / fmt::format(".{}.old{}", target.filename().string(), tag);
  fs::remove_all(tmp, ec);
  MakeDirectories(tmp.string());
  try {
    build(tmp.string());
  } catch (const Interrupted&) {
    fs::remove_all(tmp, ec);
    throw;
  } catch (const Error& e) {
    // Messages name the output as the user gave it, not the hidden folder it was built in.
    fs::remove_all(tmp, ec);
    std::string msg = e.what();
    for (size_t at; (at = msg.find(tmp.string())) != std::string::npos;) msg.replace(at, tmp.string().size(), target.string());
    throw Error(msg);
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
  const bool had = fs::exists(target, ec);
  // Swap the new folder in with one system call (renameat2 RENAME_EXCHANGE, Linux 3.15, glibc
  // 2.28; rename(2)): a SIGKILL at any instant leaves the old folder or the new one under the
  // name, never neither. Where the file system cannot exchange (EINVAL), the old folder is moved
  // aside first, which leaves a window of microseconds without either.
  if (had && renameat2(AT_FDCWD, tmp.c_str(), AT_FDCWD, target.c_str(), RENAME_EXCHANGE) == 0) {
    fs::remove_all(tmp, ec);  // the old folder, now under the temporary name
    return;
  }
  if (had) {
    fs::rename(target, old, ec);
    if (ec) {
      fs::remove_all(tmp, ec);
      throw Error("cannot replace {} {}: {}", what, path, ec.message());
    }
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    const std::string why = ec.message();
    if (had) fs::rename(old, target, ec);  // put the old one back
    fs::remove_all(tmp, ec);
    throw Error("cannot move the new {} into {}: {}", what, path, why);
  }
  if (had) fs::remove_all(old, ec);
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
