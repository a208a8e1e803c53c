// The render stage's library entry (render_views.h): one ViewRenderer per method, one loop that
// renders, writes the PNGs and timing.json.
#include "smoe/render/render_views.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <set>

#include <fmt/format.h>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/parallel.h"
#include "smoe/core/progress.h"
#include "smoe/io/image.h"
#include "smoe/model/model_io.h"
#include "smoe/scene/builtin.h"
#include "smoe/scene/raycast.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// The representation's size for timing.json (smoe eval reports it as rate, PIPELINE.md:
// bits per pixel = 8 x bytes / training pixels). The proxy is counted apart: every proxy-based
// method needs it.
nlohmann::json SizeJson(const std::string& proxy, const std::string& what, int64_t bytes, int64_t trainingPixels) {
  nlohmann::json j = {{"what", what}, {"bytes", bytes}, {"training_pixels", trainingPixels},
                      {"bits_per_pixel", trainingPixels > 0 ? 8.0 * double(bytes) / double(trainingPixels) : 0.0}};
  std::error_code ec;
  if (!proxy.empty() && fs::is_regular_file(proxy, ec)) j["proxy_bytes"] = int64_t(fs::file_size(proxy));
  return j;
}

// SMoE: the model prepared for its culling mode, the proxy's BVH, the object map.
class SmoeRenderer : public ViewRenderer {
 public:
  SmoeRenderer(const RenderViewsParams& p, Clock::time_point t0) : p_(p), rp_(p.smoe) {
    const Model model = ReadModel(p.input);
    proxy_ = LoadSceneArgument(p.proxy);
    background_ = p.background.value_or(model.background);
    rp_.background = background_;
    rp_.Validate();
    const double loadMs = MsSince(t0);
    const auto b0 = Clock::now();
    pm_ = PrepareModel(model, rp_.regression);
    caster_ = std::make_unique<RayCaster>(proxy_);
    std::vector<std::string> names;
    for (const auto& mo : model.objects) names.push_back(mo.name);
    map_ = MatchObjects(proxy_.ObjectNames(), names);
    header_ = {{"views", nlohmann::json::array()}, {"threads", MaxThreads()},
               {"method", rp_.raycastOnly ? "raycast" : "smoe"}, {"cull", CullModeName(rp_.regression.cull)},
               {"load_ms", loadMs}, {"build_ms", MsSince(b0)}, {"repeat", p.repeat}};
    header_["size"] = SizeJson(p.proxy, "MODEL.smoe", int64_t(fs::file_size(p.input)), model.trainingPixels);
    header_["size"]["kernels"] = model.KernelCount();
  }
  RenderedImage Render(const Camera& cam, size_t) override {
    // With repeat N the view is rendered N times (identical images) and the render whose frame
    // time is the median is kept: a steadier measurement on a shared machine.
    std::vector<RenderedImage> runs;
    for (int r = 0; r < p_.repeat; ++r) runs.push_back(RenderSmoe(pm_, *caster_, map_, cam, rp_, &scratch_));
    std::sort(runs.begin(), runs.end(), [](const RenderedImage& a, const RenderedImage& b) {
      return a.raycastMs + a.shadeMs < b.raycastMs + b.shadeMs;
    });
    RenderedImage img = std::move(runs[runs.size() / 2]);
    total_.Add(img.stats);
    return img;
  }
  nlohmann::json ViewFields(const RenderedImage& img) const override {
    // Share of the kernel-pixel evaluations whose expert was skipped as negligible
    // (regression.h): only their log weights were computed.
    const double skippedPairs = double(RegressionStats::kBlockPoints) * double(img.stats.negligibleBlocks);
    const double expertsSkipped = img.stats.kernelEvals > 0 ? skippedPairs / double(img.stats.kernelEvals) : 0.0;
    return {{"hit_pixels", img.hitPixels}, {"exact_pixels", img.stats.exactPoints},
            {"lambertian_pixels", img.stats.lambertianPoints}, {"experts_skipped", expertsSkipped}};
  }
  double KernelsPerPixel(const RenderedImage& img) const override { return img.KernelsPerPixel(); }
  std::string Summary(const nlohmann::json& timing) const override {
    const auto& m = timing["mean"];
    return fmt::format("{} views ({}x{}, smoe, cull {}, {} threads): {:.1f} ms per frame (ray cast {:.1f} + shade "
                       "{:.1f}), {:.1f} kernels per pixel",
                       timing["views"].size(), timing["width"].get<int>(), timing["height"].get<int>(),
                       CullModeName(rp_.regression.cull), MaxThreads(), m["total_ms"].get<double>(),
                       m["raycast_ms"].get<double>(), m["shade_ms"].get<double>(), m["kernels_per_pixel"].get<double>());
  }
  std::vector<std::string> Notes() const override {
    if (total_.exactPoints == 0) return {};
    return {fmt::format("{} pixels needed every kernel of their object (the culling bound did not hold)",
                        total_.exactPoints)};
  }

