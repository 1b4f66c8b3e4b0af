#include "calibrate/lamps.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <ceres/sphere_manifold.h>
#include <fmt/format.h>

#include "calibrate/covariance.h"
#include "core/error.h"

namespace srf::calibrate {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

std::vector<float> Gray(const Image& img) {
  std::vector<float> g(img.pixels());
  for (size_t p = 0; p < g.size(); ++p) {
    float s = 0;
    for (int c = 0; c < img.channels; ++c) s += img.data[p * img.channels + c];
    g[p] = s / float(img.channels);
  }
  return g;
}

float Quantile(std::vector<float> v, double q) {
  if (v.empty()) return 0;
  const size_t k = std::min(v.size() - 1, size_t(q * double(v.size() - 1)));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

// Rim tangency: the rim ray makes the sphere's angular radius with the centre's direction.
struct RimResidual {
  RimResidual(const Eigen::Vector3d& ray, const Rigid3d& cam_from_frame, double radius, double f)
      : ray_(ray), q_(cam_from_frame.rotation), t_(cam_from_frame.translation), r_(radius), f_(f) {}
  template <typename T>
  bool operator()(const T* c, T* res) const {
    const Eigen::Matrix<T, 3, 1> cf(c[0], c[1], c[2]);
    const Eigen::Matrix<T, 3, 1> cc = q_.cast<T>() * cf + t_.cast<T>();
    const T d = cc.norm();
    if (!(d > T(r_))) return false;
    const Eigen::Matrix<T, 3, 1> r = ray_.cast<T>();
    const T angle = atan2(r.cross(cc).norm(), r.dot(cc));
    res[0] = T(f_) * (angle - asin(T(r_) / d));
    return true;
  }
  Eigen::Vector3d ray_;
  Eigen::Quaterniond q_;
  Eigen::Vector3d t_;
  double r_, f_;
};

// Rotation of p about unit axis a by angle phi.
template <typename T>
void Rotate(const T* a, const T& phi, const T* p, T* out) {
  const T aa[3] = {a[0] * phi, a[1] * phi, a[2] * phi};
  ceres::AngleAxisRotatePoint(aa, p, out);
}

// Near lamps: the ray from P towards the model's lamp position.
struct NearRay {
  NearRay(const LampRay& r, double weight) : o_(r.origin), d_(r.dir), w_(weight) {}
  template <typename T>
  bool operator()(const T* axis, const T* point, const T* phi, const T* q, T* res) const {
    T rel[3] = {q[0] - point[0], q[1] - point[1], q[2] - point[2]}, rot[3];
    Rotate(axis, phi[0], rel, rot);
    const Eigen::Matrix<T, 3, 1> p(rot[0] + point[0], rot[1] + point[1], rot[2] + point[2]);
    Eigen::Matrix<T, 3, 1> v = p - o_.cast<T>();
    const T n = v.norm();
    if (!(n > T(1e-9))) return false;
    v /= n;
    for (int k = 0; k < 3; ++k) res[k] = T(w_) * (v[k] - T(d_[k]));
    return true;
  }
  Eigen::Vector3d o_, d_;
  double w_;
};

struct DistantRay {
  DistantRay(const LampRay& r, double weight) : d_(r.dir), w_(weight) {}
  template <typename T>
  bool operator()(const T* axis, const T* phi, const T* u, T* res) const {
    T rot[3];
    Rotate(axis, phi[0], u, rot);
    for (int k = 0; k < 3; ++k) res[k] = T(w_) * (rot[k] - T(d_[k]));
    return true;
  }
  Eigen::Vector3d d_;
  double w_;
};

// Near lamps: the distance from the frame's origin is not observable from one sphere (the whole
// configuration scales about the sphere), so it rests on the rig file's value.
struct DistancePrior {
  DistancePrior(double nominal, double sigma) : d_(nominal), s_(sigma) {}
  template <typename T>
  bool operator()(const T* q, T* res) const {
    res[0] = (sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]) - T(d_)) / T(s_);
    return true;
  }
  double d_, s_;
};

