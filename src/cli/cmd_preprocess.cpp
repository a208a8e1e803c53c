// smoe preprocess DATASET --proxy PROXY.glb --out SAMPLES: posed images -> partitioned samples.
#include <chrono>

#include <fmt/format.h>

#include "commands.h"
#include "options.h"
#include "smoe/core/error.h"
#include "smoe/core/fs.h"
#include "smoe/core/memory.h"
#include "smoe/core/parallel.h"
#include "smoe/preprocess/preprocess.h"
#include "smoe/scene/builtin.h"
#include "smoe/scene/gltf.h"

namespace smoe::cli {

void AddPreprocessCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("preprocess", "Reproject a data set's training views onto a proxy into partitioned 6-D samples");
  struct Opts {
    std::string dataset, proxy, out, partition = "median", space = "3d", memory = "1G", depth = "proxy",
                depthType = "dataset", split = "train";
    int64_t blockSamples = 4096;
    double directionScale = 0.25;
    uint64_t seed = 0;
    int threads = 0;
    int holdoutViews = PreprocessParams().holdoutViews;
    DatasetOptions datasetOptions;
  };
  static Opts o;
  cmd->add_option("DATASET", o.dataset, "data-set folder or file (transforms.json, lightfield.json, ...)")->required();
  cmd->add_option("--proxy", o.proxy, "proxy geometry (glTF) with the data set's object paths")->required();
  cmd->add_option("--out", o.out, "output SAMPLES folder")->required();
  cmd->add_option("--partition", o.partition, "octree | median")->check(CLI::IsMember({"octree", "median"}))->capture_default_str();
  cmd->add_option("--space", o.space, "partition over 3d positions or 6d (position, direction)")
      ->check(CLI::IsMember({"3d", "6d"}))->capture_default_str();
  cmd->add_option("--block-samples", o.blockSamples, "target samples per block")->capture_default_str();
  cmd->add_option("--direction-scale", o.directionScale, "6d: weight of a direction unit, x object diagonal")->capture_default_str();
  cmd->add_option("--memory", o.memory, "bound on the working set (bytes; K, M, G suffixes)")->capture_default_str();
  cmd->add_option("--depth", o.depth, "proxy: cast pixel rays against the proxy; dataset: unproject the depth maps")
      ->check(CLI::IsMember({"proxy", "dataset"}))->capture_default_str();
  cmd->add_option("--depth-type", o.depthType, "dataset depth convention: dataset (declared) | auto | planar | euclidean")
      ->check(CLI::IsMember({"dataset", "auto", "planar", "euclidean"}))->capture_default_str();
  cmd->add_option("--split", o.split, "frames to use")->check(CLI::IsMember({"train", "val", "test", "all"}))->capture_default_str();
  cmd->add_option("--seed", o.seed, "seed of padding and shuffles")->capture_default_str();
  cmd->add_option("--threads", o.threads, "worker threads (0 = all cores)")->capture_default_str();
  AddDatasetOptions(cmd, o.datasetOptions);
  cmd->add_option("--holdout-views", o.holdoutViews,
                  "hold out every N-th view of the split (positions N/2, N/2 + N, ...) for the fit's validation; 0 = none")
      ->capture_default_str();
  cmd->callback([] {
    ReuseFreedMemory(/*oneArena=*/true);  // peak memory is bounded by --memory (core/memory.h)
    PreprocessParams p;
    p.depth = o.depth == "proxy" ? DepthSource::Proxy : DepthSource::Dataset;
    p.depthType = o.depthType == "auto"      ? DepthTypeChoice::Auto
                  : o.depthType == "planar"    ? DepthTypeChoice::Planar
                  : o.depthType == "euclidean" ? DepthTypeChoice::Euclidean
                                               : DepthTypeChoice::FromDataset;
    p.partition.type = o.partition == "octree" ? PartitionType::Octree : PartitionType::MedianCut;
    p.partition.space = o.space == "6d" ? PartitionSpace::Space6D : PartitionSpace::Space3D;
    p.partition.blockSamples = o.blockSamples;
    p.partition.directionScale = o.directionScale;
    p.partition.seed = o.seed;
    p.memoryBytes = ParseBytes(o.memory, "--memory");
    p.split = o.split;
    p.holdoutViews = o.holdoutViews;
    if (o.threads < 0) throw Error("--threads {} must be >= 0", o.threads);
    p.Validate();
    ThreadLimit limit(o.threads);
    const auto start = std::chrono::steady_clock::now();
    // Depth maps and object IDs are read only with --depth dataset.
    const bool depth = p.depth == DepthSource::Dataset;
    const Dataset ds = ReadDataset(o.dataset, DatasetFileChecks{true, depth, true, depth}, o.datasetOptions);
    const Scene proxy = LoadSceneArgument(o.proxy);
    // Into a fresh folder swapped in whole at the end: a failed or interrupted run leaves the
    // previous SAMPLES intact.
    const auto ours = [](const std::string& name, bool) {
      return name == "index.json" || name[0] == '.' ||
             (name.rfind("blocks-", 0) == 0 && name.size() > 4 && name.compare(name.size() - 4, 4, ".bin") == 0);
    };
    SamplesIndex index;
    BuildFolderAtomically(o.out, "SAMPLES", ours, [&](const std::string& tmp) { index = Preprocess(ds, proxy, p, tmp); });
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    int64_t samples = 0;
    for (int64_t n : index.stats.samplesPerObject) samples += n;
    if (index.params.contains("depth_type_note")) fmt::print("{}\n", index.params["depth_type_note"].get<std::string>());
    fmt::print("preprocess: {} samples in {} blocks from {} training pixels ({} missed, {} masked, {} invalid depth, "
               "{} outside fov), background ({:.3f}, {:.3f}, {:.3f}), {:.1f} s, {:.2f} M samples/s -> {}\n",
               samples, index.blocks.size(), index.stats.trainingPixels, index.stats.skippedMiss,
               index.stats.skippedMasked, index.stats.skippedInvalidDepth, index.stats.skippedOutsideFov,
               index.background.x(), index.background.y(), index.background.z(), secs, samples / secs / 1e6, o.out);
    if (!index.validationViews.empty()) {
      int64_t val = 0;
      for (const BlockInfo& b : index.blocks)
        if (b.validation) val += b.count - b.paddingCount;
      fmt::print("preprocess: {} held-out views (every {}th) give {} validation samples\n", index.validationViews.size(),
                 p.holdoutViews, val);
    }
  });
}

}  // namespace smoe::cli
