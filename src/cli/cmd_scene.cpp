// smoe scene list | export NAME OUT.glb | export --all DIR: the built-in scenes (builtin.h).
// `list` prints NAME<TAB>description per scene, the default first, no header (PIPELINE.md).
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "commands.h"
#include "smoe/core/error.h"
#include "smoe/scene/builtin.h"
#include "smoe/scene/gltf.h"

namespace smoe::cli {
namespace {

struct ExportArgs {
  std::string name;
  std::string out;
  std::string allDir;
};

bool HasGltfExtension(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  return ext == ".glb" || ext == ".gltf";
}

void ExportOne(const std::string& name, const std::string& out) {
  const Scene scene = MakeBuiltinScene(name);
  SaveGltf(scene, out);
  std::printf("%s: %zu objects, %zu triangles, %zu materials, %zu textures, %zu lights -> %s\n", name.c_str(),
              scene.objects.size(), scene.TriangleCount(), scene.materials.size(), scene.textures.size(),
              scene.lights.size(), out.c_str());
}

void RunExport(const ExportArgs& args) {
  if (!args.allDir.empty()) {
    if (!args.name.empty())
      throw Error("smoe scene export: give either NAME OUT.glb or --all DIR, not both (got NAME '{}')", args.name);
    for (const BuiltinSceneInfo& info : BuiltinScenes())
      ExportOne(info.name, (std::filesystem::path(args.allDir) / (info.name + ".glb")).string());
    return;
  }
  if (args.name.empty() || args.out.empty()) throw Error("smoe scene export: expected NAME OUT.glb (or --all DIR)");
  // Validate everything before building: unknown names list the valid ones.
  if (!IsBuiltinScene(args.name)) MakeBuiltinScene(args.name);
  if (!HasGltfExtension(args.out))
    throw Error("smoe scene export: output '{}' must end in .glb (binary) or .gltf", args.out);
  ExportOne(args.name, args.out);
}

}  // namespace

void AddSceneCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("scene", "list the built-in scenes or export one as glTF");
  cmd->require_subcommand(1);

  auto* list = cmd->add_subcommand("list", "print NAME<TAB>description per built-in scene; the first is the default");
  list->callback([] {
    for (const BuiltinSceneInfo& info : BuiltinScenes()) std::printf("%s\t%s\n", info.name.c_str(), info.description.c_str());
  });

  auto args = std::make_shared<ExportArgs>();
  auto* exp = cmd->add_subcommand("export", "write a built-in scene as glTF (.glb binary or .gltf)");
  exp->add_option("name", args->name, "built-in scene (see `smoe scene list`)");
  exp->add_option("out", args->out, "output file, OUT.glb or OUT.gltf");
  exp->add_option("--all", args->allDir, "write every built-in scene as DIR/NAME.glb")->type_name("DIR");
  exp->callback([args] { RunExport(*args); });
}

}  // namespace smoe::cli
