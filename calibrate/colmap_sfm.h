#pragma once
// `srf calibrate SCAN --method colmap`: COLMAP's structure from motion on the object images, a
// second calibration aligned to the table frame and a check of ours on natural features.
// COLMAP 3.8 is a program: every step runs through RunProcess (core/process.h),
// CPU only (`--SiftExtraction.use_gpu 0 --SiftMatching.use_gpu 0`).
//
// The reference rig is calib/rig.json (the target calibration, or the simulator's truth), or the
// nominal rig of rig.yaml when the scan has no calibrated rig or when its calib/rig.json was
// written by an earlier `--method colmap` run. Steps, in SCAN/calib/colmap_sfm/work/:
//   images/<cam>/sSSS.png  per view, the sum of its HDR images over every lamp direction, tone
//                          mapped to 8-bit gray (ToneMapForDetection): all lamps on, so no
//                          view's texture sits in a shadow
//   database.db            `feature_extractor` once per camera with that camera's intrinsics
//                          (OPENCV or FULL_OPENCV, half-pixel shift), then `exhaustive_matcher`
//   triangulated/          `point_triangulator` with the reference poses held fixed: the number
//                          of points and their reprojection error, a check of the reference's
//                          poses and intrinsics on natural features
//   sparse/N/              `mapper` (free structure from motion, intrinsics held at the
//                          reference's unless refine_intrinsics); the largest model is used
// The mapper's camera centres c_i are aligned to the reference's r_i by the similarity
// r ≈ s R c + t minimising Σ |r_i - (s R c_i + t)|² (Umeyama 1991, Eigen::umeyama), refitted
// three times on the views within 3x the median distance (misregistered views are outliers and
// are reported as such, not averaged in); an aligned
// pose is cam_from_acq = (R_c Rᵀ, s t_c - R_c Rᵀ t) for COLMAP's cam_from_world (R_c, t_c), whose
// projections are those of COLMAP's. Outputs:
//   calib/colmap_sfm/{cameras,images,points3D}.txt  the mapper's model in the acq frame
//   calib/colmap_report.json  (docs/FORMATS.md) registered views, COLMAP's reprojection error,
//                             centre agreement (RMS, max, mm), rotation agreement (deg), scale;
//                             the triangulation's points and reprojection error
//   calib/rig.json            only when the reference is the nominal rig, every view is
//                             registered and an inlier, and the median centre distance is
//                             below max_median_mm: COLMAP's aligned poses, the reference's
//                             intrinsics (COLMAP's when refined), table angles and lamps
// The stage is recorded in scan.json as "calibrate-colmap".

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "calibrate/colmap.h"
#include "core/calibrated_rig.h"
#include "core/force.h"
#include "core/fs.h"
#include "core/geometry.h"

namespace srf::calibrate {

struct ColmapSfmOptions {
  int max_features = 4096;         // SIFT features per image
  bool triangulate = true;         // point_triangulator with the reference poses
  bool mapper = true;              // free structure from motion, aligned to the reference
  bool refine_intrinsics = false;  // let the mapper refine focal length and distortion
  int min_matches = 15;            // the mapper's least matches for an image pair
  // calib/rig.json is written only when the aligned centres' median distance from the nominal
  // rig's is below this: a mapper model that went wrong as a whole (the doll's, 858 mm) has every
  // view near the median.
  double max_median_mm = 25;
  template <typename V>
  void Visit(V&& v) {
    v("colmap_max_features", max_features, "COLMAP: SIFT features per image");
    v("colmap_triangulate", triangulate,
      "COLMAP: triangulate features with the reference rig's poses (point_triangulator)");
    v("colmap_mapper", mapper,
      "COLMAP: structure from motion (mapper), aligned to the reference rig");
    v("colmap_refine_intrinsics", refine_intrinsics,
      "COLMAP: let the mapper refine focal length and distortion");
    v("colmap_min_matches", min_matches, "COLMAP: the mapper's least matches for an image pair");
    v("colmap_max_median_mm", max_median_mm,
      "COLMAP: largest median camera centre distance from the nominal rig for writing "
      "calib/rig.json");
  }
  std::string Check() const;
};

// A similarity dst = scale * rotation * src + translation.
struct Similarity3d {
  double scale = 1;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const {
    return scale * (rotation * p) + translation;
  }
};

// The least-squares similarity taking src[i] to dst[i] (Umeyama, with scale); needs three points
// not on one line (InputError otherwise, naming `what`).
Similarity3d AlignPoints(const std::vector<Eigen::Vector3d>& src,
                         const std::vector<Eigen::Vector3d>& dst, const std::string& what);
// A COLMAP model's poses and points moved into dst by dst_from_model (projections unchanged).
ColmapModel TransformModel(const ColmapModel& model, const Similarity3d& dst_from_model);

struct ColmapSfmResult {
  bool skipped = false;   // up to date: nothing was run
  std::string reference;  // "calib/rig.json" or "rig.yaml (nominal)"
  int views = 0;
  // point_triangulator with the reference poses.
  int triangulated_points = 0;
  int64_t triangulated_observations = 0;
  double triangulated_error_px = 0;       // COLMAP's, mean over observations
  double triangulated_own_error_px = 0;   // ours: reference intrinsics and poses, half-pixel shift
  double triangulated_pose_change_m = 0;  // largest centre move (the poses are held: ~0)
  // mapper.
  int models = 0;  // reconstructions the mapper made
  int registered = 0;
  int mapper_points = 0;
  double mapper_error_px = 0;    // COLMAP's, mean over observations
  Similarity3d acq_from_colmap;  // fitted on the inliers
  int inliers = 0;               // views within 3x the median centre distance (at least 1 mm)
  double centre_median_mm = 0;   // over every registered view
  double centre_rms_mm = 0, centre_max_mm = 0;         // over the inliers
  double rotation_mean_deg = 0, rotation_max_deg = 0;  // over the inliers
  bool rig_written = false;
  std::string rig_note;  // why calib/rig.json was or was not written
  nlohmann::json report;
  double seconds = 0;
};

// The mapper's poses agree with the reference rig when the median camera centre distance is at
// most max_median_mm and the mean rotation over the agreeing views at most this (the simulated
// scan measures about 0.4 deg; a model that went wrong as a whole is tens of degrees off).
inline constexpr double kColmapMaxRotationMeanDeg = 5;

// Why the mapper's aligned poses do not agree with the reference rig, with the figures, or ""
// when they agree or no mapper ran.
std::string ColmapDisagreement(const ColmapSfmOptions& options, const ColmapSfmResult& result);

// RuntimeError (after writing calib/colmap_report.json and recording the stage as failed) when
// ColmapDisagreement finds the result does not agree with the reference rig.
ColmapSfmResult ColmapCalibrateScan(const fs::path& scan_root, const ColmapSfmOptions& options,
                                    Force force = Force::kIfStale);

}  // namespace srf::calibrate
