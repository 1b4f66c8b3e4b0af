// srf build SCAN [--force] [--depth 8] [--surfels N | --spacing M] [--pca-error E] ...

#include <fmt/format.h>

#include "build/stage.h"
#include "cli/command.h"
#include "core/options.h"

namespace srf::cli {
namespace {

struct BuildArgs {
  std::string scan;
  bool force = false;
  build::BuildOptions defaults;
  OptionFlags flags;
};

int RunBuild(const BuildArgs& a) {
  build::BuildOptions options = a.defaults;
  ApplyOptionFlags(a.flags, &options);
  CheckOptions(options, "<command line>");
  const build::BuildReport report = build::RunBuild(a.scan, options, a.force);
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
  AddOptionFlags(app, args->defaults, &args->flags);
  return {{app, [args] { return RunBuild(*args); }}};
}

}  // namespace srf::cli
