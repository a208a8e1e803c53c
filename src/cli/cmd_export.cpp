// smoe export MODEL.smoe|SAMPLES --ply OUT.ply: kernels or samples as PLY (export/ply.h), for
// MeshLab, CloudCompare and 3D Gaussian Splatting viewers.
#include <filesystem>

#include <fmt/format.h>

#include "commands.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/export/ply.h"
#include "smoe/model/model_io.h"

namespace smoe::cli {

void AddExportCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "export", "Write a model's kernels (3DGS-style attributes plus every SMoE parameter) or a SAMPLES folder's "
                "samples (a coloured point cloud) as binary PLY");
  struct Opts {
    std::string input, ply;
    bool residual = false, noValidation = false;
    SamplesPlyParams samples;
  };
  static Opts o;
  cmd->add_option("INPUT", o.input, "MODEL.smoe written by smoe fit, or a SAMPLES folder written by smoe preprocess")
      ->required();
  cmd->add_option("--ply", o.ply, "output OUT.ply")->required();
  cmd->add_flag("--residual", o.residual, "model: also write the residual layer's kernels (property layer = 1)");
  cmd->add_option("--max-points", o.samples.maxPoints,
                  "samples: at most this many points, the same fraction of every block (0 = all)")
      ->capture_default_str();
  cmd->add_flag("--no-validation", o.noValidation, "samples: leave out the held-out views' samples");
  cmd->callback([] {
    if (LowerExtension(o.ply) != ".ply") throw Error("smoe export: --ply '{}' must end in .ply", o.ply);
    std::error_code ec;
    const bool folder = std::filesystem::is_directory(o.input, ec);
    PlyExportStats stats;
    if (folder) {
      if (o.residual) throw Error("smoe export: --residual applies to a model, and '{}' is a SAMPLES folder", o.input);
      o.samples.validation = !o.noValidation;
      o.samples.Validate();
      stats = WriteSamplesPly(o.input, o.ply, o.samples);
      fmt::print("{}: {} samples -> {} ({:.1f} MB)\n", o.input, stats.vertices, o.ply, stats.bytes / 1e6);
    } else {
      if (o.samples.maxPoints != 0 || o.noValidation)
        throw Error("smoe export: --max-points and --no-validation apply to SAMPLES, and '{}' is a model file", o.input);
      RequireRegularFile(o.input);
      const Model model = ReadModel(o.input);
      ModelPlyParams p;
      p.residual = o.residual;
      stats = WriteModelPly(model, o.ply, p);
      fmt::print("{}: {} kernels -> {} ({:.1f} MB)\n", o.input, stats.vertices, o.ply, stats.bytes / 1e6);
    }
  });
}

}  // namespace smoe::cli
