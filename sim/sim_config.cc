#include "sim/sim_config.h"

#include <cmath>
#include <random>

#include <fmt/format.h>

#include "core/error.h"
#include "core/yaml_map.h"

namespace srf::sim {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

FaultKind ParseKind(const YAML::Node& n, const std::string& file, const std::string& where) {
  const std::string k = ConvertScalar<std::string>(n, file, where);
  if (k == "timeout") return FaultKind::kTimeout;
  if (k == "drop") return FaultKind::kDrop;
  if (k == "corrupt") return FaultKind::kCorrupt;
  if (k == "late") return FaultKind::kLate;
  throw InputError(file, where,
                   fmt::format("expected timeout, drop, corrupt or late, got \"{}\"", k),
                   n.Mark().line + 1);
}

// A standard normal draw from a seeded stream (splitmix-based, platform-independent).
class Draws {
 public:
  explicit Draws(uint64_t seed) : state_(seed) {}
  double Uniform() { return (MixSeed(state_, ++counter_) >> 11) * 0x1.0p-53; }
  double Normal() {
    const double u = 1.0 - Uniform(), v = Uniform();
    return std::sqrt(-2 * std::log(u)) * std::cos(6.283185307179586 * v);
  }

 private:
  uint64_t state_, counter_ = 0;
};

}  // namespace

bool SimConfig::FaultAt(const std::string& camera_id, int64_t frame, FaultKind* kind) const {
  for (const FaultRule& r : faults)
    if (r.camera.empty() || r.camera == camera_id)
      for (int64_t f : r.frames)
        if (f == frame) {
          *kind = r.kind;
          return true;
        }
  if (random_faults.probability > 0 && !random_faults.kinds.empty()) {
    uint64_t h = MixSeed(random_faults.seed, std::hash<std::string>{}(camera_id));
    h = MixSeed(h, uint64_t(frame));
    if ((h >> 11) * 0x1.0p-53 < random_faults.probability) {
      *kind = random_faults.kinds[MixSeed(h, 1) % random_faults.kinds.size()];
      return true;
    }
  }
  return false;
}

