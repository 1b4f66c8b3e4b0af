#include "view/view_scene.h"

#include <chrono>
#include <cmath>
#include <numbers>

#include <unistd.h>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/check.h"
#include "core/enum_names.h"
#include "core/error.h"
#include "core/image.h"
#include "core/options.h"
#include "render/render_stage.h"
#include "scan/scan_folder.h"

namespace srf::view {
namespace {

using render::FrameSpec;
using render::LightSample;
using render::RenderOptions;

constexpr double kDeg = std::numbers::pi / 180;
constexpr int kJpegQuality = 85;
constexpr size_t kMaxRenderers = 4;

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

template <typename E>
std::vector<std::string> Names() {
  std::vector<std::string> names;
  for (const auto& n : NamesOf(E{})) names.emplace_back(n.name);
  return names;
}

// An orbit camera (eye, look-at on the view axis at the object's depth, up, horizontal field of
// view) of a frame camera.
ViewCamera OrbitCamera(const render::FrameCamera& c, const Eigen::Vector3d& centre) {
  const Eigen::Matrix3d r = c.cam_from_object.RotationMatrix();
  ViewCamera v;
  v.eye_m = c.cam_from_object.Center();
  const Eigen::Vector3d forward = r.row(2).transpose();
  const double depth = std::max(1e-3, (centre - v.eye_m).dot(forward));
  v.look_at_m = v.eye_m + depth * forward;
  v.up = -r.row(1).transpose();
  v.fov_deg = 2 * std::atan(0.5 * c.intrinsics.width / c.intrinsics.fx()) / kDeg;
  return v;
}

std::string Vec(const Eigen::Vector3d& v) { return fmt::format("[{}, {}, {}]", v[0], v[1], v[2]); }
nlohmann::json JsonVec(const Eigen::Vector3d& v) {
  return nlohmann::json::array({v[0], v[1], v[2]});
}

std::string EncodeImage(const cv::Mat& srgb, bool jpeg) {
  std::vector<uchar> bytes;
  const std::vector<int> params =
      jpeg ? std::vector<int>{cv::IMWRITE_JPEG_QUALITY, kJpegQuality} : std::vector<int>{};
  if (!cv::imencode(jpeg ? ".jpg" : ".png", srgb, bytes, params))
    throw RuntimeError(fmt::format("srf view: {} encoding failed", jpeg ? "JPEG" : "PNG"));
  return std::string(bytes.begin(), bytes.end());
}

// Radiance of a built-in map in direction (θ from +z, φ about +z from +x), before scaling.
Eigen::Vector3d MapRadiance(const std::string& name, double theta, double phi) {
  const double elevation = std::numbers::pi / 2 - theta;
  const auto near = [&](double t0, double p0, double width) {
    const double d = std::acos(std::clamp(
        std::sin(theta) * std::sin(t0) * std::cos(phi - p0) + std::cos(theta) * std::cos(t0), -1.0,
        1.0));
    return d < width ? 1.0 : 0.0;
  };
  if (name == "sky") {
    if (elevation < 0) return {0.05, 0.045, 0.04};
    const double h = std::exp(-elevation / 0.3);
    return Eigen::Vector3d(0.25, 0.45, 0.9) * (1 - h) + Eigen::Vector3d(0.9, 0.9, 0.95) * h +
           Eigen::Vector3d(60, 55, 45) * near(50 * kDeg, 60 * kDeg, 3 * kDeg);
  }
  if (name == "studio") {
    const double box =
        near(60 * kDeg, 45 * kDeg, 14 * kDeg) + near(70 * kDeg, 225 * kDeg, 14 * kDeg);
    return Eigen::Vector3d::Constant(0.01) + Eigen::Vector3d(4, 4, 3.8) * box +
           Eigen::Vector3d(2, 2, 2) * near(0, 0, 15 * kDeg);
  }
  // sunset
  if (elevation < 0) return {0.03, 0.02, 0.02};
  const double h = std::exp(-elevation / 0.15);
  return Eigen::Vector3d(0.08, 0.1, 0.3) * (1 - h) + Eigen::Vector3d(1.4, 0.55, 0.2) * h +
         Eigen::Vector3d(40, 18, 6) * near(86 * kDeg, 270 * kDeg, 3 * kDeg);
}

}  // namespace

Image BuiltInEnvironment(const std::string& name) {
  CHECK_MSG(name == "sky" || name == "studio" || name == "sunset", "no built-in map {}", name);
  const int h = 64, w = 128;
  Image map(w, h, 3);
  double total = 0;
  for (int y = 0; y < h; ++y) {
    const double t0 = std::numbers::pi * y / h, t1 = std::numbers::pi * (y + 1) / h;
    const double solid = 2 * std::numbers::pi / w * (std::cos(t0) - std::cos(t1));
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3d l =
          MapRadiance(name, std::numbers::pi * (y + 0.5) / h, 2 * std::numbers::pi * (x + 0.5) / w);
      for (int c = 0; c < 3; ++c) map.at(x, y, c) = float(l[c]);
      total += render::Luminance(l) * solid;
    }
  }
  for (float& v : map.data) v = float(v / total);
  return map;
}

