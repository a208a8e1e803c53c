#pragma once
/// The viewer's frame requests (`smoe view`): GET /frame?eye=X,Y,Z&look_at=X,Y,Z
/// &up=X,Y,Z&fov=DEG&res=WxH&format=jpeg|png&quality=Q&method=M&cull=C, or camera=NAME for a
/// camera of the data set (its own size unless res is given). The client sends cameras and
/// options, never paths; every value is checked as a command-line flag would be, and anything
/// else (an unknown key, a repeated one) is refused, so that a typo never renders a default.
#include <map>
#include <string>
#include <vector>

#include "smoe/core/camera.h"
#include "smoe/model/regression.h"
#include "smoe/render/render_views.h"

namespace smoe {

struct ViewLimits {
  int maxWidth = 3840, maxHeight = 2160;  ///< Largest frame a client may ask for.
  void Validate() const;
};

struct FrameRequest {
  Camera camera;
  std::string cameraName;          ///< camera=NAME: the data-set camera; "" for a free camera.
  std::string format = "jpeg";     ///< jpeg | png.
  int quality = 85;                ///< JPEG quality, 1-100.
  RenderMethod method = RenderMethod::Smoe;
  CullMode cull = CullMode::kBvh;
};

/// The request's parameters (key, value pairs in the order sent; a key may come twice and is
/// then refused). Throws smoe::Error with the message a 400 response carries ("eye: ...").
FrameRequest ParseFrameRequest(const std::vector<std::pair<std::string, std::string>>& query,
                               const std::vector<NamedCamera>& cameras, RenderMethod defaultMethod,
                               const ViewLimits& limits);

/// Eye, look-at point (one unit ahead), up and vertical field of view (degrees) of a camera, the
/// way a client describes it.
struct CameraPose {
  Vec3d eye, lookAt, up;
  double fovDeg = 50;
};
CameraPose PoseOf(const Camera& camera);

}  // namespace smoe
