#include "build/stage.h"

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "build/mesh_ply.h"
#include "build/reflectance_file.h"
#include "build/visibility.h"
#include "core/calibrated_rig.h"
#include "core/error.h"
#include "core/image.h"
#include "core/log.h"
#include "core/options.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/scan.h"

namespace srf::build {

std::string BuildOptions::Check() const {
  for (const std::string& s : {silhouette.Check(), hull.Check(), surfel.Check(), pca.Check()})
    if (!s.empty()) return s;
  return "";
}

std::string HdrPath(const std::string& cam, int step, int direction, int lamps_per_position) {
  return fmt::format("hdr/{}/s{:03}_a{:02}_l{:02}.exr", cam, step, direction / lamps_per_position,
                     direction % lamps_per_position);
}
std::string BackgroundPath(const std::string& cam, int step) {
  return fmt::format("background/{}/s{:03}.exr", cam, step);
}
std::string MaskPath(const std::string& cam, int step) {
  return fmt::format("hull/masks/{}/s{:03}.png", cam, step);
}
std::string VisibilityPath(const std::string& cam, int step) {
  return fmt::format("hull/visibility/{}/s{:03}.exr", cam, step);
}

std::string BuildReport::Summary() const {
  std::string s;
  for (const auto& r : ran) s += fmt::format("ran {}\n", r);
  for (const auto& r : skipped) s += fmt::format("up to date: {}\n", r);
  if (!hull_levels.empty()) {
    int64_t tested = 0;
    for (const auto& l : hull_levels) tested += l.tested;
    s += fmt::format(
        "hull: {} levels, finest cell {:.3f} mm, {} cells tested, volume {:.1f} cm^3, "
        "mesh {} vertices {} faces, {:.2f} s\n",
        hull_levels.size() - 1, hull_cell * 1e3, tested, hull_volume * 1e6, hull_vertices,
        hull_faces, hull_seconds);
  }
  if (surfels > 0)
    s += fmt::format(
        "surfels: {} at spacing {:.3f} mm (radius mean {:.3f} mm, max {:.3f} mm), "
        "{} coloured from the images\n",
        surfels, surfel_stats.spacing * 1e3, surfel_stats.mean_radius * 1e3,
        surfel_stats.max_radius * 1e3, coloured);
  if (compressed) s += pca.Summary();
  return s;
}

namespace {

struct Scan {
  CalibratedRig rig;
  int views = 0, directions = 0, lamps = 0;
  std::string Cam(int v) const { return rig.cameras[rig.CameraOfView(v)].id; }
  int Step(int v) const { return rig.StepOfView(v); }
};

std::vector<Image> LoadLamps(const ScanFolder& scan, const Scan& s, int v) {
  std::vector<Image> lamps;
  lamps.reserve(size_t(s.directions));
  for (int d = 0; d < s.directions; ++d)
    lamps.push_back(ReadExr(scan.Path(HdrPath(s.Cam(v), s.Step(v), d, s.lamps))));
  return lamps;
}

cv::Mat LoadMask(const ScanFolder& scan, const Scan& s, int v) {
  const std::string rel = MaskPath(s.Cam(v), s.Step(v));
  cv::Mat m = ReadPng(scan.Path(rel));
  const CameraIntrinsics& k = s.rig.Intrinsics(v);
  if (m.type() != CV_8UC1 || m.cols != k.width || m.rows != k.height)
    throw InputError(scan.Path(rel).string(), "image",
                     fmt::format("an 8-bit gray mask of {}x{}", k.width, k.height));
  return m;
}

void Silhouettes(const ScanFolder& scan, const Scan& s, const SilhouetteOptions& o) {
  Progress progress("silhouettes", s.views);
  std::vector<cv::Mat> previews(size_t(s.views)), thumbs(size_t(s.views));
  ParallelFor(s.views, [&](int64_t v, int) {
    const std::string bg_rel = BackgroundPath(s.Cam(int(v)), s.Step(int(v)));
    const Image bg = ReadExr(scan.Path(bg_rel));
    const CameraIntrinsics& k = s.rig.Intrinsics(int(v));
    if (bg.width != k.width || bg.height != k.height || bg.channels != 3)
      throw InputError(scan.Path(bg_rel).string(), "image",
                       fmt::format("an RGB plate of {}x{}", k.width, k.height));
    SilhouetteBuilder builder(bg, o);
    for (int d = 0; d < s.directions; ++d) {
      const fs::path path = scan.Path(HdrPath(s.Cam(int(v)), s.Step(int(v)), d, s.lamps));
      builder.AddLamp(ReadExr(path), path.string());
    }
    const cv::Mat mask = builder.Finish();
    WritePng(scan.Path(MaskPath(s.Cam(int(v)), s.Step(int(v)))), mask);
    previews[v] = builder.Preview(128);
    cv::resize(mask, thumbs[v], previews[v].size(), 0, 0, cv::INTER_AREA);
    progress.Advance();
  });
  progress.Finish();
  WritePng(scan.Path("hull/masks.png"), ContactSheet(previews, thumbs, s.rig.NumCameras()));
}

std::vector<SilhouetteView> LoadSilhouetteViews(const ScanFolder& scan, const Scan& s) {
  std::vector<cv::Mat> masks(size_t(s.views));
  ParallelFor(s.views, [&](int64_t v, int) { masks[v] = LoadMask(scan, s, int(v)); });
  std::vector<SilhouetteView> views(size_t(s.views));
  ParallelFor(s.views, [&](int64_t v, int) {
    views[v] = SilhouetteView(s.rig.Intrinsics(int(v)), s.rig.cam_from_acq[v], masks[v]);
    masks[v].release();
  });
  return views;
}

}  // namespace

BuildReport RunBuild(const fs::path& scan_root, const BuildOptions& options, bool force) {
  CheckOptions(options);
  ScanFolder scan = ScanFolder::Open(scan_root);
  ScanLock lock(scan_root);
  Scan s;
  s.rig = LoadCalibratedRig(scan.Path("calib/rig.json"));
  s.views = s.rig.NumViews();
  s.directions = s.rig.NumLampDirections();
  s.lamps = s.rig.lamps_per_position;
  if (s.views < 1 || s.directions < 1)
    throw InputError(scan.Path("calib/rig.json").string(), "views",
                     "at least one view and one lamp direction");
  BuildReport report;
  auto step = [&](const std::string& name, const nlohmann::json& opts,
                  const std::vector<std::string>& inputs, const std::vector<std::string>& outputs,
                  const std::function<void()>& run) {
    StageRecord rec = scan.BeginStage(name, opts, inputs);
    if (!force && scan.IsUpToDate(rec)) {
      report.skipped.push_back(name);
      return;
    }
    run();
    scan.FinishStage(rec, outputs);
    report.ran.push_back(name);
  };

  step("build-silhouettes", OptionsToJson(options.silhouette),
       {"calib/rig.json", "hdr", "background"}, {"hull/masks", "hull/masks.png"},
       [&] { Silhouettes(scan, s, options.silhouette); });

  step("build-hull", OptionsToJson(options.hull), {"calib/rig.json", "hull/masks"},
       {"hull/hull.ply"}, [&] {
         const std::vector<SilhouetteView> views = LoadSilhouetteViews(scan, s);
         const VisualHull hull = CarveHull(views, options.hull);
         const TriangleMeshF mesh = ExtractHullSurface(hull, views);
         WriteMeshPly(scan.Path("hull/hull.ply"), mesh);
         report.hull_levels = hull.levels;
         report.hull_seconds = hull.seconds;
         report.hull_cell = hull.CellSize();
         report.hull_volume = hull.Volume();
         report.hull_vertices = mesh.NumVertices();
         report.hull_faces = mesh.NumFaces();
       });

  step("build-surfels", OptionsToJson(options.surfel), {"calib/rig.json", "hull/hull.ply", "hdr"},
       {"hull/surfels.ply", "hull/visibility"}, [&] {
         const TriangleMeshF mesh = ReadMeshPly(scan.Path("hull/hull.ply"));
         if (mesh.cell_size <= 0 && options.surfel.spacing <= 0 && options.surfel.surfels <= 0)
           throw InputError(scan.Path("hull/hull.ply").string(), "cell_size",
                            "the hull's cell size (or give --spacing or --surfels)");
         SurfelSet surfels =
             SurfelsOnHull(mesh, options.surfel, mesh.cell_size, &report.surfel_stats);
         std::vector<DepthSplatter> splatters;
         for (const CalibratedCamera& c : s.rig.cameras) splatters.emplace_back(c.intrinsics);
         SurfelColourer colourer(surfels);
         Progress progress("visibility", s.views);
         // Views in batches of one per thread; colours are folded in view order.
         const int batch = std::max(1, ThreadCount() > 0 ? ThreadCount() : 1);
         for (int first = 0; first < s.views; first += batch) {
           const int n = std::min(batch, s.views - first);
           std::vector<Image> depth(static_cast<size_t>(n)), mean(static_cast<size_t>(n));
           ParallelFor(n, [&](int64_t b, int) {
             const int v = first + int(b);
             depth[b] = splatters[s.rig.CameraOfView(v)].Render(surfels, s.rig.cam_from_acq[v]);
             WriteExr(scan.Path(VisibilityPath(s.Cam(v), s.Step(v))), depth[b],
                      ExrPixelType::kFloat);
             const std::vector<Image> lamps = LoadLamps(scan, s, v);
             mean[b] = Image(lamps[0].width, lamps[0].height, 3);
             for (const Image& l : lamps) {
               if (l.data.size() != mean[b].data.size())
                 throw InputError(scan.Path(HdrPath(s.Cam(v), s.Step(v), 0, s.lamps)).string(),
                                  "size", "every lamp image of a view of one RGB size");
               for (size_t i = 0; i < l.data.size(); ++i) mean[b].data[i] += l.data[i];
             }
             for (float& x : mean[b].data) x /= float(lamps.size());
             progress.Advance();
           });
           for (int b = 0; b < n; ++b) {
             const int v = first + b;
             if (mean[b].width != s.rig.Intrinsics(v).width ||
                 mean[b].height != s.rig.Intrinsics(v).height)
               throw InputError(scan.Path(HdrPath(s.Cam(v), s.Step(v), 0, s.lamps)).string(),
                                "size", "the calibrated camera's image size");
             colourer.AddView(s.rig.Intrinsics(v), s.rig.cam_from_acq[v], mean[b], depth[b]);
           }
         }
         progress.Finish();
         report.coloured = colourer.Apply(&surfels);
         report.surfels = surfels.size();
         WriteSurfelsPly(scan.Path("hull/surfels.ply"), surfels);
       });

  step("build-reflectance", OptionsToJson(options.pca), {"calib/rig.json", "hull/masks", "hdr"},
       {kReflectanceFileName}, [&] {
         Progress progress("compression", s.views);
         report.pca = CompressReflectance(
             scan.Path(kReflectanceFileName), s.views,
             [&](int v) {
               ReflectanceViewInput in;
               in.lamps = LoadLamps(scan, s, v);
               in.mask = LoadMask(scan, s, v);
               progress.Advance();
               return in;
             },
             options.pca);
         progress.Finish();
         report.compressed = true;
       });
  return report;
}

}  // namespace srf::build
