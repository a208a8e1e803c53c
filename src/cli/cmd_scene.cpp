// smoe scene: placeholder registration until the subcommand is written.
#include "commands.h"
#include "smoe/core/error.h"

namespace smoe::cli {

void AddSceneCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("scene", "scene (not built yet)");
  cmd->callback([] { throw Error("smoe scene is not built yet"); });
}

}  // namespace smoe::cli