ViewScene::ViewScene(const fs::path& scan, const std::string& animation)
    : scan_(scan),
      animation_name_(animation.empty() ? "" : fs::path(animation).filename().string()) {
  ScanFolder::Open(scan);  // a scan folder, or an InputError saying so
  if (animation.empty())
    animation_.file = "<the default animation>";
  else
    animation_ = render::LoadAnimation(animation);
  scene_ = render::LoadRenderScene(scan, {});
  lights_ = animation_.Lights(scene_.rig);
  exposure_ = render::AutoExposure(scan);
  for (const char* name : {"sky", "studio", "sunset"})
    environments_[name] = std::make_shared<const render::EnvironmentSamples>(
        render::SampleEnvironment(BuiltInEnvironment(name), {}, name));
  limits_.duration_s = animation_.TimeOfFrame(std::max(0, animation_.frames - 1));
  limits_.warp_layers = int(animation_.warps.size());
  limits_.environments = {"none", "sky", "studio", "sunset"};
  limits_.presets = Names<render::RenderPreset>();
  limits_.modes = Names<render::RenderMode>();
  const render::FrameCamera c0 = animation_.CameraAt(0, scene_.rig);
  initial_.width = c0.intrinsics.width;
  initial_.height = c0.intrinsics.height;
  initial_.warp_amounts.assign(animation_.warps.size(), 1.0);
  initial_.exposure = exposure_;
  if (initial_.width < kMinSide || initial_.width > kMaxSide || initial_.height < kMinSide ||
      initial_.height > kMaxSide)
    throw InputError(animation.empty() ? scan.string() : animation, "camera.width",
                     fmt::format("an image of {}..{} pixels a side for srf view, got {} x {}",
                                 kMinSide, kMaxSide, initial_.width, initial_.height));
  scene_json_ = MakeSceneJson();
}

ViewScene::~ViewScene() = default;

std::string ViewScene::MakeSceneJson() const {
  double radius = 0;
  for (int64_t i = 0; i < scene_.surfels.size(); ++i)
    radius = std::max(radius, (scene_.surfels.p0.col(i) - scene_.centre).norm());
  const ViewCamera cam = OrbitCamera(animation_.CameraAt(0, scene_.rig), scene_.centre);
  nlohmann::json lights = nlohmann::json::array();
  for (const LightSample& l : lights_.At(0)) {
    if (!l.point) continue;
    const double m = l.rgb.maxCoeff();
    lights.push_back({{"position_m", JsonVec(l.position_or_direction)},
                      {"color", JsonVec(m > 0 ? Eigen::Vector3d(l.rgb / m) : l.rgb)},
                      {"intensity", m}});
  }
  nlohmann::json warps = nlohmann::json::array();
  const Warp at_start = animation_.warps.At(0);  // steps() refers into it: keep it alive
  for (const WarpStep& s : at_start.steps()) warps.push_back({{"type", WarpTypeName(s)}});
  const nlohmann::json j = {
      {"scan", fs::absolute(scan_).lexically_normal().filename().string()},
      {"animation", animation_name_},
      {"fps", animation_.fps},
      {"frames", animation_.frames},
      {"duration_s", limits_.duration_s},
      {"width", initial_.width},
      {"height", initial_.height},
      {"camera",
       {{"eye_m", JsonVec(cam.eye_m)},
        {"look_at_m", JsonVec(cam.look_at_m)},
        {"up", JsonVec(cam.up)},
        {"fov_deg", cam.fov_deg}}},
      {"centre_m", JsonVec(scene_.centre)},
      {"radius_m", radius},
      {"lights", lights},
      {"warps", warps},
      {"environments", limits_.environments},
      {"presets", limits_.presets},
      {"modes", limits_.modes},
      {"exposure", exposure_},
      {"limits", {{"max_side", kMaxSide}, {"max_lights", kMaxLights}, {"max_k", kMaxK}}},
      {"state", nlohmann::json::parse(ViewStateToJson(initial_))}};
  return j.dump();
}

