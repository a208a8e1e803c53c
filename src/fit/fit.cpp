// The fitter's driver (algorithm and citations in fit.h): objects and their blocks, the
// validation sets (held-out views and held-out samples), the base layer's EM run, then the
// residual layer's on the base layer's colour errors in reflected-direction space, and the model.
// Parallelism: objects in parallel here; within an object the E-step over fixed-size chunks and
// the statistics over kernels (estep.cpp, mstep.cpp).
#include "smoe/fit/fit.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "fit_internal.h"
#include "smoe/core/error.h"
#include "smoe/core/interrupt.h"
#include "smoe/core/parallel.h"
#include "smoe/core/progress.h"
#include "smoe/fit/refine.h"
#include "smoe/model/model_io.h"

namespace smoe {
namespace {

using namespace fit;
using Clock = std::chrono::steady_clock;

// Validation samples of one object: y (kY floats, centred, sorted spatially, base-layer space),
// their normals, and once the base layer is fitted, its colour there and the residual-space y.
struct ValSet {
  std::vector<float> y, n, base, yr;
  int64_t Count() const { return static_cast<int64_t>(y.size() / kY); }
};

// Squared colour errors summed over a validation set: of the layer being fitted alone (base
// stage), or of the final colour clamp(base + 2 residual - 1) (residual stage, regression.h).
double SetSse(const PreparedObject& po, const ValSet& v, bool residual) {
  const std::vector<float>& y = residual ? v.yr : v.y;
  const int64_t n = v.Count();
  if (n == 0) return 0;
  constexpr int kGroup = 16;
  const int64_t groups = (n + kGroup - 1) / kGroup;
  std::vector<double> sse(static_cast<size_t>((groups + 15) / 16), 0.0);
  // The residual layer is evaluated as the renderer evaluates it.
  const RegressionParams rp = residual ? ResidualParams(RegressionParams()) : RegressionParams();
  ThreadLocal<RegressionScratch> scratch;
  ParallelFor(groups, 16, [&](int64_t g0, int64_t g1) {
    RegressionScratch& rs = scratch.Get();
    float u[6 * kGroup], rgb[3 * kGroup];
    double s = 0;
    for (int64_t g = g0; g < g1; ++g) {
      const int64_t a = g * kGroup;
      const int m = static_cast<int>(std::min<int64_t>(kGroup, n - a));
      for (int i = 0; i < m; ++i)
        for (int j = 0; j < 6; ++j) u[j * m + i] = y[kY * (a + i) + j];
      EvaluateObject(po, PointsSoA{u, m, m}, rp, Vec3f::Zero(), rgb, nullptr, &rs);
      for (int i = 0; i < m; ++i)
        for (int c = 0; c < 3; ++c) {
          const size_t at = size_t(a + i);
          const float pred = residual ? std::clamp(v.base[3 * at + c] + 2.f * rgb[3 * i + c] - 1.f, 0.f, 1.f)
                                      : rgb[3 * i + c];
          const double d = double(pred) - v.y[kY * at + 6 + c];
          s += d * d;
        }
    }
    sse[size_t(g0 / 16)] = s;
  });
  double total = 0;
  for (double s : sse) total += s;
  return total;
}

// v.base: the base layer's colour at the validation samples.
void FillBase(const PreparedObject& base, ValSet& v) {
  const int64_t n = v.Count();
  v.base.assign(3 * size_t(n), 0.f);
  RegressionScratch scratch;
  float u[6 * 16];
  for (int64_t a = 0; a < n; a += 16) {
    const int m = static_cast<int>(std::min<int64_t>(16, n - a));
    for (int k = 0; k < m; ++k)
      for (int j = 0; j < 6; ++j) u[j * m + k] = v.y[kY * (a + k) + j];
    EvaluateObject(base, PointsSoA{u, m, m}, RegressionParams(), Vec3f::Zero(), v.base.data() + 3 * a, nullptr,
                   &scratch);
  }
}

// The residual layer's share of the colour, 2 res(x, r) - 1 (regression.h, "Layers"), at
// base-space samples y (centred) with their normals: what refining the base layer adds to it.
std::vector<float> ResidualOffset(const PreparedObject& res, const std::vector<float>& y,
                                  const std::vector<float>& normals) {
  const int64_t n = static_cast<int64_t>(y.size() / kY);
  std::vector<float> off(3 * size_t(n));
  constexpr int kGroup = 16;
  const RegressionParams rp = ResidualParams(RegressionParams());
  ThreadLocal<RegressionScratch> scratch;
  ParallelFor((n + kGroup - 1) / kGroup, 64, [&](int64_t g0, int64_t g1) {
    RegressionScratch& rs = scratch.Get();
    float u[6 * kGroup], nn[3 * kGroup], ur[6 * kGroup], rgb[3 * kGroup];
    for (int64_t g = g0; g < g1; ++g) {
      const int64_t a = g * kGroup;
      const int m = static_cast<int>(std::min<int64_t>(kGroup, n - a));
      for (int i = 0; i < m; ++i) {
        for (int j = 0; j < 6; ++j) u[j * m + i] = y[kY * (a + i) + j];
        for (int j = 0; j < 3; ++j) nn[j * m + i] = normals[3 * (a + i) + j];
      }
      ReflectDirections(PointsSoA{u, m, m}, nn, m, ur);
      EvaluateObject(res, PointsSoA{ur, m, m}, rp, Vec3f::Zero(), rgb, nullptr, &rs);
      for (int i = 0; i < 3 * m; ++i) off[3 * size_t(a) + i] = 2.f * rgb[i] - 1.f;
    }
  });
  return off;
}

double Psnr(double sse, int64_t n) {
  if (n == 0) return 0.0;
  const double mse = sse / (3.0 * static_cast<double>(n));
  return mse > 0 ? std::min(100.0, 10.0 * std::log10(1.0 / mse)) : 100.0;
}

Model ToModel(const std::vector<ObjectFit>& objs, const SamplesIndex& index, const FitParams& p, bool residual) {
  Model m;
  m.background = index.background;
  m.trainingPixels = index.stats.trainingPixels;
  for (const auto& b : index.blocks) m.bounds.Extend(b.bounds);
  m.objects.resize(index.objects.size());
  for (size_t i = 0; i < index.objects.size(); ++i) m.objects[i].name = index.objects[i];
  for (const ObjectFit& o : objs) {
    ModelObject& mo = m.objects[o.id];
    mo.samples = o.id < static_cast<int>(index.stats.samplesPerObject.size()) ? index.stats.samplesPerObject[o.id] : 0;
    mo.bounds = o.bounds;
    mo.kernels = residual ? o.base : o.kernels;
    if (residual) mo.residual = o.kernels;
    for (Kernel& k : mo.kernels) k.mean.head<3>() += o.origin;
    for (Kernel& k : mo.residual) k.mean.head<3>() += o.origin;
  }
  m.fitParams = p.ToJson();
  return m;
}

// Uniform prefix windows of the given blocks' stored ranges [from[i], count) holding about
// `want` samples in all (blocks are shuffled, so a prefix of each is a uniform subsample).
void ReadSubsample(const SampleSource& src, const SamplesIndex& index, const std::vector<int>& blocks,
                   const std::vector<int64_t>& from, int64_t want, ValSet& v) {
  int64_t avail = 0;
  for (size_t i = 0; i < blocks.size(); ++i) avail += index.blocks[size_t(blocks[i])].count - from[i];
  const double frac = avail > 0 ? std::min(1.0, static_cast<double>(want) / static_cast<double>(avail)) : 0.0;
  for (size_t i = 0; i < blocks.size(); ++i) {
    const int64_t count = index.blocks[size_t(blocks[i])].count;
    const int64_t take = frac >= 1.0 ? count - from[i]
                                     : static_cast<int64_t>(std::ceil(frac * static_cast<double>(count - from[i])));
    src.Read(blocks[i], from[i], from[i] + take, v.y, &v.n);
  }
}

}  // namespace

FitResult FitSamples(const std::string& folder, const FitParams& p,
                     const std::function<void(const FitIteration&)>& onIteration) {
  p.Validate();
  const auto start = Clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  ThreadLimit limit(p.threads);
  const SamplesIndex index = ReadSamplesIndex(folder);
  std::vector<int> trainBlocks, valBlocks;
  for (size_t b = 0; b < index.blocks.size(); ++b) (index.blocks[b].validation ? valBlocks : trainBlocks).push_back(int(b));
  if (trainBlocks.empty()) throw Error("{}: SAMPLES holds no training blocks; nothing to fit", folder);

  // Held-out samples: the last fraction of every training block (stored indices).
  int64_t stored = 0, padding = 0;
  for (int b : trainBlocks) stored += index.blocks[size_t(b)].count, padding += index.blocks[size_t(b)].paddingCount;
  const double frac = std::min(p.validationFraction,
                               stored > 0 ? static_cast<double>(p.validationMax) / static_cast<double>(stored) : 0.0);
  const int64_t nonRepeat = index.StoredSamples() - index.PaddingSamples();
  const bool cache = nonRepeat * (15 * 4 + 8) <= p.memory;
  SampleSource src(folder, index, cache);
  const bool residual = p.residualShare > 0 && src.HasNormals();

  std::vector<ObjectFit> objs;
  std::vector<int> objOf(index.objects.size(), -1);
  for (int b : trainBlocks) {
    const BlockInfo& bi = index.blocks[size_t(b)];
    if (objOf[bi.objectId] < 0) {
      objOf[bi.objectId] = static_cast<int>(objs.size());
      ObjectFit o;
      o.id = bi.objectId;
      o.name = index.objects[bi.objectId];
      objs.push_back(std::move(o));
    }
    ObjectFit& o = objs[objOf[bi.objectId]];
    o.blocks.push_back(b);
    const int64_t nval = static_cast<int64_t>(std::floor(frac * static_cast<double>(bi.count)));
    o.trainEnd.push_back(bi.count - nval);
    const double keep = bi.count > 0 ? 1.0 - static_cast<double>(bi.paddingCount) / static_cast<double>(bi.count) : 0;
    o.trainCount.push_back(static_cast<int64_t>(std::llround(keep * static_cast<double>(bi.count - nval))));
    o.bounds.Extend(bi.bounds);
  }
  std::sort(objs.begin(), objs.end(), [](const ObjectFit& a, const ObjectFit& b) { return a.id < b.id; });
  for (size_t i = 0; i < objs.size(); ++i) objOf[size_t(objs[i].id)] = int(i);
  std::vector<int64_t> perObject(index.objects.size(), 0);
  for (ObjectFit& o : objs) {
    o.nTrain = std::accumulate(o.trainCount.begin(), o.trainCount.end(), int64_t(0));
    o.origin = o.bounds.Center().cast<double>();
    o.diag = std::max(static_cast<double>(o.bounds.Diagonal()), 1e-6);
    perObject[o.id] = o.nTrain;
  }
  const auto setFloors = [&](double posFloor, double dirFloor) {
    for (ObjectFit& o : objs) {
      o.reg.head<3>().setConstant(std::pow(posFloor * o.diag, 2));
      o.reg.segment<3>(3).setConstant(dirFloor * dirFloor);
      o.reg.tail<3>().setConstant(p.colorFloor * p.colorFloor);
      o.slant = p.regularize ? p.slant : 0;
    }
  };

  // Validation sets per object: held-out views (validation blocks, at most viewValidationMax
  // samples in all) and held-out samples of the training views.
  std::vector<ValSet> viewVal(objs.size()), sampleVal(objs.size());
  {
    std::vector<std::vector<int>> vb(objs.size());
    for (int b : valBlocks) {
      const int oi = objOf[size_t(index.blocks[size_t(b)].objectId)];
      if (oi >= 0) vb[size_t(oi)].push_back(b);  // an object with held-out samples only is never fitted
    }
    int64_t valStored = 0;
    for (int b : valBlocks) valStored += index.blocks[size_t(b)].count;
    for (size_t i = 0; i < objs.size(); ++i) {
      ObjectFit& o = objs[i];
      for (size_t k = 0; k < o.blocks.size(); ++k)
        src.Read(o.blocks[k], o.trainEnd[k], index.blocks[size_t(o.blocks[k])].count, sampleVal[i].y, &sampleVal[i].n);
      int64_t mine = 0;
      for (int b : vb[i]) mine += index.blocks[size_t(b)].count;
      const int64_t want = valStored > 0 ? (p.viewValidationMax * mine + valStored - 1) / valStored : 0;
      ReadSubsample(src, index, vb[i], std::vector<int64_t>(vb[i].size(), 0), want, viewVal[i]);
      for (ValSet* v : {&viewVal[i], &sampleVal[i]}) {
        Center(v->y, o.origin);
        SortSpatially(v->y, &v->n, 3);
      }
    }
  }
  int64_t nView = 0, nSample = 0;
  for (size_t i = 0; i < objs.size(); ++i) nView += viewVal[i].Count(), nSample += sampleVal[i].Count();
  const bool byViews = nView > 0;

  // PSNR of both validation sets for the layer being fitted (residualStage: the final colour).
  const auto psnr = [&](bool residualStage) {
    std::vector<double> sv(objs.size(), 0.0), ss(objs.size(), 0.0);
    ParallelForEach(static_cast<int64_t>(objs.size()), [&](int64_t i) {
      const ObjectFit& o = objs[size_t(i)];
      // An object whose residual share rounded to nothing keeps its base layer's colour.
      const bool layered = residualStage && !o.kernels.empty();
      const std::vector<Kernel>& ks = residualStage && o.kernels.empty() ? o.base : o.kernels;
      if (ks.empty()) return;
      const PreparedObject po = PrepareObject(ks, RegressionParams(), o.name);
      sv[size_t(i)] = SetSse(po, viewVal[size_t(i)], layered);
      ss[size_t(i)] = SetSse(po, sampleVal[size_t(i)], layered);
    });
    return std::pair<double, double>(Psnr(std::accumulate(sv.begin(), sv.end(), 0.0), nView),
                                     Psnr(std::accumulate(ss.begin(), ss.end(), 0.0), nSample));
  };

  FitResult result;
  result.validationSamples = nView;
  result.sampleValidationSamples = nSample;
  result.validationBy = byViews ? "views" : "samples";
  result.stop = "max-iters";

  // One layer's EM run: iterations until the stopping rule, the iteration limit or the time
  // (fit.h, step 6). Returns the number of iterations run.
  // fixed > 0: exactly that many iterations, without the stopping rule (the final iterations
  // with the held-out views, step 8).
  const auto runLayer = [&](int layer, int iterOffset, double timeLimit, int fixed) {
    const bool res = layer == 1;
    const double layerStart = elapsed();
    std::vector<FitIteration>& log = result.log;
    const size_t first = log.size();
    if (fixed == 0) {
      const auto [v0, s0] = psnr(res);
      (res ? result.residualInitialPsnr : result.initialPsnr) = byViews ? v0 : s0;
    }
    std::string stop = "max-iters";
    int it = 0;
    for (; it < (fixed > 0 ? fixed : p.maxIters); ++it) {
      ThrowIfInterrupted();
      if (timeLimit > 0 && elapsed() - layerStart >= timeLimit) {
        stop = "time-limit";
        break;
      }
      const int t = iterOffset + it;
      ParallelForEach(static_cast<int64_t>(objs.size()), [&](int64_t i) {
        try {
          Step(objs[size_t(i)], t, src, p);
        } catch (const Error& e) {
          throw Error("object '{}'{}: {}", objs[size_t(i)].name, res ? " (residual layer)" : "", e.what());
        }
      });
      FitIteration fi;
      fi.layer = layer;
      fi.iteration = t + 1;
      fi.final = fixed > 0;
      double ll = 0;
      int64_t cnt = 0;
      for (const ObjectFit& o : objs) {
        ll += o.llSum, cnt += o.llCount;
        fi.alive += Alive(o, p);
        fi.reseeded += o.reseeded;
      }
      fi.logLikelihood = cnt > 0 ? ll / static_cast<double>(cnt) : 0;
      const auto [vp, sp] = psnr(res);
      fi.validationPsnr = byViews ? vp : sp;
      fi.sampleValidationPsnr = sp;
      fi.seconds = elapsed();
      log.push_back(fi);
      if (onIteration) onIteration(fi);
      const size_t L = log.size() - first;
      if (fixed == 0 && L > static_cast<size_t>(p.patience) &&
          log.back().validationPsnr - log[first + L - 1 - p.patience].validationPsnr < p.tol) {
        stop = "converged";
        ++it;
        break;
      }
    }
    if (fixed > 0) return it;
    result.stop = stop;
    (res ? result.residualStop : result.baseStop) = stop;
    return it;
  };

  // The base layer: from a resumed model (matched by object name) or seeded.
  const double baseShare = residual ? 1.0 - p.residualShare : 1.0;
  const double baseTime = p.timeLimit > 0 ? p.timeLimit * baseShare : 0.0;
  setFloors(p.posFloor, p.dirFloor);
  int baseOffset = 0, residualOffset = 0;
  Model prev;
  if (!p.resume.empty()) {
    prev = ReadModel(p.resume);
    baseOffset = prev.fitParams.value("iterations", 0);
    residualOffset = prev.fitParams.value("residual_iterations", 0);
    for (ObjectFit& o : objs) {
      const auto it = std::find_if(prev.objects.begin(), prev.objects.end(),
                                   [&](const ModelObject& mo) { return mo.name == o.name; });
      if (it == prev.objects.end() || it->kernels.empty())
        throw Error("{}: has no kernels for object '{}' of {}", p.resume, o.name, folder);
      o.kernels = it->kernels;
      for (Kernel& k : o.kernels) k.mean.head<3>() -= o.origin;
      InitStats(o);
    }
  } else {
    const int perObjectBase = p.kernelsPerObject > 0 ? std::max(1, int(std::lround(p.kernelsPerObject * baseShare))) : 0;
    const int64_t baseBudget = std::max<int64_t>(1, std::llround(double(p.kernels) * baseShare));
    const std::vector<int64_t> share = ShareKernels(perObject, baseBudget, perObjectBase);
    // An object gets at most one kernel per 8 of its samples: say so when that caps the budget.
    if (p.kernelsPerObject <= 0) {
      const int64_t got = std::accumulate(share.begin(), share.end(), int64_t(0));
      if (got < baseBudget)
        Warn("the base layer gets {} of the {} kernels asked for: an object gets at most one kernel per 8 of its "
             "training samples ({} in all)",
             got, baseBudget, std::accumulate(perObject.begin(), perObject.end(), int64_t(0)));
    }
    ParallelForEach(static_cast<int64_t>(objs.size()), [&](int64_t i) {
      Initialise(objs[size_t(i)], static_cast<int>(share[objs[size_t(i)].id]), src, p, 0);
    });
  }
  int baseIters = runLayer(0, baseOffset, baseTime, 0);

  // Gradient refinement of the base layer (fit.h, step 5) on a prefix of every block's training
  // part (uniform: the samples of a block are shuffled), base-space samples. With `resid`, that
  // layer is held fixed and its contribution added (the model's colour is refined). Returns the
  // training MSE per epoch.
  using Layer = std::vector<Kernel> ObjectFit::*;
  // residualSpace: the residual layer itself is refined, on the residual-space samples of the
  // source as it stands (the base layer is then already in their colours).
  const auto refineLayer = [&](int epochs, double* initialMse, Layer baseK, Layer resid, bool residualSpace) {
    if (!residualSpace) src.UseBaseSpace();
    const double rfrac = std::min(1.0, static_cast<double>(p.refineSamples) /
                                           static_cast<double>(std::max<int64_t>(1, nonRepeat)));
    RefineParams rp;
    rp.epochs = epochs;
    rp.learningRate = p.refineRate;
    rp.endRate = p.refineEndRate;
    rp.seed = p.seed;
    if (p.timeLimit > 0) rp.timeUp = [&] { return elapsed() >= p.timeLimit; };
    std::vector<double> epochMse;
    double weightSum = 0, init = 0;
    int64_t total = 0;
    for (const ObjectFit& o : objs)
      if (!(o.*baseK).empty())
        for (size_t i = 0; i < o.blocks.size(); ++i)
          total += static_cast<int64_t>(std::ceil(rfrac * static_cast<double>(o.trainCount[i])));
    Progress progress(fmt::format("refine {}{} epochs", residualSpace ? "residual layer, " : "", epochs),
                      total * epochs);
    rp.progress = &progress;
    for (ObjectFit& o : objs) {
      if ((o.*baseK).empty()) continue;
      std::vector<float> y, normals, offset;
      const bool withResid = resid && !(o.*resid).empty();
      for (size_t i = 0; i < o.blocks.size(); ++i)
        src.Read(o.blocks[i], 0, static_cast<int64_t>(std::ceil(rfrac * static_cast<double>(o.trainEnd[i]))), y,
                 withResid ? &normals : nullptr);
      Center(y, o.origin);
      if (withResid) offset = ResidualOffset(PrepareObject(o.*resid, RegressionParams(), o.name), y, normals);
      const RefineResult rr = RefineObject(o.*baseK, y, rp, withResid ? &offset : nullptr);
      const double w = static_cast<double>(y.size() / kY);
      weightSum += w;
      init += w * rr.initialMse;
      // Fewer epochs only when --time-limit ended them (then later objects may have none).
      epochMse.resize(std::max(epochMse.size(), rr.epochMse.size()), 0.0);
      for (size_t e = 0; e < rr.epochMse.size(); ++e) epochMse[e] += w * rr.epochMse[e];
    }
    if (weightSum > 0) {
      init /= weightSum;
      for (double& m : epochMse) m /= weightSum;
    }
    if (initialMse) *initialMse = init;
    return epochMse;
  };
  if (p.refine > 0 && !residual) {
    result.refinePsnrBefore = result.log.empty() ? result.initialPsnr : result.log.back().validationPsnr;
    result.refineEpochMse = refineLayer(p.refine, &result.refineInitialMse, &ObjectFit::kernels, nullptr, false);
    const auto [vp, sp] = psnr(false);
    result.refinePsnrAfter = byViews ? vp : sp;
  }
  result.basePsnr = p.refine > 0 && !residual ? result.refinePsnrAfter
                                     : (result.log.empty() ? result.initialPsnr : result.log.back().validationPsnr);
  result.psnr = result.basePsnr;

  // The base layer's colour at the validation samples, and their residual-space copies.
  const auto residualValidation = [&](const std::vector<PreparedObject>& base) {
    ParallelForEach(static_cast<int64_t>(objs.size()), [&](int64_t i) {
      for (ValSet* v : {&viewVal[size_t(i)], &sampleVal[size_t(i)]}) {
        const int64_t n = v->Count();
        FillBase(base[size_t(objs[size_t(i)].id)], *v);
        v->yr = v->y;
        for (int64_t k = 0; k < n; ++k) {
          float* ys = v->yr.data() + kY * k;
          const float* ns = v->n.data() + 3 * k;
          const float t = 2.f * (ns[0] * ys[3] + ns[1] * ys[4] + ns[2] * ys[5]);
          Vec3f r(t * ns[0] - ys[3], t * ns[1] - ys[4], t * ns[2] - ys[5]);
          if (r.squaredNorm() > 0) r.normalize();
          for (int j = 0; j < 3; ++j) ys[3 + j] = r[j];
          for (int c = 0; c < 3; ++c) ys[6 + c] = std::clamp(0.5f * (ys[6 + c] - v->base[3 * k + c] + 1.f), 0.f, 1.f);
        }
      }
    });
  };
  // The base layer prepared (object-centred), by object ID, as the residual layer's source needs it.
  std::vector<PreparedObject> preparedBase(index.objects.size());
  std::vector<Vec3d> origin(index.objects.size(), Vec3d::Zero());
  const auto prepareBase = [&] {
    for (ObjectFit& o : objs) {
      preparedBase[size_t(o.id)] = PrepareObject(o.base, RegressionParams(), o.name);
      origin[size_t(o.id)] = o.origin;
    }
  };

  int residualIters = 0;
  if (residual) {
    // The residual layer on the base layer's colour errors (fit.h, step 7).
    for (ObjectFit& o : objs) o.base = o.kernels;
    prepareBase();
    residualValidation(preparedBase);
    src.UseResidualSpace(preparedBase, origin);
    setFloors(p.residualPosFloor, p.residualDirFloor);
    const auto prevHas = [&](const ObjectFit& o) {
      const auto it = std::find_if(prev.objects.begin(), prev.objects.end(),
                                   [&](const ModelObject& mo) { return mo.name == o.name; });
      return it != prev.objects.end() && !it->residual.empty() ? &*it : nullptr;
    };
    const int perObjectRes =
        p.kernelsPerObject > 0 ? std::max(1, int(std::lround(p.kernelsPerObject * p.residualShare))) : 0;
    const std::vector<int64_t> share =
        ShareKernels(perObject, std::llround(double(p.kernels) * p.residualShare), perObjectRes, 0);
    if (p.resume.empty() || std::none_of(objs.begin(), objs.end(), prevHas)) residualOffset = 0;
    ParallelForEach(static_cast<int64_t>(objs.size()), [&](int64_t i) {
      ObjectFit& o = objs[size_t(i)];
      if (const ModelObject* mo = residualOffset > 0 ? prevHas(o) : nullptr) {
        o.kernels = mo->residual;
        for (Kernel& k : o.kernels) k.mean.head<3>() -= o.origin;
        InitStats(o);
      } else {
        Initialise(o, static_cast<int>(share[o.id]), src, p, 1);
      }
    });
    residualIters = runLayer(1, residualOffset, p.timeLimit > 0 ? std::max(0.0, p.timeLimit - elapsed()) : 0.0, 0);
    result.psnr = result.log.empty() || result.log.back().layer != 1 ? result.residualInitialPsnr
                                                                      : result.log.back().validationPsnr;
    if (p.refine > 0) {
      // The base layer is refined once the residual layer exists, for the model's colour: refined
      // first, it took up the highlights the residual layer carries to novel views (on the glossy
      // sphere of Fit.ResidualLayerCarriesAHighlightToHeldOutViews, held-out views 0.8 dB below EM
      // alone, 2.2 dB below refining here).
      result.refinePsnrBefore = result.psnr;
      result.refineEpochMse =
          refineLayer(p.refine, &result.refineInitialMse, &ObjectFit::base, &ObjectFit::kernels, false);
      prepareBase();
      residualValidation(preparedBase);
      src.UseResidualSpace(preparedBase, origin);
      if (p.refineResidual > 0)
        result.refineResidualEpochMse = refineLayer(p.refineResidual, nullptr, &ObjectFit::kernels, nullptr, true);
      const auto [vp, sp] = psnr(true);
      result.refinePsnrAfter = result.psnr = byViews ? vp : sp;
    }
  }

  // Step 8: the held-out views join the training blocks for finalIters more iterations of each
  // layer (the base layer first, then the residual layer on the new base layer's errors), so the
  // model is made from every view; the validation PSNR reported is the one before.
  if (byViews && p.finalIters > 0 && !(p.timeLimit > 0 && elapsed() >= p.timeLimit)) {
    for (int b : valBlocks) {
      const BlockInfo& bi = index.blocks[size_t(b)];
      const int oi = objOf[size_t(bi.objectId)];
      if (oi < 0) continue;
      ObjectFit& o = objs[size_t(oi)];
      o.blocks.push_back(b);
      o.trainEnd.push_back(bi.count);
      o.trainCount.push_back(bi.count - bi.paddingCount);
      o.nTrain += bi.count - bi.paddingCount;
    }
    setFloors(p.posFloor, p.dirFloor);
    for (ObjectFit& o : objs) {
      if (residual) std::swap(o.kernels, o.base);  // kernels: base layer, base: residual layer
      InitStats(o);
    }
    src.UseBaseSpace();
    if (p.refine > 0) {
      // EM iterations would pull a refined base layer back toward the likelihood optimum (on
      // ethiopian_head they undid 1.16 of the 1.22 dB refinement gained); it is refined further instead.
      result.finalRefineEpochs = FinalRefineEpochs(p.refine);
      result.finalRefineEpochMse = refineLayer(result.finalRefineEpochs, nullptr, &ObjectFit::kernels,
                                               residual ? &ObjectFit::base : nullptr, false);
    } else {
      baseIters += runLayer(0, baseOffset + baseIters, 0.0, p.finalIters);
    }
    if (residual) {
      for (ObjectFit& o : objs) std::swap(o.kernels, o.base);  // kernels: residual layer, base: base layer
      prepareBase();
      residualValidation(preparedBase);
      src.UseResidualSpace(preparedBase, origin);
      setFloors(p.residualPosFloor, p.residualDirFloor);
      if (p.refine > 0 && p.refineResidual > 0) {
        // A refined residual layer is refined further, for the reason the base layer is.
        refineLayer(FinalRefineEpochs(p.refineResidual), nullptr, &ObjectFit::kernels, nullptr, true);
      } else {
        for (ObjectFit& o : objs) InitStats(o);
        residualIters += runLayer(1, residualOffset + residualIters, 0.0, p.finalIters);
      }
    }
    result.finalIters = p.finalIters;
  }

  result.model = ToModel(objs, index, p, residual);
  result.model.fitParams["iterations"] = baseOffset + baseIters;
  result.model.fitParams["validation_psnr"] = result.psnr;
  result.model.fitParams["validation_by"] = result.validationBy;
  result.model.fitParams["stop"] = result.baseStop;
  if (residual) {
    result.model.fitParams["residual_iterations"] = residualOffset + residualIters;
    result.model.fitParams["residual_stop"] = result.residualStop;
    result.model.fitParams["base_validation_psnr"] = result.basePsnr;
  }
  // The model's validation PSNR as fitted and as stored (quantised, or rounded to float32): their
  // difference is the cost of the encoding. After step 8 the validation samples are no longer
  // held out; the difference still is.
  const auto modelPsnr = [&](const Model& m) {
    std::vector<double> sse(objs.size(), 0.0);
    ParallelForEach(static_cast<int64_t>(objs.size()), [&](int64_t i) {
      const ObjectFit& o = objs[size_t(i)];
      const ModelObject& mo = m.objects[size_t(o.id)];
      const auto centred = [&](std::vector<Kernel> ks) {
        for (Kernel& k : ks) k.mean.head<3>() -= o.origin;
        return PrepareObject(ks, RegressionParams(), o.name);
      };
      ValSet v = byViews ? viewVal[size_t(i)] : sampleVal[size_t(i)];
      const PreparedObject base = centred(mo.kernels);
      if (mo.residual.empty()) {
        sse[size_t(i)] = SetSse(base, v, false);
        return;
      }
      // The final colour adds this model's base layer (the residual-space copy yr only lends
      // its positions and reflected directions, which do not depend on the base layer).
      FillBase(base, v);
      sse[size_t(i)] = SetSse(centred(mo.residual), v, true);
    });
    return Psnr(std::accumulate(sse.begin(), sse.end(), 0.0), byViews ? nView : nSample);
  };
  result.finalPsnr = modelPsnr(result.model);
  result.storedPsnr = modelPsnr(RoundTrip(result.model, p.storage));
  result.model.fitParams["stored_validation_psnr"] = result.storedPsnr;
  result.seconds = elapsed();
  return result;
}

}  // namespace smoe
