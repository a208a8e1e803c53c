#pragma once
// The interface of smoe's OpenImageIO module (libsmoe_oiio.so, built from src/io/oiio/), private
// to the io stage. OpenImageIO 2.4 and the ~260 shared libraries it depends on take ~0.33 s to
// load and relocate, which every smoe process paid at start-up although PNG files (the common
// case) are read and written through libpng (png.h). image.cpp loads the module with dlopen the
// first time a file needs OpenImageIO (EXR and the other formats), so commands that see only
// PNG never load it.
//
// Each entry point returns "" on success or the reason it failed (the caller adds the file's
// name and throws smoe::Error): no exception crosses the module boundary.
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/io/image.h"

namespace smoe {

constexpr int kOiioModuleVersion = 2;

struct OiioModule {
  int version = 0;  ///< kOiioModuleVersion of the module's build.
  std::string (*readInfo)(const std::string& path, ImageInfo& out) = nullptr;
  std::string (*read)(const std::string& path, ImageF& out) = nullptr;
  std::string (*readU16)(const std::string& path, std::vector<uint16_t>& out, int& width, int& height) = nullptr;
  std::string (*readChannels)(const std::string& path, const std::vector<std::string>& names, ImageF& out) = nullptr;
  /// Writes float32 channels as zip-compressed EXR to path (the caller makes it atomic).
  std::string (*writeExr)(const std::string& path, int width, int height, const std::vector<std::string>& names,
                          const std::vector<float>& data) = nullptr;
  /// Writes 8-bit RGB as baseline JPEG of the given quality (1-100) to path.
  std::string (*writeJpeg)(const std::string& path, int width, int height, const std::vector<uint8_t>& rgb,
                           int quality) = nullptr;
};

}  // namespace smoe

/// The module's one exported symbol.
extern "C" const smoe::OiioModule* smoe_oiio_module();