 private:
  const RenderViewsParams p_;  // a copy: the renderer outlives the caller's params
  SmoeRenderParams rp_;
  Scene proxy_;
  PreparedModel pm_;
  std::unique_ptr<RayCaster> caster_;
  std::vector<int> map_;
  SmoeRenderScratch scratch_;
  RegressionStats total_;
};

// The ULR / nearest-view baselines from the training views (same proxy and cameras).
class BaselineRenderer : public ViewRenderer {
 public:
  BaselineRenderer(const RenderViewsParams& p, Clock::time_point t0) : p_(p), up_(p.ulr) {
    const std::string trainingPath = p.training.empty() ? p.dataset : p.training;
    const Dataset tr = ReadDataset(trainingPath, true, p.datasetOptions);
    const bool oracle = p.depthOracle;
    train_ = LoadTrainingViews(tr, "train", oracle);
    // jpeg Q: the training images as a JPEG data set of quality Q would hold them, so that the
    // baseline is compared with SMoE at the rate of its images (their JPEG bytes are its size).
    if (p.jpeg > 0) {
      std::vector<int64_t> bytes(train_.size(), 0);
      ParallelForEach(int64_t(train_.size()), [&](int64_t i) {
        TrainingView& v = train_[size_t(i)];
        bytes[size_t(i)] = JpegRoundTrip(v.camera.width, v.camera.height, v.rgb, p.jpeg);
      });
      for (int64_t b : bytes) jpegBytes_ += b;
    }
    // The depth oracle reads each rendered view's own depth map (same order as the views).
    if (oracle) {
      const Dataset ds = ReadDataset(p.dataset, true, p.datasetOptions);
      viewPlanar_ = ds.depthType == DepthType::Planar;
      for (int f : ds.Split(p.split)) {
        if (ds.frames[size_t(f)].depthPath.empty())
          throw Error("{}: view '{}' has no depth map: --geometry depth needs the rendered views' depth", p.dataset,
                      ds.frames[size_t(f)].name);
        viewDepth_.push_back(LoadFrame(ds, f, true, false, false));
      }
    }
    // The files' own format names the size (PNG for smoe's captures, JPEG for real photographs).
    fileKind_ = train_.empty() ? "PNG" : fs::path(tr.frames[0].imagePath).extension().string();
    if (!fileKind_.empty() && fileKind_[0] == '.') fileKind_.erase(0, 1);
    for (char& c : fileKind_) c = char(std::toupper(static_cast<unsigned char>(c)));
    if (fileKind_ == "JPG") fileKind_ = "JPEG";
    for (int f : tr.Split("train")) {
      const Frame& fr = tr.frames[size_t(f)];
      if (fs::exists(fr.imagePath)) pngBytes_ += int64_t(fs::file_size(fr.imagePath));
      rawBytes_ += int64_t(fr.camera.width) * fr.camera.height * 3;
    }
    proxy_ = p.proxy.empty() ? Scene{} : LoadSceneArgument(p.proxy);
    const double loadMs = MsSince(t0);
    const auto b0 = Clock::now();
    caster_ = std::make_unique<RayCaster>(proxy_);
    const double buildMs = MsSince(b0);
    up_.depthGeometry = oracle;
    up_.nearest = p.method == RenderMethod::Nearest;
    // PIPELINE.md's background rule for every method: declared, else the median of the
    // training pixels that see nothing (as preprocess estimates it for SAMPLES).
    up_.background = p.background ? *p.background : EstimateBackground(train_, *caster_, oracle);
    if (!p.background)
      fmt::print("render: background ({:.3f}, {:.3f}, {:.3f}), the median of the training pixels that see nothing\n",
                 up_.background[0], up_.background[1], up_.background[2]);
    background_ = up_.background;
    up_.Validate();
    header_ = {{"views", nlohmann::json::array()}, {"threads", MaxThreads()}, {"method", RenderMethodName(p.method)},
               {"cull", "none"}, {"load_ms", loadMs}, {"build_ms", buildMs},
               {"training_views", train_.size()}, {"training_bytes_png", pngBytes_},
               {"training_bytes_raw", rawBytes_}, {"geometry", oracle ? "depth-oracle" : "proxy"}};
    header_["size"] = p.jpeg > 0 ? SizeJson(p.proxy, fmt::format("training images (JPEG q{})", p.jpeg), jpegBytes_, rawBytes_ / 3)
                                 : SizeJson(p.proxy, fmt::format("training images ({})", fileKind_), pngBytes_, rawBytes_ / 3);
    header_["size"]["raw_bytes"] = rawBytes_;
    if (p.jpeg > 0) header_["jpeg_quality"] = p.jpeg, header_["training_bytes_jpeg"] = jpegBytes_;
  }
  RenderedImage Render(const Camera& cam, size_t viewIndex) override {
    DepthGeometry dg;
    if (p_.depthOracle) {
      if (viewIndex >= viewDepth_.size())
        throw Error("{}: the depth oracle has {} views' depth, not view {}", p_.dataset, viewDepth_.size(), viewIndex);
      dg.depthMeters = &viewDepth_[viewIndex].depthMeters, dg.planar = viewPlanar_;
    }
    return RenderUlr(train_, *caster_, cam, up_, dg);
  }
  nlohmann::json ViewFields(const RenderedImage& img) const override {
    return {{"visibility_rays", img.visibilityRays}, {"hit_pixels", img.hitPixels}};
  }
  double KernelsPerPixel(const RenderedImage&) const override { return 0.0; }
  std::string Summary(const nlohmann::json& timing) const override {
    return fmt::format("{} views ({}x{}, {}{}, {} training views: {} bytes as {}, {} raw): {:.1f} ms per frame",
                       timing["views"].size(), timing["width"].get<int>(), timing["height"].get<int>(),
                       RenderMethodName(p_.method),
                       p_.depthOracle ? " with the depth ORACLE (the views' own depth maps, no proxy)" : "", train_.size(),
                       p_.jpeg > 0 ? jpegBytes_ : pngBytes_,
                       p_.jpeg > 0 ? fmt::format("JPEG of quality {}", p_.jpeg) : fileKind_, rawBytes_,
                       timing["mean"]["total_ms"].get<double>());
  }

