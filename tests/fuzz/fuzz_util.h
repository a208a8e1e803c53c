#pragma once
/// Shared by the fuzz targets under tests/fuzz/ (one reader each; tests/fuzz/README.md).
///
/// A target is `LLVMFuzzerTestOneInput(data, size)`: libFuzzer calls it (`make fuzz`, a clang
/// build with -fsanitize=fuzzer), and so does replay_main.cpp in the ordinary build, where ctest
/// runs every target over its seed corpus and every reproducer that fuzzing found.
///
/// What counts as a finding: a crash, a sanitizer report, a hang (libFuzzer's -timeout), an
/// exception other than smoe::Error (its message would not name the file and element, which is
/// what every reader promises) and a broken invariant of what a reader returned (Expect), such
/// as a mesh index out of range or a decoded image whose two decoders disagree.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "smoe/core/error.h"

namespace smoe::fuzz {

/// A private folder for this process (under TMPDIR), removed at exit.
const std::string& WorkDir();
/// Writes the bytes to WorkDir()/name (replacing it) and returns the path.
std::string WriteInput(const std::string& name, const uint8_t* data, size_t size);
/// Makes WorkDir()/name an empty folder and returns its path.
std::string FreshFolder(const std::string& name);

/// A broken invariant: prints it and aborts (a finding for libFuzzer and a failure for ctest).
[[noreturn]] void Finding(const std::string& what);
inline void Expect(bool ok, const char* what) {
  if (!ok) Finding(what);
}

/// SMOE_FUZZ_VERBOSE=1: print every rejection (to see which seeds a reader accepts).
bool Verbose();

/// Runs the reader: smoe::Error is the expected answer to bad bytes; anything else is a finding.
template <typename F>
void Guarded(F&& reader) {
  try {
    reader();
    if (Verbose()) std::fprintf(stderr, "accepted\n");
  } catch (const smoe::Error& e) {
    if (Verbose()) std::fprintf(stderr, "rejected: %s\n", e.what());
  } catch (const std::exception& e) {
    Finding(std::string("an exception other than smoe::Error escaped: ") + e.what());
  }
}

}  // namespace smoe::fuzz

namespace smoe {
struct Scene;
struct Dataset;
}  // namespace smoe

namespace smoe::fuzz {
/// What every loaded scene must satisfy: finite vertices, indices, normals, materials and
/// texture sizes consistent, at least one triangle per object.
void CheckScene(const Scene& scene);
/// What every data set ReadDataset returns must satisfy: frames, valid cameras (Validate does
/// not throw), finite centre rays, split lists naming frames.
void CheckDataset(const Dataset& dataset);
/// Tiny PNG views in a folder (created once per process): name0.png ... for data-set targets.
void WriteTinyViews(const std::string& folder, int count, int width, int height);
}  // namespace smoe::fuzz
