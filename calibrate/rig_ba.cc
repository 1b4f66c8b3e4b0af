#include "calibrate/rig_ba.h"

#include <cmath>
#include <numbers>
#include <set>

#include <ceres/ceres.h>
#include <fmt/format.h>
#include <opencv2/calib3d.hpp>

#include "calibrate/covariance.h"
#include "core/error.h"

namespace srf::calibrate {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct RigCornerResidual {
  RigCornerResidual(const cv::Point3f& X, const cv::Point2f& x) : X_{X.x, X.y, X.z}, x_{x.x, x.y} {}
  template <typename T>
  bool operator()(const T* K, const T* q_cr, const T* t_cr, const T* theta, const T* q_at,
                  const T* t_at, T* r) const {
    const T X[3] = {T(X_[0]), T(X_[1]), T(X_[2])};
    T p_acq[3];
    TransformPoint(q_at, t_at, X, p_acq);
    using std::cos;
    using std::sin;
    const T c = cos(theta[0]), s = sin(theta[0]);
    const T p_rig[3] = {c * p_acq[0] - s * p_acq[1], s * p_acq[0] + c * p_acq[1], p_acq[2]};
    T p_cam[3];
    TransformPoint(q_cr, t_cr, p_rig, p_cam);
    if (p_cam[2] <= T(0)) return false;
    T uv[2];
    ProjectPoint(K, p_cam, uv);
    r[0] = uv[0] - T(x_[0]);
    r[1] = uv[1] - T(x_[1]);
    return true;
  }
  double X_[3], x_[2];
};

struct AnglePrior {
  AnglePrior(double reading, double sigma) : reading_(reading), sigma_(sigma) {}
  template <typename T>
  bool operator()(const T* theta, T* r) const {
    r[0] = (theta[0] - T(reading_)) / T(sigma_);
    return true;
  }
  double reading_, sigma_;
};

// Yaw gauge: camera 0's centre -R^T t has y = 0 in the rig frame.
struct YawGauge {
  template <typename T>
  bool operator()(const T* q, const T* t, T* r) const {
    const T qc[4] = {-q[0], -q[1], -q[2], q[3]};
    const T zero[3] = {T(0), T(0), T(0)};
    const T mt[3] = {-t[0], -t[1], -t[2]};
    T c[3];
    TransformPoint(qc, zero, mt, c);
    r[0] = T(1e4) * c[1];
    return true;
  }
};

// Ratio of the smaller to the larger spread of the corners: near 0 when the target is seen
// edge-on (its image collapses to a line).
double Flatness(const std::vector<cv::Point2f>& pts) {
  double mx = 0, my = 0;
  for (const auto& p : pts) mx += p.x, my += p.y;
  mx /= pts.size();
  my /= pts.size();
  double sxx = 0, syy = 0, sxy = 0;
  for (const auto& p : pts) {
    sxx += (p.x - mx) * (p.x - mx);
    syy += (p.y - my) * (p.y - my);
    sxy += (p.x - mx) * (p.y - my);
  }
  const double tr = sxx + syy, det = sxx * syy - sxy * sxy;
  const double disc = std::sqrt(std::max(0.0, tr * tr / 4 - det));
  const double l1 = tr / 2 + disc, l2 = tr / 2 - disc;
  return l1 > 0 ? std::sqrt(std::max(0.0, l2) / l1) : 0.0;
}

Rigid3d FromCv(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  Eigen::Matrix3d Re;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) Re(r, c) = R.at<double>(r, c);
  return Rigid3d::FromMatrix(Re, {tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)});
}

}  // namespace

std::string RigBaOptions::Check() const {
  if (step_prior_deg < 0) return "step_prior_deg: expected >= 0";
  if (huber_px < 0) return "huber_px: expected >= 0";
  if (!(max_rms_px > 0)) return "max_rms_px: expected > 0";
  if (max_iterations < 1) return "max_iterations: expected >= 1";
  return {};
}

Rigid3d RigBaResult::CamFromAcq(int camera, int step) const {
  return cam_from_rig.at(camera) * RotationAboutZ(step_deg.at(step) * kDeg);
}

