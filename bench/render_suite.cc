// `srf bench --suite render`: the renderer against the simulator's truth (accuracy, the L
// mapping against its alternatives, rigid invariance, stress) and at the doll's scale on synthetic
// data (speed, sorted against naive shading, indexed against brute-force ULR, memory).

#include <malloc.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <random>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>
#include <opencv2/core.hpp>

#include "bench/fixtures.h"
#include "bench/harness.h"
#include "bench/pareto.h"
#include "bench/render_fixtures.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/image.h"
#include "core/parallel.h"
#include "pipeline/score.h"
#include "render/animation.h"
#include "render/frame_renderer.h"
#include "sim/sim_world.h"
#include "sim/tracer.h"
#include "sim/warped_truth.h"
#include "tests/render/sim_scan_fixture.h"

namespace srf::bench {
namespace {

using render::DirectionMapping;
using render::FrameRenderer;
using render::FrameSpec;
using render::FrameStats;
using render::kDirectionMappingNames;
using render::kRenderPresetNames;
using render::LightSample;
using render::RenderOptions;
using render::RenderPreset;
using render::RenderScene;

FrameSpec ViewFrame(const RenderScene& scene, int view) {
  FrameSpec f;
  f.camera.intrinsics = scene.rig.Intrinsics(view);
  f.camera.cam_from_object = scene.rig.cam_from_acq[view];
  return f;
}

// Truth of an arbitrary camera under one point light of `intensity` (W/sr) at `light`.
Image TruthImage(const sim::Tracer& tracer, const CameraIntrinsics& k, const Rigid3d& cam_from_acq,
                 const Eigen::Vector3d& light, const Eigen::Vector3f& intensity, Image* alpha,
                 std::vector<int32_t>* material = nullptr) {
  sim::ViewGeometry g;
  tracer.TraceView(k, cam_from_acq, &g);
  Image img(k.width, k.height, 3);
  tracer.ShadeLamp(g, light, intensity, img.data.data());
  *alpha = Image(k.width, k.height, 1);
  for (size_t i = 0; i < img.pixels(); ++i) alpha->data[i] = g.alpha[i];
  if (material) {
    material->resize(img.pixels());
    for (size_t i = 0; i < img.pixels(); ++i) (*material)[i] = g.material[i * g.spp];
  }
  return img;
}

void AddAccuracy(SuiteReport* rep, const std::string& name, const Image& img, const Image& truth,
                 const std::vector<uint8_t>& mask, double target, const std::string& source) {
  const double psnr = render::testing::ObjectPsnr(img, truth, mask);
  const double ssim = render::testing::ObjectSsim(img, truth, mask);
  if (target > 0)
    rep->AddTarget(name + ": PSNR on object pixels", psnr, "dB", ">=", target, source);
  else
    rep->AddFigure(name + ": PSNR on object pixels", psnr, "dB");
  rep->AddFigure(name + ": SSIM on object pixels", ssim, "");
}

// Run time against error over the settings that cost time (views and lamps
// blended, the splat cut-off). The errors come from a short animation of novel views under a
// moving novel point light on the small rig's scan, against the simulator's truth: the error of
// each frame and the temporal error (of the change between consecutive frames, where popping
// between blended views or lamps shows), both RMS over the peak. The times come from the speed
// workload (the doll-scale rig's 432 views and 60 lamps, 512², five lights; 100k surfels, 530k
// with --doll), where the settings' costs are what a user waits for: on the small scan they
// differ by less than the machine's noise. The Pareto front in (time, error, temporal error),
// the presets the front suggests (its fastest, its most accurate and the knee between),
// whether the shipped presets lie on the front, and the plots (DIR/render_tradeoff.png) and
// every setting (DIR/render_tradeoff.csv).
struct TradeOff {
  std::vector<RenderOptions> settings;
  std::vector<TradeOffPoint> points;  // errors filled by TradeOffErrors, times by TradeOffTimes
  // Per setting, the RMS of the frames' second temporal difference over that of their first, on
  // a still camera's light sweep: a rendering whose ratio exceeds the truth's pops between lamps
  // (or views) where the truth changes smoothly.
  std::vector<double> second_over_first;
  double truth_second_over_first = 0;
  // Per setting, PSNR of the captured, novel and wave frames (SettingsAccuracy).
  std::vector<std::array<double, 3>> frame_psnr;
};

// A setting pops when its ratio exceeds the truth's by more than this share: the truth's own
// frames are not smooth in this measure (shadow edges and highlights cross pixels in steps).
constexpr double kPopMargin = 0.1;

// RMS of the second temporal difference over RMS of the first, on pixels inside every mask of
// the three (or two) frames involved.
double SecondOverFirst(const std::vector<Image>& img,
                       const std::vector<std::vector<uint8_t>>& masks) {
  double s1 = 0, n1 = 0, s2 = 0, n2 = 0;
  for (size_t t = 0; t + 1 < img.size(); ++t)
    for (size_t i = 0; i < masks[t].size(); ++i) {
      if (!masks[t][i] || !masks[t + 1][i]) continue;
      for (int c = 0; c < 3; ++c) {
        const size_t k = 3 * i + c;
        const double d1 = double(img[t + 1].data[k]) - img[t].data[k];
        s1 += d1 * d1;
        n1 += 1;
        if (t + 2 < img.size() && masks[t + 2][i]) {
          const double d2 = double(img[t + 2].data[k]) - 2.0 * img[t + 1].data[k] + img[t].data[k];
          s2 += d2 * d2;
          n2 += 1;
        }
      }
    }
  return n1 > 0 && n2 > 0 && s1 > 0 ? std::sqrt(s2 / n2) / std::sqrt(s1 / n1) : 0.0;
}

// Frames of an animation with the truth's images and object masks.
struct TruthAnimation {
  std::vector<FrameSpec> frames;
  std::vector<Image> truths;
  std::vector<std::vector<uint8_t>> masks;
};

// `moving`: the animation of the errors; `sweep`: the still camera's light sweep of the popping
// ratio (SecondOverFirst).
TradeOff TradeOffErrors(const RenderScene& scene, const TruthAnimation& moving,
                        const TruthAnimation& sweep) {
  const std::vector<FrameSpec>& frames = moving.frames;
  const std::vector<Image>& truths = moving.truths;
  const std::vector<std::vector<uint8_t>>& masks = moving.masks;
  TradeOff out;
  for (int kv : {1, 2, 3, 4, 6})
    for (int kl : {1, 2, 3, 4})
      for (double cutoff : {2.0, 2.5, 3.0}) {
        RenderOptions ro;
        ro.k_views = kv;
        ro.k_lamps = kl;
        ro.cutoff_sigmas = cutoff;
        out.settings.push_back(ro);
      }
  const size_t nf = frames.size();
  out.truth_second_over_first = SecondOverFirst(sweep.truths, sweep.masks);
  double peak = 0;
  for (size_t t = 0; t < nf; ++t)
    peak = std::max(peak, render::testing::MaskPeak(truths[t], masks[t]));
  for (const RenderOptions& ro : out.settings) {
    std::vector<Image> img(nf);
    FrameRenderer r(scene, ro);
    for (size_t t = 0; t < nf; ++t) r.Render(frames[t], &img[t]);
    double se = 0, n = 0, se_t = 0, n_t = 0;
    for (size_t t = 0; t < nf; ++t)
      for (size_t i = 0; i < masks[t].size(); ++i) {
        if (masks[t][i])
          for (int c = 0; c < 3; ++c) {
            const double d = double(img[t].data[3 * i + c]) - truths[t].data[3 * i + c];
            se += d * d;
            n += 1;
          }
        if (t + 1 < nf && masks[t][i] && masks[t + 1][i])
          for (int c = 0; c < 3; ++c) {
            const size_t k = 3 * i + c;
            const double d = (double(img[t + 1].data[k]) - img[t].data[k]) -
                             (double(truths[t + 1].data[k]) - truths[t].data[k]);
            se_t += d * d;
            n_t += 1;
          }
      }
    TradeOffPoint p;
    p.label =
        fmt::format("k_views={} k_lamps={} cutoff={}", ro.k_views, ro.k_lamps, ro.cutoff_sigmas);
    p.error = std::sqrt(se / std::max(n, 1.0)) / peak;
    p.temporal_error = std::sqrt(se_t / std::max(n_t, 1.0)) / peak;
    {
      std::vector<Image> swept(sweep.frames.size());
      FrameRenderer rs(scene, ro);
      for (size_t t = 0; t < swept.size(); ++t) rs.Render(sweep.frames[t], &swept[t]);
      out.second_over_first.push_back(SecondOverFirst(swept, sweep.masks));
    }
    for (const EnumName<RenderPreset>& named : kRenderPresetNames) {
      RenderOptions preset;
      RenderOptions::FromPreset(named.value, &preset);
      if (preset.k_views == ro.k_views && preset.k_lamps == ro.k_lamps &&
          preset.cutoff_sigmas == ro.cutoff_sigmas && preset.low_pass == ro.low_pass)
        p.preset = named.name;
    }
    out.points.push_back(p);
  }
  return out;
}

void TradeOffTimes(const BenchOptions& o, const RenderScene& scene, const FrameSpec& frame,
                   int64_t surfels, TradeOff* sweep, SuiteReport* rep) {
  std::vector<TradeOffPoint>& points = sweep->points;
  // Round-robin: every setting once per round, so a change of the machine's load during the
  // sweep falls on all settings alike; the median of the rounds per setting.
  const int rounds = std::max(3, std::min(5, o.repeats));
  {
    // One untimed frame with the costliest setting first: the reflectance file's pages and the
    // allocator's arenas are then warm for every setting of the first round alike.
    RenderOptions warm;
    warm.k_views = 6;
    warm.k_lamps = 4;
    FrameRenderer r(scene, warm);
    Image img;
    r.Render(frame, &img);
  }
  std::vector<std::vector<double>> runs(sweep->settings.size());
  for (int k = 0; k < rounds; ++k)
    for (size_t s = 0; s < sweep->settings.size(); ++s) {
      // The second frame of a fresh renderer: its buffers allocated and faulted in by the first,
      // as in an animation (the first frame's allocation varies by tens of per cent from run to
      // run).
      Image img;
      FrameRenderer r(scene, sweep->settings[s]);
      r.Render(frame, &img);
      const auto t0 = std::chrono::steady_clock::now();
      r.Render(frame, &img);
      runs[s].push_back(
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
  // Per setting, the spread of its rounds about the median: the range, or with five rounds or
  // more the range without the fastest and the slowest (one outlier each way does not set it).
  std::vector<double> spread;
  for (size_t s = 0; s < runs.size(); ++s) {
    std::vector<double>& r = runs[s];
    std::sort(r.begin(), r.end());
    const double median = r[r.size() / 2];
    points[s].seconds = median;
    const size_t cut = r.size() >= 5 ? 1 : 0;
    spread.push_back((r[r.size() - 1 - cut] - r[cut]) / median);
  }
  auto db = [](double e) { return -20 * std::log10(e); };
  // The timing noise: the median over settings of that spread, at least 2 %.
  std::nth_element(spread.begin(), spread.begin() + spread.size() / 2, spread.end());
  const double tolerance = std::max(0.02, spread[spread.size() / 2]);
  const std::vector<int> front = ParetoFront(points, tolerance), errors = ErrorFront(points);
  rep->AddFigure("trade-off: settings measured", double(points.size()), "settings");
  rep->AddFigure("trade-off: times from the speed workload's frame, surfels", double(surfels),
                 "surfels");
  rep->AddFigure("trade-off: timing noise (median spread of rounds; times closer do not decide)",
                 100 * tolerance, "%");
  rep->AddFigure("trade-off: settings on the Pareto front (time, error, temporal error)",
                 double(front.size()), "settings");
  rep->AddFigure("trade-off: settings on the error front (time ignored)", double(errors.size()),
                 "settings");
  const std::vector<int> suggested = ChoosePresets(points, front);
  for (size_t i = 0; i < suggested.size(); ++i) {
    const TradeOffPoint& p = points[suggested[i]];
    const char* name = kRenderPresetNames[suggested.size() == 3 ? i : (i == 0 ? 0 : 2)].name;
    spdlog::info("bench: the front suggests {} = {} ({:.3f} s, {:.2f} dB, temporal {:.2f} dB)",
                 name, p.label, p.seconds, db(p.error), db(p.temporal_error));
    rep->AddFigure(fmt::format("trade-off: front's {} ({}): time", name, p.label), p.seconds, "s");
    rep->AddFigure(fmt::format("trade-off: front's {} ({}): PSNR", name, p.label), db(p.error),
                   "dB");
    rep->AddFigure(fmt::format("trade-off: front's {} ({}): temporal PSNR", name, p.label),
                   db(p.temporal_error), "dB");
  }
  // Popping: settings whose second temporal difference under the still camera's light sweep,
  // against their first, exceeds the truth's ratio by more than kPopMargin.
  rep->AddFigure("light sweep: truth's second / first temporal difference",
                 sweep->truth_second_over_first, "");
  std::string popping;
  int pops = 0;
  const double pop_bound = sweep->truth_second_over_first * (1 + kPopMargin);
  for (size_t i = 0; i < points.size(); ++i)
    if (sweep->second_over_first[i] > pop_bound) {
      ++pops;
      popping += (popping.empty() ? "" : "; ") + points[i].label;
    }
  rep->AddFigure(fmt::format("light sweep: settings that pop (second / first temporal difference "
                             "above the truth's by more than {:.0f} %)",
                             100 * kPopMargin),
                 double(pops), "settings");
  spdlog::info("bench: settings that pop under the light sweep: {}",
               popping.empty() ? "none" : popping);
  for (const EnumName<RenderPreset>& named : kRenderPresetNames) {
    const char* name = named.name;
    bool found = false, on_front = false;
    for (size_t i = 0; i < points.size(); ++i)
      if (points[i].preset == name) {
        found = true;
        on_front = std::find(front.begin(), front.end(), int(i)) != front.end();
        rep->AddFigure(fmt::format("trade-off: preset {}: time", name), points[i].seconds, "s");
        rep->AddFigure(fmt::format("trade-off: preset {}: PSNR over the animation", name),
                       db(points[i].error), "dB");
        rep->AddFigure(fmt::format("trade-off: preset {}: temporal PSNR", name),
                       db(points[i].temporal_error), "dB");
        rep->AddFigure(
            fmt::format("light sweep: preset {}: second / first temporal difference", name),
            sweep->second_over_first[i], "");
      }
    rep->AddTarget(fmt::format("trade-off: preset {} lies on the Pareto front", name),
                   found && on_front ? 1 : 0, "", ">=", 1, "render trade-off target");
  }
  if (!o.out_dir.empty()) {
    const std::string what =
        fmt::format("16 frames of the small rig; time at {}k surfels", (surfels + 500) / 1000);
    cv::Mat plot;
    cv::hconcat(PlotTradeOff(points, front, what, "RMS error / peak"),
                PlotTradeOff(points, front, what, "temporal RMS error / peak", true), plot);
    WritePng(fs::path(o.out_dir) / "render_tradeoff.png", plot);
    std::string csv =
        "setting,seconds,psnr_db,temporal_psnr_db,second_over_first,captured_psnr_db,"
        "novel_psnr_db,wave_psnr_db,on_front,on_error_front,preset\n";
    for (size_t i = 0; i < points.size(); ++i) {
      auto on = [&](const std::vector<int>& f) {
        return std::find(f.begin(), f.end(), int(i)) != f.end() ? 1 : 0;
      };
      const std::array<double, 3>& fp = sweep->frame_psnr[i];
      csv += fmt::format("{},{:.6f},{:.4f},{:.4f},{:.4f},{:.4f},{:.4f},{:.4f},{},{},{}\n",
                         points[i].label, points[i].seconds, db(points[i].error),
                         db(points[i].temporal_error), sweep->second_over_first[i], fp[0], fp[1],
                         fp[2], on(front), on(errors), points[i].preset);
    }
    WriteFileAtomic(fs::path(o.out_dir) / "render_tradeoff.csv", csv);
  }
}

// The accuracy scene: the small reference rig's simulated scan, loaded for rendering, and the
// view, step and lamp the figures use.
struct AccuracyScene {
  std::unique_ptr<sim::SimWorld> world;
  RenderScene scene;
  Eigen::Vector3f lamp_intensity;
  int cam = 0, step = 0, lamp = 0, view = 0;
  RenderOptions ro;  // the default (balanced) for the mapping, invariance and stress figures
};

// One accuracy frame with its truth and object mask.
struct TruthFrame {
  FrameSpec frame;
  Image truth;
  std::vector<uint8_t> mask;
};

// A captured view under a captured lamp.
TruthFrame CapturedTruth(const AccuracyScene& a) {
  TruthFrame t;
  t.frame = ViewFrame(a.scene, a.view);
  t.frame.lights.push_back(
      {true, a.scene.rig.lamp_in_acq[a.step][a.lamp], Eigen::Vector3d::Ones()});
  Image alpha;
  t.truth = a.world->RenderView(a.cam, a.step, a.lamp, false, &alpha);
  t.mask = render::testing::ObjectMask(alpha);
  return t;
}

// The eye of the novel view: between two cameras and two table steps.
Eigen::Vector3d NovelEye(const AccuracyScene& a) {
  const CalibratedRig& cr = a.scene.rig;
  const Eigen::Vector3d c0 = cr.cam_from_acq[cr.ViewIndex(a.cam, a.step)].Center();
  const Eigen::Vector3d c1 = cr.cam_from_acq[cr.ViewIndex(std::min(a.cam + 1, cr.NumCameras() - 1),
                                                          (a.step + 1) % cr.steps)]
                                 .Center();
  return 0.5 * (c0 + c1);
}

// A camera (the accuracy view's intrinsics) under one white point light, and the truth.
TruthFrame PointLightTruth(const AccuracyScene& a, const Rigid3d& cam_from_object,
                           const Eigen::Vector3d& light) {
  TruthFrame t;
  t.frame = ViewFrame(a.scene, a.view);
  t.frame.camera.cam_from_object = cam_from_object;
  t.frame.lights.push_back({true, light, Eigen::Vector3d::Ones()});
  Image alpha;
  t.truth = TruthImage(a.world->tracer(), t.frame.camera.intrinsics, cam_from_object, light,
                       a.lamp_intensity, &alpha);
  t.mask = render::testing::ObjectMask(alpha);
  return t;
}

// The novel view under a novel point light.
TruthFrame NovelTruth(const AccuracyScene& a) {
  return PointLightTruth(a, Rigid3d::LookAt(NovelEye(a), {0, 0, 0.1}, {0, 0, 1}),
                         Eigen::Vector3d(0.9, -0.7, 1.1));
}

// The paper's Fig. 13 wave at 5% of the doll's height (configs/anims/wave.yaml at t = 0.5 s)
// under the captured lamp.
TruthFrame WaveTruth(const AccuracyScene& a) {
  SinusoidalWarp wave;
  wave.amplitude_m = 0.05 * 0.23;
  wave.wavelength_m = 0.12;
  wave.phase_rad = std::numbers::pi / 2;
  TruthFrame t;
  t.frame = ViewFrame(a.scene, a.view);
  t.frame.warp = Warp({wave});
  t.frame.lights.push_back(
      {true, a.scene.rig.lamp_in_acq[a.step][a.lamp], Eigen::Vector3d::Ones()});
  Image alpha;
  t.truth = sim::RenderWarpedView(*a.world, t.frame.warp, a.cam, a.step, a.lamp, &alpha);
  t.mask = render::testing::ObjectMask(alpha);
  return t;
}

// The three single-frame figures (captured, novel, wave PSNR) of every setting of the sweep,
// for the CSV: the presets are chosen against them too.
void SettingsAccuracy(const AccuracyScene& a, TradeOff* sweep) {
  const TruthFrame frames[3] = {CapturedTruth(a), NovelTruth(a), WaveTruth(a)};
  for (const RenderOptions& ro : sweep->settings) {
    std::array<double, 3> psnr;
    for (int k = 0; k < 3; ++k) {
      FrameRenderer r(a.scene, ro);
      Image img;
      r.Render(frames[k].frame, &img);
      psnr[k] = render::testing::ObjectPsnr(img, frames[k].truth, frames[k].mask);
    }
    sweep->frame_psnr.push_back(psnr);
  }
}

// A captured view under a captured lamp.
void CapturedViewAccuracy(const AccuracyScene& a, SuiteReport* rep) {
  const TruthFrame t = CapturedTruth(a);
  for (const EnumName<RenderPreset>& named : kRenderPresetNames) {
    RenderOptions po;
    RenderOptions::FromPreset(named.value, &po);
    FrameRenderer r(a.scene, po);
    Image img;
    r.Render(t.frame, &img);
    AddAccuracy(rep, std::string("captured view, captured lamp, ") + named.name, img, t.truth,
                t.mask, named.value == RenderPreset::kBalanced ? 38 : 0, "render target");
  }
}

// A novel view (between two cameras and two table steps) under a novel point light.
TradeOff NovelViewAccuracy(const AccuracyScene& a, SuiteReport* rep) {
  sim::SimWorld& world = *a.world;
  const RenderScene& scene = a.scene;
  const int view = a.view;
  const Eigen::Vector3f lamp_intensity = a.lamp_intensity;
  const Eigen::Vector3d eye = NovelEye(a);
  {
    const TruthFrame t = NovelTruth(a);
    for (const EnumName<RenderPreset>& named : kRenderPresetNames) {
      RenderOptions po;
      RenderOptions::FromPreset(named.value, &po);
      FrameRenderer r(scene, po);
      Image img;
      r.Render(t.frame, &img);
      AddAccuracy(rep, std::string("novel view, novel point light, ") + named.name, img, t.truth,
                  t.mask, named.value == RenderPreset::kBalanced ? 30 : 0, "render target");
    }
  }
  // The trade-off sweep's animation: the eye swings ±12° about the table's axis through novel
  // views while the light sweeps 120° of azimuth about the eye's and rises from 10° to 50° of
  // elevation, at 1.5 m, over 16 frames: it crosses many lamp directions, so popping between
  // lamps shows in the temporal error.
  TruthAnimation moving, sweep;
  std::vector<FrameSpec>& frames = moving.frames;
  std::vector<Image>& truths = moving.truths;
  std::vector<std::vector<uint8_t>>& masks = moving.masks;
  constexpr int kSweepFrames = 16;
  const double eye_az = std::atan2(eye.y(), eye.x());
  for (int t = 0; t < kSweepFrames; ++t) {
    const double u = t / double(kSweepFrames - 1) - 0.5;
    const Eigen::AngleAxisd swing(u * 24 * std::numbers::pi / 180, Eigen::Vector3d::UnitZ());
    const double az = eye_az + u * 120 * std::numbers::pi / 180;
    const double el = (30 + u * 40) * std::numbers::pi / 180;
    FrameSpec ft = ViewFrame(scene, view);
    ft.time_s = t / 24.0;
    ft.warp_still = t > 0;  // as srf render marks an animation without a warp
    ft.camera.cam_from_object = Rigid3d::LookAt(swing * eye, {0, 0, 0.1}, {0, 0, 1});
    const Eigen::Vector3d lt = 1.5 * Eigen::Vector3d(std::cos(el) * std::cos(az),
                                                     std::cos(el) * std::sin(az), std::sin(el)) +
                               Eigen::Vector3d(0, 0, 0.1);
    ft.lights.push_back({true, lt, Eigen::Vector3d::Ones()});
    Image at;
    truths.push_back(TruthImage(world.tracer(), ft.camera.intrinsics, ft.camera.cam_from_object, lt,
                                lamp_intensity, &at));
    masks.push_back(render::testing::ObjectMask(at));
    frames.push_back(ft);
  }
  // The popping measure's animation: the eye still, the light sweeping 180° of azimuth about the
  // eye's and rising from 10° to 50°, at 1.5 m, over 16 frames (the measure of the render
  // issue: the frames' second temporal difference against their first).
  for (int t = 0; t < kSweepFrames; ++t) {
    const double u = t / double(kSweepFrames - 1) - 0.5;
    const double az = eye_az + u * 180 * std::numbers::pi / 180;
    const double el = (30 + u * 40) * std::numbers::pi / 180;
    FrameSpec ft = ViewFrame(scene, view);
    ft.time_s = t / 24.0;
    ft.warp_still = t > 0;
    ft.camera.cam_from_object = Rigid3d::LookAt(eye, {0, 0, 0.1}, {0, 0, 1});
    const Eigen::Vector3d lt = 1.5 * Eigen::Vector3d(std::cos(el) * std::cos(az),
                                                     std::cos(el) * std::sin(az), std::sin(el)) +
                               Eigen::Vector3d(0, 0, 0.1);
    ft.lights.push_back({true, lt, Eigen::Vector3d::Ones()});
    Image at;
    sweep.truths.push_back(TruthImage(world.tracer(), ft.camera.intrinsics,
                                      ft.camera.cam_from_object, lt, lamp_intensity, &at));
    sweep.masks.push_back(render::testing::ObjectMask(at));
    sweep.frames.push_back(ft);
  }
  return TradeOffErrors(scene, moving, sweep);
}

// Choices of the renderer against the truth, with the balanced preset: the impostor-normal light
// cut on and off (a light from the front and one from behind the object), Zwicker's EWA
// normalisation on and off in a minified view (the camera four times farther), and the most
// negative sample of those frames (the clamp of render/shading.h keeps it at 0).
void RendererChoices(const AccuracyScene& a, SuiteReport* rep) {
  const RenderScene& scene = a.scene;
  const Eigen::Vector3d eye = a.scene.rig.cam_from_acq[a.view].Center();
  RenderOptions base;
  RenderOptions::FromPreset(RenderPreset::kBalanced, &base);
  float lowest = 0;
  auto render = [&](const RenderOptions& ro, const FrameSpec& f) {
    FrameRenderer r(scene, ro);
    Image img;
    r.Render(f, &img);
    for (float x : img.data) lowest = std::min(lowest, x);
    return img;
  };
  const Eigen::Vector3d front = 1.4 * eye.normalized() + Eigen::Vector3d(0.3, 0.2, 0.4);
  const Eigen::Vector3d behind(-1.1 * eye.x(), -1.1 * eye.y(), 0.6);
  const Eigen::Vector3d centre(0, 0, 0.1);
  for (const auto& [where, light] :
       std::vector<std::pair<std::string, Eigen::Vector3d>>{{"front", front}, {"behind", behind}}) {
    const TruthFrame t = PointLightTruth(a, Rigid3d::LookAt(eye, centre, {0, 0, 1}), light);
    RenderOptions cut = base;
    cut.light_cut = true;
    AddAccuracy(rep, "light from the " + where + ", no light cut (balanced)", render(base, t.frame),
                t.truth, t.mask, 0, "");
    AddAccuracy(rep, "light from the " + where + ", impostor-normal light cut",
                render(cut, t.frame), t.truth, t.mask, 0, "");
  }
  {
    const TruthFrame t =
        PointLightTruth(a, Rigid3d::LookAt(centre + 4 * (eye - centre), centre, {0, 0, 1}), front);
    RenderOptions plain = base;
    plain.ewa_normalization = false;
    AddAccuracy(rep, "minified view (camera 4x farther), EWA normalised", render(base, t.frame),
                t.truth, t.mask, 0, "");
    AddAccuracy(rep, "minified view (camera 4x farther), EWA unnormalised", render(plain, t.frame),
                t.truth, t.mask, 0, "");
  }
  rep->AddTarget("most negative sample of these frames", lowest, "", ">=", 0,
                 "render issue: frames are never negative");
}

// Frame 25 of configs/anims/fig17.yaml (the doll bent and twisted under three coloured point
// lights, the frame whose seams the render issue showed) against the truth, with the balanced
// preset, the same with the impostor-normal light cut and linear ULR weights, and the earlier
// balanced settings (4 views x 1 lamp, light cut, linear). With out_dir, the picture
// fig17_frame25_vs_truth.png: render, truth and |render - truth| x 4 at one exposure.
void Fig17FrameAccuracy(const AccuracyScene& a, const std::string& out_dir, SuiteReport* rep) {
  constexpr int kFrame = 25;
  const render::Animation anim =
      render::LoadAnimation((fs::path(SRF_SOURCE_DIR) / "configs/anims/fig17.yaml").string());
  const FrameSpec f =
      anim.Frame(anim.TimeOfFrame(kFrame), -1, a.scene.rig, anim.Lights(a.scene.rig));
  // The truth as `srf sim score` traces it (pipeline/score.h); the scan is the truth's own, so the
  // gauge is the identity and the radiance scale 1.
  const pipeline::TruthFrameImage t =
      pipeline::TraceTruthFrame(*a.world, f, Rigid3d(), a.scene.lamp_distance_m);
  const Image& truth = t.radiance;
  const int w = truth.width, h = truth.height;
  const std::vector<uint8_t> mask = render::testing::ObjectMask(t.alpha);
  RenderOptions balanced, cut, earlier;
  RenderOptions::FromPreset(RenderPreset::kBalanced, &balanced);
  cut = balanced;
  cut.light_cut = true;
  cut.view_weights = cut.lamp_weights = render::BlendWeights::kLinear;
  earlier = cut;
  earlier.k_views = 4;
  earlier.k_lamps = 1;
  Image shown;
  for (const auto& [label, ro] : std::vector<std::pair<std::string, RenderOptions>>{
           {"balanced", balanced},
           {"balanced with the light cut and linear weights", cut},
           {"4 views x 1 lamp, light cut, linear weights (the earlier balanced)", earlier}}) {
    FrameRenderer r(a.scene, ro);
    Image img;
    r.Render(f, &img);
    AddAccuracy(rep, "fig17 frame 25 (bent, twisted, 3 coloured lights), " + label, img, truth,
                mask, 0, "");
    if (label == "balanced") shown = img;
  }
  if (out_dir.empty()) return;
  // One exposure for the three: the truth's 99.5th percentile on the object half a stop below
  // white (as srf render picks it from a captured image).
  std::vector<float> values;
  for (size_t i = 0; i < mask.size(); ++i)
    if (mask[i])
      for (int c = 0; c < 3; ++c) values.push_back(truth.data[3 * i + c]);
  double stops = 0;
  if (!values.empty()) {
    const size_t k = std::min(values.size() - 1, size_t(0.995 * double(values.size())));
    std::nth_element(values.begin(), values.begin() + k, values.end());
    if (values[k] > 0) stops = -std::log2(double(values[k])) - 0.5;
  }
  Image error(w, h, 3);
  for (size_t j = 0; j < error.data.size(); ++j)
    error.data[j] = 4.f * std::abs(shown.data[j] - truth.data[j]);
  cv::Mat row;
  cv::hconcat(std::vector<cv::Mat>{TonemapToSrgb8(shown, stops), TonemapToSrgb8(truth, stops),
                                   TonemapToSrgb8(error, stops)},
              row);
  WritePng(fs::path(out_dir) / "fig17_frame25_vs_truth.png", row);
}

// The wave frame's accuracy per preset.
void WaveAccuracy(const AccuracyScene& a, SuiteReport* rep) {
  const TruthFrame t = WaveTruth(a);
  for (const EnumName<RenderPreset>& named : kRenderPresetNames) {
    RenderOptions po;
    RenderOptions::FromPreset(named.value, &po);
    FrameRenderer r(a.scene, po);
    Image img;
    const FrameStats st = r.Render(t.frame, &img);
    AddAccuracy(rep, std::string("sinusoidal warp, 5% of height, ") + named.name, img, t.truth,
                t.mask, named.value == RenderPreset::kBalanced ? 28 : 0, "render target");
    if (named.value == RenderPreset::kBalanced)
      rep->AddFigure("sinusoidal warp: impostor fall-backs",
                     double(st.impostor.surfels - st.impostor.regular), "surfels");
  }
}

// The paper's central claim: L against the normalised inverse Jacobian and no mapping, under
// shear and stretch, on the braid (anisotropic Ward) and on the whole object.
void MappingComparison(const AccuracyScene& a, SuiteReport* rep) {
  sim::SimWorld& world = *a.world;
  const RenderScene& scene = a.scene;
  const CalibratedRig& cr = a.scene.rig;
  const int steps = a.scene.rig.steps;
  const int cam = a.cam;
  const int lamp = a.lamp;
  const Eigen::Vector3f lamp_intensity = a.lamp_intensity;
  const RenderOptions& ro = a.ro;
  const int braid_part = world.scene().FindPart("braid");
  const int braid = braid_part >= 0 ? world.scene().parts[braid_part].material : -1;
  AffineWarp shear;
  shear.matrix << 1, 0, 0.6, 0, 1, 0, 0, 0, 1;
  shear.center_m = {0, 0, 0.12};
  // Stretched by 1.6 along an axis 45° between x and z: the braid's axis and its
  // circumference are sheared against each other, so u and v are no longer orthogonal.
  StretchWarp stretch;
  stretch.scale = {1.6, 1.0, 1.0};
  stretch.axes = Eigen::AngleAxisd(std::numbers::pi / 4, Eigen::Vector3d::UnitY());
  stretch.center_m = {-0.022, 0, 0.17};
  // The braid hangs at −x: the view from the table's opposite side sees it. Every lamp
  // direction of that table step lights it in turn; the braid's pixels are split by the truth's
  // shadow ray at the pixel centre (in the warped scene). Captured reflectance carries the rest
  // pose's shadows, which no direction mapping moves with the surface (an affine warp maps the
  // rest ray along J⁻¹ l onto the warped ray along l, so the inverse Jacobian finds the warped
  // shadows of nearby geometry, L does not): the material's appearance, which the claim is
  // about, is measured on the lit pixels; the shadowed ones are reported beside. Lamp `lamp`'s
  // figures on all braid pixels are the single-light measurement this replaced (under the
  // stretch that lamp leaves 515 of the braid's 529 pixels in shadow).
  const int bstep = steps / 2, bview = cr.ViewIndex(cam, bstep);
  const std::vector<Eigen::Vector3d>& lights = cr.lamp_in_acq[bstep];
  const std::span<const EnumName<DirectionMapping>> mappings = kDirectionMappingNames;
  for (const auto& [wname, warp] : std::vector<std::pair<std::string, Warp>>{
           {"shear", Warp({shear})}, {"stretch", Warp({stretch})}}) {
    const sim::SurfaceMap map = sim::WarpSurfaceMap(warp);
    const sim::Tracer warped(world.scene(), world.tracer().options(), &map);
    // Per mapping: squared errors over the whole object's peak², summed over lights, and the
    // sample counts, for lit braid, shadowed braid and object pixels.
    struct Sums {
      double lit = 0, shadowed = 0, object = 0;
    };
    std::vector<Sums> se(mappings.size());
    Sums count;
    std::vector<double> single_light_braid(mappings.size());
    for (size_t li = 0; li < lights.size(); ++li) {
      const Eigen::Vector3d& light = lights[li];
      FrameSpec f = ViewFrame(scene, bview);
      f.warp = warp;
      f.lights.push_back({true, light, Eigen::Vector3d::Ones()});
      Image alpha;
      std::vector<int32_t> material;
      const Image truth = TruthImage(warped, f.camera.intrinsics, f.camera.cam_from_object, light,
                                     lamp_intensity, &alpha, &material);
      const std::vector<uint8_t> object = render::testing::ObjectMask(alpha);
      const double peak = render::testing::MaskPeak(truth, object);
      if (!(peak > 0)) continue;
      sim::ViewGeometry g;
      warped.TraceView(f.camera.intrinsics, f.camera.cam_from_object, &g);
      // 0: not braid, 1: braid lit, 2: braid shadowed.
      std::vector<uint8_t> cls(object.size(), 0);
      for (size_t i = 0; i < object.size(); ++i) {
        if (!object[i] || material[i] != braid) continue;
        const size_t k = i * g.spp;
        const Eigen::Vector3d p(g.px[k], g.py[k], g.pz[k]), n(g.gx[k], g.gy[k], g.gz[k]);
        cls[i] = (light - p).dot(n) > 0 && !warped.Occluded(p + 1e-4 * n, light) ? 1 : 2;
      }
      for (size_t i = 0; i < object.size(); ++i) {
        count.object += 3 * object[i];
        count.lit += 3 * (cls[i] == 1);
        count.shadowed += 3 * (cls[i] == 2);
      }
      for (size_t m = 0; m < mappings.size(); ++m) {
        RenderOptions mo = ro;
        mo.mapping = mappings[m].value;
        FrameRenderer r(scene, mo);
        Image img;
        r.Render(f, &img);
        double braid_se = 0, braid_n = 0;
        for (size_t i = 0; i < object.size(); ++i) {
          if (!object[i]) continue;
          double e = 0;
          for (int c = 0; c < 3; ++c) {
            const double d = double(img.data[3 * i + c]) - truth.data[3 * i + c];
            e += d * d / (peak * peak);
          }
          se[m].object += e;
          if (cls[i] == 1) se[m].lit += e;
          if (cls[i] == 2) se[m].shadowed += e;
          if (cls[i]) braid_se += e, braid_n += 3;
        }
        if (int(li) == lamp)
          single_light_braid[m] = 10 * std::log10(braid_n / std::max(braid_se, 1e-30));
      }
    }
    auto psnr = [](double e, double n) { return 10 * std::log10(n / std::max(e, 1e-30)); };
    const std::string nl = fmt::format("{} lights", lights.size());
    for (size_t m = 0; m < mappings.size(); ++m) {
      const std::string mapping = mappings[m].name;
      rep->AddFigure(fmt::format("{}: mapping {}: PSNR on the braid, lit, {}", wname, mapping, nl),
                     psnr(se[m].lit, count.lit), "dB");
      rep->AddFigure(
          fmt::format("{}: mapping {}: PSNR on the braid, shadowed, {}", wname, mapping, nl),
          psnr(se[m].shadowed, count.shadowed), "dB");
      rep->AddFigure(fmt::format("{}: mapping {}: PSNR on the object, {}", wname, mapping, nl),
                     psnr(se[m].object, count.object), "dB");
      rep->AddFigure(
          fmt::format("{}: mapping {}: PSNR on the braid, lamp {} alone (the earlier measure)",
                      wname, mapping, lamp),
          single_light_braid[m], "dB");
      if (m == 0) continue;
      const double d_lit = psnr(se[0].lit, count.lit) - psnr(se[m].lit, count.lit);
      const double d_shadow =
          psnr(se[0].shadowed, count.shadowed) - psnr(se[m].shadowed, count.shadowed);
      const double d_object = psnr(se[0].object, count.object) - psnr(se[m].object, count.object);
      if (mapping == "rigid_bisector") {
        rep->AddFigure(
            fmt::format("{}: L minus L with eqs. 8-9 on the surfel basis, braid lit", wname), d_lit,
            "dB");
        continue;
      }
      rep->AddTarget(fmt::format("{}: L minus {} on the braid, lit pixels", wname, mapping), d_lit,
                     "dB", ">=", 0, "L must be best");
      rep->AddFigure(fmt::format("{}: L minus {} on the braid, shadowed pixels", wname, mapping),
                     d_shadow, "dB");
      rep->AddFigure(fmt::format("{}: L minus {} on the object", wname, mapping), d_object, "dB");
    }
    rep->AddFigure(fmt::format("{}: braid samples lit, {}", wname, nl), count.lit / 3, "px");
    rep->AddFigure(fmt::format("{}: braid samples shadowed, {}", wname, nl), count.shadowed / 3,
                   "px");
  }
}

// Invariance: a rigid warp with the camera and the light moved by the same motion.
void RigidInvariance(const AccuracyScene& a, SuiteReport* rep) {
  const RenderScene& scene = a.scene;
  const int view = a.view;
  const RenderOptions& ro = a.ro;
  FrameSpec base = ViewFrame(scene, view);
  base.camera.cam_from_object = Rigid3d::LookAt({0.7, -0.6, 0.5}, {0, 0, 0.1}, {0, 0, 1});
  base.lights.push_back({true, Eigen::Vector3d(0.4, 0.9, 1.0), Eigen::Vector3d::Ones()});
  RigidWarp rw;
  rw.rotation = Eigen::AngleAxisd(0.9, Eigen::Vector3d(0.2, -0.3, 1).normalized());
  rw.translation_m = {0.1, -0.05, 0.02};
  rw.center_m = {0, 0, 0.1};
  const Rigid3d object_from_acq(rw.rotation,
                                rw.center_m + rw.translation_m - rw.rotation * rw.center_m);
  FrameSpec moved = base;
  moved.warp = Warp({rw});
  moved.camera.cam_from_object = base.camera.cam_from_object * object_from_acq.Inverse();
  for (LightSample& l : moved.lights)
    l.position_or_direction = object_from_acq * l.position_or_direction;
  FrameRenderer ra(scene, ro), rb(scene, ro);
  Image ia, ib;
  ra.Render(base, &ia);
  rb.Render(moved, &ib);
  const std::vector<uint8_t> all(ia.pixels(), 1);
  rep->AddTarget("rigid invariance: PSNR moved against still",
                 std::min(200.0, render::testing::ObjectPsnr(ib, ia, all)), "dB", ">=", 50,
                 "render target");
}

// Stress: fold, collapse, mirror; a light on the surface; every view occluded for some
// surfels; object scales 1e-3 and 1e3.
void StressWarps(const AccuracyScene& a, SuiteReport* rep) {
  const RenderScene& scene = a.scene;
  const CalibratedRig& cr = a.scene.rig;
  const int step = a.step;
  const int view = a.view;
  const RenderOptions& ro = a.ro;
  StretchWarp mirror;
  mirror.scale = {-1, 1, 1};
  AffineWarp collapse;
  collapse.matrix = Eigen::Matrix3d::Identity();
  collapse.matrix(2, 2) = 0;
  SinusoidalWarp fold;
  fold.amplitude_m = 0.04;
  fold.wavelength_m = 0.02;
  int64_t non_finite = 0, fallbacks = 0, light_skips = 0, nearest = 0, relaxed = 0;
  for (const Warp& w : {Warp({mirror}), Warp({collapse}), Warp({fold})}) {
    FrameSpec f = ViewFrame(scene, view);
    f.warp = w;
    f.lights.push_back({true, scene.surfels.p0.col(0), Eigen::Vector3d::Ones()});
    f.lights.push_back({true, cr.lamp_in_acq[step][0], Eigen::Vector3d::Ones()});
    FrameRenderer r(scene, ro);
    Image img;
    const FrameStats st = r.Render(f, &img);
    non_finite += st.non_finite_pixels + (r.colours().allFinite() ? 0 : 1);
    fallbacks += st.impostor.surfels - st.impostor.regular;
    light_skips += st.light_skips;
    nearest += st.view_blend.nearest;
    relaxed += st.view_blend.relaxed;
  }
  rep->AddTarget("stress warps: non-finite pixels or colours", double(non_finite), "", "<=", 0,
                 "render target");
  rep->AddFigure("stress warps: impostor fall-backs", double(fallbacks), "surfels");
  rep->AddFigure("stress warps: light skips (on or behind the surface)", double(light_skips),
                 "pairs");
  rep->AddFigure("stress warps: view fall-backs relaxed + nearest", double(relaxed + nearest),
                 "queries");
}

TradeOff AccuracyPart(const std::string& out_dir, SuiteReport* rep) {
  // The small reference rig (configs/rigs/sim-small.yaml): 72 views, 24 lamp directions, 256×256,
  // the doll.
  const std::string yaml = ReadFile(fs::path(SRF_SOURCE_DIR) / "configs/rigs/sim-small.yaml");
  Rig rig = ParseRig(YAML::Load(yaml), "bench-rig.yaml");
  rig.source = fs::path(SRF_SOURCE_DIR) / "configs/rigs/bench-rig.yaml";
  auto world = sim::SimWorld::FromRig(rig);
  const fs::path root = fs::temp_directory_path() / fmt::format("srf_render_bench_{}", ::getpid());
  fs::remove_all(root);
  render::testing::SimScanOptions so;
  so.spacing_m = 0.0015;
  const auto t0 = std::chrono::steady_clock::now();
  const render::testing::SimScanReport made = render::testing::WriteSimScan(*world, yaml, root, so);
  rep->AddFigure("accuracy scan: views", rig.NumViews(), "views");
  rep->AddFigure("accuracy scan: lamp directions", rig.NumLampDirections(), "lamps");
  rep->AddFigure("accuracy scan: image side",
                 sim::TrueCalibration(*world).cameras[0].intrinsics.width, "px");
  rep->AddFigure("accuracy scan: surfels", double(made.surfels), "surfels");
  rep->AddFigure("accuracy scan: reflectance PSNR (compression alone)", made.pca.total.Psnr(),
                 "dB");
  rep->AddFigure("accuracy scan: compression ratio", made.pca.total.Ratio(), "x");
  rep->AddFigure("accuracy scan: time to make",
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), "s");
  AccuracyScene a{std::move(world), render::LoadRenderScene(root, {}), {}};
  const CalibratedRig& cr = a.scene.rig;
  a.lamp_intensity = a.world->scene().lamp_intensity;
  a.cam = std::min(1, cr.NumCameras() - 1);
  a.step = cr.steps / 2;
  a.lamp = cr.NumLampDirections() / 2 + 1;
  a.view = cr.ViewIndex(a.cam, a.step);
  CapturedViewAccuracy(a, rep);
  TradeOff sweep = NovelViewAccuracy(a, rep);
  SettingsAccuracy(a, &sweep);
  RendererChoices(a, rep);
  WaveAccuracy(a, rep);
  Fig17FrameAccuracy(a, out_dir, rep);
  MappingComparison(a, rep);
  RigidInvariance(a, rep);
  StressWarps(a, rep);
  fs::remove_all(root);
  return sweep;
}

// ---- doll scale, synthetic (bench/render_fixtures.h) ----

double ProcessCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

double LoadAverage() {
  double load[1] = {0};
  return getloadavg(load, 1) == 1 ? load[0] : -1;
}

double PeakRssMiB() {
  const std::string s = ReadFile("/proc/self/status");
  const size_t at = s.find("VmHWM:");
  return at == std::string::npos ? 0 : std::stod(s.substr(at + 6)) / 1024;
}

double HeapMiB() {
  const struct mallinfo2 m = mallinfo2();
  return double(m.uordblks + m.hblkhd) / (1024.0 * 1024.0);
}

// The balanced preset's shading pass in each order: sorted, naive and the automatic choice (and
// which it chose), the shading and frame times each the median of the repeats.
void ShadingOrders(const BenchOptions& o, const RenderScene& scene, const FrameSpec& f,
                   const std::string& tag, SuiteReport* rep) {
  double shading[3] = {0, 0, 0}, frame[3] = {0, 0, 0};
  int64_t sorted_batches = 0, batches = 0;
  const render::ShadingOrder orders[3] = {
      render::ShadingOrder::kSorted, render::ShadingOrder::kNaive, render::ShadingOrder::kAuto};
  for (int k = 0; k < 3; ++k) {
    RenderOptions ro;
    RenderOptions::FromPreset(RenderPreset::kBalanced, &ro);
    ro.order = orders[k];
    FrameRenderer r(scene, ro);
    Image img;
    std::vector<double> shade;
    FrameStats st;
    frame[k] = MedianSeconds(o.repeats, [&] {
      st = r.Render(f, &img);
      shade.push_back(st.seconds_shading);
    });
    std::nth_element(shade.begin(), shade.begin() + shade.size() / 2, shade.end());
    shading[k] = shade[shade.size() / 2];
    if (orders[k] == render::ShadingOrder::kAuto) {
      sorted_batches = st.shading.sorted_batches;
      batches = st.shading.batches;
    }
  }
  rep->AddFigure(tag + "shading time sorted", shading[0], "s");
  rep->AddFigure(tag + "shading time naive", shading[1], "s");
  rep->AddFigure(tag + "shading time auto", shading[2], "s");
  rep->AddFigure(tag + "shading naive / sorted", shading[1] / shading[0], "x");
  rep->AddFigure(tag + "frame naive / sorted", frame[1] / frame[0], "x");
  rep->AddFigure(tag + "auto: batches sorted", double(sorted_batches), "batches");
  rep->AddFigure(tag + "auto: batches", double(batches), "batches");
  rep->AddFigure(tag + "shading auto / the better of sorted and naive",
                 shading[2] / std::min(shading[0], shading[1]), "x");
}

void SpeedPart(const BenchOptions& o, TradeOff* sweep, SuiteReport* rep) {
  const int n = o.doll ? 530000 : 100000;
  const fs::path file =
      fs::temp_directory_path() / fmt::format("srf_render_bench_{}.srfr", ::getpid());
  RenderScene scene = DollScaleScene(n, file);
  const FrameSpec f = DollScaleFrame();
  rep->AddFigure("speed workload: surfels", n, "surfels");
  rep->AddFigure("speed workload: views x lamps",
                 double(scene.rig.NumViews()) * scene.rig.NumLampDirections(), "images");
  rep->AddFigure("speed workload: reflectance file",
                 double(scene.reflectance->file_bytes()) / (1 << 20), "MiB");
  rep->AddFigure("threads", ThreadCount(), "threads");
  double heap = 0;
  for (const EnumName<RenderPreset>& named : kRenderPresetNames) {
    const char* preset = named.name;
    RenderOptions ro;
    RenderOptions::FromPreset(named.value, &ro);
    FrameRenderer r(scene, ro);
    Image img;
    FrameStats st;
    const double t = MedianSeconds(o.repeats, [&] { st = r.Render(f, &img); });
    heap = std::max(heap, HeapMiB());  // with the renderer and its buffers alive
    const std::string tag = fmt::format("preset {}", preset);
    if (named.value == RenderPreset::kBalanced) {
      rep->AddFigure(tag + ": views x lamps blended", double(ro.k_views * ro.k_lamps), "");
      rep->AddTarget(tag + ": frame time (512x512, 5 point lights)", t, "s", "<=", 0.25,
                     "render issue target (doll scale with --doll)");
      // The machine is shared: CPU seconds of one more frame over all threads, and the load.
      const double cpu0 = ProcessCpuSeconds();
      r.Render(f, &img);
      rep->AddFigure(tag + ": CPU time of one frame (all threads)", ProcessCpuSeconds() - cpu0,
                     "s");
      rep->AddFigure("load average (1 min) after the balanced frames", LoadAverage(), "");
    } else {
      rep->AddFigure(tag + ": frame time", t, "s");
    }
    rep->AddFigure(tag + ": visible surfels", double(st.visible), "surfels");
    rep->AddFigure(tag + ": shading operations", double(st.shading.ops), "ops");
    rep->AddFigure(tag + ": lamp terms per operation",
                   double(st.shading.terms) / double(std::max<int64_t>(1, st.shading.ops)), "");
    rep->AddFigure(tag + ": block folds per operation",
                   double(st.shading.decodes) / double(std::max<int64_t>(1, st.shading.ops)), "");
    rep->AddFigure(tag + ": time impostor", st.seconds_impostor, "s");
    rep->AddFigure(tag + ": time visibility", st.seconds_visibility, "s");
    rep->AddFigure(tag + ": time queries (ULR)", st.seconds_queries, "s");
    rep->AddFigure(tag + ": time shading", st.seconds_shading, "s");
    rep->AddFigure(tag + ": time splat", st.seconds_splat, "s");
  }
  // The settings of the earlier balanced preset (4 views, 1 lamp) in this binary; the lamps
  // looked up one by one (the per-lamp path); the impostor-normal light cut.
  {
    auto frame_time = [&](const RenderOptions& ro, FrameStats* st) {
      FrameRenderer r(scene, ro);
      Image img;
      return MedianSeconds(o.repeats, [&] { *st = r.Render(f, &img); });
    };
    RenderOptions balanced, four_by_one, per_lamp, cut;
    RenderOptions::FromPreset(RenderPreset::kBalanced, &balanced);
    four_by_one.k_views = 4;
    four_by_one.k_lamps = 1;
    per_lamp = balanced;
    per_lamp.fold_lamps = false;
    cut = balanced;
    cut.light_cut = true;
    FrameStats st;
    rep->AddFigure("4 views x 1 lamp (the earlier balanced settings): frame time",
                   frame_time(four_by_one, &st), "s");
    rep->AddFigure("balanced, lamps looked up one by one: frame time", frame_time(per_lamp, &st),
                   "s");
    rep->AddFigure("balanced, lamps looked up one by one: time shading", st.seconds_shading, "s");
    rep->AddFigure("balanced, with the impostor-normal light cut: frame time", frame_time(cut, &st),
                   "s");
    rep->AddFigure("balanced, with the impostor-normal light cut: (surfel, light) pairs cut",
                   double(st.light_skips), "pairs");
    // One thread against all: the renderer's buffers are sized by the thread count, so each
    // renderer is made under its own count.
    const int threads = ThreadCount();
    SetThreadCount(1);
    const double one = frame_time(balanced, &st);
    SetThreadCount(threads);
    const double all = frame_time(balanced, &st);
    rep->AddFigure("balanced: frame time on 1 thread", one, "s");
    rep->AddFigure(fmt::format("balanced: {} threads against 1 (speed-up)", threads), one / all,
                   "x");
  }
  // Sorted against naive order and the automatic choice, on the build-ordered surfels and on the
  // same surfels shuffled.
  ShadingOrders(o, scene, f, "", rep);
  {
    const fs::path shuffled_file =
        fs::temp_directory_path() / fmt::format("srf_render_bench_shuffled_{}.srfr", ::getpid());
    RenderScene shuffled = DollScaleScene(n, shuffled_file, true);
    ShadingOrders(o, shuffled, f, "surfels shuffled: ", rep);
    shuffled.reflectance.reset();
    fs::remove(shuffled_file);
  }
  // Indexed against brute-force ULR over the frame's view queries.
  {
    FrameRenderer r(scene, {});
    Image img;
    r.Render(f, &img);
    std::vector<int64_t> ids;
    for (int64_t i = 0; i < n; ++i)
      if (!r.skip()[i]) ids.push_back(i);
    const Eigen::Vector3d eye = f.camera.cam_from_object.Center();
    auto run = [&](bool brute) {
      std::vector<render::BlendStats> stats(ThreadCount());
      ParallelFor(int64_t(ids.size()), [&](int64_t j, int t) {
        const int64_t i = ids[j];
        const Eigen::Vector3d v =
            (r.frames().AcqFromObject(i) * (eye - r.frames().p.col(i)).normalized());
        render::BlendList out;
        auto vis = [&](int view, bool relaxed) { return scene.visibility.Sees(i, view, relaxed); };
        if (brute)
          scene.views->BlendBruteForce(scene.surfels.p0.col(i), v, 3, vis, &out, &stats[t]);
        else
          scene.views->Blend(scene.surfels.p0.col(i), v, 3, vis, &out, &stats[t]);
      });
    };
    const double ti = MedianSeconds(o.repeats, [&] { run(false); });
    const double tb = MedianSeconds(std::max(1, o.repeats / 2), [&] { run(true); });
    rep->AddFigure("ULR view queries per second, indexed", double(ids.size()) / ti, "queries/s");
    rep->AddFigure("ULR brute force / indexed", tb / ti, "x");
  }
  rep->AddFigure("peak resident memory (reflectance file mapped)", PeakRssMiB(), "MiB");
  rep->AddTarget("heap in use while rendering", heap, "MiB", "<=", 1024, "render target");
  rep->AddFigure("visibility bits", double(scene.visibility.bytes()) / (1 << 20), "MiB");
  TradeOffTimes(o, scene, f, n, sweep, rep);
  scene.reflectance.reset();
  fs::remove(file);
}

}  // namespace

void RenderSuite(const BenchOptions& o, SuiteReport* rep) {
  TradeOff sweep = AccuracyPart(o.out_dir, rep);
  SpeedPart(o, &sweep, rep);
}

}  // namespace srf::bench