SimConfig ParseSimConfig(const Rig& rig) {
  SimConfig c;
  if (!rig.sim.IsDefined() || rig.sim.IsNull()) return c;
  const std::string file = rig.source.string();
  YamlMap m(rig.sim, file, "sim");
  c.scene = m.Get<std::string>("scene", c.scene);
  c.seed = m.Get<uint64_t>("seed", c.seed);
  c.samples_per_pixel = m.Get<int>("samples_per_pixel", c.samples_per_pixel, Check::kPositive);
  if (c.samples_per_pixel > 1024) throw m.ErrorAt("samples_per_pixel", "expected at most 1024");
  c.realtime = m.Get<bool>("realtime", c.realtime);
  if (auto s = m.OptionalMap("sensor")) {
    SensorConfig& sc = c.sensor;
    sc.electrons_per_radiance_s =
        s->Get<double>("electrons_per_radiance_s", sc.electrons_per_radiance_s, Check::kPositive);
    sc.full_well_e = s->Get<double>("full_well_e", sc.full_well_e, Check::kPositive);
    sc.read_noise_e = s->Get<double>("read_noise_e", sc.read_noise_e, Check::kNonNegative);
    sc.black_level = s->Get<double>("black_level", sc.black_level, Check::kNonNegative);
    sc.shot_noise = s->Get<bool>("shot_noise", sc.shot_noise);
    if (auto r = s->OptionalMap("response")) {
      const std::string type = r->Get<std::string>("type");
      if (type == "linear") {
        sc.response = ResponseKind::kLinear;
      } else if (type == "gamma") {
        sc.response = ResponseKind::kGamma;
        sc.gamma = r->Get<double>("gamma", sc.gamma, Check::kPositive);
      } else if (type == "table") {
        sc.response = ResponseKind::kTable;
        sc.table_x = r->GetList<double>("x");
        sc.table_y = r->GetList<double>("y");
      } else {
        throw r->ErrorAt("type", "expected linear, gamma or table");
      }
      r->Finish();
    }
    if (const std::string err = sc.Check(); !err.empty()) throw m.ErrorAt("sensor", err);
    s->Finish();
  }
  if (auto e = m.OptionalMap("errors")) {
    CalibrationErrors& ce = c.errors;
    ce.rotation_deg = e->Get<double>("rotation_deg", ce.rotation_deg, Check::kNonNegative);
    ce.translation_m = e->Get<double>("translation_m", ce.translation_m, Check::kNonNegative);
    ce.focal_rel = e->Get<double>("focal_rel", ce.focal_rel, Check::kNonNegative);
    ce.principal_px = e->Get<double>("principal_px", ce.principal_px, Check::kNonNegative);
    ce.k1 = e->Get<double>("k1", ce.k1, Check::kNonNegative);
    ce.lamp_deg = e->Get<double>("lamp_deg", ce.lamp_deg, Check::kNonNegative);
    ce.lamp_distance_rel =
        e->Get<double>("lamp_distance_rel", ce.lamp_distance_rel, Check::kNonNegative);
    ce.sphere_center_m = e->Get<double>("sphere_center_m", ce.sphere_center_m, Check::kNonNegative);
    ce.sphere_radius_rel =
        e->Get<double>("sphere_radius_rel", ce.sphere_radius_rel, Check::kNonNegative);
    if (ce.sphere_radius_rel >= 0.5) throw e->ErrorAt("sphere_radius_rel", "expected below 0.5");
    e->Finish();
  }
  if (auto t = m.OptionalMap("target_pose")) {
    TargetPose& tp = c.target_pose;
    tp.tilt_deg = t->Get<double>("tilt_deg", tp.tilt_deg);
    if (tp.tilt_deg < -90 || tp.tilt_deg > 90)
      throw t->ErrorAt("tilt_deg", "expected -90..90 (degrees above the horizontal)");
    tp.yaw_deg = t->Get<double>("yaw_deg", tp.yaw_deg);
    if (t->Has("center_m")) {
      const auto v = t->GetVector("center_m", 3);
      tp.center_m = Eigen::Vector3d(v[0], v[1], v[2]);
    }
    t->Finish();
  }
  c.psf_px = m.Get<double>("psf_px", c.psf_px, Check::kNonNegative);
  if (c.psf_px > 10) throw m.ErrorAt("psf_px", "expected at most 10 pixels");
  c.lamp_radius_m = m.Get<double>("lamp_radius_m", c.lamp_radius_m, Check::kNonNegative);
  c.room_radiance = m.Get<double>("room_radiance", c.room_radiance, Check::kNonNegative);
  c.camera_auto = m.Get<bool>("camera_auto", c.camera_auto);
  c.replay_frames = m.Get<bool>("replay_frames", c.replay_frames);
  std::vector<YamlMap> faults;
  if (m.Has("faults")) faults = m.MapList("faults");
  m.Raw("faults");
  m.Raw("axis_faults");  // the simulated Tics' faults, parsed by sim/devices/register.cc
  for (YamlMap& f : faults) {
    FaultRule r;
    r.camera = f.Get<std::string>("camera", std::string());
    if (!r.camera.empty()) {
      bool known = false;
      for (const auto& cam : rig.cameras) known |= cam.id == r.camera;
      if (!known) throw f.ErrorAt("camera", fmt::format("no camera \"{}\" in the rig", r.camera));
    }
    r.kind = ParseKind(f.Raw("kind"), file, f.KeyPath("kind"));
    for (int v : f.GetList<int>("frames", Check::kNonNegative)) r.frames.push_back(v);
    f.Finish();
    c.faults.push_back(std::move(r));
  }
  if (auto rf = m.OptionalMap("random_faults")) {
    c.random_faults.probability = rf->Get<double>("probability", Check::kNonNegative);
    if (c.random_faults.probability > 1) throw rf->ErrorAt("probability", "expected at most 1");
    c.random_faults.seed = rf->Get<uint64_t>("seed", c.seed);
    const YAML::Node kinds = rf->Raw("kinds");
    if (!kinds.IsSequence() || kinds.size() == 0)
      throw rf->ErrorAt("kinds", "expected a list of timeout, drop, corrupt");
    for (size_t i = 0; i < kinds.size(); ++i)
      c.random_faults.kinds.push_back(
          ParseKind(kinds[i], file, fmt::format("{}[{}]", rf->KeyPath("kinds"), i)));
    rf->Finish();
  }
  m.Finish();
  return c;
}

Rig TrueRig(const Rig& nominal, const SimConfig& config) {
  Rig rig = nominal;
  const CalibrationErrors& e = config.errors;
  Draws draws(MixSeed(config.seed, 0x7275652d726967ull));
  for (CameraConfig& cam : rig.cameras) {
    const Eigen::Vector3d axis =
        Eigen::Vector3d(draws.Normal(), draws.Normal(), draws.Normal()).normalized();
    const double angle = e.rotation_deg * kDeg * draws.Normal();
    const Eigen::Vector3d dt(draws.Normal(), draws.Normal(), draws.Normal());
    const Rigid3d delta(Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis)), e.translation_m * dt);
    cam.cam_from_rig = delta * cam.cam_from_rig;
    auto& p = cam.intrinsics.params;
    const double f = 1 + e.focal_rel * draws.Normal();
    p[0] *= f;
    p[1] *= f * (1 + 0.1 * e.focal_rel * draws.Normal());
    p[2] += e.principal_px * draws.Normal();
    p[3] += e.principal_px * draws.Normal();
    p[4] += e.k1 * draws.Normal();
  }
  for (LampConfig& lamp : rig.lamps) {
    lamp.elevation_deg += e.lamp_deg * draws.Normal();
    lamp.azimuth_deg += e.lamp_deg * draws.Normal();
    lamp.distance_m *= 1 + e.lamp_distance_rel * draws.Normal();
  }
  // Drawn after everything else, so the cameras and lamps of a seed stay as they were.
  if (rig.mirror_sphere) {
    for (int k = 0; k < 3; ++k)
      rig.mirror_sphere->center_m[k] += e.sphere_center_m * draws.Normal();
    rig.mirror_sphere->radius_m *= 1 + e.sphere_radius_rel * draws.Normal();
  }
  return rig;
}

}  // namespace srf::sim
