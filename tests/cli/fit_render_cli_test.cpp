// End to end through the command line: capture -> proxy -> preprocess -> fit -> render, on the
// tiny built-in scene at small resolution; and the errors of fit and render on bad input.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>

#include "smoe/core/fs.h"
#include "test_util.h"

namespace smoe {
namespace {
namespace fs = std::filesystem;

struct Pipeline {
  std::string dir, log;
  int status = -1;
};

// Built once per test binary (the stages take a few seconds together).
const Pipeline& TinyPipeline() {
  static Pipeline p = [] {
    Pipeline r;
    r.dir = test::TempDir() + "/tiny";
    const std::string s = test::SmoeBinary();
    const std::string d = r.dir;
    r.status = test::Run(s + " capture tiny --rig sphere --inward --count 24 --holdout 3 --res 48x48 --spp 2 --out " +
                             d + "/ds && " + s + " proxy tiny --ratio 0.5 --out " + d + "/proxy.glb && " + s +
                             " preprocess " + d + "/ds --proxy " + d + "/proxy.glb --out " + d + "/samples && " + s +
                             " fit " + d + "/samples --kernels 96 --max-iters 12 --seed 3 --out " + d + "/m.smoe",
                         &r.log);
    return r;
  }();
  return p;
}

TEST(FitRenderCli, FitWritesModelLogAndSummaryLast) {
  const Pipeline& p = TinyPipeline();
  ASSERT_EQ(p.status, 0) << p.log;
  EXPECT_TRUE(fs::exists(p.dir + "/m.smoe"));
  const auto log = nlohmann::json::parse(ReadFile(p.dir + "/m.smoe.fit.json"));
  ASSERT_FALSE(log["iterations"].empty());
  EXPECT_TRUE(log["iterations"][0].contains("validation_psnr"));
  EXPECT_EQ(log["params"]["kernels"], 96);
  // The last line is the summary: fit: <K> kernels, validation PSNR <X> dB (held-out views), <T> s
  std::string last = p.log.substr(0, p.log.find_last_not_of('\n') + 1);
  last = last.substr(last.find_last_of('\n') + 1);
  std::smatch m;
  ASSERT_TRUE(std::regex_match(
      last, m, std::regex(R"(fit: (\d+) kernels, validation PSNR ([0-9.]+) dB \(held-out views\), [0-9.]+ s)")))
      << last;
  EXPECT_LE(std::stoi(m[1]), 96);
  // Both layers ran, then the final step with the held-out views trained on: by default both
  // layers are refined there (refinement epochs, no EM iteration in the log).
  EXPECT_EQ(log["validation_by"], "views");
  EXPECT_GT(log["residual_kernels"].get<int>(), 0);
  const auto& its = log["iterations"];
  EXPECT_FALSE(its.back()["trained_on_held_out_views"].get<bool>());
  EXPECT_GT(log["refine"]["final_epochs"].get<int>(), 0);
  EXPECT_EQ(log["refine"]["residual_epoch_training_mse"].size(), size_t(log["params"]["refine_residual"].get<int>()));
  EXPECT_GT(log["params"]["refine_residual"].get<int>(), 0);
  // The summary reports the last validation PSNR of held-out views not yet trained on: after the
  // refinement (on by default), which follows the residual layer's last iteration before the
  // final ones and starts from that iteration's PSNR.
  const nlohmann::json* lastHeldOut = nullptr;
  for (const auto& it : its)
    if (!it["trained_on_held_out_views"].get<bool>()) lastHeldOut = &it;
  ASSERT_NE(lastHeldOut, nullptr);
  EXPECT_EQ((*lastHeldOut)["layer"], "residual");
  EXPECT_GT(log["params"]["refine"].get<int>(), 0);
  EXPECT_NEAR(log["refine"]["validation_psnr_before"].get<double>(), (*lastHeldOut)["validation_psnr"].get<double>(),
              1e-9);
  EXPECT_NEAR(std::stod(m[2]), log["refine"]["validation_psnr_after"].get<double>(), 0.005) << last;
  EXPECT_NEAR(log["validation_psnr"].get<double>(), log["refine"]["validation_psnr_after"].get<double>(), 1e-9);
  // Golden value of this fixed pipeline (seed 3); the tolerance absorbs float differences
  // between CPUs (AVX2 or not), not a change of algorithm. The fit's minibatches follow the
  // blocks and the order inside them, so a new median selection moves it: 16.37 dB from
  // 2026-12-15 (std::nth_element on the items), 17.06 dB with a histogram selection (tried,
  // reverted), 17.45 dB since 2026-12-19 (sampling selection and a stable split, which keeps
  // the same samples in each block, up to ties, in another order before the shuffle); 16.43 dB
  // since 2026-12-24, when validation moved from held-out samples to a held-out view (a harder
  // test: a view the model never saw) and the model got its residual layer; 16.62 dB since
  // 2026-12-25, with refinement on by default; 16.55 dB with the cosine-decayed rate and the
  // residual layer refined too (the same day).
  EXPECT_NEAR(std::stod(m[2]), 16.43, 0.5) << last;
}

TEST(FitRenderCli, SameSeedSameBytesForAnyThreadCount) {
  const Pipeline& p = TinyPipeline();
  ASSERT_EQ(p.status, 0) << p.log;
  std::string out;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " fit " + p.dir + "/samples --kernels 96 --max-iters 12 --seed 3 --threads 1 --out " +
                          p.dir + "/m1.smoe",
                      &out),
            0)
      << out;
  EXPECT_EQ(ReadFile(p.dir + "/m1.smoe"), ReadFile(p.dir + "/m.smoe"));
}

