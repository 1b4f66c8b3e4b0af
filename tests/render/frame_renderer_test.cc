// The frame renderer on a tiny simulated scan (tests/render/sim_scan_fixture.h): accuracy against
// the simulator's truth, sorted against naive shading, rigid invariance, object scale, and the
// stress cases (folding, collapsing, mirroring warps; a light on the surface; every
// view occluded): no NaN or Inf, fall-backs counted.

#include <cmath>
#include <cstring>
#include <memory>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "core/error.h"
#include "core/parallel.h"
#include "core/process.h"
#include "core/rig.h"
#include "render/animation.h"
#include "render/frame_renderer.h"
#include "render/render_job.h"
#include "sim/sim_world.h"
#include "tests/render/sim_scan_fixture.h"

namespace srf::render {
namespace {

constexpr int kSide = 64;

struct Fixture {
  std::unique_ptr<sim::SimWorld> world;
  fs::path root;
  RenderScene scene;
};

// One scan for the whole test program: 3 cameras × 8 steps = 24 views, 2 lamps × 3 arm
// positions = 6 lamp directions, 64×64.
Fixture& Shared() {
  static Fixture* f = [] {
    auto* fx = new Fixture;
    const std::string yaml = testing::TinyRigYaml(kSide, 3, 8, 2, 3);
    Rig rig = ParseRig(YAML::Load(yaml), "tiny.yaml");
    rig.source = fs::path(SRF_SOURCE_DIR) / "configs/rigs/tiny.yaml";
    fx->world = sim::SimWorld::FromRig(rig);
    fx->root = fs::temp_directory_path() / fmt::format("srf_frame_test_{}", ::getpid());
    fs::remove_all(fx->root);
    testing::SimScanOptions so;
    so.spacing_m = 0.004;
    testing::WriteSimScan(*fx->world, yaml, fx->root, so);
    fx->scene = LoadRenderScene(fx->root, {});
    // The scan's folder goes when the program ends (the fixture itself lives until then).
    static const testing::RemoveAtExit remove_at_exit{fx->root};
    return fx;
  }();
  return *f;
}

FrameSpec CapturedFrame(const RenderScene& scene, int view, int lamp) {
  FrameSpec f;
  f.camera.intrinsics = scene.rig.Intrinsics(view);
  f.camera.cam_from_object = scene.rig.cam_from_acq[view];
  f.lights.push_back(
      {true, scene.rig.lamp_in_acq[scene.rig.StepOfView(view)][lamp], Eigen::Vector3d::Ones()});
  return f;
}

bool AllFinite(const Image& im) {
  for (float x : im.data)
    if (!std::isfinite(x)) return false;
  return true;
}

TEST(FrameRendererTest, CapturedViewAndLampMatchTheTruth) {
  Fixture& fx = Shared();
  const int view = fx.scene.rig.ViewIndex(1, 2), lamp = 3;
  FrameRenderer r(fx.scene, {});
  Image img;
  const FrameStats st = r.Render(CapturedFrame(fx.scene, view, lamp), &img);
  Image alpha;
  const Image truth = fx.world->RenderView(1, 2, lamp, false, &alpha);
  const auto mask = testing::ObjectMask(alpha);
  const double psnr = testing::ObjectPsnr(img, truth, mask);
  const double ssim = testing::ObjectSsim(img, truth, mask);
  std::printf("captured view: PSNR %.2f dB, SSIM %.4f\n%s\n", psnr, ssim, st.Summary().c_str());
  EXPECT_GT(st.visible, 0);
  EXPECT_GT(st.shading.ops, 0);
  EXPECT_EQ(st.non_finite_pixels, 0);
  // 64×64 with 4 mm surfels (about a pixel each) is far coarser than the benchmark's scan; the
  // bounds catch a broken pipeline (a wrong lamp, view or attenuation costs more than 10 dB).
  EXPECT_GT(psnr, 24.0);
  EXPECT_GT(ssim, 0.65);
  // A captured query takes the exact path: the view alone.
  EXPECT_GT(st.view_blend.exact, st.view_blend.queries / 2);
}

// The largest difference of two renderers' surfel colours, relative to the first's (+1e-3).
double WorstRelative(const FrameRenderer& a, const FrameRenderer& b) {
  double worst = 0;
  for (int64_t i = 0; i < a.colours().size(); ++i)
    worst = std::max(worst, double(std::abs(a.colours().data()[i] - b.colours().data()[i])) /
                                (1e-3 + std::abs(a.colours().data()[i])));
  return worst;
}

TEST(FrameRendererTest, SortedAndNaiveShadingAgree) {
  Fixture& fx = Shared();
  FrameSpec f = CapturedFrame(fx.scene, 5, 1);
  f.camera.cam_from_object = Rigid3d::LookAt({0.5, 0.6, 0.4}, {0, 0, 0.1}, {0, 0, 1});
  RenderOptions sorted, naive;
  sorted.order = ShadingOrder::kSorted;
  naive.order = ShadingOrder::kNaive;
  FrameRenderer a(fx.scene, sorted), b(fx.scene, naive);
  Image ia, ib;
  const FrameStats sa = a.Render(f, &ia), sb = b.Render(f, &ib);
  EXPECT_GT(sa.shading.ops, 0);
  EXPECT_EQ(sa.shading.ops, sb.shading.ops);
  EXPECT_EQ(sa.shading.taps, sb.shading.taps);
  EXPECT_EQ(sa.shading.decodes, sb.shading.decodes);  // folded: one fold per block an op reads
  EXPECT_LT(WorstRelative(a, b), 1e-4);
  // The per-lamp path through a small cache: sorting saves decodes.
  RenderOptions lamps_sorted, lamps_naive;
  lamps_sorted.fold_lamps = lamps_naive.fold_lamps = false;
  lamps_sorted.cache_blocks = lamps_naive.cache_blocks = 4;
  lamps_naive.order = ShadingOrder::kNaive;
  lamps_sorted.order = ShadingOrder::kSorted;
  FrameRenderer c(fx.scene, lamps_sorted), d(fx.scene, lamps_naive);
  const FrameStats sc = c.Render(f, &ia), sd = d.Render(f, &ib);
  EXPECT_EQ(sc.shading.terms, sd.shading.terms);
  EXPECT_LT(sc.shading.decodes, sd.shading.decodes);  // the point of sorting
  EXPECT_LT(WorstRelative(c, d), 1e-4);
}

// Tiles of the shading pass go to whichever thread is free, and each is shaded whole by one:
// the colours are the same bits for 1 and 3 threads, in both orders and both paths (per lamp: a
// tile's operations are not split between threads either).
TEST(FrameRendererTest, ColoursAreTheSameBitsForAnyThreadCount) {
  Fixture& fx = Shared();
  FrameSpec f = CapturedFrame(fx.scene, 5, 1);
  f.camera.cam_from_object = Rigid3d::LookAt({0.5, 0.6, 0.4}, {0, 0, 0.1}, {0, 0, 1});
  f.lights.push_back({true, Eigen::Vector3d(-0.4, 0.5, 0.6), Eigen::Vector3d(0.2, 0.5, 1.0)});
  for (ShadingOrder order : {ShadingOrder::kSorted, ShadingOrder::kNaive}) {
    for (bool fold : {true, false}) {
      RenderOptions o;
      o.order = order;
      o.fold_lamps = fold;
      o.batch_surfels = 97;  // many tiles, of uneven work
      Eigen::Matrix3Xf colours[2];
      int64_t ops[2] = {0, 0};
      for (int run = 0; run < 2; ++run) {
        SetThreadCount(run == 0 ? 1 : 3);
        FrameRenderer r(fx.scene, o);
        Image image;
        ops[run] = r.Render(f, &image).shading.ops;
        colours[run] = r.colours();
      }
      SetThreadCount(0);
      EXPECT_GT(ops[0], 0);
      EXPECT_EQ(ops[0], ops[1]);
      ASSERT_EQ(colours[0].cols(), colours[1].cols());
      EXPECT_EQ(0, std::memcmp(colours[0].data(), colours[1].data(),
                               sizeof(float) * size_t(colours[0].size())))
          << "order " << int(order) << " fold " << fold;
    }
  }
}

TEST(FrameRendererTest, FoldedLampsEqualTheLampsLookedUpOneByOne) {
  Fixture& fx = Shared();
  FrameSpec f = CapturedFrame(fx.scene, 5, 1);
  f.camera.cam_from_object = Rigid3d::LookAt({0.5, 0.6, 0.4}, {0, 0, 0.1}, {0, 0, 1});
  f.lights.push_back({true, Eigen::Vector3d(-0.4, 0.5, 0.6), Eigen::Vector3d(0.2, 0.5, 1.0)});
  for (int k_lamps : {1, 3}) {
    RenderOptions folded, per_lamp;
    folded.k_lamps = per_lamp.k_lamps = k_lamps;
    per_lamp.fold_lamps = false;
    FrameRenderer a(fx.scene, folded), b(fx.scene, per_lamp);
    Image ia, ib;
    const FrameStats sa = a.Render(f, &ia), sb = b.Render(f, &ib);
    EXPECT_EQ(sa.shading.ops, sb.shading.ops);
    EXPECT_EQ(sa.shading.terms, sb.shading.terms);
    EXPECT_GT(sa.shading.terms, sa.shading.ops * (k_lamps == 1 ? 1 : 2));  // lamps and lights
    EXPECT_EQ(sa.shading.clamped, sb.shading.clamped);
    EXPECT_LT(WorstRelative(a, b), 1e-4) << "k_lamps " << k_lamps;
  }
}

TEST(FrameRendererTest, LightsBehindTheImpostorNormalAreShadedUnlessCut) {
  Fixture& fx = Shared();
  FrameSpec f = CapturedFrame(fx.scene, 5, 1);
  RenderOptions cut;
  cut.light_cut = true;
  FrameRenderer a(fx.scene, {}), b(fx.scene, cut);
  Image ia, ib;
  const FrameStats sa = a.Render(f, &ia), sb = b.Render(f, &ib);
  EXPECT_EQ(sa.light_skips, 0);
  EXPECT_GT(sb.light_skips, 0);
  EXPECT_GT(sa.shading.terms, sb.shading.terms);
}

TEST(FrameRendererTest, RigidWarpWithCameraAndLightMovedIsInvariant) {
  Fixture& fx = Shared();
  FrameSpec base = CapturedFrame(fx.scene, 7, 2);
  base.camera.cam_from_object = Rigid3d::LookAt({0.6, -0.5, 0.5}, {0, 0, 0.1}, {0, 0, 1});
  base.lights.push_back({true, Eigen::Vector3d(0.3, 0.9, 1.0), Eigen::Vector3d(0.5, 0.4, 0.2)});
  RigidWarp rw;
  rw.rotation = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -0.2, 1).normalized());
  rw.translation_m = Eigen::Vector3d(0.05, -0.02, 0.03);
  rw.center_m = Eigen::Vector3d(0, 0, 0.1);
  FrameSpec moved = base;
  moved.warp = Warp({rw});
  // object_from_acq = the warp: p* = R (p − c) + c + t.
  const Rigid3d object_from_acq(rw.rotation,
                                rw.center_m + rw.translation_m - (rw.rotation * rw.center_m));
  moved.camera.cam_from_object = base.camera.cam_from_object * object_from_acq.Inverse();
  for (LightSample& l : moved.lights)
    l.position_or_direction = object_from_acq * l.position_or_direction;
  FrameRenderer a(fx.scene, {}), b(fx.scene, {});
  Image ia, ib;
  a.Render(base, &ia);
  b.Render(moved, &ib);
  std::vector<uint8_t> all(ia.pixels(), 1);
  const double psnr = testing::ObjectPsnr(ib, ia, all);
  std::printf("rigid invariance: PSNR %.2f dB\n", psnr);
  EXPECT_GT(psnr, 50.0);
}

