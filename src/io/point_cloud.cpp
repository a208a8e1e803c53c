// Coloured point clouds as binary PLY (point_cloud.h).
#include "smoe/io/point_cloud.h"

#include <cstring>
#include <fstream>

#include <fmt/format.h>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"

namespace smoe {

void WritePointCloudPly(const std::string& path, const std::vector<Vec3f>& positions,
                        const std::vector<std::array<uint8_t, 3>>& colours, const std::string& comment) {
  if (positions.size() != colours.size())
    throw Error("{}: {} points but {} colours", path, positions.size(), colours.size());
  std::string c = comment;
  for (char& ch : c)
    if (ch == '\n' || ch == '\r') ch = ' ';
  std::string bytes = "ply\nformat binary_little_endian 1.0\n";
  if (!c.empty()) bytes += "comment " + c + "\n";
  bytes += fmt::format("element vertex {}\nproperty float x\nproperty float y\nproperty float z\n"
                       "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
                       positions.size());
  const size_t header = bytes.size();
  bytes.resize(header + positions.size() * 15);
  char* out = bytes.data() + header;
  for (size_t i = 0; i < positions.size(); ++i, out += 15) {
    const float xyz[3] = {positions[i].x(), positions[i].y(), positions[i].z()};
    std::memcpy(out, xyz, 12);  // little-endian IEEE-754 on every target smoe builds for
    std::memcpy(out + 12, colours[i].data(), 3);
  }
  WriteFileAtomically(path, bytes);
}

}  // namespace smoe
