// `smoe scene list | export`, run as a user would.
#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>

#include "smoe/scene/builtin.h"
#include "smoe/scene/gltf.h"
#include "test_util.h"

namespace smoe {
namespace {

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) lines.push_back(line);
  return lines;
}

TEST(SceneCli, ListPrintsNameTabDescriptionDefaultFirst) {
  std::string out;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " scene list", &out), 0) << out;
  const std::vector<std::string> lines = Lines(out);
  const std::vector<BuiltinSceneInfo> scenes = BuiltinScenes();
  ASSERT_EQ(lines.size(), scenes.size()) << out;
  for (size_t i = 0; i < lines.size(); ++i) {
    const size_t tab = lines[i].find('\t');
    ASSERT_NE(tab, std::string::npos) << lines[i];
    EXPECT_EQ(lines[i].find('\t', tab + 1), std::string::npos) << lines[i];
    EXPECT_EQ(lines[i].substr(0, tab), scenes[i].name);
    EXPECT_EQ(lines[i].substr(tab + 1), scenes[i].description);
  }
  EXPECT_EQ(lines.front().substr(0, lines.front().find('\t')), "still-life");
}

TEST(SceneCli, ExportWritesALoadableScene) {
  const std::string out = test::TempDir() + "/sub/still.glb";
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " scene export still-life " + out, &log), 0) << log;
  ASSERT_TRUE(std::filesystem::exists(out));
  const Scene s = LoadGltf(out);
  const Scene expected = MakeBuiltinScene("still-life");
  EXPECT_EQ(s.ObjectNames(), expected.ObjectNames());
  EXPECT_EQ(s.TriangleCount(), expected.TriangleCount());
  EXPECT_EQ(s.lights.size(), expected.lights.size());
  EXPECT_EQ(s.textures.size(), expected.textures.size());
}

TEST(SceneCli, ExportAllWritesEveryScene) {
  const std::string dir = test::TempDir() + "/all";
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " scene export --all " + dir, &log), 0) << log;
  for (const BuiltinSceneInfo& info : BuiltinScenes()) {
    const std::string path = dir + "/" + info.name + ".glb";
    ASSERT_TRUE(std::filesystem::exists(path)) << path;
    EXPECT_EQ(LoadGltf(path).ObjectNames(), MakeBuiltinScene(info.name).ObjectNames());
  }
}

TEST(SceneCli, UnknownNameFailsWithOneLineListingValidNames) {
  const std::string dir = test::TempDir();
  std::string out;
  EXPECT_NE(test::Run(test::SmoeBinary() + " scene export teapot " + dir + "/t.glb", &out), 0);
  const std::vector<std::string> lines = Lines(out);
  ASSERT_EQ(lines.size(), 1u) << out;
  EXPECT_NE(lines[0].find("teapot"), std::string::npos) << out;
  for (const BuiltinSceneInfo& info : BuiltinScenes()) EXPECT_NE(lines[0].find(info.name), std::string::npos) << out;
  EXPECT_TRUE(std::filesystem::is_empty(dir)) << "nothing written";
}

TEST(SceneCli, BadArgumentsFailBeforeWriting) {
  const std::string dir = test::TempDir();
  std::string out;
  EXPECT_NE(test::Run(test::SmoeBinary() + " scene export still-life " + dir + "/x.obj", &out), 0);
  EXPECT_NE(out.find("x.obj"), std::string::npos) << out;
  EXPECT_NE(test::Run(test::SmoeBinary() + " scene export still-life", &out), 0);
  EXPECT_NE(test::Run(test::SmoeBinary() + " scene export still-life " + dir + "/a.glb --all " + dir, &out), 0);
  EXPECT_NE(test::Run(test::SmoeBinary() + " scene", &out), 0);
  EXPECT_TRUE(std::filesystem::is_empty(dir)) << "nothing written";
  EXPECT_EQ(test::Run(test::SmoeBinary() + " scene export --help", &out), 0);
  EXPECT_NE(out.find("--all"), std::string::npos) << out;
}

}  // namespace
}  // namespace smoe
