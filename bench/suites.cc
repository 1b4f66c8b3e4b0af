// The suites of `srf bench`. Each measures its stage on data with a known answer and compares with
// the baseline the stage replaces, side by side in this process.

#include <yaml-cpp/yaml.h>
#include <array>
#include <chrono>
#include <cmath>
#include <functional>
#include <map>

#include <fmt/format.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "bench/fixtures.h"
#include "bench/harness.h"
#include "build/hull.h"
#include "build/pca.h"
#include "build/silhouette.h"
#include "build/surfels.h"
#include "calibrate/intrinsics.h"
#include "calibrate/scan_calibration.h"
#include "core/error.h"
#include "core/geometry.h"
#include "core/parallel.h"
#include "core/warp.h"
#include "render/impostor.h"
#include "scan/reflectance_file.h"
#include "sim/calib_objects.h"
#include "sim/sim_world.h"
#include "sim/target_captures.h"
#include "sim/truth_scan.h"
#include "tests/build/sim_fixture.h"
#include "tests/build/synthetic_reflectance.h"

namespace srf::bench {

void AcquireSuite(const BenchOptions& o, SuiteReport* rep);  // bench/acquire_suite.cc

namespace {

// Intrinsics on real images no one here made (Debian's opencv-doc chessboards): ours against
// cv::calibrateCamera on the same detections, accuracy and time.
void IntrinsicsSuite(const BenchOptions& o, SuiteReport* rep) {
  const fs::path dir = "/usr/share/doc/opencv-doc/examples/data";
  const auto spec = calibrate::PatternSpec::Parse("chessboard:9x6:0.025", "bench");
  std::vector<cv::Mat> images;
  std::vector<std::string> names;
  for (int i = 1; i <= 14; ++i) {
    const fs::path p = dir / fmt::format("left{:02}.jpg", i);
    if (fs::exists(p)) {
      images.push_back(cv::imread(p.string(), cv::IMREAD_GRAYSCALE));
      names.push_back(p.filename().string());
    }
  }
  if (images.empty())
    throw RuntimeError("bench intrinsics: opencv-doc images missing (scripts/install-deps)");
  std::vector<calibrate::Detection> dets(images.size());
  const double t_detect = MedianSeconds(o.repeats, [&] {
    ParallelFor(int64_t(images.size()),
                [&](int64_t i) { dets[i] = calibrate::DetectPattern(images[i], spec, names[i]); });
  });
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img;
  for (const auto& d : dets)
    if (d.ok) {
      obj.push_back(calibrate::TargetPoints(spec, d.ids));
      img.push_back(d.corners);
    }
  calibrate::IntrinsicsOptions io;
  io.outlier_factor = 1e9;  // the same images as OpenCV
  calibrate::IntrinsicsResult ours;
  const double t_ours = MedianSeconds(
      o.repeats, [&] { ours = calibrate::CalibrateIntrinsics(dets, spec, 640, 480, io); });
  double cv_rms = 0;
  cv::Mat K, dist;
  const double t_cv = MedianSeconds(o.repeats, [&] {
    std::vector<cv::Mat> rv, tv;
    cv_rms = cv::calibrateCamera(obj, img, cv::Size(640, 480), K, dist, rv, tv);
  });
  rep->AddFigure("images with the pattern", double(obj.size()), "images");
  rep->AddFigure("detection time (all images)", t_detect, "s");
  rep->AddFigure("intrinsics time, ours (OpenCV init + Ceres + covariance)", t_ours, "s");
  rep->AddFigure("intrinsics time, cv::calibrateCamera", t_cv, "s");
  rep->AddFigure("time ratio ours / OpenCV", t_ours / t_cv, "x");
  rep->AddFigure("RMS ours", ours.rms_px, "px");
  rep->AddFigure("RMS OpenCV", cv_rms, "px");
  rep->AddTarget("intrinsics RMS vs OpenCV, relative difference",
                 std::abs(ours.rms_px / cv_rms - 1), "", "<=", 0.02, "calibration target");
  rep->AddTarget("focal length vs OpenCV, relative difference",
                 std::abs(ours.camera.fx() / K.at<double>(0, 0) - 1), "", "<=", 0.005,
                 "calibration target");
}

// PCA compression on the synthetic textured, glossy sphere (tests/build/synthetic_reflectance.h).
void PcaSuite(const BenchOptions& o, SuiteReport* rep) {
  const int views = o.doll ? 6 : 3, lamps = o.doll ? 60 : 24, size = o.doll ? 256 : 128;
  std::vector<build::testing::SyntheticView> data;
  for (int v = 0; v < views; ++v)
    data.push_back(build::testing::MakeSphereView(size, size, lamps, v));
  for (double target : {0.05, 0.01, 0.002}) {
    build::PcaOptions po;
    po.pca_error = target;
    build::PcaReport report;
    report.options = po;
    const double t = MedianSeconds(o.repeats, [&] {
      build::PcaReport r;
      for (const auto& d : data) {
        build::PcaViewStats st;
        build::CompressView(d.lamps, d.mask, po, &st);
        r.Add(st);
      }
      report = r;
    });
    const std::string tag = fmt::format("pca_error {}", target);
    rep->AddFigure(tag + ": compression ratio", report.total.Ratio(), "x");
    rep->AddFigure(tag + ": PSNR", report.total.Psnr(), "dB");
    rep->AddFigure(tag + ": blocks per second", double(report.total.blocks) / t, "blocks/s");
    if (target == 0.01) {
      rep->AddTarget("compression ratio at the default error target", report.total.Ratio(), "x",
                     ">=", 10, "paper: at least 10x");
      rep->AddTarget("blocks missing the error target", double(report.total.target_missed_blocks),
                     "blocks", "<=", 0, "build target");
    }
  }
  rep->AddFigure("workload", double(views * lamps), "views x lamps (synthetic sphere)");
}

// The local impostor parameterization at the doll's scale, with the paper's Fig. 13 wave.
void ImpostorSuite(const BenchOptions& o, SuiteReport* rep) {
  const int n = o.doll ? 530000 : 100000;
  const render::ImpostorSurfels s = FibonacciSphereSurfels(n, 0.15, Eigen::Vector3d::Zero());
  SinusoidalWarp wave;
  wave.amplitude_m = 0.015;
  wave.wavelength_m = 0.12;
  const Warp warp({wave});
  render::ImpostorFrames frames;
  render::ImpostorStats stats;
  const double t = MedianSeconds(
      o.repeats, [&] { stats = render::ComputeImpostorFrames(warp, s, {}, &frames); });
  rep->AddFigure("surfels", n, "surfels");
  rep->AddFigure("impostor frames per second", n / t, "surfels/s");
  rep->AddFigure("fall-backs", double(stats.surfels - stats.regular), "surfels");
  rep->AddTarget("non-finite frames", double(stats.non_finite), "surfels", "<=", 0, "never a NaN");
}

// The build stage on simulated rigs: carving time against views x depth on the small
// and the doll-scale rig, hull accuracy against the simulator's truth, and the compression and
// decoding of a simulated small scan.
struct TrueMasks {
  std::unique_ptr<sim::SimWorld> world;
  CalibratedRig rig;
  std::vector<cv::Mat> masks;
};

TrueMasks RenderTrueMasks(const std::string& rig_text) {
  TrueMasks t;
  t.world = sim::SimWorld::FromRig(ParseRig(YAML::Load(rig_text), "bench rig"));
  t.rig = sim::TrueCalibration(*t.world);
  for (int v = 0; v < t.rig.NumViews(); ++v)
    t.masks.push_back(
        build::testing::TrueMask(*t.world, t.rig.CameraOfView(v), t.rig.StepOfView(v)));
  return t;
}

std::vector<build::SilhouetteView> MakeViews(const CalibratedRig& rig,
                                             const std::vector<cv::Mat>& masks, int every = 1) {
  std::vector<build::SilhouetteView> views;
  for (int v = 0; v < rig.NumViews(); v += every)
    views.emplace_back(rig.Intrinsics(v), rig.cam_from_acq[v], masks[v]);
  return views;
}

// True surface points (primary hits of every view, every `stride`-th sample).
std::vector<Eigen::Vector3d> TrueSurfacePoints(TrueMasks& t, int stride) {
  std::vector<Eigen::Vector3d> points;
  for (int v = 0; v < t.rig.NumViews(); ++v) {
    const auto geo = t.world->View(t.rig.CameraOfView(v),
                                   t.world->true_rig().turntable.AngleDeg(t.rig.StepOfView(v)));
    for (size_t i = 0; i < geo->NumSamples(); i += stride)
      if (geo->material[i] >= 0) points.emplace_back(geo->px[i], geo->py[i], geo->pz[i]);
  }
  return points;
}

// Points outside the hull and the largest hull value (metres) among them.
std::pair<int64_t, double> Outside(const build::VisualHull& hull,
                                   const std::vector<build::SilhouetteView>& views,
                                   const std::vector<Eigen::Vector3d>& points) {
  int64_t n = 0;
  double worst = 0;
  for (const auto& p : points)
    if (!hull.Contains(p)) ++n, worst = std::max(worst, build::HullValue(hull, views, p));
  return {n, worst};
}

void CarvingTimes(const BenchOptions& o, const std::string& tag, const CalibratedRig& rig,
                  const std::vector<cv::Mat>& masks, const std::vector<int>& everys,
                  const std::vector<int>& depths, SuiteReport* rep, double* full_time) {
  for (int every : everys) {
    const std::vector<build::SilhouetteView> views = MakeViews(rig, masks, every);
    for (int depth : depths) {
      build::HullOptions ho;
      ho.depth = depth;
      build::VisualHull hull;
      const double t =
          MedianSeconds(std::max(1, o.repeats / 2), [&] { hull = build::CarveHull(views, ho); });
      rep->AddFigure(fmt::format("{}: carve {} views at depth {} ({}^3)", tag, views.size(), depth,
                                 1 << depth),
                     t, "s");
      if (every == 1 && depth == depths.back()) *full_time = t;
    }
  }
}

// Surfel to the nearest true surface sample (a bound on the distance to the surface).
void SurfelDistances(const build::VisualHull& hull, const SurfelSet& surfels,
                     const std::vector<Eigen::Vector3d>& points, SuiteReport* rep) {
  const double g = 0.004;
  std::map<std::array<int, 3>, std::vector<int>> grid;
  auto cell_of = [&](const Eigen::Vector3d& p) {
    return std::array<int, 3>{int(std::floor(p.x() / g)), int(std::floor(p.y() / g)),
                              int(std::floor(p.z() / g))};
  };
  for (size_t k = 0; k < points.size(); ++k) grid[cell_of(points[k])].push_back(int(k));
  double sum = 0;
  int64_t counted = 0, far = 0;
  for (int64_t i = 0; i < surfels.size(); ++i) {
    const Eigen::Vector3d p = surfels.p0.col(i);
    const auto c = cell_of(p);
    double best = 1e300;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = grid.find({c[0] + dx, c[1] + dy, c[2] + dz});
          if (it == grid.end()) continue;
          for (int q : it->second) best = std::min(best, (points[q] - p).squaredNorm());
        }
    if (best < g * g)
      sum += std::sqrt(best), ++counted;
    else
      ++far;
  }
  rep->AddFigure("doll: finest cell", hull.CellSize() * 1e3, "mm");
  rep->AddFigure("doll: surfels", double(surfels.size()), "surfels");
  rep->AddFigure("doll: mean surfel distance to the nearest true surface sample (within 4 mm)",
                 1e3 * sum / double(std::max<int64_t>(counted, 1)), "mm");
  rep->AddFigure(
      "doll: surfels farther than 4 mm from any true sample (concavities the hull "
      "cannot carve)",
      double(far) / double(surfels.size()), "fraction");
}

// The nominal calibration (what the rig file says, before calibration) in place of an
// estimated one: how much of the object falls outside.
void NominalCalibrationHull(TrueMasks& small, const std::vector<Eigen::Vector3d>& points,
                            SuiteReport* rep) {
  const CalibratedRig nominal = CalibratedRig::FromRig(small.world->nominal_rig());
  const std::vector<build::SilhouetteView> nviews = MakeViews(nominal, small.masks);
  build::HullOptions nho;
  try {
    const build::VisualHull nhull = build::CarveHull(nviews, nho);
    const auto [n, worst] = Outside(nhull, nviews, points);
    rep->AddFigure("doll, nominal calibration: true surface points outside the hull",
                   double(n) / double(points.size()), "fraction");
    rep->AddFigure("doll, nominal calibration: largest distance outside (silhouette measure)",
                   worst * 1e3, "mm");
  } catch (const Error&) {
    rep->AddFigure("doll, nominal calibration: hull carved away entirely", 1, "flag");
  }
}

// Sphere: mean surfel distance against the finest cell.
void SphereSurfels(const std::string& small_text, const build::HullOptions& ho, SuiteReport* rep) {
  const fs::path dir = fs::temp_directory_path() / "srf_bench_sphere";
  const fs::path scene = build::testing::WriteSphereScene(dir);
  YAML::Node root = YAML::Load(small_text);
  root["sim"]["scene"] = scene.string();
  TrueMasks sphere = RenderTrueMasks(YAML::Dump(root));
  const std::vector<build::SilhouetteView> sviews = MakeViews(sphere.rig, sphere.masks);
  const build::VisualHull shull = build::CarveHull(sviews, ho);
  const build::TriangleMeshF smesh = build::ExtractHullSurface(shull, sviews);
  const SurfelSet ss = build::SampleSurfels(smesh, shull.CellSize());
  double sum = 0;
  for (int64_t i = 0; i < ss.size(); ++i)
    sum += std::abs((ss.p0.col(i) - build::testing::kSphereCentre).norm() -
                    build::testing::kSphereRadius);
  const double cells = sum / double(ss.size()) / shull.CellSize();
  rep->AddFigure("sphere: finest cell", shull.CellSize() * 1e3, "mm");
  rep->AddTarget("sphere: mean surfel distance to the true surface", cells, "finest cells", "<=", 1,
                 "build target");
  int outside = 0;
  const int n = 20000;
  const double golden = M_PI * (3 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1 - 2 * (i + 0.5) / n, r = std::sqrt(1 - z * z);
    outside +=
        !shull.Contains(build::testing::kSphereCentre +
                        build::testing::kSphereRadius *
                            Eigen::Vector3d(r * std::cos(golden * i), r * std::sin(golden * i), z));
  }
  rep->AddTarget("sphere, true calibration: surface points outside the hull", outside, "points",
                 "<=", 0, "build target");
  fs::remove_all(dir);
}

// Compression of a simulated small scan: two table steps (12 views), 24 lamps, 256 px, masks
// from the silhouettes against the rendered plates.
void CompressionAndDecoding(const BenchOptions& o, TrueMasks& small, SuiteReport* rep) {
  const int steps[] = {0, 6};
  struct ViewData {
    std::vector<Image> lamps;
    cv::Mat mask;
  };
  std::vector<ViewData> data;
  const int cams = small.rig.NumCameras(), dirs = small.rig.NumLampDirections();
  for (int s : steps)
    for (int c = 0; c < cams; ++c) {
      ViewData d;
      sim::WorldSnapshot w = small.world->ViewSnapshot(c, s, -1);
      w.content = hw::TableContent::kEmpty;
      w.lamps_on.assign(small.world->true_rig().lamps.size(), true);
      const Image plate = small.world->Render(c, w);
      build::SilhouetteBuilder b(plate, {});
      for (int l = 0; l < dirs; ++l) {
        d.lamps.push_back(small.world->RenderView(c, s, l));
        b.AddLamp(d.lamps.back(), "bench");
      }
      d.mask = b.Finish();
      data.push_back(std::move(d));
    }
  const fs::path file = fs::temp_directory_path() / "srf_bench_reflectance.srfr";
  build::PcaReport report;
  const double t = MedianSeconds(std::max(1, o.repeats / 2), [&] {
    report = build::CompressReflectance(
        file, int(data.size()),
        [&](int i) {
          return build::ReflectanceViewInput{data[i].lamps, data[i].mask};
        },
        build::PcaOptions{});
  });
  for (size_t v = 0; v < report.views.size(); ++v)
    rep->AddFigure(fmt::format("small scan view {}: ratio / PSNR", v), report.views[v].Ratio(),
                   fmt::format("x at {:.2f} dB", report.views[v].Psnr()));
  rep->AddFigure("small scan: PSNR over all views' mask pixels", report.total.Psnr(), "dB");
  rep->AddTarget("small scan: compression ratio at the default error target", report.total.Ratio(),
                 "x", ">=", 10, "paper: at least 10x");
  rep->AddTarget("small scan: blocks missing the error target",
                 double(report.total.target_missed_blocks), "blocks", "<=", 0, "build target");
  rep->AddFigure("small scan: compression throughput", double(data.size()) / t, "views/s");
  rep->AddFigure("small scan: compression input rate", report.total.raw_bytes / t / 1e6,
                 "MB/s (float RGB)");
  // Decoding, the renderer's access pattern: a block's lamp weights folded once, then every
  // pixel of the block; against folding per pixel (Lookup), side by side.
  const ReflectanceFile rf(file);
  const LampWeight w[4] = {{1, 0.4f}, {2, 0.3f}, {9, 0.2f}, {17, 0.1f}};
  int64_t lookups = 0;
  double sink = 0;
  const double t_block = MedianSeconds(o.repeats, [&] {
    lookups = 0;
    double a[kMaxLamps];
    float rgb[3];
    for (int v = 0; v < rf.num_views(); ++v) {
      const ReflectanceView& view = rf.View(v);
      for (int by = 0; by < view.blocks_y(); ++by)
        for (int bx = 0; bx < view.blocks_x(); ++bx) {
          const int32_t slot = view.Slot(bx, by);
          if (slot < 0) continue;
          const PcaBlock b = view.Block(slot);
          const double mf = FoldWeights(b, w, a);
          for (int p = 0; p < view.block_size() * view.block_size(); ++p) {
            EvalPixel(b, mf, a, p, rgb);
            sink += rgb[0];
            ++lookups;
          }
        }
    }
  });
  int64_t lookups2 = 0;
  const double t_pixel = MedianSeconds(o.repeats, [&] {
    lookups2 = 0;
    float rgb[3];
    for (int v = 0; v < rf.num_views(); ++v) {
      const ReflectanceView& view = rf.View(v);
      for (int y = 0; y < view.height(); ++y)
        for (int x = 0; x < view.width(); ++x)
          if (view.Slot(x / view.block_size(), y / view.block_size()) >= 0) {
            view.Lookup(x, y, w, rgb);
            sink += rgb[0];
            ++lookups2;
          }
    }
  });
  rep->AddFigure("decode, weights folded per block", double(lookups) / t_block, "lookups/s");
  rep->AddFigure("decode, weights folded per pixel (Lookup)", double(lookups2) / t_pixel,
                 "lookups/s");
  rep->AddFigure("decode: per-block folding speed-up",
                 (double(lookups) / t_block) / (double(lookups2) / t_pixel), "x");
  if (sink == 12345.678) rep->AddFigure("sink", sink, "");
  fs::remove(file);
}

void DollScaleCarving(const BenchOptions& o, SuiteReport* rep) {
  // Doll scale: 432 views of 1360 x 1032 (masks from the tracer's alpha at one sample a pixel).
  YAML::Node doll_root = YAML::LoadFile(SRF_SOURCE_DIR "/configs/rigs/sim-doll.yaml");
  doll_root["sim"]["samples_per_pixel"] = 1;
  const auto start = std::chrono::steady_clock::now();
  TrueMasks doll = RenderTrueMasks(YAML::Dump(doll_root));
  rep->AddFigure("doll scale: rendering the true masks (not part of carving)",
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(),
                 "s");
  const auto start_dt = std::chrono::steady_clock::now();
  const std::vector<build::SilhouetteView> doll_views = MakeViews(doll.rig, doll.masks);
  rep->AddFigure("doll scale: silhouette distance transforms, all views",
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - start_dt).count(),
                 "s");
  BenchOptions once = o;
  once.repeats = 1;
  double doll_time = 0;
  CarvingTimes(once, "doll scale", doll.rig, doll.masks, {4, 1}, {6, 7, 8}, rep, &doll_time);
  rep->AddTarget("doll scale: carving 432 views at 256^3", doll_time, "s", "<=", 20,
                 "build target (2 cores)");
}

