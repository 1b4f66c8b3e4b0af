#pragma once
// `srf sim score SCAN --anim A`: how close the renders of a scan taken on a simulated rig are to
// the simulator's truth. Every frame of the animation (or frames [first, end)) is rendered by the
// renderer `srf render` uses, with the same options, and traced by the simulator's tracer for the
// same camera, lights, warp and time; the two are compared on the object's pixels.
//
// Frames. The calibration's acq frame is not the true one: it is off by the gauge est_from_true
// = T (sim/target_captures.h, CompareWithTruth), the rotation about the table axis that no capture
// fixes and the calibration's error. The animation's camera, lights and warp live in the
// calibration's frame, so the truth is traced with the camera cam_from_object · T, point lights at
// T⁻¹ p, directions R_T⁻¹ d, and the warp T⁻¹ ∘ Ψ ∘ T (the deformed truth of sim/warped_truth.h).
//
// Units. A captured scan's radiance is the sensor's HDR scale, one unknown factor (acquire/hdr.h);
// the truth is in the simulator's units. The factor k is measured once from the scan's own captured
// images, not from any render: per camera, the least-squares ratio of its first captured image
// (table step 0, arm position 0, lamp 0) to the true image of that view and lamp, over the pixels
// wholly on the object; k is the ratio over every camera's pixels together, and the spread of the
// per-camera ratios is reported. A light of intensity 1 in an animation is a capture lamp
// (render/lights.h): a point light's true intensity is the scene's lamp intensity times its
// colour; a directional light's (an environment cell's) irradiance is the lamp intensity over d_c²
// (the capture lamps' mean distance, RenderScene::lamp_distance_m) times its colour. The truth is
// then k times the traced radiance, with the backdrop the scan's scene shows (what glass passes).
//
// Measures, per frame, on the pixels wholly on the object in the truth (alpha 1): PSNR with the
// frame truth's peak and SSIM (core/image_metrics.h); over the frames, the temporal error: the RMS
// of the change between consecutive frames in the render minus that in the truth, on pixels inside
// both frames' masks, as PSNR against the largest peak of the frames (where popping between
// blended views or lamps shows).
//
// Files (written atomically; docs/FORMATS.md "report/score.json"):
//   SCAN/report/score.json                  options, radiance scale, per frame and summary
//   SCAN/report/score/frame_NNNNN.png       render | truth | |render − truth| × 4, one exposure
//   SCAN/report/score/frame_NNNNN_error.exr the absolute error (linear, 0 off the mask)
//   SCAN/report/score_errors.png            contact sheet of up to 12 frames' error maps
//
//   ScoreOptions o;
//   o.animation = "configs/anims/mug_bend.yaml";
//   const ScanScore s = ScoreScan("scans/mug", o);

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/fs.h"
#include "core/geometry.h"
#include "core/image.h"
#include "render/frame_renderer.h"
#include "sim/sim_world.h"

namespace srf::pipeline {

// The truth of one animation frame, in the simulator's units (times `scale`).
struct TruthFrameImage {
  Image radiance;  // RGB
  Image alpha;     // fraction of each pixel's samples on the object
};

// Traces frame f (in the calibration's frame, with the gauge est_from_true = T) on `world`:
// lights as the header says, d_c = lamp_distance_m, the result times `scale`, plus `scale` times
// the backdrop where the frame's rays leave the object (misses and what glass passes).
TruthFrameImage TraceTruthFrame(const sim::SimWorld& world, const render::FrameSpec& f,
                                const Rigid3d& est_from_true, double lamp_distance_m,
                                double scale = 1);

// The radiance scale k of a scan (header): ratio over all cameras and the per-camera ratios;
// and per camera the PSNR of that captured image against k times its truth, on the object: what
// the capture (sensor noise, HDR merge, response recovery) keeps, a ceiling for any render.
struct RadianceScale {
  double k = 1;
  std::vector<std::string> cameras;
  std::vector<double> per_camera;
  std::vector<double> capture_psnr_db;
  int64_t pixels = 0;
};
// InputError naming a missing captured image.
RadianceScale MeasureRadianceScale(sim::SimWorld& world, const fs::path& scan);

struct ScoreOptions {
  std::string animation;         // the animation file
  int first = 0, end = -1;       // frames [first, end); end < 0: to the animation's last
  render::RenderOptions render;  // the renderer's settings (srf render's flags)
  bool write_images = true;  // the error maps and the contact sheet (false: an earlier score's go)
};

struct FrameScore {
  int frame = 0;
  double time_s = 0;
  double psnr_db = 0, ssim = 0;
  int64_t pixels = 0;  // in the mask
  double render_s = 0;
};

struct ScanScore {
  std::string scene;  // the simulated scene's name
  RadianceScale scale;
  Rigid3d est_from_true;
  std::vector<FrameScore> frames;
  double psnr_mean_db = 0, psnr_min_db = 0, ssim_mean = 0;
  double temporal_psnr_db = 0;  // 0 with fewer than two frames
  int worst_frame = -1;         // the frame of the lowest PSNR
  fs::path json;                // report/score.json
};

// Scores the scan (header); InputError for a scan that is not of a simulated rig, not built, or a
// bad animation or frame range.
ScanScore ScoreScan(const fs::path& scan, const ScoreOptions& options);

// report/score.json's content.
nlohmann::json ScanScoreToJson(const ScanScore& s, const ScoreOptions& options);

}  // namespace srf::pipeline
