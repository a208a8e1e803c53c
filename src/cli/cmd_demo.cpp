// smoe demo [--out DIR]: the whole pipeline on a built-in scene, as the commands a user would
// type (each is printed and run by this same binary, so the demo exercises exactly the public
// command line), ending with the comparison table, the model size, the render speed and an HTML
// report. Defaults are sized to finish in a few minutes on a 2-core machine.
#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include <fmt/format.h>

#include "commands.h"
#include "options.h"
#include "smoe/core/error.h"
#include "smoe/eval/eval.h"
#include "smoe/scene/builtin.h"

namespace smoe::cli {
namespace fs = std::filesystem;

namespace {

struct DemoParams {
  std::string out = "demo";
  std::string scene;                        ///< Built-in scene; empty = the default (first of `smoe scene list`).
  int views = 80, holdout = 10, spp = 16, maxIters = 100, threads = 0, ulrK = 4;
  std::string res = "192x192";
  std::string kernels = "1024,4096,16384";  ///< Kernel budgets: one SMoE model each, the RD curve; the largest is the main model.
  double proxyRatio = 0.05;
  uint64_t seed = 0;
  std::vector<int> kernelList;

  void Validate() {
    if (views < 2) throw Error("--views {} must be >= 2", views);
    if (holdout < 1) throw Error("--holdout {} must be >= 1 (the demo evaluates on held-out views)", holdout);
    if (spp < 1) throw Error("--spp {} must be >= 1", spp);
    if (maxIters < 1) throw Error("--max-iters {} must be >= 1", maxIters);
    if (threads < 0) throw Error("--threads {} must be >= 0", threads);
    if (!(proxyRatio > 0 && proxyRatio <= 1)) throw Error("--proxy-ratio {} must be in (0, 1]", proxyRatio);
    ParseResolution(res, "--res");
    kernelList.clear();
    std::stringstream ss(kernels);
    for (std::string item; std::getline(ss, item, ',');) {
      char* end = nullptr;
      const long k = std::strtol(item.c_str(), &end, 10);
      if (item.empty() || *end != '\0' || k < 1 || k > (1 << 24))
        throw Error("--kernels '{}': '{}' is not a kernel count in [1, 16777216]", kernels, item);
      kernelList.push_back(int(k));
    }
    if (kernelList.empty()) throw Error("--kernels '{}' names no kernel budget", kernels);
    std::sort(kernelList.begin(), kernelList.end());
    kernelList.erase(std::unique(kernelList.begin(), kernelList.end()), kernelList.end());
    if (!scene.empty()) {
      if (!IsBuiltinScene(scene)) throw Error("--scene '{}' is not a built-in scene (smoe scene list)", scene);
    }
  }
};

std::string Quote(const std::string& s) {
  if (s.find_first_of(" '\"\\$`*?!;&|<>()") == std::string::npos) return s;
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

}  // namespace

void AddDemoCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("demo", "The whole pipeline on a built-in scene (capture, proxy, preprocess, fit, "
                                         "render SMoE and the baselines, evaluate), with a comparison table and an HTML report");
  static DemoParams p;
  cmd->add_option("--out", p.out, "output folder DIR")->capture_default_str();
  cmd->add_option("--scene", p.scene, "built-in scene (default: the first of `smoe scene list`)");
  cmd->add_option("--views", p.views, "training views (inward Fibonacci sphere rig)")->capture_default_str();
  cmd->add_option("--holdout", p.holdout, "held-out test views between the training views")->capture_default_str();
  cmd->add_option("--res", p.res, "view resolution WxH")->capture_default_str();
  cmd->add_option("--spp", p.spp, "capture samples per pixel")->capture_default_str();
  cmd->add_option("--kernels", p.kernels, "kernel budgets, comma separated: one model each (the rate-distortion curve)")
      ->capture_default_str();
  cmd->add_option("--max-iters", p.maxIters, "fit: most EM iterations per model")->capture_default_str();
  cmd->add_option("--proxy-ratio", p.proxyRatio, "proxy: fraction of faces kept by decimation")->capture_default_str();
  cmd->add_option("--ulr-k", p.ulrK, "ulr: cameras blended per pixel")->capture_default_str();
  cmd->add_option("--seed", p.seed, "seed of capture and fit")->capture_default_str();
  cmd->add_option("--threads", p.threads, "worker threads (0 = all cores)")->capture_default_str();
  cmd->callback([] {
    p.Validate();
    const auto t0 = std::chrono::steady_clock::now();
    std::error_code ec;
    const fs::path self = fs::read_symlink("/proc/self/exe", ec);
    if (ec) throw Error("demo: cannot find its own executable (/proc/self/exe): {}", ec.message());
    const std::string scene = p.scene.empty() ? DefaultBuiltinScene() : p.scene;
    const fs::path dir = p.out;
    fs::create_directories(dir / "renders", ec);
    if (ec) throw Error("{}: cannot create the demo folder: {}", p.out, ec.message());
    const std::string th = fmt::format(" --threads {}", p.threads);
    std::vector<std::string> commands;
    auto D = [&](const std::string& name) { return Quote((dir / name).string()); };
    // Runs "smoe ARGS" with this binary; a failing step stops the demo and names the step.
    auto run = [&](const std::string& args) {
      const std::string shown = "smoe " + args;
      fmt::print("\n$ {}\n", shown);
      std::fflush(stdout);
      commands.push_back(shown);
      const int status = std::system((Quote(self.string()) + " " + args).c_str());
      if (status != 0) throw Error("demo: step failed (exit status {}): {}", status, shown);
    };
    auto stepTime = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };

    fmt::print("smoe demo: scene '{}', {} training + {} held-out views at {}, kernel budgets {} -> {}\n", scene, p.views,
               p.holdout, p.res, p.kernels, p.out);
    run(fmt::format("scene export {} {}", scene, D("scene.glb")));
    run(fmt::format("capture {} --rig sphere --inward --count {} --holdout {} --res {} --spp {} --seed {}{} --out {}",
                    D("scene.glb"), p.views, p.holdout, p.res, p.spp, p.seed, th, D("dataset")));
    run(fmt::format("proxy {} --ratio {} --out {}", D("scene.glb"), p.proxyRatio, D("proxy.glb")));
    run(fmt::format("preprocess {} --proxy {}{} --out {}", D("dataset"), D("proxy.glb"), th, D("samples")));
    std::vector<std::string> renders;
    for (int k : p.kernelList) {
      const std::string model = D(fmt::format("model-{}.smoe", k)), out = (dir / fmt::format("renders/smoe-{}", k)).string();
      run(fmt::format("fit {} --kernels {} --max-iters {} --seed {}{} --quiet --out {}", D("samples"), k, p.maxIters, p.seed,
                      th, model));
      run(fmt::format("render {} --proxy {} --dataset {} --split test{} --out {}", model, D("proxy.glb"), D("dataset"), th, Quote(out)));
      renders.push_back(out);
    }
    for (const char* method : {"ulr", "nearest"}) {
      const std::string out = (dir / "renders" / method).string();
      run(fmt::format("render --method {} --ulr-k {} --proxy {} --dataset {} --split test{} --out {}", method, p.ulrK,
                      D("proxy.glb"), D("dataset"), th, Quote(out)));
      renders.push_back(out);
    }
    // The clearly labelled oracle: ULR with the views' own depth maps instead of the proxy.
    run(fmt::format("render --method ulr --geometry depth --ulr-k {} --dataset {} --split test{} --out {}", p.ulrK,
                    D("dataset"), th, D("renders/ulr-depth-oracle")));
    renders.push_back((dir / "renders" / "ulr-depth-oracle").string());
    run(fmt::format("render {} --method points --dataset {} --split test{} --out {}", D("samples"), D("dataset"), th,
                    D("renders/points")));
    renders.push_back((dir / "renders" / "points").string());
    // Evaluation runs in this process (the same function `smoe eval` calls) so the report and
    // the table use the results directly; the equivalent command is recorded.
    std::string evalCmd = "smoe eval";
    for (const auto& r : renders) evalCmd += " " + Quote(r);
    evalCmd += fmt::format(" --dataset {} --split test --out {}", D("dataset"), D("eval"));
    fmt::print("\n$ {}\n", evalCmd);
    commands.push_back(evalCmd);
    std::vector<EvalResult> results;
    for (const auto& r : renders) {
      EvalParams ep;
      ep.out = (dir / "eval" / fs::path(r).filename()).string();
      results.push_back(Evaluate(r, (dir / "dataset").string(), ep));
      fmt::print("eval: {}: PSNR {:.2f} dB, SSIM {:.4f}\n", fs::path(r).filename().string(), results.back().psnr,
                 results.back().ssim);
    }
    WriteComparison(results, (dir / "eval").string());
    const double seconds = stepTime();
    const EvalResult& main = results[p.kernelList.size() - 1];
    ReportParams rp;
    rp.title = fmt::format("smoe demo: built-in scene '{}'", scene);
    rp.rdSvg = (dir / "eval" / "rd.svg").string();
    rp.commands = commands;
    rp.facts = {{"scene", scene},
                {"views", fmt::format("{} training + {} held-out, {}, {} spp (inward Fibonacci sphere)", p.views, p.holdout,
                                      p.res, p.spp)},
                {"proxy", fmt::format("quadric decimation to {} of the faces", p.proxyRatio)},
                {"main model", fmt::format("{} kernels, {} bytes, {:.3f} bits per training pixel", main.render.kernels,
                                           main.render.bytes, main.render.bitsPerPixel)},
                {"render speed", fmt::format("{:.1f} ms per frame at {}x{} with {} threads (bvh culling)", main.render.frameMs,
                                             main.render.width, main.render.height, main.render.threads)},
                {"demo wall time", fmt::format("{:.0f} s", seconds)}};
    const std::string report = (dir / "report.html").string();
    WriteHtmlReport(report, results, rp);
    fmt::print("\n== smoe demo: scene '{}', held-out views ({}), {:.0f} s\n\n{}", scene, p.res, seconds,
               ComparisonMarkdown(results));
    fmt::print("\nmodel {}: {} kernels, {} bytes ({:.3f} bits per training pixel); render {:.1f} ms per frame at {}x{}, {} "
               "threads\nreport: {}\n",
               (dir / fmt::format("model-{}.smoe", p.kernelList.back())).string(), main.render.kernels, main.render.bytes,
               main.render.bitsPerPixel, main.render.frameMs, main.render.width, main.render.height, main.render.threads,
               fs::absolute(report).lexically_normal().string());
  });
}

}  // namespace smoe::cli