// The point viewer's default opening angle reaches the training camera nearest to every held-out
// view (the rig's spacing), so every held-out view draws samples; a tiny angle draws none and says so.
TEST(FitRenderCli, PointsDefaultAngleDrawsHeldOutViews) {
  const Pipeline& p = TinyPipeline();
  ASSERT_EQ(p.status, 0) << p.log;
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " render " + p.dir + "/samples --method points --dataset " + p.dir +
                          "/ds --split test --out " + p.dir + "/points",
                      &log),
            0)
      << log;
  EXPECT_NE(log.find("points drawn within"), std::string::npos) << log;
  EXPECT_EQ(log.find("no sample lies within"), std::string::npos) << log;
  const auto t = nlohmann::json::parse(ReadFile(p.dir + "/points/timing.json"));
  ASSERT_EQ(t["views"].size(), 3u);
  for (const auto& v : t["views"]) EXPECT_GT(v["points_drawn"].get<int64_t>(), 100) << v.dump();
  ASSERT_EQ(test::Run(test::SmoeBinary() + " render " + p.dir + "/samples --method points --angle 0.001 --dataset " +
                          p.dir + "/ds --split test --out " + p.dir + "/points-narrow",
                      &log),
            0)
      << log;
  EXPECT_NE(log.find("no sample lies within 0.0 degrees"), std::string::npos) << log;
}

