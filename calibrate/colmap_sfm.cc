#include "calibrate/colmap_sfm.h"

#include <sqlite3.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>

#include <fmt/format.h>
#include <Eigen/Geometry>

#include "calibrate/scan_calibration.h"
#include "core/check.h"
#include "core/error.h"
#include "core/image.h"
#include "core/log.h"
#include "core/options.h"
#include "core/parallel.h"
#include "core/process.h"
#include "core/progress.h"
#include "core/rig.h"
#include "scan/layout.h"
#include "scan/scan_folder.h"

namespace srf::calibrate {
namespace {

constexpr char kStage[] = "calibrate-colmap";

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string ViewName(const std::string& cam, int step) {
  return fmt::format("{}/s{:03}.png", cam, step);
}

// Runs one COLMAP command; a non-zero exit is a RuntimeError pointing at its log.
void Colmap(const std::vector<std::string>& args, const fs::path& log) {
  std::vector<std::string> argv = {"colmap"};
  argv.insert(argv.end(), args.begin(), args.end());
  const ProcessResult r = RunProcess(argv, "colmap", log);
  if (r.exit_code != 0)
    throw RuntimeError(
        fmt::format("colmap {} failed (exit {}); see {}", args[0], r.exit_code, log.string()));
}

struct DatabaseImage {
  int image_id = 0, camera_id = 0;
};

// The images table of a COLMAP database: name -> (image id, camera id).
std::map<std::string, DatabaseImage> ReadDatabaseImages(const fs::path& db_path) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(db_path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    const std::string why = db ? sqlite3_errmsg(db) : "out of memory";
    sqlite3_close(db);
    throw InputError(db_path.string(), "database", "a COLMAP database (" + why + ")");
  }
  sqlite3_stmt* st = nullptr;
  std::map<std::string, DatabaseImage> out;
  if (sqlite3_prepare_v2(db, "SELECT image_id, name, camera_id FROM images", -1, &st, nullptr) !=
      SQLITE_OK) {
    const std::string why = sqlite3_errmsg(db);
    sqlite3_close(db);
    throw InputError(db_path.string(), "images", "a COLMAP images table (" + why + ")");
  }
  while (sqlite3_step(st) == SQLITE_ROW) {
    const unsigned char* name = sqlite3_column_text(st, 1);
    out[name ? reinterpret_cast<const char*>(name) : ""] = {sqlite3_column_int(st, 0),
                                                            sqlite3_column_int(st, 2)};
  }
  sqlite3_finalize(st);
  sqlite3_close(db);
  return out;
}

// Mean reprojection error over observations as COLMAP stores it (per point, over its track).
double MeanObservationError(const ColmapModel& m, int64_t* observations) {
  double sum = 0;
  int64_t n = 0;
  for (const auto& [id, p] : m.points) {
    sum += p.error * double(p.track.size());
    n += int64_t(p.track.size());
  }
  if (observations) *observations = n;
  return n > 0 ? sum / double(n) : 0;
}

double AngleDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return Eigen::AngleAxisd(a.conjugate() * b).angle() * 180 / M_PI;
}

}  // namespace

std::string ColmapSfmOptions::Check() const {
  if (max_features < 100) return "colmap_max_features must be at least 100";
  if (!triangulate && !mapper) return "nothing to do: neither colmap_triangulate nor colmap_mapper";
  if (min_matches < 5) return "colmap_min_matches must be at least 5";
  if (!(max_median_mm > 0)) return "colmap_max_median_mm must be positive";
  return {};
}

Similarity3d AlignPoints(const std::vector<Eigen::Vector3d>& src,
                         const std::vector<Eigen::Vector3d>& dst, const std::string& what) {
  CHECK(src.size() == dst.size());
  const int n = int(src.size());
  Eigen::Matrix3Xd a(3, n), b(3, n);
  for (int i = 0; i < n; ++i) {
    a.col(i) = src[i];
    b.col(i) = dst[i];
  }
  // Three points not on one line: the centred points have rank 2 or more.
  bool enough = n >= 3;
  if (enough) {
    const Eigen::Matrix3Xd ac = a.colwise() - a.rowwise().mean();
    const Eigen::Matrix3Xd bc = b.colwise() - b.rowwise().mean();
    const Eigen::Vector3d sa = Eigen::JacobiSVD<Eigen::Matrix3Xd>(ac).singularValues();
    const Eigen::Vector3d sb = Eigen::JacobiSVD<Eigen::Matrix3Xd>(bc).singularValues();
    enough = sa[1] > 1e-9 * std::max(1.0, sa[0]) && sb[1] > 1e-9 * std::max(1.0, sb[0]);
  }
  if (!enough)
    throw InputError(what, "camera centres",
                     fmt::format("three or more not on one line to align ({} given)", n));
  const Eigen::Matrix4d t = Eigen::umeyama(a, b, true);
  Similarity3d s;
  const Eigen::Matrix3d sr = t.topLeftCorner<3, 3>();
  s.scale = std::cbrt(sr.determinant());
  s.rotation = sr / s.scale;
  s.translation = t.topRightCorner<3, 1>();
  return s;
}

