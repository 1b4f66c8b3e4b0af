#include "sim/target_captures.h"

#include <algorithm>

#include <fmt/format.h>

#include "core/check.h"
#include "core/progress.h"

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
        WriteExr(root / fmt::format("targets/target/{}/s{:03}.exr", cam, s),
                 CaptureMerged(world, c, w, 1, 2, seed));
        progress.Advance();
      }
    if (options.sphere)
      for (int d = 0; d < directions; ++d) {
        WorldSnapshot w = world.ViewSnapshot(c, 0, d);
        w.content = hw::TableContent::kMirrorSphere;
        const uint64_t seed = MixSeed(MixSeed(options.seed ^ 0x5eedull, uint64_t(c)), uint64_t(d));
        WriteExr(
            root / fmt::format("targets/sphere/{}/a{:02}_l{:02}.exr", cam, d / lamps, d % lamps),
            CaptureMerged(world, c, w, options.exposures, options.exposure_ratio, seed));
        progress.Advance();
      }
  }
  progress.Finish();
}

}  // namespace srf::sim