void BuildSuite(const BenchOptions& o, SuiteReport* rep) {
  const std::string small_text = ReadFile(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  YAML::Node small_root = YAML::Load(small_text);
  // Carving time on the small rig (72 views, 256 px), true masks of the doll.
  TrueMasks small = RenderTrueMasks(YAML::Dump(small_root));
  {
    std::vector<build::SilhouetteView> views;
    const double t = MedianSeconds(o.repeats, [&] { views = MakeViews(small.rig, small.masks); });
    rep->AddFigure("small: silhouette distance transforms, per view", t / small.rig.NumViews(),
                   "s");
  }
  double small_time = 0;
  CarvingTimes(o, "small", small.rig, small.masks, {4, 2, 1}, {6, 7, 8}, rep, &small_time);

  // Hull accuracy, doll, true calibration.
  const std::vector<build::SilhouetteView> views = MakeViews(small.rig, small.masks);
  build::HullOptions ho;
  const build::VisualHull hull = build::CarveHull(views, ho);
  const std::vector<Eigen::Vector3d> points = TrueSurfacePoints(small, 2);
  const auto [out_true, worst_true] = Outside(hull, views, points);
  rep->AddFigure("doll: true surface points tested", double(points.size()), "points");
  rep->AddTarget("doll, true calibration: true surface points outside the hull", double(out_true),
                 "points", "<=", 0, "a visual hull contains the object");
  const build::TriangleMeshF mesh = build::ExtractHullSurface(hull, views);
  const SurfelSet surfels = build::SampleSurfels(mesh, hull.CellSize());
  SurfelDistances(hull, surfels, points, rep);
  NominalCalibrationHull(small, points, rep);
  SphereSurfels(small_text, ho, rep);
  CompressionAndDecoding(o, small, rep);
  if (o.doll) DollScaleCarving(o, rep);
}

// The calibration stage on the simulated rig: target and sphere captures rendered through the
// sensor, `srf calibrate SCAN` on them, errors against the simulator's truth, and the time of
// detection, rig BA and lamps; intrinsics of one camera from simulated hand-held views, ours
// against cv::calibrateCamera on the same detections.
void CalibrateScale(const BenchOptions& o, bool doll, SuiteReport* rep) {
  // Whole-stage runs are timed once: they write files and take long.
  auto once = [](const std::function<void()>& fn) {
    const auto a = std::chrono::steady_clock::now();
    fn();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
  };
  const std::string tag = doll ? "doll" : "small";
  YAML::Node root =
      YAML::LoadFile(std::string(SRF_SOURCE_DIR) + "/configs/rigs/sim-" + tag + ".yaml");
  root["turntable"]["steps"] = doll ? 72 : 36;
  const std::string text = YAML::Dump(root);
  const fs::path base = fs::temp_directory_path() / fmt::format("srf_bench_calibrate_{}", tag);
  fs::remove_all(base);
  fs::create_directories(base);
  WriteFileAtomic(base / "rig.yaml", text);
  auto world = sim::SimWorld::FromRig(LoadRig(base / "rig.yaml"));
  const fs::path scan_dir = base / "scan";
  sim::TruthScanOptions none;
  none.hdr = none.backgrounds = none.calibration = none.masks = false;
  sim::WriteTruthScan(*world, text, scan_dir, none);
  const double t_capture = once([&] { sim::WriteTargetCaptures(*world, scan_dir); });
  rep->AddFigure(tag + ": simulated target and sphere captures", t_capture, "s");

  // Intrinsics of camera 2 from 20 hand-held views: detection, ours, OpenCV.
  const auto spec = calibrate::PatternSpec::Parse(
      fmt::format("chessboard:{}x{}:{}", root["target"]["cols"].as<int>(),
                  root["target"]["rows"].as<int>(), root["target"]["square_m"].as<double>()),
      "bench");
  const fs::path views = base / "intrinsics";
  sim::WriteIntrinsicsCaptures(*world, 2, views, 20, 7);
  std::vector<cv::Mat> images;
  images.reserve(20);
  for (int v = 0; v < 20; ++v)
    images.push_back(
        cv::imread((views / fmt::format("view_{:02}.png", v)).string(), cv::IMREAD_GRAYSCALE));
  std::vector<calibrate::Detection> dets(images.size());
  const double t_detect = MedianSeconds(o.repeats, [&] {
    ParallelFor(int64_t(images.size()), [&](int64_t i) {
      dets[i] = calibrate::DetectPattern(images[i], spec, fmt::format("view {}", i));
    });
  });
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img;
  for (const auto& d : dets)
    if (d.ok) {
      obj.push_back(calibrate::TargetPoints(spec, d.ids));
      img.push_back(d.corners);
    }
  const CameraIntrinsics& truth2 = world->true_rig().cameras[2].intrinsics;
  calibrate::IntrinsicsOptions io;
  io.outlier_factor = 1e9;
  io.fix_k3 = true;
  calibrate::IntrinsicsResult ours;
  const double t_ours = MedianSeconds(o.repeats, [&] {
    ours = calibrate::CalibrateIntrinsics(dets, spec, truth2.width, truth2.height, io);
  });
  cv::Mat K, dist;
  const double t_cv = MedianSeconds(o.repeats, [&] {
    std::vector<cv::Mat> rv, tv;
    cv::calibrateCamera(obj, img, cv::Size(truth2.width, truth2.height), K, dist, rv, tv,
                        cv::CALIB_FIX_K3);
  });
  rep->AddFigure(tag + ": pattern detection, 20 images", t_detect, "s");
  rep->AddFigure(tag + ": intrinsics time ratio ours / cv::calibrateCamera", t_ours / t_cv, "x");
  rep->AddFigure(tag + ": intrinsics RMS", ours.rms_px, "px");
  rep->AddTarget(tag + ": intrinsics focal error (20 hand-held views)",
                 std::abs(ours.camera.fx() / truth2.fx() - 1), "", "<=", 0.001,
                 "calibration target");

  // The rig stage with every camera's intrinsics known (the rig BA measured on its own).
  const fs::path intr = base / "true_intrinsics";
  for (const auto& cam : world->true_rig().cameras) {
    calibrate::IntrinsicsResult r;
    r.camera = cam.intrinsics;
    WriteFileAtomic(intr / (cam.id + ".json"), calibrate::IntrinsicsToJson(r));
  }
  calibrate::ScanCalibrationOptions so;
  so.intrinsics_dir = intr.string();
  so.target_height_m =
      sim::TargetPoseInAcq(*world->true_rig().target, world->config().target_pose).translation.z();
  calibrate::ScanCalibrationResult res;
  const double t_stage =
      once([&] { res = calibrate::CalibrateScan(scan_dir, so, Force::kAlways); });
  const sim::TruthComparison e = sim::CompareWithTruth(*world, res.rig);
  rep->AddFigure(tag + ": srf calibrate SCAN, whole stage", t_stage, "s");
  rep->AddFigure(tag + ": target detection", res.detection_s, "s");
  rep->AddFigure(tag + ": rig bundle adjustment", res.rig_ba_s, "s");
  rep->AddFigure(tag + ": lamps (sphere, highlights, arm model)", res.lamps_s, "s");
  rep->AddFigure(tag + ": target views used", double(res.detected), "views");
  rep->AddFigure(tag + ": reprojection RMS", res.ba.rms_px, "px");
  rep->AddTarget(tag + ": camera rotation error", e.rotation_deg, "deg", "<=", 0.05,
                 "calibration target");
  rep->AddTarget(tag + ": camera centre error", 1e3 * e.centre_m, "mm", "<=", 0.5,
                 "calibration target");
  rep->AddTarget(tag + ": lamp direction error", e.lamp_deg, "deg", "<=", 0.5,
                 "calibration target");
  fs::remove_all(base);
}

void CalibrateSuite(const BenchOptions& o, SuiteReport* rep) {
  CalibrateScale(o, false, rep);
  if (o.doll) CalibrateScale(o, true, rep);
}

}  // namespace

// bench/render_suite.cc
void RenderSuite(const BenchOptions& o, SuiteReport* rep);

const std::map<std::string, SuiteFn>& Suites() {
  static const std::map<std::string, SuiteFn> kSuites = {
      {"acquire", AcquireSuite},   {"build", BuildSuite},           {"calibrate", CalibrateSuite},
      {"impostor", ImpostorSuite}, {"intrinsics", IntrinsicsSuite}, {"pca", PcaSuite},
      {"render", RenderSuite}};
  return kSuites;
}

}  // namespace srf::bench
