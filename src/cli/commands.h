#pragma once
/// Each subcommand lives in src/cli/cmd_<name>.cpp: it parses flags into Params, validates,
/// calls one library function and writes outputs.
#include <CLI/CLI.hpp>
#include <string>

namespace smoe::cli {

void AddSceneCommand(CLI::App& app);
void AddRigCommand(CLI::App& app);
void AddCaptureCommand(CLI::App& app);
void AddProxyCommand(CLI::App& app);
void AddPreprocessCommand(CLI::App& app);
void AddFitCommand(CLI::App& app);
void AddRenderCommand(CLI::App& app);
void AddEvalCommand(CLI::App& app);
void AddExportCommand(CLI::App& app);
void AddViewCommand(CLI::App& app);
void AddInfoCommand(CLI::App& app);
void AddDemoCommand(CLI::App& app);
/// smoe info MODEL.smoe (src/cli/info_model.cpp).
void PrintModelInfo(const std::string& path);

}  // namespace smoe::cli
