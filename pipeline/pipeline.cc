#include "pipeline/pipeline.h"

#include <algorithm>
#include <chrono>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>

#include "acquire/capture.h"
#include "bench/report.h"
#include "core/error.h"
#include "core/log.h"
#include "core/options.h"
#include "core/rig.h"
#include "render/render_stage.h"
#include "scan/layout.h"
#include "scan/scan_folder.h"
#include "sim/sim_world.h"

namespace srf::pipeline {
namespace {

using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// One stage's options: the config's section, then the assignments of this stage.
template <typename Options>
void FillStageOptions(Stage stage, const YAML::Node& config, const std::string& config_file,
                      const std::vector<std::string>& assignments, Options* o) {
  const std::string name = NameOf(stage);
  if (config && config[name]) OptionsFromYaml(config[name], config_file, name, o);
  OptionFlags flags;
  for (const std::string& s : assignments) {
    const size_t dot = s.find('.'), eq = s.find('=');
    if (dot == std::string::npos || eq == std::string::npos || eq < dot)
      throw InputError("<flags>", "--set", fmt::format("STAGE.KEY=VALUE, got \"{}\"", s));
    const std::string key = s.substr(dot + 1, eq - dot - 1);
    if (EnumFromName<Stage>(s.substr(0, dot), "<flags>", "--set") != stage) continue;
    bool known = false;
    Options copy = *o;
    copy.Visit([&](const char* k, auto&, const char*) { known = known || key == k; });
    if (!known)
      throw InputError(
          "<flags>", "--set",
          fmt::format("an option of {} (`srf {} --help` lists them), got \"{}\"", name, name, key));
    flags.given[key] = s.substr(eq + 1);
  }
  ApplyOptionFlags(flags, o);
  CheckOptions(*o, config_file.empty() ? "<flags>" : config_file);
}

// The chain's state between stages.
struct Chain {
  const fs::path& scan;
  const PipelineOptions& options;
  const Rig& rig;
  bool upstream_ran = false;  // a stage ran: every later one runs too