ColmapModel TransformModel(const ColmapModel& model, const Similarity3d& d) {
  ColmapModel out = model;
  const Eigen::Quaterniond r(d.rotation);
  for (auto& [id, im] : out.images) {
    // x_cam = R_c x + t_c with x = Rᵀ (y - t) / s; scaling x_cam by s keeps its projection.
    const Eigen::Quaterniond q = (im.cam_from_world.rotation * r.conjugate()).normalized();
    im.cam_from_world = Rigid3d(q, d.scale * im.cam_from_world.translation - (q * d.translation));
  }
  for (auto& [id, p] : out.points) p.xyz = d * p.xyz;
  return out;
}

namespace {

// The reference the COLMAP result is compared with: calib/rig.json, unless an earlier run of this
// method wrote it (the file still has the digest that run recorded); else the rig file's nominal
// poses. Sets out->reference and out->views; returns whether calib/rig.json is the reference.
bool ChooseReference(const ScanFolder& scan, const Rig& rig, CalibratedRig* ref,
                     ColmapSfmResult* out) {
  const bool have_rig = fs::exists(scan.Path(layout::kCalibratedRig));
  const nlohmann::json* last = scan.LastRecord(kStage);
  const bool ours =
      have_rig && last && last->contains("outputs") &&
      (*last)["outputs"].contains(layout::kCalibratedRig) &&
      (*last)["outputs"][layout::kCalibratedRig] == Sha256File(scan.Path(layout::kCalibratedRig));
  const bool calibrated = have_rig && !ours;
  *ref = calibrated ? LoadCalibratedRig(scan.Path(layout::kCalibratedRig))
                    : CalibratedRig::FromRig(rig);
  out->reference = calibrated ? layout::kCalibratedRig : "rig.yaml (nominal)";
  if (ref->NumCameras() != int(rig.cameras.size()) || ref->steps != rig.turntable.steps ||
      ref->NumLampDirections() != int(rig.lamps.size()) * rig.NumArmPositions())
    throw InputError(scan.Path(layout::kCalibratedRig).string(), "cameras",
                     "the cameras, steps and lamps of rig.yaml");
  out->views = ref->NumViews();
  return calibrated;
}

// One PNG per view for COLMAP: every lamp direction summed, so the texture is lit wherever a lamp
// reaches it.
void WriteViewImages(const ScanFolder& scan, const Rig& rig, const CalibratedRig& ref,
                     const fs::path& images) {
  const int views = ref.NumViews(), nd = ref.NumLampDirections();
  Progress progress("colmap images", views);
  ParallelFor(views, [&](int64_t v) {
    const int c = ref.CameraOfView(int(v)), s = ref.StepOfView(int(v));
    const std::string& cam = ref.cameras[c].id;
    Image sum;
    for (int d = 0; d < nd; ++d) {
      const int lamps = int(rig.lamps.size());
      const fs::path p = scan.Path(layout::HdrImage(cam, s, d / lamps, d % lamps));
      if (!fs::exists(p)) throw InputError(p.string(), "hdr", "the view's image under lamp");
      Image img = ReadExr(p);
      if (sum.data.empty()) {
        sum = std::move(img);
        continue;
      }
      if (img.width != sum.width || img.height != sum.height || img.channels != sum.channels)
        throw InputError(p.string(), "size", "the size of the view's other images");
      for (size_t i = 0; i < sum.data.size(); ++i) sum.data[i] += img.data[i];
    }
    if (sum.data.empty()) throw InputError(scan.Path(layout::kHdr).string(), "hdr", "lamp images");
    WritePng(images / ViewName(cam, s), ToneMapForDetection(sum));
    progress.Advance();
  });
}

// Features, one extraction per rig camera so each COLMAP camera gets that camera's intrinsics,
// then exhaustive matching.
void ExtractAndMatch(const CalibratedRig& ref, const ColmapSfmOptions& o, const fs::path& work) {
  const std::string db = (work / "database.db").string();
  const std::string images = (work / "images").string();
  const int nc = ref.NumCameras();
  Progress progress("colmap features and matches", nc + 1);
  for (int c = 0; c < nc; ++c) {
    const CameraIntrinsics& k = ref.cameras[c].intrinsics;
    std::string list, params;
    for (int s = 0; s < ref.steps; ++s) list += ViewName(ref.cameras[c].id, s) + "\n";
    for (double p : k.ColmapParams())
      params += fmt::format("{}{:.17g}", params.empty() ? "" : ",", p);
    const fs::path list_path = work / fmt::format("list_{}.txt", ref.cameras[c].id);
    WriteFileAtomic(list_path, list);
    Colmap({"feature_extractor", "--database_path", db, "--image_path", images, "--image_list_path",
            list_path.string(), "--ImageReader.camera_model", k.ColmapModel(),
            "--ImageReader.single_camera", "1", "--ImageReader.camera_params", params,
            "--SiftExtraction.use_gpu", "0", "--SiftExtraction.max_num_features",
            std::to_string(o.max_features)},
           work / fmt::format("feature_extractor_{}.log", ref.cameras[c].id));
    progress.Advance();
  }
  Colmap({"exhaustive_matcher", "--database_path", db, "--SiftMatching.use_gpu", "0"},
         work / "exhaustive_matcher.log");
  progress.Advance();
}

// The reference as a COLMAP model with the database's ids; view_of_image maps a COLMAP image id
// to its view.
ColmapModel ReferenceModel(const CalibratedRig& ref, const fs::path& work,
                           std::map<int, int>* view_of_image) {
  const std::string db = (work / "database.db").string();
  const auto db_images = ReadDatabaseImages(work / "database.db");
  ColmapModel reference;
  for (int v = 0; v < ref.NumViews(); ++v) {
    const int c = ref.CameraOfView(v), s = ref.StepOfView(v);
    const std::string name = ViewName(ref.cameras[c].id, s);
    const auto it = db_images.find(name);
    if (it == db_images.end())
      throw RuntimeError(fmt::format("colmap feature_extractor did not add {} to {}", name, db));
    const CameraIntrinsics& k = ref.cameras[c].intrinsics;
    ColmapCamera& cc = reference.cameras[it->second.camera_id];
    if (cc.id != 0 && cc.params != k.ColmapParams())
      throw RuntimeError(fmt::format("{}: COLMAP camera {} holds images of two rig cameras", db,
                                     it->second.camera_id));
    cc = {it->second.camera_id, k.ColmapModel(), k.width, k.height, k.ColmapParams()};
    ColmapImage im;
    im.id = it->second.image_id;
    im.camera_id = cc.id;
    im.name = name;
    im.cam_from_world = ref.cam_from_acq[v];
    reference.images[im.id] = im;
    (*view_of_image)[im.id] = v;
  }
  return reference;
}

// COLMAP's point_triangulator with the reference poses held fixed: its reprojection error and
// ours, and how far COLMAP moved the poses.
nlohmann::json Triangulate(const CalibratedRig& ref, const ColmapModel& reference,
                           const std::map<int, int>& view_of_image, const fs::path& work,
                           ColmapSfmResult* out) {
  const std::string db = (work / "database.db").string();
  fs::create_directories(work / "triangulated");
  Colmap({"point_triangulator", "--database_path", db, "--image_path", (work / "images").string(),
          "--input_path", (work / "reference").string(), "--output_path",
          (work / "triangulated").string()},
         work / "point_triangulator.log");
  ColmapConvert(work / "triangulated", work / "triangulated_txt", "TXT",
                work / "model_converter_triangulated.log");
  const ColmapModel tri = ReadColmapText(work / "triangulated_txt");
  out->triangulated_points = int(tri.points.size());
  out->triangulated_error_px = MeanObservationError(tri, &out->triangulated_observations);
  // Our own projection of every observation: reference intrinsics and poses, pixel centres at
  // (0, 0) (COLMAP's at (0.5, 0.5)).
  double sum = 0;
  int64_t n = 0;
  for (const auto& [id, p] : tri.points)
    for (const auto& [image_id, idx] : p.track) {
      const auto v = view_of_image.find(image_id);
      const ColmapImage& im = tri.images.at(image_id);
      if (v == view_of_image.end() || idx < 0 || idx >= int(im.points2d.size())) continue;
      Eigen::Vector2d uv;
      if (!ref.Intrinsics(v->second).Project(ref.cam_from_acq[v->second] * p.xyz, &uv)) continue;
      sum += (uv - (im.points2d[idx] - Eigen::Vector2d(0.5, 0.5))).norm();
      ++n;
    }
  out->triangulated_own_error_px = n > 0 ? sum / double(n) : 0;
  for (const auto& [id, im] : tri.images)
    out->triangulated_pose_change_m = std::max(
        out->triangulated_pose_change_m,
        (im.cam_from_world.Center() - reference.images.at(id).cam_from_world.Center()).norm());
  return {{"points", out->triangulated_points},
          {"observations", out->triangulated_observations},
          {"mean_reprojection_px", out->triangulated_error_px},
          {"own_mean_reprojection_px", out->triangulated_own_error_px},
          {"pose_change_m", out->triangulated_pose_change_m}};
}

// COLMAP's mapper; returns its largest model (out->models, registered, points, error set).
ColmapModel RunMapper(const ColmapSfmOptions& o, const fs::path& work, ColmapSfmResult* out) {
  fs::create_directories(work / "sparse");
  std::vector<std::string> args = {"mapper",
                                   "--database_path",
                                   (work / "database.db").string(),
                                   "--image_path",
                                   (work / "images").string(),
                                   "--output_path",
                                   (work / "sparse").string(),
                                   "--Mapper.min_num_matches",
                                   std::to_string(o.min_matches)};
  if (!o.refine_intrinsics)
    for (const char* f : {"--Mapper.ba_refine_focal_length", "--Mapper.ba_refine_extra_params"})
      args.insert(args.end(), {f, "0"});
  Colmap(args, work / "mapper.log");
  ColmapModel best;
  for (int m = 0; fs::is_directory(work / "sparse" / std::to_string(m)); ++m) {
    const fs::path txt = work / fmt::format("sparse_txt/{}", m);
    ColmapConvert(work / "sparse" / std::to_string(m), txt, "TXT",
                  work / fmt::format("model_converter_sparse_{}.log", m));
    ColmapModel model = ReadColmapText(txt);
    ++out->models;
    if (model.images.size() > best.images.size()) best = std::move(model);
  }
  if (best.images.empty())
    throw RuntimeError(fmt::format("colmap mapper reconstructed no model from {} views; see {}",
                                   out->views, (work / "mapper.log").string()));
  out->registered = int(best.images.size());
  out->mapper_points = int(best.points.size());
  out->mapper_error_px = MeanObservationError(best, nullptr);
  return best;
}

// The mapper's model aligned to the reference by its camera centres, with the agreement per view.
// A misregistered view (a mirror or turned pose the mapper settled on) would pull the fit: refit
// on the views within 3x the median distance (at least 1 mm), three times.
ColmapModel AlignToReference(const ColmapModel& best, const CalibratedRig& ref,
                             const std::map<int, int>& view_of_image, const fs::path& work,
                             ColmapSfmResult* out, nlohmann::json* outliers) {
  std::vector<Eigen::Vector3d> src, dst;
  std::vector<int> views;
  for (const auto& [id, im] : best.images) {
    const auto v = view_of_image.find(id);
    if (v == view_of_image.end())
      throw RuntimeError(fmt::format("colmap mapper registered an unknown image {}", im.name));
    src.push_back(im.cam_from_world.Center());
    dst.push_back(ref.cam_from_acq[v->second].Center());
    views.push_back(v->second);
  }
  const int n = int(src.size());
  std::vector<char> inlier(n, 1);
  std::vector<double> err(n);
  for (int round = 0; round < 3; ++round) {
    std::vector<Eigen::Vector3d> a, b;
    for (int i = 0; i < n; ++i)
      if (inlier[i]) a.push_back(src[i]), b.push_back(dst[i]);
    out->acq_from_colmap = AlignPoints(a, b, (work / "sparse").string());
    for (int i = 0; i < n; ++i) err[i] = (out->acq_from_colmap * src[i] - dst[i]).norm();
    std::vector<double> sorted = err;
    std::nth_element(sorted.begin(), sorted.begin() + n / 2, sorted.end());
    out->centre_median_mm = 1e3 * sorted[n / 2];
    const double limit = std::max(3 * sorted[n / 2], 1e-3);
    for (int i = 0; i < n; ++i) inlier[i] = err[i] <= limit;
  }
  ColmapModel aligned = TransformModel(best, out->acq_from_colmap);
  double sq = 0, rot = 0;
  int i = 0;
  *outliers = nlohmann::json::array();
  for (const auto& [id, im] : aligned.images) {
    const Rigid3d& r = ref.cam_from_acq[views[i]];
    const double a = AngleDeg(im.cam_from_world.rotation, r.rotation);
    if (!inlier[i]) {
      outliers->push_back({{"image", im.name}, {"centre_mm", 1e3 * err[i]}, {"rotation_deg", a}});
      ++i;
      continue;
    }
    ++out->inliers;
    sq += err[i] * err[i];
    out->centre_max_mm = std::max(out->centre_max_mm, 1e3 * err[i]);
    rot += a;
    out->rotation_max_deg = std::max(out->rotation_max_deg, a);
    ++i;
  }
  out->centre_rms_mm = 1e3 * std::sqrt(sq / double(out->inliers));
  out->rotation_mean_deg = rot / double(out->inliers);
  return aligned;
}

nlohmann::json MapperReport(const ColmapSfmResult& out, const nlohmann::json& outliers) {
  const Eigen::Quaterniond q(out.acq_from_colmap.rotation);
  return {{"models", out.models},
          {"registered", out.registered},
          {"points", out.mapper_points},
          {"mean_reprojection_px", out.mapper_error_px},
          {"scale", out.acq_from_colmap.scale},
          {"acq_from_colmap_rotation_xyzw", {q.x(), q.y(), q.z(), q.w()}},
          {"acq_from_colmap_translation_m",
           {out.acq_from_colmap.translation.x(), out.acq_from_colmap.translation.y(),
            out.acq_from_colmap.translation.z()}},
          {"inliers", out.inliers},
          {"outliers", outliers},
          {"centre_median_mm", out.centre_median_mm},
          {"centre_rms_mm", out.centre_rms_mm},
          {"centre_max_mm", out.centre_max_mm},
          {"rotation_mean_deg", out.rotation_mean_deg},
          {"rotation_max_deg", out.rotation_max_deg}};
}

// Why calib/rig.json is not written from COLMAP's poses, or "" when it is: a calibration of its
// own only where the scan has none and COLMAP posed every view.
std::string RigRefusal(bool calibrated, const ColmapSfmOptions& o, const ColmapSfmResult& out) {
  if (calibrated) return "kept calib/rig.json (the reference)";
  if (!o.mapper) return "no mapper run: calib/rig.json not written";
  if (out.inliers < out.views)
    return fmt::format(
        "COLMAP registered {} of {} views, {} agreeing with the nominal rig: calib/rig.json not "
        "written",
        out.registered, out.views, out.inliers);
  if (out.centre_median_mm > o.max_median_mm)
    return fmt::format(
        "COLMAP's camera centres are {:.1f} mm from the nominal rig's (median; more than "
        "colmap_max_median_mm {}): calib/rig.json not written",
        out.centre_median_mm, o.max_median_mm);
  return "";
}

}  // namespace

