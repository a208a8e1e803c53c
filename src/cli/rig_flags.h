#pragma once
/// The rig flags of PIPELINE.md ("Rig flags"), shared by `smoe rig` and `smoe capture` so both
/// accept the same flags with the same meaning and build the same RigParams.
#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>
#include <vector>

#include "smoe/capture/rig.h"

namespace smoe::cli {

struct RigFlags {
  int count = 0, rings = 0, perRing = 0, subdiv = -1, holdout = 0;
  std::string grid, center, rotate, camera = "pinhole", shell;
  bool inward = false;
  double radius = 0, fov = 0, baseline = 0, height = 0, scale = 1, jitter = 2, elevation = 0;
  /// Every option AddRigFlags added, in order (capture refuses them next to a RIG.json).
  std::vector<CLI::Option*> options;
  /// Options whose absence means "frame from the scene" rather than a value.
  CLI::Option *radiusOpt = nullptr, *fovOpt = nullptr, *baselineOpt = nullptr, *heightOpt = nullptr,
              *centerOpt = nullptr;
};

/// Adds the rig flags to cmd, bound to f (which must outlive cmd's parsing): --count, --grid,
/// --rings, --per-ring, --subdiv, --inward, --radius, --center, --fov, --camera, --holdout,
/// --baseline, --height, --rotate, --scale, --jitter, --shell, --elevation. The rig type, --res,
/// --seed, --scene and --out are the command's own (their meaning differs between commands).
void AddRigFlags(CLI::App* cmd, RigFlags& f);

/// RigParams from parsed flags, the rig type name (plane|cuboid|...), a resolution "WxH" (empty:
/// RigParams' default) and the rig seed. Throws smoe::Error naming the flag that does not parse;
/// the caller runs RigParams::Validate for the values.
RigParams ToRigParams(const RigFlags& f, const std::string& type, const std::string& res, uint64_t seed);

/// True when s names a rig type (RigTypeName of one of the RigType values).
bool IsRigType(const std::string& s);

}  // namespace smoe::cli
