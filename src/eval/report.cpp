// The one-page HTML report of smoe demo (eval.h): plain HTML and relative image links only, so
// it opens from the file system in any browser.
#include <cmath>
#include <filesystem>

#include <fmt/format.h>

#include "smoe/core/fs.h"
#include "smoe/eval/eval.h"

namespace smoe {
namespace fs = std::filesystem;

namespace {

std::string Html(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string Rel(const std::string& target, const fs::path& dir) {
  return fs::weakly_canonical(target).lexically_relative(fs::weakly_canonical(dir)).generic_string();
}

std::string Cell(double v, int digits) { return std::isfinite(v) ? fmt::format("{:.{}f}", v, digits) : "-"; }

}  // namespace

void WriteHtmlReport(const std::string& path, const std::vector<EvalResult>& results, const ReportParams& p) {
  const fs::path dir = fs::absolute(path).parent_path();
  std::string h = fmt::format(
      "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{0}</title>\n<style>"
      "body{{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}}"
      "table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:4px 8px;text-align:right}}"
      "td:first-child,th:first-child,td:nth-child(2){{text-align:left}}code,pre{{background:#f4f4f4}}"
      "pre{{padding:8px;overflow-x:auto}}figure{{display:inline-block;margin:0 1em 1em 0;vertical-align:top}}"
      "img{{image-rendering:pixelated;border:1px solid #ccc}}</style></head><body>\n<h1>{0}</h1>\n",
      Html(p.title));
  if (!p.facts.empty()) {
    h += "<ul>\n";
    for (const auto& [k, v] : p.facts) h += fmt::format("<li><b>{}</b>: {}</li>\n", Html(k), Html(v));
    h += "</ul>\n";
  }
  h += "<h2>Held-out views: quality, size and speed</h2>\n<p>PSNR and SSIM follow the fixed protocol of PIPELINE.md "
       "(8-bit sRGB, mean of per-view values; foreground = the ground truth's object pixels). Size is the bytes each "
       "method needs besides the proxy; bits per pixel = 8 &times; bytes / training pixels.</p>\n<table>\n";
  const auto rows = ComparisonCells(results);
  for (size_t i = 0; i < rows.size(); ++i) {
    h += "<tr>";
    for (const auto& c : rows[i]) h += fmt::format(i == 0 ? "<th>{}</th>" : "<td>{}</td>", Html(c));
    h += "</tr>\n";
  }
  h += "</table>\n";
  if (!p.rdSvg.empty() && fs::exists(p.rdSvg))
    h += fmt::format("<h2>Rate-distortion</h2>\n<img src=\"{}\" alt=\"PSNR against bits per training pixel\">\n",
                     Html(Rel(p.rdSvg, dir)));
  h += "<h2>Contact sheets</h2>\n<p>A row per held-out view: ground truth | render | error (heat map).</p>\n";
  for (const auto& r : results) {
    const std::string sheet = (fs::path(r.out) / "contact-sheet.png").string();
    if (!fs::exists(sheet)) continue;
    h += fmt::format("<figure><figcaption>{} (PSNR {} dB)</figcaption><img src=\"{}\" alt=\"{}\"></figure>\n",
                     Html(RendersLabel(r)), Cell(r.psnr, 2), Html(Rel(sheet, dir)), Html(RendersLabel(r)));
  }
  if (!p.commands.empty()) {
    h += "<h2>Commands</h2>\n<pre>";
    for (const auto& c : p.commands) h += Html(c) + "\n";
    h += "</pre>\n";
  }
  h += "</body></html>\n";
  WriteFileAtomically(path, h);
}

}  // namespace smoe
