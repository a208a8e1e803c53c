// smoe eval: per-view PSNR (all pixels and ground-truth foreground) and SSIM, heat maps, contact sheet.
#include "smoe/eval/eval.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <set>
#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/parallel.h"
#include "smoe/core/progress.h"
#include "smoe/eval/metrics.h"
#include "smoe/io/dataset.h"
#include "smoe/io/image.h"

namespace smoe {
namespace fs = std::filesystem;

namespace {

std::vector<uint8_t> ToBytes(const std::vector<float>& v) {
  std::vector<uint8_t> out(v.size());
  for (size_t i = 0; i < v.size(); ++i) out[i] = ToByte(v[i]);
  return out;
}

// Nearest-neighbour resize of an RGB image into a (tw x th) cell of a sheet.
void Blit(const std::vector<uint8_t>& img, int w, int h, std::vector<uint8_t>& sheet, int sheetW, int x0, int y0, int tw,
          int th) {
  for (int y = 0; y < th; ++y)
    for (int x = 0; x < tw; ++x) {
      const int sx = std::min(w - 1, x * w / tw), sy = std::min(h - 1, y * h / th);
      for (int c = 0; c < 3; ++c)
        sheet[(static_cast<size_t>(y0 + y) * sheetW + x0 + x) * 3 + c] = img[(static_cast<size_t>(sy) * w + sx) * 3 + c];
    }
}

std::string Fmt(double v) { return std::isfinite(v) ? fmt::format("{:.2f}", v) : "-"; }

}  // namespace

RenderInfo ReadRenderInfo(const std::string& renders) {
  RenderInfo info;
  const fs::path path = fs::path(renders) / "timing.json";
  if (!fs::exists(path)) return info;
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ReadFile(path.string()));
    info.method = j.value("method", std::string());
    // The ULR / nearest depth oracle stays visibly labelled in every table.
    if (j.value("geometry", std::string()) == "depth-oracle") info.method += " (depth oracle)";
    info.jpegQuality = j.value("jpeg_quality", 0);
    info.cull = j.value("cull", std::string());
    info.width = j.value("width", 0), info.height = j.value("height", 0), info.threads = j.value("threads", 0);
    if (j.contains("mean")) info.frameMs = j["mean"].value("total_ms", 0.0);
    if (j.contains("size")) {
      const auto& z = j["size"];
      info.what = z.value("what", std::string());
      info.bytes = z.value("bytes", int64_t(0));
      info.rawBytes = z.value("raw_bytes", int64_t(0));
      info.proxyBytes = z.value("proxy_bytes", int64_t(0));
      info.trainingPixels = z.value("training_pixels", int64_t(0));
      info.kernels = z.value("kernels", int64_t(0));
      info.bitsPerPixel = info.trainingPixels > 0 ? 8.0 * double(info.bytes) / double(info.trainingPixels) : 0.0;
    }
  } catch (const nlohmann::json::exception& e) {
    throw Error("{}: not a valid timing.json: {}", path.string(), e.what());
  }
  info.present = true;
  return info;
}

void EvalParams::Validate() const {
  if (split != "train" && split != "val" && split != "test" && split != "all")
    throw Error("--split '{}' must be train, val, test or all", split);
  if (thumbnail < 16 || thumbnail > 4096) throw Error("contact-sheet cell width {} must be in [16, 4096]", thumbnail);
  if (match != "stem" && match != "order") throw Error("--match '{}' must be stem or order", match);
  if (sizeBytes < 0) throw Error("--size-bytes must be >= 0 (0 = from RENDERS/timing.json), got {}", sizeBytes);
  for (char c : label)
    if (static_cast<unsigned char>(c) < 0x20 || c == '|')
      throw Error("--label '{}' must not hold control characters or '|' (it becomes a table cell)", label);
}

namespace {
bool IsImageName(const std::string& name) {
  const std::string ext = LowerExtension(name);
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg";
}
// Natural order: runs of digits compare by value (then by length, so "02" and "2" stay apart),
// everything else byte by byte.
bool NaturalLess(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  const auto digit = [](char c) { return c >= '0' && c <= '9'; };
  while (i < a.size() && j < b.size()) {
    if (digit(a[i]) && digit(b[j])) {
      size_t i2 = i, j2 = j;
      while (i2 < a.size() && digit(a[i2])) ++i2;
      while (j2 < b.size() && digit(b[j2])) ++j2;
      size_t za = i, zb = j;  // skip leading zeros for the value comparison
      while (za + 1 < i2 && a[za] == '0') ++za;
      while (zb + 1 < j2 && b[zb] == '0') ++zb;
      if (i2 - za != j2 - zb) return i2 - za < j2 - zb;
      const int c = a.compare(za, i2 - za, b, zb, j2 - zb);
      if (c != 0) return c < 0;
      if (i2 - i != j2 - j) return i2 - i < j2 - j;
      i = i2, j = j2;
    } else {
      if (a[i] != b[j]) return static_cast<unsigned char>(a[i]) < static_cast<unsigned char>(b[j]);
      ++i, ++j;
    }
  }
  return a.size() - i < b.size() - j;
}
}  // namespace

