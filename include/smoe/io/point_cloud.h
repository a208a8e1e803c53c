#pragma once
/// A coloured point cloud as binary little-endian PLY: element vertex with float x y z and uchar
/// red green blue, what nerfstudio's ply_file_path (and Open3D, MeshLab, CloudCompare) read.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/core/math.h"

namespace smoe {

/// Writes points and their display-sRGB colours (same count) to path atomically; throws
/// smoe::Error naming path on a count mismatch or a failed write.
void WritePointCloudPly(const std::string& path, const std::vector<Vec3f>& positions,
                        const std::vector<std::array<uint8_t, 3>>& colours, const std::string& comment = "");

}  // namespace smoe
