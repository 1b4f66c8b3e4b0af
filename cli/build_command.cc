// srf build SCAN [--force] [--depth 8] [--surfels N | --spacing M] [--pca-error E] ...
//   [--steps silhouettes,hull,surfels,reflectance] [--shard I/N | --shard slurm] [--merge]

#include <fmt/format.h>

#include "build/stage.h"
#include "cli/command.h"
#include "core/error.h"
#include "core/options.h"
#include "core/shard.h"

namespace srf::cli {
namespace {

struct BuildArgs {
  std::string scan;
  bool force = false, merge = false;
  std::string shard, steps;
  build::BuildOptions defaults;
  OptionFlags flags;
};

int RunBuild(const BuildArgs& a) {
  build::BuildOptions options = a.defaults;
  ApplyOptionFlags(a.flags, &options);
  CheckOptions(options, "<command line>");
  if (!a.shard.empty()) {
    if (!a.steps.empty() || a.merge)
      throw InputError("<flags>", "--shard", "no --steps or --merge with it (a shard compresses)");
    const build::BuildShardReport report =
        build::RunBuildShard(a.scan, options, ParseShard(a.shard, "--shard"), ForceIf(a.force));
    fmt::print("{}", report.Summary());
    return 0;
  }
  build::BuildSteps steps;
  if (!a.steps.empty() && !steps.Parse(a.steps))
    throw InputError("<flags>", "--steps",
                     fmt::format("a comma-separated list of {}, got \"{}\"",
                                 NameList<build::BuildStep>(" and "), a.steps));
  steps.require_parts = a.merge;
  const build::BuildReport report = build::RunBuild(a.scan, options, ForceIf(a.force), steps);
  fmt::print("{}", report.Summary());
  return 0;
}

}  // namespace

std::vector<Registered> RegisterBuild(CLI::App* parent) {
  CLI::App* app = parent->add_subcommand(
      "build",
      "Silhouettes, visual hull, surfels, visibility and the compressed reflectance field of a "
      "calibrated scan");
  auto args = std::make_shared<BuildArgs>();
  app->add_option("scan", args->scan, "the scan folder")->required();
  app->add_flag("--force", args->force, "rerun every step even when it is up to date");
  app->add_option("--steps", args->steps,
                  fmt::format("run only these steps: {} (comma-separated)",
                              NameList<build::BuildStep>(" and ")));
  app->add_option("--shard", args->shard,
                  "compress only views v % N == I into srf/parts/ (I/N, or \"slurm\" in an "
                  "array task); merge with a plain build or --merge");
  app->add_flag("--merge", args->merge,
                "take every view's compression from the shards' parts; fail naming the missing "
                "shards instead of compressing a view here");
  AddOptionFlags(app, args->defaults, &args->flags);
  return {{app, [args] { return RunBuild(*args); }}};
}

}  // namespace srf::cli
