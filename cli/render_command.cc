// srf render SCAN --anim A --out DIR: render an animation of a scan (render/render_job.h).

#include <fmt/format.h>

#include "cli/command.h"
#include "core/error.h"
#include "core/options.h"
#include "core/shard.h"
#include "render/render_job.h"

namespace srf::cli {
namespace {

struct RenderCommandArgs {
  render::RenderJob job;
  std::string frames, shard, preset = "balanced", config;
  double still = -1;
  OptionFlags flags;
};

// "A:B" or "I/N" into two integers.
bool ParsePair(const std::string& s, char sep, int* a, int* b) {
  const size_t at = s.find(sep);
  if (at == std::string::npos) return false;
  try {
    size_t p1 = 0, p2 = 0;
    *a = std::stoi(s.substr(0, at), &p1);
    *b = std::stoi(s.substr(at + 1), &p2);
    return p1 == at && p2 == s.size() - at - 1;
  } catch (const std::exception&) {
    return false;
  }
}

int Render(RenderCommandArgs& a) {
  render::RenderOptions options;
  render::RenderOptions::FromPreset(
      EnumFromName<render::RenderPreset>(a.preset, "<flags>", "--preset"), &options);
  if (!a.config.empty()) OptionsFromYaml(YamlMap::LoadFile(a.config), a.config, "", &options);
  ApplyOptionFlags(a.flags, &options);
  if (std::string m = options.Check(); !m.empty()) throw InputError("<flags>", "", m);
  render::RenderJob& job = a.job;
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
  double worst = 0;
  int64_t non_finite = 0;
  for (const auto& s : r.stats) {
    worst = std::max(worst, s.seconds_total);
    non_finite += s.non_finite_pixels;
  }
  fmt::print("rendered {} frame(s) of {} to {} in {:.1f} s (slowest frame {:.2f} s){}\n", r.frames,
             job.animation, job.out_dir.string(), r.seconds, worst,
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
  cmd->add_option("--out", a->job.out_dir, "output folder for the frames")->required();
  cmd->add_option("--video", a->job.video, "also write an MP4 of the frames (ffmpeg, libx264)");
  cmd->add_option("--frames", a->frames, "render frames A <= i < B only (A:B)");
  cmd->add_option("--shard", a->shard,
                  "render every N-th frame from I only (I/N, or \"slurm\" in an array task)");
  cmd->add_flag("--encode-only", a->job.encode_only,
                "render nothing: check every frame is in --out (naming the missing shards of "
                "--shard 0/N), gather render.json and encode --video");
  cmd->add_option("--frame", a->still, "render one still at this time in seconds")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--preset", a->preset,
                  fmt::format("{} (default: balanced): k, batch and filters",
                              NameList<render::RenderPreset>()));
  cmd->add_option("--config", a->config, "render options YAML (flags override it)");
  cmd->add_option("--exposure", a->job.exposure, "PNG tone mapping exposure in stops");
  AddOptionFlags(cmd, render::RenderOptions{}, &a->flags);
  return {{cmd, [a] { return Render(*a); }}};
}

}  // namespace srf::cli
