#pragma once
/// Atomic output: write to a temporary name in the same folder, then rename, so an
/// interrupted run never leaves a half-written file that looks complete.
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace smoe {

/// Calls write(tmpPath) (tmpPath keeps path's extension so format detection works),
/// then renames tmpPath to path. Removes tmpPath if write throws. Creates parent folders.
void WriteAtomically(const std::string& path, const std::function<void(const std::string& tmpPath)>& write);

/// Writes bytes / text to path atomically.
void WriteFileAtomically(const std::string& path, const std::string& bytes);

/// Reads a whole file; throws smoe::Error naming the file when it cannot.
std::string ReadFile(const std::string& path);
/// Throws smoe::Error naming the file when it does not exist or is not a regular file (a FIFO or
/// a device would block or never end): every reader checks its inputs with it before opening.
void RequireRegularFile(const std::string& path);

/// Builds an output folder so that an existing one stays intact until the new one is complete:
/// checks that path is absent or a folder whose every entry `ours` accepts (else throws
/// smoe::Error naming the first foreign entry, so no user file is ever replaced), calls
/// build(tmp) with a fresh hidden folder beside path, then exchanges tmp and path in one step
/// (renameat2; elsewhere: moves the old folder aside, moves tmp to path) and removes the old one. When build throws (an error, Ctrl-C), tmp is removed
/// and path is untouched. `what` names the output in messages ("RENDERS", "SAMPLES").
void BuildFolderAtomically(const std::string& path, const std::string& what,
                           const std::function<bool(const std::string& name, bool isFolder)>& ours,
                           const std::function<void(const std::string& tmp)>& build);

/// Creates a folder and its parents; throws smoe::Error naming it on failure.
void MakeDirectories(const std::string& path);

/// The path's extension, lower case, with its dot (".png"); empty when it has none.
std::string LowerExtension(const std::string& path);

/// Frees the storage (and the page cache) of byte ranges (offset, length) of a file that will
/// not be read again, keeping its size: reads there give zeros. Only a hint for scratch files
/// (Linux fallocate with FALLOC_FL_PUNCH_HOLE): false, and nothing changed, where the file
/// system or OS cannot do it.
bool DiscardFileRanges(const std::string& path, const std::vector<std::pair<int64_t, int64_t>>& ranges);

}  // namespace smoe
