#include "sim/sim_world.h"

#include <cmath>

#include <fmt/format.h>

#include "core/error.h"
#include "sim/calib_objects.h"

namespace srf::sim {
namespace {
constexpr double kDeg = 3.14159265358979323846 / 180.0;
}

SimWorld::SimWorld(Rig nominal_rig, SimConfig config, Scene scene, int cache_views)
    : nominal_(std::move(nominal_rig)),
      config_(std::move(config)),
      scene_(std::make_unique<Scene>(std::move(scene))) {
  true_ = TrueRig(nominal_, config_);
  TracerOptions opt;
  opt.samples_per_pixel = config_.samples_per_pixel;
  opt.lamp_radius_m = config_.lamp_radius_m;  // the lamps as glass reflects them
  tracer_ = std::make_unique<Tracer>(*scene_, opt);
  capacity_ =
      cache_views > 0 ? size_t(cache_views) : 2 * std::max<size_t>(1, nominal_.cameras.size());
}

std::unique_ptr<SimWorld> SimWorld::FromRig(const Rig& rig, const std::string& scene_override) {
  SimConfig config = ParseSimConfig(rig);
  if (!scene_override.empty()) config.scene = scene_override;
  const fs::path scene_path = ResolveScenePath(config.scene, rig.source);
  return std::make_unique<SimWorld>(rig, config, LoadScene(scene_path));
}

Sensor SimWorld::MakeSensor(int camera) const {
  const CameraConfig& c = true_.cameras.at(camera);
  PixelFormatInfo f;
  if (!ParsePixelFormat(c.pixel_format, &f))
    throw InputError(true_.source.string(), fmt::format("cameras[{}].pixel_format", camera),
                     fmt::format("the simulator cannot produce \"{}\"", c.pixel_format));
  return Sensor(config_.sensor, std::min(c.bit_depth, f.container_bits));
}

Rigid3d SimWorld::CamFromAcq(int camera, double table_deg) const {
  return true_.cameras.at(camera).cam_from_rig * RotationAboutZ(table_deg * kDeg);
}

Eigen::Vector3d SimWorld::LampInAcq(int lamp, double arm_deg, double table_deg) const {
  return RotationAboutZ(table_deg * kDeg).Inverse() * true_.lamps.at(lamp).PositionInRig(arm_deg);
}

std::shared_ptr<const ViewGeometry> SimWorld::View(int camera, double table_deg) {
  {
    std::lock_guard lock(mu_);
    for (auto it = cache_.begin(); it != cache_.end(); ++it)
      if (it->camera == camera && std::abs(it->table_deg - table_deg) < 1e-9) {
        cache_.splice(cache_.begin(), cache_, it);
        return cache_.front().view;
      }
  }
  // Traced outside the lock: two cameras may trace at once (each trace is itself parallel).
  auto view = std::make_shared<ViewGeometry>();
  tracer_->TraceView(true_.cameras.at(camera).intrinsics, CamFromAcq(camera, table_deg),
                     view.get());
  std::lock_guard lock(mu_);
  cache_.push_front({camera, table_deg, view});
  while (cache_.size() > capacity_) cache_.pop_back();
  return view;
}

Image SimWorld::Render(int camera, const WorldSnapshot& s, Image* alpha) {
  const CameraIntrinsics& in = true_.cameras.at(camera).intrinsics;
  Image img(in.width, in.height, 3);
  const Eigen::Vector3f background =
      s.backlight_on ? scene_->backlight_radiance : scene_->backdrop_radiance;
  if (s.content == hw::TableContent::kTarget || s.content == hw::TableContent::kMirrorSphere) {
    // Lamps in acq (the target and the sphere stand on the table, as the object does).
    std::vector<LampLight> lamps;
    for (size_t j = 0; j < s.lamps_on.size() && j < true_.lamps.size(); ++j)
      if (s.lamps_on[j])
        lamps.push_back({LampInAcq(int(j), s.arm_deg, s.table_deg), scene_->lamp_intensity});
    if (alpha) *alpha = Image(in.width, in.height, 1);
    if (s.content == hw::TableContent::kTarget) {
      if (!true_.target)
        throw InputError(true_.source.string(), "target", "a calibration target to render");
      return RenderTarget(in, CamFromAcq(camera, s.table_deg), *true_.target,
                          TargetPoseInAcq(*true_.target, config_.target_pose), lamps, background,
                          config_.psf_px);
    }
    if (!true_.mirror_sphere)
      throw InputError(true_.source.string(), "mirror_sphere", "a mirror sphere to render");
    return RenderMirrorSphere(in, CamFromAcq(camera, s.table_deg), true_.mirror_sphere->center_m,
                              true_.mirror_sphere->radius_m, lamps, config_.lamp_radius_m,
                              config_.room_radiance, background, config_.psf_px);
  }
  if (s.content == hw::TableContent::kEmpty) {
    for (size_t p = 0; p < img.pixels(); ++p)
      for (int k = 0; k < 3; ++k) img.data[3 * p + k] = background[k];
    if (alpha) *alpha = Image(in.width, in.height, 1);
    return img;
  }
  const auto view = View(camera, s.table_deg);
  for (size_t j = 0; j < s.lamps_on.size() && j < true_.lamps.size(); ++j)
    if (s.lamps_on[j])
      tracer_->ShadeLamp(*view, LampInAcq(int(j), s.arm_deg, s.table_deg), scene_->lamp_intensity,
                         img.data.data());
  BacklightPlate plate;
  plate.distance_m = scene_->backlight_distance_m;
  plate.room_radiance = scene_->backdrop_radiance;
  tracer_->AddBackground(*view, background, img.data.data(), s.backlight_on ? &plate : nullptr);
  if (alpha) {
    *alpha = Image(in.width, in.height, 1);
    alpha->data = view->alpha;
  }
  return img;
}

WorldSnapshot SimWorld::ViewSnapshot(int camera, int step, int lamp_direction,
                                     bool backlight) const {
  if (camera < 0 || camera >= int(true_.cameras.size()))
    throw InputError(
        "<flags>", "--view",
        fmt::format("camera {} is not in 0..{}", camera, int(true_.cameras.size()) - 1));
  if (step < 0 || step >= true_.turntable.steps)
    throw InputError("<flags>", "--view",
                     fmt::format("table step {} is not in 0..{}", step, true_.turntable.steps - 1));
  if (lamp_direction >= true_.NumLampDirections())
    throw InputError("<flags>", "--lamp",
                     fmt::format("lamp direction {} is not in 0..{}", lamp_direction,
                                 true_.NumLampDirections() - 1));
  WorldSnapshot s;
  s.table_deg = true_.turntable.AngleDeg(step);
  s.lamps_on.assign(true_.lamps.size(), false);
  s.backlight_on = backlight;
  if (lamp_direction >= 0) {
    const int lamps = int(true_.lamps.size());
    s.arm_deg = true_.ArmDeg(lamp_direction / lamps);
    s.lamps_on[lamp_direction % lamps] = true;
  }
  return s;
}

Image SimWorld::RenderView(int camera, int step, int lamp_direction, bool backlight, Image* alpha) {
  return Render(camera, ViewSnapshot(camera, step, lamp_direction, backlight), alpha);
}

}  // namespace srf::sim
