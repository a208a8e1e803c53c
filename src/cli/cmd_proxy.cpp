// smoe proxy SCENE [--ratio R] [--noise S] [--boxes] [--seed S] --out PROXY.glb: approximate
// geometry with the scene's object paths (proxy.h). Prints faces before -> after per object.
// smoe proxy --from-masks DATASET [--resolution N] [--faces F] --out PROXY.glb: the visual hull
// of the data set's foreground masks (visual_hull.h).
#include <cctype>
#include <filesystem>
#include <memory>
#include <string>

#include <fmt/format.h>

#include "commands.h"
#include "options.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/progress.h"
#include "smoe/io/dataset.h"
#include "smoe/preprocess/proxy.h"
#include "smoe/preprocess/visual_hull.h"
#include "smoe/scene/builtin.h"
#include "smoe/scene/gltf.h"

namespace smoe::cli {
namespace {
namespace fs = std::filesystem;

struct ProxyArgs {
  std::string scene;
  std::string out;
  ProxyParams params;
  std::string fromMasks;
  VisualHullParams hull;
  DatasetOptions dataset;
};

void RunHull(const ProxyArgs& args) {
  args.hull.Validate();
  args.dataset.Validate();
  const Dataset ds = ReadDataset(args.fromMasks, DatasetFileChecks{true, false, true, true}, args.dataset);
  const VisualHullResult r = VisualHullFromMasks(ds, args.hull);
  const Bounds3f& b = r.box;
  fmt::print("proxy: visual hull of the masks of {} {} views of {}: {} voxels of {:.4g} kept in the box ({:.3g}, {:.3g}, "
             "{:.3g}) - ({:.3g}, {:.3g}, {:.3g}), {} faces\n",
             r.views, args.hull.split, args.fromMasks, r.keptVoxels, r.voxel, b.min.x(), b.min.y(), b.min.z(), b.max.x(),
             b.max.y(), b.max.z(), r.scene.TriangleCount());
  SaveGltf(r.scene, args.out);
  fmt::print("wrote {}\n", args.out);
}

void RunProxy(const ProxyArgs& args) {
  // Everything is checked before the scene is read.
  args.params.Validate();
  const std::string outExt = LowerExtension(args.out);
  if (outExt != ".glb" && outExt != ".gltf")
    throw Error("smoe proxy: --out '{}' must end in .glb (binary) or .gltf", args.out);
  if (!args.fromMasks.empty()) {
    if (!args.scene.empty()) throw Error("smoe proxy: give a SCENE or --from-masks DATASET, not both");
    return RunHull(args);
  }
  if (args.scene.empty()) throw Error("smoe proxy: give a SCENE (glTF or built-in name) or --from-masks DATASET");
  // SCENE is a glTF file or a built-in scene name (smoe scene list), as in `smoe capture`.
  if (fs::is_regular_file(args.scene)) {
    const std::string inExt = LowerExtension(args.scene);
    if (inExt != ".glb" && inExt != ".gltf") throw Error("{}: a scene must be a .glb or .gltf file", args.scene);
  } else if (!IsBuiltinScene(args.scene)) {
    throw Error("{}: no such scene file, nor a built-in scene (smoe scene list)", args.scene);
  }

  const Scene scene = LoadSceneArgument(args.scene);
  const Scene proxy = MakeProxy(scene, args.params);
  if (args.params.boxes)
    fmt::print("proxy of {}: oriented boxes, noise {}, seed {}\n", args.scene, args.params.noise, args.params.seed);
  else
    fmt::print("proxy of {}: ratio {}, noise {}, seed {}\n", args.scene, args.params.ratio, args.params.noise,
               args.params.seed);
  for (size_t i = 0; i < scene.objects.size(); ++i)
    fmt::print("  object {:3d}  {:>8d} -> {:>7d} faces  {}\n", i, scene.objects[i].mesh.TriangleCount(),
               proxy.objects[i].mesh.TriangleCount(), scene.objects[i].path);
  fmt::print("  total       {:>8d} -> {:>7d} faces\n", scene.TriangleCount(), proxy.TriangleCount());
  SaveGltf(proxy, args.out);
  fmt::print("wrote {}\n", args.out);
}

}  // namespace

void AddProxyCommand(CLI::App& app) {
  auto args = std::make_shared<ProxyArgs>();
  auto* cmd = app.add_subcommand(
      "proxy", "approximate geometry (decimated, boxed, noisy) that keeps every object's path, written as glTF");
  cmd->add_option("SCENE", args->scene, "input scene (.glb or .gltf) or built-in scene name (smoe scene list)");
  cmd->add_option("--ratio", args->params.ratio,
                  "fraction of each object's faces kept by quadric decimation, in (0, 1]; 1 = none")
      ->capture_default_str();
  cmd->add_option("--noise", args->params.noise,
                  "vertex displacement along the normal: Gaussian sigma as a fraction of the scene's bounding-box "
                  "diagonal (>= 0)")
      ->capture_default_str();
  cmd->add_flag("--boxes", args->params.boxes, "replace every object by its oriented bounding box (ignores --ratio)");
  cmd->add_option("--seed", args->params.seed, "seed of the noise")->capture_default_str();
  cmd->add_option("--from-masks", args->fromMasks,
                  "instead of a SCENE: the visual hull of this data set's foreground masks (masks, object IDs or alpha)");
  cmd->add_option("--resolution", args->hull.resolution, "--from-masks: voxels along the longest side of the carved box")
      ->capture_default_str();
  cmd->add_option("--tolerance", args->hull.tolerance,
                  "--from-masks: share of the views seeing a voxel that may call it background")
      ->capture_default_str();
  cmd->add_option("--faces", args->hull.faces, "--from-masks: face budget of the decimated hull (0 = no decimation)")
      ->capture_default_str();
  cmd->add_option("--split", args->hull.split, "--from-masks: the frames whose masks carve")
      ->check(CLI::IsMember({"train", "val", "test", "all"}))
      ->capture_default_str();
  AddDatasetOptions(cmd, args->dataset);
  cmd->add_option("--out", args->out, "output PROXY.glb (or .gltf)")->required();
  cmd->callback([args] { RunProxy(*args); });
}

}  // namespace smoe::cli
