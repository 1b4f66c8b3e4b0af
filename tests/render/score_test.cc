// `srf sim score` (pipeline/score.h) on a tiny simulated scan: the radiance scale, the frames' PSNR
// against the truth, the files, and the gauge: a frame given in a calibration frame off by T is
// traced as the same frame in the true one.

#include "pipeline/score.h"

#include <unistd.h>

#include <cmath>
#include <iostream>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/error.h"
#include "core/image_metrics.h"
#include "core/rig.h"
#include "render/animation.h"
#include "tests/render/sim_scan_fixture.h"

namespace srf::pipeline {
namespace {

constexpr int kSide = 64;

struct Fixture {
  std::unique_ptr<sim::SimWorld> world;
  fs::path root, anim;
};

// A tiny scan (3 cameras × 8 steps, 2 lamps × 3 arm positions, 64², the doll) with each camera's
// first captured image the truth itself (a scan of the simulator's units: k = 1), and a short
// animation: a novel camera, a point light circling, the doll bending.
Fixture& Shared() {
  static Fixture* f = [] {
    auto* fx = new Fixture;
    const std::string yaml = render::testing::TinyRigYaml(kSide, 3, 8, 2, 3, 2);
    Rig rig = ParseRig(YAML::Load(yaml), "tiny.yaml");
    rig.source = fs::path(SRF_SOURCE_DIR) / "configs/rigs/tiny.yaml";
    fx->world = sim::SimWorld::FromRig(rig);
    fx->root = fs::temp_directory_path() / fmt::format("srf_score_test_{}", ::getpid());
    fs::remove_all(fx->root);
    render::testing::WriteSimScan(*fx->world, yaml, fx->root, {});
    for (size_t c = 0; c < rig.cameras.size(); ++c)
      WriteExr(fx->root / layout::HdrImage(rig.cameras[c].id, 0, 0, 0),
               fx->world->RenderView(int(c), 0, 0), ExrPixelType::kFloat);
    fx->anim = fx->root / "bend.yaml";
    WriteFileAtomic(fx->anim, R"(fps: 4
frames: 3
camera:
  width: 64
  height: 64
  fov_deg: 22
  keys:
    - {time_s: 0, eye_m: [0.8, 0.45, 0.45], look_at_m: [0, 0, 0.11], up: [0, 0, 1]}
lights:
  - type: point
    keys:
      - {time_s: 0, position_m: [1.2, 0.3, 0.9], color: [1, 0.9, 0.8], intensity: 1}
      - {time_s: 0.5, position_m: [0.3, 1.2, 0.9]}
warps:
  - type: bend
    keys:
      - {time_s: 0, center_m: [0, 0, 0.02], axis: [0, 0, 1], toward: [1, 0, 0],
         angle_deg_per_m: 0}
      - {time_s: 0.5, angle_deg_per_m: 120}
)");
    static const render::testing::RemoveAtExit remove_at_exit{fx->root};
    return fx;
  }();
  return *f;
}

TEST(Score, FramesAgainstTheTruthWithTheirFiles) {
  Fixture& fx = Shared();
  ScoreOptions o;
  o.animation = fx.anim.string();
  render::RenderOptions::FromPreset(render::RenderPreset::kBalanced, &o.render);
  const ScanScore s = ScoreScan(fx.root, o);
  ASSERT_EQ(s.frames.size(), 3u);
  EXPECT_NEAR(s.scale.k, 1.0, 1e-6);  // the captured images are the truth
  for (double k : s.scale.per_camera) EXPECT_NEAR(k, 1.0, 1e-6);
  // 64² with 24 views and 6 lamp directions: a novel light between so few lamps is coarse (the
  // captured view and lamp below score 27 dB); the bounds catch a wrong frame or light.
  for (const FrameScore& f : s.frames) {
    std::cout << "[ figure ] tiny scan, frame " << f.frame << ": " << f.psnr_db << " dB, SSIM "
              << f.ssim << ", " << f.pixels << " pixels\n";
    EXPECT_GT(f.psnr_db, 12);
    EXPECT_GT(f.ssim, 0.25);
    EXPECT_GT(f.pixels, 300);
  }
  std::cout << "[ figure ] tiny scan, temporal PSNR " << s.temporal_psnr_db << " dB\n";
  EXPECT_GT(s.temporal_psnr_db, 15);
  EXPECT_TRUE(fs::exists(fx.root / layout::kScoreReport));
  EXPECT_TRUE(fs::exists(fx.root / layout::kScoreSheet));
  EXPECT_TRUE(fs::exists(fx.root / layout::kScoreDir / "frame_00002.png"));
  const nlohmann::json j = nlohmann::json::parse(ReadFile(fx.root / layout::kScoreReport));
  EXPECT_EQ(j["frames"].size(), 3u);
  EXPECT_DOUBLE_EQ(j["summary"]["psnr_min_db"].get<double>(), s.psnr_min_db);

  // A render that is not the object's colour scores far lower: the score sees it.
  ScoreOptions wrong = o;
  wrong.render.mode = render::RenderMode::kViewField;
  wrong.first = 1;
  wrong.end = 2;
  wrong.write_images = false;
  const ScanScore w = ScoreScan(fx.root, wrong);
  ASSERT_EQ(w.frames.size(), 1u);
  EXPECT_LT(w.frames[0].psnr_db, s.frames[1].psnr_db - 8);

  ScoreOptions bad = o;
  bad.first = 2;
  bad.end = 9;
  EXPECT_THROW(ScoreScan(fx.root, bad), InputError);
}

TEST(Score, CapturedViewAndLampScoreAsTheRendererAgainstTheCapture) {
  // An animation of captured view 4 under its step's lamp 0 (the default light), not deformed:
  // the score's PSNR is the one of the frame renderer's test against the simulator's image of
  // that view and lamp (the truth traced through the identity warp is tessellated: within 0.5 dB).
  Fixture& fx = Shared();
  const fs::path anim = fx.root / "captured.yaml";
  WriteFileAtomic(anim, "frames: 1\ncamera: {view: 4}\n");
  ScoreOptions o;
  o.animation = anim.string();
  o.write_images = false;
  const ScanScore s = ScoreScan(fx.root, o);
  ASSERT_EQ(s.frames.size(), 1u);
  const render::RenderScene scene = render::LoadRenderScene(fx.root, {});
  render::FrameSpec f;
  f.camera.intrinsics = scene.rig.Intrinsics(4);
  f.camera.cam_from_object = scene.rig.cam_from_acq[4];
  f.lights.push_back(
      {true, scene.rig.lamp_in_acq[scene.rig.StepOfView(4)][0], Eigen::Vector3d::Ones()});
  render::FrameRenderer r(scene, o.render);
  Image img, alpha;
  r.Render(f, &img);
  const Image truth =
      fx.world->RenderView(scene.rig.CameraOfView(4), scene.rig.StepOfView(4), 0, false, &alpha);
  const double direct = ObjectPsnr(img, truth, ObjectMask(alpha));
  std::cout << "[ figure ] captured view 4, lamp 0: score " << s.frames[0].psnr_db << " dB, direct "
            << direct << " dB\n";
  EXPECT_GT(direct, 22);
  EXPECT_NEAR(s.frames[0].psnr_db, direct, 0.5);
}

TEST(Score, TruthFrameFollowsTheGauge) {
  // The frame in a calibration frame est = T true: camera cam_from_est, lights and warp in est.
  // Traced with the gauge T it equals the same frame given in the true frame with no gauge.
  Fixture& fx = Shared();
  const render::Animation anim = render::LoadAnimation(fx.anim.string());
  const CalibratedRig rig = sim::TrueCalibration(*fx.world);
  const render::FrameSpec truth_frame = anim.Frame(0.5, -1, rig, anim.Lights(rig));
  const Rigid3d T(Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ())),
                  Eigen::Vector3d(0.002, -0.001, 0.0005));
  render::FrameSpec est = truth_frame;
  est.camera.cam_from_object = truth_frame.camera.cam_from_object * T.Inverse();
  for (render::LightSample& l : est.lights)
    l.position_or_direction = l.point ? Eigen::Vector3d(T * l.position_or_direction)
                                      : Eigen::Vector3d(T.rotation * l.position_or_direction);
  std::vector<WarpStep> steps{};
  {
    RigidWarp to_true, to_est;
    to_true.rotation = T.rotation.inverse();
    to_true.translation_m = T.Inverse().translation;
    to_est.rotation = T.rotation;
    to_est.translation_m = T.translation;
    steps.push_back(to_true);
    for (const WarpStep& s : truth_frame.warp.steps()) steps.push_back(s);
    steps.push_back(to_est);
  }
  est.warp = Warp(steps);  // Ψ_est = T ∘ Ψ ∘ T⁻¹
  const TruthFrameImage a = TraceTruthFrame(*fx.world, truth_frame, Rigid3d(), 1.5);
  const TruthFrameImage b = TraceTruthFrame(*fx.world, est, T, 1.5);
  double peak = 0, worst = 0;
  int alpha_differs = 0;
  for (size_t i = 0; i < a.alpha.data.size(); ++i) {
    alpha_differs += a.alpha.data[i] != b.alpha.data[i];
    for (int c = 0; c < 3; ++c) {
      peak = std::max(peak, double(a.radiance.data[3 * i + c]));
      worst = std::max(worst,
                       std::abs(double(a.radiance.data[3 * i + c]) - b.radiance.data[3 * i + c]));
    }
  }
  std::cout << "[ figure ] gauge: largest difference " << worst / peak << " of the peak, "
            << alpha_differs << " alpha pixels differ\n";
  EXPECT_GT(peak, 0);
  EXPECT_LT(worst, 2e-3 * peak);
  EXPECT_LE(alpha_differs, 3);
}

}  // namespace
}  // namespace srf::pipeline
