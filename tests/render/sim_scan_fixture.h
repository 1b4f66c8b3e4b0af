#pragma once
// A scan folder for the renderer made from the simulator's truth, standing in for the build
// stage's outputs until they exist on real scans (tests and `srf bench --suite render` share it):
//   calib/rig.json             the true calibration (sim/truth_scan.h)
//   hull/surfels.ply           surfels on the true surface: the first primary hit (sample 0) of
//                              every pixel of every view, one per cell of a grid of side
//                              `spacing_m`, frame (t, n × t, n) from the material's tangent and
//                              the shading normal, radius = spacing_m (closes the surface)
//   hull/visibility/<cam>/sSSS.exr   depth of the true surface along the camera's z (sample 0),
//                              0 where the ray missed
//   srf/reflectance.srfr       CompressReflectance of the true images under every lamp with the
//                              true masks (alpha ≥ 0.5)
// Tests use a tiny rig (TinyRigYaml); the benchmark the small reference rig.

#include <cmath>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include <fmt/format.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "build/pca.h"
#include "core/calibrated_rig.h"
#include "core/fs.h"
#include "core/image.h"
#include "core/image_metrics.h"
#include "core/rig.h"
#include "render/visibility.h"
#include "scan/layout.h"
#include "scan/scan_folder.h"
#include "scan/surfels_ply.h"
#include "sim/sim_world.h"
#include "sim/truth_scan.h"