 private:
  const RenderViewsParams p_;  // a copy: the renderer outlives the caller's params
  UlrParams up_;
  std::vector<TrainingView> train_;
  std::vector<FrameImages> viewDepth_;
  bool viewPlanar_ = true;
  int64_t jpegBytes_ = 0, pngBytes_ = 0, rawBytes_ = 0;
  std::string fileKind_;
  Scene proxy_;
  std::unique_ptr<RayCaster> caster_;
};

// The samples as points (the point viewer), with the default angle from the training cameras.
class PointsRenderer : public ViewRenderer {
 public:
  PointsRenderer(const RenderViewsParams& p, const std::vector<NamedCamera>& views, Clock::time_point t0)
      : pp_(p.points) {
    const SamplesIndex index = ReadSamplesIndex(p.input);
    background_ = p.background.value_or(index.background);
    pp_.background = background_;
    if (pp_.angleDeg == 0) {
      // A sample is drawn when its direction is within the angle of the direction to the viewer:
      // the angle must reach the training camera nearest to each rendered one, or a held-out
      // view between training cameras stays empty.
      Bounds3f b;
      for (const BlockInfo& bi : index.blocks) b.Extend(bi.bounds);
      std::vector<Vec3d> train;
      if (!p.dataset.empty()) {
        const Dataset ds = ReadDataset(p.dataset, /*requireImages=*/false, p.datasetOptions);
        for (int f : ds.Split("train")) train.push_back(ds.frames[size_t(f)].camera.Center());
      }
      double widest = 0;
      const Vec3d c = b.Empty() ? Vec3d(Vec3d::Zero()) : Vec3d(b.Center().cast<double>());
      for (const NamedCamera& v : views) {
        double nearest = kPi;
        const Vec3d a = (v.camera.Center() - c).normalized();
        for (const Vec3d& t : train)
          nearest = std::min(nearest, std::acos(std::clamp(a.dot((t - c).normalized()), -1.0, 1.0)));
        widest = std::max(widest, nearest);
      }
      pp_.angleDeg = train.empty() ? 4.0 : std::clamp(1.25 * widest * 180 / kPi, 2.0, 30.0);
      fmt::print("render: points drawn within {:.1f} degrees of the direction to the viewer{}\n", pp_.angleDeg,
                 train.empty() ? "" : " (1.25 x the widest gap between a rendered and a training camera)");
    }
    pp_.Validate();
    cloud_ = LoadPointCloud(p.input, index, pp_);
    header_ = {{"views", nlohmann::json::array()}, {"threads", MaxThreads()}, {"method", "points"},
               {"cull", "frustum"}, {"load_ms", MsSince(t0)}, {"build_ms", 0.0}};
    int64_t blockBytes = 0;
    for (const auto& e : fs::directory_iterator(p.input))
      if (e.is_regular_file() && e.path().extension() == ".bin") blockBytes += int64_t(e.file_size());
    header_["size"] = SizeJson(p.proxy, "SAMPLES blocks", blockBytes, index.stats.trainingPixels);
  }
  RenderedImage Render(const Camera& cam, size_t) override {
    PointsImage pi = RenderPoints(cloud_, cam, pp_);
    RenderedImage img;
    img.width = pi.width, img.height = pi.height, img.rgb = std::move(pi.rgb);
    img.shadeMs = pi.splatMs;
    last_ = {pi.pointsDrawn, pi.blocksCulled};
    return img;
  }
  nlohmann::json ViewFields(const RenderedImage&) const override {
    return {{"points_drawn", last_.first}, {"blocks_culled", last_.second}};
  }
  double KernelsPerPixel(const RenderedImage&) const override { return 0.0; }
  std::string Warning(const RenderedImage&) const override {
    if (last_.first > 0) return {};
    return fmt::format("no sample lies within {:.1f} degrees of its viewing direction: the image is background only "
                       "(a larger --angle draws more)", pp_.angleDeg);
  }
  std::string Summary(const nlohmann::json& timing) const override {
    return fmt::format("{} views ({}x{}, points) in {:.1f} ms per view", timing["views"].size(),
                       timing["width"].get<int>(), timing["height"].get<int>(), timing["mean"]["shade_ms"].get<double>());
  }

