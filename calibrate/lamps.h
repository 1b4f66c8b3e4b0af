#pragma once
// Lamp positions and directions from a mirror sphere.
//
// The sphere (known radius R, nominal centre) stands on the table at step 0 and is captured once
// per arm position and lamp by every camera, whose poses the rig adjustment has found.
//
// 1. Silhouette. Per camera, the per-pixel median over the lamp images removes the highlights;
//    the rim is where that image crosses the level halfway between the backdrop and the sphere
//    (sub-pixel, by linear interpolation along rows and columns). The centre C is refined by
//    Ceres so that every rim ray r (unit, camera frame) is tangent to the sphere:
//      residual = f * (angle(r, C_cam) - asin(R / |C_cam|)),  f the camera's focal length.
// 2. Highlights. In each lamp image minus the median image, the brightest pixel inside the
//    sphere's disc, refined to the centroid of a small window; rejected with a reason when it is
//    not clearly above the noise or lies outside the disc.
// 3. Reflection. The ray through the highlight meets the sphere at P with normal n; the lamp lies
//    along r = d - 2 (d . n) n from P (d the ray's direction).
// 4. Fusion and the arm model. Lamp j at arm position k, as the arm turns by phi_k about an axis
//    (unit a through point o): near mode p_jk = o + Rot(a, phi_k) (q_j - o), with q_j the lamp's
//    position at phi_0; distant mode d_jk = Rot(a, phi_k) u_j. Ceres minimises, over every
//    camera's reflected ray, |normalize(p_jk - P) - r|^2 (near) or |d_jk - r|^2 (distant), in
//    units of the ray's expected noise (ray_sigma_deg, less near the rim: LampRay::weight), plus
//    the arm stepper's prior (phi_k - reading_k) / sigma. Gauge: phi_0 = its reading and the
//    axis point's height o_z = 0. A lamp direction seen by too few cameras is taken from the model.
//    When the covariance leaves the axis undetermined (lamps on or near the axis, one arm
//    position), the model is not used and each direction is fused over cameras alone, and the
//    result says so.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/calibrated_rig.h"
#include "core/camera.h"
#include "core/geometry.h"
#include "core/image.h"

namespace srf::calibrate {

struct LampOptions {
  LampModel lamp_model = LampModel::kNear;
  double arm_prior_deg = 0.5;     // sigma of the arm stepper's reading
  double ray_sigma_deg = 0.3;     // expected noise of one reflected ray (its residuals' unit)
  double min_highlight_snr = 8;   // a highlight's peak over the noise of the image
  double max_axis_sigma_deg = 2;  // above this the arm axis counts as undetermined
  bool refine_sphere = true;      // refine the sphere's centre from its silhouette
  template <typename V>
  void Visit(V&& v) {
    v("lamp_model", lamp_model, "what the mirror sphere calibrates");
    v("arm_prior_deg", arm_prior_deg, "sigma of the lamp arm stepper's angle reading");
    v("ray_sigma_deg", ray_sigma_deg, "expected angular noise of one reflected ray");
    v("min_highlight_snr", min_highlight_snr, "a highlight's least peak over the image noise");
    v("max_axis_sigma_deg", max_axis_sigma_deg, "largest arm axis sigma counted as determined");
    v("refine_sphere", refine_sphere, "refine the mirror sphere's centre from its silhouette");
  }
  std::string Check() const;
};

// One camera posed at the sphere's table step (frame: acq of step 0).
struct SphereCamera {
  CameraIntrinsics intrinsics;
  Rigid3d cam_from_frame;
};

// The sphere's images of one camera: one per lamp direction d = arm_position * L + lamp (an
// empty image where it is missing).
struct SphereImages {
  std::vector<Image> by_direction;
};

// The per-pixel median over one camera's sphere images, which removes the highlights (an empty
// image when the camera has none).
Image MedianOverLamps(const SphereImages& images);

// Sub-pixel rim points of the sphere in a highlight-free image (the median over lamps).
std::vector<Eigen::Vector2d> SphereRim(const Image& median);

// A start for RefineSphereCentre that needs no nominal centre: the point nearest, in least
// squares, to the rays through each camera's rim centroid (the centroid of a sphere's outline
// lies within a small fraction of its radius of the centre's projection). Throws when fewer
// than two cameras see the rim.
Eigen::Vector3d SphereCentreFromRimCentroids(const std::vector<SphereCamera>& cameras,
                                             const std::vector<std::vector<Eigen::Vector2d>>& rims);

// The sphere's centre from the rim points of every camera (rims[c] for cameras[c]).
Eigen::Vector3d RefineSphereCentre(const std::vector<SphereCamera>& cameras,
                                   const std::vector<std::vector<Eigen::Vector2d>>& rims,
                                   double radius, const Eigen::Vector3d& start, double* rms_px);

struct Highlight {
  bool ok = false;
  std::string reason;
  Eigen::Vector2d px = Eigen::Vector2d::Zero();
};
// The highlight in `image` minus `median`, inside the projected sphere (centre_px, radius_px).
Highlight FindHighlight(const Image& image, const Image& median, const Eigen::Vector2d& centre_px,
                        double radius_px, double min_snr);

// A reflected ray: the lamp lies along origin + t * direction, t > 0 (frame of the cameras).
struct LampRay {
  int camera = 0;
  int direction = 0;  // d = arm_position * L + lamp
  Eigen::Vector3d origin, dir;
  // Near the sphere's rim a pixel moves the normal more (by 1 / cos(incidence)), so such rays
  // count less: weight = cos(incidence).
  double weight = 1;
};
// The reflected ray of a highlight, false when its pixel ray misses the sphere.
bool ReflectedRay(const SphereCamera& camera, const Eigen::Vector2d& px,
                  const Eigen::Vector3d& centre, double radius, LampRay* ray);

struct ArmModelInput {
  int lamps = 0;                              // L
  std::vector<double> arm_deg;                // readings, per arm position (A)
  std::vector<Eigen::Vector3d> nominal_lamp;  // per direction: nominal position (frame)
};

struct LampFit {
  LampModel lamp_model = LampModel::kNear;
  // Per direction d: position (near) or unit direction (distant), in the frame.
  std::vector<Eigen::Vector3d> lamp;
  std::vector<int> rays_per_direction;
  bool arm_model_used = false;
  std::string arm_note;  // why the model was not used, when it was not
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ(), axis_point = Eigen::Vector3d::Zero();
  double axis_sigma_deg = 0;
  std::vector<double> arm_deg;  // fitted, per arm position
  double rms_deg = 0;           // angle between the model and the reflected rays
  // Spread of the rays about their fused lamp (RMS angle over directions), degrees.
  double spread_deg = 0;
};
// Fuses the rays into lamps (near or distant) and fits the arm model. RuntimeError when a
// direction has no ray and no model can stand in for it, or when the result is not finite.
LampFit FitLamps(const std::vector<LampRay>& rays, const ArmModelInput& arm,
                 const LampOptions& options);

struct SphereCalibration {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double rim_rms_px = 0;
  std::vector<std::vector<Highlight>> highlights;             // [camera][direction]
  std::vector<std::pair<std::string, std::string>> rejected;  // image, reason
  LampFit fit;
};
// The whole lamp calibration from the sphere images; names[c][d] labels images in `rejected`.
SphereCalibration CalibrateLamps(const std::vector<SphereCamera>& cameras,
                                 const std::vector<SphereImages>& images,
                                 const std::vector<std::vector<std::string>>& names, double radius,
                                 const Eigen::Vector3d& nominal_centre, const ArmModelInput& arm,
                                 const LampOptions& options);

}  // namespace srf::calibrate
