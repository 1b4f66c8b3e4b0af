#pragma once
// The rig description, loaded from rig.yaml: what devices there are, where they sit, and which
// back end drives each. Every stage reads the same typed Rig; nominal geometry here is refined by
// `srf calibrate`. The schema, with every key, is in docs/FORMATS.md ("rig.yaml").
//
// Frames: the rig frame is fixed to the room, origin on the turntable axis at the table top, z up.
// At table step s the object (acq frame) has turned by angle(s) about z, so
//   rig_from_acq(s) = RotationAboutZ(angle(s)),  cam_from_acq = cam_from_rig * rig_from_acq(s).

#include <optional>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>
#include <Eigen/Core>

#include "core/camera.h"
#include "core/enum_names.h"
#include "core/fs.h"
#include "core/geometry.h"

namespace srf {

// A GPIO output line: chip (name such as "gpiochip0", or a label) and offset on it.
struct GpioLineConfig {
  std::string backend;  // "gpiod" or "sim"
  std::string chip;
  int offset = 0;
  bool active_low = false;
};

struct CameraConfig {
  std::string id;       // unique in the rig, e.g. "cam0"
  std::string backend;  // "aravis" or "sim"
  std::string address;  // Aravis device id or serial; free-form for sim
  std::string pixel_format =
      "Mono16";        // Mono8, Mono16, RGB8, RGB16, BayerRG8, BayerGB8, BayerGR8, BayerBG8
  int bit_depth = 12;  // significant bits per sample of the sensor
  CameraIntrinsics intrinsics;  // nominal; width and height are the image size
  Rigid3d cam_from_rig;         // nominal
  double exposure_min_us = 10;
  double exposure_max_us = 1e6;
  double readout_s = 0.05;                // sensor readout and transfer time per frame
  std::optional<GpioLineConfig> trigger;  // hardware trigger line; software trigger without one
  // The camera input that line is wired to and the edge that starts an exposure (GenICam SFNC
  // TriggerSource, TriggerActivation), from the trigger's `source:` and `activation:`.
  std::string trigger_source = "Line1";
  std::string trigger_activation = "RisingEdge";
};

// A stepper-driven rotation axis (turntable or lamp arm).
struct AxisConfig {
  std::string backend;          // "tic" or "sim"
  std::string address;          // Tic serial number (empty: the only one attached)
  double steps_per_rev = 3200;  // motor microsteps per motor revolution
  double gear_ratio = 1;        // motor revolutions per axis revolution
  int direction = 1;            // +1 or -1: sign of positive motor steps in axis degrees
  double speed_deg_s = 30;
  double accel_deg_s2 = 60;
  double tolerance_deg = 0.05;  // a move has arrived within this
  bool home_switch = false;     // home to the switch before the first move (capture, hw check)
  // The controller's microstepping: microsteps per full step (1, 2, 4, ... 256), given as
  // `microsteps:` or derived as steps_per_rev / full_steps_per_rev. A factory Tic is in full step
  // (1): the driver refuses to move a Tic whose step mode differs, or sets it when
  // set_step_mode is true.
  double full_steps_per_rev = 200;  // 1.8 degree motors
  int microsteps = 16;
  bool set_step_mode = false;
  // The Tic's soft error response setting, written to the Tic when given: what the motor does
  // when the host stops sending commands (a killed process): "deenergize", "halt_and_hold" or
  // "decel_to_hold" (the factory setting). "" leaves the Tic's setting as it is.
  std::string soft_error_response;

  double StepsPerDegree() const { return steps_per_rev * gear_ratio / 360.0; }
};

struct TurntableConfig : AxisConfig {
  int steps = 72;  // table steps of a full scan, evenly over 360 degrees
  double start_deg = 0;
  double AngleDeg(int step) const { return start_deg + 360.0 * step / steps; }
};

struct LampArmConfig : AxisConfig {
  std::vector<double> positions_deg;  // arm angles about the table axis, one per arm position
};

// A lamp on the arm: at arm angle a, it sits at distance_m from the table centre, at elevation
// elevation_deg and azimuth a + azimuth_deg, in the rig frame.
struct LampConfig {
  std::string id;
  GpioLineConfig line;
  double elevation_deg = 0;
  double azimuth_deg = 0;
  double distance_m = 1;
  // Lamp position in the rig frame for an arm angle.
  Eigen::Vector3d PositionInRig(double arm_deg) const;
};

enum class TargetType { kChessboard, kCharuco };
inline constexpr EnumName<TargetType> kTargetTypeNames[] = {{TargetType::kChessboard, "chessboard"},
                                                            {TargetType::kCharuco, "charuco"}};
constexpr std::span<const EnumName<TargetType>> NamesOf(TargetType) { return kTargetTypeNames; }

struct TargetConfig {
  TargetType type = TargetType::kChessboard;
  int cols = 9;  // inner corners across (chessboard) or squares (charuco)
  int rows = 6;
  double square_m = 0.025;
  double marker_m = 0;     // charuco only
  std::string dictionary;  // charuco only, e.g. DICT_4X4_50
};

struct MirrorSphereConfig {
  double radius_m = 0.025;
  Eigen::Vector3d center_m = Eigen::Vector3d::Zero();  // nominal, in the rig frame
};

struct Rig {
  std::string name;
  fs::path source;  // the file it was loaded from
  std::vector<CameraConfig> cameras;
  TurntableConfig turntable;
  std::optional<LampArmConfig> lamp_arm;
  std::vector<LampConfig> lamps;
  std::optional<GpioLineConfig> backlight;
  std::optional<TargetConfig> target;
  std::optional<MirrorSphereConfig> mirror_sphere;
  // The `sim:` section, parsed by sim/ (scene, noise, faults); absent (IsDefined() false) for a
  // real rig. A default YAML::Node is a defined null, so the absent node is made explicitly.
  YAML::Node sim{YAML::NodeType::Undefined};

  int NumViews() const { return int(cameras.size()) * turntable.steps; }
  int NumArmPositions() const { return lamp_arm ? int(lamp_arm->positions_deg.size()) : 1; }
  int NumLampDirections() const { return int(lamps.size()) * NumArmPositions(); }
  double ArmDeg(int arm_position) const {
    return lamp_arm ? lamp_arm->positions_deg.at(arm_position) : 0.0;
  }
  Rigid3d RigFromAcq(int step) const;
  // Nominal cam_from_acq of view (camera, step).
  Rigid3d CamFromAcq(int camera, int step) const;
  // Nominal position of lamp j at arm position a, in the acq frame of table step s.
  Eigen::Vector3d LampPositionInAcq(int lamp, int arm_position, int step) const;
};

// Loads and checks a rig file; throws InputError naming the key and line of the first problem
// (unknown key, wrong type, a negative count, duplicate ids, an unknown back end).
Rig LoadRig(const fs::path& path);
Rig ParseRig(const YAML::Node& root, const std::string& file);

}  // namespace srf
