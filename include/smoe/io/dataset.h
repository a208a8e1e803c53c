#pragma once
/// Data sets (PIPELINE.md "Data sets"): our transforms.json, nerfstudio transforms.json,
/// NeRF-synthetic (transforms_{train,val,test}.json), the IDLab Blender add-on's lightfield.json
/// + EXR, LLFF folders (poses_bounds.npy + images/ or images_N/, src/io/llff.cpp) and COLMAP
/// folders (images/ + sparse/0/, src/io/colmap.cpp). A RIG.json is a data set whose images do
/// not exist yet; so is nerfstudio's camera_path.json (src/io/camera_path.cpp). Paths inside a data set are read as written, also outside its folder.
#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "smoe/core/buffer.h"
#include "smoe/core/camera.h"
#include "smoe/core/math.h"

namespace smoe {

enum class DepthType { Planar, Euclidean };
enum class DatasetFormat { Transforms, NerfSynthetic, Lightfield, Llff, Colmap, CameraPath };

struct Frame {
  std::string filePath;        ///< As written in the data set (relative), e.g. "images/0007.png"; for
                               ///< lightfield.json the frame name, e.g. "view_0003f"; NeRF-synthetic
                               ///< keeps its extension-less "./train/r_0" (imagePath adds ".png").
  std::string name;            ///< Output stem: file stem of filePath ("0007", "view_0003f").
  Camera camera;
  std::string imagePath;       ///< Resolved path of the colour image (a lightfield EXR holds RGB and Z).
  std::string depthPath;       ///< Resolved; empty when none. The depth smoe reads.
  /// nerfstudio's copy of the depth, a 16-bit PNG in millimetres (`smoe capture` writes both):
  /// then depth_file_path names it and depth_exr_file_path names depthPath, the exact EXR.
  std::string depthPngPath;
  std::string maskPath;        ///< Resolved; empty when none.
  std::string objectIdPath;    ///< Resolved; empty when none.
};

struct Dataset {
  std::string root;             ///< Folder holding the data set file.
  std::string sourceFile;       ///< transforms.json / lightfield.json path that was read.
  DatasetFormat format = DatasetFormat::Transforms;
  std::vector<Frame> frames;
  std::vector<std::string> trainFiles, valFiles, testFiles;  ///< Frame::filePath values.
  std::optional<Vec3f> background;   ///< Display sRGB in [0,1].
  DepthType depthType = DepthType::Planar;
  double depthUnit = 1.0;            ///< Metres per stored depth unit.
  bool depthUnitGiven = false;       ///< False: 0.001 for PNG depth, 1 for EXR.
  std::vector<std::string> objects;  ///< Object-ID name table (ID i names objects[i]).
  std::string scene;                 ///< Path of the glTF it was rendered from ("" when unknown).
  /// nerfstudio's ply_file_path: a point cloud of the scene (resolved; "" when none). `smoe
  /// capture` writes one from its training views' depth; smoe itself does not read the points.
  std::string plyFilePath;
  nlohmann::json rig;                ///< Rig parameters (null when unknown).
  std::vector<Vec3f> sparsePoints;   ///< Structure-from-motion points (COLMAP points3D), world space.

