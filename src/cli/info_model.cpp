// smoe info MODEL.smoe: kernels per object, size in bytes, bits per training pixel.
#include <filesystem>

#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/hash.h"
#include "smoe/model/model_io.h"

namespace smoe::cli {

void PrintModelInfo(const std::string& path) {
  // The file is read once: the model, its header summary and its checksum come from the bytes.
  const std::string file = ReadFile(path);
  const Model m = DecodeModel(file, path);
  const ModelFileInfo info = DecodeModelFileInfo(file, path);
  const int64_t bytes = info.bytes;
  fmt::print("model {} (format version {}, {} kernels)\n", path, info.version, info.encoding);
  fmt::print("  kernels: {} in {} objects ({} base, {} residual), {} bytes ({:.1f} KiB, {:.1f} bytes per kernel), {} "
             "training pixels, {:.4f} bits per training pixel\n",
             m.KernelCount(), m.objects.size(), m.KernelCount() - m.ResidualKernelCount(), m.ResidualKernelCount(), bytes,
             bytes / 1024.0, m.KernelCount() > 0 ? double(bytes) / double(m.KernelCount()) : 0.0, m.trainingPixels,
             m.trainingPixels > 0 ? 8.0 * double(bytes) / double(m.trainingPixels) : 0.0);
  fmt::print("  background: ({:.3f}, {:.3f}, {:.3f})\n", m.background[0], m.background[1], m.background[2]);
  if (!m.bounds.Empty())
    fmt::print("  bounds: min ({:.3g}, {:.3g}, {:.3g}) max ({:.3g}, {:.3g}, {:.3g})\n", m.bounds.min[0], m.bounds.min[1],
               m.bounds.min[2], m.bounds.max[0], m.bounds.max[1], m.bounds.max[2]);
  const auto& f = m.fitParams;
  if (f.contains("iterations"))
    fmt::print("  fit: {} + {} iterations, stop {}, validation PSNR {:.2f} dB on held-out {}, seed {}\n",
               f.value("iterations", 0), f.value("residual_iterations", 0), f.value("stop", std::string("?")),
               f.value("validation_psnr", 0.0), f.value("validation_by", std::string("samples")), f.value("seed", uint64_t(0)));
  for (size_t o = 0; o < m.objects.size(); ++o)
    fmt::print("  object {:3d} {:8d} kernels + {:6d} residual {:10d} samples  {}\n", o, m.objects[o].kernels.size(),
               m.objects[o].residual.size(), m.objects[o].samples, m.objects[o].name);
  // The fit log beside the model belongs to it when it names the model's checksum.
  const std::string logPath = path + ".fit.json";
  if (std::filesystem::is_regular_file(logPath)) {
    const nlohmann::json log = nlohmann::json::parse(ReadFile(logPath), nullptr, false);
    const std::string sum = fmt::format("{:016x}", FastChecksum64(file.data(), file.size()));
    if (log.is_discarded() || !log.is_object())
      Warn("{}: not valid JSON; it is not this model's fit log", logPath);
    else if (!log.contains("model_checksum"))
      fmt::print("  fit log: {} (written before logs named their model)\n", logPath);
    else if (log["model_checksum"] != sum)
      Warn("{} belongs to another fit (model checksum {}, this model {}): two fits wrote to one --out", logPath,
           log["model_checksum"].dump(), sum);
    else
      fmt::print("  fit log: {} (this model's)\n", logPath);
  }
}

}  // namespace smoe::cli
