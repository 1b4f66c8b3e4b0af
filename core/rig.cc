#include "core/rig.h"

#include <cmath>
#include <numbers>
#include <regex>
#include <set>

#include <fmt/format.h>

#include "core/yaml_map.h"

namespace srf {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

void RequireOneOf(YamlMap& m, const std::string& key, const std::string& value,
                  const std::vector<std::string>& allowed) {
  for (const auto& a : allowed)
    if (a == value) return;
  std::string list;
  for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
  throw m.ErrorAt(key, fmt::format("expected one of {}, got \"{}\"", list, value));
}

GpioLineConfig ParseLine(YamlMap m, const std::string& default_backend) {
  GpioLineConfig l;
  l.backend = m.Get<std::string>("backend", default_backend);
  RequireOneOf(m, "backend", l.backend, {"gpiod", "sim"});
  l.chip = m.Get<std::string>("chip");
  l.offset = m.Get<int>("offset", Check::kNonNegative);
  l.active_low = m.Get<bool>("active_low", false);
  m.Finish();
  return l;
}

Rigid3d ParsePose(YamlMap m) {
  if (m.Has("look_at")) {
    const auto eye = m.GetVector("eye_m", 3);
    const auto at = m.GetVector("look_at", 3);
    const auto up = m.Has("up") ? m.GetVector("up", 3) : std::vector<double>{0, 0, 1};
    const Eigen::Vector3d e(eye[0], eye[1], eye[2]), a(at[0], at[1], at[2]), u(up[0], up[1], up[2]);
    if ((a - e).norm() < 1e-9 || (a - e).normalized().cross(u.normalized()).norm() < 1e-6)
      throw m.ErrorAt("look_at", "expected a target away from eye_m and not along up");
    m.Finish();
    return Rigid3d::LookAt(e, a, u);
  }
  const auto q = m.GetVector("rotation_wxyz", 4);
  const auto t = m.GetVector("translation_m", 3);
  Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
  if (std::abs(quat.norm() - 1.0) > 1e-6)
    throw m.ErrorAt("rotation_wxyz",
                    fmt::format("expected a unit quaternion, norm is {}", quat.norm()));
  m.Finish();
  return Rigid3d(quat.normalized(), Eigen::Vector3d(t[0], t[1], t[2]));
}

CameraIntrinsics ParseIntrinsics(YamlMap m, int width, int height) {
  CameraIntrinsics c;
  c.width = width;
  c.height = height;
  c.params[0] = m.Get<double>("fx", Check::kPositive);
  c.params[1] = m.Get<double>("fy", c.params[0], Check::kPositive);
  c.params[2] = m.Get<double>("cx", (width - 1) / 2.0);
  c.params[3] = m.Get<double>("cy", (height - 1) / 2.0);
  const char* dist[5] = {"k1", "k2", "p1", "p2", "k3"};
  for (int i = 0; i < 5; ++i) c.params[4 + i] = m.Get<double>(dist[i], 0.0);
  m.Finish();
  return c;
}

// steps_per_rev and microsteps, from whichever the rig gives: steps_per_rev = full_steps_per_rev
// x microsteps, with microsteps a step mode the Tic has (1, 2, 4, ... 256).
void ParseMicrostepping(YamlMap& m, AxisConfig* a) {
  const bool has_steps = m.Has("steps_per_rev"), has_micro = m.Has("microsteps");
  if (has_steps) a->steps_per_rev = m.Get<double>("steps_per_rev", Check::kPositive);
  if (has_micro) {
    a->microsteps = m.Get<int>("microsteps", Check::kPositive);
    if ((a->microsteps & (a->microsteps - 1)) != 0 || a->microsteps > 256)
      throw m.ErrorAt("microsteps", fmt::format("one of 1, 2, 4, 8, 16, 32, 64, 128, 256 "
                                                "(microsteps per full step), got {}",
                                                a->microsteps));
    if (!has_steps) a->steps_per_rev = a->full_steps_per_rev * a->microsteps;
  } else {
    const double ratio = a->steps_per_rev / a->full_steps_per_rev;
    const int micro = int(std::lround(ratio));
    if (std::abs(ratio - micro) > 1e-9 || micro < 1 || (micro & (micro - 1)) != 0 || micro > 256)
      throw m.ErrorAt("steps_per_rev",
                      fmt::format("a whole number of full steps in a power of two from 1 to 256 "
                                  "microsteps: {} over full_steps_per_rev {} is {:.4g}; give "
                                  "microsteps: (and full_steps_per_rev:) for this axis",
                                  a->steps_per_rev, a->full_steps_per_rev, ratio));
    a->microsteps = micro;
  }
  if (std::abs(a->steps_per_rev - a->full_steps_per_rev * a->microsteps) > 1e-9)
    throw m.ErrorAt(
        "steps_per_rev",
        fmt::format("full_steps_per_rev x microsteps = {} x {} = {}, got {}", a->full_steps_per_rev,
                    a->microsteps, a->full_steps_per_rev * a->microsteps, a->steps_per_rev));
}

void ParseAxis(YamlMap& m, AxisConfig* a, const std::string& default_backend) {
  a->backend = m.Get<std::string>("backend", default_backend);
  RequireOneOf(m, "backend", a->backend, {"tic", "sim"});
  a->address = m.Get<std::string>("address", std::string());
  a->full_steps_per_rev =
      m.Get<double>("full_steps_per_rev", a->full_steps_per_rev, Check::kPositive);
  ParseMicrostepping(m, a);
  a->gear_ratio = m.Get<double>("gear_ratio", a->gear_ratio, Check::kPositive);
  a->direction = m.Get<int>("direction", 1);
  if (a->direction != 1 && a->direction != -1) throw m.ErrorAt("direction", "expected 1 or -1");
  a->speed_deg_s = m.Get<double>("speed_deg_s", a->speed_deg_s, Check::kPositive);
  a->accel_deg_s2 = m.Get<double>("accel_deg_s2", a->accel_deg_s2, Check::kPositive);
  a->tolerance_deg = m.Get<double>("tolerance_deg", a->tolerance_deg, Check::kPositive);
  a->home_switch = m.Get<bool>("home_switch", false);
  a->set_step_mode = m.Get<bool>("set_step_mode", false);
  a->soft_error_response = m.Get<std::string>("soft_error_response", std::string());
  if (!a->soft_error_response.empty())
    RequireOneOf(m, "soft_error_response", a->soft_error_response,
                 {"deenergize", "halt_and_hold", "decel_to_hold"});
  // The Tic's speed unit is a microstep per 10000 s, and it treats speeds 1 to 6 as 0 (Tic
  // user's guide, section 5.1 "Speed"): such a speed would never move the axis.
  const double speed = a->speed_deg_s * a->StepsPerDegree() * 10000.0;
  if (!(speed >= 7) || speed > 500e6)
    throw m.ErrorAt(
        "speed_deg_s",
        fmt::format("a speed the Tic can run: {} deg/s is {:.4g} microsteps per 10000 s, "
                    "and the Tic runs 7 to 500000000 (1 to 6 behave as 0)",
                    a->speed_deg_s, speed));
}

}  // namespace

