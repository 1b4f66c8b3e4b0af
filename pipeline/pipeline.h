#pragma once
// The chain of stages on one scan folder, as `srf run` runs it:
//
//   acquire -> calibrate -> build -> render, then the report page (bench/report.h)
//
// Each stage is skipped when its last record in SCAN/scan.json has the same options, inputs and
// tool version (scan/scan_folder.h); a stage that runs makes every later stage run too, as a
// changed node does in Meshroom's cache. A finished capture is never repeated into a scan, which
// would throw it away: one made with another rig file or other capture options is an InputError,
// and an unfinished one is resumed from its journal. The report page is written when any stage ran
// or it is missing. On a simulated rig the calibration and the hull are measured against the
// truth. A stage that fails throws (core/error.h), so a report is always of a chain that ended.
//
//   PipelineOptions o;
//   o.rig = "configs/rigs/sim-small.yaml";
//   o.animation = "configs/anims/fig17.yaml";
//   const PipelineReport r = RunPipeline("scans/doll", o);
//   if (r.render.status == StageStatus::kRan) fmt::print("{} frames\n", r.render.frames);

#include <array>
#include <cmath>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "acquire/plan.h"
#include "build/stage.h"
#include "calibrate/scan_calibration.h"
#include "core/enum_names.h"
#include "core/fs.h"
#include "pipeline/devices.h"
#include "pipeline/score.h"
#include "render/frame_renderer.h"
#include "sim/target_captures.h"
#include "sim/truth_compare.h"

namespace srf::pipeline {

enum class Stage { kAcquire, kCalibrate, kBuild, kRender };
inline constexpr EnumName<Stage> kStageNames[] = {{Stage::kAcquire, "acquire"},
                                                  {Stage::kCalibrate, "calibrate"},
                                                  {Stage::kBuild, "build"},
                                                  {Stage::kRender, "render"}};
constexpr std::span<const EnumName<Stage>> NamesOf(Stage) { return kStageNames; }

enum class StageStatus {
  kNotRequested,  // before `from` or after `to` (or after an interrupted capture)
  kNoAnimation,   // render: no animation given
  kSkipped,       // up to date
  kRan,
  kResumed,      // acquire: an unfinished capture continued from its journal
  kInterrupted,  // acquire: stopped by a signal; the same chain run again resumes it
};
inline constexpr EnumName<StageStatus> kStageStatusNames[] = {
    {StageStatus::kNotRequested, "not requested"},
    {StageStatus::kNoAnimation, "no animation"},
    {StageStatus::kSkipped, "skipped"},
    {StageStatus::kRan, "ran"},
    {StageStatus::kResumed, "resumed"},
    {StageStatus::kInterrupted, "interrupted"}};
constexpr std::span<const EnumName<StageStatus>> NamesOf(StageStatus) { return kStageStatusNames; }

struct PipelineOptions {
  fs::path rig;           // the rig file (rig.yaml)
  std::string animation;  // the render stage's animation file; "": no render stage
  Stage from = Stage::kAcquire, to = Stage::kRender;  // the stages run, the others checked only
  std::set<Stage> force;  // run these even when up to date (and so every later one); no acquire
  acquire::CaptureOptions capture;
  calibrate::ScanCalibrationOptions calibrate;
  build::BuildOptions build;
  render::RenderOptions render;    // the balanced preset unless set
  bool video = true;               // the render stage's MP4
  double exposure = std::nan("");  // PNG tone mapping in stops; NaN: render::AutoExposure
  bool score = true;               // simulated rigs: score the rendered frames against the truth
  DeviceSetup devices;             // how a capture's devices run
  // "" when valid, else what is wrong (the stages' own options included).
  std::string Check() const;
};

// Fills the stages' options in `options` from a run config (a YAML file with a section per stage
// named as Stage, each with that stage's option keys; "" for none) and then from STAGE.KEY=VALUE
// assignments, which win. InputError naming the file, the section, the assignment or the key;
// each stage's options are checked.
void SetStageOptions(const std::string& config_file, const std::vector<std::string>& assignments,
                     PipelineOptions* options);

// Every stage's outcome; a stage's figures are filled when it ran (or resumed).
struct StageResult {
  StageStatus status = StageStatus::kNotRequested;
  double seconds = 0;  // wall time, the up-to-date check included
};

struct AcquireResult : StageResult {
  int64_t units = 0;          // capture units in the plan
  int64_t units_resumed = 0;  // of them, already in the journal
  double software_s = 0;      // software time outside device calls
  double device_s = 0;        // the timing model's device time
};

struct CalibrateResult : StageResult {
  double rms_px = 0;                          // reprojection RMS of the rig adjustment
  int targets_found = 0;                      // target images in which the target was detected
  int target_images = 0;                      // of these
  bool lamps_calibrated = false;              // from the mirror sphere
  double lamp_spread_deg = 0;                 // the reflected rays' spread, when lamps_calibrated
  std::optional<sim::TruthComparison> truth;  // simulated rigs: the calibration against the truth
};

struct BuildResult : StageResult {
  std::vector<std::string> steps_run;  // stage records of the steps that ran (build/stage.h)
  int64_t surfels = 0;                 // when build-surfels ran
  bool compressed = false;             // build-reflectance ran
  double compression_ratio = 0, worst_block_error = 0;  // when compressed
  std::optional<sim::HullTruthComparison> hull_truth;   // simulated rigs, with hull/surfels.ply
};

struct RenderResult : StageResult {
  int frames = 0;
  double mean_frame_s = 0, slowest_frame_s = 0;
  fs::path frames_dir, contact_sheet, video;  // set whenever the stage was asked for
  // Simulated rigs, when the stage ran and PipelineOptions::score: the frames against the truth
  // (`srf sim score`, pipeline/score.h; report/score.json).
  std::optional<ScanScore> score;
};

struct PipelineReport {
  AcquireResult acquire;
  CalibrateResult calibrate;
  BuildResult build;
  RenderResult render;
  fs::path report_page;         // SCAN/report/index.html
  bool report_written = false;  // false: every stage was skipped and the page was there
  double seconds = 0;           // the whole chain
  bool Interrupted() const { return acquire.status == StageStatus::kInterrupted; }
  // The four stages in order.
  std::array<const StageResult*, 4> Stages() const {
    return {&acquire, &calibrate, &build, &render};
  }
};

// Runs the chain on the scan folder `scan` (created by the capture when absent). After an
// interrupted capture it returns at once, the later stages not run. InputError for bad options
// (Check()) and for a scan that the chain cannot continue (above); whatever a stage throws.
PipelineReport RunPipeline(const fs::path& scan, const PipelineOptions& options);

}  // namespace srf::pipeline
