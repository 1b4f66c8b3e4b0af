// srf acquire RIG --out SCAN (or --rig RIG): capture a scan on the rig (acquire/capture.h).
// srf acquire --resume SCAN: continue an interrupted capture; srf acquire RIG --dry-run: the plan.

#include <fmt/format.h>

#include "acquire/capture.h"
#include "acquire/plan.h"
#include "cli/command.h"
#include "cli/usage.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/options.h"
#include "core/rig.h"
#include "pipeline/devices.h"
#include "scan/layout.h"

namespace srf::cli {
namespace {

struct AcquireArgs {
  std::shared_ptr<std::string> rig;
  std::string out, resume;
  bool dry_run = false, no_targets = false, keep_raw = false, yes = false;
  double sim_speed = 20;
  acquire::CaptureOptions defaults;
  OptionFlags flags;
};

int RunAcquire(const AcquireArgs& a) {
  const bool quiet = IsQuiet();  // the global -q, before or after the command
  if (a.resume.empty() == a.out.empty() && !a.dry_run)
    throw InputError("<flags>", "--out", "exactly one of --out SCAN and --resume SCAN");
  acquire::CaptureOptions options = a.defaults;
  ApplyOptionFlags(a.flags, &options);
  if (a.no_targets) options.targets = false;
  if (a.keep_raw) options.keep_raw = true;
  if (!a.resume.empty() &&
      (!a.flags.given.empty() || a.no_targets || a.keep_raw || !a.rig->empty()))
    throw InputError("<flags>", "--resume",
                     "no rig or capture options with --resume (the scan's journal has them)");
  CheckOptions(options, "<flags>");

  const fs::path rig_path = a.resume.empty() ? fs::path(*a.rig) : fs::path(a.resume) / layout::kRig;
  if (a.resume.empty() && a.rig->empty())
    throw InputError("<flags>", "RIG", "a rig file (srf acquire RIG.yaml --out SCAN)");
  const Rig rig = LoadRig(rig_path.string());
  if (a.dry_run) {
    fmt::print("{}", acquire::DescribePlan(rig, acquire::PlanCapture(rig, options), options));
    return 0;
  }

  acquire::CaptureRequest req;
  req.rig_path = rig_path;
  req.scan = a.resume.empty() ? fs::path(a.out) : fs::path(a.resume);
  req.resume = !a.resume.empty();
  if (!req.resume && !a.dry_run) RequireParentFolder(req.scan, "--out");
  req.options = options;
  req.show_progress = !quiet;
  const acquire::CaptureSummary s = pipeline::CaptureOnRig(rig, req, {a.sim_speed, a.yes});
  if (!quiet) fmt::print("{}", s.Describe());
  if (s.interrupted) {
    fmt::print(ErrorFile(), "srf: interrupted; resume with: {}\n",
               acquire::ResumeCommand(req.scan));
    return 130;
  }
  return 0;
}

}  // namespace

std::vector<Registered> RegisterAcquire(CLI::App* parent) {
  auto a = std::make_shared<AcquireArgs>();
  CLI::App* app = parent->add_subcommand(
      "acquire", "Capture a scan on a rig: backgrounds, targets, the object's HDR images");
  a->rig = AddRigArgument(app, /*required=*/false);
  app->add_option("--out", a->out, "the new scan folder (absent or empty)");
  app->add_option("--resume", a->resume, "continue the interrupted capture in this scan folder");
  app->add_flag("--dry-run", a->dry_run, "print the plan (counts, data, device time) and stop");
  app->add_flag("--no-targets", a->no_targets, "leave out the calibration target and sphere");
  app->add_flag("--keep-raw", a->keep_raw, "keep the raw exposure brackets in raw/");
  app->add_flag("--yes", a->yes, "do not wait for the operator at the console");
  app->add_option("--sim-speed", a->sim_speed,
                  "simulated rigs: how many times faster than real time the devices run");
  // The capture options (acquire/plan.h) as flags; the booleans have the switches above.
  acquire::CaptureOptions copy = a->defaults;
  copy.Visit([&](const char* key, auto& field, const char* help) {
    using T = std::decay_t<decltype(field)>;
    if constexpr (!std::is_same_v<T, bool>) {
      const std::string name = key;
      app->add_option_function<std::string>(
          FlagName(key), [a, name](const std::string& v) { a->flags.given[name] = v; },
          FlagHelp(help, field));
    }
  });
  return {{app, [a] { return RunAcquire(*a); }}};
}

}  // namespace srf::cli
