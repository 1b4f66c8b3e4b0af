#pragma once
// The renderer's doll-scale speed workload on synthetic data (the paper's doll: ~530k surfels, 432
// views, 60 lamps, 5 point lights, 512x512), shared by `srf bench --suite render --doll` (the
// figures and targets) and srf_render_bench's BM_DollFrame (a frame in a loop, for profiling).
// Synthetic because speed does not depend on the reflectance values: a convex sphere of the
// doll's surface area seen by the doll rig's cameras and lamps, its visibility exact (a view sees
// a surfel when the surfel faces it).

#include <algorithm>
#include <cmath>
#include <memory>
#include <numbers>
#include <random>
#include <vector>

#include <Imath/half.h>
#include <fmt/format.h>

#include "bench/fixtures.h"
#include "core/calibrated_rig.h"
#include "core/fs.h"
#include "core/parallel.h"
#include "render/frame_renderer.h"
#include "scan/reflectance_file.h"

namespace srf::bench {

// 6 cameras × 72 steps of a sphere of radius 0.15 m at 1 m, 4 lamps × 15 arm positions at 1.5 m.
inline CalibratedRig DollScaleRig(int side) {
  CalibratedRig rig;
  const double f = side * 1.6;
  for (int c = 0; c < 6; ++c)
    rig.cameras.push_back(
        {fmt::format("cam{}", c),
         CameraIntrinsics::Pinhole(side, side, f, f, 0.5 * (side - 1), 0.5 * (side - 1))});
  rig.steps = 72;
  rig.lamps_per_position = 4;
  rig.arm_positions = 15;
  rig.lamp_model = LampModel::kNear;
  for (int s = 0; s < rig.steps; ++s) {
    const double table = 2 * std::numbers::pi * s / rig.steps;
    rig.table_deg.push_back(table * 180 / std::numbers::pi);
    for (int c = 0; c < 6; ++c) {
      const double el = (5 + 15.0 * c) * std::numbers::pi / 180;
      const Eigen::Vector3d eye(std::cos(el) * std::cos(table), std::cos(el) * std::sin(table),
                                std::sin(el));
      rig.cam_from_acq.push_back(Rigid3d::LookAt(eye, Eigen::Vector3d::Zero(), {0, 0, 1}));
    }
    std::vector<Eigen::Vector3d> lamps;
    for (int a = 0; a < 15; ++a)
      for (int j = 0; j < 4; ++j) {
        const double az = table + 2 * std::numbers::pi * a / 15 + 0.3;
        const double el = (10 + 20.0 * j) * std::numbers::pi / 180;
        lamps.emplace_back(1.5 * Eigen::Vector3d(std::cos(el) * std::cos(az),
                                                 std::cos(el) * std::sin(az), std::sin(el)));
      }
    rig.lamp_in_acq.push_back(lamps);
  }
  return rig;
}

// A reflectance file of the rig's views: the blocks inside the sphere's image stored with K
// components of seeded random data (speed does not depend on the values).
inline void WriteSyntheticReflectance(const fs::path& path, const CalibratedRig& rig,
                                      int components) {
  const int side = rig.cameras[0].intrinsics.width, B = 8, L = rig.NumLampDirections();
  ReflectanceWriter w(path, rig.NumViews(), L, B);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  for (int v = 0; v < rig.NumViews(); ++v) {
    CompressedView cv;
    cv.width = cv.height = side;
    cv.lamps = L;
    cv.block_size = B;
    cv.blocks_x = cv.blocks_y = (side + B - 1) / B;
    cv.slot.assign(cv.blocks_x * cv.blocks_y, -1);
    const double r_px = rig.cameras[0].intrinsics.fx() * 0.15 / 1.0 + 2 * B;
    const int n = cv.BlockSamples();
    for (int by = 0; by < cv.blocks_y; ++by)
      for (int bx = 0; bx < cv.blocks_x; ++bx) {
        const double dx = (bx + 0.5) * B - 0.5 * side, dy = (by + 0.5) * B - 0.5 * side;
        if (dx * dx + dy * dy > r_px * r_px) continue;
        cv.slot[by * cv.blocks_x + bx] = int32_t(cv.num_components.size());
        cv.num_components.push_back(uint16_t(components));
        cv.mean_scale.push_back(1.f);
        cv.sigma_offset.push_back(uint32_t(cv.sigma.size()));
        cv.half_offset.push_back(uint64_t(cv.halves.size()));
        for (int k = 0; k < components; ++k) cv.sigma.push_back(0.1f / (k + 1));
        for (int j = 0; j < n + L * components + n * components; ++j)
          cv.halves.push_back(imath_float_to_half(j < n ? 0.5f + 0.2f * u(rng) : u(rng)));
      }
    w.Add(cv);
  }
  w.Commit();
}

// The doll-scale scene: n surfels on a sphere of radius 0.15 m at the origin, the rig of
// DollScaleRig(192) and its synthetic reflectance file at `file` (4 components per block), which
// the caller removes when done. The surfels are in the build's order (spatially coherent), or
// with `shuffled` in a seeded random order (a scan whose surfels came in no order).
inline render::RenderScene DollScaleScene(int n, const fs::path& file, bool shuffled = false) {
  render::RenderScene scene;
  scene.rig = DollScaleRig(192);
  render::ImpostorSurfels s = FibonacciSphereSurfels(n, 0.15, Eigen::Vector3d::Zero());
  OrderLikeTheBuild(0.15 * std::sqrt(4 * std::numbers::pi / n), &s);
  if (shuffled) {
    std::vector<int64_t> order(n);
    for (int64_t i = 0; i < n; ++i) order[i] = i;
    std::shuffle(order.begin(), order.end(), std::mt19937(11));
    render::ImpostorSurfels t = s;
    for (int64_t i = 0; i < n; ++i) {
      t.p0.col(i) = s.p0.col(order[i]);
      t.r0_mrp.col(i) = s.r0_mrp.col(order[i]);
      t.radius[i] = s.radius[order[i]];
    }
    s = t;
  }
  scene.surfels = s;
  scene.n0 = s.p0 / 0.15;
  WriteSyntheticReflectance(file, scene.rig, 4);
  scene.reflectance = std::make_unique<ReflectanceFile>(file);
  // A convex sphere: view i sees a surfel exactly when it faces the camera.
  scene.visibility = render::SurfelVisibility(n, scene.rig.NumViews());
  ParallelFor(n, [&](int64_t i) {
    for (int v = 0; v < scene.rig.NumViews(); ++v) {
      const bool sees =
          scene.n0.col(i).dot(scene.rig.cam_from_acq[v].Center() - scene.surfels.p0.col(i)) > 0;
      scene.visibility.Set(i, v, sees, sees);
    }
  });
  scene.Finish();
  return scene;
}

// The frame: 512x512 at 0.9 m, five coloured point lights, the wave of Fig. 13 (1.5 cm).
inline render::FrameSpec DollScaleFrame() {
  render::FrameSpec f;
  f.camera.intrinsics = CameraIntrinsics::Pinhole(512, 512, 900, 900, 255.5, 255.5);
  f.camera.cam_from_object = Rigid3d::LookAt({0.6, -0.6, 0.35}, {0, 0, 0}, {0, 0, 1});
  for (int l = 0; l < 5; ++l) {
    const double az = 0.9 * l - 1.5;
    f.lights.push_back({true, Eigen::Vector3d(std::cos(az), std::sin(az), 0.3 + 0.2 * l) * 1.4,
                        Eigen::Vector3d(1.0, 0.9 - 0.1 * l, 0.6 + 0.1 * l)});
  }
  SinusoidalWarp wave;
  wave.amplitude_m = 0.015;
  wave.wavelength_m = 0.12;
  f.warp = Warp({wave});
  return f;
}

}  // namespace srf::bench
