// smoe info: placeholder registration until the subcommand is written.
#include "commands.h"
#include "smoe/core/error.h"

namespace smoe::cli {

void AddInfoCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("info", "info (not built yet)");
  cmd->callback([] { throw Error("smoe info is not built yet"); });
}

}  // namespace smoe::cli
