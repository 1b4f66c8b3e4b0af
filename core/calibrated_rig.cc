#include "core/calibrated_rig.h"

#include <cmath>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/error.h"

namespace srf {

namespace {

using nlohmann::json;

bool Finite(const Eigen::Vector3d& v) { return v.allFinite(); }

// Reads a JSON number array of exactly n finite entries.
std::vector<double> Numbers(const json& j, size_t n, const std::string& file,
                            const std::string& field) {
  if (!j.is_array() || j.size() != n)
    throw InputError(file, field, fmt::format("expected an array of {} numbers", n));
  std::vector<double> out(n);
  for (size_t i = 0; i < n; ++i) {
    if (!j[i].is_number()) throw InputError(file, field, "expected numbers");
    out[i] = j[i].get<double>();
    if (!std::isfinite(out[i])) throw InputError(file, field, "expected finite numbers");
  }
  return out;
}

const json& Member(const json& j, const char* key, const std::string& file,
                   const std::string& where) {
  if (!j.is_object() || !j.contains(key))
    throw InputError(file, where.empty() ? key : where + "." + key, "expected this key");
  return j.at(key);
}

int Int(const json& j, const char* key, const std::string& file, const std::string& where, int lo,
        int hi) {
  const json& v = Member(j, key, file, where);
  const std::string field = where.empty() ? key : where + "." + key;
  if (!v.is_number_integer()) throw InputError(file, field, "expected an integer");
  const int64_t x = v.get<int64_t>();
  if (x < lo || x > hi) throw InputError(file, field, fmt::format("expected {}..{}", lo, hi));
  return int(x);
}

json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

}  // namespace

Eigen::Vector3d CalibratedRig::LampDirection(int step, int d, const Eigen::Vector3d& p) const {
  const Eigen::Vector3d& l = lamp_in_acq[step][d];
  if (lamp_model == LampModel::kDistant) return l;
  const Eigen::Vector3d to = l - p;
  const double n = to.norm();
  return n > 0 ? Eigen::Vector3d(to / n) : Eigen::Vector3d::UnitZ();
}

CalibratedRig CalibratedRig::FromRig(const Rig& rig) {
  CalibratedRig c;
  for (const CameraConfig& cam : rig.cameras) c.cameras.push_back({cam.id, cam.intrinsics});
  c.steps = rig.turntable.steps;
  for (int s = 0; s < c.steps; ++s) c.table_deg.push_back(rig.turntable.AngleDeg(s));
  for (int s = 0; s < c.steps; ++s)
    for (int k = 0; k < c.NumCameras(); ++k) c.cam_from_acq.push_back(rig.CamFromAcq(k, s));
  c.lamps_per_position = int(rig.lamps.size());
  c.arm_positions = rig.NumArmPositions();
  c.lamp_model = LampModel::kNear;
  c.lamp_in_acq.resize(c.steps);
  for (int s = 0; s < c.steps; ++s)
    for (int a = 0; a < c.arm_positions; ++a)
      for (int j = 0; j < c.lamps_per_position; ++j)
        c.lamp_in_acq[s].push_back(rig.LampPositionInAcq(j, a, s));
  return c;
}

std::string CalibratedRig::Check() const {
  if (cameras.empty()) return "no cameras";
  if (steps <= 0) return "no table steps";
  if (int(table_deg.size()) != steps) return "table_deg has not one angle per step";
  if (int(cam_from_acq.size()) != NumViews()) return "cam_from_acq has not one pose per view";
  if (lamps_per_position < 0 || arm_positions < 0) return "negative lamp counts";
  if (int(lamp_in_acq.size()) != steps) return "lamps have not one set per table step";
  for (const auto& cam : cameras) {
    if (cam.intrinsics.width <= 0 || cam.intrinsics.height <= 0)
      return fmt::format("camera {}: image size not positive", cam.id);
    for (double p : cam.intrinsics.params)
      if (!std::isfinite(p)) return fmt::format("camera {}: non-finite intrinsics", cam.id);
    if (cam.intrinsics.fx() <= 0 || cam.intrinsics.fy() <= 0)
      return fmt::format("camera {}: focal length not positive", cam.id);
  }
  for (double a : table_deg)
    if (!std::isfinite(a)) return "non-finite table angle";
  for (const Rigid3d& t : cam_from_acq)
    if (!t.rotation.coeffs().allFinite() || !t.translation.allFinite() ||
        std::abs(t.rotation.norm() - 1) > 1e-6)
      return "a view pose is not a finite rigid transform";
  for (const auto& set : lamp_in_acq) {
    if (int(set.size()) != NumLampDirections()) return "a step has not one entry per lamp";
    for (const Eigen::Vector3d& l : set) {
      if (!Finite(l)) return "non-finite lamp";
      if (lamp_model == LampModel::kDistant && std::abs(l.norm() - 1) > 1e-6)
        return "a distant lamp's direction is not a unit vector";
    }
  }
  return "";
}

std::string CalibratedRigToJson(const CalibratedRig& rig) {
  json j;
  j["format"] = "srfkit-calibrated-rig";
  j["format_version"] = kCalibratedRigFormatVersion;
  json cams = json::array();
  for (const CalibratedCamera& c : rig.cameras) {
    const CameraIntrinsics& k = c.intrinsics;
    cams.push_back({{"id", c.id},
                    {"width", k.width},
                    {"height", k.height},
                    {"params", std::vector<double>(k.params.begin(), k.params.end())}});
  }
  j["cameras"] = cams;
  j["steps"] = rig.steps;
  j["table_deg"] = rig.table_deg;
  json views = json::array();
  for (int v = 0; v < rig.NumViews(); ++v) {
    const Rigid3d& t = rig.cam_from_acq[v];
    views.push_back({{"camera", rig.CameraOfView(v)},
                     {"step", rig.StepOfView(v)},
                     {"rotation_wxyz", json::array({t.rotation.w(), t.rotation.x(), t.rotation.y(),
                                                    t.rotation.z()})},
                     {"translation_m", Vec(t.translation)}});
  }
  j["views"] = views;
  j["lamps_per_position"] = rig.lamps_per_position;
  j["arm_positions"] = rig.arm_positions;
  j["lamp_model"] = NameOf(rig.lamp_model);
  json lamps = json::array();
  for (const auto& set : rig.lamp_in_acq) {
    json row = json::array();
    for (const Eigen::Vector3d& l : set) row.push_back(Vec(l));
    lamps.push_back(row);
  }
  j["lamp_in_acq"] = lamps;
  // nlohmann prints doubles with 17 significant digits, enough to read back the same bits.
  return j.dump(1) + "\n";
}

CalibratedRig CalibratedRigFromJson(const std::string& text, const std::string& file) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for a number overflow
    throw InputError(file, "", fmt::format("expected JSON ({})", e.what()));
  }
  if (!j.is_object() || !j.contains("format") || j["format"] != "srfkit-calibrated-rig")
    throw InputError(file, "format", "expected \"srfkit-calibrated-rig\"");
  const int version = Int(j, "format_version", file, "", 1, 1 << 20);
  if (version > kCalibratedRigFormatVersion)
    throw InputError(file, "format_version",
                     fmt::format("expected at most {} (written by a newer srfkit)",
                                 kCalibratedRigFormatVersion));
  CalibratedRig rig;
  const json& cams = Member(j, "cameras", file, "");
  if (!cams.is_array() || cams.empty() || cams.size() > 4096)
    throw InputError(file, "cameras", "expected an array of 1..4096 cameras");
  for (size_t i = 0; i < cams.size(); ++i) {
    const std::string where = fmt::format("cameras[{}]", i);
    CalibratedCamera c;
    const json& id = Member(cams[i], "id", file, where);
    if (!id.is_string()) throw InputError(file, where + ".id", "expected a string");
    c.id = id.get<std::string>();
    c.intrinsics.width = Int(cams[i], "width", file, where, 1, 65536);
    c.intrinsics.height = Int(cams[i], "height", file, where, 1, 65536);
    const std::vector<double> p =
        Numbers(Member(cams[i], "params", file, where), kCameraNumParams, file, where + ".params");
    std::copy(p.begin(), p.end(), c.intrinsics.params.begin());
    rig.cameras.push_back(c);
  }
  rig.steps = Int(j, "steps", file, "", 1, 1 << 16);
  rig.table_deg = Numbers(Member(j, "table_deg", file, ""), rig.steps, file, "table_deg");
  const json& views = Member(j, "views", file, "");
  if (!views.is_array() || int64_t(views.size()) != int64_t(rig.steps) * rig.NumCameras())
    throw InputError(file, "views", "expected one entry per view (steps × cameras)");
  for (int v = 0; v < int(views.size()); ++v) {
    const std::string where = fmt::format("views[{}]", v);
    if (Int(views[v], "camera", file, where, 0, rig.NumCameras() - 1) != rig.CameraOfView(v) ||
        Int(views[v], "step", file, where, 0, rig.steps - 1) != rig.StepOfView(v))
      throw InputError(file, where, "expected views in the order step × cameras + camera");
    const std::vector<double> q =
        Numbers(Member(views[v], "rotation_wxyz", file, where), 4, file, where + ".rotation_wxyz");
    const std::vector<double> t =
        Numbers(Member(views[v], "translation_m", file, where), 3, file, where + ".translation_m");
    Eigen::Quaterniond rot(q[0], q[1], q[2], q[3]);
    if (std::abs(rot.norm() - 1) > 1e-6)
      throw InputError(file, where + ".rotation_wxyz", "expected a unit quaternion");
    // Written unit quaternions read back bit for bit; others are normalised.
    if (std::abs(rot.norm() - 1) > 1e-12) rot.normalize();
    rig.cam_from_acq.emplace_back(rot, Eigen::Vector3d(t[0], t[1], t[2]));
  }
  rig.lamps_per_position = Int(j, "lamps_per_position", file, "", 0, 4096);
  rig.arm_positions = Int(j, "arm_positions", file, "", 0, 4096);
  const json& model = Member(j, "lamp_model", file, "");
  if (!model.is_string() || !ParseName(model.get<std::string>(), &rig.lamp_model))
    throw InputError(file, "lamp_model", "expected " + NameList<LampModel>());
  const json& lamps = Member(j, "lamp_in_acq", file, "");
  if (!lamps.is_array() || int(lamps.size()) != rig.steps)
    throw InputError(file, "lamp_in_acq", "expected one list per table step");
  const size_t per_step = size_t(rig.lamps_per_position) * size_t(rig.arm_positions);
  for (int s = 0; s < rig.steps; ++s) {
    const std::string where = fmt::format("lamp_in_acq[{}]", s);
    if (!lamps[s].is_array() || lamps[s].size() != per_step)
      throw InputError(file, where, fmt::format("expected {} lamps", per_step));
    std::vector<Eigen::Vector3d> set;
    for (size_t d = 0; d < per_step; ++d) {
      const std::vector<double> l = Numbers(lamps[s][d], 3, file, fmt::format("{}[{}]", where, d));
      set.emplace_back(l[0], l[1], l[2]);
    }
    rig.lamp_in_acq.push_back(std::move(set));
  }
  if (const std::string problem = rig.Check(); !problem.empty())
    throw InputError(file, "", "expected a consistent calibrated rig: " + problem);
  return rig;
}

CalibratedRig LoadCalibratedRig(const fs::path& path) {
  if (!fs::exists(path))
    throw InputError(path.string(), "",
                     "expected the calibrated rig; run `srf calibrate SCAN` first");
  return CalibratedRigFromJson(ReadFile(path), path.string());
}

}  // namespace srf
