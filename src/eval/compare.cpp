// Several evaluations side by side: the comparison table and the rate-distortion plot (SVG).
#include <algorithm>
#include <cmath>
#include <filesystem>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/eval/eval.h"

namespace smoe {
namespace fs = std::filesystem;

namespace {

std::string Num(double v, int digits) { return std::isfinite(v) ? fmt::format("{:.{}f}", v, digits) : "-"; }

std::string Escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else if (c == '"') o += "&quot;";
    else o += c;
  }
  return o;
}

// Tick positions for [lo, hi] with a step of 1, 2 or 5 times a power of ten (about 5 ticks).
std::vector<double> LinearTicks(double lo, double hi) {
  const double raw = (hi - lo) / 5;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  double step = p;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw) { step = m * p; break; }
  std::vector<double> t;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) t.push_back(v);
  return t;
}

}  // namespace

std::string RendersLabel(const EvalResult& r) {
  if (!r.label.empty()) return r.label;
  std::string s = fs::path(r.renders).lexically_normal().string();
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  return fs::path(s).filename().string();
}

std::vector<std::vector<std::string>> ComparisonCells(const std::vector<EvalResult>& results) {
  std::vector<std::vector<std::string>> rows = {{"renders", "method", "size of", "bytes", "bits per training pixel", "PSNR (dB)",
                                                 "PSNR fg (dB)", "SSIM", "ms per frame"}};
  for (const auto& r : results) {
    const RenderInfo& ri = r.render;
    const bool sized = ri.present && ri.bytes > 0;
    std::string method = ri.present ? ri.method : "?";
    if (ri.kernels > 0) method += fmt::format(" ({} kernels)", ri.kernels);
    if (ri.jpegQuality > 0) method += fmt::format(" (JPEG q{})", ri.jpegQuality);
    rows.push_back({RendersLabel(r), method, sized ? ri.what : "-", sized ? std::to_string(ri.bytes) : "-",
                    sized ? Num(ri.bitsPerPixel, 3) : "-", Num(r.psnr, 2), r.hasFg ? Num(r.psnrFg, 2) : "-", Num(r.ssim, 4),
                    ri.present && ri.width > 0 ? fmt::format("{:.1f} ({}x{}, {} threads)", ri.frameMs, ri.width, ri.height, ri.threads) : "-"});
  }
  return rows;
}

std::string ComparisonMarkdown(const std::vector<EvalResult>& results) {
  const auto rows = ComparisonCells(results);
  std::string s;
  for (size_t i = 0; i < rows.size(); ++i) {
    for (const auto& c : rows[i]) s += "| " + c + " ";
    s += "|\n";
    if (i == 0) {
      for (size_t c = 0; c < rows[0].size(); ++c) s += "|---";
      s += "|\n";
    }
  }
  return s;
}