Eigen::Vector3d LampConfig::PositionInRig(double arm_deg) const {
  const double el = elevation_deg * kDeg, az = (arm_deg + azimuth_deg) * kDeg;
  return distance_m *
         Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
}

Rigid3d Rig::RigFromAcq(int step) const { return RotationAboutZ(turntable.AngleDeg(step) * kDeg); }

Rigid3d Rig::CamFromAcq(int camera, int step) const {
  return cameras.at(camera).cam_from_rig * RigFromAcq(step);
}

Eigen::Vector3d Rig::LampPositionInAcq(int lamp, int arm_position, int step) const {
  return RigFromAcq(step).Inverse() * lamps.at(lamp).PositionInRig(ArmDeg(arm_position));
}

Rig ParseRig(const YAML::Node& root, const std::string& file) {
  YamlMap top(root, file);
  Rig rig;
  rig.source = file;
  std::string default_backend = "sim";
  {
    YamlMap r = top.Map("rig");
    rig.name = r.Get<std::string>("name");
    default_backend = r.Get<std::string>("backend", std::string("sim"));
    RequireOneOf(r, "backend", default_backend, {"sim", "hardware"});
    r.Finish();
  }
  const bool sim = default_backend == "sim";
  std::set<std::string> ids;
  for (YamlMap c : top.MapList("cameras")) {
    CameraConfig cam;
    cam.id = c.Get<std::string>("id");
    if (!ids.insert(cam.id).second)
      throw c.ErrorAt("id", fmt::format("duplicate id \"{}\"", cam.id));
    cam.backend = c.Get<std::string>("backend", std::string(sim ? "sim" : "aravis"));
    RequireOneOf(c, "backend", cam.backend, {"aravis", "sim"});
    cam.address = c.Get<std::string>("address", std::string());
    cam.pixel_format = c.Get<std::string>("pixel_format", cam.pixel_format);
    RequireOneOf(
        c, "pixel_format", cam.pixel_format,
        {"Mono8", "Mono16", "RGB8", "RGB16", "BayerRG8", "BayerGB8", "BayerGR8", "BayerBG8"});
    cam.bit_depth = c.Get<int>("bit_depth", cam.bit_depth, Check::kPositive);
    if (cam.bit_depth > 16) throw c.ErrorAt("bit_depth", "expected at most 16 bits");
    const int w = c.Get<int>("width", Check::kPositive);
    const int h = c.Get<int>("height", Check::kPositive);
    cam.intrinsics = ParseIntrinsics(c.Map("intrinsics"), w, h);
    cam.cam_from_rig = ParsePose(c.Map("cam_from_rig"));
    cam.exposure_min_us = c.Get<double>("exposure_min_us", cam.exposure_min_us, Check::kPositive);
    cam.exposure_max_us = c.Get<double>("exposure_max_us", cam.exposure_max_us, Check::kPositive);
    if (cam.exposure_max_us < cam.exposure_min_us)
      throw c.ErrorAt("exposure_max_us", "expected exposure_max_us >= exposure_min_us");
    cam.readout_s = c.Get<double>("readout_s", cam.readout_s, Check::kNonNegative);
    if (auto t = c.OptionalMap("trigger")) {
      // SFNC TriggerSource for a physical input is Line<n> (Line0, Line1, ...). Of SFNC's
      // TriggerActivation values, RisingEdge and FallingEdge start one exposure per pulse;
      // AnyEdge would start two, and LevelHigh/LevelLow need the line held for the exposure.
      cam.trigger_source = t->Get<std::string>("source", cam.trigger_source);
      if (!std::regex_match(cam.trigger_source, std::regex("Line[0-9]+")))
        throw t->ErrorAt("source",
                         fmt::format("expected the GenICam name of the camera input the line is "
                                     "wired to (Line0, Line1, ...), got \"{}\"",
                                     cam.trigger_source));
      cam.trigger_activation = t->Get<std::string>("activation", cam.trigger_activation);
      RequireOneOf(*t, "activation", cam.trigger_activation, {"RisingEdge", "FallingEdge"});
      cam.trigger = ParseLine(*t, sim ? "sim" : "gpiod");
    }
    c.Finish();
    rig.cameras.push_back(std::move(cam));
  }
  if (rig.cameras.empty()) throw top.ErrorAt("cameras", "expected at least one camera");
  {
    YamlMap t = top.Map("turntable");
    ParseAxis(t, &rig.turntable, sim ? "sim" : "tic");
    rig.turntable.steps = t.Get<int>("steps", Check::kPositive);
    rig.turntable.start_deg = t.Get<double>("start_deg", 0.0);
    t.Finish();
  }
  if (auto a = top.OptionalMap("lamp_arm")) {
    LampArmConfig arm;
    ParseAxis(*a, &arm, sim ? "sim" : "tic");
    if (a->Has("positions")) {
      const int n = a->Get<int>("positions", Check::kPositive);
      for (int i = 0; i < n; ++i) arm.positions_deg.push_back(360.0 * i / n);
    } else {
      arm.positions_deg = a->GetList<double>("positions_deg");
      if (arm.positions_deg.empty())
        throw a->ErrorAt("positions_deg", "expected at least one angle");
    }
    a->Finish();
    rig.lamp_arm = std::move(arm);
  }
  ids.clear();
  for (YamlMap l : top.MapList("lamps")) {
    LampConfig lamp;
    lamp.id = l.Get<std::string>("id");
    if (!ids.insert(lamp.id).second)
      throw l.ErrorAt("id", fmt::format("duplicate id \"{}\"", lamp.id));
    lamp.line = ParseLine(l.Map("line"), sim ? "sim" : "gpiod");
    lamp.elevation_deg = l.Get<double>("elevation_deg");
    if (std::abs(lamp.elevation_deg) > 90) throw l.ErrorAt("elevation_deg", "expected -90..90");
    lamp.azimuth_deg = l.Get<double>("azimuth_deg", 0.0);
    lamp.distance_m = l.Get<double>("distance_m", Check::kPositive);
    l.Finish();
    rig.lamps.push_back(std::move(lamp));
  }
  if (rig.lamps.empty()) throw top.ErrorAt("lamps", "expected at least one lamp");
  if (auto b = top.OptionalMap("backlight")) rig.backlight = ParseLine(*b, sim ? "sim" : "gpiod");
  if (auto t = top.OptionalMap("target")) {
    TargetConfig tc;
    const auto type = t->Get<std::string>("type");
    if (!ParseName(type, &tc.type))
      throw t->ErrorAt(
          "type", fmt::format("expected one of {}, got \"{}\"", NameList<TargetType>(", "), type));
    tc.cols = t->Get<int>("cols", Check::kPositive);
    tc.rows = t->Get<int>("rows", Check::kPositive);
    tc.square_m = t->Get<double>("square_m", Check::kPositive);
    if (tc.type == TargetType::kCharuco) {
      tc.marker_m = t->Get<double>("marker_m", Check::kPositive);
      tc.dictionary = t->Get<std::string>("dictionary");
    }
    t->Finish();
    rig.target = tc;
  }
  if (auto s = top.OptionalMap("mirror_sphere")) {
    MirrorSphereConfig ms;
    ms.radius_m = s->Get<double>("radius_m", Check::kPositive);
    const auto c = s->GetVector("center_m", 3);
    ms.center_m = Eigen::Vector3d(c[0], c[1], c[2]);
    s->Finish();
    rig.mirror_sphere = ms;
  }
  if (top.Has("sim")) {
    if (!sim) throw top.ErrorAt("sim", "a sim section needs rig.backend: sim");
    rig.sim = top.Raw("sim");
  } else {
    top.Raw("sim");
  }
  top.Finish();
  return rig;
}

Rig LoadRig(const fs::path& path) {
  return ParseRig(YamlMap::LoadFile(path.string()), path.string());
}

}  // namespace srf
