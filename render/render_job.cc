#include "render/render_job.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <map>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/file_extension.h"
#include "core/image.h"
#include "core/log.h"
#include "core/options.h"
#include "core/process.h"
#include "core/progress.h"
#include "scan/scan_folder.h"

namespace srf::render {

std::vector<int> JobFrames(int first, int end, int shard, int shards) {
  std::vector<int> out;
  for (int i = first; i < end; ++i)
    if (i % shards == shard) out.push_back(i);
  return out;
}

std::vector<std::string> VideoEncoderArgs(const std::string& video) {
  const std::string ext = LowerExtension(video);
  const auto h264 = [](const char* muxer) {
    return std::vector<std::string>{"-c:v", "libx264", "-pix_fmt", "yuv420p", "-f", muxer};
  };
  if (ext == ".mp4") return h264("mp4");
  if (ext == ".mkv") return h264("matroska");
  if (ext == ".mov") return h264("mov");
  if (ext == ".webm")
    return {"-c:v", "libvpx-vp9", "-pix_fmt", "yuv420p", "-b:v", "0", "-crf", "32", "-f", "webm"};
  if (ext == ".gif")
    return {"-vf", "split[a][b];[a]palettegen[p];[b][p]paletteuse", "-c:v", "gif", "-f", "gif"};
  throw InputError("<flags>", "--video",
                   fmt::format("a file name ending in .mp4, .mkv, .mov, .webm or .gif (the "
                               "containers written through ffmpeg), got \"{}\"",
                               video));
}

namespace {

// The PNG frames [job.first, end) of job.out_dir through ffmpeg into job.video, atomically.
void EncodeVideo(const RenderJob& job, double fps, int end) {
  const fs::path video = fs::absolute(job.video);
  AtomicOutput out(video);
  std::vector<std::string> args = {"ffmpeg",
                                   "-y",
                                   "-loglevel",
                                   "error",
                                   "-framerate",
                                   fmt::format("{}", fps),
                                   "-start_number",
                                   fmt::format("{}", job.first),
                                   "-i",
                                   (job.out_dir / "frame_%05d.png").string(),
                                   "-frames:v",
                                   fmt::format("{}", end - job.first)};
  for (std::string& a : VideoEncoderArgs(job.video)) args.push_back(std::move(a));
  args.push_back(out.temp_path().string());
  const ProcessResult r = RunProcess(args, "ffmpeg");
  if (r.exit_code != 0)
    throw RuntimeError(fmt::format("ffmpeg failed (exit {}): {}", r.exit_code, r.output));
  out.Commit();
}

}  // namespace

int EncodeRenderedFrames(const RenderJob& job) {
  if (!job.video.empty()) VideoEncoderArgs(job.video);  // a name ffmpeg can write, before reading
  const Animation anim = LoadAnimation(job.animation);
  const int end = job.end < 0 ? anim.frames : job.end;
  if (job.first < 0 || end > anim.frames || job.first >= end)
    throw InputError("<flags>", "--frames",
                     fmt::format("A:B with 0 <= A < B <= {} (the animation's frames), got {}:{}",
                                 anim.frames, job.first, end));
  const int shards = std::max(1, job.shards);
  std::map<int, std::vector<int>> missing;  // shard -> frames
  int absent = 0;
  for (int i = job.first; i < end; ++i)
    for (const char* ext : {".exr", ".png"})
      if (!fs::is_regular_file(job.out_dir / fmt::format("frame_{:05}{}", i, ext))) {
        missing[i % shards].push_back(i);
        ++absent;
        break;
      }
  if (absent > 0) {
    std::string which;
    for (const auto& [shard, frames] : missing)
      which += fmt::format("; shard {}/{}: frames {}", shard, shards, fmt::join(frames, ","));
    throw RuntimeError(fmt::format("{} of {} frames missing in {}{}", absent, end - job.first,
                                   job.out_dir.string(), which));
  }
  // render.json: the shards' per-frame records in frame order (a rerun shard's file replaced the
  // earlier one whole).
  std::map<int, nlohmann::json> frames;
  nlohmann::json options;
  double seconds = 0;
  for (const auto& entry : fs::directory_iterator(job.out_dir)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("render.shard", 0) != 0 || entry.path().extension() != ".json") continue;
    const nlohmann::json doc = nlohmann::json::parse(ReadFile(entry.path()), nullptr, false);
    if (doc.is_discarded() || !doc.contains("frames"))
      throw InputError(entry.path().string(), "frames", "a shard's render record (JSON)");
    if (options.is_null()) options = doc.value("options", nlohmann::json());
    seconds += doc.value("seconds", 0.0);
    for (const auto& f : doc["frames"]) frames[f.value("frame", -1)] = f;
  }
  nlohmann::json per_frame = nlohmann::json::array();
  for (int i = job.first; i < end; ++i)
    if (frames.count(i)) per_frame.push_back(frames[i]);
  if (!job.video.empty()) EncodeVideo(job, anim.fps, end);
  const nlohmann::json doc = {{"options", options},        {"animation", job.animation},
                              {"scan", job.scan.string()}, {"frames", per_frame},
                              {"shards", shards},          {"seconds", seconds}};
  WriteFileAtomic(job.out_dir / "render.json", doc.dump(2) + "\n");
  return end - job.first;
}