namespace srf::render::testing {

// A rig of `cameras` cameras on an arc × `steps` table steps, `lamps` lamps × `arms` arm
// positions, square images of `side` pixels (focal length scaled from the small rig's 800 at
// 256), the doll scene, one sample per pixel.
inline std::string TinyRigYaml(int side, int cameras, int steps, int lamps, int arms,
                               int samples_per_pixel = 1) {
  std::string y = "rig: {name: sim-tiny, backend: sim}\ncameras:\n";
  const double f = 800.0 * side / 256, c = 0.5 * (side - 1);
  for (int i = 0; i < cameras; ++i) {
    const double el = (10.0 + 60.0 * i / std::max(1, cameras - 1)) * M_PI / 180;
    y += fmt::format(
        "  - {{id: cam{}, width: {}, height: {}, pixel_format: RGB16, bit_depth: 12,\n"
        "     intrinsics: {{fx: {}, fy: {}, cx: {}, cy: {}}},\n"
        "     cam_from_rig: {{eye_m: [{:.4f}, 0, {:.4f}], look_at: [0, 0, 0.1]}},\n"
        "     exposure_min_us: 20, exposure_max_us: 500000, readout_s: 0.03}}\n",
        i, side, side, f, f, c, c, std::cos(el), 0.1 + std::sin(el));
  }
  y += fmt::format(
      "turntable: {{steps: {}, steps_per_rev: 3200, set_step_mode: true, gear_ratio: 18, "
      "speed_deg_s: 20, "
      "accel_deg_s2: 40}}\n"
      "lamp_arm: {{positions: {}, steps_per_rev: 3200, set_step_mode: true, gear_ratio: 10, "
      "speed_deg_s: 30, "
      "accel_deg_s2: 60}}\nlamps:\n",
      steps, arms);
  for (int j = 0; j < lamps; ++j)
    y += fmt::format(
        "  - {{id: lamp{}, line: {{chip: simchip0, offset: {}}}, elevation_deg: {}, "
        "azimuth_deg: 30, distance_m: 1.5}}\n",
        j, j, 10 + 60.0 * j / std::max(1, lamps - 1));
  y += fmt::format("sim: {{scene: doll, seed: 1, samples_per_pixel: {}}}\n", samples_per_pixel);
  return y;
}

struct SimScanOptions {
  double spacing_m = 0.004;
  build::PcaOptions pca;
};

struct SimScanReport {
  int64_t surfels = 0;
  build::PcaReport pca;
};

inline SimScanReport WriteSimScan(sim::SimWorld& world, const std::string& rig_yaml,
                                  const fs::path& root, const SimScanOptions& options) {
  ScanFolder scan = ScanFolder::Create(root);
  WriteFileAtomic(scan.Path(layout::kRig), rig_yaml);
  const CalibratedRig rig = sim::TrueCalibration(world);
  WriteFileAtomic(scan.Path(layout::kCalibratedRig), CalibratedRigToJson(rig));
  const int views = rig.NumViews();
  // Surfels and depth maps from each view's primary hits.
  std::unordered_map<int64_t, int64_t> cell_of;
  std::vector<Eigen::Vector3d> p, n, t, albedo;
  const double h = options.spacing_m;
  for (int v = 0; v < views; ++v) {
    sim::ViewGeometry g;
    world.tracer().TraceView(rig.Intrinsics(v), rig.cam_from_acq[v], &g);
    Image depth(g.width, g.height, 1);
    for (int y = 0; y < g.height; ++y)
      for (int x = 0; x < g.width; ++x) {
        const size_t s = (size_t(y) * g.width + x) * g.spp;
        if (g.material[s] < 0) continue;
        const Eigen::Vector3d hit(g.px[s], g.py[s], g.pz[s]);
        depth.at(x, y, 0) = float((rig.cam_from_acq[v] * hit).z());
        const Eigen::Vector3i c = (hit / h).array().floor().cast<int>();
        const int64_t key =
            (int64_t(c.x() + 100000) * 200003 + (c.y() + 100000)) * 200003 + (c.z() + 100000);
        if (!cell_of.emplace(key, int64_t(p.size())).second) continue;
        p.push_back(hit);
        n.emplace_back(g.nx[s], g.ny[s], g.nz[s]);
        t.emplace_back(g.tx[s], g.ty[s], g.tz[s]);
        albedo.emplace_back(g.ar[s], g.ag[s], g.ab[s]);
      }
    WriteExr(
        scan.Path(layout::VisibilityMap(rig.cameras[rig.CameraOfView(v)].id, rig.StepOfView(v))),
        depth, ExrPixelType::kFloat);
  }
  SurfelSet set;
  set.Resize(int64_t(p.size()));
  for (size_t i = 0; i < p.size(); ++i) {
    const Eigen::Vector3d nn = n[i].normalized();
    Eigen::Vector3d tt = (t[i] - t[i].dot(nn) * nn);
    if (tt.norm() < 1e-6) tt = nn.unitOrthogonal();
    tt.normalize();
    Eigen::Matrix3d r0;
    r0 << tt, nn.cross(tt), nn;
    set.p0.col(i) = p[i];
    set.SetFrame(int64_t(i), r0);
    set.radius[i] = h;
    for (int c = 0; c < 3; ++c)
      set.colour(c, i) = uint8_t(std::clamp(255.0 * std::pow(albedo[i][c], 1 / 2.2), 0.0, 255.0));
  }
  WriteSurfelsPly(scan.Path(layout::kSurfels), set);
  // The reflectance field: every view under every lamp direction, masks from the truth.
  const int directions = rig.NumLampDirections();
  SimScanReport report;
  report.surfels = set.size();
  report.pca = build::CompressReflectance(
      scan.Path(layout::kReflectance), views,
      [&](int v) {
        build::ReflectanceViewInput in;
        const int cam = rig.CameraOfView(v), step = rig.StepOfView(v);
        for (int d = 0; d < directions; ++d) {
          Image alpha;
          in.lamps.push_back(world.RenderView(cam, step, d, false, &alpha));
          if (d == 0) {
            in.mask = cv::Mat(alpha.height, alpha.width, CV_8UC1);
            for (int y = 0; y < alpha.height; ++y)
              for (int x = 0; x < alpha.width; ++x)
                in.mask.at<uint8_t>(y, x) = alpha.at(x, y, 0) >= 0.5f ? 255 : 0;
          }
        }
        return in;
      },
      options.pca);
  return report;
}

// Removes a fixture's folder when the test program ends (a function-local static of it).
struct RemoveAtExit {
  fs::path path;
  ~RemoveAtExit() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

// The object-pixel metrics moved to core/image_metrics.h; these names stay for the tests.
using srf::MaskPeak;
using srf::ObjectMask;
using srf::ObjectPsnr;
using srf::ObjectSsim;

}  // namespace srf::render::testing