std::string RdPlotSvg(const std::vector<EvalResult>& results, const std::string& title) {
  struct Pt {
    double x, y;
    std::string label;
  };
  // Curves: SMoE's, and one per baseline run on JPEG-coded views; the others are points.
  struct Curve {
    std::string key, legend, colour;
    std::vector<Pt> pts;
  };
  std::vector<Curve> curves = {{"smoe", "SMoE (labels: kernels)", "#1f77b4", {}}};
  std::vector<Pt> others;
  bool fg = !results.empty();
  for (const auto& r : results) fg = fg && r.hasFg && std::isfinite(r.psnrFg);
  for (const auto& r : results) {
    const double y = fg ? r.psnrFg : r.psnr;
    if (!r.render.present || r.render.bytes <= 0 || !(r.render.bitsPerPixel > 0) || !std::isfinite(y)) continue;
    Pt p{r.render.bitsPerPixel, y, RendersLabel(r)};
    if (r.render.method == "smoe") {
      p.label = r.render.kernels > 0 ? fmt::format("{}", r.render.kernels) : p.label;
      curves[0].pts.push_back(p);
    } else if (r.render.jpegQuality > 0) {
      const std::string key = r.render.method + " jpeg";
      auto it = std::find_if(curves.begin(), curves.end(), [&](const Curve& c) { return c.key == key; });
      if (it == curves.end()) {
        static const char* kColours[] = {"#2ca02c", "#ff7f0e", "#9467bd", "#8c564b"};
        curves.push_back({key, r.render.method + " on JPEG-coded views (labels: quality)",
                          kColours[(curves.size() - 1) % 4], {}});
        it = curves.end() - 1;
      }
      p.label = fmt::format("q{}", r.render.jpegQuality);
      it->pts.push_back(p);
    } else {
      p.label = r.render.method;
      others.push_back(p);
    }
  }
  for (Curve& c : curves)
    std::sort(c.pts.begin(), c.pts.end(), [](const Pt& a, const Pt& b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
  constexpr int W = 640, H = 420, L = 64, R = 24, T = 40, B = 56;
  std::string s = fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" viewBox=\"0 0 {} {}\" "
      "font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"{}\" height=\"{}\" fill=\"white\"/>\n"
      "<text x=\"{}\" y=\"22\" text-anchor=\"middle\" font-size=\"14\">{}</text>\n",
      W, H, W, H, W, H, W / 2, Escape(title));
  std::vector<Pt> all = others;
  for (const Curve& c : curves) all.insert(all.end(), c.pts.begin(), c.pts.end());
  if (all.empty()) {
    s += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">no renders with a size (timing.json)</text>\n</svg>\n",
                     W / 2, H / 2);
    return s;
  }
  double x0 = all[0].x, x1 = all[0].x, y0 = all[0].y, y1 = all[0].y;
  for (const auto& p : all) x0 = std::min(x0, p.x), x1 = std::max(x1, p.x), y0 = std::min(y0, p.y), y1 = std::max(y1, p.y);
  // Rates span decades (a few hundred kernels to raw images): log axis when they do.
  const bool logX = x1 / x0 > 8;
  double lx0, lx1;
  if (logX) {
    lx0 = std::floor(std::log10(x0) * 2) / 2, lx1 = std::ceil(std::log10(x1) * 2) / 2;
  } else {
    const double pad = std::max(0.05 * (x1 - x0), 0.05 * x1);
    lx0 = std::max(0.0, x0 - pad), lx1 = x1 + pad;
  }
  if (lx1 <= lx0) lx1 = lx0 + 1;
  const double ypad = std::max(0.5, 0.08 * (y1 - y0));
  // More room above: stacked baseline labels grow upwards.
  double ly0 = std::floor(y0 - ypad), ly1 = std::ceil(y1 + std::max(1.0, 0.12 * (y1 - y0)));
  auto X = [&](double v) { return L + (W - L - R) * ((logX ? std::log10(v) : v) - lx0) / (lx1 - lx0); };
  auto Y = [&](double v) { return H - B - (H - T - B) * (v - ly0) / (ly1 - ly0); };
  // Axes, grid and ticks.
  s += fmt::format("<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#444\"/>\n", L, T, W - L - R, H - T - B);
  for (double v : LinearTicks(ly0, ly1)) {
    const double y = Y(v);
    s += fmt::format("<line x1=\"{}\" y1=\"{:.1f}\" x2=\"{}\" y2=\"{:.1f}\" stroke=\"#ddd\"/>\n", L, y, W - R, y);
    s += fmt::format("<text x=\"{}\" y=\"{:.1f}\" text-anchor=\"end\">{:g}</text>\n", L - 6, y + 4, v);
  }
  std::vector<double> xt;
  if (logX) {
    for (int e = int(std::floor(lx0)); e <= int(std::ceil(lx1)); ++e)
      for (double m : {1.0, 2.0, 5.0}) {
        const double v = m * std::pow(10.0, e);
        if (std::log10(v) >= lx0 - 1e-9 && std::log10(v) <= lx1 + 1e-9) xt.push_back(v);
      }
  } else {
    xt = LinearTicks(lx0, lx1);
  }
  for (double v : xt) {
    const double x = X(v);
    s += fmt::format("<line x1=\"{:.1f}\" y1=\"{}\" x2=\"{:.1f}\" y2=\"{}\" stroke=\"#ddd\"/>\n", x, T, x, H - B);
    s += fmt::format("<text x=\"{:.1f}\" y=\"{}\" text-anchor=\"middle\">{:g}</text>\n", x, H - B + 16, v);
  }
  s += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">bits per training pixel{}</text>\n", (L + W - R) / 2,
                   H - 14, logX ? " (log scale)" : "");
  s += fmt::format("<text transform=\"translate(18 {}) rotate(-90)\" text-anchor=\"middle\">{} (dB), held-out views</text>\n",
                   (T + H - B) / 2, fg ? "foreground PSNR" : "PSNR");
  // The curves, each point labelled; the other baselines as squares.
  int legend = 0;
  for (const Curve& c : curves) {
    if (c.pts.empty()) continue;
    s += fmt::format("<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"2\" points=\"", c.colour);
    for (const auto& p : c.pts) s += fmt::format("{:.1f},{:.1f} ", X(p.x), Y(p.y));
    s += "\"/>\n";
    for (const auto& p : c.pts)
      s += fmt::format("<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"4\" fill=\"{}\"/><text x=\"{:.1f}\" y=\"{:.1f}\" "
                       "fill=\"{}\">{}</text>\n",
                       X(p.x), Y(p.y), c.colour, X(p.x) + 6, Y(p.y) + 14, c.colour, Escape(p.label));
    s += fmt::format("<text x=\"{}\" y=\"{}\" fill=\"{}\">{}</text>\n", L + 10, T + 18 + 16 * legend++, c.colour,
                     Escape(c.legend));
  }
  // Baseline labels go to the left of their squares (the curves' labels sit below right of their
  // points); baselines at almost the same place (ulr, nearest and the oracle share the training
  // images' rate) stack their labels upwards, one line each, so all stay readable.
  std::vector<std::pair<double, double>> placed;
  for (const auto& p : others) {
    int crowd = 0;
    for (const auto& [qx, qy] : placed) crowd += std::abs(qx - X(p.x)) < 60 && std::abs(qy - Y(p.y)) < 30;
    placed.push_back({X(p.x), Y(p.y)});
    s += fmt::format("<rect x=\"{:.1f}\" y=\"{:.1f}\" width=\"8\" height=\"8\" fill=\"#d62728\"/><text x=\"{:.1f}\" "
                     "y=\"{:.1f}\" fill=\"#d62728\" text-anchor=\"end\">{}</text>\n",
                     X(p.x) - 4, Y(p.y) - 4, X(p.x) - 8, Y(p.y) + 4 - 14 * crowd, Escape(p.label));
  }
  if (!others.empty())
    s += fmt::format("<text x=\"{}\" y=\"{}\" fill=\"#d62728\">baselines</text>\n", L + 10, T + 18 + 16 * legend);
  s += "</svg>\n";
  return s;
}

