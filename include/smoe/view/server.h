#pragma once
/// `smoe view`: an HTTP server (cpp-httplib, src/view/server.cpp only) that serves one
/// self-contained page (src/view/page.cpp) and renders frames on request with the render stage's
/// ViewRenderer (render_views.h), the entry `smoe render` uses.
///   GET /           the page (HTML, CSS and JavaScript; nothing external)
///   GET /cameras    JSON: the data set's cameras (name, split, eye, look_at, up, fov, width,
///                   height, ground_truth), the methods this server can render, the start camera
///   GET /frame?...  one frame (request.h), image/jpeg or image/png, with X-Smoe-Raycast-Ms,
///                   X-Smoe-Shade-Ms, X-Smoe-Render-Ms (the whole render call), X-Smoe-Encode-Ms,
///                   X-Smoe-Kernels-Per-Pixel and X-Smoe-Method headers; a bad request gets 400 and a one-line message, and the server goes on
///   GET /groundtruth?camera=NAME   the data-set image of that camera
/// Frames are rendered one at a time (each uses every worker thread); renderers for another
/// method or cull are made on first use and kept.
#include <functional>
#include <string>
#include <vector>

#include "smoe/render/render_views.h"
#include "smoe/view/request.h"

namespace smoe {

struct ViewParams {
  RenderViewsParams render;         ///< Inputs and the default method (render.method).
  std::vector<NamedCamera> cameras;  ///< The data set's cameras (all splits), for camera=NAME.
  std::vector<std::string> splits;  ///< Per camera: "train" or "test".
  std::vector<std::string> images;  ///< Per camera: its ground-truth image ("" when none).
  std::vector<RenderMethod> methods;  ///< What may be asked for (render.method first).
  std::string bind = "127.0.0.1";
  int port = 8080;                  ///< 0: any free port (the one chosen is passed to onListening).
  ViewLimits limits;
  void Validate() const;
};

/// Serves until Ctrl-C (or SIGTERM): prepares the default renderer, binds, calls
/// onListening(port), then handles requests; returns when interrupted, after the server stopped.
/// Throws smoe::Error when the inputs cannot be read or the address cannot be bound.
void RunViewer(const ViewParams& params, const std::function<void(int port)>& onListening);

/// The page (HTML with its CSS and JavaScript inline).
const std::string& ViewerPage();

}  // namespace smoe
