// The viewer's HTTP server (server.h): cpp-httplib behind this file only.
#include "smoe/view/server.h"

#include <httplib.h>

#include <chrono>
#include <fstream>
#include <map>
#include <mutex>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/interrupt.h"
#include "smoe/io/encode.h"

namespace smoe {
namespace {
using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

nlohmann::json Vec(const Vec3d& v) { return {v.x(), v.y(), v.z()}; }

// Renderers by (method, cull), made on first use; one frame at a time.
class Renderers {
 public:
  explicit Renderers(const ViewParams& p) : p_(p) {}
  ViewRenderer& Get(RenderMethod m, CullMode cull) {
    const auto key = std::make_pair(int(m), m == RenderMethod::Smoe ? int(cull) : 0);
    auto it = made_.find(key);
    if (it != made_.end()) return *it->second;
    RenderViewsParams rp = p_.render;
    rp.method = m;
    rp.smoe.regression.cull = cull;
    if (m == RenderMethod::Ulr || m == RenderMethod::Nearest) {
      rp.input.clear();
      if (rp.training.empty()) rp.training = rp.dataset;
    }
    fmt::print("view: preparing {}{}\n", RenderMethodName(m),
               m == RenderMethod::Smoe ? fmt::format(" (cull {})", CullModeName(cull)) : "");
    auto r = MakeViewRenderer(rp, p_.cameras);
    return *made_.emplace(key, std::move(r)).first->second;
  }
  std::mutex mutex;  ///< Held while a frame is rendered.

