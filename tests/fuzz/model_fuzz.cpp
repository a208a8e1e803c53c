// MODEL.smoe (model/model_io.cpp): the header alone, then the whole model; a model that decodes
// must prepare for rendering (PrepareModel validates every kernel again and must agree) and
// evaluate to finite colours at its objects' centres.
#include <algorithm>
#include <optional>

#include "fuzz_util.h"
#include "smoe/model/model_io.h"
#include "smoe/model/regression.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  smoe::fuzz::Guarded([&] { (void)smoe::DecodeModelFileInfo(bytes, "input.smoe"); });
  std::optional<smoe::Model> model;
  smoe::fuzz::Guarded([&] { model = smoe::DecodeModel(bytes, "input.smoe"); });
  if (!model || model->KernelCount() > 4096) return 0;  // bound the work per input
  smoe::PreparedModel prepared;
  try {
    prepared = smoe::PrepareModel(*model, smoe::RegressionParams{});
  } catch (const std::exception& e) {
    smoe::fuzz::Finding(std::string("a decoded model fails to prepare: ") + e.what());
  }
  const smoe::RegressionParams params;
  for (size_t o = 0; o < prepared.objects.size() && o < model->objects.size(); ++o) {
    const smoe::Bounds3f& b = model->objects[o].bounds;
    if (prepared.objects[o].kernels.empty() || b.Empty()) continue;
    smoe::fuzz::Expect(b.min.allFinite() && b.max.allFinite(), "a decoded object has non-finite bounds");
    const smoe::Vec3f centre = b.Center();
    const smoe::Vec6f u = (smoe::Vec6f() << centre.x(), centre.y(), centre.z(), 0.f, 0.f, 1.f).finished();
    const smoe::Vec3f c = smoe::EvaluateObjectAt(prepared.objects[o], u, params);
    smoe::fuzz::Expect(c.allFinite(), "a decoded model evaluates to a non-finite colour");
  }
  return 0;
}
