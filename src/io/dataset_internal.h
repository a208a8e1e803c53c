#pragma once
/// Helpers shared by the data-set readers of src/io (not a public interface).
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "smoe/core/math.h"
#include "smoe/io/dataset.h"

namespace smoe::io_detail {

/// Parses a JSON file; throws smoe::Error naming the file (missing, malformed, not an object).
nlohmann::json ReadJsonObject(const std::string& path);

/// Rigid camera-to-world pose from an affine 4x4 matrix: the rotation is the nearest rotation to
/// the 3x3 part (polar decomposition, which also removes scale), the translation is kept.
/// Throws naming `where` for non-finite, non-affine, singular or mirroring matrices. Sets
/// *scaled when the 3x3 part was not orthonormal (scale or shear), when given.
Mat4d RigidPose(const Mat4d& m, const std::string& where, bool* scaled = nullptr);

/// "FILE frame I ('PATH')" for messages about one frame.
std::string FrameWhere(const std::string& file, int index, const std::string& filePath);

/// NeRF's and 3DGS's split for sets without one: frames 0, N, 2N, ... (in d.frames order) are
/// the test split (and val), the others train; N = 0 (or a single frame) keeps all for training.
void HoldOutEvery(Dataset& d, int every);

/// Parses the IDLab Blender add-on's lightfield.json (already read as `j`) into a data set
/// rooted at the file's folder; does not touch the images.
Dataset ParseLightfield(const nlohmann::json& j, const std::string& file);

/// True when a JSON object is a nerfstudio camera_path.json (camera_path.cpp): a camera_path
/// list and no frames.
bool IsCameraPath(const nlohmann::json& j);
/// Parses a nerfstudio camera_path.json (already read as `j`) into a data set without images.
Dataset ParseCameraPath(const nlohmann::json& j, const std::string& file);

/// A numpy .npy array of floats (llff.cpp has the format): its shape and values in C order.
struct NpyArray {
  std::vector<int64_t> shape;
  std::vector<double> values;
};
/// Reads a little-endian float64 or float32 .npy file; throws naming the file and what is wrong.
NpyArray ReadNpy(const std::string& path);

/// Reads an LLFF folder (llff.cpp); does not read the images' pixels.
Dataset ReadLlff(const std::string& folder, const DatasetOptions& options);

/// True when the folder holds a COLMAP model (sparse/0/ or sparse/ with cameras.bin or .txt).
bool IsColmapFolder(const std::string& folder);
/// Reads a COLMAP folder (colmap.cpp): images/ beside sparse/0/; checks image sizes when the
/// images are there (always with --downscale); does not read the pixels.
Dataset ReadColmap(const std::string& folder, const DatasetOptions& options);

}  // namespace smoe::io_detail