std::string ColmapDisagreement(const ColmapSfmOptions& o, const ColmapSfmResult& r) {
  if (!o.mapper) return "";
  if (r.centre_median_mm <= o.max_median_mm && r.rotation_mean_deg <= kColmapMaxRotationMeanDeg)
    return "";
  return fmt::format(
      "COLMAP's poses do not agree with {}: median camera centre distance {:.1f} mm (at most "
      "colmap_max_median_mm {}), rotation mean {:.1f} deg over {} of {} registered views (at most "
      "{}); calib/colmap_report.json has every view",
      r.reference, r.centre_median_mm, o.max_median_mm, r.rotation_mean_deg, r.inliers,
      r.registered, kColmapMaxRotationMeanDeg);
}

namespace {

// The nominal rig with COLMAP's aligned poses (and intrinsics, when refined).
CalibratedRig RigFromColmap(const CalibratedRig& ref, const ColmapModel& aligned,
                            const std::map<int, int>& view_of_image, bool refine_intrinsics,
                            const fs::path& dir) {
  CalibratedRig cr = ref;
  for (const auto& [id, im] : aligned.images) {
    const int v = view_of_image.at(id);
    cr.cam_from_acq[v] = im.cam_from_world;
    if (refine_intrinsics) {
      const ColmapCamera& cc = aligned.cameras.at(im.camera_id);
      cr.cameras[ref.CameraOfView(v)].intrinsics = CameraIntrinsics::FromColmap(
          cc.model, cc.params, cc.width, cc.height, (dir / "cameras.txt").string());
    }
  }
  if (const std::string e = cr.Check(); !e.empty())
    throw RuntimeError("the rig from COLMAP's poses is not valid: " + e);
  return cr;
}

}  // namespace