FrameSpec ViewScene::Spec(const ViewState& s, int width, int height) const {
  FrameSpec f;
  f.time_s = s.time_s;
  f.warp = animation_.warps.At(s.time_s, s.warp_amounts);
  if (s.camera) {
    const double fx = 0.5 * width / std::tan(0.5 * s.camera->fov_deg * kDeg);
    f.camera.intrinsics =
        CameraIntrinsics::Pinhole(width, height, fx, fx, 0.5 * (width - 1), 0.5 * (height - 1));
    f.camera.cam_from_object = Rigid3d::LookAt(s.camera->eye_m, s.camera->look_at_m, s.camera->up);
  } else {
    f.camera = animation_.CameraAt(s.time_s, scene_.rig);
    CameraIntrinsics& k = f.camera.intrinsics;
    if (width != k.width || height != k.height) k = render::LensAtSize(k, width, height);
  }
  if (s.lights) {
    for (const ViewLight& l : *s.lights)
      if (l.intensity > 0 && l.color.maxCoeff() > 0)
        f.lights.push_back({true, l.position_m, l.color * l.intensity});
  } else {
    f.lights = lights_.At(s.time_s);
  }
  if (s.environment.name != "none" && s.environment.intensity > 0) {
    render::AnimatedLight env;
    env.type = render::LightType::kEnvironment;
    env.environment = environments_.at(s.environment.name);
    render::LightKey key;
    key.rotation_deg = s.environment.rotation_deg;
    key.intensity = s.environment.intensity;
    env.keys.push_back(key);
    env.name = s.environment.name;
    render::LightRig rig;
    rig.lights.push_back(std::move(env));
    for (const LightSample& l : rig.At(0)) f.lights.push_back(l);
  }
  return f;
}

RenderOptions ViewScene::Options(const ViewState& s, Quality quality) const {
  RenderOptions o;
  RenderOptions::FromPreset(quality == Quality::kDraft
                                ? render::RenderPreset::kFast
                                : EnumFromName<render::RenderPreset>(s.preset, "<state>", "preset"),
                            &o);
  if (s.k_views > 0) o.k_views = s.k_views;
  if (s.k_lamps > 0) o.k_lamps = s.k_lamps;
  o.mode = EnumFromName<render::RenderMode>(s.mode, "<state>", "mode");
  if (const std::string e = o.Check(); !e.empty()) throw InputError("<state>", "", e);
  return o;
}

render::FrameRenderer& ViewScene::RendererFor(const RenderOptions& options) {
  const std::string key = OptionsToJson(options).dump();
  for (size_t i = 0; i < renderers_.size(); ++i)
    if (renderers_[i].first == key) {
      std::rotate(renderers_.begin() + i, renderers_.begin() + i + 1, renderers_.end());
      return *renderers_.back().second;
    }
  if (renderers_.size() >= kMaxRenderers) renderers_.erase(renderers_.begin());
  renderers_.emplace_back(key, std::make_unique<render::FrameRenderer>(scene_, options));
  return *renderers_.back().second;
}

