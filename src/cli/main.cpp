// The `smoe` command: registers the subcommands and is the only place that catches errors.
#include <cstdio>
#include <exception>

#include "commands.h"
#include "smoe/core/error.h"
#include "smoe/core/interrupt.h"
#include "smoe/core/memory.h"

int main(int argc, char** argv) {
  smoe::ReuseFreedMemory();
  smoe::InstallInterruptHandlers();
  CLI::App app{"smoe: surface light fields modelled with a Steered Mixture-of-Experts"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "smoe 0.1.0");
  smoe::cli::AddSceneCommand(app);
  smoe::cli::AddRigCommand(app);
  smoe::cli::AddCaptureCommand(app);
  smoe::cli::AddProxyCommand(app);
  smoe::cli::AddPreprocessCommand(app);
  smoe::cli::AddFitCommand(app);
  smoe::cli::AddRenderCommand(app);
  smoe::cli::AddEvalCommand(app);
  smoe::cli::AddExportCommand(app);
  smoe::cli::AddViewCommand(app);
  smoe::cli::AddInfoCommand(app);
  smoe::cli::AddDemoCommand(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const smoe::Interrupted& e) {
    std::fprintf(stderr, "smoe: %s\n", e.what());
    return 128 + e.signal();  // the shell's status for a process ended by that signal
  } catch (const smoe::Error& e) {
    std::fprintf(stderr, "smoe: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "smoe: error: %s\n", e.what());
    return 2;
  }
  return 0;
}