void MoveOriginAlongAxis(double dz, RigBaResult* r) {
  // p_old = p_new + dz z, and rotations about z commute with it, so every view moves alike.
  const Rigid3d old_from_new(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, dz));
  for (Rigid3d& t : r->cam_from_rig) t = t * old_from_new;
  r->acq_from_target = old_from_new.Inverse() * r->acq_from_target;
}

namespace {

// The observations the adjustment uses: views that see the target nearly edge-on are dropped
// (their corners carry almost no information on the pose and make the problem ill-conditioned);
// RuntimeError when a camera or the table axis is left undetermined.
std::vector<RigObservation> UsableObservations(const Rig& rig,
                                               const std::vector<RigObservation>& all_obs,
                                               std::vector<std::pair<int, int>>* dropped) {
  const int nc = int(rig.cameras.size()), ns = rig.turntable.steps;
  std::vector<RigObservation> obs;
  int edge_on = 0;
  for (const auto& ob : all_obs) {
    if (ob.camera < 0 || ob.camera >= nc || ob.step < 0 || ob.step >= ns)
      throw InputError("<observations>", fmt::format("camera {} step {}", ob.camera, ob.step),
                       "outside the rig's cameras and steps");
    if (ob.corners.size() < 6 || ob.corners.size() != ob.ids.size()) continue;
    if (Flatness(ob.corners) < 0.08) {
      ++edge_on;
      dropped->emplace_back(ob.camera, ob.step);
      continue;
    }
    obs.push_back(ob);
  }
  std::vector<int> per_camera(nc, 0);
  std::set<int> steps_seen;
  for (const auto& ob : obs) {
    ++per_camera[ob.camera];
    steps_seen.insert(ob.step);
  }
  for (int c = 0; c < nc; ++c)
    if (per_camera[c] < 2)
      throw RuntimeError(fmt::format(
          "rig calibration is degenerate: camera {} sees the target in {} usable views (need 2){}",
          rig.cameras[c].id, per_camera[c],
          edge_on ? fmt::format("; {} views rejected as edge-on", edge_on) : ""));
  if (steps_seen.size() < 3)
    throw RuntimeError(fmt::format(
        "rig calibration is degenerate: too few table steps with target views ({}; need 3 to "
        "find the table axis)",
        steps_seen.size()));
  return obs;
}

// The initial target pose from the view with the most corners (PnP with nominal intrinsics).
Rigid3d InitialTargetPose(const PatternSpec& target, const std::vector<RigObservation>& obs,
                          const RigBaResult& res, const std::vector<double>& theta,
                          double target_height_m) {
  const RigObservation* best = &obs[0];
  for (const auto& ob : obs)
    if (ob.corners.size() > best->corners.size()) best = &ob;
  const auto& K = res.intrinsics[best->camera].params;
  const cv::Matx33d Km(K[0], 0, K[2], 0, K[1], K[3], 0, 0, 1);
  const std::vector<double> dist(K.begin() + 4, K.end());
  cv::Mat rvec, tvec;
  cv::solvePnP(TargetPoints(target, best->ids), best->corners, Km, dist, rvec, tvec);
  const Rigid3d cam_from_target = FromCv(rvec, tvec);
  Rigid3d acq_from_target =
      (res.cam_from_rig[best->camera] * RotationAboutZ(theta[best->step])).Inverse() *
      cam_from_target;
  acq_from_target.translation.z() = target_height_m;
  return acq_from_target;
}

// Every corner's residual, the manifolds, the gauge (camera 0's yaw, the target's height) and
// the table angles' prior.
void BuildRigProblem(const PatternSpec& target, const std::vector<RigObservation>& obs,
                     const RigBaOptions& o, RigBaResult* res, std::vector<double>* theta,
                     ceres::Problem* problem) {
  const int nc = int(res->cam_from_rig.size()), ns = int(theta->size());
  double* q_at = res->acq_from_target.rotation.coeffs().data();
  double* t_at = res->acq_from_target.translation.data();
  for (const auto& ob : obs) {
    const auto X = TargetPoints(target, ob.ids);
    double* K = res->intrinsics[ob.camera].params.data();
    double* q = res->cam_from_rig[ob.camera].rotation.coeffs().data();
    double* t = res->cam_from_rig[ob.camera].translation.data();
    for (size_t j = 0; j < X.size(); ++j) {
      auto* cost =
          new ceres::AutoDiffCostFunction<RigCornerResidual, 2, kCameraNumParams, 4, 3, 1, 4, 3>(
              new RigCornerResidual(X[j], ob.corners[j]));
      problem->AddResidualBlock(cost, o.huber_px > 0 ? new ceres::HuberLoss(o.huber_px) : nullptr,
                                K, q, t, &(*theta)[ob.step], q_at, t_at);
    }
    res->observations += int(X.size());
  }
  for (int c = 0; c < nc; ++c) {
    problem->SetManifold(res->cam_from_rig[c].rotation.coeffs().data(),
                         new ceres::EigenQuaternionManifold);
    if (!o.refine_intrinsics) problem->SetParameterBlockConstant(res->intrinsics[c].params.data());
  }
  problem->SetManifold(q_at, new ceres::EigenQuaternionManifold);
  problem->SetManifold(t_at, new ceres::SubsetManifold(3, {2}));
  problem->AddResidualBlock(new ceres::AutoDiffCostFunction<YawGauge, 1, 4, 3>(new YawGauge),
                            nullptr, res->cam_from_rig[0].rotation.coeffs().data(),
                            res->cam_from_rig[0].translation.data());
  for (int s = 0; s < ns; ++s) {
    double* th = &(*theta)[s];
    if (!problem->HasParameterBlock(th)) continue;
    if (s == 0 || o.step_prior_deg == 0) {
      problem->SetParameterBlockConstant(th);
    } else {
      problem->AddResidualBlock(new ceres::AutoDiffCostFunction<AnglePrior, 1, 1>(
                                    new AnglePrior(*th, o.step_prior_deg * kDeg)),
                                nullptr, th);
    }
  }
}

// Per view, per camera and overall reprojection RMS; RuntimeError above max_rms_px.
void ReprojectionStatistics(const PatternSpec& target, const std::vector<RigObservation>& obs,
                            const std::vector<double>& theta, double max_rms_px, RigBaResult* res) {
  const int nc = int(res->cam_from_rig.size()), ns = int(theta.size());
  res->view_rms_px.assign(nc, std::vector<double>(ns, -1.0));
  std::vector<double> cam_sum(nc, 0), cam_n(nc, 0);
  double total = 0;
  for (const auto& ob : obs) {
    const auto X = TargetPoints(target, ob.ids);
    const Rigid3d cam_from_target =
        res->cam_from_rig[ob.camera] * RotationAboutZ(theta[ob.step]) * res->acq_from_target;
    double sum = 0;
    for (size_t j = 0; j < X.size(); ++j) {
      Eigen::Vector2d uv;
      res->intrinsics[ob.camera].Project(cam_from_target * Eigen::Vector3d(X[j].x, X[j].y, X[j].z),
                                         &uv);
      sum += (uv - Eigen::Vector2d(ob.corners[j].x, ob.corners[j].y)).squaredNorm();
    }
    res->view_rms_px[ob.camera][ob.step] = std::sqrt(sum / X.size());
    cam_sum[ob.camera] += sum;
    cam_n[ob.camera] += double(X.size());
    total += sum;
  }
  for (int c = 0; c < nc; ++c) res->camera_rms_px.push_back(std::sqrt(cam_sum[c] / cam_n[c]));
  res->rms_px = std::sqrt(total / res->observations);
  if (!std::isfinite(res->rms_px) || res->rms_px > max_rms_px)
    throw RuntimeError(fmt::format(
        "rig calibration is inconsistent: reprojection RMS {:.2f} px exceeds {:.2f} px (wrong "
        "nominal rig, a moved target, or bad detections)",
        res->rms_px, max_rms_px));
}

// Determinacy: each camera's position and focal length must be pinned down by the views. The
// covariance is a pseudo-inverse, because at small fields of view k3 (and k2) are nearly
// collinear with k1 and make J^T J numerically singular without mattering for the pose.
void CheckDeterminacy(const Rig& rig, const RigBaOptions& o, const ceres::Solver::Summary& summary,
                      ceres::Problem* problem, RigBaResult* res) {
  const int nc = int(rig.cameras.size());
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.null_space_rank = -1;
  ceres::Covariance cov(co);
  std::vector<std::pair<const double*, const double*>> blocks;
  for (int c = 0; c < nc; ++c) {
    const double* t = res->cam_from_rig[c].translation.data();
    blocks.emplace_back(t, t);
    if (o.refine_intrinsics)
      blocks.emplace_back(res->intrinsics[c].params.data(), res->intrinsics[c].params.data());
  }
  if (!cov.Compute(blocks, problem))
    throw RuntimeError("rig calibration: the covariance of the solution could not be computed");
  const double sigma2 =
      std::max(1.0, 2.0 * summary.final_cost / std::max(1, summary.num_residuals));
  for (int c = 0; c < nc; ++c) {
    double T[9];
    cov.GetCovarianceBlock(res->cam_from_rig[c].translation.data(),
                           res->cam_from_rig[c].translation.data(), T);
    const double pos_sigma = std::sqrt(std::max(0.0, (T[0] + T[4] + T[8]) * sigma2));
    double f_sigma = 0;
    if (o.refine_intrinsics) {
      double K[kCameraNumParams * kCameraNumParams];
      cov.GetCovarianceBlock(res->intrinsics[c].params.data(), res->intrinsics[c].params.data(), K);
      f_sigma = std::sqrt(std::max(0.0, K[0] * sigma2)) / res->intrinsics[c].fx();
    }
    res->position_sigma_m.push_back(ReproducibleSigma(pos_sigma));
    res->focal_sigma_rel.push_back(ReproducibleSigma(f_sigma));
    if (!(pos_sigma < o.max_position_sigma_m) || !(f_sigma < o.max_focal_sigma_rel))
      throw RuntimeError(fmt::format(
          "rig calibration is degenerate: camera {} is not determined by its views (position "
          "sigma {:.3g} m, focal sigma {:.3g}%): target seen edge-on, too little rotation, or all "
          "views alike",
          rig.cameras[c].id, pos_sigma, 100 * f_sigma));
  }
}

}  // namespace