TEST(FrameRendererTest, StressWarpsAndLightsGiveNoNaN) {
  Fixture& fx = Shared();
  FrameSpec f = CapturedFrame(fx.scene, 4, 0);
  // A light exactly on a surfel, another inside the object.
  f.lights.push_back({true, fx.scene.surfels.p0.col(10), Eigen::Vector3d::Ones()});
  f.lights.push_back({true, fx.scene.centre, Eigen::Vector3d::Ones()});
  std::vector<Warp> warps;
  StretchWarp mirror;
  mirror.scale = Eigen::Vector3d(-1, 1, 1);
  warps.push_back(Warp({mirror}));
  AffineWarp collapse;
  collapse.matrix = Eigen::Matrix3d::Identity();
  collapse.matrix(2, 2) = 0;
  collapse.matrix(1, 1) = 1e-12;
  warps.push_back(Warp({collapse}));
  SinusoidalWarp fold;
  fold.amplitude_m = 0.05;
  fold.wavelength_m = 0.02;  // slope 2πA/λ ≫ 1: the surface folds over itself
  warps.push_back(Warp({fold}));
  int64_t fallbacks = 0;
  for (const Warp& w : warps) {
    f.warp = w;
    FrameRenderer r(fx.scene, {});
    Image img;
    const FrameStats st = r.Render(f, &img);
    EXPECT_TRUE(AllFinite(img));
    EXPECT_EQ(st.non_finite_pixels, 0);
    EXPECT_TRUE(r.colours().allFinite());
    fallbacks += st.impostor.surfels - st.impostor.regular;
  }
  EXPECT_GT(fallbacks, 0);
  // A light exactly on a visible surfel has no direction there: that pair is skipped.
  f.warp = Warp();
  FrameRenderer r(fx.scene, {});
  Image img;
  r.Render(f, &img);
  int64_t visible = 0;
  while (visible < fx.scene.surfels.size() && r.skip()[visible]) ++visible;
  ASSERT_LT(visible, fx.scene.surfels.size());
  f.lights.push_back({true, fx.scene.surfels.p0.col(visible), Eigen::Vector3d::Ones()});
  const FrameStats st = r.Render(f, &img);
  EXPECT_TRUE(AllFinite(img));
  EXPECT_GE(st.light_skips, 1);
}

