#include "smoe/fit/fit.h"
#include "smoe/fit/refine.h"

#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <cmath>

#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/interrupt.h"
#include "smoe/core/rng.h"
#include "smoe/model/model_io.h"
#include "smoe/model/regression.h"
#include "smoe/io/samples.h"
#include "test_util.h"

namespace smoe {
namespace {

struct Truth {
  Vec3d x, d, c;
  double sx, sd, sc;  // isotropic standard deviations (direction noise before normalising)
  double weight;
};

// Writes samples drawn from known Gaussians into a SAMPLES folder (one object, shuffled blocks).
std::string MakeSamples(const std::vector<Truth>& truth, int64_t n, int blocks, uint64_t seed,
                        const std::function<Vec3f(const Vec3f&, const Vec3f&)>& colour = {}) {
  Rng rng(seed);
  std::vector<Block> bl(blocks);
  double wsum = 0;
  for (const auto& t : truth) wsum += t.weight;
  for (int64_t i = 0; i < n; ++i) {
    double r = rng.UniformDouble() * wsum;
    size_t k = 0;
    while (k + 1 < truth.size() && (r -= truth[k].weight) > 0) ++k;
    const Truth& t = truth[k];
    Sample s;
    s.position = (t.x + t.sx * Vec3d(rng.Normal(), rng.Normal(), rng.Normal())).cast<float>();
    s.direction = (t.d + t.sd * Vec3d(rng.Normal(), rng.Normal(), rng.Normal())).normalized().cast<float>();
    s.color = (t.c + t.sc * Vec3d(rng.Normal(), rng.Normal(), rng.Normal())).cwiseMax(0.0).cwiseMin(1.0).cast<float>();
    if (colour) s.color = colour(s.position, s.direction);
    s.normal = (s.direction + Vec3f(0, 0, 1)).normalized();
    Block& b = bl[i % blocks];
    b.objectId = 0;
    b.samples.push_back(s);
  }
  SamplesIndex index;
  index.objects = {"obj"};
  index.stats.trainingPixels = n;
  const std::string dir = test::TempDir() + "/samples" + std::to_string(seed);
  WriteSamples(dir, bl, index);
  return dir;
}

std::vector<Truth> ThreeKernels() {
  return {{Vec3d(0, 0, 0), Vec3d(0, 0, 1), Vec3d(0.8, 0.2, 0.2), 0.05, 0.05, 0.02, 0.5},
          {Vec3d(1, 0, 0), Vec3d(0, 1, 0), Vec3d(0.2, 0.8, 0.2), 0.05, 0.05, 0.02, 0.3},
          {Vec3d(0, 1, 0.5), Vec3d(1, 0, 0), Vec3d(0.2, 0.2, 0.8), 0.05, 0.05, 0.02, 0.2}};
}

FitParams FullBatch(int K) {
  FitParams p;
  p.kernels = K;
  p.residualShare = 0;  // the base layer's EM alone
  p.fullBatch = true;
  p.maxIters = 30;
  p.patience = 100;
  p.dirFloor = 0.001;
  p.posFloor = 1e-4;
  p.colorFloor = 1e-4;
  return p;
}

TEST(Fit, RecoversThreeKernelMixture) {
  const auto truth = ThreeKernels();
  const std::string dir = MakeSamples(truth, 30000, 6, 1);
  FitParams p = FullBatch(3);
  p.exactEStep = true;
  const FitResult r = FitSamples(dir, p);
  ASSERT_EQ(r.model.objects.size(), 1u);
  const auto& ks = r.model.objects[0].kernels;
  ASSERT_EQ(ks.size(), 3u);
  for (const Truth& t : truth) {
    // The fitted kernel nearest in position.
    const Kernel* best = nullptr;
    for (const auto& k : ks)
      if (!best || (k.mean.head<3>() - t.x).norm() < (best->mean.head<3>() - t.x).norm()) best = &k;
    EXPECT_LT((best->mean.head<3>() - t.x).norm(), 0.01);
    EXPECT_LT((best->mean.tail<3>() - t.c).norm(), 0.01);
    EXPECT_NEAR(best->prior, t.weight, 0.02);
    EXPECT_NEAR(std::sqrt(best->cov(0, 0)), t.sx, 0.005);
    EXPECT_NEAR(std::sqrt(best->cov(6, 6)), t.sc, 0.003);
    EXPECT_GT(best->mean.segment<3>(3).dot(t.d), 0.99);
  }
}

TEST(Fit, FullBatchEmNeverDecreasesLikelihood) {
  const std::string dir = MakeSamples(ThreeKernels(), 6000, 3, 2);
  FitParams p = FullBatch(5);
  p.exactEStep = true;
  p.regularize = false;
  p.reseed = false;
  p.maxIters = 25;
  const FitResult r = FitSamples(dir, p);
  ASSERT_EQ(r.log.size(), 25u);
  for (size_t i = 1; i < r.log.size(); ++i)
    EXPECT_GE(r.log[i].logLikelihood, r.log[i - 1].logLikelihood - 1e-9) << "iteration " << i + 1;
  EXPECT_GT(r.log.back().logLikelihood, r.log.front().logLikelihood);
}

// Ctrl-C during a fit (a request made here after the third iteration) stops it at the next
// iteration boundary with Interrupted: no model is returned, so the command writes none.
TEST(Fit, InterruptionStopsAtTheNextIteration) {
  const std::string dir = MakeSamples(ThreeKernels(), 6000, 3, 2);
  FitParams p = FullBatch(5);
  p.maxIters = 25;
  int iterations = 0;
  EXPECT_THROW(FitSamples(dir, p,
                          [&](const FitIteration&) {
                            if (++iterations == 3) RequestInterrupt(SIGINT);
                          }),
               Interrupted);
  ClearInterrupt();
  EXPECT_EQ(iterations, 3);
  EXPECT_EQ(FitSamples(dir, p).log.size(), 25u);
}

TEST(Fit, OneKernelReproducesLinearColourField) {
  // c = A (x, d) + b, exactly linear: one kernel's expert is the least-squares fit, so with no
  // regularisation the regression reproduces it to the colour quantisation (1/65535).
  auto colour = [](const Vec3f& x, const Vec3f& d) {
    return Vec3f(0.5f + 0.2f * x[0] + 0.1f * d[2], 0.4f - 0.1f * x[1] + 0.2f * d[0], 0.3f + 0.1f * x[2] - 0.1f * d[1]);
  };
  const std::string dir = MakeSamples({{Vec3d(0, 0, 0), Vec3d(0, 0, 1), Vec3d(0, 0, 0), 0.3, 0.3, 0, 1}}, 20000, 2, 3,
                                      colour);
  FitParams p = FullBatch(1);
  p.regularize = false;
  p.reseed = false;
  p.maxIters = 3;
  p.refine = 0;  // EM's expert is exact; Adam's steps would leave it 4e-5 off
  const FitResult r = FitSamples(dir, p);
  RegressionParams rp;
  rp.lambertianFallback = false;
  const PreparedObject po = PrepareObject(r.model.objects[0].kernels, rp);
  Rng rng(8);
  double worst = 0;
  for (int i = 0; i < 500; ++i) {
    const Vec3f x = (0.3 * Vec3d(rng.Normal(), rng.Normal(), rng.Normal())).cast<float>();
    const Vec3f d = Vec3d(0.3 * rng.Normal(), 0.3 * rng.Normal(), 1).normalized().cast<float>();
    Vec6f u;
    for (int j = 0; j < 3; ++j) u[j] = x[j], u[3 + j] = d[j];
    worst = std::max(worst, double((EvaluateObjectAt(po, u, rp) - colour(x, d)).cwiseAbs().maxCoeff()));
  }
  EXPECT_LT(worst, 2e-4);
}

TEST(Fit, TruncatedEStepMatchesExact) {
  const std::string dir = MakeSamples(ThreeKernels(), 8000, 4, 4);
  FitParams p = FullBatch(3);
  p.maxIters = 10;
  p.truncation = 5;
  FitParams q = p;
  q.exactEStep = true;
  const FitResult a = FitSamples(dir, p), b = FitSamples(dir, q);
  const auto &ka = a.model.objects[0].kernels, &kb = b.model.objects[0].kernels;
  ASSERT_EQ(ka.size(), kb.size());
  for (size_t k = 0; k < ka.size(); ++k) {
    EXPECT_LT((ka[k].mean - kb[k].mean).cwiseAbs().maxCoeff(), 1e-3) << k;
    EXPECT_NEAR(ka[k].prior, kb[k].prior, 1e-3) << k;
  }
  EXPECT_NEAR(a.log.back().validationPsnr, b.log.back().validationPsnr, 0.05);
}

TEST(Fit, SameBytesForAnyThreadCount) {
  const std::string dir = MakeSamples(ThreeKernels(), 20000, 8, 5);
  FitParams p;
  p.kernels = 40;
  p.maxIters = 6;
  p.microbatch = 300;
  p.seed = 7;
  p.threads = 1;
  const std::string one = EncodeModel(FitSamples(dir, p).model);
  p.threads = 2;
  const std::string two = EncodeModel(FitSamples(dir, p).model);
  EXPECT_EQ(one, two);
  p.memory = 0;  // out of core: windows read from the block files give the same model
  EXPECT_EQ(EncodeModel(FitSamples(dir, p).model), one);
  p.seed = 8;
  EXPECT_NE(EncodeModel(FitSamples(dir, p).model), one);
}

// A flipped byte in a block is refused whatever --memory lets the fitter cache: out of core the
// windows cannot check checksums, so every block is verified whole first.
TEST(Fit, CorruptBlocksAreRefusedForAnyCacheSize) {
  const std::string dir = MakeSamples(ThreeKernels(), 5000, 2, 9);
  const SamplesIndex index = ReadSamplesIndex(dir);
  const BlockInfo& b = index.blocks.back();
  const std::string file = dir + "/" + b.file;
  std::string bytes = ReadFile(file);
  bytes[size_t(b.offset + b.bytes / 2)] ^= 0x10;
  WriteFileAtomically(file, bytes);
  FitParams p;
  p.kernels = 8;
  p.maxIters = 2;
  for (int64_t memory : {int64_t(0), int64_t(1024), FitParams().memory}) {
    p.memory = memory;
    EXPECT_NE(test::ErrorOf([&] { FitSamples(dir, p); }).find("checksum mismatch"), std::string::npos) << memory;
  }
}

TEST(Fit, ResumeContinuesIterations) {
  const std::string dir = MakeSamples(ThreeKernels(), 5000, 2, 6);
  FitParams p;
  p.kernels = 8;
  p.maxIters = 3;
  p.patience = 100;
  const FitResult a = FitSamples(dir, p);
  const std::string path = test::TempDir() + "/a.smoe";
  WriteModel(path, a.model);
  p.resume = path;
  const FitResult b = FitSamples(dir, p);
  ASSERT_FALSE(b.log.empty());
  EXPECT_EQ(b.log.front().iteration, 4);
  EXPECT_EQ(b.model.fitParams["iterations"], 6);
}

// A glossy sphere under a distant light, seen from cameras far away: colour = a texture of the
// position plus a highlight that is a function of the reflected direction alone. Each camera's
// samples are the visible points of a point set; every 8th camera goes to validation blocks.
struct GlossySet {
  std::string dir;
  int64_t training = 0, heldOut = 0;
};
GlossySet MakeGlossySamples(const std::string& name, uint64_t seed, float heldOutColourShift = 0.f) {
  Rng rng(seed);
  const Vec3f light = Vec3f(0.3f, 0.8f, 0.5f).normalized();
  std::vector<Vec3f> points;
  for (int i = 0; i < 6000; ++i)
    points.push_back(Vec3f(float(rng.Normal()), float(rng.Normal()), float(rng.Normal())).normalized());
  std::vector<Block> train(8), held(2);
  GlossySet out;
  for (int c = 0; c < 48; ++c) {
    const Vec3f cam = Vec3f(float(rng.Normal()), float(rng.Normal()), float(rng.Normal())).normalized();
    const bool isHeld = c % 8 == 4;
    for (size_t i = 0; i < points.size(); ++i) {
      const Vec3f& n = points[i];
      if (n.dot(cam) < 0.2f) continue;
      Sample s;
      s.position = 0.5f * n;
      s.direction = cam;
      s.normal = n;
      const Vec3f r = 2.f * n.dot(cam) * n - cam;
      const float texture = 0.35f + 0.15f * std::sin(9 * n.x()) * std::cos(7 * n.y());
      const float highlight = 0.6f * std::exp(-(1.f - r.dot(light)) / 0.02f);
      s.color = Vec3f::Constant(std::min(1.f, texture + highlight + (isHeld ? heldOutColourShift : 0.f)));
      std::vector<Block>& into = isHeld ? held : train;
      into[i % into.size()].samples.push_back(s);
      ++(isHeld ? out.heldOut : out.training);
    }
  }
  for (Block& b : held) b.validation = true;
  std::vector<Block> all = train;
  all.insert(all.end(), held.begin(), held.end());
  for (Block& b : all) {
    b.objectId = 0;
    Rng shuffle(seed, b.samples.size());
    for (size_t i = b.samples.size(); i > 1; --i) std::swap(b.samples[i - 1], b.samples[shuffle.UniformInt(uint32_t(i))]);
  }
  SamplesIndex index;
  index.objects = {"sphere"};
  index.stats.trainingPixels = out.training + out.heldOut;
  out.dir = test::TempDir() + "/" + name;
  WriteSamples(out.dir, all, index);
  return out;
}

// The residual layer (reflected directions, wide in position) carries the highlight to views
// between the training cameras, where the base layer alone, local in position and direction,
// cannot: on held-out views it must gain at least 2 dB at the same kernel budget. Measured by EM
// alone with the joint floor (slant 0, no refinement), as when this bound was set: the slanted
// floor (fit.h step 2) lifts both, the base layer alone more (layered 29.16 -> 29.54 dB, base
// only 27.03 -> 27.65), and a check below holds it to being better. Refinement (step 5, after
// the residual layer's EM, both layers) then adds 1.4 dB (30.99 dB).
TEST(Fit, ResidualLayerCarriesAHighlightToHeldOutViews) {
  const GlossySet set = MakeGlossySamples("glossy", 11);
  FitParams p;
  const double defaultSlant = p.slant;
  const int defaultRefine = p.refine;
  p.refine = 0;
  p.slant = 0;
  p.kernels = 600;
  p.maxIters = 40;
  p.finalIters = 0;
  const FitResult layered = FitSamples(set.dir, p);
  p.residualShare = 0;
  const FitResult baseOnly = FitSamples(set.dir, p);
  p.residualShare = FitParams().residualShare;
  p.slant = defaultSlant;
  const FitResult slanted = FitSamples(set.dir, p);
  EXPECT_GT(slanted.psnr, layered.psnr + 0.2) << "slanted " << slanted.psnr << " dB, joint floor " << layered.psnr;
  p.refine = defaultRefine;
  const FitResult refined = FitSamples(set.dir, p);
  EXPECT_GT(refined.psnr, slanted.psnr + 0.5) << "refined " << refined.psnr << " dB, EM only " << slanted.psnr;
  EXPECT_DOUBLE_EQ(refined.refinePsnrAfter, refined.psnr);
  // The default refines the residual layer too (step 5's last part): at least 0.2 dB more than
  // the base layer refined alone (measured: 30.99 against 30.48 dB; at the former constant rate
  // 1e-3, 30.87 against 30.44).
  p.refineResidual = 0;
  const FitResult baseRefined = FitSamples(set.dir, p);
  EXPECT_GT(refined.psnr, baseRefined.psnr + 0.2) << "both layers refined " << refined.psnr
                                                  << " dB, the base layer alone " << baseRefined.psnr;
  EXPECT_EQ(refined.refineResidualEpochMse.size(), size_t(FitParams().refineResidual));
  EXPECT_LT(refined.refineResidualEpochMse.back(), refined.refineResidualEpochMse.front());
  EXPECT_TRUE(baseRefined.refineResidualEpochMse.empty());
  EXPECT_EQ(layered.validationBy, "views");
  EXPECT_GT(layered.validationSamples, 0);
  EXPECT_EQ(layered.model.ResidualKernelCount(), 150);
  EXPECT_EQ(baseOnly.model.ResidualKernelCount(), 0);
  EXPECT_GT(layered.psnr, baseOnly.psnr + 2.0) << "layered " << layered.psnr << " dB, base only " << baseOnly.psnr;
  // Quantisation costs at most 0.1 dB of it.
  EXPECT_GT(layered.storedPsnr, layered.finalPsnr - 0.1);
}

// Held-out views never reach the training statistics before step 8: the same training blocks
// with other held-out colours give the same model bytes; with final iterations they train.
TEST(Fit, HeldOutViewsTrainOnlyInTheFinalIterations) {
  const GlossySet a = MakeGlossySamples("a", 12), b = MakeGlossySamples("b", 12, 0.3f);
  FitParams p;
  p.kernels = 200;
  p.maxIters = 8;
  p.finalIters = 0;
  const FitResult ra = FitSamples(a.dir, p), rb = FitSamples(b.dir, p);
  // The validation PSNR is stored in the model: compare the kernels.
  ASSERT_EQ(ra.model.KernelCount(), rb.model.KernelCount());
  for (size_t k = 0; k < ra.model.objects[0].kernels.size(); ++k)
    ASSERT_EQ(ra.model.objects[0].kernels[k].mean, rb.model.objects[0].kernels[k].mean) << k;
  for (size_t k = 0; k < ra.model.objects[0].residual.size(); ++k)
    ASSERT_EQ(ra.model.objects[0].residual[k].cov, rb.model.objects[0].residual[k].cov) << k;
  EXPECT_GT(ra.psnr, rb.psnr + 3.0);  // b's held-out colours are off by 0.3: its validation says so
  // Step 8: with refinement (the default) the base layer is refined on every view, without it
  // EM iterates; the residual layer iterates too unless it is refined (refineResidual).
  for (const int refine : {p.refine, 0}) {
    p.refine = refine;
    p.finalIters = 0;
    const FitResult r0 = FitSamples(a.dir, p);
    p.finalIters = 3;
    const FitResult fa = FitSamples(a.dir, p), fb = FitSamples(b.dir, p);
    EXPECT_NE(fa.model.objects[0].kernels[0].mean, fb.model.objects[0].kernels[0].mean) << "refine " << refine;
    EXPECT_EQ(fa.finalIters, 3);
    EXPECT_EQ(fa.finalRefineEpochs, FinalRefineEpochs(refine));
    EXPECT_EQ(fa.finalRefineEpochMse.size(), size_t(FinalRefineEpochs(refine)));
    int finals[2] = {0, 0};
    for (const FitIteration& it : fa.log)
      if (it.final) ++finals[it.layer];
    EXPECT_EQ(finals[0], refine > 0 ? 0 : 3);
    EXPECT_EQ(finals[1], refine > 0 && p.refineResidual > 0 ? 0 : 3);  // a refined residual layer is refined further
    // The reported validation PSNR is the one before the held-out views trained.
    EXPECT_DOUBLE_EQ(fa.psnr, r0.psnr);
  }
}

TEST(Fit, ShareKernels) {
  EXPECT_EQ(ShareKernels({100, 300, 0}, 8, 0), (std::vector<int64_t>{2, 6, 0}));
  // Fewer kernels than objects: still one each.
  EXPECT_EQ(ShareKernels({1000, 1000, 1000}, 1, 0), (std::vector<int64_t>{1, 1, 1}));
  // Capped at samples / 8.
  EXPECT_EQ(ShareKernels({16, 8000}, 1000, 0)[0], 2);
  EXPECT_EQ(ShareKernels({800, 800}, 10, 5), (std::vector<int64_t>{5, 5}));
}

TEST(Fit, RejectsImpossibleParameters) {
  FitParams p;
  p.kernels = 0;
  EXPECT_THROW(p.Validate(), Error);
  p = FitParams();
  p.stepPower = 0.3;
  EXPECT_THROW(p.Validate(), Error);
  p = FitParams();
  p.refineEndRate = 0;
  EXPECT_NE(test::ErrorOf([&] { p.Validate(); }).find("--refine-end-rate 0"), std::string::npos);
  p = FitParams();
  p.refineResidual = -1;
  EXPECT_NE(test::ErrorOf([&] { p.Validate(); }).find("--refine-residual -1"), std::string::npos);
  EXPECT_THROW(FitSamples(test::TempDir() + "/nothing", FitParams()), Error);
}

}  // namespace
}  // namespace smoe