ColmapSfmResult ColmapCalibrateScan(const fs::path& root, const ColmapSfmOptions& o, Force force) {
  if (const std::string e = o.Check(); !e.empty())
    throw InputError("<options>", "calibrate --method colmap", e);
  ScanFolder scan = ScanFolder::Open(root);
  ScanLock lock(root);
  const Rig rig = LoadRig(scan.Path(layout::kRig));
  // Before anything of an earlier run is removed.
  if (FindProgram("colmap").empty())
    throw RuntimeError(
        "the program 'colmap' is not installed (Debian package 'colmap'; scripts/install-deps "
        "installs it)");
  if (!fs::is_directory(scan.Path(layout::kHdr)))
    throw InputError(scan.Path(layout::kHdr).string(), "hdr", "the object's images (srf acquire)");

  ColmapSfmResult out;
  CalibratedRig ref;
  const bool calibrated = ChooseReference(scan, rig, &ref, &out);
  std::vector<std::string> inputs = {layout::kRig, layout::kHdr};
  if (calibrated) inputs.emplace_back(layout::kCalibratedRig);
  StageRecord rec = scan.BeginStage(kStage, OptionsToJson(o), inputs);
  if (force == Force::kIfStale && scan.IsUpToDate(rec)) {
    out.skipped = true;
    return out;
  }
  const double t0 = Now();
  const fs::path dir = scan.Path(layout::kColmapSfm);
  const fs::path work = dir / "work";
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(work / "images");

  WriteViewImages(scan, rig, ref, work / "images");
  ExtractAndMatch(ref, o, work);
  std::map<int, int> view_of_image;  // COLMAP image id -> view
  const ColmapModel reference = ReferenceModel(ref, work, &view_of_image);
  WriteColmapText(reference, work / "reference");

  nlohmann::json rep;
  rep["format"] = "srfkit-colmap-report";
  rep["format_version"] = 1;
  rep["method"] = "colmap";
  rep["reference"] = out.reference;
  rep["views"] = out.views;
  rep["options"] = OptionsToJson(o);
  if (o.triangulate) rep["triangulation"] = Triangulate(ref, reference, view_of_image, work, &out);
  ColmapModel aligned;
  if (o.mapper) {
    nlohmann::json outliers;
    aligned = AlignToReference(RunMapper(o, work, &out), ref, view_of_image, work, &out, &outliers);
    WriteColmapText(aligned, dir);
    rep["mapper"] = MapperReport(out, outliers);
  }

  std::vector<std::string> outputs = {layout::kColmapReport, layout::kColmapSfm};
  out.rig_note = RigRefusal(calibrated, o, out);
  const std::string disagreement = ColmapDisagreement(o, out);
  if (out.rig_note.empty() && !disagreement.empty())
    out.rig_note = "COLMAP's poses do not agree with the nominal rig: calib/rig.json not written";
  if (out.rig_note.empty()) {
    WriteFileAtomic(
        scan.Path(layout::kCalibratedRig),
        CalibratedRigToJson(RigFromColmap(ref, aligned, view_of_image, o.refine_intrinsics, dir)));
    outputs.emplace_back(layout::kCalibratedRig);
    out.rig_written = true;
    out.rig_note = "wrote calib/rig.json from COLMAP's poses aligned to the nominal rig";
  }
  rep["rig_written"] = out.rig_written;
  rep["rig_note"] = out.rig_note;
  out.seconds = Now() - t0;
  rep["seconds"] = out.seconds;
  out.report = rep;
  WriteFileAtomic(scan.Path(layout::kColmapReport), rep.dump(2) + "\n");
  // A failed record: the next run is not skipped as up to date.
  if (!disagreement.empty()) {
    scan.FinishStage(rec, outputs, "failed");
    throw RuntimeError(disagreement);
  }
  scan.FinishStage(rec, outputs);
  return out;
}

}  // namespace srf::calibrate