  /// Frames of a split: "train", "val", "test" or "all". A lightfield.json folder holds one
  /// split (every value selects all frames) unless --holdout-every made one. Throws
  /// smoe::Error for an unknown split name.
  std::vector<int> Split(const std::string& split) const;
};

/// How a data set is read (the commands' --downscale and --holdout-every).
struct DatasetOptions {
  int downscale = 0;      ///< LLFF, COLMAP: read images_N/ and masks_N/ (0: images/ when present,
                          ///< else, for LLFF, the smallest images_N/; 1: images/).
  /// A set without a test split gets one: frames 0, N, 2N, ... (in the data set's order) become
  /// the test split (and val), the others train. -1: the format's rule (8 for LLFF and COLMAP,
  /// NeRF's and 3DGS's; none otherwise); 0: none.
  int holdoutEvery = -1;
  void Validate() const;  ///< Throws smoe::Error naming the flag.
};

/// Reads a data set from a folder (or the file itself): transforms.json, transforms_train.json
/// (+ val/test), or lightfield.json. Checks every frame: pose invertible, image present and of
/// the declared size (rigs: pass requireImages = false). Throws smoe::Error naming file and frame.
/// Poses are made rigid (scale removed, with a warning for transforms.json); a transforms.json
/// without split lists puts every frame in train and leaves val and test empty; a path to one
/// of transforms_{train,val,test}.json reads the whole NeRF-synthetic folder.
Dataset ReadDataset(const std::string& path, bool requireImages = true, const DatasetOptions& options = {});

/// Which files of every frame ReadDataset checks before any work (present, a readable header,
/// the camera's size, the channels a format needs). A command checks the files it will read, so
/// that, say, preprocessing with proxy depth neither needs nor opens the depth maps (EXR headers
/// are read through OpenImageIO, which costs its loading).
struct DatasetFileChecks {
  bool images = true, depth = true, masks = true, objectIds = true;
};
/// ReadDataset with a choice of checks (requireImages = true checks all four kinds, false none).
Dataset ReadDataset(const std::string& path, const DatasetFileChecks& checks, const DatasetOptions& options = {});

/// Writes the data set as our transforms.json (at path, a file) atomically: intrinsics at the
/// top level (per frame where a frame differs), all three split lists, and every path relative
/// to dataset.root (relative paths are written as they are when root is empty). Reading the
/// file back gives the same data set (lightfield frames get file_path "exr/<name>.exr").
void WriteTransforms(const Dataset& dataset, const std::string& path);

/// Depth-map values at or beyond this are no surface: Blender writes 1e10 for the background.
constexpr float kFarDepthMeters = 1e9f;
/// A depth-map value that is a surface: finite, positive and nearer than kFarDepthMeters.
inline bool ValidDepth(float depthMeters) {
  return std::isfinite(depthMeters) && depthMeters > 0 && depthMeters < kFarDepthMeters;
}

/// One frame's pixels, all in display terms.
struct FrameImages {
  int width = 0, height = 0;
  std::vector<float> rgb;           ///< width*height*3, display sRGB in [0,1] (RGBA composited onto the
                                    ///< background, or white when none is declared; EXR converted from linear).
  /// Instead of rgb (then empty), when LoadFrame was asked for bytes and the image is an 8-bit
  /// RGB PNG: its samples as stored, width*height*3; the colour is ByteToFloat() of each.
  UninitVector<uint8_t> rgb8;
  std::vector<float> depthMeters;   ///< Metres, in the data set's depth_type; 0 = no depth; empty when none.
  std::vector<uint8_t> mask;        ///< 1 = use, 0 = ignore; empty when none.
  std::vector<uint16_t> objectIds;  ///< 0 = none, ID + 1 else; empty when none.
};

/// Loads a frame's images; `depth`, `ids`, `mask` select what to read. Throws smoe::Error naming
/// the file and frame for missing files, wrong sizes, negative or non-finite depth (naming the
/// pixel) and object IDs beyond `objects` (Blender's 1e10 background becomes 0). Depth comes from
/// a 16-bit PNG or the EXR channel "Z" (else its only channel); thread safe.
/// strictDepth = false keeps invalid depth values (NaN, inf, negative) as they are for the caller to
/// skip and count (preprocess) instead of throwing. bytes = true fills rgb8 instead of rgb when
/// the image is an 8-bit RGB PNG (opaque, so its colours are the samples as stored).
FrameImages LoadFrame(const Dataset& dataset, int frame, bool depth = true, bool ids = true, bool mask = true,
                      bool strictDepth = true, bool bytes = false);

}  // namespace smoe
