// smoe rig: parses the rig flags (PIPELINE.md "Rig flags") into RigParams, frames the defaults
// from a scene's bounds when --scene is given, and writes RIG.json (a data set without images).
#include <cstdio>
#include <memory>
#include <optional>
#include <string>

#include "commands.h"
#include "rig_flags.h"
#include "smoe/capture/rig.h"
#include "smoe/core/error.h"
#include "smoe/io/dataset.h"
#include "smoe/scene/builtin.h"

namespace smoe::cli {
namespace {

struct RigCommandFlags {
  std::string type, res = "256x256", scene, out;
  uint64_t seed = 0;
  RigFlags rig;
};

void Run(const RigCommandFlags& f) {
  const RigParams params = ToRigParams(f.rig, f.type, f.res, f.seed);
  params.Validate();  // before loading anything
  std::optional<Bounds3f> bounds;
  if (!f.scene.empty()) {  // a file or a built-in scene name, as in `smoe capture`
    const Bounds3f b = LoadSceneArgument(f.scene).Bounds();
    if (!b.Empty()) bounds = b;
  }
  Dataset rig = MakeRig(params, bounds);
  rig.scene = f.scene;
  WriteTransforms(rig, f.out);

  const auto& j = rig.rig;
  const int64_t nTrain = int64_t(rig.trainFiles.size()), nTest = int64_t(rig.testFiles.size());
  const auto& c = j["center"];
  const bool pinhole = params.camera == CameraModel::Pinhole;
  std::printf("rig: %s, %lld cameras + %lld holdout, %s, radius %g at (%g, %g, %g), %s %.4g deg, %dx%d %s -> %s\n",
              RigTypeName(params.type).c_str(), static_cast<long long>(nTrain), static_cast<long long>(nTest),
              j["inward"].get<bool>() ? "inward" : "outward", j["radius"].get<double>(), c[0].get<double>(),
              c[1].get<double>(), c[2].get<double>(), pinhole ? "vertical fov" : "fisheye fov",
              j[pinhole ? "fov_deg" : "fisheye_fov_deg"].get<double>(), params.width, params.height_px,
              j["camera"].get<std::string>().c_str(), f.out.c_str());
}

}  // namespace

void AddRigCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "rig",
      "Create a capture rig (RIG.json: a data set without images): "
      "smoe rig plane|cuboid|cylinder|sphere|random|orbit [flags] [--scene SCENE] --out RIG.json");
  auto f = std::make_shared<RigCommandFlags>();
  cmd->add_option("type", f->type, "Rig type: plane|cuboid|cylinder|sphere|random|orbit")->required();
  AddRigFlags(cmd, f->rig);
  cmd->add_option("--seed", f->seed, "Random rig seed (default 0)");
  cmd->add_option("--res", f->res, "Image size WxH (default 256x256)");
  cmd->add_option("--scene", f->scene,
                  "glTF file or built-in scene name (smoe scene list) whose bounds frame the defaults (radius, "
                  "centre, fov)");
  cmd->add_option("--out", f->out, "Output RIG.json")->required();
  cmd->callback([f] { Run(*f); });
}

}  // namespace smoe::cli
