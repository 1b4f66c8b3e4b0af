#pragma once
// The capture (ARCHITECTURE.md section 7): runs a plan (acquire/plan.h) on a rig's devices and
// writes the scan folder's capture files (docs/FORMATS.md, "The scan folder's files").
//
// Pipeline: three threads with bounded queues between them, so the devices set the pace.
//   control (the caller's thread): operator swaps, table and arm moves, lamps, trigger every
//     camera together, grab; an adaptive bracket decides each next exposure from the frames.
//   merge: the bracket of every camera into radiance (MergeHdr, itself a ParallelFor).
//   write: EXR (and flags, raw brackets) through atomic writes, then one journal line, fsynced.
// The journal line is the unit's commit: a unit is done when its line is there, and --resume
// skips exactly those. Frames are a function of the world state and settings only (the sim
// seeds its noise per unit), so a resumed capture writes the same bytes as an uninterrupted one.
//
// Response: before the first unit, each camera takes a dark frame (lamps off, shortest exposure;
// its median is the black level) and a dense bracket of the object under every lamp (factors of
// two over the camera's range); RecoverResponse gives g, saved to response/<cam>.json and
// journaled. A resumed capture reads it back. An adaptive bracket needs g for its first decision,
// so the control thread recovers it before the first unit; with a fixed bracket only the merge
// needs it, and the merge thread recovers it while the devices take the first units.
//
// Faults: a camera that times out or drops a frame is triggered again, up to camera_retries
// times, with a log line each; a failed move is repeated twice after energizing the axis again.
// A fault that persists (a stepper that stalls or stops answering), a full disk or a stop
// request ends the capture cleanly: the units already grabbed
// are merged and written, the lamps go off, the axes are de-energized, the cameras stop, and the
// journal holds exactly the finished units.
//
// Time: device time is what the timing model says the devices need (exposure + readout per
// trigger round, the slowest camera; MoveSeconds per move). Software time is the wall time not
// spent inside device calls (the control thread's own work, waiting on a full queue, and
// merging and writing the last units after the last grab): what the software adds to a capture.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "acquire/plan.h"
#include "core/fs.h"
#include "core/rig.h"
#include "hw/clock.h"
#include "hw/devices.h"
#include "hw/operator.h"

namespace srf::acquire {

struct CaptureRequest {
  fs::path rig_path;       // the rig file; ignored on resume (SCAN/rig.yaml is used)
  fs::path scan;           // the scan folder: absent or empty, or the one to resume
  bool resume = false;     // continue the capture in `scan` with its journal's options
  CaptureOptions options;  // ignored on resume
  hw::DeviceRegistry* registry = nullptr;  // with the back ends the rig names
  std::shared_ptr<hw::Clock> clock;        // the clock the devices run on
  hw::Operator* op = nullptr;              // swaps what stands on the table
  // Free bytes on the file system holding a path; statvfs when empty (tests inject a probe).
  std::function<uint64_t(const fs::path&)> free_bytes;
  // Set (by InstallStopOnInterrupt, say) to stop after the unit being captured.
  const std::atomic<bool>* stop = nullptr;
  bool show_progress = true;
};

struct CaptureSummary {
  int64_t units_total = 0;      // in the plan
  int64_t units_resumed = 0;    // already in the journal when this run started
  int64_t units_written = 0;    // finished by this run
  int64_t exposures_taken = 0;  // by this run, all cameras, response measurement excluded
  int64_t exposures_kept = 0;   // merged (adaptive brackets drop the ones adding no sample)
  int64_t exposures_fixed = 0;  // the fixed bracket's count for the same units and cameras
  int64_t retries = 0;          // camera timeouts and drops retried
  int64_t late_frames = 0;      // frames of an earlier trigger discarded (hw/camera.h)
  int64_t saturated_pixels = 0, black_pixels = 0;  // no usable exposure (flagged)
  double wall_s = 0;          // this run, from the first device command to the last line
  double device_call_s = 0;   // wall time inside device calls
  double device_model_s = 0;  // the timing model's device time for this run's work
  double software_s = 0;      // wall_s - device_call_s
  // Where software_s goes (each outside device calls; they add up to software_s):
  double setup_s = 0;          // before the first unit: (adaptive) response recovery, its files
  double analysis_s = 0;       // control thread: adaptive bracket decisions between rounds
  double queue_wait_s = 0;     // control thread: waiting on a full queue (merge or write behind)
  double tail_s = 0;           // after the last unit was grabbed: merge and write what is queued,
                               // stop the devices
  double control_other_s = 0;  // the rest of the control thread's own work between device calls
  // Busy time of the pipeline's other threads (overlapping the devices, so not software time
  // unless it shows up as queue_wait_s or tail_s).
  double merge_busy_s = 0, write_busy_s = 0;
  bool interrupted = false;  // stopped on request before the plan was complete
  std::string Describe() const;
};

// Runs (or resumes) a capture. Returns when the plan is complete or a stop request was honoured
// (interrupted). Throws InputError for a bad rig, options or scan folder (before any device
// moves), RuntimeError for too little disk space (before starting, or when it runs out: after a
// clean stop), DeviceError/TimeoutError for a device fault after a clean stop; the message of an
// error after the capture started ends with how to resume.
CaptureSummary Capture(const CaptureRequest& request);

// What a capture records as its outputs (the journal, and the folders of responses, background
// plates, targets and HDR images).
std::vector<std::string> CaptureOutputs();

// The command that resumes `scan`.
std::string ResumeCommand(const fs::path& scan);

// Makes the first SIGINT set the returned flag (stop after the current unit) and a second one
// act as the lamp bank's handler (lamps off, end the process). Call after
// hw::InstallLampSignalHandlers.
const std::atomic<bool>* InstallStopOnInterrupt();

}  // namespace srf::acquire
