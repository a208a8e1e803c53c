// smoe view INPUT --proxy PROXY [--dataset DATASET] [--port 8080]: look around a model (or
// SAMPLES, or the ULR baseline) in the browser; view/server.h has the endpoints.
#include <filesystem>

#include <fmt/format.h>

#include "commands.h"
#include "options.h"
#include "smoe/core/error.h"
#include "smoe/core/parallel.h"
#include "smoe/io/dataset.h"
#include "smoe/view/server.h"

namespace smoe::cli {

void AddViewCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "view", "Serve an interactive viewer on http://127.0.0.1:PORT: a model (smoe), SAMPLES (points) or, with "
              "--method ulr, the training views, rendered live by the CPU renderer");
  struct Opts {
    std::string input, proxy, dataset, training, method, cull = "bvh", bind = "127.0.0.1", maxRes = "3840x2160",
                background;
    int port = 8080, threads = 0;
    DatasetOptions datasetOptions;
  };
  static Opts o;
  cmd->add_option("INPUT", o.input, "MODEL.smoe (smoe) or SAMPLES folder (points); none with --method ulr|nearest");
  cmd->add_option("--proxy", o.proxy, "proxy geometry (glTF or mesh) whose object paths match the model's");
  cmd->add_option("--dataset", o.dataset,
                  "data set whose cameras the page lists (test cameras with their ground truth); its training views "
                  "also give ulr and nearest");
  cmd->add_option("--training", o.training, "ulr/nearest: the data set whose train split gives the images (default --dataset)");
  cmd->add_option("--method", o.method, "the method shown first: smoe | points | ulr | nearest (default from INPUT)")
      ->check(CLI::IsMember({"smoe", "points", "ulr", "nearest"}));
  cmd->add_option("--cull", o.cull, "smoe: bvh | object | none (the page switches)")
      ->check(CLI::IsMember({"bvh", "object", "none"}))->capture_default_str();
  cmd->add_option("--port", o.port, "port (0: any free one, printed)")->capture_default_str();
  cmd->add_option("--bind", o.bind, "address to listen on; anything but 127.0.0.1 opens the viewer to the network")
      ->capture_default_str();
  cmd->add_option("--max-res", o.maxRes, "largest frame a client may ask for, WxH")->capture_default_str();
  cmd->add_option("--background", o.background, "colour r,g,b of pixels that see nothing (display sRGB)");
  cmd->add_option("--threads", o.threads, "worker threads (0 = all cores)")->capture_default_str();
  AddDatasetOptions(cmd, o.datasetOptions);
  cmd->callback([] {
    namespace fs = std::filesystem;
    ViewParams vp;
    RenderViewsParams& rp = vp.render;
    std::error_code ec;
    const bool samples = !o.input.empty() && fs::is_directory(o.input, ec);
    rp.method = !o.method.empty() ? ParseRenderMethod(o.method)
                : o.input.empty()  ? RenderMethod::Ulr
                : samples          ? RenderMethod::Points
                                   : RenderMethod::Smoe;
    const bool baseline = rp.method == RenderMethod::Ulr || rp.method == RenderMethod::Nearest;
    rp.input = baseline ? "" : o.input;
    rp.proxy = o.proxy, rp.dataset = o.dataset, rp.training = o.training, rp.split = "test";
    rp.datasetOptions = o.datasetOptions;
    rp.smoe.regression.cull = ParseCullMode(o.cull);
    const auto [mw, mh] = ParseResolution(o.maxRes, "--max-res");
    vp.limits.maxWidth = mw, vp.limits.maxHeight = mh;
    vp.bind = o.bind, vp.port = o.port;
    if (o.threads < 0) throw Error("--threads {} must be >= 0", o.threads);
    // What the inputs allow: the default first, then the baselines when there are training views
    // and a proxy.
    vp.methods = {rp.method};
    if ((!o.training.empty() || !o.dataset.empty()) && !o.proxy.empty())
      for (RenderMethod m : {RenderMethod::Ulr, RenderMethod::Nearest})
        if (m != rp.method) vp.methods.push_back(m);
    if (!o.dataset.empty()) {
      const Dataset ds = ReadDataset(o.dataset, /*requireImages=*/false, o.datasetOptions);
      const std::vector<int> test = ds.Split("test");
      for (size_t i = 0; i < ds.frames.size(); ++i) {
        const Frame& f = ds.frames[i];
        vp.cameras.push_back({f.name, f.camera});
        const bool isTest = std::find(test.begin(), test.end(), int(i)) != test.end();
        vp.splits.push_back(isTest ? "test" : "train");
        vp.images.push_back(fs::is_regular_file(f.imagePath, ec) ? f.imagePath : "");
      }
      if (o.background.empty() && ds.background) rp.background = *ds.background;
    }
    if (!o.background.empty()) rp.background = ParseVec3(o.background, "--background").cast<float>();
    ThreadLimit limit(o.threads);
    RunViewer(vp, [&](int port) {
      fmt::print("view: http://{}:{}/ ({} cameras; {} threads; Ctrl-C stops)\n", o.bind == "0.0.0.0" ? "127.0.0.1" : o.bind,
                 port, vp.cameras.size(), MaxThreads());
      std::fflush(stdout);
    });
    fmt::print("view: stopped\n");
  });
}

}  // namespace smoe::cli
