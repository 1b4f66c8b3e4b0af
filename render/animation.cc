#include "render/animation.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>

#include <fmt/format.h>

#include "core/error.h"
#include "core/fs.h"
#include "core/image.h"
#include "core/yaml_map.h"

namespace srf::render {
namespace {

Eigen::Vector3d Vec(YamlMap& m, const std::string& key, const Eigen::Vector3d& fallback) {
  if (!m.Has(key)) return fallback;
  const std::vector<double> v = m.GetVector(key, 3);
  Eigen::Vector3d x(v[0], v[1], v[2]);
  if (!x.allFinite()) throw m.ErrorAt(key, "three finite numbers");
  return x;
}

// The fields of a light key; a key keeps the previous key's value for what it leaves out.
LightKey ParseLightKey(YamlMap& m, LightType type, const LightKey& previous, bool first) {
  LightKey k = previous;
  k.time_s = first && !m.Has("time_s") ? 0.0 : m.Get<double>("time_s");
  if (type == LightType::kPoint) {
    if (first && !m.Has("position_m")) throw m.ErrorAt("position_m", "a point light's position");
    k.position_m = Vec(m, "position_m", k.position_m);
  } else if (type == LightType::kDirectional) {
    if (first && !m.Has("direction")) throw m.ErrorAt("direction", "the direction to the light");
    k.direction = Vec(m, "direction", k.direction);
    if (!(k.direction.norm() > 0)) throw m.ErrorAt("direction", "a non-zero direction");
    k.direction.normalize();
  } else {
    k.rotation_deg = m.Get<double>("rotation_deg", k.rotation_deg);
  }
  k.color = Vec(m, "color", k.color);
  if ((k.color.array() < 0).any()) throw m.ErrorAt("color", "non-negative linear RGB");
  k.intensity = m.Get<double>("intensity", k.intensity, Check::kNonNegative);
  return k;
}

AnimatedLight ParseLight(YamlMap& m, const fs::path& base) {
  AnimatedLight light;
  const auto type = m.Get<std::string>("type");
  if (type == "point") {
    light.type = LightType::kPoint;
  } else if (type == "directional") {
    light.type = LightType::kDirectional;
  } else if (type == "environment") {
    light.type = LightType::kEnvironment;
  } else {
    throw m.ErrorAt("type", fmt::format("point, directional or environment; got \"{}\"", type));
  }
  light.name = m.KeyPath("");
  if (light.type == LightType::kEnvironment) {
    EnvironmentOptions eo;
    eo.rows = m.Get<int>("rows", eo.rows, Check::kPositive);
    eo.threshold = m.Get<double>("threshold", eo.threshold, Check::kNonNegative);
    if (std::string e = eo.Check(); !e.empty()) throw m.ErrorAt("rows", e);
    const auto name = m.Get<std::string>("file");
    const fs::path path = fs::path(name).is_absolute() ? fs::path(name) : base / name;
    if (!fs::exists(path))
      throw m.ErrorAt("file", fmt::format("an existing EXR, {}", path.string()));
    light.environment = std::make_shared<const EnvironmentSamples>(
        SampleEnvironment(ReadExr(path), eo, path.string()));
  }
  if (m.Has("keys")) {
    std::vector<YamlMap> keys = m.MapList("keys");
    if (keys.empty()) throw m.ErrorAt("keys", "at least one key");
    LightKey prev;
    for (size_t i = 0; i < keys.size(); ++i) {
      LightKey k = ParseLightKey(keys[i], light.type, prev, false);
      if (i > 0 && !(k.time_s > prev.time_s))
        throw keys[i].ErrorAt("time_s", fmt::format("a time after {} s", prev.time_s));
      keys[i].Finish();
      light.keys.push_back(k);
      prev = k;
    }
  } else {
    light.keys.push_back(ParseLightKey(m, light.type, LightKey{}, true));
  }
  return light;
}

}  // namespace

Animation ParseAnimation(const std::string& text, const std::string& file) {
  YamlMap root(YamlMap::LoadString(text, file), file);
  const fs::path base = fs::path(file).parent_path();
  Animation a;
  a.file = file;
  a.fps = root.Get<double>("fps", 24.0, Check::kPositive);
  double last_key = 0;
  if (root.Has("camera")) {
    YamlMap c = root.Map("camera");
    a.camera.view = c.Get<int>("view", 0, Check::kNonNegative);
    a.camera.width = c.Get<int>("width", 0, Check::kPositive);
    a.camera.height = c.Get<int>("height", 0, Check::kPositive);
    if ((a.camera.width == 0) != (a.camera.height == 0))
      throw c.ErrorAt("width", "width and height together");
    if (int64_t(a.camera.width) * a.camera.height > (int64_t(1) << 26))
      throw c.ErrorAt("width", "at most 2^26 pixels");
    a.camera.fov_deg = c.Get<double>("fov_deg", 0.0, Check::kPositive);
    if (a.camera.fov_deg >= 179) throw c.ErrorAt("fov_deg", "a field of view below 179 degrees");
    if (c.Has("keys")) {
      std::vector<YamlMap> keys = c.MapList("keys");
      for (size_t i = 0; i < keys.size(); ++i) {
        CameraKey k;
        k.time_s = keys[i].Get<double>("time_s");
        if (i > 0 && !(k.time_s > a.camera.keys.back().time_s))
          throw keys[i].ErrorAt("time_s", "a time after the previous key's");
        const CameraKey prev = i > 0 ? a.camera.keys.back() : CameraKey{};
        if (i == 0 && !(keys[i].Has("eye_m") && keys[i].Has("look_at_m")))
          throw keys[i].ErrorAt("eye_m", "eye_m and look_at_m in the first key");
        k.eye_m = Vec(keys[i], "eye_m", prev.eye_m);
        k.look_at_m = Vec(keys[i], "look_at_m", prev.look_at_m);
        k.up = Vec(keys[i], "up", prev.up);
        const Eigen::Vector3d fwd = k.look_at_m - k.eye_m;
        if (!(fwd.norm() > 0) || !(fwd.cross(k.up).norm() > 1e-9 * fwd.norm() * k.up.norm()))
          throw keys[i].ErrorAt("look_at_m", "a target away from the eye, not along up");
        keys[i].Finish();
        a.camera.keys.push_back(k);
        last_key = std::max(last_key, k.time_s);
      }
    }
    c.Finish();
  }
  if (root.Has("lights")) {
    LightRig rig;
    for (YamlMap& l : root.MapList("lights")) {
      rig.lights.push_back(ParseLight(l, base));
      l.Finish();
      last_key = std::max(last_key, rig.lights.back().keys.back().time_s);
    }
    a.lights = std::move(rig);
  }
  if (root.Has("warps")) {
    a.warps = ParseWarpStack(root, "warps");
    for (size_t i = 0; i < a.warps.size(); ++i)
      last_key = std::max(last_key, a.warps.layer(i).times_s.back());
  }
  const int fallback = int(std::floor(last_key * a.fps + 0.5)) + 1;
  a.frames = root.Get<int>("frames", fallback, Check::kPositive);
  root.Finish();
  return a;
}

Animation LoadAnimation(const std::string& file) {
  RequireFile(file, "an animation file, configs/anims/*.yaml");
  return ParseAnimation(ReadFile(file), file);
}

CameraIntrinsics LensAtSize(const CameraIntrinsics& k, int width, int height) {
  const double s = double(width) / k.width;
  return CameraIntrinsics::Pinhole(width, height, k.fx() * s, k.fy() * s, (k.cx() + 0.5) * s - 0.5,
                                   (k.cy() + 0.5) * double(height) / k.height - 0.5);
}

FrameCamera Animation::CameraAt(double t, const CalibratedRig& rig) const {
  if (camera.view >= rig.NumViews())
    throw InputError(file, "camera.view",
                     fmt::format("a view of the scan, 0..{}", rig.NumViews() - 1));
  FrameCamera fc;
  fc.intrinsics = rig.Intrinsics(camera.view);
  fc.cam_from_object = rig.cam_from_acq[camera.view];
  CameraIntrinsics& k = fc.intrinsics;
  if (camera.width > 0 && (camera.width != k.width || camera.height != k.height))
    k = LensAtSize(k, camera.width, camera.height);  // the view's lens at another resolution
  if (camera.fov_deg > 0) {
    const double f = 0.5 * k.width / std::tan(0.5 * camera.fov_deg * std::numbers::pi / 180);
    k = CameraIntrinsics::Pinhole(k.width, k.height, f, f, 0.5 * (k.width - 1),
                                  0.5 * (k.height - 1));
  }
  if (!camera.keys.empty()) {
    const auto& keys = camera.keys;
    CameraKey c = keys.front();
    if (t >= keys.back().time_s) {
      c = keys.back();
    } else if (t > keys.front().time_s) {
      size_t i = 1;
      while (keys[i].time_s < t) ++i;
      const double s = (t - keys[i - 1].time_s) / (keys[i].time_s - keys[i - 1].time_s);
      c.eye_m = (1 - s) * keys[i - 1].eye_m + s * keys[i].eye_m;
      c.look_at_m = (1 - s) * keys[i - 1].look_at_m + s * keys[i].look_at_m;
      c.up = (1 - s) * keys[i - 1].up + s * keys[i].up;
    }
    fc.cam_from_object = Rigid3d::LookAt(c.eye_m, c.look_at_m, c.up);
  }
  return fc;
}

LightRig Animation::Lights(const CalibratedRig& rig) const {
  if (lights) return *lights;
  if (camera.view >= rig.NumViews())
    throw InputError(file, "camera.view",
                     fmt::format("a view of the scan, 0..{}", rig.NumViews() - 1));
  AnimatedLight l;
  LightKey k;
  const Eigen::Vector3d lamp = rig.lamp_in_acq[rig.StepOfView(camera.view)][0];
  if (rig.lamp_model == LampModel::kNear) {
    l.type = LightType::kPoint;
    k.position_m = lamp;
  } else {
    l.type = LightType::kDirectional;
    k.direction = lamp.normalized();
  }
  l.keys.push_back(k);
  l.name = "default light (capture lamp 0)";
  LightRig r;
  r.lights.push_back(l);
  return r;
}

bool Animation::WarpStillBetween(double a, double b) const {
  if (a > b) std::swap(a, b);
  for (size_t i = 0; i < warps.size(); ++i) {
    const std::vector<double>& t = warps.layer(i).times_s;
    if (t.size() <= 1 || b <= t.front() || a >= t.back()) continue;
    if (a != b) return false;
  }
  return true;
}

bool Animation::CameraStillBetween(double a, double b) const {
  if (a > b) std::swap(a, b);
  const auto& k = camera.keys;
  return a == b || k.size() <= 1 || b <= k.front().time_s || a >= k.back().time_s;
}

FrameSpec Animation::Frame(double t, double previous, const CalibratedRig& rig,
                           const LightRig& light_rig) const {
  FrameSpec f;
  f.time_s = t;
  f.warp = warps.At(t);
  f.camera = CameraAt(t, rig);
  f.lights = light_rig.At(t);
  if (previous >= 0) {
    f.warp_still = WarpStillBetween(previous, t);
    f.all_still =
        f.warp_still && CameraStillBetween(previous, t) && light_rig.StillBetween(previous, t);
  }
  return f;
}

}  // namespace srf::render
