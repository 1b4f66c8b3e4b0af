#pragma once
// The capture plan: what will be captured, in which order, how much data it
// makes and how long the devices will take.
//
// Order: the background pass (object absent: per table step, one plate with every lamp on, and
// one backlit plate where the rig has a backlight), then the calibration target and the mirror
// sphere (when the rig describes them and targets are not turned off: the target at every table
// step, the sphere at table step 0 under every arm position and lamp), then the object: for each
// table step, with backlit_silhouettes first the object against the backlight (every lamp off),
// then each arm position, each lamp, one exposure bracket with all cameras triggered
// together. A unit is one bracket of all cameras; the journal records finished units.
//
// Device time of a unit: for each exposure, max over cameras of (exposure + readout). Motion:
// a trapezoidal profile per move, t(d) = d/v + v/a when d >= v^2/a, else 2 sqrt(d/a).

#include <cstdint>
#include <string>
#include <vector>

#include "core/enum_names.h"
#include "core/rig.h"

namespace srf::acquire {

enum class BracketMode { kFixed, kAdaptive };
inline constexpr EnumName<BracketMode> kBracketModeNames[] = {
    {BracketMode::kFixed, "fixed", "the times of exposures_us"},
    {BracketMode::kAdaptive, "adaptive", "chosen per unit from a metering exposure"}};
constexpr std::span<const EnumName<BracketMode>> NamesOf(BracketMode) { return kBracketModeNames; }

// Options added after captures were made with this format (backlit_silhouettes, 2026-12): a
// journal or acquire record without them was made with their default.
bool IsCaptureOptionAddedLater(const std::string& key);

struct CaptureOptions {
  BracketMode bracket = BracketMode::kFixed;
  std::string exposures_us = "1000,4000,16000,64000";  // fixed bracket; the paper's four
  int max_exposures = 6;                               // adaptive: most exposures per bracket
  bool targets = true;      // capture the calibration target and mirror sphere
  bool backgrounds = true;  // capture background plates
  // Also capture the object against the backlight at every table step (hdr/<cam>/sSSS_backlit):
  // for glass and objects that do not stand out from the backdrop under the lamps; the build's
  // silhouettes then use it (build/silhouette.h). Needs a rig with a backlight.
  bool backlit_silhouettes = false;
  bool keep_raw = false;       // keep raw brackets in raw/
  double meter_us = 1000;      // adaptive: the metering exposure
  double dynamic_range = 500;  // adaptive: expose well down to the brightest radiance / this
  double well_weight = 0.5;    // adaptive: merge hat weight that counts as well exposed
  int camera_retries = 3;      // a camera timeout or dropped frame is retried this often
  int queue_depth = 2;         // units in flight between capture, merge and write
  template <typename V>
  void Visit(V&& v) {
    v("bracket", bracket, "exposure brackets");
    v("exposures_us", exposures_us, "comma-separated exposure times of the fixed bracket");
    v("max_exposures", max_exposures, "adaptive: most exposures per bracket");
    v("targets", targets, "capture the calibration target and mirror sphere");
    v("backgrounds", backgrounds, "capture background plates");
    v("backlit_silhouettes", backlit_silhouettes,
      "also capture the object against the backlight at every table step (glass; needs a "
      "backlight)");
    v("keep_raw", keep_raw, "keep raw exposure brackets");
    v("meter_us", meter_us, "adaptive: metering exposure time in microseconds");
    v("dynamic_range", dynamic_range,
      "adaptive: darkest radiance exposed well, as the brightest over this");
    v("well_weight", well_weight, "adaptive: merge weight (0..1) that counts as well exposed");
    v("camera_retries", camera_retries, "retries of a camera timeout or dropped frame");
    v("queue_depth", queue_depth, "units in flight between capture, merge and write");
  }
  std::string Check() const;
  // The fixed bracket's times in seconds (Check() has validated them).
  std::vector<double> FixedExposures() const;
};

// kObjectBacklit: the object against the backlight, every lamp off (backlit_silhouettes).
enum class UnitKind { kBackground, kBacklight, kTarget, kMirrorSphere, kObject, kObjectBacklit };
const char* UnitKindName(UnitKind k);

struct CaptureUnit {
  UnitKind kind = UnitKind::kObject;
  int step = 0;
  int arm_position = 0;  // -1: every lamp on (plates, target)
  int lamp = -1;         // -1: every lamp on
};

struct CapturePlan {
  std::vector<CaptureUnit> units;
  int64_t exposures = 0;  // camera exposures over the whole plan (all cameras)
  int64_t raw_bytes = 0;  // raw frames as the cameras deliver them
  int64_t hdr_bytes = 0;  // merged half-float RGB images written to hdr/
  double exposure_s = 0;  // device time: exposure and readout
  double motion_s = 0;    // device time: table and arm moves
  // The response measurement before the first unit (acquire/capture.h): a dark frame and a dense
  // bracket of the object under every lamp, factors of two over the camera's range.
  std::vector<double> response_exposures_s;
  double response_s = 0;  // its device time
  int64_t Count(UnitKind kind) const;
  double DeviceSeconds() const { return exposure_s + motion_s + response_s; }
};

// The dense bracket of the response measurement: from the shortest exposure of the cameras up in
// factors of two to the longest.
std::vector<double> ResponseExposures(const Rig& rig);

// Duration of a move of `degrees` for the axis's speed and acceleration (trapezoid).
double MoveSeconds(const AxisConfig& axis, double degrees);

// Plans a capture of `rig`. With an adaptive bracket the exposure count is max_exposures per
// bracket, the plan's upper bound; the capture reports how many it saved.
CapturePlan PlanCapture(const Rig& rig, const CaptureOptions& options);

// A human summary: unit counts, exposures, data volume, device time.
std::string DescribePlan(const Rig& rig, const CapturePlan& plan, const CaptureOptions& options);

}  // namespace srf::acquire