TEST(FrameRendererTest, AllViewsOccludedFallsBackToNearest) {
  Fixture& fx = Shared();
  RenderScene scene;
  scene.surfels = fx.scene.surfels;
  scene.n0 = fx.scene.n0;
  scene.rig = fx.scene.rig;
  scene.reflectance = std::make_unique<ReflectanceFile>(fx.scene.reflectance->path());
  scene.visibility = SurfelVisibility(scene.surfels.size(), scene.rig.NumViews());  // none sees
  scene.Finish();
  FrameRenderer r(scene, {});
  Image img;
  const FrameStats st = r.Render(CapturedFrame(scene, 3, 1), &img);
  EXPECT_TRUE(AllFinite(img));
  EXPECT_GT(st.visible, 0);
  EXPECT_EQ(st.view_blend.nearest, st.view_blend.queries);
}

TEST(FrameRendererTest, SameImageAtScales1e3And1em3) {
  Fixture& fx = Shared();
  FrameSpec f = CapturedFrame(fx.scene, 8, 4);
  FrameRenderer r(fx.scene, {});
  Image ref;
  r.Render(f, &ref);
  for (double s : {1e-3, 1e3}) {
    RenderScene scene;
    scene.surfels = fx.scene.surfels;
    scene.surfels.p0 *= s;
    scene.surfels.radius *= s;
    scene.n0 = fx.scene.n0;
    scene.rig = fx.scene.rig;
    for (Rigid3d& c : scene.rig.cam_from_acq) c.translation *= s;
    for (auto& step : scene.rig.lamp_in_acq)
      for (Eigen::Vector3d& l : step) l *= s;
    scene.reflectance = std::make_unique<ReflectanceFile>(fx.scene.reflectance->path());
    scene.visibility = fx.scene.visibility;
    scene.Finish();
    FrameSpec g = f;
    g.camera.cam_from_object.translation *= s;
    for (LightSample& l : g.lights) l.position_or_direction *= s;
    FrameRenderer rs(scene, {});
    Image img;
    const FrameStats st = rs.Render(g, &img);
    EXPECT_TRUE(AllFinite(img));
    EXPECT_EQ(st.non_finite_pixels, 0);
    std::vector<uint8_t> all(ref.pixels(), 1);
    const double psnr = testing::ObjectPsnr(img, ref, all);
    std::printf("scale %g: PSNR %.2f dB against scale 1\n", s, psnr);
    EXPECT_GT(psnr, 50.0) << "scale " << s;
  }
}

