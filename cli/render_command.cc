// srf render SCAN --anim A: the scan's render stage (render/render_stage.h): every frame into
// SCAN/render/<anim>/, a contact sheet and the MP4, recorded in scan.json and skipped when up to
// date.
// srf render SCAN --anim A --out DIR: a render job into DIR, not recorded: a range of frames, a
// shard, a still, or the encode step of a sharded render (render/render_job.h).

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "cli/command.h"
#include "cli/usage.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/options.h"
#include "core/shard.h"
#include "render/render_job.h"
#include "render/render_stage.h"

namespace srf::cli {
namespace {

struct RenderCommandArgs {
  render::RenderJob job;
  std::string frames, shard, preset = "balanced", config;
  double still = -1;
  double exposure = std::nan("");  // NaN: render::AutoExposure, as the render stage picks it
  bool force = false, no_video = false;
  OptionFlags flags;
};

double SlowestFrameSeconds(const render::RenderJobReport& r) {
  double worst = 0;
  for (const auto& s : r.stats) worst = std::max(worst, s.seconds_total);
  return worst;
}

// Which exposure the PNG frames get, and where it came from: frames at the wrong one are white
// or black.
void PrintExposure(double stops, bool automatic) {
  if (automatic)
    fmt::print(
        "exposure {:.1f} stops (auto: the first captured image's 99.5th percentile half a stop "
        "below white; --exposure to set)\n",
        stops);
  else
    fmt::print("exposure {:.1f} stops (--exposure)\n", stops);
}

int RenderStage(const RenderCommandArgs& a, const render::RenderOptions& options) {
  const render::RenderJob& job = a.job;
  if (!a.frames.empty() || !a.shard.empty() || a.still >= 0 || job.encode_only ||
      !job.video.empty())
    throw InputError("<flags>", "--out",
                     "a frames folder with --frames, --shard, --frame, --encode-only and --video "
                     "(without --out the scan's render stage renders every frame into "
                     "SCAN/render/, its MP4 there unless --no-video)");
  render::RenderStageOptions stage;
  stage.render = options;
  stage.animation = job.animation;
  stage.video = !a.no_video;
  stage.exposure = a.exposure;
  stage.quiet = IsQuiet();
  const render::RenderStageResult r = render::RenderScan(job.scan, stage, ForceIf(a.force));
  if (r.skipped) {
    fmt::print("render: up to date in {} (use --force to rerun)\n", r.frames_dir.string());
    return 0;
  }
  fmt::print("rendered {} frame(s) of {} to {} in {:.1f} s (slowest frame {:.2f} s){}\n",
             r.job.frames, job.animation, r.frames_dir.string(), r.job.seconds,
             SlowestFrameSeconds(r.job),
             r.video.empty() ? "" : fmt::format(", video {}", r.video.string()));
  PrintExposure(r.exposure, std::isnan(a.exposure));
  fmt::print("contact sheet {}\n", r.contact_sheet.string());
  return 0;
}

int Render(RenderCommandArgs& a) {
  render::RenderOptions options;
  render::RenderOptions::FromPreset(
      EnumFromName<render::RenderPreset>(a.preset, "<flags>", "--preset"), &options);
  if (!a.config.empty()) OptionsFromYaml(YamlMap::LoadFile(a.config), a.config, "", &options);
  ApplyOptionFlags(a.flags, &options);
  CheckOptions(options, "<flags>");
  if (a.job.out_dir.empty()) return RenderStage(a, options);
  if (a.force || a.no_video)
    throw InputError("<flags>", a.force ? "--force" : "--no-video",
                     "only without --out (it belongs to the scan's render stage)");
  render::RenderJob& job = a.job;
  RequireParentFolder(job.out_dir, "--out");
  if (!job.video.empty()) RequireParentFolder(job.video, "--video");
  job.exposure = std::isnan(a.exposure) ? render::AutoExposure(job.scan) : a.exposure;
  if (!job.encode_only) PrintExposure(job.exposure, std::isnan(a.exposure));
  if (!a.frames.empty() && !ParsePair(a.frames, ':', &job.first, &job.end))
    throw InputError("<flags>", "--frames", fmt::format("A:B, got \"{}\"", a.frames));
  if (!a.shard.empty()) {
    const Shard shard = ParseShard(a.shard, "--shard");
    job.shard = shard.index;
    job.shards = shard.count;
  }
  job.still_time_s = a.still;
  if (job.encode_only) {
    const int frames = render::EncodeRenderedFrames(job);
    fmt::print("{} frames of {} present in {}{}\n", frames, job.animation, job.out_dir.string(),
               job.video.empty() ? "" : fmt::format(", video {}", job.video));
    return 0;
  }
  const render::RenderJobReport r = render::RunRenderJob(job, options);
  int64_t non_finite = 0;
  for (const auto& s : r.stats) non_finite += s.non_finite_pixels;
  fmt::print("rendered {} frame(s) of {} to {} in {:.1f} s (slowest frame {:.2f} s){}\n", r.frames,
             job.animation, job.out_dir.string(), r.seconds, SlowestFrameSeconds(r),
             job.video.empty() ? "" : fmt::format(", video {}", job.video));
  if (!r.stats.empty()) fmt::print("last frame:\n{}\n", r.stats.back().Summary());
  if (non_finite > 0) fmt::print("warning: {} non-finite pixels were set to 0\n", non_finite);
  return 0;
}

}  // namespace

std::vector<Registered> RegisterRender(CLI::App* parent) {
  CLI::App* cmd = parent->add_subcommand(
      "render", "Render an animation of a scan: warped, relit, as EXR and PNG frames (and MP4)");
  auto a = std::make_shared<RenderCommandArgs>();
  cmd->add_option("scan", a->job.scan, "the scan folder")->required();
  cmd->add_option("--anim", a->job.animation, "animation file (configs/anims/*.yaml)")->required();
  cmd->add_option("--out", a->job.out_dir,
                  "output folder for the frames, a job not recorded in scan.json (without it: the "
                  "scan's render stage into SCAN/render/<anim>/, its contact sheet and MP4, "
                  "recorded and skipped when up to date)");
  cmd->add_flag("--force", a->force, "the render stage: rerun even when it is up to date");
  cmd->add_flag("--no-video", a->no_video, "the render stage: the frames without the MP4");
  cmd->add_option("--video", a->job.video, "also write an MP4 of the frames (ffmpeg, libx264)");
  cmd->add_option("--frames", a->frames, "render frames A <= i < B only (A:B)");
  cmd->add_option("--shard", a->shard,
                  "render every N-th frame from I only (I/N, or \"slurm\" in an array task)");
  cmd->add_flag("--encode-only", a->job.encode_only,
                "render nothing: check every frame is in --out (naming the missing shards of "
                "--shard 0/N), gather render.json and encode --video");
  cmd->add_option("--frame", a->still, "render one still at this time in seconds")
      ->check(NumberAtLeast(0));
  cmd->add_option("--preset", a->preset,
                  fmt::format("{} (default: balanced): k, batch and filters",
                              NameList<render::RenderPreset>()));
  cmd->add_option("--config", a->config, "render options YAML (flags override it)");
  cmd->add_option("--exposure", a->exposure,
                  "PNG tone mapping exposure in stops (default: the first captured image's "
                  "99.5th percentile half a stop below white, as srf run picks it)");
  AddOptionFlags(cmd, render::RenderOptions{}, &a->flags);
  return {{cmd, [a] { return Render(*a); }}};
}

}  // namespace srf::cli
