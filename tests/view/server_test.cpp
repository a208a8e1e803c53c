// The viewer's server in-process (view/server.h): frames equal `smoe render`'s for the same
// camera, bad requests get a 400 and the server goes on, Ctrl-C (an interrupt request) stops it.
#include "smoe/view/server.h"

#include <gtest/gtest.h>
#include <httplib.h>

#include <csignal>
#include <future>
#include <thread>

#include "smoe/core/fs.h"
#include "smoe/core/interrupt.h"
#include "smoe/io/dataset.h"
#include "smoe/io/image.h"
#include "test_util.h"

namespace smoe {
namespace {

struct Tiny {
  std::string dir, log;
  int status = -1;
};
const Tiny& TinyModel() {
  static Tiny t = [] {
    Tiny r;
    r.dir = test::TempDir() + "/tiny";
    const std::string s = test::SmoeBinary(), d = r.dir;
    r.status = test::Run(s + " capture tiny --rig sphere --inward --count 24 --holdout 3 --res 48x40 --spp 2 --out " + d +
                             "/ds && " + s + " proxy tiny --ratio 0.5 --out " + d + "/proxy.glb && " + s + " preprocess " +
                             d + "/ds --proxy " + d + "/proxy.glb --out " + d + "/samples && " + s + " fit " + d +
                             "/samples --kernels 96 --max-iters 12 --seed 3 --out " + d + "/m.smoe && " + s + " render " +
                             d + "/m.smoe --proxy " + d + "/proxy.glb --dataset " + d + "/ds --split test --out " + d +
                             "/r && " + s + " render " + d + "/m.smoe --proxy " + d +
                             "/proxy.glb --eye 0.5,0.4,0.6 --look-at 0,0.05,0 --fov 40 --res 64x48 --out " + d + "/one",
                         &r.log);
    return r;
  }();
  return t;
}

// The image a response carries, decoded through a file (the readers take paths).
ImageF Decode(const std::string& bytes, const std::string& ext) {
  const std::string path = test::TempDir() + "/frame" + ext;
  WriteFileAtomically(path, bytes);
  return ReadImage(path);
}

void ExpectSameImage(const ImageF& a, const ImageF& b, const std::string& what) {
  ASSERT_EQ(a.width, b.width) << what;
  ASSERT_EQ(a.height, b.height) << what;
  int worst = 0;
  for (size_t i = 0; i < a.pixels.size(); ++i)
    worst = std::max(worst, std::abs(int(std::lround(a.pixels[i] * 255)) - int(std::lround(b.pixels[i] * 255))));
  EXPECT_LE(worst, 1) << what;
}

TEST(ViewServer, FramesAreSmoeRendersAndBadRequestsDoNotStopIt) {
  const Tiny& t = TinyModel();
  ASSERT_EQ(t.status, 0) << t.log;
  ViewParams vp;
  vp.render.input = t.dir + "/m.smoe";
  vp.render.proxy = t.dir + "/proxy.glb";
  vp.render.dataset = t.dir + "/ds";
  vp.methods = {RenderMethod::Smoe, RenderMethod::Ulr};
  const Dataset ds = ReadDataset(t.dir + "/ds");
  const std::vector<int> test = ds.Split("test");
  for (size_t i = 0; i < ds.frames.size(); ++i) {
    vp.cameras.push_back({ds.frames[i].name, ds.frames[i].camera});
    vp.splits.push_back(std::find(test.begin(), test.end(), int(i)) != test.end() ? "test" : "train");
    vp.images.push_back(ds.frames[i].imagePath);
  }
  vp.port = 0;
  std::promise<int> listening;
  ClearInterrupt();
  std::thread server([&] {
    try {
      RunViewer(vp, [&](int port) { listening.set_value(port); });
    } catch (...) {
      listening.set_exception(std::current_exception());
    }
  });
  const int port = listening.get_future().get();
  httplib::Client client("127.0.0.1", port);
  client.set_read_timeout(60, 0);

  // A data-set camera, as PNG: smoe render's image of it, to within 1 in any channel.
  const std::string name = ds.frames[size_t(test[0])].name;
  auto res = client.Get(("/frame?camera=" + name + "&format=png").c_str());
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 200) << res->body;
  EXPECT_EQ(res->get_header_value("Content-Type"), "image/png");
  EXPECT_FALSE(res->get_header_value("X-Smoe-Shade-Ms").empty());
  ExpectSameImage(Decode(res->body, ".png"), ReadImage(t.dir + "/r/" + name + ".png"), "camera " + name);
  // A free camera, as `smoe render --eye --look-at --fov --res` makes it.
  res = client.Get("/frame?eye=0.5,0.4,0.6&look_at=0,0.05,0&fov=40&res=64x48&format=png");
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 200) << res->body;
  ExpectSameImage(Decode(res->body, ".png"), ReadImage(t.dir + "/one/camera.png"), "free camera");
  // JPEG is the default: close to the PNG, not equal.
  res = client.Get("/frame?eye=0.5,0.4,0.6&look_at=0,0.05,0&fov=40&res=64x48&quality=95");
  ASSERT_TRUE(res);
  ASSERT_EQ(res->status, 200);
  EXPECT_EQ(res->get_header_value("Content-Type"), "image/jpeg");
  EXPECT_EQ(res->body.substr(0, 2), "\xff\xd8");

  // Bad requests: 400 with the reason; the server keeps serving.
  for (const char* bad : {"/frame?eye=nan,0,0&look_at=0,0,0", "/frame?eye=1,1,1&look_at=0,0,0&res=100000x100000",
                          "/frame?eye=1,1,1&look_at=0,0,0&method=teleport", "/frame?eye=1,1,1&look_at=0,0,0&method=points",
                          "/frame?camera=../../etc/passwd", "/frame?file=/etc/passwd"}) {
    res = client.Get(bad);
    ASSERT_TRUE(res) << bad;
    EXPECT_EQ(res->status, 400) << bad;
    EXPECT_FALSE(res->body.empty()) << bad;
  }
  res = client.Get("/frame?eye=1,1,1&look_at=0,0,0&method=points");
  EXPECT_NE(res->body.find("not available"), std::string::npos) << res->body;
  // Another method on the same server, prepared on first use.
  res = client.Get(("/frame?camera=" + name + "&method=ulr&format=png").c_str());
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 200) << res->body;
  EXPECT_EQ(res->get_header_value("X-Smoe-Method"), "ulr");
  // The page and the camera list.
  res = client.Get("/");
  ASSERT_TRUE(res);
  EXPECT_NE(res->body.find("<script>"), std::string::npos);
  EXPECT_EQ(res->body.find("src=\"http"), std::string::npos);  // nothing external
  res = client.Get("/cameras");
  ASSERT_TRUE(res);
  const auto j = nlohmann::json::parse(res->body);
  EXPECT_EQ(j["cameras"].size(), ds.frames.size());
  EXPECT_EQ(j["methods"], nlohmann::json({"smoe", "ulr"}));
  EXPECT_EQ(j["cameras"][size_t(j["start"].get<int>())]["split"], "test");
  res = client.Get(("/groundtruth?camera=" + name).c_str());
  ASSERT_TRUE(res);
  EXPECT_EQ(res->body, ReadFile(ds.frames[size_t(test[0])].imagePath));

  // Ctrl-C: the server stops and RunViewer returns.
  RequestInterrupt(SIGINT);
  server.join();
  ClearInterrupt();
}

}  // namespace
}  // namespace smoe
