// srf run --rig R --out SCAN [--anim A]: acquire, calibrate, build and render in order, each
// stage skipped when its last successful record in SCAN/scan.json has the same options, inputs
// and tool version (scan/scan_folder.h). A stage that runs makes every later stage run too, as a
// changed node does in Meshroom's cache. Acquisition is never repeated into a scan that holds a
// finished capture (that would throw a capture away); an unfinished one is resumed from its
// journal. Ends with a table of the stages and, when render ran, the paths of the MP4, a
// contact sheet of the frames and the report page.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <set>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <yaml-cpp/yaml.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "acquire/capture.h"
#include "bench/report.h"
#include "build/stage.h"
#include "calibrate/scan_calibration.h"
#include "cli/command.h"
#include "cli/stages.h"
#include "core/calibrated_rig.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/image.h"
#include "core/log.h"
#include "core/options.h"
#include "core/rig.h"
#include "core/surfels.h"
#include "render/render_job.h"
#include "scan/layout.h"
#include "scan/scan_folder.h"
#include "sim/sim_world.h"
#include "sim/target_captures.h"
#include "sim/truth_compare.h"

namespace srf::cli {
namespace {

const std::vector<std::string> kStages = {"acquire", "calibrate", "build", "render"};

int StageIndex(const std::string& name, const std::string& flag) {
  const auto it = std::find(kStages.begin(), kStages.end(), name);
  if (it == kStages.end())
    throw InputError("<flags>", flag,
                     fmt::format("acquire, calibrate, build or render, got \"{}\"", name));
  return int(it - kStages.begin());
}

struct RunArgs {
  std::string rig, out, anim, from = "acquire", to = "render", config;
  std::vector<std::string> force, set;
  double sim_speed = 20;
  double exposure = std::nan("");  // PNG tone mapping in stops; NaN: from the scan's images
  bool yes = false, no_video = false;
};

// Stops that bring the 99.5th percentile of the first captured image half a stop below white (the
// animation's lights add up): a scan's radiance
// scale is its sensor's (a captured scan's values are in the hundreds), and a renderer light of
// intensity 1 gives what a capture lamp gave.
double AutoExposure(const fs::path& scan, const Rig& rig) {
  const std::string rel = layout::HdrImage(rig.cameras.at(0).id, 0, 0, 0);
  if (!fs::exists(scan / rel)) return 0;
  const Image im = ReadExr(scan / rel);
  std::vector<float> v(im.data.begin(), im.data.end());
  if (v.empty()) return 0;
  const size_t k = size_t(0.995 * double(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k] > 0 && std::isfinite(v[k]) ? -std::log2(double(v[k])) - 0.5 : 0;
}

struct StageRow {
  std::string stage, status;
  double seconds = 0;
  std::string figures;
};

// The options of one stage: defaults, then the run config's section, then --set stage.key=value.
template <typename Options>
void StageOptions(const std::string& stage, const RunArgs& a, const YAML::Node& config,
                  Options* o) {
  if (config && config[stage]) OptionsFromYaml(config[stage], a.config, stage, o);
  OptionFlags flags;
  for (const std::string& s : a.set) {
    const size_t dot = s.find('.'), eq = s.find('=');
    if (dot == std::string::npos || eq == std::string::npos || eq < dot)
      throw InputError("<flags>", "--set", fmt::format("STAGE.KEY=VALUE, got \"{}\"", s));
    const std::string st = s.substr(0, dot), key = s.substr(dot + 1, eq - dot - 1);
    StageIndex(st, "--set");
    if (st != stage) continue;
    bool known = false;
    Options copy = *o;
    copy.Visit([&](const char* k, auto&, const char*) { known = known || key == k; });
    if (!known)
      throw InputError("<flags>", "--set",
                       fmt::format("an option of {} (`srf {} --help` lists them), got \"{}\"",
                                   stage, stage, key));
    flags.given[key] = s.substr(eq + 1);
  }
  ApplyOptionFlags(flags, o);
  CheckOptions(*o, a.config.empty() ? "<flags>" : a.config);
}

double Since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Up to 12 frames spread over the animation, 256 px wide, four to a row, each with its index.
void WriteFrameSheet(const std::vector<fs::path>& exr_frames, const fs::path& out) {
  std::vector<fs::path> pngs;
  for (const auto& f : exr_frames) pngs.push_back(fs::path(f).replace_extension(".png"));
  std::sort(pngs.begin(), pngs.end());
  const size_t n = std::min<size_t>(12, pngs.size());
  if (n == 0) return;
  const int w = 256, cols = int(std::min<size_t>(4, n));
  std::vector<cv::Mat> tiles;
  int h = 0;
  for (size_t k = 0; k < n; ++k) {
    const size_t i = n == 1 ? 0 : k * (pngs.size() - 1) / (n - 1);
    cv::Mat im = cv::imread(pngs[i].string(), cv::IMREAD_COLOR);
    if (im.empty())
      throw RuntimeError(fmt::format("{}: not a readable PNG frame", pngs[i].string()));
    cv::resize(im, im, cv::Size(w, std::max(1, im.rows * w / im.cols)), 0, 0, cv::INTER_AREA);
    cv::putText(im, pngs[i].stem().string(), {6, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(255, 255, 255), 1);
    h = std::max(h, im.rows);
    tiles.push_back(im);
  }
  const int rows = int((n + cols - 1) / cols);
  cv::Mat sheet(rows * h, cols * w, CV_8UC3, cv::Scalar(40, 40, 40));
  for (size_t k = 0; k < tiles.size(); ++k)
    tiles[k].copyTo(sheet(cv::Rect(int(k % cols) * w, int(k / cols) * h, w, tiles[k].rows)));
  std::vector<uint8_t> png;
  cv::imencode(".png", sheet, png);
  WriteFileAtomic(out, std::string(png.begin(), png.end()));
}

// Above the 150-line limit of .clang-tidy, one of four functions whose split into named steps
// is not done yet.
// NOLINTNEXTLINE(readability-function-size)
int Run(const RunArgs& a) {
  const int from = StageIndex(a.from, "--from"), to = StageIndex(a.to, "--to");
  if (from > to) throw InputError("<flags>", "--from", "a stage not after --to");
  std::set<int> forced;
  for (const auto& f : a.force) forced.insert(StageIndex(f, "--force"));
  if (forced.count(0))
    throw InputError("<flags>", "--force",
                     "calibrate, build or render: a finished capture is never repeated into the "
                     "same scan (capture into a new --out folder)");
  YAML::Node config;
  if (!a.config.empty()) {
    if (!fs::exists(a.config)) throw InputError(a.config, "", "a run config file (YAML)");
    config = YAML::LoadFile(a.config);
    for (const auto& kv : config) StageIndex(kv.first.as<std::string>(), "<config section>");
  }
  acquire::CaptureOptions capture;
  calibrate::ScanCalibrationOptions calib;
  build::BuildOptions build_options;
  render::RenderOptions render_options;
  render::RenderOptions::FromPreset("balanced", &render_options);
  StageOptions("acquire", a, config, &capture);
  StageOptions("calibrate", a, config, &calib);
  StageOptions("build", a, config, &build_options);
  StageOptions("render", a, config, &render_options);

  const fs::path scan = a.out;
  const Rig rig = LoadRig(a.rig);
  const bool simulated = rig.sim.IsDefined();
  std::vector<StageRow> rows;
  bool upstream_ran = false;
  auto in_range = [&](int s) { return s >= from && s <= to; };
  auto t_all = std::chrono::steady_clock::now();

  // Acquire.
  {
    StageRow row{"acquire", "not run (--from)", 0, ""};
    const auto t0 = std::chrono::steady_clock::now();
    const bool have_manifest = fs::exists(scan / layout::kManifest);
    const nlohmann::json* rec = nullptr;
    std::optional<ScanFolder> folder;
    if (have_manifest) {
      folder.emplace(ScanFolder::Open(scan));
      rec = folder->LastRecord("acquire");
    }
    const bool finished = rec && rec->value("status", "") == "ok";
    if (in_range(0)) {
      if (finished) {
        const bool same_rig = ReadFile(a.rig) == ReadFile(scan / layout::kRig);
        if (!same_rig || !folder->IsUpToDate(
                             folder->BeginStage("acquire", OptionsToJson(capture), {layout::kRig}),
                             /*same_tool=*/false))
          throw InputError(
              scan.string(), "acquire",
              fmt::format(
                  "a capture made with this rig file and these capture options; {} "
                  "(capture into a new --out folder, or run --from calibrate)",
                  same_rig ? "its options or files differ" : "its rig.yaml differs from " + a.rig));
        row.status = "skipped";
      } else {
        acquire::CaptureRequest req;
        req.rig_path = a.rig;
        req.scan = scan;
        req.resume = fs::exists(scan / layout::kJournal);
        // A resumed capture runs on the scan's own rig file: the devices must be the same ones.
        if (req.resume && ReadFile(a.rig) != ReadFile(scan / layout::kRig))
          throw InputError(
              scan.string(), layout::kRig,
              "the rig file given with --rig, to resume its capture (it differs from " + a.rig +
                  ")");
        req.options = capture;
        req.show_progress = !IsQuiet();
        const acquire::CaptureSummary s = CaptureOnRig(rig, req, {a.sim_speed, a.yes});
        row.status = req.resume ? "resumed" : "ran";
        row.figures =
            fmt::format("{} units ({} resumed), software {:.2f} % of device time", s.units_total,
                        s.units_resumed, 100 * s.software_s / std::max(1e-9, s.device_model_s));
        if (s.interrupted) {
          fmt::print(stderr, "srf: interrupted; run the same `srf run` again to resume\n");
          return 130;
        }
        upstream_ran = true;
      }
    } else if (!finished) {
      throw InputError(scan.string(), "acquire", "a finished capture before --from " + a.from);
    }
    row.seconds = Since(t0);
    rows.push_back(row);
  }

  // Calibrate.
  {
    StageRow row{"calibrate", in_range(1) ? "" : "not run (--from/--to)", 0, ""};
    const auto t0 = std::chrono::steady_clock::now();
    if (in_range(1)) {
      const auto r = calibrate::CalibrateScan(scan, calib, upstream_ran || forced.count(1));
      row.status = r.skipped ? "skipped" : "ran";
      if (!r.skipped) {
        upstream_ran = true;
        row.figures = fmt::format("reprojection RMS {:.3f} px, {} of {} targets", r.ba.rms_px,
                                  r.detected, r.images);
        if (r.lamps_calibrated)
          row.figures += fmt::format(", lamp ray spread {:.3f} deg", r.lamps.fit.spread_deg);
        if (simulated) {
          auto world = sim::SimWorld::FromRig(rig);
          const sim::TruthComparison e = sim::CompareWithTruth(*world, r.rig);
          row.figures += fmt::format(
              "; vs truth: camera centre {:.2f} mm, rotation {:.3f} deg, "
              "lamps {:.3f} deg",
              1e3 * e.centre_m, e.rotation_deg, e.lamp_deg);
        }
      }
    }
    row.seconds = Since(t0);
    rows.push_back(row);
  }

  // Build.
  {
    StageRow row{"build", in_range(2) ? "" : "not run (--from/--to)", 0, ""};
    const auto t0 = std::chrono::steady_clock::now();
    if (in_range(2)) {
      const build::BuildReport r =
          build::RunBuild(scan, build_options, upstream_ran || forced.count(2));
      row.status = r.ran.empty() ? "skipped" : "ran";
      if (!r.ran.empty()) {
        upstream_ran = true;
        row.figures = fmt::format("steps run: {}", fmt::join(r.ran, ", "));
        if (r.surfels > 0) row.figures += fmt::format("; {} surfels", r.surfels);
        if (r.compressed)
          row.figures += fmt::format("; compression {:.1f}x, worst block error {:.2e}",
                                     r.pca.total.Ratio(), r.pca.total.worst_block_error);
        if (simulated && fs::exists(scan / layout::kSurfels)) {
          auto world = sim::SimWorld::FromRig(rig);
          const sim::TruthComparison e =
              sim::CompareWithTruth(*world, LoadCalibratedRig(scan / layout::kCalibratedRig));
          const sim::HullTruthComparison h = CompareScanHull(
              scan, *world, LoadCalibratedRig(scan / layout::kCalibratedRig), e.est_from_true);
          row.figures += fmt::format(
              "; vs truth: {:.2f} % of the surface outside the hull (99th pct {:.2f} mm)",
              100 * h.Fraction(), 1e3 * h.outside_p99_m);
        }
      }
    }
    row.seconds = Since(t0);
    rows.push_back(row);
  }

  // Render.
  fs::path video, sheet, frames_dir;
  {
    StageRow row{"render", "", 0, ""};
    const auto t0 = std::chrono::steady_clock::now();
    if (!in_range(3)) {
      row.status = "not run (--to)";
    } else if (a.anim.empty()) {
      row.status = "not run (no --anim)";
    } else {
      if (!fs::exists(a.anim)) throw InputError(a.anim, "--anim", "an animation file");
      const std::string stem = fs::path(a.anim).stem().string();
      frames_dir = scan / layout::RenderFrames(stem);
      video = a.no_video ? fs::path() : scan / layout::RenderVideo(stem);
      sheet = scan / layout::RenderSheet(stem);
      nlohmann::json opts = OptionsToJson(render_options);
      opts["animation"] = fs::absolute(a.anim).string();
      opts["animation_sha256"] = Sha256File(a.anim);
      opts["video"] = !a.no_video;
      opts["exposure"] =
          std::isnan(a.exposure) ? nlohmann::json("auto") : nlohmann::json(a.exposure);
      const std::vector<std::string> inputs = {layout::kCalibratedRig, layout::kSurfels,
                                               layout::kVisibility, layout::kReflectance};
      std::vector<std::string> outputs = {layout::RenderFrames(stem), layout::RenderSheet(stem)};
      if (!a.no_video) outputs.push_back(layout::RenderVideo(stem));
      bool up_to_date = false;
      {
        ScanLock lock(scan);
        ScanFolder folder = ScanFolder::Open(scan);
        up_to_date = !upstream_ran && !forced.count(3) &&
                     folder.IsUpToDate(folder.BeginStage("render", opts, inputs));
      }
      if (up_to_date) {
        row.status = "skipped";
      } else {
        render::RenderJob job;
        job.scan = scan;
        job.animation = a.anim;
        job.out_dir = frames_dir;
        job.video = video.string();
        job.quiet = IsQuiet();
        job.exposure = std::isnan(a.exposure) ? AutoExposure(scan, rig) : a.exposure;
        ScanLock lock(scan);
        ScanFolder folder = ScanFolder::Open(scan);
        StageRecord rec = folder.BeginStage("render", opts, inputs);
        const render::RenderJobReport r = render::RunRenderJob(job, render_options);
        WriteFrameSheet(r.images, sheet);
        folder.FinishStage(rec, outputs);
        double worst = 0, sum = 0;
        for (const auto& s : r.stats)
          worst = std::max(worst, s.seconds_total), sum += s.seconds_total;
        row.status = "ran";
        row.figures = fmt::format("{} frames, {:.2f} s a frame (slowest {:.2f} s)", r.frames,
                                  sum / std::max<size_t>(1, r.stats.size()), worst);
        upstream_ran = true;
      }
    }
    row.seconds = Since(t0);
    rows.push_back(row);
  }

  // The report page, when anything changed or it is missing.
  const fs::path index = scan / layout::kReportPage;
  if (upstream_ran || !fs::exists(index)) {
    bench::ReportOptions ro;
    if (!frames_dir.empty() && fs::is_directory(frames_dir)) ro.frames = frames_dir.string();
    bench::WriteReport(scan, ro);
  }

  size_t wide = 6;
  for (const auto& r : rows) wide = std::max(wide, r.status.size());
  fmt::print("\n{:<10} {:<{}} {:>8}  {}\n", "stage", "status", wide, "seconds", "figures");
  for (const auto& r : rows)
    fmt::print("{:<10} {:<{}} {:>8.1f}  {}\n", r.stage, r.status, wide, r.seconds, r.figures);
  fmt::print("total {:.1f} s\n", Since(t_all));
  if (!video.empty() && fs::exists(video)) fmt::print("video:         {}\n", video.string());
  if (!sheet.empty() && fs::exists(sheet)) fmt::print("contact sheet: {}\n", sheet.string());
  fmt::print("report:        {}\n", index.string());
  return 0;
}

}  // namespace

std::vector<Registered> RegisterRun(CLI::App* parent) {
  CLI::App* app = parent->add_subcommand(
      "run",
      "The whole chain: acquire, calibrate, build and render, skipping every stage that is up "
      "to date");
  auto a = std::make_shared<RunArgs>();
  app->add_option("--rig", a->rig, "rig file (rig.yaml)")->required();
  app->add_option("--out", a->out, "the scan folder (created, resumed or brought up to date)")
      ->required();
  app->add_option("--anim", a->anim, "animation to render (configs/anims/*.yaml)");
  app->add_option("--from", a->from, "first stage to run: acquire, calibrate, build, render");
  app->add_option("--to", a->to, "last stage to run");
  app->add_option("--force", a->force, "rerun this stage (and every later one); repeatable");
  app->add_option("--config", a->config,
                  "YAML with a section of options per stage (acquire:, calibrate:, build:, "
                  "render:; the keys of each stage's flags)");
  app->add_option("--set", a->set, "one option of one stage, STAGE.KEY=VALUE; repeatable");
  app->add_option("--sim-speed", a->sim_speed,
                  "simulated rigs: how many times faster than real time the devices run");
  app->add_flag("--yes", a->yes, "real rigs: do not wait for the operator at the console");
  app->add_flag("--no-video", a->no_video, "render the frames without the MP4");
  app->add_option("--exposure", a->exposure,
                  "PNG tone mapping in stops (default: the first captured image's 99.5th "
                  "percentile half a stop below white)");
  return {{app, [a] { return Run(*a); }}};
}

}  // namespace srf::cli
