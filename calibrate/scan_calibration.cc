#include "calibrate/scan_calibration.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "calibrate/colmap.h"
#include "calibrate/intrinsics.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/options.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/rig.h"
#include "scan/layout.h"
#include "scan/scan_folder.h"

namespace srf::calibrate {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// Mean of a 3x3 patch of an 8-bit image around p (clamped to the image), -1 outside.
double Patch(const cv::Mat& gray, const cv::Point2f& p) {
  const int x = int(std::lround(p.x)), y = int(std::lround(p.y));
  if (x < 1 || y < 1 || x >= gray.cols - 1 || y >= gray.rows - 1) return -1;
  double s = 0;
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) s += gray.at<uint8_t>(y + dy, x + dx);
  return s / 9;
}

struct Residuals {
  std::vector<int> camera;
  std::vector<cv::Point2f> r;
};

Residuals CornerResiduals(const RigBaResult& ba, const PatternSpec& spec,
                          const std::vector<RigObservation>& obs) {
  Residuals out;
  for (const auto& ob : obs) {
    if (ba.view_rms_px[ob.camera][ob.step] < 0) continue;
    const auto X = TargetPoints(spec, ob.ids);
    const Rigid3d cam_from_target = ba.CamFromAcq(ob.camera, ob.step) * ba.acq_from_target;
    for (size_t j = 0; j < X.size(); ++j) {
      Eigen::Vector2d uv;
      if (!ba.intrinsics[ob.camera].Project(
              cam_from_target * Eigen::Vector3d(X[j].x, X[j].y, X[j].z), &uv))
        continue;
      out.camera.push_back(ob.camera);
      out.r.emplace_back(float(uv.x() - ob.corners[j].x), float(uv.y() - ob.corners[j].y));
    }
  }
  return out;
}

// The residual plot: left, every corner residual (colour per camera) with the RMS circle;
// right, the RMS of every view (bars by view index v = step * C + camera).
cv::Mat ResidualPlot(const RigBaResult& ba, const Residuals& res, int steps) {
  const int nc = int(ba.intrinsics.size());
  cv::Mat img(480, 960, CV_8UC3, cv::Scalar(255, 255, 255));
  auto colour = [&](int c) {
    cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(uint8_t(180 * c / std::max(1, nc)), 220, 200)), bgr;
    cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
    const auto v = bgr.at<cv::Vec3b>(0, 0);
    return cv::Scalar(v[0], v[1], v[2]);
  };
  const double extent = std::max(0.05, 4 * ba.rms_px);  // pixels at the panel's edge
  const cv::Point centre(240, 250);
  const double scale = 200 / extent;
  cv::rectangle(img, {40, 50}, {440, 450}, cv::Scalar(0, 0, 0));
  cv::line(img, {40, 250}, {440, 250}, cv::Scalar(200, 200, 200));
  cv::line(img, {240, 50}, {240, 450}, cv::Scalar(200, 200, 200));
  for (size_t i = 0; i < res.r.size(); ++i) {
    const cv::Point p(centre.x + int(std::lround(res.r[i].x * scale)),
                      centre.y + int(std::lround(res.r[i].y * scale)));
    if (p.x > 40 && p.x < 440 && p.y > 50 && p.y < 450)
      cv::circle(img, p, 1, colour(res.camera[i]), cv::FILLED);
  }
  cv::circle(img, centre, int(std::lround(ba.rms_px * scale)), cv::Scalar(0, 0, 0), 1);
  cv::putText(
      img, fmt::format("corner residuals, +-{:.2f} px; circle: RMS {:.3f} px", extent, ba.rms_px),
      {40, 35}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
  // Per-view RMS bars.
  const int views = nc * steps;
  double top = 0;
  for (const auto& cam : ba.view_rms_px)
    for (double v : cam) top = std::max(top, v);
  top = std::max(top, 1e-3);
  cv::rectangle(img, {500, 50}, {940, 450}, cv::Scalar(0, 0, 0));
  for (int s = 0; s < steps; ++s)
    for (int c = 0; c < nc; ++c) {
      const double v = ba.view_rms_px[c][s];
      if (v < 0) continue;
      const int v_index = s * nc + c;
      const int x0 = 500 + int(440.0 * v_index / views),
                x1 = 500 + int(440.0 * (v_index + 1) / views);
      const int y = 450 - int(std::lround(390 * v / top));
      cv::rectangle(img, {x0, y}, {std::max(x0, x1 - 1), 450}, colour(c), cv::FILLED);
    }
  cv::putText(img, fmt::format("RMS per view (0..{:.2f} px), colour = camera", top), {500, 35},
              cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
  return img;
}

}  // namespace