RigBaResult CalibrateRig(const Rig& rig, const PatternSpec& target,
                         const std::vector<RigObservation>& all_obs, const RigBaOptions& o) {
  const int ns = rig.turntable.steps;
  RigBaResult res;
  const std::vector<RigObservation> obs = UsableObservations(rig, all_obs, &res.dropped_edge_on);
  for (const auto& c : rig.cameras) {
    res.intrinsics.push_back(c.intrinsics);
    res.cam_from_rig.push_back(c.cam_from_rig);
  }
  std::vector<double> theta(ns);
  for (int s = 0; s < ns; ++s) theta[s] = rig.turntable.AngleDeg(s) * kDeg;
  res.acq_from_target = InitialTargetPose(target, obs, res, theta, o.target_height_m);

  ceres::Problem problem;
  BuildRigProblem(target, obs, o, &res, &theta, &problem);
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_SCHUR;
  so.max_num_iterations = o.max_iterations;
  so.function_tolerance = 1e-12;
  so.gradient_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  res.report = summary.FullReport();
  if (!summary.IsSolutionUsable() || summary.termination_type == ceres::NO_CONVERGENCE)
    throw RuntimeError(fmt::format("rig calibration did not converge: {}", summary.message));

  ReprojectionStatistics(target, obs, theta, o.max_rms_px, &res);
  CheckDeterminacy(rig, o, summary, &problem, &res);
  for (int s = 0; s < ns; ++s) res.step_deg.push_back(theta[s] / kDeg);
  const Rigid3d cam0_from_rig = res.cam_from_rig[0];
  res.axis_in_cam0 = cam0_from_rig.rotation * Eigen::Vector3d::UnitZ();
  res.axis_point_in_cam0 = cam0_from_rig.translation;
  for (const auto& K : res.intrinsics)
    for (double p : K.params)
      if (!std::isfinite(p)) throw RuntimeError("rig calibration produced non-finite intrinsics");
  return res;
}

}  // namespace srf::calibrate
