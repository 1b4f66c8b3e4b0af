#pragma once
// `srf render`: an animation of a scan rendered to frames.
//
//   DIR/frame_NNNNN.exr   linear RGB, half float (frame index N of the animation)
//   DIR/frame_NNNNN.png   tone-mapped 8-bit sRGB (core/image.h TonemapToSrgb8, `exposure` stops)
//   DIR/still.exr/.png    with `still_time_s` (a still at that time instead of frames)
//   DIR/render.json       the effective options, the animation, and each frame's statistics
//   VIDEO                 with `video`: the PNG frames through ffmpeg at the animation's fps, in
//                         the container its extension names (VideoEncoderArgs); only when the
//                         job renders every frame of its range in one process (not with a shard)
// Frames [first, end) of the animation, of which this job renders those with index % shards ==
// shard: shards of one range can run as separate processes on separate machines, writing into
// one DIR. Every file is written atomically, so a shard that is killed and run again leaves each
// frame either absent or complete, and a rerun writes the same bytes (frames are deterministic
// for a thread count). With `encode_only` the job renders nothing: it checks that every frame of
// the range is in DIR (RuntimeError naming the missing frames and their shards otherwise), gathers
// the shards' render.shardIofN.json into render.json and encodes `video` (docs/CLUSTER.md).

#include <string>
#include <vector>

#include "core/fs.h"
#include "render/animation.h"
#include "render/frame_renderer.h"

namespace srf::render {

struct RenderJob {
  fs::path scan;
  std::string animation;  // the animation file
  fs::path out_dir;
  int first = 0, end = -1;  // frames [first, end); end < 0: to the animation's last frame
  int shard = 0, shards = 1;
  double still_time_s = -1;  // >= 0: one still at this time
  std::string video;         // a video to write (.mp4, .mkv, .mov, .webm, .gif), or ""
  double exposure = 0;       // tone mapping, stops
  bool quiet = false;        // no progress output
  bool encode_only = false;  // the merge step of a sharded render (above)
};

struct RenderJobReport {
  int frames = 0;
  double seconds = 0;
  std::vector<FrameStats> stats;
  std::vector<fs::path> images;  // the EXR files written
};

// InputError for a bad scan, animation or frame range; RuntimeError when ffmpeg fails.
RenderJobReport RunRenderJob(const RenderJob& job, const RenderOptions& options,
                             const SceneOptions& scene_options = {});

// The encode step of a sharded render: checks DIR for every frame of [first, end) (`shards` only
// names the shard of a missing frame), writes render.json from the shards' files and, when
// job.video is set, the MP4. Returns the number of frames.
int EncodeRenderedFrames(const RenderJob& job);

// ffmpeg's output options for a video file, chosen by its extension (case-insensitive): .mp4,
// .mkv, .mov H.264 (libx264, yuv420p), .webm VP9 (libvpx-vp9, yuv420p), .gif the frames on one
// palette made from them (palettegen, paletteuse). InputError naming --video, the name and the
// extensions otherwise.
std::vector<std::string> VideoEncoderArgs(const std::string& video);

// The frame indices of a job: [first, end) ∩ {i : i % shards == shard}.
std::vector<int> JobFrames(int first, int end, int shard, int shards);

}  // namespace srf::render
