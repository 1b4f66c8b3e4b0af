#include "calibrate/intrinsics.h"

#include <algorithm>
#include <cmath>

#include <ceres/ceres.h>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>

#include <opencv2/imgcodecs.hpp>

#include "calibrate/covariance.h"
#include "core/error.h"
#include "core/file_extension.h"
#include "core/fs.h"
#include "core/options.h"
#include "core/parallel.h"
#include "core/progress.h"

namespace srf::calibrate {
namespace {

// Residual of one corner: the project's camera model over (intrinsics, pose) parameter blocks.
struct CornerResidual {
  CornerResidual(const cv::Point3f& X, const cv::Point2f& x) : X_{X.x, X.y, X.z}, x_{x.x, x.y} {}
  template <typename T>
  bool operator()(const T* intrinsics, const T* q_xyzw, const T* t, T* residual) const {
    const T X[3] = {T(X_[0]), T(X_[1]), T(X_[2])};
    T p[3];
    TransformPoint(q_xyzw, t, X, p);
    if (p[2] <= T(0)) return false;
    T uv[2];
    ProjectPoint(intrinsics, p, uv);
    residual[0] = uv[0] - T(x_[0]);
    residual[1] = uv[1] - T(x_[1]);
    return true;
  }
  double X_[3], x_[2];
};

struct View {
  std::vector<cv::Point3f> object;
  std::vector<cv::Point2f> image;
  std::string label;
};

double ViewRms(const CameraIntrinsics& cam, const Rigid3d& pose, const View& v) {
  double sum = 0;
  for (size_t j = 0; j < v.object.size(); ++j) {
    Eigen::Vector2d uv;
    const Eigen::Vector3d p = pose * Eigen::Vector3d(v.object[j].x, v.object[j].y, v.object[j].z);
    if (!cam.Project(p, &uv)) return std::numeric_limits<double>::infinity();
    sum += (uv - Eigen::Vector2d(v.image[j].x, v.image[j].y)).squaredNorm();
  }
  return std::sqrt(sum / double(v.object.size()));
}

struct Fit {
  CameraIntrinsics cam;
  std::vector<Rigid3d> poses;
  double opencv_rms = 0;
};

Fit OpenCvFit(const std::vector<View>& views, int w, int h, const IntrinsicsOptions& o) {
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> img;
  for (const auto& v : views) {
    obj.push_back(v.object);
    img.push_back(v.image);
  }
  cv::Mat K, dist;
  std::vector<cv::Mat> rvecs, tvecs;
  int flags = 0;
  if (o.fix_k3) flags |= cv::CALIB_FIX_K3;
  if (o.fix_tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  Fit f;
  f.opencv_rms = cv::calibrateCamera(obj, img, cv::Size(w, h), K, dist, rvecs, tvecs, flags);
  f.cam.width = w;
  f.cam.height = h;
  f.cam.params = {
      K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2),
      K.at<double>(1, 2), dist.at<double>(0), dist.at<double>(1),
      dist.at<double>(2), dist.at<double>(3), dist.total() > 4 ? dist.at<double>(4) : 0.0};
  for (size_t i = 0; i < views.size(); ++i) {
    cv::Mat R;
    cv::Rodrigues(rvecs[i], R);
    Eigen::Matrix3d Re;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Re(r, c) = R.at<double>(r, c);
    f.poses.push_back(Rigid3d::FromMatrix(
        Re, {tvecs[i].at<double>(0), tvecs[i].at<double>(1), tvecs[i].at<double>(2)}));
  }
  return f;
}

void CeresRefine(const std::vector<View>& views, const IntrinsicsOptions& o, Fit* f,
                 std::array<double, kCameraNumParams>* stddev, std::string* report) {
  ceres::Problem problem;
  double* K = f->cam.params.data();
  for (size_t i = 0; i < views.size(); ++i) {
    double* q = f->poses[i].rotation.coeffs().data();
    double* t = f->poses[i].translation.data();
    for (size_t j = 0; j < views[i].object.size(); ++j) {
      auto* cost = new ceres::AutoDiffCostFunction<CornerResidual, 2, kCameraNumParams, 4, 3>(
          new CornerResidual(views[i].object[j], views[i].image[j]));
      problem.AddResidualBlock(cost, o.huber_px > 0 ? new ceres::HuberLoss(o.huber_px) : nullptr, K,
                               q, t);
    }
    problem.SetManifold(q, new ceres::EigenQuaternionManifold);
  }
  std::vector<int> fixed;
  if (o.fix_tangential) fixed.insert(fixed.end(), {6, 7});
  if (o.fix_k3) fixed.push_back(8);
  if (!fixed.empty()) problem.SetManifold(K, new ceres::SubsetManifold(kCameraNumParams, fixed));
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_SCHUR;
  so.max_num_iterations = 200;
  so.function_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  so.gradient_tolerance = 1e-12;
  so.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  *report = summary.FullReport();
  if (!summary.IsSolutionUsable())
    throw RuntimeError(fmt::format("intrinsics: Ceres failed: {}", summary.message));

  stddev->fill(0.0);
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.null_space_rank = -1;  // pseudo-inverse: fixed parameters give zero variance
  ceres::Covariance cov(co);
  std::vector<std::pair<const double*, const double*>> blocks = {{K, K}};
  if (cov.Compute(blocks, &problem)) {
    double C[kCameraNumParams * kCameraNumParams];
    cov.GetCovarianceBlock(K, K, C);
    const int n_res = summary.num_residuals, n_par = summary.num_effective_parameters;
    const double sigma2 = n_res > n_par ? 2.0 * summary.final_cost / (n_res - n_par) : 0.0;
    for (int i = 0; i < kCameraNumParams; ++i)
      (*stddev)[i] =
          ReproducibleSigma(std::sqrt(std::max(0.0, C[i * kCameraNumParams + i] * sigma2)));
  }
}

}  // namespace

std::string IntrinsicsOptions::Check() const {
  if (huber_px < 0) return "huber_px: expected >= 0";
  if (!(outlier_factor > 1)) return "outlier_factor: expected > 1";
  if (min_images < 3) return "min_images: expected at least 3";
  return {};
}

IntrinsicsResult CalibrateIntrinsics(const std::vector<Detection>& detections,
                                     const PatternSpec& spec, int width, int height,
                                     const IntrinsicsOptions& o) {
  IntrinsicsResult r;
  r.options = o;
  r.pattern = fmt::format("{}:{}x{}:{}", NameOf(spec.type), spec.cols, spec.rows, spec.square_m);
  std::vector<View> views;
  for (const auto& d : detections) {
    if (!d.ok) {
      r.rejected.emplace_back(d.image, d.reason);
      continue;
    }
    if (d.corners.size() < 6) {
      r.rejected.emplace_back(d.image, "fewer than 6 corners");
      continue;
    }
    views.push_back({TargetPoints(spec, d.ids), d.corners, d.image});
  }
  auto need = [&]() {
    if (int(views.size()) < o.min_images)
      throw InputError("<images>", "",
                       fmt::format("intrinsics need at least {} images with the pattern, {} usable "
                                   "({} rejected)",
                                   o.min_images, views.size(), r.rejected.size()));
  };
  need();
  Fit f;
  for (int round = 0; round < 3; ++round) {
    f = OpenCvFit(views, width, height, o);
    if (o.refine_with_ceres) CeresRefine(views, o, &f, &r.stddev, &r.solver_report);
    std::vector<double> rms;
    for (size_t i = 0; i < views.size(); ++i) rms.push_back(ViewRms(f.cam, f.poses[i], views[i]));
    std::vector<double> sorted = rms;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double limit = std::max(o.outlier_min_px, o.outlier_factor * sorted[sorted.size() / 2]);
    std::vector<View> kept;
    for (size_t i = 0; i < views.size(); ++i) {
      if (rms[i] > limit)
        r.rejected.emplace_back(views[i].label, fmt::format("reprojection RMS {:.3f} px above the "
                                                            "outlier limit {:.3f} px",
                                                            rms[i], limit));
      else
        kept.push_back(views[i]);
    }
    if (kept.size() == views.size()) {
      r.image_rms_px = rms;
      break;
    }
    views = std::move(kept);
    need();
  }
  r.camera = f.cam;
  r.opencv_rms_px = f.opencv_rms;
  r.cam_from_target = f.poses;
  double sum = 0;
  size_t n = 0;
  for (size_t i = 0; i < views.size(); ++i) {
    r.used.push_back(views[i].label);
    if (r.image_rms_px.size() != views.size())
      r.image_rms_px.push_back(ViewRms(f.cam, f.poses[i], views[i]));
    sum += r.image_rms_px[i] * r.image_rms_px[i] * double(views[i].object.size());
    n += views[i].object.size();
  }
  r.rms_px = std::sqrt(sum / double(n));
  for (double p : r.camera.params)
    if (!std::isfinite(p))
      throw RuntimeError("intrinsics: the solution is not finite (degenerate views?)");
  return r;
}

IntrinsicsResult CalibrateIntrinsicsFromFolder(const std::string& folder, const PatternSpec& spec,
                                               const IntrinsicsOptions& options) {
  if (!fs::is_directory(folder)) throw InputError(folder, "", "expected a folder of images");
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(folder)) {
    const std::string ext = LowerExtension(e.path());
    if (e.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" ||
                                ext == ".tiff" || ext == ".bmp"))
      files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  if (files.empty())
    throw InputError(folder, "", "no images (.png, .jpg, .tif, .bmp) in the folder");
  std::vector<Detection> detections(files.size());
  std::vector<cv::Size> sizes(files.size());
  Progress progress(std::string("detect ") + NameOf(spec.type), int64_t(files.size()));
  ParallelFor(int64_t(files.size()), [&](int64_t i) {
    const cv::Mat img = cv::imread(files[i].string(), cv::IMREAD_GRAYSCALE);
    const std::string label = files[i].filename().string();
    if (img.empty()) {
      detections[i].image = label;
      detections[i].reason = "not a readable image";
    } else {
      sizes[i] = img.size();
      detections[i] = DetectPattern(img, spec, label);
    }
    progress.Advance();
  });
  progress.Finish();
  LogDetections(detections);
  // The image size is the most common size; others cannot share intrinsics.
  cv::Size size = sizes[0];
  int best = 0;
  for (const auto& s1 : sizes) {
    const int n = int(std::count(sizes.begin(), sizes.end(), s1));
    if (s1.area() > 0 && n > best) {
      best = n;
      size = s1;
    }
  }
  for (size_t i = 0; i < files.size(); ++i)
    if (detections[i].ok && sizes[i] != size) {
      detections[i].ok = false;
      detections[i].reason = fmt::format("size {}x{} differs from the others' {}x{}",
                                         sizes[i].width, sizes[i].height, size.width, size.height);
    }
  return CalibrateIntrinsics(detections, spec, size.width, size.height, options);
}

