#pragma once
/// Photo-consistent refinement of a coarse proxy (`smoe proxy COARSE --refine DATASET`): the
/// geometry is made to agree with the training images, so that fidelity depends less on the mesh
/// the user brings.
///
/// 1. Depth per training view, searched in a band around the coarse proxy: for every pixel whose
///    ray hits the proxy at distance t0, the candidates t0 + delta (`steps` offsets evenly in
///    [-band, band]) are scored by the normalised cross-correlation (NCC) of a (2 window + 1)^2
///    luma window with the same window warped from each of the `neighbours` nearest training
///    views (the candidate surface follows the proxy: each window pixel keeps its own t0 plus the
///    same delta; a plane sweep in the band, Collins 1996, "A space-sweep approach to true
///    multi-image matching", with NCC aggregated over views as in Goesele et al. 2006,
///    "Multi-view stereo revisited"). A neighbour votes for a candidate where the candidate point
///    projects into its image and is not behind its own proxy depth by more than the band; the
///    score is the mean of the best half of the votes (robust to the occlusions the proxy
///    misses). A pixel's refined depth is the best candidate, refined by a parabola through its
///    neighbours' scores, when its score is at least `minScore`, it is not at the band's edge,
///    its window has luma contrast (standard deviation at least `minContrast`) and it lies within
///    1.5 steps of the median of the matched pixels in its 5x5 neighbourhood (at least 13 of
///    them); else the proxy's own depth, with weight `proxyWeight`, so that untextured parts stay
///    where the proxy is.
/// 2. Fusion per object (the pixels whose ray hits that object of the proxy): a truncated signed
///    distance field (Curless and Levoy 1996, "A volumetric method for building complex models
///    from range images") on a grid of `resolution` voxels along the object's longest side, over
///    the voxels near a measured point, each voxel projected into every view (nearest pixel),
///    weighted by the pixel's score, truncated at 4 voxels or half the band; the field smoothed by
///    a 3x3x3 binomial filter over the known voxels; the surface is its zero level by surface
///    nets, where the field is known.
/// 3. Each object keeps its path and its first material; the surface is decimated (MakeProxy) to
///    `faces` faces in all, shared among the objects by their fused faces.
/// Deterministic for any thread count: every pixel's search and every voxel's sum depend on that
/// pixel or voxel alone, in a fixed order of views.
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/io/dataset.h"
#include "smoe/scene/scene.h"

namespace smoe {

struct ProxyRefineParams {
  double band = 0;             ///< Search half-width (the data set's units); 0: 2 % of the proxy's bounding-box diagonal.
  int steps = 33;              ///< Depth candidates in [-band, band] (3..257).
  int neighbours = 4;          ///< Views matched against each view (1..16).
  int window = 2;              ///< Half-size of the NCC window (1..5): (2 window + 1)^2 pixels.
  double minScore = 0.6;       ///< NCC below which a pixel keeps the proxy's depth.
  double minContrast = 0.01;   ///< Luma standard deviation below which a window is untextured.
  double proxyWeight = 0.05;   ///< Fusion weight of a pixel that keeps the proxy's depth.
  int resolution = 160;        ///< Fusion voxels along each object's longest side (32..1024).
  int64_t faces = 20000;       ///< Face budget of the refined proxy (0: no decimation).
  std::string split = "train"; ///< The views that are matched and fused.
  void Validate() const;       ///< Throws smoe::Error naming the flag.
};

struct ProxyRefineObject {
  std::string path;
  size_t coarseFaces = 0, faces = 0;
  int64_t pixels = 0;          ///< Training pixels whose ray hits it.
  int64_t refinedPixels = 0;   ///< Of those, pixels whose depth the matching set.
  double meanShift = 0;        ///< Mean |refined - proxy depth| of the refined pixels.
};

struct ProxyRefineResult {
  Scene scene;                 ///< The refined proxy: the coarse one's objects, same order and paths.
  std::vector<ProxyRefineObject> objects;
  double band = 0;             ///< The band used.
  int views = 0;
};

/// Throws smoe::Error naming the data set when the split has fewer than two views or no pixel
/// of it sees the proxy.
ProxyRefineResult RefineProxy(const Scene& coarse, const Dataset& dataset, const ProxyRefineParams& params);

}  // namespace smoe
