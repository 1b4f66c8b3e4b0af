// srf run RIG --out SCAN [--anim A] (or --rig RIG): acquire, calibrate, build and render in order
// (pipeline/pipeline.h: each stage skipped when up to date, a stage that ran makes the later ones
// run, a capture resumed from its journal and never repeated into a finished scan). Ends with a
// table of the stages and, when render was asked for, the paths of the MP4, a contact sheet of
// the frames and the report page.

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "cli/command.h"
#include "cli/usage.h"
#include "core/enum_names.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/options.h"
#include "pipeline/pipeline.h"

namespace srf::cli {
namespace {

using pipeline::Stage;
using pipeline::StageStatus;

struct RunArgs {
  std::shared_ptr<std::string> rig;
  std::string out, anim, from = "acquire", to = "render", config;
  std::vector<std::string> force, set;
  double sim_speed = 20;
  double exposure = std::nan("");  // PNG tone mapping in stops; NaN: from the scan's images
  bool yes = false, no_video = false, no_score = false;
};

// The status column: a stage that did not run says which flag left it out.
std::string StatusText(Stage stage, StageStatus status) {
  if (status == StageStatus::kNoAnimation) return "not run (no --anim)";
  if (status != StageStatus::kNotRequested) return NameOf(status);
  switch (stage) {
    case Stage::kAcquire:
      return "not run (--from)";
    case Stage::kRender:
      return "not run (--to)";
    default:
      return "not run (--from/--to)";
  }
}

// The figures column: the numbers of a stage that ran, against the truth on simulated rigs.
std::string Figures(const pipeline::PipelineReport& r, Stage stage) {
  std::string f;
  switch (stage) {
    case Stage::kAcquire: {
      const pipeline::AcquireResult& a = r.acquire;
      if (a.status == StageStatus::kRan || a.status == StageStatus::kResumed)
        f = fmt::format("{} units ({} resumed), software {:.2f} % of device time", a.units,
                        a.units_resumed, 100 * a.software_s / std::max(1e-9, a.device_s));
      break;
    }
    case Stage::kCalibrate: {
      const pipeline::CalibrateResult& c = r.calibrate;
      if (c.status != StageStatus::kRan) break;
      f = fmt::format("reprojection RMS {:.3f} px, {} of {} targets", c.rms_px, c.targets_found,
                      c.target_images);
      if (c.lamps_calibrated) f += fmt::format(", lamp ray spread {:.3f} deg", c.lamp_spread_deg);
      if (c.truth)
        f += fmt::format(
            "; vs truth: camera centre {:.2f} mm, rotation {:.3f} deg, "
            "lamps {:.3f} deg",
            1e3 * c.truth->centre_m, c.truth->rotation_deg, c.truth->lamp_deg);
      break;
    }
    case Stage::kBuild: {
      const pipeline::BuildResult& b = r.build;
      if (b.status != StageStatus::kRan) break;
      f = fmt::format("steps run: {}", fmt::join(b.steps_run, ", "));
      if (b.surfels > 0) f += fmt::format("; {} surfels", b.surfels);
      if (b.compressed)
        f += fmt::format("; compression {:.1f}x, worst block error {:.2e}", b.compression_ratio,
                         b.worst_block_error);
      if (b.hull_truth)
        f +=
            fmt::format("; vs truth: {:.2f} % of the surface outside the hull (99th pct {:.2f} mm)",
                        100 * b.hull_truth->Fraction(), 1e3 * b.hull_truth->outside_p99_m);
      break;
    }
    case Stage::kRender: {
      const pipeline::RenderResult& d = r.render;
      if (d.status == StageStatus::kRan)
        f = fmt::format("{} frames, {:.2f} s a frame (slowest {:.2f} s)", d.frames, d.mean_frame_s,
                        d.slowest_frame_s);
      if (d.score)
        f += fmt::format("; vs truth: PSNR mean {:.2f} dB (lowest {:.2f}), temporal {:.2f} dB",
                         d.score->psnr_mean_db, d.score->psnr_min_db, d.score->temporal_psnr_db);
      break;
    }
  }
  return f;
}

void PrintTable(const pipeline::PipelineReport& r) {
  size_t wide = 6;
  for (const EnumName<Stage>& s : pipeline::kStageNames)
    wide = std::max(wide, StatusText(s.value, r.Stages()[size_t(s.value)]->status).size());
  fmt::print("\n{:<10} {:<{}} {:>8}  {}\n", "stage", "status", wide, "seconds", "figures");
  for (const EnumName<Stage>& s : pipeline::kStageNames) {
    const pipeline::StageResult& row = *r.Stages()[size_t(s.value)];
    fmt::print("{:<10} {:<{}} {:>8.1f}  {}\n", s.name, StatusText(s.value, row.status), wide,
               row.seconds, Figures(r, s.value));
  }
  fmt::print("total {:.1f} s\n", r.seconds);
  const pipeline::RenderResult& d = r.render;
  if (!d.video.empty() && fs::exists(d.video)) fmt::print("video:         {}\n", d.video.string());
  if (!d.contact_sheet.empty() && fs::exists(d.contact_sheet))
    fmt::print("contact sheet: {}\n", d.contact_sheet.string());
  fmt::print("report:        {}{}\n", r.report_page.string(),
             r.report_written ? "" : " (up to date: no stage ran)");
}

int Run(const RunArgs& a) {
  pipeline::PipelineOptions o;
  o.rig = *a.rig;
  o.animation = a.anim;
  o.from = EnumFromName<Stage>(a.from, "<flags>", "--from");
  o.to = EnumFromName<Stage>(a.to, "<flags>", "--to");
  for (const std::string& f : a.force) o.force.insert(EnumFromName<Stage>(f, "<flags>", "--force"));
  pipeline::SetStageOptions(a.config, a.set, &o);
  o.video = !a.no_video;
  o.score = !a.no_score;
  o.exposure = a.exposure;
  o.devices = {a.sim_speed, a.yes};
  CheckOptions(o, "<flags>");
  RequireParentFolder(a.out, "--out");
  const pipeline::PipelineReport r = pipeline::RunPipeline(a.out, o);
  if (r.Interrupted()) {
    fmt::print(ErrorFile(), "srf: interrupted; run the same `srf run` again to resume\n");
    return 130;
  }
  PrintTable(r);
  return 0;
}

}  // namespace

std::vector<Registered> RegisterRun(CLI::App* parent) {
  CLI::App* app = parent->add_subcommand(
      "run",
      "The whole chain: acquire, calibrate, build and render, skipping every stage that is up "
      "to date");
  auto a = std::make_shared<RunArgs>();
  a->rig = AddRigArgument(app, /*required=*/true);
  app->add_option("--out", a->out, "the scan folder (created, resumed or brought up to date)")
      ->required();
  app->add_option("--anim", a->anim, "animation to render (configs/anims/*.yaml)");
  app->add_option("--from", a->from, fmt::format("first stage to run: {}", NameList<Stage>(", ")));
  app->add_option("--to", a->to, "last stage to run");
  app->add_option("--force", a->force, "rerun this stage (and every later one); repeatable");
  app->add_option("--config", a->config,
                  fmt::format("YAML with a section of options per stage ({}; the keys of each "
                              "stage's flags)",
                              NameList<Stage>(", ")));
  app->add_option("--set", a->set, "one option of one stage, STAGE.KEY=VALUE; repeatable");
  app->add_option("--sim-speed", a->sim_speed,
                  "simulated rigs: how many times faster than real time the devices run");
  app->add_flag("--yes", a->yes, "real rigs: do not wait for the operator at the console");
  app->add_flag("--no-video", a->no_video, "render the frames without the MP4");
  app->add_flag("--no-score", a->no_score,
                "simulated rigs: do not score the rendered frames against the truth (srf sim "
                "score)");
  app->add_option("--exposure", a->exposure,
                  "PNG tone mapping in stops (default: the first captured image's 99.5th "
                  "percentile half a stop below white)");
  return {{app, [a] { return Run(*a); }}};
}

}  // namespace srf::cli
