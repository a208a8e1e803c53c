#pragma once
/// Atomic output: write to a temporary name in the same folder, then rename, so an
/// interrupted run never leaves a half-written file that looks complete.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace smoe {

/// Calls write(tmpPath) (tmpPath keeps path's extension so format detection works),
/// then renames tmpPath to path. Removes tmpPath if write throws. Creates parent folders.
void WriteAtomically(const std::string& path, const std::function<void(const std::string& tmpPath)>& write);

/// Writes bytes / text to path atomically.
void WriteFileAtomically(const std::string& path, const std::string& bytes);

/// Reads a whole file; throws smoe::Error naming the file when it cannot.
std::string ReadFile(const std::string& path);

/// Creates a folder and its parents; throws smoe::Error naming it on failure.
void MakeDirectories(const std::string& path);

}  // namespace smoe
