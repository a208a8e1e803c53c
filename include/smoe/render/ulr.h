#pragma once
/// Image-based baselines rendered from the same training views, proxy and cameras as SMoE, so
/// differences come from the representation alone:
///   ulr      unstructured lumigraph rendering (Buehler, Bosse, McMillan, Gortler, Cohen 2001,
///            "Unstructured Lumigraph Rendering", sec. 3): per pixel the proxy hit point x is
///            projected into the training cameras; each camera i that sees x (inside its image and
///            not occluded by the proxy: its ray to x hits nothing closer) gets the penalty
///              p_i = angle(x - eye, x - c_i) + resolutionWeight * max(0, |x - c_i| - |x - eye|) / |x - eye|,
///            the k best with p_i < p_thresh = the (k+1)-th smallest penalty get the smooth weights
///              w_i = (1 - p_i / p_thresh) / p_i, normalised to sum 1 (a camera with p_i = 0 takes all),
///            and their bilinearly sampled colours are blended. Cameras whose projection of x lies
///            within fovMargin pixels of the border are treated as not seeing x (the paper's
///            field-of-view penalty in its hard form).
///   nearest  the colour of the single best visible camera (k = 1, no blending).
/// Depth oracle (--geometry depth, a clearly labelled oracle): the rendered view's own depth map
/// gives x instead of the proxy, and visibility in training camera i is a shadow-map test against
/// camera i's depth map (x is visible when the depth x would have in camera i agrees with the stored
/// depth at x's pixel within depthTolerance, relative). It needs depth for every view and shows how
/// much the approximate proxy costs the baseline.
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/core/camera.h"
#include "smoe/io/dataset.h"
#include "smoe/render/camera_rays.h"
#include "smoe/scene/raycast.h"

namespace smoe {

struct UlrParams {
  int k = 4;
  bool nearest = false;
  double resolutionWeight = 0.1;
  double fovMargin = 0.5;             ///< Pixels.
  Vec3f background = Vec3f::Zero();
  int tileSize = 8;
  bool depthGeometry = false;         ///< The depth oracle: geometry and visibility from depth maps.
  double depthTolerance = 0.01;       ///< Relative depth agreement of the oracle's visibility test.
  void Validate() const;
};

struct TrainingView {
  Camera camera;
  std::vector<float> rgb;             ///< Display sRGB, width * height * 3.
  std::vector<float> depthMeters;     ///< Depth oracle only: metres, 0 = none (width * height).
  bool planarDepth = true;            ///< The depth convention (planar -z, else distance along the ray).
};

/// The training views of a data set split, decoded once (with their depth maps when depth is set;
/// throws smoe::Error naming the frame when one has none).
std::vector<TrainingView> LoadTrainingViews(const Dataset& ds, const std::string& split, bool depth = false);

/// The rendered view's own depth map for the depth oracle (metres in the data set's convention).
struct DepthGeometry {
  const std::vector<float>* depthMeters = nullptr;
  bool planar = true;
};

/// The background of the baselines when neither --background nor the data set gives one: the
/// per-channel median of the training pixels that see no geometry (their pixel-centre ray misses
/// the proxy, or with depth their depth is 0; pixels outside a fisheye's image circle excluded),
/// colours quantised to 16 bits -- the rule by which preprocess estimates the background that
/// SAMPLES and models carry (PIPELINE.md), so every method paints the same colour. Black when
/// every pixel sees something.
Vec3f EstimateBackground(const std::vector<TrainingView>& views, const RayCaster& proxy, bool depth);

/// Blending weights of the training cameras for a point x seen from eye (indices into views and
/// weights summing to 1; empty when no camera sees x).
std::vector<std::pair<int, double>> UlrWeights(const std::vector<TrainingView>& views, const RayCaster& proxy,
                                               const Vec3d& x, const Vec3d& eye, const UlrParams& p);

/// Renders one camera (RenderedImage::visibilityRays counts visibility tests). With
/// p.depthGeometry, oracle must give the camera's depth map (camera.width x camera.height) and the
/// training views must carry theirs; the proxy is not used.
RenderedImage RenderUlr(const std::vector<TrainingView>& views, const RayCaster& proxy, const Camera& camera,
                        const UlrParams& p, const DepthGeometry& oracle = {});

}  // namespace smoe