void WriteComparison(const std::vector<EvalResult>& results, const std::string& outDir) {
  if (results.empty()) throw Error("nothing to compare");
  MakeDirectories(outDir);
  nlohmann::json j = nlohmann::json::array();
  for (const auto& r : results) {
    const RenderInfo& ri = r.render;
    nlohmann::json row = {{"label", RendersLabel(r)}, {"renders", r.renders}, {"eval", r.out},
                          {"psnr", r.psnr}, {"ssim", r.ssim}, {"method", ri.method}};
    if (r.hasFg && std::isfinite(r.psnrFg)) row["psnr_fg"] = r.psnrFg;
    if (ri.present) row["frame_ms"] = ri.frameMs, row["width"] = ri.width, row["height"] = ri.height, row["threads"] = ri.threads;
    if (ri.kernels > 0) row["kernels"] = ri.kernels;
    if (ri.jpegQuality > 0) row["jpeg_quality"] = ri.jpegQuality;
    if (ri.bytes > 0)
      row["size"] = {{"what", ri.what}, {"bytes", ri.bytes}, {"training_pixels", ri.trainingPixels},
                     {"bits_per_pixel", ri.bitsPerPixel}, {"proxy_bytes", ri.proxyBytes}};
    j.push_back(row);
  }
  const std::string title = fmt::format("Rate-distortion, {} split of {}", results[0].split,
                                        fs::path(results[0].dataset).lexically_normal().filename().string());
  WriteFileAtomically((fs::path(outDir) / "comparison.json").string(), nlohmann::json{{"rows", j}}.dump(2) + "\n");
  WriteFileAtomically((fs::path(outDir) / "comparison.md").string(), ComparisonMarkdown(results));
  WriteFileAtomically((fs::path(outDir) / "rd.svg").string(), RdPlotSvg(results, title));
}

}  // namespace smoe
