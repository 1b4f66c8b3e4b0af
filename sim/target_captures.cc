#include "sim/target_captures.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "core/check.h"
#include "core/error.h"
#include "core/progress.h"
#include "scan/layout.h"
#include "sim/calib_objects.h"

namespace srf::sim {

Image CaptureMerged(SimWorld& world, int camera, const WorldSnapshot& s, int exposures,
                    double exposure_ratio, uint64_t seed) {
  CHECK(exposures >= 1 && exposure_ratio > 1);
  const Image radiance = world.Render(camera, s);
  const Sensor sensor = world.MakeSensor(camera);
  float peak = 0;
  for (float v : radiance.data) peak = std::max(peak, v);
  const SensorConfig& sc = sensor.config();
  const double first_s =
      0.8 * sc.full_well_e / (sc.electrons_per_radiance_s * std::max(peak, 1e-6f));
  PixelFormatInfo format;
  format.layout = SampleLayout::kRgb;
  format.container_bits = 16;
  Image out(radiance.width, radiance.height, 3);
  std::vector<bool> done(out.data.size(), false);
  const double unsaturated = 0.95 * sensor.MaxDn();
  // Longest exposure first: a sample keeps the first value that is not saturated.
  for (int k = exposures - 1; k >= 0; --k) {
    double t = first_s;
    for (int i = 0; i < k; ++i) t *= exposure_ratio;
    const cv::Mat dn = sensor.Expose(radiance, t, 0, format, MixSeed(seed, uint64_t(k)));
    for (int y = 0; y < out.height; ++y)
      for (int x = 0; x < out.width; ++x)
        for (int c = 0; c < 3; ++c) {
          const size_t i = (size_t(y) * out.width + x) * 3 + c;
          if (done[i]) continue;
          const double v = dn.at<cv::Vec3w>(y, x)[2 - c];  // BGR
          if (v >= unsaturated && k > 0) continue;
          out.data[i] = float(sensor.RadianceFromDn(v, t, 0));
          done[i] = true;
        }
  }
  out.metadata["srf.source"] = fmt::format("simulated capture, {} exposures", exposures);
  return out;
}

std::vector<Rigid3d> WriteIntrinsicsCaptures(SimWorld& world, int camera, const fs::path& dir,
                                             int views, uint64_t seed) {
  const Rig& rig = world.true_rig();
  if (!rig.target) throw InputError(rig.source.string(), "target", "a calibration target");
  const TargetConfig& t = *rig.target;
  const CameraIntrinsics& k = rig.cameras.at(camera).intrinsics;
  const Sensor sensor = world.MakeSensor(camera);
  PixelFormatInfo format;
  format.layout = SampleLayout::kRgb;
  format.container_bits = 16;
  const Eigen::Vector3d centre_in_target((t.cols - 1) * t.square_m / 2,
                                         (t.rows - 1) * t.square_m / 2, 0);
  uint64_t draw = 0;
  auto uniform = [&](double lo, double hi) {
    return lo + (hi - lo) * double(MixSeed(seed, ++draw) >> 11) * 0x1.0p-53;
  };
  constexpr double kDeg = 3.14159265358979323846 / 180.0;
  std::vector<Rigid3d> poses;
  for (int v = 0; v < views; ++v) {
    Rigid3d cam_from_target;
    for (int attempt = 0;; ++attempt) {
      if (attempt > 1000)
        throw RuntimeError("intrinsics captures: the target does not fit in the image");
      const Eigen::Matrix3d R =
          (Eigen::AngleAxisd(uniform(-30, 30) * kDeg, Eigen::Vector3d::UnitZ()) *
           Eigen::AngleAxisd(uniform(-40, 40) * kDeg, Eigen::Vector3d::UnitY()) *
           Eigen::AngleAxisd(uniform(-40, 40) * kDeg, Eigen::Vector3d::UnitX()))
              .toRotationMatrix();
      const double d = uniform(0.7, 1.2);
      const Eigen::Vector3d c(uniform(-0.12, 0.12) * d, uniform(-0.12, 0.12) * d, d);
      cam_from_target = Rigid3d::FromMatrix(R, c - R * centre_in_target);
      bool inside = true;
      for (int j = -1; j <= t.rows && inside; ++j)
        for (int i = -1; i <= t.cols && inside; ++i) {
          Eigen::Vector2d uv;
          inside = k.Project(cam_from_target * Eigen::Vector3d(i * t.square_m, j * t.square_m, 0),
                             &uv) &&
                   uv.x() > 4 && uv.y() > 4 && uv.x() < k.width - 5 && uv.y() < k.height - 5;
        }
      if (inside) break;
    }
    const std::vector<LampLight> lamps = {
        {Eigen::Vector3d(0.3, -0.3, 0), world.scene().lamp_intensity}};
    const Image radiance = RenderTarget(k, Rigid3d(), t, cam_from_target, lamps,
                                        world.scene().backdrop_radiance, world.config().psf_px);
    float peak = 0;
    for (float x : radiance.data) peak = std::max(peak, x);
    const SensorConfig& sc = sensor.config();
    const double exposure =
        0.8 * sc.full_well_e / (sc.electrons_per_radiance_s * std::max(peak, 1e-6f));
    const cv::Mat dn = sensor.Expose(radiance, exposure, 0, format, MixSeed(seed ^ 0x1ull, v));
    Image back(radiance.width, radiance.height, 3);
    for (int y = 0; y < back.height; ++y)
      for (int x = 0; x < back.width; ++x)
        for (int c = 0; c < 3; ++c)
          back.at(x, y, c) =
              float(sensor.RadianceFromDn(dn.at<cv::Vec3w>(y, x)[2 - c], exposure, 0));
    WritePng(dir / fmt::format("view_{:02}.png", v),
             TonemapToSrgb8(back, std::log2(0.9 / std::max(1e-6f, peak))));
    poses.push_back(cam_from_target);
  }
  return poses;
}

TruthComparison CompareWithTruth(const SimWorld& world, const CalibratedRig& est) {
  constexpr double kDeg = 3.14159265358979323846 / 180.0;
  const Rig& truth = world.true_rig();
  const int nc = est.NumCameras();
  if (nc != int(truth.cameras.size()) || est.steps != truth.turntable.steps ||
      est.NumLampDirections() != truth.NumLampDirections())
    throw InputError("<calibrated rig>", "cameras, steps and lamps", "the simulated rig's counts");
  double sn = 0, cs = 0;
  for (int c = 0; c < nc; ++c) {
    const Eigen::Vector3d a = world.CamFromAcq(c, truth.turntable.AngleDeg(0)).Center();
    const Eigen::Vector3d b = est.cam_from_acq[est.ViewIndex(c, 0)].Center();
    sn += a.x() * b.y() - a.y() * b.x();
    cs += a.x() * b.x() + a.y() * b.y();
  }
  const Rigid3d est_from_true = RotationAboutZ(std::atan2(sn, cs));
  TruthComparison e;
  e.est_from_true = est_from_true;
  for (int s = 0; s < est.steps; ++s)
    for (int c = 0; c < nc; ++c) {
      const Rigid3d t = world.CamFromAcq(c, truth.turntable.AngleDeg(s));
      const Rigid3d m = est.cam_from_acq[est.ViewIndex(c, s)] * est_from_true;
      e.rotation_deg =
          std::max(e.rotation_deg, RotationAngleBetween(m.rotation, t.rotation) / kDeg);
      e.centre_m = std::max(e.centre_m, (m.Center() - t.Center()).norm());
    }
  for (int c = 0; c < nc; ++c)
    e.focal_rel =
        std::max(e.focal_rel,
                 std::abs(est.cameras[c].intrinsics.fx() / truth.cameras[c].intrinsics.fx() - 1));
  const int L = est.lamps_per_position;
  for (int s = 0; s < est.steps; s += std::max(1, est.steps / 3))
    for (int d = 0; d < est.NumLampDirections(); ++d) {
      const Eigen::Vector3d t =
          world.LampInAcq(d % L, truth.ArmDeg(d / L), truth.turntable.AngleDeg(s)).normalized();
      const Eigen::Vector3d m = (est_from_true.Inverse() * est.LampDirection(s, d)).normalized();
      e.lamp_deg = std::max(e.lamp_deg, std::atan2(t.cross(m).norm(), t.dot(m)) / kDeg);
    }
  return e;
}

void WriteTargetCaptures(SimWorld& world, const fs::path& root,
                         const TargetCaptureOptions& options) {
  const Rig& rig = world.true_rig();
  const int cameras = int(rig.cameras.size()), steps = rig.turntable.steps;
  const int lamps = int(rig.lamps.size()), directions = rig.NumLampDirections();
  int64_t total = 0;
  if (options.target) total += int64_t(cameras) * steps;
  if (options.sphere) total += int64_t(cameras) * directions;
  Progress progress("target captures", total);
  for (int c = 0; c < cameras; ++c) {
    const std::string cam = rig.cameras[c].id;
    if (options.target)
      for (int s = 0; s < steps; ++s) {
        WorldSnapshot w = world.ViewSnapshot(c, s, -1);
        w.content = hw::TableContent::kTarget;
        w.lamps_on.assign(lamps, true);
        const uint64_t seed = MixSeed(MixSeed(options.seed, uint64_t(c)), uint64_t(s));
        WriteExr(root / layout::TargetImage(cam, s), CaptureMerged(world, c, w, 1, 2, seed));
        progress.Advance();
      }
    if (options.sphere)
      for (int d = 0; d < directions; ++d) {
        WorldSnapshot w = world.ViewSnapshot(c, 0, d);
        w.content = hw::TableContent::kMirrorSphere;
        const uint64_t seed = MixSeed(MixSeed(options.seed ^ 0x5eedull, uint64_t(c)), uint64_t(d));
        WriteExr(root / layout::SphereImage(cam, d / lamps, d % lamps),
                 CaptureMerged(world, c, w, options.exposures, options.exposure_ratio, seed));
        progress.Advance();
      }
  }
  progress.Finish();
}

}  // namespace srf::sim
