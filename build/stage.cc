#include "build/stage.h"

#include <atomic>
#include <memory>
#include <sstream>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>
#include <opencv2/imgproc.hpp>

#include "build/mesh_ply.h"
#include "build/shard.h"
#include "build/visibility.h"
#include "core/calibrated_rig.h"
#include "core/error.h"
#include "core/image.h"
#include "core/log.h"
#include "core/options.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "scan/layout.h"
#include "scan/reflectance_file.h"
#include "scan/scan_folder.h"
#include "scan/surfels_ply.h"

namespace srf::build {

std::string BuildOptions::Check() const {
  for (const std::string& s : {silhouette.Check(), hull.Check(), surfel.Check(), pca.Check()})
    if (!s.empty()) return s;
  return "";
}

std::string StepRecordName(BuildStep step) { return std::string("build-") + NameOf(step); }

bool BuildSteps::Parse(const std::string& list) {
  silhouettes = hull = surfels = reflectance = false;
  std::stringstream in(list);
  std::string name;
  bool any = false;
  while (std::getline(in, name, ',')) {
    BuildStep step{};
    if (!ParseName(name, &step)) return false;
    (step == BuildStep::kSilhouettes ? silhouettes
     : step == BuildStep::kHull      ? hull
     : step == BuildStep::kSurfels   ? surfels
                                     : reflectance) = true;
    any = true;
  }
  return any;
}

bool BuildSteps::Wants(BuildStep step) const {
  switch (step) {
    case BuildStep::kSilhouettes:
      return silhouettes;
    case BuildStep::kHull:
      return hull;
    case BuildStep::kSurfels:
      return surfels;
    case BuildStep::kReflectance:
      return reflectance;
  }
  return false;
}

std::string BuildShardReport::Summary() const {
  std::string s = fmt::format("shard {}: {} views, {} compressed, {} already current\n",
                              shard.Name(), views.size(), pca.views.size(), reused);
  if (!pca.views.empty()) s += pca.Summary();
  return s;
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
  if (views_from_parts > 0)
    s += fmt::format("reflectance: {} of {} views merged from shard parts\n", views_from_parts,
                     pca.views.size());
  if (compressed) s += pca.Summary();
  return s;
}

namespace {

struct Scan {
  CalibratedRig rig;
  int views = 0, directions = 0, lamps = 0;
  std::string Cam(int v) const { return rig.cameras[rig.CameraOfView(v)].id; }
  int Step(int v) const { return rig.StepOfView(v); }
  // View v's image under lamp direction d, its silhouette.
  std::string Hdr(int v, int d) const {
    return layout::HdrImage(Cam(v), Step(v), d / lamps, d % lamps);
  }
  std::string Mask(int v) const { return layout::Mask(Cam(v), Step(v)); }
};

// View v's images under every lamp direction, decoded on the program's threads.
std::vector<Image> LoadLamps(const ScanFolder& scan, const Scan& s, int v) {
  std::vector<Image> lamps(size_t(s.directions));
  ParallelFor(s.directions, [&](int64_t d) { lamps[d] = ReadExr(scan.Path(s.Hdr(v, int(d)))); });
  return lamps;
}

// The mean of view v's images over the lamp directions, read one image at a time (memory of two
// images, not of the view's 60) and summed in lamp order.
Image MeanOfLamps(const ScanFolder& scan, const Scan& s, int v) {
  Image mean;
  for (int d = 0; d < s.directions; ++d) {
    const Image l = ReadExr(scan.Path(s.Hdr(v, d)));
    if (d == 0) mean = Image(l.width, l.height, 3);
    if (l.data.size() != mean.data.size())
      throw InputError(scan.Path(s.Hdr(v, 0)).string(), "size",
                       "every lamp image of a view of one RGB size");
    for (size_t i = 0; i < l.data.size(); ++i) mean.data[i] += l.data[i];
  }
  for (float& x : mean.data) x /= float(s.directions);
  return mean;
}

cv::Mat LoadMask(const ScanFolder& scan, const Scan& s, int v) {
  const std::string rel = s.Mask(v);
  cv::Mat m = ReadPng(scan.Path(rel));
  const CameraIntrinsics& k = s.rig.Intrinsics(v);
  if (m.type() != CV_8UC1 || m.cols != k.width || m.rows != k.height)
    throw InputError(scan.Path(rel).string(), "image",
                     fmt::format("an 8-bit gray mask of {}x{}", k.width, k.height));
  return m;
}

// The files view v's compression reads: its HDR images under every lamp and its mask.
std::vector<std::string> ViewInputs(const Scan& s, int v) {
  std::vector<std::string> in;
  in.reserve(size_t(s.directions) + 1);
  for (int d = 0; d < s.directions; ++d) in.push_back(s.Hdr(v, d));
  in.push_back(s.Mask(v));
  return in;
}

Scan LoadScan(const ScanFolder& scan) {
  Scan s;
  s.rig = LoadCalibratedRig(scan.Path(layout::kCalibratedRig));
  s.views = s.rig.NumViews();
  s.directions = s.rig.NumLampDirections();
  s.lamps = s.rig.lamps_per_position;
  if (s.views < 1 || s.directions < 1)
    throw InputError(scan.Path(layout::kCalibratedRig).string(), "views",
                     "at least one view and one lamp direction");
  return s;
}

InputError LampCountError(int view, int want, size_t got) {
  return InputError("<reflectance input>", fmt::format("view {}", view),
                    fmt::format("{} lamp images like view 0, got {}", want, got));
}

// build-reflectance: the views with a current part (build/shard.h) from it, the rest compressed
// here (or, with require_parts, a RuntimeError naming the shards to rerun), in view order.
// `inputs` are the step's input digests. Returns how many views came from parts.
int CompressOrMerge(const ScanFolder& scan, const Scan& s, const PcaOptions& options,
                    const std::map<std::string, std::string>& inputs, bool require_parts,
                    PcaReport* report) {
  std::vector<char> from_part(size_t(s.views), 0);
  if (fs::is_directory(scan.Path(layout::kParts))) {
    for (int v = 0; v < s.views; ++v) {
      const fs::path path = scan.Path(layout::ViewPartFile(v));
      if (!fs::is_regular_file(path)) continue;
      std::map<std::string, std::string> digests;
      for (const std::string& rel : ViewInputs(s, v)) {
        auto it = inputs.find(rel);
        digests[rel] = it == inputs.end() ? "missing" : it->second;
      }
      try {
        const ViewPart p = ReadViewPart(path, /*header_only=*/true);
        from_part[v] = p.key == ViewPartKey(options, v, s.views, digests);
      } catch (const InputError&) {
        // A damaged part is not current: the view is compressed again or reported missing.
      }
    }
  }
  if (require_parts) {
    std::vector<int> missing;
    for (int v = 0; v < s.views; ++v)
      if (!from_part[v]) missing.push_back(v);
    if (!missing.empty()) {
      const auto progress = ReadShardProgress(scan.root(), s.views);
      std::string which;
      if (progress && progress->shards > 0) {
        std::map<int, std::vector<int>> by_shard;
        for (int v : missing) by_shard[v % progress->shards].push_back(v);
        for (const auto& [i, views] : by_shard)
          which += fmt::format("; shard {}/{} (views {}): srf build {} --shard {}/{}", i,
                               progress->shards, fmt::join(views, ","), scan.root().string(), i,
                               progress->shards);
      }
      throw RuntimeError(
          fmt::format("{} of {} views have no current shard part in {}{}", missing.size(), s.views,
                      scan.Path(layout::kParts).string(),
                      which.empty() ? " (no shard has run with these options and inputs)" : which));
    }
  }
  Progress progress("compression", s.views);
  std::unique_ptr<ReflectanceWriter> writer;
  int merged = 0, lamps = -1, block = -1;
  for (int v = 0; v < s.views; ++v) {
    if (from_part[v]) {
      const fs::path path = scan.Path(layout::ViewPartFile(v));
      const ViewPart p = ReadViewPart(path);
      if (lamps >= 0 && (p.lamps != lamps || p.block_size != block))
        throw InputError(path.string(), "lamps",
                         fmt::format("{} lamps and blocks of {} like view 0, got {} and {}", lamps,
                                     block, p.lamps, p.block_size));
      lamps = p.lamps, block = p.block_size;
      if (!writer)
        writer = std::make_unique<ReflectanceWriter>(scan.Path(layout::kReflectance), s.views,
                                                     lamps, block);
      writer->AddChunk(p.chunk);
      report->Add(p.stats);
      ++merged;
    } else {
      const std::vector<Image> images = LoadLamps(scan, s, v);
      const cv::Mat mask = LoadMask(scan, s, v);
      if (lamps >= 0 && int(images.size()) != lamps) throw LampCountError(v, lamps, images.size());
      PcaViewStats stats;
      const CompressedView view = CompressView(images, mask, options, &stats);
      lamps = view.lamps, block = view.block_size;
      if (!writer)
        writer = std::make_unique<ReflectanceWriter>(scan.Path(layout::kReflectance), s.views,
                                                     lamps, block);
      writer->Add(view);
      report->Add(stats);
    }
    progress.Advance();
  }
  writer->Commit();
  progress.Finish();
  return merged;
}

void Silhouettes(const ScanFolder& scan, const Scan& s, const SilhouetteOptions& o) {
  Progress progress("silhouettes", s.views);
  std::vector<cv::Mat> previews(size_t(s.views)), thumbs(size_t(s.views));
  const CameraIntrinsics& k0 = s.rig.Intrinsics(0);
  const int preview_side =
      ContactSheetPreviewSide(int(s.views), s.rig.NumCameras(), k0.width, k0.height);
  std::atomic<int> backlit_views{0};
  ParallelFor(s.views, [&](int64_t v) {
    const std::string bg_rel = layout::BackgroundImage(s.Cam(int(v)), s.Step(int(v)));
    const Image bg = ReadExr(scan.Path(bg_rel));
    const CameraIntrinsics& k = s.rig.Intrinsics(int(v));
    if (bg.width != k.width || bg.height != k.height || bg.channels != 3)
      throw InputError(scan.Path(bg_rel).string(), "image",
                       fmt::format("an RGB plate of {}x{}", k.width, k.height));
    SilhouetteBuilder builder(bg, o);
    for (int d = 0; d < s.directions; ++d) {
      const fs::path path = scan.Path(s.Hdr(int(v), d));
      builder.AddLamp(ReadExr(path), path.string());
    }
    // Against the backlight, where the capture took the object so (acquire.backlit_silhouettes).
    const fs::path backlit = scan.Path(layout::ObjectBacklitImage(s.Cam(int(v)), s.Step(int(v))));
    if (fs::exists(backlit)) {
      const fs::path plate = scan.Path(layout::BacklitImage(s.Cam(int(v)), s.Step(int(v))));
      if (!fs::exists(plate))
        throw InputError(
            plate.string(), "",
            fmt::format("the backlit plate that {} is compared with", backlit.string()));
      builder.AddBacklit(ReadExr(backlit), ReadExr(plate), backlit.string());
      ++backlit_views;
    }
    const cv::Mat mask = builder.Finish();
    WritePng(scan.Path(s.Mask(int(v))), mask);
    previews[v] = builder.Preview(preview_side);
    cv::resize(mask, thumbs[v], previews[v].size(), 0, 0, cv::INTER_AREA);
    progress.Advance();
  });
  progress.Finish();
  // What the lamp images alone cannot see, said where it matters: a rig with a backlight whose
  // capture did not take the object against it.
  if (backlit_views == 0 && fs::exists(scan.Path(layout::BacklitImage(s.Cam(0), s.Step(0)))))
    spdlog::info(
        "silhouettes from the lamp images alone (no capture against the backlight): glass, or "
        "anything that looks like the backdrop under every lamp, would be cut from the hull "
        "(acquire.backlit_silhouettes=true captures it against the backlight)");
  else if (backlit_views > 0)
    spdlog::info("silhouettes: {} of {} views also against the backlight", backlit_views.load(),
                 s.views);
  WritePng(scan.Path(layout::kMaskSheet), ContactSheet(previews, thumbs, s.rig.NumCameras()));
}

// Each mask is turned into its distance field as it is read (one mask per thread is held) and
// the field goes to a temporary file beside the hull: the carving reads one view's at a time.
std::unique_ptr<SilhouettesOnDisk> LoadSilhouetteViews(const ScanFolder& scan, const Scan& s) {
  return std::make_unique<SilhouettesOnDisk>(
      s.views,
      [&](int v) {
        return SilhouetteView(s.rig.Intrinsics(v), s.rig.cam_from_acq[v], LoadMask(scan, s, v));
      },
      scan.Path(layout::kHullMesh).parent_path());
}

}  // namespace

BuildReport RunBuild(const fs::path& scan_root, const BuildOptions& options, Force force,
                     const BuildSteps& steps) {
  CheckOptions(options);
  ScanFolder scan = ScanFolder::Open(scan_root);
  ScanLock lock(scan_root);
  const Scan s = LoadScan(scan);
  BuildReport report;
  const StageRecord* current = nullptr;  // the record of the step that runs, for its inputs
  auto step = [&](BuildStep which, const nlohmann::json& opts,
                  const std::vector<std::string>& inputs, const std::vector<std::string>& outputs,
                  const std::function<void()>& run) {
    if (!steps.Wants(which)) return;
    const std::string name = StepRecordName(which);
    StageRecord rec = scan.BeginStage(name, opts, inputs);
    if (force == Force::kIfStale && scan.IsUpToDate(rec)) {
      report.skipped.push_back(name);
      return;
    }
    // Only the compression keys its views' parts by their files' digests: those (25,920 at the
    // paper's counts, the largest thing a skipped `srf run` held) are kept only when it runs,
    // taken again from the digest cache.
    if (which == BuildStep::kReflectance)
      rec = scan.BeginStage(name, opts, inputs, /*keep_input_files=*/true);
    current = &rec;
    run();
    scan.FinishStage(rec, outputs);
    report.ran.push_back(name);
  };

  step(BuildStep::kSilhouettes, OptionsToJson(options.silhouette),
       {layout::kCalibratedRig, layout::kHdr, layout::kBackgrounds},
       {layout::kMasks, layout::kMaskSheet}, [&] { Silhouettes(scan, s, options.silhouette); });

  step(BuildStep::kHull, OptionsToJson(options.hull), {layout::kCalibratedRig, layout::kMasks},
       {layout::kHullMesh}, [&] {
         const std::unique_ptr<SilhouettesOnDisk> views = LoadSilhouetteViews(scan, s);
         Progress progress("hull", int64_t(s.views) * HullViewPasses(options.hull));
         const VisualHull hull = CarveHull(*views, options.hull, &progress);
         const TriangleMeshF mesh = ExtractHullSurface(hull, *views, &progress);
         progress.Finish();
         WriteMeshPly(scan.Path(layout::kHullMesh), mesh);
         report.hull_levels = hull.levels;
         report.hull_seconds = hull.seconds;
         report.hull_cell = hull.CellSize();
         report.hull_volume = hull.Volume();
         report.hull_vertices = mesh.NumVertices();
         report.hull_faces = mesh.NumFaces();
       });

  step(BuildStep::kSurfels, OptionsToJson(options.surfel),
       {layout::kCalibratedRig, layout::kHullMesh, layout::kHdr},
       {layout::kSurfels, layout::kVisibility}, [&] {
         const TriangleMeshF mesh = ReadMeshPly(scan.Path(layout::kHullMesh));
         if (mesh.cell_size <= 0 && options.surfel.spacing <= 0 && options.surfel.surfels <= 0)
           throw InputError(scan.Path(layout::kHullMesh).string(), "cell_size",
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
           ParallelFor(n, [&](int64_t b) {
             const int v = first + int(b);
             depth[b] = splatters[s.rig.CameraOfView(v)].Render(surfels, s.rig.cam_from_acq[v]);
             WriteExr(scan.Path(layout::VisibilityMap(s.Cam(v), s.Step(v))), depth[b],
                      ExrPixelType::kFloat);
             mean[b] = MeanOfLamps(scan, s, v);
             progress.Advance();
           });
           for (int b = 0; b < n; ++b) {
             const int v = first + b;
             if (mean[b].width != s.rig.Intrinsics(v).width ||
                 mean[b].height != s.rig.Intrinsics(v).height)
               throw InputError(scan.Path(s.Hdr(v, 0)).string(), "size",
                                "the calibrated camera's image size");
             colourer.AddView(s.rig.Intrinsics(v), s.rig.cam_from_acq[v], mean[b], depth[b]);
           }
         }
         progress.Finish();
         report.coloured = colourer.Apply(&surfels);
         report.surfels = surfels.size();
         WriteSurfelsPly(scan.Path(layout::kSurfels), surfels);
       });

  step(BuildStep::kReflectance, OptionsToJson(options.pca),
       {layout::kCalibratedRig, layout::kMasks, layout::kHdr}, {layout::kReflectance}, [&] {
         report.pca = PcaReport{};
         report.pca.options = options.pca;
         report.views_from_parts = CompressOrMerge(scan, s, options.pca, current->input_files,
                                                   steps.require_parts, &report.pca);
         report.compressed = true;
       });
  // The parts are merged and recorded: they have served (a rerun shard writes them again).
  if (report.views_from_parts > 0) fs::remove_all(scan.Path(layout::kParts));
  return report;
}

BuildShardReport RunBuildShard(const fs::path& scan_root, const BuildOptions& options,
                               const Shard& shard, Force force) {
  CheckOptions(options);
  if (shard.count < 1 || shard.index < 0 || shard.index >= shard.count)
    throw InputError("<flags>", "--shard",
                     fmt::format("I/N with 0 <= I < N, got {}", shard.Name()));
  const ScanFolder scan = ScanFolder::Open(scan_root);
  const Scan s = LoadScan(scan);
  const nlohmann::json* silhouettes = scan.LastRecord(StepRecordName(BuildStep::kSilhouettes));
  if (!silhouettes || silhouettes->value("status", "") != "ok")
    throw InputError(scan.Path(layout::kManifest).string(), "build-silhouettes",
                     fmt::format("the silhouettes before a shard compresses: run `srf build {} "
                                 "--steps silhouettes` first",
                                 scan_root.string()));
  BuildShardReport report;
  report.shard = shard;
  report.views = shard.Items(0, s.views);
  report.pca.options = options.pca;
  nlohmann::json keys = nlohmann::json::object();
  Progress progress(fmt::format("compression {}", shard.Name()), int64_t(report.views.size()));
  int lamps = -1;
  for (int v : report.views) {
    std::map<std::string, std::string> digests;
    for (const std::string& rel : ViewInputs(s, v))
      digests[rel] = fs::is_regular_file(scan.Path(rel)) ? Sha256File(scan.Path(rel)) : "missing";
    ViewPart part;
    part.view = v;
    part.num_views = s.views;
    part.shard = shard;
    part.key = ViewPartKey(options.pca, v, s.views, digests);
    keys[std::to_string(v)] = part.key;
    const fs::path path = scan.Path(layout::ViewPartFile(v));
    if (force == Force::kIfStale && fs::is_regular_file(path)) {
      try {
        const ViewPart old = ReadViewPart(path);
        if (old.key == part.key && old.shard.count == shard.count) {
          ++report.reused;
          progress.Advance();
          continue;
        }
      } catch (const InputError&) {
        // Damaged: written again below.
      }
    }
    const std::vector<Image> images = LoadLamps(scan, s, v);
    if (lamps >= 0 && int(images.size()) != lamps) throw LampCountError(v, lamps, images.size());
    const CompressedView view =
        CompressView(images, LoadMask(scan, s, v), options.pca, &part.stats);
    lamps = part.lamps = view.lamps;
    part.block_size = view.block_size;
    part.chunk = EncodeViewChunk(view, v);
    WriteViewPart(path, part);
    report.pca.Add(part.stats);
    progress.Advance();
  }
  progress.Finish();
  const nlohmann::json marker = {{"shard", shard.index},
                                 {"shards", shard.count},
                                 {"views", report.views},
                                 {"keys", keys},
                                 {"finished_utc", NowUtc()}};
  fs::create_directories(scan.Path(layout::kParts));
  WriteFileAtomic(scan.Path(layout::ShardMarkerFile(shard)), marker.dump(2) + "\n");
  return report;
}

}  // namespace srf::build