TEST(FitRenderCli, RendersTestViewsWithTiming) {
  const Pipeline& p = TinyPipeline();
  ASSERT_EQ(p.status, 0) << p.log;
  const std::string out = p.dir + "/renders";
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " render " + p.dir + "/m.smoe --proxy " + p.dir + "/proxy.glb --dataset " + p.dir +
                          "/ds --split test --out " + out,
                      &log),
            0)
      << log;
  int pngs = 0;
  for (const auto& e : fs::directory_iterator(out)) {
    const std::string ext = e.path().extension().string();
    EXPECT_TRUE(ext == ".png" || e.path().filename() == "timing.json") << e.path();  // nothing else in RENDERS
    pngs += ext == ".png";
  }
  EXPECT_EQ(pngs, 3);
  const auto t = nlohmann::json::parse(ReadFile(out + "/timing.json"));
  for (const char* k : {"views", "mean", "threads", "width", "height", "method", "cull", "load_ms", "build_ms", "write_ms"})
    EXPECT_TRUE(t.contains(k)) << k;
  EXPECT_EQ(t["views"].size(), 3u);
  for (const char* k : {"name", "raycast_ms", "shade_ms", "total_ms", "kernels_per_pixel"})
    EXPECT_TRUE(t["views"][0].contains(k)) << k;
  EXPECT_EQ(t["method"], "smoe");
  EXPECT_EQ(t["cull"], "bvh");
  // A single camera writes camera.png at the requested size.
  ASSERT_EQ(test::Run(test::SmoeBinary() + " render " + p.dir + "/m.smoe --proxy " + p.dir +
                          "/proxy.glb --eye 0.6,0.5,0.6 --look-at 0,0,0 --res 40x30 --out " + p.dir + "/single",
                      &log),
            0)
      << log;
  EXPECT_TRUE(fs::exists(p.dir + "/single/camera.png"));
  // --repeat renders the camera several times, keeps the median frame and the same image.
  ASSERT_EQ(test::Run(test::SmoeBinary() + " render " + p.dir + "/m.smoe --proxy " + p.dir +
                          "/proxy.glb --eye 0.6,0.5,0.6 --look-at 0,0,0 --res 40x30 --repeat 3 --out " + p.dir + "/rep",
                      &log),
            0)
      << log;
  EXPECT_EQ(ReadFile(p.dir + "/rep/camera.png"), ReadFile(p.dir + "/single/camera.png"));
  EXPECT_EQ(nlohmann::json::parse(ReadFile(p.dir + "/rep/timing.json"))["repeat"], 3);
  const std::string cam = " --eye 0.6,0.5,0.6 --look-at 0,0,0 --res 40x30 --out " + p.dir + "/rep2";
  for (const std::string& bad : {" " + p.dir + "/m.smoe --proxy " + p.dir + "/proxy.glb --repeat 0" + cam,
                                " --method nearest --proxy " + p.dir + "/proxy.glb --dataset " + p.dir + "/ds --repeat 2" + cam}) {
    EXPECT_NE(test::Run(test::SmoeBinary() + " render" + bad, &log), 0) << bad;
    EXPECT_NE(log.find("--repeat"), std::string::npos) << log;
    EXPECT_FALSE(fs::exists(p.dir + "/rep2/timing.json")) << bad;
  }
}

