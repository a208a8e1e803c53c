// smoe proxy SCENE [--ratio R] [--noise S] [--boxes] [--seed S] --out PROXY.glb: approximate
// geometry with the scene's object paths (proxy.h). Prints faces before -> after per object.
// smoe proxy --from-masks DATASET [--resolution N] [--faces F] --out PROXY.glb: the visual hull
// of the data set's foreground masks (visual_hull.h).
// smoe proxy --from-depth DATASET [--resolution N] [--trim T] [--faces F] --out PROXY.glb: the
// data set's depth maps fused (depth_fusion.h). smoe proxy --from-box DATASET: the box every view sees.
// Any of them followed by --refine DATASET: the proxy made photo-consistent with the data set's
// training views (proxy_refine.h), reported per object against the input (and --original).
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
#include "smoe/preprocess/depth_fusion.h"
#include "smoe/preprocess/proxy.h"
#include "smoe/preprocess/proxy_refine.h"
#include "smoe/preprocess/visual_hull.h"
#include "smoe/scene/builtin.h"
#include "smoe/scene/gltf.h"
#include "smoe/scene/mesh_io.h"

namespace smoe::cli {
namespace {
namespace fs = std::filesystem;

struct ProxyArgs {
  std::string scene;
  std::string out;
  ProxyParams params;
  std::string fromMasks, fromBox, fromDepth;
  VisualHullParams hull;
  DepthFusionParams depth;
  std::string refine;
  ProxyRefineParams refineParams;
  std::string original;
  int64_t faces = 20000;
  std::string objectName = "object";
  bool ratioGiven = false;
  DatasetOptions dataset;
};

// --refine: the coarse proxy made photo-consistent, with a line per object.
Scene Refine(const ProxyArgs& args, const Scene& coarse) {
  const Dataset ds = ReadDataset(args.refine, DatasetFileChecks{true, false, false, false}, args.dataset);
  ProxyRefineParams rp = args.refineParams;
  rp.faces = args.faces;
  rp.split = args.hull.split;
  const ProxyRefineResult r = RefineProxy(coarse, ds, rp);
  const Scene original = args.original.empty() ? Scene() : LoadSceneArgument(args.original);
  const std::vector<double> toCoarse = ObjectHausdorff(r.scene, coarse);
  const std::vector<double> toOriginal = args.original.empty() ? std::vector<double>() : ObjectHausdorff(r.scene, original);
  fmt::print("proxy: refined against {} {} views of {} (band {:.4g}, {} steps, {} neighbours, {}x{} windows)\n", r.views,
             rp.split, args.refine, r.band, rp.steps, rp.neighbours, 2 * rp.window + 1, 2 * rp.window + 1);
  for (size_t i = 0; i < r.objects.size(); ++i) {
    const ProxyRefineObject& o = r.objects[i];
    std::string line = fmt::format("  object {:3d}  {:>7d} -> {:>7d} faces  {:5.1f} % of {} pixels matched, mean shift {:.3g}, "
                                   "hausdorff to the input {:.4g}",
                                   i, o.coarseFaces, o.faces, o.pixels > 0 ? 100.0 * double(o.refinedPixels) / double(o.pixels) : 0.0,
                                   o.pixels, o.meanShift, toCoarse[i]);
    if (!toOriginal.empty()) line += fmt::format(", to the original {:.4g}", toOriginal[i]);
    fmt::print("{}  {}\n", line, o.path);
  }
  if (!args.original.empty()) {
    const std::vector<double> before = ObjectHausdorff(coarse, original);
    for (size_t i = 0; i < before.size(); ++i)
      fmt::print("  object {:3d}  hausdorff of the input to the original {:.4g}\n", i, before[i]);
  }
  return r.scene;
}

void RunHull(const ProxyArgs& args) {
  args.hull.Validate();
  args.dataset.Validate();
  const Dataset ds = ReadDataset(args.fromMasks, DatasetFileChecks{true, false, true, true}, args.dataset);
  VisualHullParams hp = args.hull;
  hp.faces = args.faces;
  hp.objectName = args.objectName;
  const VisualHullResult r = VisualHullFromMasks(ds, hp);
  const Bounds3f& b = r.box;
  fmt::print("proxy: visual hull of the masks of {} {} views of {}: {} voxels of {:.4g} kept in the box ({:.3g}, {:.3g}, "
             "{:.3g}) - ({:.3g}, {:.3g}, {:.3g}), {} faces\n",
             r.views, args.hull.split, args.fromMasks, r.keptVoxels, r.voxel, b.min.x(), b.min.y(), b.min.z(), b.max.x(),
             b.max.y(), b.max.z(), r.scene.TriangleCount());
  SaveGltf(args.refine.empty() ? r.scene : Refine(args, r.scene), args.out);
  fmt::print("wrote {}\n", args.out);
}

void RunDepth(const ProxyArgs& args) {
  DepthFusionParams dp = args.depth;
  dp.resolution = args.hull.resolution;
  dp.faces = args.faces;
  dp.split = args.hull.split;
  dp.objectName = args.objectName;
  dp.Validate();
  args.dataset.Validate();
  const Dataset ds = ReadDataset(args.fromDepth, DatasetFileChecks{true, true, true, true}, args.dataset);
  const DepthFusionResult r = FuseDepthMaps(ds, dp);
  fmt::print("proxy: the depth maps of {} {} views of {} fused ({} depth, {} voxels along each object's longest side), {} "
             "faces\n",
             r.views, dp.split, args.fromDepth, r.planar ? "planar" : "euclidean", dp.resolution, r.scene.TriangleCount());
  for (size_t i = 0; i < r.objects.size(); ++i) {
    const DepthFusionObject& o = r.objects[i];
    fmt::print("  object {:3d}  {:>7d} faces from {} depth pixels, box ({:.3g}, {:.3g}, {:.3g}) - ({:.3g}, {:.3g}, {:.3g})  {}\n",
               i, o.faces, o.pixels, o.box.min.x(), o.box.min.y(), o.box.min.z(), o.box.max.x(), o.box.max.y(),
               o.box.max.z(), o.path);
  }
  SaveGltf(args.refine.empty() ? r.scene : Refine(args, r.scene), args.out);
  fmt::print("wrote {}\n", args.out);
}

void RunProxy(const ProxyArgs& args) {
  // Everything is checked before the scene is read.
  args.params.Validate();
  if (!args.refine.empty()) {
    ProxyRefineParams rp = args.refineParams;
    rp.faces = args.faces;
    rp.Validate();
  }
  const std::string outExt = LowerExtension(args.out);
  if (outExt != ".glb" && outExt != ".gltf")
    throw Error("smoe proxy: --out '{}' must end in .glb (binary) or .gltf", args.out);
  if (int(!args.scene.empty()) + int(!args.fromMasks.empty()) + int(!args.fromBox.empty()) +
          int(!args.fromDepth.empty()) > 1)
    throw Error("smoe proxy: give only one of a SCENE, --from-masks, --from-box and --from-depth");
  if (!args.fromMasks.empty()) return RunHull(args);
  if (!args.fromDepth.empty()) return RunDepth(args);
  if (!args.fromBox.empty()) {
    args.dataset.Validate();
    const Dataset ds = ReadDataset(args.fromBox, false, args.dataset);
    const Scene box = BoxFromViews(ds, args.hull.split);
    const Bounds3f b = box.Bounds();
    fmt::print("proxy: the box every {} view of {} sees: ({:.3g}, {:.3g}, {:.3g}) - ({:.3g}, {:.3g}, {:.3g}), {} faces\n",
               args.hull.split, args.fromBox, b.min.x(), b.min.y(), b.min.z(), b.max.x(), b.max.y(), b.max.z(),
               box.TriangleCount());
    SaveGltf(args.refine.empty() ? box : Refine(args, box), args.out);
    fmt::print("wrote {}\n", args.out);
    return;
  }
  if (args.scene.empty())
    throw Error(
        "smoe proxy: give a SCENE (glTF, mesh or built-in name), --from-masks DATASET, --from-box DATASET or --from-depth "
        "DATASET");
  // SCENE is a glTF file or a built-in scene name (smoe scene list), as in `smoe capture`.
  if (fs::is_regular_file(args.scene)) {
    const std::string inExt = LowerExtension(args.scene);
    if (inExt != ".glb" && inExt != ".gltf" && !IsMeshFile(args.scene))
      throw Error("{}: a scene must be a .glb, .gltf, .obj, .ply, .stl or .off file", args.scene);
  } else if (!IsBuiltinScene(args.scene)) {
    throw Error("{}: no such scene file, nor a built-in scene (smoe scene list)", args.scene);
  }

  const Scene scene = LoadSceneArgument(args.scene);
  // With --refine, SCENE is the coarse proxy as it is, unless --ratio, --noise or --boxes say otherwise.
  ProxyParams pp = args.params;
  if (!args.refine.empty() && !args.ratioGiven) pp.ratio = 1;
  const Scene proxy = MakeProxy(scene, pp);
  if (args.params.boxes)
    fmt::print("proxy of {}: oriented boxes, noise {}, seed {}\n", args.scene, args.params.noise, args.params.seed);
  else
    fmt::print("proxy of {}: ratio {}, noise {}, seed {}\n", args.scene, pp.ratio, args.params.noise,
               args.params.seed);
  for (size_t i = 0; i < scene.objects.size(); ++i)
    fmt::print("  object {:3d}  {:>8d} -> {:>7d} faces  {}\n", i, scene.objects[i].mesh.TriangleCount(),
               proxy.objects[i].mesh.TriangleCount(), scene.objects[i].path);
  fmt::print("  total       {:>8d} -> {:>7d} faces\n", scene.TriangleCount(), proxy.TriangleCount());
  SaveGltf(args.refine.empty() ? proxy : Refine(args, proxy), args.out);
  fmt::print("wrote {}\n", args.out);
}

}  // namespace

void AddProxyCommand(CLI::App& app) {
  auto args = std::make_shared<ProxyArgs>();
  auto* cmd = app.add_subcommand(
      "proxy", "approximate geometry (decimated, boxed, noisy) that keeps every object's path, written as glTF");
  cmd->add_option("SCENE", args->scene, "input scene (.glb, .gltf, or a mesh: .obj, .ply, .stl, .off) or built-in scene name (smoe scene list)");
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
  cmd->add_option("--from-box", args->fromBox,
                  "instead of a SCENE: the box around the region every view of this data set sees (shape it with --refine)");
  cmd->add_option("--from-depth", args->fromDepth,
                  "instead of a SCENE: this data set's depth maps fused into a surface (one object per object ID, or one)");
  cmd->add_option("--resolution", args->hull.resolution,
                  "--from-masks, --from-depth: voxels along the longest side of the carved box or of each fused object")
      ->capture_default_str();
  cmd->add_option("--name", args->objectName,
                  "--from-masks, --from-depth (without object IDs): the object's name (path) in the proxy")
      ->capture_default_str();
  cmd->add_option("--truncation", args->depth.truncation,
                  "--from-depth: truncation distance of the signed distance field (voxels)")
      ->capture_default_str();
  cmd->add_option("--trim", args->depth.trim,
                  "--from-depth: share of the depth points left out at either end of every axis of an object's box")
      ->capture_default_str();
  cmd->add_option("--tolerance", args->hull.tolerance,
                  "--from-masks: share of the views seeing a voxel that may call it background")
      ->capture_default_str();
  cmd->add_option("--faces", args->faces,
                  "--from-masks, --from-depth, --refine: face budget of the hull, fused or refined proxy (0 = no decimation)")
      ->capture_default_str();
  cmd->add_option("--refine", args->refine,
                  "make the proxy (SCENE as it is, or the hull) agree with this data set's training views: depth "
                  "search in a band around it, fusion, decimation to --faces");
  cmd->add_option("--band", args->refineParams.band,
                  "--refine: depth search half-width in scene units (0 = 2 % of the proxy's diagonal)")
      ->capture_default_str();
  cmd->add_option("--steps", args->refineParams.steps, "--refine: depth candidates in the band")->capture_default_str();
  cmd->add_option("--neighbours", args->refineParams.neighbours, "--refine: views matched against each view")
      ->capture_default_str();
  cmd->add_option("--window", args->refineParams.window, "--refine: half-size of the matching window (pixels)")
      ->capture_default_str();
  cmd->add_option("--min-score", args->refineParams.minScore,
                  "--refine: normalised cross-correlation below which a pixel keeps the proxy's depth")
      ->capture_default_str();
  cmd->add_option("--fusion-resolution", args->refineParams.resolution,
                  "--refine: fusion voxels along each object's longest side")
      ->capture_default_str();
  cmd->add_option("--original", args->original,
                  "--refine: also report each object's Hausdorff distance to this scene (glTF or built-in name)");
  cmd->add_option("--split", args->hull.split, "--from-masks, --from-box, --from-depth, --refine: the frames whose masks carve, whose cameras bound the box, "
                  "whose depth maps are fused, or whose views are matched")
      ->check(CLI::IsMember({"train", "val", "test", "all"}))
      ->capture_default_str();
  AddDatasetOptions(cmd, args->dataset);
  cmd->add_option("--out", args->out, "output PROXY.glb (or .gltf)")->required();
  cmd->callback([args, cmd] {
    args->ratioGiven = cmd->get_option("--ratio")->count() > 0;
    RunProxy(*args);
  });
}

}  // namespace smoe::cli
