// smoe proxy SCENE [--ratio R] [--noise S] [--boxes] [--seed S] --out PROXY.glb: approximate
// geometry with the scene's object paths (proxy.h). Prints faces before -> after per object.
#include <cctype>
#include <filesystem>
#include <memory>
#include <string>

#include <fmt/format.h>

#include "commands.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/preprocess/proxy.h"
#include "smoe/scene/builtin.h"
#include "smoe/scene/gltf.h"

namespace smoe::cli {
namespace {
namespace fs = std::filesystem;

struct ProxyArgs {
  std::string scene;
  std::string out;
  ProxyParams params;
};

void RunProxy(const ProxyArgs& args) {
  // Everything is checked before the scene is read.
  args.params.Validate();
  const std::string outExt = LowerExtension(args.out);
  if (outExt != ".glb" && outExt != ".gltf")
    throw Error("smoe proxy: --out '{}' must end in .glb (binary) or .gltf", args.out);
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
  cmd->add_option("SCENE", args->scene, "input scene (.glb or .gltf) or built-in scene name (smoe scene list)")->required();
  cmd->add_option("--ratio", args->params.ratio,
                  "fraction of each object's faces kept by quadric decimation, in (0, 1]; 1 = none")
      ->capture_default_str();
  cmd->add_option("--noise", args->params.noise,
                  "vertex displacement along the normal: Gaussian sigma as a fraction of the scene's bounding-box "
                  "diagonal (>= 0)")
      ->capture_default_str();
  cmd->add_flag("--boxes", args->params.boxes, "replace every object by its oriented bounding box (ignores --ratio)");
  cmd->add_option("--seed", args->params.seed, "seed of the noise")->capture_default_str();
  cmd->add_option("--out", args->out, "output PROXY.glb (or .gltf)")->required();
  cmd->callback([args] { RunProxy(*args); });
}

}  // namespace smoe::cli