std::vector<std::string> RenderImagesInOrder(const std::string& folder) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(folder)) {
    const std::string name = e.path().filename().string();
    const bool ours = name.size() >= 10 && name.compare(name.size() - 10, 10, "-error.png") == 0;
    if (!e.is_regular_file() || name[0] == '.' || ours || name == "contact-sheet.png" || !IsImageName(name)) continue;
    names.push_back(name);
  }
  std::sort(names.begin(), names.end(), NaturalLess);
  std::vector<std::string> paths;
  for (const std::string& n : names) paths.push_back((fs::path(folder) / n).string());
  return paths;
}

std::string EvalMarkdown(const EvalResult& r) {
  std::string s = fmt::format("Evaluation of `{}` against the {} split of `{}`\n\n", r.renders, r.split, r.dataset);
  s += r.hasFg ? "| view | PSNR (dB) | PSNR fg (dB) | SSIM |\n|---|---|---|---|\n" : "| view | PSNR (dB) | SSIM |\n|---|---|---|\n";
  for (const auto& v : r.views)
    s += r.hasFg ? fmt::format("| {} | {} | {} | {:.4f} |\n", v.name, Fmt(v.psnr), Fmt(v.psnrFg), v.ssim)
                 : fmt::format("| {} | {} | {:.4f} |\n", v.name, Fmt(v.psnr), v.ssim);
  s += r.hasFg ? fmt::format("| **mean** | **{}** | **{}** | **{:.4f}** |\n", Fmt(r.psnr), Fmt(r.psnrFg), r.ssim)
               : fmt::format("| **mean** | **{}** | **{:.4f}** |\n", Fmt(r.psnr), r.ssim);
  const RenderInfo& ri = r.render;
  if (ri.present && ri.bytes > 0)
    s += fmt::format("\nMethod {}: {} {} bytes, {:.3f} bits per training pixel ({} training pixels){}{}.\n", ri.method,
                     ri.what, ri.bytes, ri.bitsPerPixel, ri.trainingPixels,
                     ri.proxyBytes > 0 ? fmt::format(", plus the proxy's {} bytes", ri.proxyBytes) : "",
                     ri.width > 0 ? fmt::format("; {:.1f} ms per frame at {}x{}, {} threads", ri.frameMs, ri.width,
                                                ri.height, ri.threads)
                                  : "");
  return s;
}

