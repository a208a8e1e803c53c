// The viewer's frame requests (view/request.cpp): the input is a query string (key=value pairs
// joined by '&', as cpp-httplib hands them over after decoding); what is accepted must be a
// valid camera within the server's limits.
#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include "fuzz_util.h"
#include "smoe/view/request.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<std::pair<std::string, std::string>> query;
  size_t start = 0;
  while (start <= text.size()) {
    const size_t amp = std::min(text.find('&', start), text.size());
    const std::string item = text.substr(start, amp - start);
    const size_t eq = item.find('=');
    query.push_back({item.substr(0, eq), eq == std::string::npos ? "" : item.substr(eq + 1)});
    start = amp + 1;
  }
  static const std::vector<smoe::NamedCamera> cameras = {
      {"0007", smoe::LookAtCamera(smoe::Vec3d(0, 0, 3), smoe::Vec3d(0, 0, 0), smoe::Vec3d(0, 1, 0), 0.7, 64, 48)}};
  smoe::ViewLimits limits;
  limits.maxWidth = 1024, limits.maxHeight = 768;
  smoe::FrameRequest r;
  bool accepted = false;
  smoe::fuzz::Guarded([&] {
    r = smoe::ParseFrameRequest(query, cameras, smoe::RenderMethod::Smoe, limits);
    accepted = true;
  });
  if (!accepted) return 0;
  try {
    r.camera.Validate("fuzzed request");
  } catch (const smoe::Error& e) {
    smoe::fuzz::Finding(std::string("an accepted request gave an invalid camera: ") + e.what());
  }
  smoe::fuzz::Expect(r.camera.width <= limits.maxWidth && r.camera.height <= limits.maxHeight, "frame beyond the limits");
  smoe::fuzz::Expect(r.format == "jpeg" || r.format == "png", "unknown format accepted");
  smoe::fuzz::Expect(r.quality >= 1 && r.quality <= 100, "quality out of range");
  return 0;
}
