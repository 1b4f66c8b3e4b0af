#pragma once
// `srf calibrate SCAN`: the calibration stage of a scan folder (docs/FORMATS.md).
//
// Reads rig.yaml (the nominal rig: the start of every unknown), targets/target/<cam>/sSSS.exr
// (the target at every table step) and targets/sphere/<cam>/aAA_lLL.exr (the mirror sphere at
// step 0 under each lamp), and writes calib/:
//   rig.json       the calibrated rig (core/calibrated_rig.h): every view's intrinsics and
//                  cam_from_acq, every step's lamps in acq
//   report.json    RMS per camera and view, focal lengths, axis tilt, lamp spread, rejected
//                  images and why (docs/FORMATS.md)
//   residuals.png  corner residuals as a scatter per camera and the RMS of every view
//   ceres.txt      Ceres's full reports
//   colmap/        the calibrated rig as a COLMAP text model
// and records the stage in scan.json; an up-to-date stage is skipped unless forced.
//
// Detection: each EXR is tone-mapped to 8 bits (its 99.5th percentile to 90% white, sRGB) and the
// pattern found with sub-pixel refinement (pattern.h). A chessboard of odd x even inner corners
// is ordered by its colours (the square beyond corner 0 is dark, beyond the last light, as
// sim/calib_objects.h draws it and OpenCV's pattern is printed), because OpenCV may return the
// corners rotated by 180 degrees or mirrored between views (the handedness of the front of a
// board is fixed, which mends the mirror). Then the rig adjustment (rig_ba.h) and the lamps
// (lamps.h) on the cameras it found.

#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "calibrate/lamps.h"
#include "calibrate/pattern.h"
#include "calibrate/rig_ba.h"
#include "core/calibrated_rig.h"
#include "core/enum_names.h"
#include "core/force.h"
#include "core/fs.h"
#include "core/image.h"

namespace srf::calibrate {

// How `srf calibrate SCAN` finds the rig: CalibrateScan below, or ColmapCalibrateScan
// (calibrate/colmap_sfm.h).
enum class CalibrationMethod { kTarget, kColmap };
inline constexpr EnumName<CalibrationMethod> kCalibrationMethodNames[] = {
    {CalibrationMethod::kTarget, "target", "the rig from the target and sphere captures"},
    {CalibrationMethod::kColmap, "colmap", "COLMAP's structure from motion"}};
constexpr std::span<const EnumName<CalibrationMethod>> NamesOf(CalibrationMethod) {
  return kCalibrationMethodNames;
}

struct ScanCalibrationOptions {
  bool refine_intrinsics = false;  // see rig_ba.h: undetermined from one small target
  std::string intrinsics_dir;      // <camera id>.json per camera (camera.json); "": rig file's
  double step_prior_deg = 0.5;
  double huber_px = 1.5;
  double target_height_m = -1;  // corner 0's height above the table top; -1: from the sphere
  double max_rms_px = 3.0;
  LampModel lamp_model = LampModel::kNear;
  double arm_prior_deg = 0.5;
  double min_highlight_snr = 8;
  bool refine_sphere = true;
  template <typename V>
  void Visit(V&& v) {
    v("refine_intrinsics", refine_intrinsics, "refine every camera's intrinsics in the rig BA");
    v("intrinsics_dir", intrinsics_dir,
      "folder of <camera id>.json from srf calibrate intrinsics (empty: the rig file's)");
    v("step_prior_deg", step_prior_deg, "sigma of the table stepper's angle reading");
    v("huber_px", huber_px, "Huber loss threshold on corner residuals in pixels");
    v("target_height_m", target_height_m,
      "height of the target's corner 0 above the table (-1: from the mirror sphere resting on it)");
    v("max_rms_px", max_rms_px, "largest plausible reprojection RMS of the rig BA");
    v("lamp_model", lamp_model, "what the mirror sphere calibrates");
    v("arm_prior_deg", arm_prior_deg, "sigma of the lamp arm stepper's angle reading");
    v("min_highlight_snr", min_highlight_snr, "a highlight's least peak over the image noise");
    v("refine_sphere", refine_sphere, "refine the mirror sphere's centre from its silhouette");
  }
  std::string Check() const;
  RigBaOptions RigBa() const;
  LampOptions Lamps() const;
};

// 8-bit gray for detection: the 99.5th percentile of the mean of the channels to 90% white, sRGB.
cv::Mat ToneMapForDetection(const Image& image);
// Orders a chessboard's corners by its colours (above); false when they cannot be told apart.
bool OrderChessboardCorners(const cv::Mat& gray, const PatternSpec& spec, Detection* detection);

struct ScanCalibrationResult {
  bool skipped = false;  // up to date: nothing was run
  CalibratedRig rig;
  RigBaResult ba;
  bool lamps_calibrated = false;
  SphereCalibration lamps;
  int detected = 0, images = 0;
  std::vector<std::pair<std::string, std::string>> rejected;  // image, reason
  nlohmann::json report;
  double detection_s = 0, rig_ba_s = 0, lamps_s = 0;  // wall time of each part
  double target_height_m = 0;    // the target's corner 0 above the table top, as used
  std::string table_top_source;  // where that came from: the option, the sphere, or assumed 0
};

ScanCalibrationResult CalibrateScan(const fs::path& scan_root,
                                    const ScanCalibrationOptions& options,
                                    Force force = Force::kIfStale);

}  // namespace srf::calibrate