 private:
  PointsParams pp_;
  PointCloud cloud_;
  std::pair<int64_t, int64_t> last_{0, 0};
};

}  // namespace

std::string RenderMethodName(RenderMethod m) {
  switch (m) {
    case RenderMethod::Smoe: return "smoe";
    case RenderMethod::Points: return "points";
    case RenderMethod::Ulr: return "ulr";
    case RenderMethod::Nearest: return "nearest";
  }
  return "?";
}

RenderMethod ParseRenderMethod(const std::string& name) {
  for (RenderMethod m : {RenderMethod::Smoe, RenderMethod::Points, RenderMethod::Ulr, RenderMethod::Nearest})
    if (RenderMethodName(m) == name) return m;
  throw Error("unknown render method '{}' (expected smoe, points, ulr or nearest)", name);
}

void RenderViewsParams::Validate() const {
  const bool baseline = method == RenderMethod::Ulr || method == RenderMethod::Nearest;
  const std::string name = RenderMethodName(method);
  if (input.empty() && !baseline)
    throw Error("render --method {} needs {} as INPUT", name, method == RenderMethod::Points ? "a SAMPLES folder" : "a MODEL.smoe");
  if (!input.empty() && baseline)
    throw Error("render --method {} takes no INPUT: it renders from the training views (--training DATASET)", name);
  if (depthOracle && !baseline) throw Error("--geometry depth is for --method ulr or nearest");
  if (depthOracle && dataset.empty()) throw Error("--geometry depth needs --dataset views (their depth maps)");
  if ((method == RenderMethod::Smoe || (baseline && !depthOracle)) && proxy.empty())
    throw Error("render --method {} needs --proxy PROXY.glb", name);
  if (baseline && training.empty() && dataset.empty())
    throw Error("render --method {} needs --training DATASET (or --dataset, whose train split is used)", name);
  if (repeat < 1 || repeat > 1000) throw Error("--repeat {} must be in [1, 1000]", repeat);
  if (repeat > 1 && method != RenderMethod::Smoe) throw Error("--repeat is for --method smoe, not {}", name);
  if (jpeg != 0 && !baseline) throw Error("--jpeg is for --method ulr or nearest, not {}", name);
  if (jpeg < 0 || jpeg > 100) throw Error("--jpeg {} must be a JPEG quality in [1, 100]", jpeg);
  if (points.angleDeg < 0) throw Error("--angle {} must be >= 0 (0: from the training cameras)", points.angleDeg);
  smoe.Validate();
}