std::string ScanCalibrationOptions::Check() const {
  if (!(target_height_m >= 0 || target_height_m == -1))
    return "target_height_m: expected a height >= 0, or -1 (from the mirror sphere)";
  if (std::string e = RigBa().Check(); !e.empty()) return e;
  return Lamps().Check();
}

RigBaOptions ScanCalibrationOptions::RigBa() const {
  RigBaOptions o;
  o.refine_intrinsics = refine_intrinsics;
  o.step_prior_deg = step_prior_deg;
  o.huber_px = huber_px;
  o.target_height_m = std::max(0.0, target_height_m);
  o.max_rms_px = max_rms_px;
  return o;
}

LampOptions ScanCalibrationOptions::Lamps() const {
  LampOptions o;
  o.lamp_model = lamp_model;
  o.arm_prior_deg = arm_prior_deg;
  o.min_highlight_snr = min_highlight_snr;
  o.refine_sphere = refine_sphere;
  return o;
}

cv::Mat ToneMapForDetection(const Image& image) {
  std::vector<float> g(image.pixels());
  for (size_t p = 0; p < g.size(); ++p) {
    float s = 0;
    for (int c = 0; c < image.channels; ++c) s += image.data[p * image.channels + c];
    g[p] = s / float(image.channels);
  }
  std::vector<float> sorted = g;
  const size_t k = std::min(sorted.size() - 1, size_t(0.995 * double(sorted.size())));
  std::nth_element(sorted.begin(), sorted.begin() + k, sorted.end());
  const double scale = sorted[k] > 0 ? 0.9 / sorted[k] : 1.0;
  cv::Mat out(image.height, image.width, CV_8UC1);
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      const double v = std::clamp(g[size_t(y) * image.width + x] * scale, 0.0, 1.0);
      const double srgb = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
      out.at<uint8_t>(y, x) = uint8_t(std::lround(255 * srgb));
    }
  return out;
}

bool OrderChessboardCorners(const cv::Mat& gray, const PatternSpec& spec, Detection* d) {
  if (spec.type != TargetType::kChessboard || (spec.cols + spec.rows) % 2 == 0) return false;
  const int n = spec.cols * spec.rows;
  if (int(d->corners.size()) != n || spec.cols < 2 || spec.rows < 2) return false;
  // The front of a board seen by a camera keeps its handedness: x along a row and y down the
  // columns turn clockwise in the image (y down). A mirrored order is mended by reversing rows.
  const cv::Point2f ex = d->corners[spec.cols - 1] - d->corners[0];
  const cv::Point2f ey = d->corners[n - spec.cols] - d->corners[0];
  if (ex.x * ey.y - ex.y * ey.x < 0)
    for (int j = 0; j < spec.rows; ++j)
      std::reverse(d->corners.begin() + j * spec.cols, d->corners.begin() + (j + 1) * spec.cols);
  // Centres of the squares diagonally beyond corner 0 and beyond the last corner.
  const cv::Point2f a = d->corners[0], a1 = d->corners[spec.cols + 1];
  const cv::Point2f b = d->corners[n - 1], b1 = d->corners[n - 2 - spec.cols];
  const double va = Patch(gray, a + 0.5f * (a - a1)), vb = Patch(gray, b + 0.5f * (b - b1));
  if (va < 0 || vb < 0 || std::abs(va - vb) < 20) return false;
  if (va > vb) std::reverse(d->corners.begin(), d->corners.end());
  return true;
}