RenderJobReport RunRenderJob(const RenderJob& job, const RenderOptions& options,
                             const SceneOptions& scene_options) {
  const auto start = std::chrono::steady_clock::now();
  if (std::string m = options.Check(); !m.empty()) throw InputError("<options>", "", m);
  if (job.shards < 1 || job.shard < 0 || job.shard >= job.shards)
    throw InputError("<flags>", "--shard",
                     fmt::format("I/N with 0 <= I < N, got {}/{}", job.shard, job.shards));
  ScanFolder::Open(job.scan);  // a scan folder (scan.json), or an InputError saying so
  const Animation anim = LoadAnimation(job.animation);
  const RenderScene scene = LoadRenderScene(job.scan, scene_options);
  const LightRig lights = anim.Lights(scene.rig);
  const bool still = job.still_time_s >= 0;
  const int end = job.end < 0 ? anim.frames : job.end;
  if (!still && (job.first < 0 || end > anim.frames || job.first >= end))
    throw InputError("<flags>", "--frames",
                     fmt::format("A:B with 0 <= A < B <= {} (the animation's frames), got {}:{}",
                                 anim.frames, job.first, end));
  if (!job.video.empty() && (still || job.shards > 1))
    throw InputError("<flags>", "--video",
                     "a whole frame range in one job (not with --shard or --frame)");
  if (!job.video.empty()) VideoEncoderArgs(job.video);  // before any frame is rendered
  const std::vector<int> frames =
      still ? std::vector<int>{0} : JobFrames(job.first, end, job.shard, job.shards);
  fs::create_directories(job.out_dir);
  FrameRenderer renderer(scene, options);
  RenderJobReport report;
  nlohmann::json per_frame = nlohmann::json::array();
  Progress progress("render", int64_t(frames.size()));
  double previous = -1;
  for (int i : frames) {
    const double t = still ? job.still_time_s : anim.TimeOfFrame(i);
    const FrameSpec spec = anim.Frame(t, previous, scene.rig, lights);
    Image image;
    const FrameStats stats = renderer.Render(spec, &image);
    previous = t;
    const std::string stem = still ? std::string("still") : fmt::format("frame_{:05}", i);
    image.metadata["srf.source"] = "srf render";
    image.metadata["srf.animation"] = job.animation;
    image.metadata["srf.time_s"] = fmt::format("{}", t);
    WriteExr(job.out_dir / (stem + ".exr"), image);
    WritePng(job.out_dir / (stem + ".png"), TonemapToSrgb8(image, job.exposure));
    report.images.push_back(job.out_dir / (stem + ".exr"));
    spdlog::debug("render: {} (t = {} s) in {:.3f} s: {} of {} surfels visible, {} lights", stem, t,
                  stats.seconds_total, stats.visible, stats.surfels, stats.lights);
    report.stats.push_back(stats);
    per_frame.push_back({{"frame", i},
                         {"time_s", t},
                         {"seconds", stats.seconds_total},
                         {"visible_surfels", stats.visible},
                         {"shading_ops", stats.shading.ops},
                         {"reused_image", stats.reused_image},
                         {"non_finite_pixels", stats.non_finite_pixels},
                         {"summary", stats.Summary()}});
    progress.Advance();
  }
  progress.Finish();
  report.frames = int(frames.size());
  if (!job.video.empty()) EncodeVideo(job, anim.fps, end);
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const nlohmann::json doc = {{"options", OptionsToJson(options)},
                              {"animation", job.animation},
                              {"scan", job.scan.string()},
                              {"frames", per_frame},
                              {"seconds", report.seconds}};
  const std::string name = job.shards > 1
                               ? fmt::format("render.shard{}of{}.json", job.shard, job.shards)
                               : "render.json";
  WriteFileAtomic(job.out_dir / name, doc.dump(2) + "\n");
  return report;
}

}  // namespace srf::render