TEST(FitRenderCli, BadInputGivesOneLineErrors) {
  const Pipeline& p = TinyPipeline();
  ASSERT_EQ(p.status, 0) << p.log;
  const std::string s = test::SmoeBinary();
  std::string out;
  // Corrupt model: one flipped byte.
  std::string bytes = ReadFile(p.dir + "/m.smoe");
  bytes[bytes.size() / 2] ^= 0x10;
  WriteFileAtomically(p.dir + "/bad.smoe", bytes);
  EXPECT_NE(test::Run(s + " render " + p.dir + "/bad.smoe --proxy " + p.dir + "/proxy.glb --dataset " + p.dir +
                          "/ds --out " + p.dir + "/r2",
                      &out),
            0);
  EXPECT_NE(out.find("bad.smoe"), std::string::npos) << out;
  EXPECT_NE(out.find("checksum"), std::string::npos) << out;
  // Truncated model.
  WriteFileAtomically(p.dir + "/short.smoe", bytes.substr(0, 100));
  EXPECT_NE(test::Run(s + " info " + p.dir + "/short.smoe", &out), 0);
  EXPECT_NE(test::Run(s + " fit " + p.dir + "/samples --kernels 0 --out " + p.dir + "/x.smoe", &out), 0);
  EXPECT_NE(out.find("--kernels"), std::string::npos) << out;
  EXPECT_NE(test::Run(s + " fit " + p.dir + "/nothing --out " + p.dir + "/x.smoe", &out), 0);
  EXPECT_NE(out.find("nothing"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(p.dir + "/x.smoe"));
  EXPECT_NE(test::Run(s + " render " + p.dir + "/m.smoe --dataset " + p.dir + "/ds --out " + p.dir + "/r3", &out), 0);
  EXPECT_NE(out.find("--proxy"), std::string::npos) << out;
}

TEST(FitRenderCli, BaselinesRenderFromTheTrainingViews) {
  const Pipeline& p = TinyPipeline();
  ASSERT_EQ(p.status, 0) << p.log;
  std::string log;
  for (const std::string m : {"ulr", "nearest"}) {
    const std::string out = p.dir + "/" + m;
    ASSERT_EQ(test::Run(test::SmoeBinary() + " render --method " + m + " --proxy " + p.dir + "/proxy.glb --dataset " + p.dir +
                            "/ds --split test --out " + out,
                        &log),
              0)
        << log;
    const auto t = nlohmann::json::parse(ReadFile(out + "/timing.json"));
    EXPECT_EQ(t["method"], m);
    EXPECT_EQ(t["views"].size(), 3u);
    EXPECT_EQ(t["training_views"], 24);
    EXPECT_EQ(t["training_bytes_raw"], 24 * 48 * 48 * 3);
    EXPECT_GT(t["training_bytes_png"].get<int64_t>(), 0);
  }
  // A model as INPUT makes no sense for a baseline; no proxy is an error too.
  EXPECT_NE(test::Run(test::SmoeBinary() + " render " + p.dir + "/m.smoe --method ulr --proxy " + p.dir + "/proxy.glb --dataset " +
                          p.dir + "/ds --out " + p.dir + "/u2",
                      &log),
            0);
  EXPECT_NE(log.find("takes no INPUT"), std::string::npos) << log;
  EXPECT_NE(test::Run(test::SmoeBinary() + " render --method nearest --dataset " + p.dir + "/ds --out " + p.dir + "/u3", &log), 0);
  EXPECT_NE(log.find("--proxy"), std::string::npos) << log;
}

// Renders into the folder of a data set's images would overwrite the ground truth (and eval
// would then score it against itself); into a SAMPLES folder they would mix with its blocks.
TEST(FitRenderCli, OutOverTheInputsIsRefused) {
  const Pipeline& p = TinyPipeline();
  ASSERT_EQ(p.status, 0) << p.log;
  const std::string before = ReadFile(p.dir + "/ds/images/0000.png");
  std::string log;
  for (const std::string& cmd :
       {" render " + p.dir + "/m.smoe --proxy " + p.dir + "/proxy.glb --dataset " + p.dir + "/ds --split train --out " + p.dir +
            "/ds/images",
        " render --method ulr --proxy " + p.dir + "/proxy.glb --training " + p.dir + "/ds --dataset " + p.dir +
            "/ds --split test --out " + p.dir + "/ds/images/",
        " render " + p.dir + "/samples --method points --dataset " + p.dir + "/ds --split test --out " + p.dir + "/samples"}) {
    EXPECT_NE(test::Run(test::SmoeBinary() + cmd, &log), 0) << cmd;
    EXPECT_NE(log.find("rendering there would overwrite or mix with it"), std::string::npos) << log;
  }
  EXPECT_EQ(ReadFile(p.dir + "/ds/images/0000.png"), before);
  EXPECT_FALSE(fs::exists(p.dir + "/samples/timing.json"));
}

// Outputs are built beside and swapped in whole: a render with fewer views leaves no stale
// view, a folder holding files smoe did not write is refused untouched, and a preprocess that
// fails half-way leaves the previous SAMPLES as they were.
TEST(FitRenderCli, OutputsAreReplacedWholeOrNotAtAll) {
  const Pipeline& p = TinyPipeline();
  ASSERT_EQ(p.status, 0) << p.log;
  const std::string s = test::SmoeBinary(), out = p.dir + "/swap";
  std::string log;
  const std::string ulr = s + " render --method ulr --proxy " + p.dir + "/proxy.glb --training " + p.dir + "/ds --dataset " +
                          p.dir + "/ds --out " + out + " --split ";
  ASSERT_EQ(test::Run(ulr + "train", &log), 0) << log;
  ASSERT_EQ(test::Run(ulr + "test", &log), 0) << log;
  size_t pngs = 0;
  for (const auto& e : fs::directory_iterator(out)) pngs += e.path().extension() == ".png";
  EXPECT_EQ(pngs, 3u);  // the 3 test views, none of the 24 training views
  std::ofstream(out + "/notes.txt") << "mine";
  EXPECT_NE(test::Run(ulr + "test", &log), 0);
  EXPECT_NE(log.find("holds 'notes.txt', which smoe did not write there"), std::string::npos) << log;
  EXPECT_TRUE(fs::exists(out + "/notes.txt"));

  // A copy of the data set with a truncated image: preprocess fails while reprojecting.
  const std::string bad = p.dir + "/bad-ds";
  fs::copy(p.dir + "/ds", bad, fs::copy_options::recursive);
  const std::string image = bad + "/images/0005.png";
  const std::string bytes = ReadFile(image);
  std::ofstream(image, std::ios::binary | std::ios::trunc) << bytes.substr(0, bytes.size() / 2);
  const std::string samples = p.dir + "/samples-copy";
  ASSERT_EQ(test::Run(s + " preprocess " + p.dir + "/ds --proxy " + p.dir + "/proxy.glb --out " + samples, &log), 0) << log;
  const std::string index = ReadFile(samples + "/index.json");
  EXPECT_NE(test::Run(s + " preprocess " + bad + " --proxy " + p.dir + "/proxy.glb --out " + samples, &log), 0);
  EXPECT_NE(log.find("0005.png"), std::string::npos) << log;
  EXPECT_EQ(ReadFile(samples + "/index.json"), index);
  for (const auto& e : fs::directory_iterator(p.dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

// --kernels beyond one per 8 samples is capped, and the fit says so (it used to be silent).
TEST(FitRenderCli, CappedKernelBudgetIsWarned) {
  const Pipeline& p = TinyPipeline();
  ASSERT_EQ(p.status, 0) << p.log;
  std::string log;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " fit " + p.dir + "/samples --kernels 1000000 --max-iters 1 --out " + p.dir +
                          "/capped.smoe",
                      &log),
            0)
      << log;
  EXPECT_NE(log.find("warning: the base layer gets"), std::string::npos) << log;
  EXPECT_NE(log.find("of the 750000 kernels asked for"), std::string::npos) << log;
}

TEST(FitRenderCli, DepthOracleIsLabelledAndNeedsDepth) {
  const Pipeline& p = TinyPipeline();
  ASSERT_EQ(p.status, 0) << p.log;
  std::string log;
  const std::string out = p.dir + "/ulr-oracle";
  ASSERT_EQ(test::Run(test::SmoeBinary() + " render --method ulr --geometry depth --dataset " + p.dir + "/ds --split test --out " +
                          out,
                      &log),
            0)
      << log;
  EXPECT_NE(log.find("ORACLE"), std::string::npos) << log;
  const auto t = nlohmann::json::parse(ReadFile(out + "/timing.json"));
  EXPECT_EQ(t["geometry"], "depth-oracle");
  EXPECT_EQ(t["size"]["what"], "training images (PNG)");
  ASSERT_EQ(test::Run(test::SmoeBinary() + " eval " + out + " --dataset " + p.dir + "/ds", &log), 0) << log;
  const auto e = nlohmann::json::parse(ReadFile(out + ".eval/eval.json"));
  EXPECT_EQ(e["method"], "ulr (depth oracle)") << "every table names the oracle";
  EXPECT_GT(e["mean"]["psnr"].get<double>(), 15.0);
  // Not for SMoE, not with --res (the depth maps have the views' own size).
  EXPECT_NE(test::Run(test::SmoeBinary() + " render " + p.dir + "/m.smoe --geometry depth --proxy " + p.dir + "/proxy.glb --dataset " +
                          p.dir + "/ds --out " + p.dir + "/o2",
                      &log),
            0);
  EXPECT_NE(log.find("--geometry depth is for --method ulr or nearest"), std::string::npos) << log;
  EXPECT_NE(test::Run(test::SmoeBinary() + " render --method ulr --geometry depth --res 16x16 --dataset " + p.dir + "/ds --out " +
                          p.dir + "/o3",
                      &log),
            0);
  EXPECT_NE(log.find("not --eye or --res"), std::string::npos) << log;
}

TEST(FitRenderCli, InfoDescribesAModel) {
  const Pipeline& p = TinyPipeline();
  ASSERT_EQ(p.status, 0) << p.log;
  std::string out;
  ASSERT_EQ(test::Run(test::SmoeBinary() + " info " + p.dir + "/m.smoe", &out), 0) << out;
  EXPECT_NE(out.find("kernels"), std::string::npos) << out;
  EXPECT_NE(out.find("bits per training pixel"), std::string::npos) << out;
  EXPECT_NE(out.find("ball"), std::string::npos) << out;
  EXPECT_NE(out.find("fit log: " + p.dir + "/m.smoe.fit.json (this model's)"), std::string::npos) << out;
  // The log of another fit beside a model (two fits raced for one --out) is named as such.
  const std::string other = p.dir + "/other.smoe";
  ASSERT_EQ(test::Run(test::SmoeBinary() + " fit " + p.dir + "/samples --kernels 40 --max-iters 2 --out " + other, &out), 0)
      << out;
  fs::copy_file(p.dir + "/m.smoe.fit.json", other + ".fit.json", fs::copy_options::overwrite_existing);
  ASSERT_EQ(test::Run(test::SmoeBinary() + " info " + other, &out), 0) << out;
  EXPECT_NE(out.find("belongs to another fit"), std::string::npos) << out;
}

// smoe export: the model's kernels and the samples as PLY; the checks of the file's contents are
// in tests/export/ply_test.cpp, these check the command around them.
TEST(ExportCli, ModelAndSamplesAsPly) {
  const Pipeline& p = TinyPipeline();
  ASSERT_EQ(p.status, 0) << p.log;
  const std::string s = test::SmoeBinary(), out = test::TempDir();
  std::string log;
  ASSERT_EQ(test::Run(s + " export " + p.dir + "/m.smoe --ply " + out + "/k.ply --residual", &log), 0) << log;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(log, m, std::regex(R"(: (\d+) kernels -> )"))) << log;
  const std::string head = ReadFile(out + "/k.ply").substr(0, 400);
  EXPECT_NE(head.find("element vertex " + m[1].str() + "\n"), std::string::npos) << head;
  EXPECT_NE(head.find("base and residual"), std::string::npos) << head;

  ASSERT_EQ(test::Run(s + " export " + p.dir + "/samples --ply " + out + "/s.ply --max-points 500", &log), 0) << log;
  ASSERT_TRUE(std::regex_search(log, m, std::regex(R"(: (\d+) samples -> )"))) << log;
  EXPECT_LE(std::stoi(m[1]), 500);
  EXPECT_GT(std::stoi(m[1]), 400);

  // Wrong combinations and names: one line, non-zero, nothing written.
  EXPECT_NE(test::Run(s + " export " + p.dir + "/m.smoe --ply " + out + "/k.txt", &log), 0);
  EXPECT_NE(log.find("must end in .ply"), std::string::npos) << log;
  EXPECT_NE(test::Run(s + " export " + p.dir + "/samples --ply " + out + "/x.ply --residual", &log), 0);
  EXPECT_NE(log.find("applies to a model"), std::string::npos) << log;
  EXPECT_NE(test::Run(s + " export " + p.dir + "/m.smoe --ply " + out + "/x.ply --max-points 5", &log), 0);
  EXPECT_NE(log.find("apply to SAMPLES"), std::string::npos) << log;
  EXPECT_NE(test::Run(s + " export " + p.dir + "/ds/transforms.json --ply " + out + "/x.ply", &log), 0);
  EXPECT_NE(log.find("transforms.json"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(out + "/x.ply"));
}

}  // namespace
}  // namespace smoe