namespace smoe {
namespace {

TEST(Refine, LowersTrainingErrorAndIsDeterministic) {
  // A colour field that is not linear (a sine in x): EM's few kernels leave an error the
  // refinement reduces.
  auto colour = [](const Vec3f& x, const Vec3f& d) {
    return Vec3f(0.5f + 0.4f * std::sin(6 * x[0]), 0.5f + 0.3f * d[0], 0.4f + 0.2f * std::cos(5 * x[1]));
  };
  const std::string dir = MakeSamples({{Vec3d(0, 0, 0), Vec3d(0, 0, 1), Vec3d(0, 0, 0), 0.4, 0.3, 0, 1}}, 20000, 4, 9,
                                      colour);
  FitParams p;
  p.kernels = 12;
  p.maxIters = 15;
  p.patience = 100;
  p.refine = 6;
  const FitResult r = FitSamples(dir, p);
  ASSERT_EQ(r.refineEpochMse.size(), 6u);
  EXPECT_LT(r.refineEpochMse.back(), 0.8 * r.refineInitialMse);
  EXPECT_GT(r.refinePsnrAfter, r.refinePsnrBefore);
  p.threads = 1;
  const std::string one = EncodeModel(FitSamples(dir, p).model);
  p.threads = 2;
  EXPECT_EQ(EncodeModel(FitSamples(dir, p).model), one);
  // --time-limit ends the refinement too (between minibatches), not only EM.
  p.timeLimit = 1e-6;
  const FitResult timed = FitSamples(dir, p);
  EXPECT_LT(timed.refineEpochMse.size(), size_t(p.refine));
}

// Samples that arrive sorted along the surface (as a block-by-block read gives them) must still
// be refined steadily: minibatches of neighbouring samples gave each kernel one burst of gradient
// per epoch, which Adam's momentum carried on without data: the training error rose epoch after
// epoch on ethiopian_head, and converged 250 times more slowly here. A row of kernels along x,
// a fast sine target, samples sorted by x.
TEST(Refine, SortedSamplesStillLowerTheErrorEveryEpoch) {
  const int K = 64;
  std::vector<Kernel> kernels(K);
  for (int k = 0; k < K; ++k) {
    Kernel& kn = kernels[k];
    kn.prior = 1.0 / K;
    kn.mean.setZero();
    kn.mean[0] = -1.0 + (k + 0.5) * 2.0 / K;
    kn.mean[5] = 1;
    kn.mean.tail<3>().setConstant(0.5);
    kn.cov = Mat9d::Identity() * 0.01;
    kn.cov(0, 0) = std::pow(1.0 / K, 2);
  }
  std::vector<float> y;
  Rng rng(3);
  const int n = 200000;
  std::vector<float> xs(n);
  for (float& x : xs) x = 2.f * rng.Uniform() - 1.f;
  std::sort(xs.begin(), xs.end());
  for (float x : xs) {
    const float d0 = 0.2f * (rng.Uniform() - 0.5f);
    const float vals[9] = {x, 0.1f * (rng.Uniform() - 0.5f), 0, d0, 0, std::sqrt(1 - d0 * d0),
                           0.5f + 0.4f * std::sin(31 * x), 0.5f + 0.3f * std::cos(23 * x), 0.5f + 0.5f * d0};
    y.insert(y.end(), vals, vals + 9);
  }
  RefineParams p;
  p.epochs = 5;
  const std::vector<Kernel> start = kernels;
  const RefineResult r = RefineObject(kernels, y, p);
  ASSERT_EQ(r.epochMse.size(), 5u);
  EXPECT_LT(r.epochMse[0], r.initialMse);
  for (int e = 1; e < 5; ++e) EXPECT_LT(r.epochMse[e], r.epochMse[e - 1]) << "epoch " << e;
  // Shuffled minibatches with sparse Adam: 0.0425 -> 1.1e-5 in five epochs; the batches in the
  // given order with dense Adam reached 0.0027 (0.064 of the start).
  EXPECT_LT(r.finalMse, 0.01 * r.initialMse);
  // With the cosine decay (endRate) the error still falls every epoch, and the steps shrink.
  std::vector<Kernel> decayed = start;
  p.endRate = 0.01;
  const RefineResult d = RefineObject(decayed, y, p);
  ASSERT_EQ(d.epochMse.size(), 5u);
  for (int e = 1; e < 5; ++e) EXPECT_LT(d.epochMse[e], d.epochMse[e - 1]) << "epoch " << e;
  EXPECT_LT(d.finalMse, 0.05 * d.initialMse);
  EXPECT_NE(d.finalMse, r.finalMse);
}

// The schedule: the full rate first, endRate x rate last, cosine between (monotone).
TEST(Refine, CosineDecayRunsFromTheRateToTheEndRate) {
  RefineParams p;
  p.learningRate = 2e-3;
  EXPECT_DOUBLE_EQ(RefineRate(p, 0.0), 2e-3);
  EXPECT_DOUBLE_EQ(RefineRate(p, 1.0), 2e-3);  // endRate 1: constant
  p.endRate = 0.05;
  EXPECT_DOUBLE_EQ(RefineRate(p, 0.0), 2e-3);
  EXPECT_NEAR(RefineRate(p, 1.0), 1e-4, 1e-15);
  EXPECT_NEAR(RefineRate(p, 0.5), 2e-3 * (0.05 + 0.95 * 0.5), 1e-15);
  for (int i = 1; i <= 100; ++i) EXPECT_LT(RefineRate(p, i / 100.0), RefineRate(p, (i - 1) / 100.0)) << i;
}

// The defaults are valid; each bad field is refused with its name and value, also by RefineObject.
TEST(Refine, ParamsValidateNamesTheField) {
  EXPECT_NO_THROW(RefineParams().Validate());
  RefineParams p;
  p.epochs = -1;
  EXPECT_NE(test::ErrorOf([&] { p.Validate(); }).find("epochs -1"), std::string::npos);
  p = RefineParams();
  p.learningRate = 0;
  EXPECT_NE(test::ErrorOf([&] { p.Validate(); }).find("learning rate 0"), std::string::npos);
  p = RefineParams();
  p.batch = 0;
  EXPECT_NE(test::ErrorOf([&] { p.Validate(); }).find("batch 0"), std::string::npos);
  p = RefineParams();
  p.truncation = std::nan("");
  EXPECT_NE(test::ErrorOf([&] { p.Validate(); }).find("truncation nan"), std::string::npos);
  p = RefineParams();
  p.endRate = 0;
  EXPECT_NE(test::ErrorOf([&] { p.Validate(); }).find("end rate 0"), std::string::npos);
  p.endRate = 1.5;
  EXPECT_NE(test::ErrorOf([&] { p.Validate(); }).find("end rate 1.5"), std::string::npos);
  std::vector<Kernel> none;
  EXPECT_THROW(RefineObject(none, {}, p), Error);
}

}  // namespace
}  // namespace smoe