TEST(FrameRendererTest, BlendingFieldAndStretchPictures) {
  Fixture& fx = Shared();
  FrameSpec f = CapturedFrame(fx.scene, 2, 0);
  StretchWarp st;
  st.scale = Eigen::Vector3d(1.6, 1, 0.7);
  f.warp = Warp({st});
  for (const RenderMode mode :
       {RenderMode::kViewField, RenderMode::kLampField, RenderMode::kStretchAnisotropy}) {
    RenderOptions o;
    o.mode = mode;
    FrameRenderer r(fx.scene, o);
    Image img;
    const FrameStats s = r.Render(f, &img);
    EXPECT_EQ(s.shading.ops, 0) << NameOf(mode);  // pictures read no reflectance
    EXPECT_GT(s.splat.covered_pixels, 0) << NameOf(mode);
    double sum = 0;
    for (float x : img.data) sum += x;
    EXPECT_GT(sum, 0) << NameOf(mode);
    EXPECT_TRUE(AllFinite(img));
  }
}

// Settings out of range are refused by name, not quietly replaced: a cut-off inside the disc's
// edge (2σ) would have been raised to 2 without a word.
TEST(FrameRendererTest, OptionsOutOfRangeAreRefused) {
  EXPECT_EQ(RenderOptions{}.Check(), "");
  RenderOptions o;
  o.cutoff_sigmas = 1.5;
  EXPECT_NE(o.Check().find("cutoff_sigmas must be in [2, 4]"), std::string::npos) << o.Check();
  o.cutoff_sigmas = 2;
  EXPECT_EQ(o.Check(), "");
  o.cutoff_sigmas = std::nan("");
  EXPECT_NE(o.Check(), "");
  o = {};
  o.k_lamps = 0;
  EXPECT_NE(o.Check(), "");
}

