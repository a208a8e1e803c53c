#pragma once
/// The render stage's library entry: a list of cameras rendered by one method (smoe, points,
/// ulr, nearest) into a folder of <name>.png with one timing.json (PIPELINE.md "smoe render").
/// `smoe render` parses its flags into RenderViewsParams and calls RenderViews; a caller that
/// renders frame by frame (the viewer) makes a ViewRenderer once and calls Render per camera.
///
/// timing.json: {"method", "cull", "threads", "load_ms" (reading the inputs), "build_ms" (BVHs),
///   "size": {"what", "bytes", "training_pixels", "bits_per_pixel", "proxy_bytes", ...},
///   "views": [{"name", "raycast_ms", "shade_ms", "total_ms", "kernels_per_pixel", ...}],
///   "mean": {"raycast_ms", "shade_ms", "total_ms", "kernels_per_pixel"}, "width", "height",
///   "write_ms", plus fields of the method} (the frame time is raycast_ms + shade_ms: loading,
/// building and PNG writing are apart).
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "smoe/core/camera.h"
#include "smoe/io/dataset.h"
#include "smoe/render/camera_rays.h"
#include "smoe/render/points.h"
#include "smoe/render/smoe_render.h"
#include "smoe/render/ulr.h"

namespace smoe {

enum class RenderMethod { Smoe, Points, Ulr, Nearest };
std::string RenderMethodName(RenderMethod m);        ///< "smoe", "points", "ulr", "nearest".
RenderMethod ParseRenderMethod(const std::string& name);  ///< Throws smoe::Error listing the names.

/// A camera and the stem of its output image.
struct NamedCamera {
  std::string name;
  Camera camera;
};

struct RenderViewsParams {
  RenderMethod method = RenderMethod::Smoe;
  std::string input;       ///< MODEL.smoe (smoe) or SAMPLES folder (points).
  std::string proxy;       ///< Proxy scene (file or built-in name): smoe, and ulr / nearest unless depthOracle.
  std::string training;    ///< ulr / nearest: the data set whose train split gives the images.
  /// The data set the cameras come from ("" for cameras of one's own): the depth oracle reads
  /// its views' depth maps (split), the points' default angle its training cameras.
  std::string dataset;
  std::string split = "test";
  DatasetOptions datasetOptions;
  /// The background (display sRGB) declared by the user or the data set; without one the
  /// model's or SAMPLES' estimate is used, or (ulr / nearest) the median of the training pixels
  /// that see nothing.
  std::optional<Vec3f> background;
  SmoeRenderParams smoe;   ///< smoe: culling, Lambertian fallback, tile, raycastOnly (background set here).
  int repeat = 1;          ///< smoe: renders per view; the median frame time is kept (benchmarks).
  UlrParams ulr;           ///< ulr / nearest: k, tile (nearest, depthGeometry and background set here).
  bool depthOracle = false;  ///< ulr / nearest: geometry and visibility from the views' depth maps.
  int jpeg = 0;            ///< ulr / nearest: JPEG-code the training images at this quality first (0: as stored).
  PointsParams points;     ///< points: angleDeg 0 = from the training cameras (1.25 x the widest gap).
  /// Throws smoe::Error naming the setting: inputs the method needs (or must not have), ranges.
  void Validate() const;
};

/// Everything loaded and built once (model, proxy BVH, training views, point cloud), then one
/// camera at a time. Not thread safe (each Render uses all worker threads).
class ViewRenderer {
 public:
  virtual ~ViewRenderer() = default;
  /// Renders one camera; viewIndex names the view of RenderViewsParams::dataset's split for the
  /// depth oracle (ignored otherwise).
  virtual RenderedImage Render(const Camera& camera, size_t viewIndex = 0) = 0;
  /// The view's fields of timing.json beyond name and times (method specific).
  virtual nlohmann::json ViewFields(const RenderedImage& image) const = 0;
  /// Kernels evaluated per hit pixel (smoe; 0 for the others).
  virtual double KernelsPerPixel(const RenderedImage& image) const = 0;
  /// What is wrong with the frame just rendered ("" when nothing), e.g. points: none drawn.
  virtual std::string Warning(const RenderedImage&) const { return {}; }
  /// One line about the views rendered, from their timing.json (smoe render prints it).
  virtual std::string Summary(const nlohmann::json& timing) const = 0;
  /// Further lines worth printing after the views (e.g. pixels the culling bound missed).
  virtual std::vector<std::string> Notes() const { return {}; }
  /// timing.json's fields other than views, mean, width, height and write_ms.
  const nlohmann::json& Header() const { return header_; }
  /// The background the renderer uses.
  Vec3f Background() const { return background_; }

 protected:
  nlohmann::json header_;
  Vec3f background_ = Vec3f::Zero();
};

/// Loads and builds what params.method needs (views: the cameras to be rendered, which the
/// points' default angle and the depth oracle look at). Prints what it estimates (background,
/// angle). Throws smoe::Error naming the file on bad input.
std::unique_ptr<ViewRenderer> MakeViewRenderer(const RenderViewsParams& params, const std::vector<NamedCamera>& views);

struct RenderViewsResult {
  nlohmann::json timing;   ///< What timing.json holds.
  std::string summary;     ///< One line: views, size, method, frame time (smoe render prints it).
  std::vector<std::string> notes;  ///< Further lines worth printing (e.g. the culling bound's misses).
};

/// The views of a data set's split, named by their frames, rescaled to res when given
/// (intrinsics scaled). Throws smoe::Error naming path (the data set as given) when the split
/// has no frames.
std::vector<NamedCamera> SplitViews(const Dataset& ds, const std::string& path, const std::string& split,
                                    const std::optional<std::pair<int, int>>& res = std::nullopt);

/// Throws smoe::Error when outDir is the folder of params' inputs: the images of its data sets
/// (dataset, training) or its INPUT folder (SAMPLES). Reads the data sets that exist.
void RefuseOutOverInputs(const RenderViewsParams& params, const std::string& outDir);

/// True for the entries RenderViews writes into its folder (<name>.png, timing.json, hidden
/// temporaries): BuildFolderAtomically's `ours` for a RENDERS folder.
bool IsRendersEntry(const std::string& name, bool isFolder);

/// Renders every view into outDir (created): <name>.png and timing.json, written as each is
/// complete (callers wanting all-or-nothing build outDir with BuildFolderAtomically).
RenderViewsResult RenderViews(const RenderViewsParams& params, const std::vector<NamedCamera>& views,
                              const std::string& outDir);

}  // namespace smoe