struct ScalarPrior {
  ScalarPrior(double value, double sigma) : v_(value), s_(sigma) {}
  template <typename T>
  bool operator()(const T* x, T* res) const {
    res[0] = (x[0] - T(v_)) / T(s_);
    return true;
  }
  double v_, s_;
};

// A spot: b + A * (pixel integral of a Gaussian at (mx, my) with sigma exp(ls)), p = mx, my, ls,
// A, b; the value in units of the image noise.
struct SpotResidual {
  SpotResidual(int x, int y, double v) : x_(x), y_(y), v_(v) {}
  template <typename T>
  bool operator()(const T* p, T* r) const {
    const T k = T(1) / (exp(p[2]) * T(std::sqrt(2.0)));
    const T ex = T(0.5) * (erf((T(x_ + 0.5) - p[0]) * k) - erf((T(x_ - 0.5) - p[0]) * k));
    const T ey = T(0.5) * (erf((T(y_ + 0.5) - p[1]) * k) - erf((T(y_ - 0.5) - p[1]) * k));
    r[0] = p[4] + p[3] * ex * ey - T(v_);
    return true;
  }
  int x_, y_;
  double v_;
};

constexpr double kDistancePriorRel = 0.05;
constexpr double kAxisPointSigmaM = 0.05;

// The arm's axis passes near the table axis (a weak prior keeps its point defined in near mode).
struct AxisPointPrior {
  template <typename T>
  bool operator()(const T* p, T* res) const {
    res[0] = p[0] / T(kAxisPointSigmaM);
    res[1] = p[1] / T(kAxisPointSigmaM);
    return true;
  }
};

}  // namespace

std::string LampOptions::Check() const {
  if (!(arm_prior_deg > 0)) return "arm_prior_deg: expected > 0";
  if (!(ray_sigma_deg > 0)) return "ray_sigma_deg: expected > 0";
  if (!(min_highlight_snr > 0)) return "min_highlight_snr: expected > 0";
  if (!(max_axis_sigma_deg > 0)) return "max_axis_sigma_deg: expected > 0";
  return {};
}

Image MedianOverLamps(const SphereImages& images) {
  std::vector<const Image*> have;
  for (const auto& im : images.by_direction)
    if (im.width > 0) have.push_back(&im);
  if (have.empty()) return {};
  Image med(have[0]->width, have[0]->height, have[0]->channels);
  std::vector<float> v(have.size());
  for (size_t i = 0; i < med.data.size(); ++i) {
    for (size_t k = 0; k < have.size(); ++k) v[k] = have[k]->data[i];
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    med.data[i] = v[v.size() / 2];
  }
  return med;
}

Eigen::Vector3d SphereCentreFromRimCentroids(
    const std::vector<SphereCamera>& cameras,
    const std::vector<std::vector<Eigen::Vector2d>>& rims) {
  // Minimise sum |(I - d d^T)(X - o)|^2 over the rays (o, d): sum (I - d d^T) X = sum (I - d d^T)
  // o.
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  int rays = 0;
  for (size_t k = 0; k < cameras.size(); ++k) {
    if (rims[k].size() < 8) continue;
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& p : rims[k]) mean += p;
    mean /= double(rims[k].size());
    const Rigid3d frame_from_cam = cameras[k].cam_from_frame.Inverse();
    const Eigen::Vector3d d =
        (frame_from_cam.rotation * cameras[k].intrinsics.Unproject(mean)).normalized();
    const Eigen::Vector3d o = frame_from_cam.translation;
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - d * d.transpose();
    A += P;
    b += P * o;
    ++rays;
  }
  if (rays < 2)
    throw RuntimeError(fmt::format(
        "mirror sphere: its outline was found in {} camera(s) (need 2): the sphere is not "
        "visible against the backdrop",
        rays));
  const Eigen::Vector3d x = A.colPivHouseholderQr().solve(b);
  if (!x.allFinite())
    throw RuntimeError("mirror sphere: the rays through its outlines are parallel");
  return x;
}