std::unique_ptr<ViewRenderer> MakeViewRenderer(const RenderViewsParams& p, const std::vector<NamedCamera>& views) {
  p.Validate();
  const auto t0 = Clock::now();
  switch (p.method) {
    case RenderMethod::Smoe: return std::make_unique<SmoeRenderer>(p, t0);
    case RenderMethod::Points: return std::make_unique<PointsRenderer>(p, views, t0);
    case RenderMethod::Ulr:
    case RenderMethod::Nearest: return std::make_unique<BaselineRenderer>(p, t0);
  }
  throw Error("unknown render method");
}

std::vector<NamedCamera> SplitViews(const Dataset& ds, const std::string& path, const std::string& split,
                                    const std::optional<std::pair<int, int>>& res) {
  std::vector<NamedCamera> views;
  for (int f : ds.Split(split)) {
    Camera c = ds.frames[size_t(f)].camera;
    if (res) c = Rescaled(c, res->first, res->second);
    views.push_back({ds.frames[size_t(f)].name, c});
  }
  if (views.empty()) throw Error("{}: the {} split has no cameras", path, split);
  return views;
}

void RefuseOutOverInputs(const RenderViewsParams& p, const std::string& outDir) {
  // Renders named like the views would overwrite a data set's images (and eval would then score
  // the ground truth against itself), or mix with a SAMPLES folder.
  std::error_code ec;
  const fs::path out = fs::weakly_canonical(outDir, ec);
  if (ec) return;
  const auto refuse = [&](const fs::path& folder, const std::string& what) {
    std::error_code e;
    if (fs::weakly_canonical(folder, e) == out && !e)
      throw Error("--out {} is the folder of {}: rendering there would overwrite or mix with it; choose another folder",
                  outDir, what);
  };
  for (const std::string& path : {p.dataset, p.training}) {
    if (path.empty() || !fs::exists(path, ec)) continue;
    const Dataset ds = ReadDataset(path, false, p.datasetOptions);
    std::set<std::string> folders;
    for (const Frame& f : ds.frames)
      if (!f.imagePath.empty() && fs::exists(f.imagePath, ec)) folders.insert(fs::path(f.imagePath).parent_path().string());
    for (const std::string& folder : folders) refuse(folder, "the images of the data set " + path);
  }
  if (!p.input.empty() && fs::is_directory(p.input, ec)) refuse(p.input, "the input " + p.input);
}

bool IsRendersEntry(const std::string& name, bool isFolder) {
  return !isFolder && (name == "timing.json" || name[0] == '.' ||
                       (name.size() > 4 && name.compare(name.size() - 4, 4, ".png") == 0));
}

RenderViewsResult RenderViews(const RenderViewsParams& p, const std::vector<NamedCamera>& views, const std::string& outDir) {
  if (views.empty()) throw Error("render: no cameras to render");
  const std::unique_ptr<ViewRenderer> r = MakeViewRenderer(p, views);
  MakeDirectories(outDir);
  RenderViewsResult out;
  nlohmann::json& timing = out.timing;
  timing = r->Header();
  double writeMs = 0, sumRay = 0, sumShade = 0, sumKpp = 0;
  Progress progress("render", int64_t(views.size()));
  for (size_t v = 0; v < views.size(); ++v) {
    const NamedCamera& view = views[v];
    const RenderedImage img = r->Render(view.camera, v);
    if (const std::string w = r->Warning(img); !w.empty()) Warn("view '{}': {}", view.name, w);
    const auto w0 = Clock::now();
    WritePng8((fs::path(outDir) / (view.name + ".png")).string(), img.width, img.height, 3, img.rgb);
    writeMs += MsSince(w0);
    const double kpp = r->KernelsPerPixel(img);
    sumRay += img.raycastMs, sumShade += img.shadeMs, sumKpp += kpp;
    nlohmann::json vj = r->ViewFields(img);
    vj["name"] = view.name, vj["raycast_ms"] = img.raycastMs, vj["shade_ms"] = img.shadeMs;
    vj["total_ms"] = img.raycastMs + img.shadeMs, vj["kernels_per_pixel"] = kpp;
    timing["views"].push_back(std::move(vj));
    progress.Add();
  }
  progress.Done();
  const double n = double(views.size());
  timing["mean"] = {{"raycast_ms", sumRay / n}, {"shade_ms", sumShade / n}, {"total_ms", (sumRay + sumShade) / n},
                    {"kernels_per_pixel", sumKpp / n}};
  timing["width"] = views.front().camera.width;
  timing["height"] = views.front().camera.height;
  timing["write_ms"] = writeMs;
  WriteFileAtomically((fs::path(outDir) / "timing.json").string(), timing.dump(2) + "\n");
  out.summary = r->Summary(timing);
  out.notes = r->Notes();
  return out;
}

}  // namespace smoe
