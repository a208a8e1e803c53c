// smoe rig: placeholder registration until the subcommand is written.
#include "commands.h"
#include "smoe/core/error.h"

namespace smoe::cli {

void AddRigCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("rig", "rig (not built yet)");
  cmd->callback([] { throw Error("smoe rig is not built yet"); });
}

}  // namespace smoe::cli