std::vector<Eigen::Vector2d> SphereRim(const Image& median) {
  const int w = median.width, h = median.height;
  const auto g = Gray(median);
  const float bg = Quantile(g, 0.5);
  const float peak = Quantile(g, 0.9995);
  if (!(peak > bg)) return {};
  const float t0 = (bg + peak) / 2;
  std::vector<float> inside;
  int x_lo = w, x_hi = -1, y_lo = h, y_hi = -1;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (g[size_t(y) * w + x] > t0) {
        inside.push_back(g[size_t(y) * w + x]);
        x_lo = std::min(x_lo, x), x_hi = std::max(x_hi, x);
        y_lo = std::min(y_lo, y), y_hi = std::max(y_hi, y);
      }
  if (inside.size() < 20) return {};
  const float level = (bg + Quantile(inside, 0.5)) / 2;
  x_lo = std::max(0, x_lo - 3), x_hi = std::min(w - 1, x_hi + 3);
  y_lo = std::max(0, y_lo - 3), y_hi = std::min(h - 1, y_hi + 3);
  std::vector<Eigen::Vector2d> rim;
  auto at = [&](int x, int y) { return g[size_t(y) * w + x]; };
  for (int y = y_lo; y <= y_hi; ++y)
    for (int x = x_lo; x < x_hi; ++x) {
      const float a = at(x, y), b = at(x + 1, y);
      if ((a - level) * (b - level) < 0) rim.emplace_back(x + (level - a) / (b - a), y);
    }
  for (int x = x_lo; x <= x_hi; ++x)
    for (int y = y_lo; y < y_hi; ++y) {
      const float a = at(x, y), b = at(x, y + 1);
      if ((a - level) * (b - level) < 0) rim.emplace_back(x, y + (level - a) / (b - a));
    }
  return rim;
}

Eigen::Vector3d RefineSphereCentre(const std::vector<SphereCamera>& cameras,
                                   const std::vector<std::vector<Eigen::Vector2d>>& rims,
                                   double radius, const Eigen::Vector3d& start, double* rms_px) {
  Eigen::Vector3d c = start;
  ceres::Problem problem;
  int n = 0;
  for (size_t k = 0; k < cameras.size(); ++k)
    for (const auto& px : rims[k]) {
      const Eigen::Vector3d ray = cameras[k].intrinsics.Unproject(px).normalized();
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<RimResidual, 1, 3>(
              new RimResidual(ray, cameras[k].cam_from_frame, radius, cameras[k].intrinsics.fx())),
          new ceres::HuberLoss(1.0), c.data());
      ++n;
    }
  if (n < 20)
    throw RuntimeError(fmt::format(
        "mirror sphere: its rim was found at {} points in all cameras (need 20): the sphere is "
        "not visible against the backdrop",
        n));
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 100;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable() || !c.allFinite())
    throw RuntimeError("mirror sphere: the centre from its silhouette did not converge");
  *rms_px = std::sqrt(2 * summary.final_cost / n);
  if ((c - start).norm() > 4 * radius)
    throw RuntimeError(fmt::format(
        "mirror sphere: its silhouette puts the centre {:.1f} mm from the rig file's, more than "
        "four radii (wrong mirror_sphere.center_m or radius_m)",
        1e3 * (c - start).norm()));
  return c;
}