 private:
  const ViewParams& p_;
  std::map<std::pair<int, int>, std::unique_ptr<ViewRenderer>> made_;
};

std::vector<std::pair<std::string, std::string>> Query(const httplib::Request& req) {
  return {req.params.begin(), req.params.end()};
}

void Fail(httplib::Response& res, int status, const std::string& message) {
  res.status = status;
  res.set_content(message + "\n", "text/plain; charset=utf-8");
}

}  // namespace

void ViewParams::Validate() const {
  limits.Validate();
  if (port < 0 || port > 65535) throw Error("--port {} must be in [0, 65535] (0: any free port)", port);
  if (methods.empty() || methods.front() != render.method) throw Error("view: the default method must come first");
  if (splits.size() != cameras.size() || images.size() != cameras.size())
    throw Error("view: {} cameras but {} splits and {} images", cameras.size(), splits.size(), images.size());
  render.Validate();
}

void RunViewer(const ViewParams& p, const std::function<void(int)>& onListening) {
  p.Validate();
  Renderers renderers(p);
  renderers.Get(p.render.method, p.render.smoe.regression.cull);  // fail now, not at the first frame
  // The start camera: the first test camera, else the first camera, else one framing the origin.
  nlohmann::json cams = nlohmann::json::array();
  int start = -1;
  for (size_t i = 0; i < p.cameras.size(); ++i) {
    const CameraPose pose = PoseOf(p.cameras[i].camera);
    cams.push_back({{"name", p.cameras[i].name}, {"split", p.splits[i]}, {"eye", Vec(pose.eye)},
                    {"look_at", Vec(pose.lookAt)}, {"up", Vec(pose.up)}, {"fov", pose.fovDeg},
                    {"width", p.cameras[i].camera.width}, {"height", p.cameras[i].camera.height},
                    {"ground_truth", !p.images[i].empty()}});
    if (start < 0 && p.splits[i] == "test") start = int(i);
  }
  if (start < 0 && !p.cameras.empty()) start = 0;
  nlohmann::json methods = nlohmann::json::array();
  for (RenderMethod m : p.methods) methods.push_back(RenderMethodName(m));
  const std::string camerasJson =
      nlohmann::json({{"cameras", cams}, {"methods", methods}, {"start", start},
                      {"max_res", {p.limits.maxWidth, p.limits.maxHeight}}})
          .dump();

  httplib::Server server;
  server.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(ViewerPage(), "text/html; charset=utf-8");
  });
  server.Get("/cameras", [&](const httplib::Request&, httplib::Response& res) {
    res.set_content(camerasJson, "application/json");
  });
  server.Get("/groundtruth", [&](const httplib::Request& req, httplib::Response& res) {
    const std::string name = req.get_param_value("camera");
    for (size_t i = 0; i < p.cameras.size(); ++i) {
      if (p.cameras[i].name != name) continue;
      if (p.images[i].empty()) return Fail(res, 404, fmt::format("camera {} has no ground-truth image", name));
      try {
        const std::string ext = LowerExtension(p.images[i]);
        res.set_content(ReadFile(p.images[i]), ext == ".png" ? "image/png" : ext == ".exr" ? "image/x-exr" : "image/jpeg");
      } catch (const Error& e) {
        Fail(res, 500, e.what());
      }
      return;
    }
    Fail(res, 404, fmt::format("camera: no camera named '{}'", name.substr(0, 64)));
  });
  server.Get("/frame", [&](const httplib::Request& req, httplib::Response& res) {
    FrameRequest fr;
    try {
      fr = ParseFrameRequest(Query(req), p.cameras, p.render.method, p.limits);
      if (std::find(p.methods.begin(), p.methods.end(), fr.method) == p.methods.end())
        throw Error("method: {} is not available from this server's inputs", RenderMethodName(fr.method));
    } catch (const Error& e) {
      return Fail(res, 400, e.what());
    }
    try {
      const std::lock_guard<std::mutex> lock(renderers.mutex);
      ViewRenderer& r = renderers.Get(fr.method, fr.cull);
      size_t index = 0;
      for (size_t i = 0; i < p.cameras.size(); ++i)
        if (p.cameras[i].name == fr.cameraName) index = i;
      const auto r0 = Clock::now();
      const RenderedImage img = r.Render(fr.camera, index);
      const double renderMs = MsSince(r0);  // all of it: buffers and setup besides ray cast and shade
      const auto e0 = Clock::now();
      std::string bytes = fr.format == "png" ? EncodePngRgb(img.width, img.height, img.rgb.data())
                                             : EncodeJpegRgb(img.width, img.height, img.rgb.data(), fr.quality);
      res.set_header("X-Smoe-Raycast-Ms", fmt::format("{:.2f}", img.raycastMs));
      res.set_header("X-Smoe-Shade-Ms", fmt::format("{:.2f}", img.shadeMs));
      res.set_header("X-Smoe-Encode-Ms", fmt::format("{:.2f}", MsSince(e0)));
      res.set_header("X-Smoe-Render-Ms", fmt::format("{:.2f}", renderMs));
      res.set_header("X-Smoe-Kernels-Per-Pixel", fmt::format("{:.1f}", r.KernelsPerPixel(img)));
      res.set_header("X-Smoe-Method", RenderMethodName(fr.method));
      res.set_header("Cache-Control", "no-store");
      res.set_content(std::move(bytes), fr.format == "png" ? "image/png" : "image/jpeg");
    } catch (const Error& e) {
      Fail(res, 500, e.what());
    }
  });
  server.set_keep_alive_max_count(100000);
  // Without TCP_NODELAY a response's last segment waits for the client's delayed ACK (Nagle):
  // 40 ms added to every frame on loopback.
  server.set_tcp_nodelay(true);
  server.set_payload_max_length(1 << 16);  // requests carry no bodies

  if (p.bind != "127.0.0.1" && p.bind != "localhost" && p.bind != "::1")
    Warn("view: listening on {}, not only this machine: anyone who reaches it can render frames", p.bind);
  const int port = p.port == 0 ? server.bind_to_any_port(p.bind) : (server.bind_to_port(p.bind, p.port) ? p.port : -1);
  if (port < 0) throw Error("view: cannot listen on {}:{} (in use, or not an address of this machine?)", p.bind, p.port);
  // Ctrl-C and SIGTERM only record a request (interrupt.h); a watcher turns it into stop().
  bool done = false;
  std::mutex doneMutex;
  std::thread watcher([&] {
    while (true) {
      {
        const std::lock_guard<std::mutex> lock(doneMutex);
        if (done) return;
      }
      if (InterruptSignal() != 0) {
        server.stop();
        return;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  });
  onListening(port);
  const bool ok = server.listen_after_bind();
  {
    const std::lock_guard<std::mutex> lock(doneMutex);
    done = true;
  }
  watcher.join();
  if (!ok && InterruptSignal() == 0) throw Error("view: the server on {}:{} stopped unexpectedly", p.bind, port);
}

}  // namespace smoe