  bool Requested(Stage s) const { return s >= options.from && s <= options.to; }
  Force ForceOf(Stage s) const { return ForceIf(upstream_ran || options.force.count(s) > 0); }
};

// A finished capture is checked (same rig file and options) and skipped; an unfinished one is
// resumed, a missing one made.
void Acquire(Chain& chain, AcquireResult* out) {
  const fs::path& scan = chain.scan;
  const PipelineOptions& o = chain.options;
  std::optional<ScanFolder> folder;
  const nlohmann::json* rec = nullptr;
  if (fs::exists(scan / layout::kManifest)) {
    folder.emplace(ScanFolder::Open(scan));
    rec = folder->LastRecord("acquire");
  }
  const bool finished = rec && rec->value("status", "") == "ok";
  if (!chain.Requested(Stage::kAcquire)) {
    if (!finished)
      throw InputError(scan.string(), "acquire",
                       fmt::format("a finished capture before --from {}", NameOf(o.from)));
    return;
  }
  if (finished) {
    const bool same_rig = ReadFile(o.rig) == ReadFile(scan / layout::kRig);
    // A record made before an option existed lacks it; at its default it is the same capture.
    nlohmann::json options = OptionsToJson(o.capture);
    const acquire::CaptureOptions defaults;
    const nlohmann::json default_json = OptionsToJson(defaults);
    if (rec->contains("options") && (*rec)["options"].is_object())
      for (auto it = options.begin(); it != options.end();)
        if (acquire::IsCaptureOptionAddedLater(it.key()) && !(*rec)["options"].contains(it.key()) &&
            *it == default_json[it.key()])
          it = options.erase(it);
        else
          ++it;
    if (!same_rig || !folder->IsUpToDate(folder->BeginStage("acquire", options, {layout::kRig}),
                                         /*same_tool=*/false))
      throw InputError(
          scan.string(), "acquire",
          fmt::format("a capture made with this rig file and these capture options; {} "
                      "(capture into a new --out folder, or run --from calibrate)",
                      same_rig ? "its options or files differ"
                               : "its rig.yaml differs from " + o.rig.string()));
    {  // A record of an older srf is written again in the current format (a capture is kept).
      ScanLock lock(scan);
      ScanFolder::Open(scan).UpgradeOutputs("acquire", acquire::CaptureOutputs());
    }
    out->status = StageStatus::kSkipped;
    return;
  }
  acquire::CaptureRequest req;
  req.rig_path = o.rig;
  req.scan = scan;
  req.resume = fs::exists(scan / layout::kJournal);
  // A resumed capture runs on the scan's own rig file: the devices must be the same ones.
  if (req.resume && ReadFile(o.rig) != ReadFile(scan / layout::kRig))
    throw InputError(scan.string(), "rig.yaml",
                     "the rig file given with --rig, to resume its capture (it differs from " +
                         o.rig.string() + ")");
  req.options = o.capture;
  req.show_progress = !IsQuiet();
  const acquire::CaptureSummary s = CaptureOnRig(chain.rig, req, o.devices);
  out->status = s.interrupted ? StageStatus::kInterrupted
                : req.resume  ? StageStatus::kResumed
                              : StageStatus::kRan;
  out->units = s.units_total;
  out->units_resumed = s.units_resumed;
  out->software_s = s.software_s;
  out->device_s = s.device_model_s;
  chain.upstream_ran = true;
}

void Calibrate(Chain& chain, CalibrateResult* out) {
  if (!chain.Requested(Stage::kCalibrate)) return;
  const calibrate::ScanCalibrationResult r = calibrate::CalibrateScan(
      chain.scan, chain.options.calibrate, chain.ForceOf(Stage::kCalibrate));
  out->status = r.skipped ? StageStatus::kSkipped : StageStatus::kRan;
  if (r.skipped) return;
  chain.upstream_ran = true;
  out->rms_px = r.ba.rms_px;
  out->targets_found = r.detected;
  out->target_images = r.images;
  out->lamps_calibrated = r.lamps_calibrated;
  if (r.lamps_calibrated) out->lamp_spread_deg = r.lamps.fit.spread_deg;
  if (chain.rig.sim.IsDefined()) {
    auto world = sim::SimWorld::FromRig(chain.rig);
    out->truth = sim::CompareWithTruth(*world, r.rig);
  }
}

void Build(Chain& chain, BuildResult* out) {
  if (!chain.Requested(Stage::kBuild)) return;
  const fs::path& scan = chain.scan;
  const build::BuildReport r =
      build::RunBuild(scan, chain.options.build, chain.ForceOf(Stage::kBuild));
  out->status = r.ran.empty() ? StageStatus::kSkipped : StageStatus::kRan;
  if (r.ran.empty()) return;
  chain.upstream_ran = true;
  out->steps_run = r.ran;
  out->surfels = r.surfels;
  out->compressed = r.compressed;
  out->compression_ratio = r.pca.total.Ratio();
  out->worst_block_error = r.pca.total.worst_block_error;
  if (chain.rig.sim.IsDefined() && fs::exists(scan / layout::kSurfels))
    out->hull_truth = sim::CompareScanWithTruth(scan).hull;
}

void Render(Chain& chain, RenderResult* out) {
  const PipelineOptions& o = chain.options;
  if (!chain.Requested(Stage::kRender)) return;
  if (o.animation.empty()) {
    out->status = StageStatus::kNoAnimation;
    return;
  }
  render::RenderStageOptions stage;
  stage.render = o.render;
  stage.animation = o.animation;
  stage.video = o.video;
  stage.exposure = o.exposure;
  stage.quiet = IsQuiet();
  const render::RenderStageResult r =
      render::RenderScan(chain.scan, stage, chain.ForceOf(Stage::kRender));
  out->frames_dir = r.frames_dir;
  out->contact_sheet = r.contact_sheet;
  out->video = r.video;
  out->status = r.skipped ? StageStatus::kSkipped : StageStatus::kRan;
  if (r.skipped) return;
  chain.upstream_ran = true;
  double sum = 0;
  for (const auto& s : r.job.stats) {
    out->slowest_frame_s = std::max(out->slowest_frame_s, s.seconds_total);
    sum += s.seconds_total;
  }
  out->frames = r.job.frames;
  out->mean_frame_s = sum / double(std::max<size_t>(1, r.job.stats.size()));
  if (chain.rig.sim.IsDefined() && o.score) {
    ScoreOptions so;
    so.animation = o.animation;
    so.render = o.render;
    out->score = ScoreScan(chain.scan, so);
  }
}

// Runs one stage, timing it.
template <typename Result>
void Timed(void (*stage)(Chain&, Result*), Chain& chain, Result* out) {
  const auto t0 = Clock::now();
  stage(chain, out);
  out->seconds = Since(t0);
}

}  // namespace

std::string PipelineOptions::Check() const {
  if (from > to)
    return fmt::format("from: a stage not after to ({}), got {}", NameOf(to), NameOf(from));
  if (force.count(Stage::kAcquire))
    return "force: calibrate, build or render: a finished capture is never repeated into the "
           "same scan (capture into a new --out folder)";
  for (const std::string& m : {capture.Check(), calibrate.Check(), build.Check(), render.Check()})
    if (!m.empty()) return m;
  return {};
}

void SetStageOptions(const std::string& config_file, const std::vector<std::string>& assignments,
                     PipelineOptions* options) {
  YAML::Node config;
  if (!config_file.empty()) {
    if (!fs::exists(config_file)) throw InputError(config_file, "", "a run config file (YAML)");
    config = YAML::LoadFile(config_file);
    for (const auto& kv : config)
      EnumFromName<Stage>(kv.first.as<std::string>(), config_file, "<config section>");
  }
  FillStageOptions(Stage::kAcquire, config, config_file, assignments, &options->capture);
  FillStageOptions(Stage::kCalibrate, config, config_file, assignments, &options->calibrate);
  FillStageOptions(Stage::kBuild, config, config_file, assignments, &options->build);
  FillStageOptions(Stage::kRender, config, config_file, assignments, &options->render);
}

PipelineReport RunPipeline(const fs::path& scan, const PipelineOptions& options) {
  if (const std::string m = options.Check(); !m.empty()) throw InputError("<options>", "run", m);
  const auto t_all = Clock::now();
  const Rig rig = LoadRig(options.rig);
  Chain chain{scan, options, rig};
  PipelineReport report;
  Timed(Acquire, chain, &report.acquire);
  if (report.Interrupted()) {
    report.seconds = Since(t_all);
    return report;
  }
  Timed(Calibrate, chain, &report.calibrate);
  Timed(Build, chain, &report.build);
  Timed(Render, chain, &report.render);

  report.report_page = scan / layout::kReportPage;
  if (chain.upstream_ran || !fs::exists(report.report_page)) {
    bench::ReportOptions ro;
    if (!report.render.frames_dir.empty() && fs::is_directory(report.render.frames_dir))
      ro.frames = report.render.frames_dir.string();
    bench::WriteReport(scan, ro);
    report.report_written = true;
  }
  report.seconds = Since(t_all);
  return report;
}

}  // namespace srf::pipeline