Highlight FindHighlight(const Image& image, const Image& median, const Eigen::Vector2d& centre_px,
                        double radius_px, double min_snr) {
  Highlight hl;
  const int w = image.width, h = image.height;
  const auto a = Gray(image), b = Gray(median);
  std::vector<float> diff(a.size());
  for (size_t i = 0; i < a.size(); ++i) diff[i] = a[i] - b[i];
  const double reach = radius_px + 2;
  std::vector<float> region;
  int best = -1;
  for (int y = std::max(0, int(centre_px.y() - reach));
       y <= std::min(h - 1, int(centre_px.y() + reach)); ++y)
    for (int x = std::max(0, int(centre_px.x() - reach));
         x <= std::min(w - 1, int(centre_px.x() + reach)); ++x) {
      if ((Eigen::Vector2d(x, y) - centre_px).norm() > reach) continue;
      const int i = y * w + x;
      region.push_back(std::abs(diff[i]));
      if (best < 0 || diff[i] > diff[best]) best = i;
    }
  if (best < 0) {
    hl.reason = "the sphere is outside the image";
    return hl;
  }
  const double sigma = std::max(1e-9, 1.4826 * double(Quantile(region, 0.5)));
  const double snr = diff[best] / sigma;
  if (!(snr >= min_snr)) {
    hl.reason = fmt::format("no highlight on the sphere (peak {:.1f} x the noise, need {:.1f})",
                            snr, min_snr);
    return hl;
  }
  const int bx = best % w, by = best / w;
  double sw = 0, sx = 0, sy = 0;
  for (int y = std::max(0, by - 3); y <= std::min(h - 1, by + 3); ++y)
    for (int x = std::max(0, bx - 3); x <= std::min(w - 1, bx + 3); ++x) {
      const double v = std::max(0.0, double(diff[y * w + x]) - 3 * sigma);
      sw += v, sx += v * x, sy += v * y;
    }
  hl.px = sw > 0 ? Eigen::Vector2d(sx / sw, sy / sw) : Eigen::Vector2d(bx, by);
  // The centroid of a spot narrower than a pixel is pulled towards the pixel's centre; a fit of
  // the pixel-integrated Gaussian is not.
  {
    double p[5] = {hl.px.x(), hl.px.y(), std::log(0.7), std::max(1e-9, sw), 0};
    ceres::Problem problem;
    int used = 0;
    for (int y = std::max(0, by - 3); y <= std::min(h - 1, by + 3); ++y)
      for (int x = std::max(0, bx - 3); x <= std::min(w - 1, bx + 3); ++x, ++used)
        problem.AddResidualBlock(new ceres::AutoDiffCostFunction<SpotResidual, 1, 5>(
                                     new SpotResidual(x, y, diff[y * w + x] / sigma)),
                                 nullptr, p);
    p[3] /= sigma;
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    so.max_num_iterations = 50;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    const Eigen::Vector2d fitted(p[0], p[1]);
    if (summary.IsSolutionUsable() && fitted.allFinite() && (fitted - hl.px).norm() < 1.5 &&
        used >= 9)
      hl.px = fitted;
  }
  const double r = (hl.px - centre_px).norm() / radius_px;
  if (r > 0.92) {
    hl.reason = fmt::format("highlight at the sphere's rim ({:.2f} radii out): too oblique", r);
    return hl;
  }
  hl.ok = true;
  return hl;
}

bool ReflectedRay(const SphereCamera& camera, const Eigen::Vector2d& px,
                  const Eigen::Vector3d& centre, double radius, LampRay* ray) {
  const Rigid3d frame_from_cam = camera.cam_from_frame.Inverse();
  const Eigen::Vector3d o = frame_from_cam.translation;
  const Eigen::Vector3d d = frame_from_cam.rotation * camera.intrinsics.Unproject(px).normalized();
  const double b = d.dot(o - centre), c = (o - centre).squaredNorm() - radius * radius;
  const double disc = b * b - c;
  if (!(disc > 0)) return false;
  const Eigen::Vector3d p = o + (-b - std::sqrt(disc)) * d;
  const Eigen::Vector3d n = (p - centre) / radius;
  ray->origin = p;
  ray->dir = (d - 2 * d.dot(n) * n).normalized();
  ray->weight = std::max(0.05, -d.dot(n));
  return true;
}