Image ViewScene::RenderImage(const ViewState& s, Quality quality, render::FrameStats* stats) {
  const std::array<int, 2> size =
      quality == Quality::kDraft ? DraftSize(s.width, s.height) : std::array{s.width, s.height};
  const RenderOptions options = Options(s, quality);
  const FrameSpec spec = Spec(s, size[0], size[1]);
  Image image;
  *stats = RendererFor(options).Render(spec, &image);
  return image;
}

EncodedFrame ViewScene::Render(const ViewState& s, Quality quality) {
  const auto start = std::chrono::steady_clock::now();
  render::FrameStats stats;
  const Image image = RenderImage(s, quality, &stats);
  EncodedFrame f;
  f.render_s = Seconds(start);
  const auto encode = std::chrono::steady_clock::now();
  const bool jpeg = quality == Quality::kDraft;
  f.bytes = EncodeImage(TonemapToSrgb8(image, s.exposure), jpeg);
  f.encode_s = Seconds(encode);
  f.format = jpeg ? "jpeg" : "png";
  f.width = image.width;
  f.height = image.height;
  f.visible_surfels = stats.visible;
  f.lights = int(stats.lights);
  return f;
}

std::string ViewScene::Still(const ViewState& s, StillFormat format) {
  render::FrameStats stats;
  Image image = RenderImage(s, Quality::kFull, &stats);
  if (format == StillFormat::kPng) return EncodeImage(TonemapToSrgb8(image, s.exposure), false);
  image.metadata["srf.source"] = "srf view";
  image.metadata["srf.time_s"] = fmt::format("{}", s.time_s);
  // OpenEXR writes files: a private temporary one, read back and removed.
  const fs::path tmp = fs::temp_directory_path() /
                       fmt::format("srf_view_{}_{}.exr", ::getpid(), MakeToken().substr(0, 8));
  WriteExr(tmp, image);
  std::string bytes = ReadFile(tmp.string());
  fs::remove(tmp);
  return bytes;
}

std::string ViewScene::Key(const ViewState& s) {
  const FrameSpec spec = Spec(s, s.width, s.height);
  std::string y = fmt::format(
      "# An animation key saved by srf view: scan {}, animation {}, at {} s.\n"
      "# Render it with: srf render SCAN --anim key.yaml --frame 0 --out DIR\n"
      "fps: {}\nframes: 1\ncamera:\n",
      fs::absolute(scan_).lexically_normal().filename().string(),
      animation_name_.empty() ? "(default)" : animation_name_, s.time_s, animation_.fps);
  const ViewCamera c = s.camera ? *s.camera : OrbitCamera(spec.camera, scene_.centre);
  if (s.camera) {
    y += fmt::format("  width: {}\n  height: {}\n  fov_deg: {}\n", s.width, s.height, c.fov_deg);
  } else {
    y += fmt::format("  view: {}\n  width: {}\n  height: {}\n", animation_.camera.view, s.width,
                     s.height);
    if (animation_.camera.fov_deg > 0)
      y += fmt::format("  fov_deg: {}\n", animation_.camera.fov_deg);
  }
  y += fmt::format("  keys:\n    - {{time_s: 0, eye_m: {}, look_at_m: {}, up: {}}}\n", Vec(c.eye_m),
                   Vec(c.look_at_m), Vec(c.up));
  // Every light of the frame, environments as their directional samples.
  y += spec.lights.empty() ? "lights: []\n" : "lights:\n";
  for (const LightSample& l : spec.lights)
    y += l.point
             ? fmt::format("  - {{type: point, position_m: {}, color: {}, intensity: 1}}\n",
                           Vec(l.position_or_direction), Vec(l.rgb))
             : fmt::format("  - {{type: directional, direction: {}, color: {}, intensity: 1}}\n",
                           Vec(l.position_or_direction), Vec(l.rgb));
  y += spec.warp.steps().empty() ? "warps: []\n" : "warps:\n";
  for (const WarpStep& w : spec.warp.steps()) y += "  - " + WarpStepToYaml(w) + "\n";
  return y;
}

}  // namespace srf::view