std::string IntrinsicsToJson(const IntrinsicsResult& r) {
  const auto& p = r.camera.params;
  nlohmann::json j = {{"format", "srfkit-camera"},
                      {"format_version", 1},
                      {"model", "OPENCV_RADTAN5"},
                      {"width", r.camera.width},
                      {"height", r.camera.height},
                      {"fx", p[0]},
                      {"fy", p[1]},
                      {"cx", p[2]},
                      {"cy", p[3]},
                      {"k1", p[4]},
                      {"k2", p[5]},
                      {"p1", p[6]},
                      {"p2", p[7]},
                      {"k3", p[8]},
                      {"distortion", {p[4], p[5], p[6], p[7], p[8]}},
                      {"rms", r.rms_px},
                      {"opencv_rms", r.opencv_rms_px}};
  const char* names[kCameraNumParams] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  for (int i = 0; i < kCameraNumParams; ++i) j["stddev"][names[i]] = r.stddev[i];
  for (size_t i = 0; i < r.used.size(); ++i)
    j["images"].push_back({{"image", r.used[i]}, {"rms", r.image_rms_px[i]}});
  j["options"] = OptionsToJson(r.options);
  j["pattern"] = r.pattern;
  j["rejected"] = nlohmann::json::array();
  for (const auto& [img, why] : r.rejected)
    j["rejected"].push_back({{"image", img}, {"reason", why}});
  return j.dump(2) + "\n";
}