TEST(FrameRendererTest, StillFramesReuseTheImage) {
  Fixture& fx = Shared();
  const Animation anim = ParseAnimation(
      "fps: 10\nframes: 4\nwarps:\n  - type: twist\n    keys:\n"
      "      - {time_s: 0, angle_deg_per_m: 0}\n      - {time_s: 0.1, angle_deg_per_m: 90}\n",
      "inline.yaml");
  const LightRig lights = anim.Lights(fx.scene.rig);
  FrameRenderer r(fx.scene, {});
  Image a, b, c;
  r.Render(anim.Frame(0.1, -1, fx.scene.rig, lights), &a);
  const FrameStats sb = r.Render(anim.Frame(0.2, 0.1, fx.scene.rig, lights), &b);
  EXPECT_TRUE(sb.reused_image);
  EXPECT_EQ(a.data, b.data);
  const FrameStats sc = r.Render(anim.Frame(0.0, 0.2, fx.scene.rig, lights), &c);
  EXPECT_FALSE(sc.reused_image);
  EXPECT_FALSE(sc.reused_geometry);
}

TEST(RenderJobTest, WritesFramesShardsStillsAndVideo) {
  Fixture& fx = Shared();
  const fs::path dir = fx.root.parent_path() / fmt::format("srf_render_job_{}", ::getpid());
  fs::remove_all(dir);
  const fs::path anim = dir / "anim.yaml";
  WriteFileAtomic(anim,
                  "fps: 4\nframes: 4\ncamera: {view: 5, width: 48, height: 48}\n"
                  "lights:\n  - {type: point, position_m: [1, 0.5, 1], color: [1, 0.5, 0.2]}\n"
                  "  - {type: directional, direction: [0, -1, 1], intensity: 0.3}\n"
                  "warps:\n  - type: twist\n    keys:\n"
                  "      - {time_s: 0, angle_deg_per_m: 0}\n"
                  "      - {time_s: 0.5, angle_deg_per_m: 200}\n");
  RenderJob job;
  job.scan = fx.root;
  job.animation = anim.string();
  job.out_dir = dir / "out";
  job.shard = 1;
  job.shards = 2;
  RunRenderJob(job, {});
  EXPECT_TRUE(fs::exists(job.out_dir / "frame_00001.exr"));
  EXPECT_FALSE(fs::exists(job.out_dir / "frame_00000.exr"));  // the other shard's
  EXPECT_TRUE(fs::exists(job.out_dir / "render.shard1of2.json"));
  job.shard = 0;
  job.shards = 1;
  job.first = 0;
  job.end = 4;
  if (!FindProgram("ffmpeg").empty()) job.video = (dir / "anim.mp4").string();
  const RenderJobReport r = RunRenderJob(job, {});
  EXPECT_EQ(r.frames, 4);
  for (int i = 0; i < 4; ++i) {
    const Image im = ReadExr(job.out_dir / fmt::format("frame_{:05}.exr", i));
    EXPECT_EQ(im.width, 48);
    EXPECT_TRUE(fs::exists(job.out_dir / fmt::format("frame_{:05}.png", i)));
  }
  EXPECT_FALSE(r.stats[2].reused_image);
  EXPECT_TRUE(r.stats[3].reused_image);  // the twist holds from 0.5 s on: frame 3 is frame 2
  if (!job.video.empty()) EXPECT_GT(fs::file_size(job.video), 0u);
  job.video.clear();
  job.still_time_s = 0.25;
  RunRenderJob(job, {});
  EXPECT_TRUE(fs::exists(job.out_dir / "still.png"));
  job.still_time_s = -1;
  job.first = 2;
  job.end = 9;  // past the animation's 4 frames
  EXPECT_THROW(RunRenderJob(job, {}), InputError);
  job.scan = dir;  // not a scan folder
  EXPECT_THROW(RunRenderJob(job, {}), InputError);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace srf::render