namespace {

double SteadyNow() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string TargetImage(const Rig& rig, int camera, int step) {
  return layout::TargetImage(rig.cameras[camera].id, step);
}

// The rig's target as the detector's pattern; InputError when the rig names none.
PatternSpec TargetPattern(const Rig& rig, const std::string& rig_file) {
  if (!rig.target)
    throw InputError(rig_file, "target", "a calibration target (type, cols, rows, square_m)");
  PatternSpec spec;
  spec.type = rig.target->type;
  spec.cols = rig.target->cols;
  spec.rows = rig.target->rows;
  spec.square_m = rig.target->square_m;
  spec.marker_m = rig.target->marker_m;
  if (!rig.target->dictionary.empty()) spec.dictionary = rig.target->dictionary;
  return spec;
}

// Intrinsics from a separate calibration per camera (held fixed or refined by the rig BA) in
// place of the rig file's; returns the concatenated digests of the files read ("" for none).
std::string LoadIntrinsicsDir(const std::string& dir, Rig* rig) {
  std::string digests;
  if (dir.empty()) return digests;
  RequireFolder(dir, "--intrinsics-dir: a folder with a <camera id>.json per camera");
  for (auto& cam : rig->cameras) {
    const fs::path p = fs::path(dir) / (cam.id + ".json");
    const CameraIntrinsics k = LoadCameraJson(p);
    if (k.width != cam.intrinsics.width || k.height != cam.intrinsics.height)
      throw InputError(p.string(), "width",
                       fmt::format("the rig's {}x{} for camera {}", cam.intrinsics.width,
                                   cam.intrinsics.height, cam.id));
    cam.intrinsics = k;
    digests += Sha256File(p);
  }
  return digests;
}

// One target image: read, checked against the rig's image size, tone mapped and detected.
Detection DetectTargetImage(const ScanFolder& scan, const Rig& rig, const PatternSpec& spec, int c,
                            int s) {
  const std::string rel = TargetImage(rig, c, s);
  Detection d;
  d.image = rel;
  if (!fs::exists(scan.Path(rel))) {
    d.reason = "missing";
    return d;
  }
  const Image img = ReadExr(scan.Path(rel));
  const auto& K = rig.cameras[c].intrinsics;
  if (img.width != K.width || img.height != K.height) {
    d.reason =
        fmt::format("{}x{} image, the rig says {}x{}", img.width, img.height, K.width, K.height);
    return d;
  }
  const cv::Mat gray = ToneMapForDetection(img);
  d = DetectPattern(gray, spec, rel);
  if (d.ok && spec.type == TargetType::kChessboard && !OrderChessboardCorners(gray, spec, &d) &&
      (spec.cols + spec.rows) % 2 == 1) {
    d.ok = false;
    d.reason = "the board's corner squares could not be told apart (orientation)";
  }
  return d;
}

// Every target image (view i = step * cameras + camera), in parallel over views; the images
// without a usable detection go to out->rejected, the others become observations.
std::vector<RigObservation> DetectTargets(const ScanFolder& scan, const Rig& rig,
                                          const PatternSpec& spec, ScanCalibrationResult* out) {
  const int nc = int(rig.cameras.size()), ns = rig.turntable.steps;
  std::vector<Detection> det(size_t(nc) * ns);
  {
    Progress progress("target detection", int64_t(nc) * ns);
    ParallelFor(int64_t(nc) * ns, [&](int64_t i) {
      det[i] = DetectTargetImage(scan, rig, spec, int(i % nc), int(i / nc));
      progress.Advance();
    });
    progress.Finish();
  }
  LogDetections(det);
  std::vector<RigObservation> obs;
  for (size_t i = 0; i < det.size(); ++i) {
    ++out->images;
    if (!det[i].ok) {
      out->rejected.emplace_back(det[i].image, det[i].reason);
      continue;
    }
    ++out->detected;
    RigObservation ob;
    ob.camera = int(i % nc);
    ob.step = int(i / nc);
    ob.corners = det[i].corners;
    ob.ids = det[i].ids;
    obs.push_back(std::move(ob));
  }
  spdlog::info("target found in {} of {} images", out->detected, out->images);
  return obs;
}

// The rig bundle adjustment. Views far worse than the rest (a corner pulled by an oblique view or
// a neighbouring square) are rejected and the adjustment repeated once without them.
void AdjustRig(const Rig& rig, const PatternSpec& spec, const RigBaOptions& options,
               std::vector<RigObservation>* obs, ScanCalibrationResult* out) {
  out->ba = CalibrateRig(rig, spec, *obs, options);
  std::vector<double> rms;
  for (const auto& ob : *obs)
    if (out->ba.view_rms_px[ob.camera][ob.step] >= 0)
      rms.push_back(out->ba.view_rms_px[ob.camera][ob.step]);
  std::nth_element(rms.begin(), rms.begin() + rms.size() / 2, rms.end());
  const double limit = std::max(3 * rms[rms.size() / 2], 0.05);
  std::vector<RigObservation> kept;
  for (const auto& ob : *obs) {
    const double v = out->ba.view_rms_px[ob.camera][ob.step];
    if (v > limit)
      out->rejected.emplace_back(TargetImage(rig, ob.camera, ob.step),
                                 fmt::format("reprojection RMS {:.3f} px, above 3x the median", v));
    else
      kept.push_back(ob);
  }
  if (kept.size() < obs->size()) {
    *obs = std::move(kept);
    out->ba = CalibrateRig(rig, spec, *obs, options);
  }
}

// The mirror sphere's images per camera, by lamp direction (arm position * lamps + lamp), and
// their names; read once: they set the table top and the lamps.
struct SphereCaptures {
  std::vector<SphereImages> images;             // one per camera; empty without captures
  std::vector<std::vector<std::string>> names;  // [camera][direction]
};

SphereCaptures ReadSphereCaptures(const ScanFolder& scan, const Rig& rig, bool have_sphere) {
  const int nc = int(rig.cameras.size()), L = int(rig.lamps.size()), A = rig.NumArmPositions();
  SphereCaptures sc;
  sc.images.resize(have_sphere && L > 0 ? nc : 0);
  sc.names.resize(sc.images.size());
  if (sc.images.empty()) return sc;
  Progress progress("mirror sphere images", int64_t(nc) * L * A);
  for (int c = 0; c < nc; ++c) {
    sc.images[c].by_direction.resize(size_t(L) * A);
    for (int d = 0; d < L * A; ++d) {
      const std::string rel = layout::SphereImage(rig.cameras[c].id, d / L, d % L);
      sc.names[c].push_back(rel);
      if (fs::exists(scan.Path(rel))) sc.images[c].by_direction[d] = ReadExr(scan.Path(rel));
      progress.Advance();
    }
  }
  progress.Finish();
  return sc;
}

std::vector<SphereCamera> SphereCameras(const RigBaResult& ba, int cameras) {
  std::vector<SphereCamera> cams(cameras);
  for (int c = 0; c < cameras; ++c) cams[c] = {ba.intrinsics[c], ba.CamFromAcq(c, 0)};
  return cams;
}

// The table top. The adjustment put the origin at the height of the target's corner 0; where
// that height was not given, the sphere, which rests on the table top, gives it: its centre is
// one radius above the table.
void PlaceTableTop(const Rig& rig, double target_height_m, const SphereCaptures& sphere,
                   ScanCalibrationResult* out) {
  const int nc = int(rig.cameras.size());
  out->target_height_m = std::max(0.0, target_height_m);
  out->table_top_source = target_height_m >= 0 ? "target_height_m option" : "target corner 0";
  if (target_height_m < 0 && !sphere.images.empty()) {
    const auto cams = SphereCameras(out->ba, nc);
    std::vector<std::vector<Eigen::Vector2d>> rims(nc);
    for (int c = 0; c < nc; ++c) {
      const Image med = MedianOverLamps(sphere.images[c]);
      if (med.width > 0) rims[c] = SphereRim(med);
    }
    double rms_px = 0;
    const Eigen::Vector3d centre = RefineSphereCentre(
        cams, rims, rig.mirror_sphere->radius_m, SphereCentreFromRimCentroids(cams, rims), &rms_px);
    const double dz = centre.z() - rig.mirror_sphere->radius_m;
    MoveOriginAlongAxis(dz, &out->ba);
    out->target_height_m = -dz;
    out->table_top_source = "mirror sphere";
    spdlog::info("table top from the mirror sphere: the target's corner 0 is {:.1f} mm above it",
                 -1e3 * dz);
  } else if (target_height_m < 0) {
    spdlog::warn(
        "no mirror sphere captures: the origin is at the target's corner 0, taken to lie on the "
        "table top (give --target-height-m to place it)");
  }
}

// The calibrated rig: cameras and table steps from the adjustment; lamps from the mirror sphere
// when it was captured (else the rig file's), in the acq frame of every step.
void AssembleRig(const Rig& rig, const ScanCalibrationOptions& o, const SphereCaptures& sphere,
                 ScanCalibrationResult* out) {
  const int nc = int(rig.cameras.size()), ns = rig.turntable.steps;
  const int L = int(rig.lamps.size()), A = rig.NumArmPositions();
  CalibratedRig& cr = out->rig;
  for (int c = 0; c < nc; ++c) cr.cameras.push_back({rig.cameras[c].id, out->ba.intrinsics[c]});
  cr.steps = ns;
  cr.table_deg = out->ba.step_deg;
  for (int s = 0; s < ns; ++s)
    for (int c = 0; c < nc; ++c) cr.cam_from_acq.push_back(out->ba.CamFromAcq(c, s));
  cr.lamps_per_position = L;
  cr.arm_positions = A;
  // Lamps in the acq frame of step 0 (the sphere's), then turned into every step's acq frame.
  std::vector<Eigen::Vector3d> lamp0(size_t(L) * A);
  const Rigid3d rig_from_acq0 = RotationAboutZ(out->ba.step_deg[0] * kDeg);
  for (int k = 0; k < A; ++k)
    for (int j = 0; j < L; ++j)
      lamp0[k * L + j] = rig_from_acq0.Inverse() * rig.lamps[j].PositionInRig(rig.ArmDeg(k));
  cr.lamp_model = LampModel::kNear;
  if (!sphere.images.empty()) {
    ArmModelInput arm;
    arm.lamps = L;
    for (int k = 0; k < A; ++k) arm.arm_deg.push_back(rig.ArmDeg(k));
    arm.nominal_lamp = lamp0;
    const Eigen::Vector3d centre0 = rig_from_acq0.Inverse() * rig.mirror_sphere->center_m;
    const double t0 = SteadyNow();
    out->lamps = CalibrateLamps(SphereCameras(out->ba, nc), sphere.images, sphere.names,
                                rig.mirror_sphere->radius_m, centre0, arm, o.Lamps());
    out->lamps_calibrated = true;
    out->lamps_s = SteadyNow() - t0;
    for (const auto& r : out->lamps.rejected) out->rejected.push_back(r);
    lamp0 = out->lamps.fit.lamp;
    cr.lamp_model = o.lamp_model;
  }
  for (int s = 0; s < ns; ++s) {
    const Rigid3d acq_from_acq0 =
        RotationAboutZ(out->ba.step_deg[s] * kDeg).Inverse() * rig_from_acq0;
    std::vector<Eigen::Vector3d> l;
    l.reserve(lamp0.size());
    for (const auto& p : lamp0)
      l.push_back(cr.lamp_model == LampModel::kNear ? Eigen::Vector3d(acq_from_acq0 * p)
                                                    : Eigen::Vector3d(acq_from_acq0.rotation * p));
    cr.lamp_in_acq.push_back(std::move(l));
  }
  if (const std::string e = cr.Check(); !e.empty())
    throw RuntimeError("calibration produced an inconsistent rig: " + e);
}

nlohmann::json CamerasReport(const Rig& rig, const RigBaResult& ba) {
  nlohmann::json cameras = nlohmann::json::array();
  for (size_t c = 0; c < rig.cameras.size(); ++c) {
    const auto& K = ba.intrinsics[c];
    int used = 0;
    for (double v : ba.view_rms_px[c]) used += v >= 0;
    cameras.push_back({{"id", rig.cameras[c].id},
                       {"rms_px", ba.camera_rms_px[c]},
                       {"views", used},
                       {"fx", K.fx()},
                       {"fy", K.fy()},
                       {"cx", K.cx()},
                       {"cy", K.cy()},
                       {"distortion", std::vector<double>(K.params.begin() + 4, K.params.end())},
                       {"position_sigma_m", ba.position_sigma_m[c]},
                       {"focal_sigma_rel", ba.focal_sigma_rel[c]}});
  }
  return cameras;
}

nlohmann::json LampsReport(const ScanCalibrationResult& out, int directions, bool have_sphere) {
  if (!out.lamps_calibrated)
    return {{"model", "near"},
            {"source", have_sphere ? "rig file (no lamps)"
                                   : "rig file (no mirror sphere captures in targets/sphere)"}};
  const LampFit& f = out.lamps.fit;
  nlohmann::json dirs = nlohmann::json::array();
  for (int d = 0; d < directions; ++d) {
    const Eigen::Vector3d u = f.lamp[d].normalized();
    dirs.push_back({{"direction", d},
                    {"rays", f.rays_per_direction[d]},
                    {"elevation_deg", std::asin(std::clamp(u.z(), -1.0, 1.0)) / kDeg},
                    {"azimuth_deg", std::atan2(u.y(), u.x()) / kDeg}});
  }
  return {{"model", NameOf(f.lamp_model)},
          {"source", "mirror sphere"},
          {"sphere_centre_m", {out.lamps.centre.x(), out.lamps.centre.y(), out.lamps.centre.z()}},
          {"rim_rms_px", out.lamps.rim_rms_px},
          {"spread_deg", f.spread_deg},
          {"arm_model_used", f.arm_model_used},
          {"arm_note", f.arm_note},
          {"arm_axis", {f.axis.x(), f.axis.y(), f.axis.z()}},
          {"arm_axis_sigma_deg", f.axis_sigma_deg},
          {"arm_deg", f.arm_deg},
          {"directions", dirs}};
}

// calib/report.json: the adjustment's figures, every camera and view, the table, the lamps, the
// rejected images and the options.
nlohmann::json CalibrationReport(const Rig& rig, const ScanCalibrationResult& out,
                                 const nlohmann::json& opts, bool have_sphere) {
  const int nc = int(rig.cameras.size()), ns = rig.turntable.steps;
  nlohmann::json rep;
  rep["format"] = "srfkit-calibration-report";
  rep["format_version"] = 1;
  rep["method"] = "target";
  rep["rms_px"] = out.ba.rms_px;
  rep["observations"] = out.ba.observations;
  rep["images"] = out.images;
  rep["detected"] = out.detected;
  const Eigen::Vector3d nominal_axis =
      rig.cameras[0].cam_from_rig.rotation * Eigen::Vector3d::UnitZ();
  rep["axis"] = {
      {"direction_in_cam0",
       {out.ba.axis_in_cam0.x(), out.ba.axis_in_cam0.y(), out.ba.axis_in_cam0.z()}},
      {"point_in_cam0",
       {out.ba.axis_point_in_cam0.x(), out.ba.axis_point_in_cam0.y(),
        out.ba.axis_point_in_cam0.z()}},
      {"tilt_from_nominal_deg", std::atan2(nominal_axis.cross(out.ba.axis_in_cam0).norm(),
                                           nominal_axis.dot(out.ba.axis_in_cam0)) /
                                    kDeg}};
  rep["cameras"] = CamerasReport(rig, out.ba);
  rep["views"] = nlohmann::json::array();
  for (int s = 0; s < ns; ++s)
    for (int c = 0; c < nc; ++c)
      if (out.ba.view_rms_px[c][s] >= 0)
        rep["views"].push_back({{"view", s * nc + c},
                                {"camera", c},
                                {"step", s},
                                {"rms_px", out.ba.view_rms_px[c][s]}});
  rep["table_deg"] = out.ba.step_deg;
  rep["table_top"] = {{"source", out.table_top_source},
                      {"target_corner0_height_m", out.target_height_m}};
  rep["lamps"] = LampsReport(out, int(rig.lamps.size()) * rig.NumArmPositions(), have_sphere);
  rep["rejected"] = nlohmann::json::array();
  for (const auto& [img, why] : out.rejected)
    rep["rejected"].push_back({{"image", img}, {"reason", why}});
  rep["options"] = opts;
  return rep;
}

// calib/: rig.json, report.json, ceres.txt, residuals.png and the COLMAP text model.
std::vector<std::string> WriteCalibration(const ScanFolder& scan, const Rig& rig,
                                          const PatternSpec& spec,
                                          const std::vector<RigObservation>& obs,
                                          const ScanCalibrationResult& out) {
  const int ns = rig.turntable.steps;
  WriteFileAtomic(scan.Path(layout::kCalibratedRig), CalibratedRigToJson(out.rig));
  WriteFileAtomic(scan.Path(layout::kCalibReport), out.report.dump(2) + "\n");
  std::string ceres = "# rig bundle adjustment\n" + out.ba.report;
  WriteFileAtomic(scan.Path(layout::kCeresReport), ceres);
  WritePng(scan.Path(layout::kCalibResiduals),
           ResidualPlot(out.ba, CornerResiduals(out.ba, spec, obs), ns));
  std::vector<CameraIntrinsics> intr = out.ba.intrinsics;
  const ColmapModel model = MakeColmapModel(
      intr, ns, [&](int c, int s) { return fmt::format("{}/s{:03}.png", rig.cameras[c].id, s); },
      [&](int c, int s) { return out.ba.CamFromAcq(c, s); });
  WriteColmapText(model, scan.Path(layout::kColmapModel));
  return {layout::kCalibratedRig, layout::kCalibReport, layout::kCeresReport,
          layout::kCalibResiduals, layout::kColmapModel};
}

}  // namespace

