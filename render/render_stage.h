#pragma once
// The render stage of a scan: one animation rendered into the scan, recorded in scan.json as the
// stage "render" like the other stages (scan/scan_folder.h), and skipped when up to date unless
// forced.
//
//   SCAN/render/<anim>/                   the frames and render.json (render/render_job.h)
//   SCAN/render/<anim>_contact_sheet.png  up to 12 frames on one PNG (WriteFrameSheet)
//   SCAN/render/<anim>.mp4                with `video`
//
// <anim> is the animation file's stem. The record's options are the renderer's options plus the
// animation (absolute path and SHA-256), `video` and `exposure` ("auto" or the stops); its inputs
// calib/rig.json, hull/surfels.ply, hull/visibility/ and srf/reflectance.srfr; its outputs the
// files above. The stage has one record: rendering another animation replaces it.
//
//   RenderStageOptions o;
//   o.animation = "configs/anims/fig17.yaml";
//   const RenderStageResult r = RenderScan("scans/doll", o);   // r.skipped on a second call

#include <cmath>
#include <string>
#include <vector>

#include "core/force.h"
#include "core/fs.h"
#include "render/frame_renderer.h"
#include "render/render_job.h"

namespace srf::render {

struct RenderStageOptions {
  RenderOptions render;            // the renderer's settings
  std::string animation;           // the animation file
  bool video = true;               // also encode SCAN/render/<anim>.mp4 (ffmpeg)
  double exposure = std::nan("");  // PNG tone mapping in stops; NaN: AutoExposure(scan)
  bool quiet = false;              // no progress output
};

struct RenderStageResult {
  bool skipped = false;  // up to date: nothing was rendered
  fs::path frames_dir, contact_sheet;
  fs::path video;       // empty without `video`
  double exposure = 0;  // the stops the PNG frames were tone mapped with (when it ran)
  RenderJobReport job;  // the frames rendered (when it ran)
};

// InputError for a missing animation or scan file (render_job.h); RuntimeError when ffmpeg fails.
RenderStageResult RenderScan(const fs::path& scan, const RenderStageOptions& options,
                             Force force = Force::kIfStale);

// Stops that bring the 99.5th percentile of the scan's first captured image (its first camera in
// rig.yaml, table step 0, arm position 0, lamp 0) half a stop below white, since an animation's
// lights add up; 0 when the scan has no such image. A scan's radiance scale is its sensor's (a
// captured scan's values are in the hundreds), and a renderer light of intensity 1 gives what a
// capture lamp gave.
double AutoExposure(const fs::path& scan);

// Up to 12 frames spread evenly over the animation (the PNG beside each EXR frame), 256 px wide,
// four to a row, each labelled with its file's stem, on one PNG written atomically to `out`.
// Nothing is written for no frames; RuntimeError for a PNG that cannot be read.
void WriteFrameSheet(const std::vector<fs::path>& exr_frames, const fs::path& out);

}  // namespace srf::render
