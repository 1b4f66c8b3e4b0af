#pragma once
// The calibrated rig (calib/rig.json): what calibration hands to build and render. Every view's
// camera (intrinsics with distortion, cam_from_acq) and every lamp of every table step, in the
// acq frame (fixed to the object: origin on the table axis at the table top, z up, metres).
//
//   CalibratedRig rig = LoadCalibratedRig(scan.Path("calib/rig.json"));
//   const CameraIntrinsics& k = rig.Intrinsics(v);   // view v = step * C + camera
//   Eigen::Vector3d l = rig.LampDirection(step, d);  // unit, from the acq origin towards lamp d
//
// Lamps: "distant" stores a unit direction per lamp and step (lamps at infinity); "near" stores a
// position, and the direction seen from a point p is (position - p) / |position - p|.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/enum_names.h"
#include "core/fs.h"
#include "core/geometry.h"
#include "core/rig.h"

namespace srf {

inline constexpr int kCalibratedRigFormatVersion = 1;

struct CalibratedCamera {
  std::string id;
  CameraIntrinsics intrinsics;  // width and height are the image size
};

enum class LampModel { kDistant, kNear };
inline constexpr EnumName<LampModel> kLampModelNames[] = {
    {LampModel::kNear, "near", "lamp positions"},
    {LampModel::kDistant, "distant", "lamp directions"}};
constexpr std::span<const EnumName<LampModel>> NamesOf(LampModel) { return kLampModelNames; }

struct CalibratedRig {
  std::vector<CalibratedCamera> cameras;
  int steps = 0;                      // table steps
  std::vector<double> table_deg;      // per step, the calibrated table angle
  std::vector<Rigid3d> cam_from_acq;  // per view v = step * C + camera
  int lamps_per_position = 0;         // L: lamps on the arm
  int arm_positions = 0;              // A
  LampModel lamp_model = LampModel::kNear;
  // [step][d], d = arm_position * L + lamp: a position in acq (near) or a unit direction (distant).
  std::vector<std::vector<Eigen::Vector3d>> lamp_in_acq;

  int NumCameras() const { return int(cameras.size()); }
  int NumViews() const { return steps * NumCameras(); }
  int NumLampDirections() const { return lamps_per_position * arm_positions; }
  int ViewIndex(int camera, int step) const { return step * NumCameras() + camera; }
  int CameraOfView(int view) const { return view % NumCameras(); }
  int StepOfView(int view) const { return view / NumCameras(); }
  const CameraIntrinsics& Intrinsics(int view) const {
    return cameras[CameraOfView(view)].intrinsics;
  }
  // Unit direction from p (acq) to lamp d at table step `step`.
  Eigen::Vector3d LampDirection(int step, int d,
                                const Eigen::Vector3d& p = Eigen::Vector3d::Zero()) const;

  // The rig file's nominal values (what a capture assumes before calibration), near lamps.
  static CalibratedRig FromRig(const Rig& rig);
  // "" when every array has its size and every number is finite, else what is wrong.
  std::string Check() const;
};

// JSON text of calib/rig.json (docs/FORMATS.md), numbers with 17 significant digits.
std::string CalibratedRigToJson(const CalibratedRig& rig);
// Parses and checks; InputError naming `file`, the field and what was expected.
CalibratedRig CalibratedRigFromJson(const std::string& text, const std::string& file);
// Reads calib/rig.json; a missing file is an InputError saying to run `srf calibrate`.
CalibratedRig LoadCalibratedRig(const fs::path& path);

}  // namespace srf