ScanCalibrationResult CalibrateScan(const fs::path& root, const ScanCalibrationOptions& o,
                                    Force force) {
  if (const std::string e = o.Check(); !e.empty()) throw InputError("<options>", "calibrate", e);
  ScanFolder scan = ScanFolder::Open(root);
  ScanLock lock(root);
  Rig rig = LoadRig(scan.Path(layout::kRig));
  const PatternSpec spec = TargetPattern(rig, scan.Path(layout::kRig).string());
  // The flag's folder before the scan's captures: a mistyped --intrinsics-dir is named first.
  const std::string intrinsics_digest = LoadIntrinsicsDir(o.intrinsics_dir, &rig);
  if (!fs::is_directory(scan.Path(layout::kTargetImages)))
    throw InputError(scan.Path(layout::kTargetImages).string(), layout::kTargetImages,
                     "the target captures (srf acquire captures them)");
  std::vector<std::string> inputs = {layout::kRig, layout::kTargetImages};
  const bool have_sphere = rig.mirror_sphere && fs::is_directory(scan.Path(layout::kSphereImages));
  if (have_sphere) inputs.emplace_back(layout::kSphereImages);
  nlohmann::json opts = OptionsToJson(o);
  // The intrinsics files live outside the scan: their digest makes a change rerun the stage.
  if (!intrinsics_digest.empty()) opts["intrinsics_sha256"] = Sha256Hex(intrinsics_digest);
  StageRecord rec = scan.BeginStage("calibrate", opts, inputs);
  ScanCalibrationResult out;
  if (force == Force::kIfStale && scan.IsUpToDate(rec)) {
    out.skipped = true;
    out.rig = LoadCalibratedRig(scan.Path(layout::kCalibratedRig));
    return out;
  }

  double t0 = SteadyNow();
  std::vector<RigObservation> obs = DetectTargets(scan, rig, spec, &out);
  out.detection_s = SteadyNow() - t0;
  t0 = SteadyNow();
  AdjustRig(rig, spec, o.RigBa(), &obs, &out);
  out.rig_ba_s = SteadyNow() - t0;

  const SphereCaptures sphere = ReadSphereCaptures(scan, rig, have_sphere);
  PlaceTableTop(rig, o.target_height_m, sphere, &out);
  for (const auto& [c, s] : out.ba.dropped_edge_on)
    out.rejected.emplace_back(TargetImage(rig, c, s), "target seen nearly edge-on");
  AssembleRig(rig, o, sphere, &out);
  out.report = CalibrationReport(rig, out, opts, have_sphere);
  scan.FinishStage(rec, WriteCalibration(scan, rig, spec, obs, out));
  return out;
}

}  // namespace srf::calibrate