EvalResult Evaluate(const std::string& renders, const std::string& datasetPath, const EvalParams& p) {
  p.Validate();
  if (!fs::is_directory(renders)) throw Error("{}: no such RENDERS folder", renders);
  std::string rendersNorm = fs::path(renders).lexically_normal().string();
  while (rendersNorm.size() > 1 && rendersNorm.back() == '/') rendersNorm.pop_back();
  const std::string out = p.out.empty() ? rendersNorm + ".eval" : p.out;
  {
    const fs::path a = fs::weakly_canonical(rendersNorm), b = fs::weakly_canonical(out);
    const auto rel = b.lexically_relative(a);
    if (!rel.empty() && rel.native().rfind("..", 0) != 0)
      throw Error("--out {} lies inside RENDERS {}: eval never writes into RENDERS", out, renders);
  }
  const Dataset ds = ReadDataset(datasetPath, true, p.dataset);
  const std::vector<int> frames = ds.Split(p.split);
  if (frames.empty()) throw Error("{}: the {} split has no views", datasetPath, p.split);
  if (p.split != "train" && p.split != "all") {
    const std::vector<int> train = ds.Split("train");
    const std::set<int> trainSet(train.begin(), train.end());
    size_t seen = 0;
    for (int f : frames) seen += trainSet.count(f);
    if (seen > 0)
      Warn("{}: {} of the {} {} views are also training views: their scores are not of novel views (--holdout-every N "
           "holds out every N-th view)",
           datasetPath, seen, frames.size(), p.split);
  }
  // Pair renders with views (EvalParams::match), then check every render before computing anything.
  std::vector<std::string> renderPaths;
  if (p.match == "order") {
    renderPaths = RenderImagesInOrder(renders);
    if (renderPaths.size() != frames.size())
      throw Error("{}: {} images but the {} split of {} has {} views (--match order pairs them one to one)", renders,
                  renderPaths.size(), p.split, datasetPath, frames.size());
  } else {
    for (int f : frames) {
      const Frame& fr = ds.frames[f];
      std::string path = (fs::path(renders) / (fr.name + ".png")).string();
      for (const char* ext : {".jpg", ".jpeg"})
        if (!fs::exists(path) && fs::exists(fs::path(renders) / (fr.name + ext)))
          path = (fs::path(renders) / (fr.name + ext)).string();
      if (!fs::exists(path))
        throw Error("{}: no render of view '{}' (expected {}; renders named otherwise, like 00000.png, pair with "
                    "--match order)", renders, fr.name, path);
      renderPaths.push_back(path);
    }
  }
  for (size_t i = 0; i < frames.size(); ++i) {
    const Frame& fr = ds.frames[frames[i]];
    const std::string& path = renderPaths[i];
    const ImageInfo info = ReadImageInfo(path);
    if (info.width != fr.camera.width || info.height != fr.camera.height)
      throw Error("{}: {}x{} but the reference {} is {}x{}", path, info.width, info.height, fr.imagePath,
                  fr.camera.width, fr.camera.height);
  }
  EvalResult r;
  // Into a fresh folder swapped in whole at the end (as RENDERS are): a failed or interrupted
  // eval leaves the previous EVAL as it was, never error images of one run beside the summary of
  // another.
  const auto ours = [](const std::string& name, bool folder) {
    const auto ends = [&](const char* t) {
      const size_t n = std::strlen(t);
      return name.size() >= n && name.compare(name.size() - n, n, t) == 0;
    };
    return !folder && (name[0] == '.' || ends("-error.png") || name == "contact-sheet.png" || name == "eval.json" ||
                       name == "eval.md");
  };
  BuildFolderAtomically(out, "EVAL", ours, [&](const std::string& dir) {
    r.split = p.split, r.dataset = datasetPath, r.renders = renders, r.out = out;
    r.label = p.label;
    r.render = ReadRenderInfo(renders);
    if (p.sizeBytes > 0) {
      // Another tool's renders: the size the user gives, per training pixel of this data set.
      RenderInfo& ri = r.render;
      if (!ri.present) ri.method = p.label.empty() ? "external" : p.label;
      ri.present = true;
      ri.what = "given by --size-bytes";
      ri.bytes = p.sizeBytes;
      ri.proxyBytes = 0;
      ri.trainingPixels = 0;
      for (int f : ds.Split("train"))
        ri.trainingPixels += int64_t(ds.frames[size_t(f)].camera.width) * ds.frames[size_t(f)].camera.height;
      ri.bitsPerPixel = ri.trainingPixels > 0 ? 8.0 * double(ri.bytes) / double(ri.trainingPixels) : 0.0;
    }
    r.views.resize(frames.size());
    std::vector<std::vector<uint8_t>> gts(frames.size()), rds(frames.size()), heats(frames.size());
    Progress progress("eval", static_cast<int64_t>(frames.size()));
    // One item per view; an error (or Ctrl-C, which Progress::Add raises) keeps its type.
    ParallelForEach(static_cast<int64_t>(frames.size()), [&](int64_t i) {
      const Frame& fr = ds.frames[frames[i]];
      const FrameImages gt = LoadFrame(ds, frames[i], !fr.depthPath.empty(), !fr.objectIdPath.empty(), !fr.maskPath.empty());
      const int w = gt.width, h = gt.height;
      const ImageF ren = ReadImage(renderPaths[size_t(i)]);
      if (ren.width != w || ren.height != h || ren.channels < 3)
        throw Error("{}: {}x{} with {} channels, the reference is {}x{} RGB", renderPaths[size_t(i)], ren.width,
                    ren.height, ren.channels, w, h);
      std::vector<uint8_t> a = ToBytes(gt.rgb), b(static_cast<size_t>(w) * h * 3);
      for (int64_t px = 0; px < int64_t(w) * h; ++px)
        for (int c = 0; c < 3; ++c) b[3 * px + c] = ToByte(ren.pixels[px * ren.channels + c]);
      // Ground-truth foreground: object IDs, else depth, else the foreground mask (a real
      // capture's), else the image's alpha.
      std::vector<uint8_t> fg;
      if (!gt.objectIds.empty()) {
        fg.resize(gt.objectIds.size());
        for (size_t k = 0; k < fg.size(); ++k) fg[k] = gt.objectIds[k] > 0;
      } else if (!gt.depthMeters.empty()) {
        fg.resize(gt.depthMeters.size());
        for (size_t k = 0; k < fg.size(); ++k) fg[k] = ValidDepth(gt.depthMeters[k]);
      } else if (!gt.mask.empty()) {
        fg = gt.mask;
      } else {
        const ImageF raw = ReadImage(fr.imagePath);
        if (raw.channels == 4) {
          fg.resize(static_cast<size_t>(w) * h);
          for (size_t k = 0; k < fg.size(); ++k) fg[k] = raw.pixels[4 * k + 3] > 0;
        }
      }
      // Pixels outside a fisheye's image circle are outside the image (PIPELINE.md): no metric
      // counts them. A pinhole camera sees every pixel (no mask).
      std::vector<uint8_t> valid;
      if (fr.camera.model != CameraModel::Pinhole) {
        valid.resize(static_cast<size_t>(w) * h);
        for (int y = 0; y < h; ++y)
          for (int x = 0; x < w; ++x)
            valid[size_t(y) * size_t(w) + size_t(x)] = GenerateRay(fr.camera, Vec2d(x + 0.5, y + 0.5)).has_value();
        for (size_t k = 0; k < fg.size(); ++k) fg[k] = fg[k] && valid[k];
      }
      const uint8_t* mask = valid.empty() ? nullptr : valid.data();
      ViewMetrics& v = r.views[i];
      v.name = fr.name;
      v.psnr = Psnr(a.data(), b.data(), w, h, mask);
      v.ssim = Ssim(a.data(), b.data(), w, h, mask);
      v.hasFg = !fg.empty();
      if (v.hasFg) v.psnrFg = Psnr(a.data(), b.data(), w, h, fg.data());
      heats[i] = ErrorHeatMap(a.data(), b.data(), w, h);
      WritePng8((fs::path(dir) / (fr.name + "-error.png")).string(), w, h, 3, heats[i]);
      gts[i] = std::move(a);
      rds[i] = std::move(b);
      progress.Add();
  });
  progress.Done();
  r.hasFg = true;
  int nFg = 0;
  for (const auto& v : r.views) {
    r.psnr += v.psnr, r.ssim += v.ssim;
    r.hasFg = r.hasFg && v.hasFg;
    if (v.hasFg && std::isfinite(v.psnrFg)) r.psnrFg += v.psnrFg, ++nFg;
  }
  const double n = static_cast<double>(r.views.size());
  r.psnr /= n, r.ssim /= n;
  r.psnrFg = nFg > 0 ? r.psnrFg / nFg : std::nan("");
  // Contact sheet: a row per view, ground truth | render | error.
  const int tw = p.thumbnail;
  int sheetH = 0;
  std::vector<int> th(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    const Camera& c = ds.frames[frames[i]].camera;
    th[i] = std::max(1, tw * c.height / c.width);
    sheetH += th[i];
  }
  const int sheetW = 3 * tw;
  std::vector<uint8_t> sheet(static_cast<size_t>(sheetW) * sheetH * 3, 0);
  for (size_t i = 0, y = 0; i < frames.size(); y += th[i], ++i) {
    const Camera& c = ds.frames[frames[i]].camera;
    Blit(gts[i], c.width, c.height, sheet, sheetW, 0, static_cast<int>(y), tw, th[i]);
    Blit(rds[i], c.width, c.height, sheet, sheetW, tw, static_cast<int>(y), tw, th[i]);
    Blit(heats[i], c.width, c.height, sheet, sheetW, 2 * tw, static_cast<int>(y), tw, th[i]);
  }
  WritePng8((fs::path(dir) / "contact-sheet.png").string(), sheetW, sheetH, 3, sheet);
  nlohmann::json j;
  j["split"] = r.split, j["dataset"] = r.dataset, j["renders"] = r.renders, j["match"] = p.match;
  if (!r.label.empty()) j["label"] = r.label;
  j["mean"] = {{"psnr", r.psnr}, {"ssim", r.ssim}};
  if (r.hasFg) j["mean"]["psnr_fg"] = r.psnrFg;
  if (r.render.present) {
    const RenderInfo& ri = r.render;
    j["method"] = ri.method;
    j["frame_ms"] = ri.frameMs;
    if (ri.bytes > 0)
      j["size"] = {{"what", ri.what}, {"bytes", ri.bytes}, {"training_pixels", ri.trainingPixels},
                   {"bits_per_pixel", ri.bitsPerPixel}, {"proxy_bytes", ri.proxyBytes}};
  }
  j["views"] = nlohmann::json::array();
  for (const auto& v : r.views) {
    nlohmann::json jv = {{"name", v.name}, {"render", fs::path(renderPaths[size_t(&v - r.views.data())]).filename().string()},
                         {"psnr", v.psnr}, {"ssim", v.ssim}};
    if (v.hasFg && std::isfinite(v.psnrFg)) jv["psnr_fg"] = v.psnrFg;
    j["views"].push_back(jv);
  }
  WriteFileAtomically((fs::path(dir) / "eval.json").string(), j.dump(2) + "\n");
  WriteFileAtomically((fs::path(dir) / "eval.md").string(), EvalMarkdown(r));
  });
  return r;
}

}  // namespace smoe
