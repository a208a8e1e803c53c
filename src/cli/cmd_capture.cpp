// smoe capture: placeholder registration until the subcommand is written.
#include "commands.h"
#include "smoe/core/error.h"

namespace smoe::cli {

void AddCaptureCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("capture", "capture (not built yet)");
  cmd->callback([] { throw Error("smoe capture is not built yet"); });
}

}  // namespace smoe::cli