namespace {

// The arm model's parameters: axis a (unit), axis point (z = 0), per-position angle, per-lamp q
// (near: position at angle 0) or u (distant: direction at angle 0).
struct ArmParams {
  double axis[3] = {0, 0, 1}, point[3] = {0, 0, 0};
  std::vector<double> phi;
  std::vector<Eigen::Vector3d> q;
};

// One ray's residual on its lamp; phi is the angle block it turns by. Residuals are in units of
// the ray's expected noise, so that the stepper's prior weighs right.
void AddRayResidual(const LampRay& r, bool near, double ray_sigma, ArmParams* p, double* phi,
                    double* q, ceres::Problem* problem) {
  const double w = r.weight / ray_sigma;
  if (near)
    problem->AddResidualBlock(
        new ceres::AutoDiffCostFunction<NearRay, 3, 3, 3, 1, 3>(new NearRay(r, w)),
        new ceres::HuberLoss(3.0), p->axis, p->point, phi, q);
  else
    problem->AddResidualBlock(
        new ceres::AutoDiffCostFunction<DistantRay, 3, 3, 1, 3>(new DistantRay(r, w)),
        new ceres::HuberLoss(3.0), p->axis, phi, q);
}

// A near lamp's distance rests on the nominal one (a sphere cannot tell it); a distant lamp is a
// unit direction.
void ConstrainLamp(bool near, const Eigen::Vector3d& nominal, double* q, ceres::Problem* problem) {
  if (near)
    problem->AddResidualBlock(
        new ceres::AutoDiffCostFunction<DistancePrior, 1, 3>(
            new DistancePrior(nominal.norm(), kDistancePriorRel * nominal.norm())),
        nullptr, q);
  else
    problem->SetManifold(q, new ceres::SphereManifold<3>);
}

// Every ray on the arm model; with_arm false holds the axis and the angles at their readings.
bool SolveArmModel(const std::vector<LampRay>& rays, const ArmModelInput& arm, const LampOptions& o,
                   bool near, bool with_arm, ArmParams* p, ceres::Problem* problem) {
  const int L = arm.lamps, A = int(arm.arm_deg.size());
  for (const auto& r : rays) {
    const int k = r.direction / L, j = r.direction % L;
    AddRayResidual(r, near, o.ray_sigma_deg * kDeg, p, &p->phi[k], p->q[j].data(), problem);
  }
  for (int j = 0; j < L; ++j)
    if (problem->HasParameterBlock(p->q[j].data()))
      ConstrainLamp(near, arm.nominal_lamp[j], p->q[j].data(), problem);
  problem->SetManifold(p->axis, new ceres::SphereManifold<3>);
  if (near) {
    problem->SetManifold(p->point, new ceres::SubsetManifold(3, {2}));
    problem->AddResidualBlock(
        new ceres::AutoDiffCostFunction<AxisPointPrior, 2, 3>(new AxisPointPrior), nullptr,
        p->point);
  }
  for (int k = 0; k < A; ++k) {
    if (!problem->HasParameterBlock(&p->phi[k])) continue;
    if (k == 0 || !with_arm) {
      problem->SetParameterBlockConstant(&p->phi[k]);
    } else {
      problem->AddResidualBlock(
          new ceres::AutoDiffCostFunction<ScalarPrior, 1, 1>(
              new ScalarPrior((arm.arm_deg[k] - arm.arm_deg[0]) * kDeg, o.arm_prior_deg * kDeg)),
          nullptr, &p->phi[k]);
    }
  }
  if (!with_arm) {
    problem->SetParameterBlockConstant(p->axis);
    if (near) problem->SetParameterBlockConstant(p->point);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = 200;
  so.function_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  ceres::Solver::Summary summary;
  ceres::Solve(so, problem, &summary);
  return summary.IsSolutionUsable();
}

// The arm axis's standard deviation in degrees from the solved problem's covariance (in the
// sphere manifold's tangent space), the ray residuals scaled by their variance.
double AxisSigmaDeg(double* axis, ceres::Problem* problem) {
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  co.null_space_rank = -1;
  ceres::Covariance cov(co);
  std::vector<std::pair<const double*, const double*>> blocks = {{axis, axis}};
  double C[4] = {1e9, 0, 0, 1e9};
  if (cov.Compute(blocks, problem)) cov.GetCovarianceBlockInTangentSpace(axis, axis, C);
  double cost = 0;
  problem->Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
  const double dof = std::max(1, problem->NumResiduals() - problem->NumParameters());
  const double s2 = std::max(1e-12, 2 * cost / dof);
  return ReproducibleSigma(std::sqrt(std::max(0.0, (C[0] + C[3]) * s2)) / kDeg);
}

// Lamp direction d (arm position · lamps + lamp) from the solved arm model.
Eigen::Vector3d ModelLamp(const ArmParams& p, int lamps, int d, bool near) {
  const int k = d / lamps, j = d % lamps;
  double rel[3], rot[3];
  for (int i = 0; i < 3; ++i) rel[i] = p.q[j][i] - (near ? p.point[i] : 0.0);
  Rotate(p.axis, p.phi[k], rel, rot);
  Eigen::Vector3d l(rot[0], rot[1], rot[2]);
  if (near) l += Eigen::Vector3d(p.point[0], p.point[1], p.point[2]);
  return l;
}

// Without the arm model: each direction from its own rays, the axis held at z and the angle at
// its reading. Leaves p's axis, point and angles at those readings.
std::vector<Eigen::Vector3d> FuseDirections(const std::vector<LampRay>& rays,
                                            const ArmModelInput& arm, const LampOptions& o,
                                            bool near, const LampFit& fit, ArmParams* p) {
  const int L = arm.lamps, D = L * int(arm.arm_deg.size());
  std::vector<Eigen::Vector3d> lamp(D, Eigen::Vector3d::Zero());
  p->axis[0] = p->axis[1] = 0, p->axis[2] = 1, p->point[0] = p->point[1] = p->point[2] = 0;
  Eigen::Vector3d q;
  for (int d = 0; d < D; ++d) {
    const int k = d / L, j = d % L;
    if (fit.rays_per_direction[d] == 0)
      throw RuntimeError(fmt::format(
          "lamp calibration is degenerate: lamp {} at arm position {} has no highlight in any "
          "camera and no arm model stands in for it ({})",
          j, k, fit.arm_note));
    p->phi[k] = (arm.arm_deg[k] - arm.arm_deg[0]) * kDeg;
    // Solve this direction alone: its position in the frame, at angle 0.
    Eigen::Vector3d start = arm.nominal_lamp[d];
    if (!near) start.normalize();
    double zero = 0;
    q = start;
    ceres::Problem problem;
    for (const auto& r : rays)
      if (r.direction == d)
        AddRayResidual(r, near, o.ray_sigma_deg * kDeg, p, &zero, q.data(), &problem);
    ConstrainLamp(near, start, q.data(), &problem);
    problem.SetParameterBlockConstant(p->axis);
    problem.SetParameterBlockConstant(&zero);
    if (near) problem.SetParameterBlockConstant(p->point);
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    lamp[d] = q;
  }
  return lamp;
}

}  // namespace

LampFit FitLamps(const std::vector<LampRay>& rays, const ArmModelInput& arm, const LampOptions& o) {
  const int L = arm.lamps, A = int(arm.arm_deg.size()), D = L * A;
  if (L < 1 || A < 1 || int(arm.nominal_lamp.size()) != D)
    throw InputError("<lamps>", "arm model", "lamps, arm positions and nominal lamps to agree");
  const bool near = o.lamp_model == LampModel::kNear;
  LampFit fit;
  fit.lamp_model = o.lamp_model;
  fit.rays_per_direction.assign(D, 0);
  for (const auto& r : rays) {
    if (r.direction < 0 || r.direction >= D)
      throw InputError("<lamps>", "ray direction", fmt::format("0..{}", D - 1));
    ++fit.rays_per_direction[r.direction];
  }
  ArmParams p;
  p.phi.resize(A);
  for (int k = 0; k < A; ++k) p.phi[k] = (arm.arm_deg[k] - arm.arm_deg[0]) * kDeg;
  p.q.resize(L);
  for (int j = 0; j < L; ++j) {
    p.q[j] = arm.nominal_lamp[j];
    if (!near) p.q[j].normalize();
  }

  bool used = false;
  if (A >= 2) {
    ceres::Problem problem;
    if (SolveArmModel(rays, arm, o, near, true, &p, &problem)) {
      fit.axis_sigma_deg = AxisSigmaDeg(p.axis, &problem);
      used = std::isfinite(fit.axis_sigma_deg) && fit.axis_sigma_deg < o.max_axis_sigma_deg;
      if (!used)
        fit.arm_note = fmt::format(
            "arm axis undetermined (sigma {:.3g} deg): the lamps lie on or near the arm axis, so "
            "each direction is fused over its cameras without the arm model",
            fit.axis_sigma_deg);
    } else {
      fit.arm_note = "the arm model did not converge; each direction is fused over its cameras";
    }
  } else {
    fit.arm_note = "one arm position: no arm model";
  }

  if (used) {
    fit.arm_model_used = true;
    fit.lamp.assign(D, Eigen::Vector3d::Zero());
    for (int d = 0; d < D; ++d) fit.lamp[d] = ModelLamp(p, L, d, near);
  } else {
    fit.lamp = FuseDirections(rays, arm, o, near, fit, &p);
  }

  // Residual angles between the rays and their lamps.
  double sum = 0;
  int n = 0;
  for (const auto& r : rays) {
    const Eigen::Vector3d m =
        near ? (fit.lamp[r.direction] - r.origin).normalized() : fit.lamp[r.direction].normalized();
    const double a = std::atan2(m.cross(r.dir).norm(), m.dot(r.dir));
    sum += a * a;
    ++n;
  }
  fit.rms_deg = n ? std::sqrt(sum / n) / kDeg : 0;
  fit.spread_deg = fit.rms_deg;
  fit.axis = Eigen::Vector3d(p.axis[0], p.axis[1], p.axis[2]);
  fit.axis_point = Eigen::Vector3d(p.point[0], p.point[1], p.point[2]);
  for (int k = 0; k < A; ++k) fit.arm_deg.push_back(arm.arm_deg[0] + p.phi[k] / kDeg);
  for (const auto& l : fit.lamp)
    if (!l.allFinite()) throw RuntimeError("lamp calibration produced a non-finite lamp");
  return fit;
}

SphereCalibration CalibrateLamps(const std::vector<SphereCamera>& cameras,
                                 const std::vector<SphereImages>& images,
                                 const std::vector<std::vector<std::string>>& names, double radius,
                                 const Eigen::Vector3d& nominal_centre, const ArmModelInput& arm,
                                 const LampOptions& o) {
  SphereCalibration out;
  const int C = int(cameras.size());
  std::vector<Image> medians(C);
  std::vector<std::vector<Eigen::Vector2d>> rims(C);
  for (int c = 0; c < C; ++c) {
    medians[c] = MedianOverLamps(images[c]);
    if (medians[c].width > 0) rims[c] = SphereRim(medians[c]);
  }
  out.centre = nominal_centre;
  if (o.refine_sphere)
    out.centre = RefineSphereCentre(cameras, rims, radius, nominal_centre, &out.rim_rms_px);
  std::vector<LampRay> rays;
  out.highlights.assign(C, {});
  for (int c = 0; c < C; ++c) {
    const auto& cam = cameras[c];
    const Eigen::Vector3d cc = cam.cam_from_frame * out.centre;
    Eigen::Vector2d centre_px;
    const bool seen = cam.intrinsics.Project(cc, &centre_px);
    const double radius_px = cam.intrinsics.fx() * radius / cc.norm();
    for (size_t d = 0; d < images[c].by_direction.size(); ++d) {
      const Image& im = images[c].by_direction[d];
      Highlight hl;
      if (im.width == 0) {
        hl.reason = "image missing";
      } else if (!seen || medians[c].width != im.width || medians[c].height != im.height) {
        hl.reason = "the sphere is not in front of the camera or the images differ in size";
      } else {
        hl = FindHighlight(im, medians[c], centre_px, radius_px, o.min_highlight_snr);
      }
      LampRay ray;
      if (hl.ok && ReflectedRay(cam, hl.px, out.centre, radius, &ray)) {
        ray.camera = c;
        ray.direction = int(d);
        rays.push_back(ray);
      } else if (hl.ok) {
        hl.ok = false;
        hl.reason = "the highlight's ray misses the sphere";
      }
      if (!hl.ok) out.rejected.emplace_back(names[c][d], hl.reason);
      out.highlights[c].push_back(hl);
    }
  }
  out.fit = FitLamps(rays, arm, o);
  return out;
}

}  // namespace srf::calibrate