CameraIntrinsics LoadCameraJson(const fs::path& path) {
  const std::string file = path.string();
  RequireFile(path, "a camera.json, as srf calibrate intrinsics --out writes");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ReadFile(path));
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file, "", fmt::format("JSON ({})", e.what()));
  }
  if (!j.is_object() || j.value("format", "") != "srfkit-camera")
    throw InputError(file, "format", "\"srfkit-camera\"");
  if (!j.contains("format_version") || !j["format_version"].is_number_integer() ||
      j["format_version"].get<int>() != 1)
    throw InputError(file, "format_version", "1");
  CameraIntrinsics k;
  for (const char* key : {"width", "height"}) {
    if (!j.contains(key) || !j[key].is_number_integer() || j[key].get<int64_t>() < 1 ||
        j[key].get<int64_t>() > 65536)
      throw InputError(file, key, "an image size of 1..65536 pixels");
  }
  k.width = j["width"].get<int>();
  k.height = j["height"].get<int>();
  const char* names[kCameraNumParams] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  for (int i = 0; i < kCameraNumParams; ++i) {
    if (!j.contains(names[i]) || !j[names[i]].is_number() ||
        !std::isfinite(j[names[i]].get<double>()))
      throw InputError(file, names[i], "a finite number");
    k.params[i] = j[names[i]].get<double>();
  }
  if (!(k.fx() > 0) || !(k.fy() > 0)) throw InputError(file, "fx", "positive focal lengths");
  return k;
}

}  // namespace srf::calibrate
