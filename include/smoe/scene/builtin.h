#pragma once
/// The built-in scenes (PIPELINE.md stage "scene"): small multi-object scenes with
/// view-dependent materials, generated deterministically in code (world space, metres, +Y up,
/// centred near the origin, 1-2 m across) and exported to scenes/NAME.glb by
/// `smoe scene export --all scenes`. scenes/README.md lists every object and material.
///
/// - still-life (the default, used by `smoe demo`): five spheres "spheres/sphere_0".."sphere_4"
///   of increasing roughness 0.05, 0.2, 0.35, 0.55, 0.8 (chrome, red plastic, gold, blue plastic,
///   copper) on a matte wooden "table" (procedural wood texture) before a "backdrop" wall with a
///   procedural wallpaper texture; a warm key point light and a cool directional fill.
/// - checkerboard: a 1 x 2 m blue-black checkerboard "floor" running along the viewing direction
///   (-Z; the 2020 thesis's example of a feature that is not linear in a planar light field,
///   Fig. 1.4) with a chrome "sphere", a glossy red "cube" and a gold "cylinder" on it; sun + point light.
/// - thin-curved: thin and curved shapes on a marble "base" disc: a gold "torus", four thin rods
///   "rods/rod_0".."rod_3" (chrome, black and red plastic, brushed steel), a copper "helix" wire
///   and a striped glossy curved "sheet" (double sided); point + spot light.
/// - tiny: three objects and 244 triangles for fast tests: a grey checker "floor", a metal "ball"
///   and a plastic "block"; one point light.
///
/// Every scene also carries one perspective camera "view" framing it from +Z.
#include <string>
#include <vector>

#include "smoe/scene/scene.h"

namespace smoe {

struct BuiltinSceneInfo {
  std::string name;         ///< Lower-case, no spaces (e.g. "still-life").
  std::string description;  ///< One line, no tabs.
};

/// All built-in scenes; the first is the default scene.
std::vector<BuiltinSceneInfo> BuiltinScenes();

/// Name of the default scene (BuiltinScenes().front().name, "still-life").
std::string DefaultBuiltinScene();

/// True when name is a built-in scene.
bool IsBuiltinScene(const std::string& name);

/// Builds a scene (same result on every call; sourcePath = name). Throws smoe::Error listing the
/// valid names for an unknown one.
Scene MakeBuiltinScene(const std::string& name);

/// Resolves a SCENE argument of the command line: an existing regular file is loaded with
/// LoadMeshFile when it is OBJ, PLY, STL or OFF, else with LoadGltf; else a built-in scene name is generated, else throws smoe::Error naming the argument
/// and listing the built-in scenes.
Scene LoadSceneArgument(const std::string& fileOrName);

}  // namespace smoe
