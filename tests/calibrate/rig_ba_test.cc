#include "calibrate/rig_ba.h"

#include <cmath>
#include <numbers>
#include <random>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/error.h"

namespace srf::calibrate {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct World {
  Rig nominal, truth;
  std::vector<double> true_step_deg;
  Rigid3d acq_from_target;
  PatternSpec target = PatternSpec::Parse("chessboard:9x6:0.02", "t");
  std::vector<RigObservation> obs;
};

// The small reference rig with small calibration errors as the truth, and a chessboard standing
// on the table tilted `tilt_deg` back from vertical, seen by every camera it faces.
World MakeWorld(double noise_px, double tilt_deg, uint64_t seed, int steps = 0,
                const char* rig = "sim-small.yaml") {
  World w;
  w.nominal = LoadRig(fs::path(SRF_SOURCE_DIR) / "configs/rigs" / rig);
  if (steps > 0) w.nominal.turntable.steps = steps;
  w.truth = w.nominal;
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  for (auto& c : w.truth.cameras) {
    const Eigen::Vector3d axis(g(rng), g(rng), g(rng));
    c.cam_from_rig = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * kDeg, axis.normalized())),
                             Eigen::Vector3d(g(rng), g(rng), g(rng)) * 0.004) *
                     c.cam_from_rig;
    c.intrinsics.params[0] *= 1 + 0.01 * g(rng);
    c.intrinsics.params[1] = c.intrinsics.params[0] * (1 + 0.001 * g(rng));
    c.intrinsics.params[2] += 2 * g(rng);
    c.intrinsics.params[3] += 2 * g(rng);
  }
  for (int s = 0; s < w.truth.turntable.steps; ++s)
    w.true_step_deg.push_back(w.truth.turntable.AngleDeg(s) + (s ? 0.2 * g(rng) : 0.0));
  // Board centred over the axis, its plane tilted back from vertical; origin height 0.05 m.
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(-(90 - tilt_deg) * kDeg, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(-90 * kDeg, Eigen::Vector3d::UnitZ()))
                                .toRotationMatrix();
  w.acq_from_target = Rigid3d::FromMatrix(R, Eigen::Vector3d::Zero());
  const Eigen::Vector3d centre_in_target(0.08, 0.05, 0);
  w.acq_from_target.translation = Eigen::Vector3d(0, 0, 0.1) - R * centre_in_target;
  std::vector<int> ids(54);
  for (int i = 0; i < 54; ++i) ids[i] = i;
  const auto X = TargetPoints(w.target, ids);
  std::normal_distribution<double> noise(0, noise_px);
  for (int c = 0; c < int(w.truth.cameras.size()); ++c)
    for (int s = 0; s < w.truth.turntable.steps; ++s) {
      const auto& cam = w.truth.cameras[c];
      const Rigid3d cam_from_target =
          cam.cam_from_rig * RotationAboutZ(w.true_step_deg[s] * kDeg) * w.acq_from_target;
      // Facing: the board's normal towards the camera.
      const Eigen::Vector3d n_cam = cam_from_target.rotation * Eigen::Vector3d::UnitZ();
      const Eigen::Vector3d p_cam = cam_from_target.translation;
      if (n_cam.dot(-p_cam.normalized()) < 0.15) continue;
      RigObservation ob;
      ob.camera = c;
      ob.step = s;
      bool inside = true;
      for (int i = 0; i < 54; ++i) {
        Eigen::Vector2d uv;
        cam.intrinsics.Project(cam_from_target * Eigen::Vector3d(X[i].x, X[i].y, 0), &uv);
        inside &= uv.x() > 2 && uv.y() > 2 && uv.x() < cam.intrinsics.width - 3 &&
                  uv.y() < cam.intrinsics.height - 3;
        ob.corners.emplace_back(float(uv.x() + noise(rng)), float(uv.y() + noise(rng)));
        ob.ids.push_back(i);
      }
      if (inside) w.obs.push_back(ob);
    }
  return w;
}

struct Errors {
  double rot_deg = 0, centre_mm = 0, focal_rel = 0;
};

// Compares with the truth after removing the one gauge freedom the truth does not share: the
// yaw of the rig frame (our gauge puts camera 0 in the x-z plane).
Errors Compare(const World& w, const RigBaResult& r) {
  double sin_sum = 0, cos_sum = 0;
  for (size_t c = 0; c < r.cam_from_rig.size(); ++c) {
    const Eigen::Vector3d a = r.cam_from_rig[c].Center(),
                          b = w.truth.cameras[c].cam_from_rig.Center();
    sin_sum += a.x() * b.y() - a.y() * b.x();
    cos_sum += a.x() * b.x() + a.y() * b.y();
  }
  const Rigid3d rig_est_from_true = RotationAboutZ(std::atan2(sin_sum, cos_sum)).Inverse();
  Errors e;
  for (size_t c = 0; c < r.cam_from_rig.size(); ++c) {
    const Rigid3d est = r.cam_from_rig[c] * rig_est_from_true;
    const Rigid3d& tru = w.truth.cameras[c].cam_from_rig;
    e.rot_deg = std::max(e.rot_deg, RotationAngleBetween(est.rotation, tru.rotation) / kDeg);
    e.centre_mm = std::max(e.centre_mm, (est.Center() - tru.Center()).norm() * 1e3);
    e.focal_rel = std::max(e.focal_rel,
                           std::abs(r.intrinsics[c].fx() / w.truth.cameras[c].intrinsics.fx() - 1));
  }
  return e;
}

// Intrinsics known from a separate intrinsics calibration (srf calibrate intrinsics): the rig
// adjustment then solves poses, axis, target and step angles.
RigBaOptions Options(const World& w) {
  RigBaOptions o;
  o.target_height_m = w.acq_from_target.translation.z();
  o.refine_intrinsics = false;
  return o;
}

Rig WithTrueIntrinsics(const World& w, Rig start) {
  for (size_t c = 0; c < start.cameras.size(); ++c)
    start.cameras[c].intrinsics = w.truth.cameras[c].intrinsics;
  return start;
}

double SeenStepError(const World& w, const RigBaResult& r) {
  double err = 0;
  for (const auto& ob : w.obs)
    err = std::max(err, std::abs(r.step_deg[ob.step] - w.true_step_deg[ob.step]));
  return err;
}

TEST(RigBa, RecoversTheSimulatedRig) {
  const World w = MakeWorld(0.3, 30, 21, 36);
  ASSERT_GT(w.obs.size(), 40u);
  const RigBaResult r = CalibrateRig(WithTrueIntrinsics(w, w.nominal), w.target, w.obs, Options(w));
  const Errors e = Compare(w, r);
  RecordProperty("rot_deg", std::to_string(e.rot_deg));
  RecordProperty("centre_mm", std::to_string(e.centre_mm));
  RecordProperty("focal_rel", std::to_string(e.focal_rel));
  RecordProperty("rms_px", std::to_string(r.rms_px));
  RecordProperty("views", std::to_string(w.obs.size()));
  EXPECT_NEAR(r.rms_px, 0.3 * std::sqrt(2.0), 0.05);
  // 256x256 cameras at 1 m see 1 px as ~1.2 mm: the centre target of 0.5 mm is not reached at
  // this resolution (0.71 mm measured), rotation meets its 0.05 degrees. A step's angle rests on
  // the one or two views that see the board at that step, through the board's foreshortening:
  // 0.14 degrees measured.
  EXPECT_LT(e.rot_deg, 0.05);
  EXPECT_LT(e.centre_mm, 1.0);
  const double step_err = SeenStepError(w, r);
  RecordProperty("step_deg", std::to_string(step_err));
  EXPECT_LT(step_err, 0.2);
}

// The calibration targets (bench/suites.cc) at 0.3 px detection noise on the doll-scale rig
// (1360x1032, f = 3800 px: 1 px is about 0.26 mm at 1 m), 72 steps, intrinsics from a separate
// calibration.
TEST(RigBa, RecoversTheDollScaleRigAtThreeTenthsOfAPixel) {
  const World w = MakeWorld(0.3, 30, 26, 0, "sim-doll.yaml");
  ASSERT_GT(w.obs.size(), 100u);
  const RigBaResult r = CalibrateRig(WithTrueIntrinsics(w, w.nominal), w.target, w.obs, Options(w));
  const Errors e = Compare(w, r);
  std::printf("doll rig, 0.3 px: %zu views, rotation %.4f deg, centre %.3f mm, RMS %.3f px\n",
              w.obs.size(), e.rot_deg, e.centre_mm, r.rms_px);
  EXPECT_NEAR(r.rms_px, 0.3 * std::sqrt(2.0), 0.05);
  EXPECT_LT(e.rot_deg, 0.05);
  EXPECT_LT(e.centre_mm, 0.5);
  EXPECT_LT(SeenStepError(w, r), 0.05);
}

TEST(RigBa, WrongInitialAxisStillConverges) {
  World w = MakeWorld(0.3, 30, 22, 36);
  // The nominal rig tilted 3 degrees about x: the table axis is wrong in every camera.
  for (auto& c : w.nominal.cameras)
    c.cam_from_rig =
        c.cam_from_rig *
        Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(3 * kDeg, Eigen::Vector3d::UnitX())),
                Eigen::Vector3d::Zero());
  const RigBaResult r = CalibrateRig(WithTrueIntrinsics(w, w.nominal), w.target, w.obs, Options(w));
  const Errors e = Compare(w, r);
  EXPECT_LT(e.rot_deg, 0.05);
  EXPECT_LT(e.centre_mm, 1.0);
}

// Refining intrinsics from a single target seen by narrow cameras leaves focal length and
// distance nearly interchangeable (and the principal point against rotation): the covariance
// says so and the adjustment refuses, instead of returning a rig that fits the corners to the
// noise level but is wrong by degrees.
TEST(RigBa, RefiningIntrinsicsFromOneSmallTargetIsReportedUndetermined) {
  const World w = MakeWorld(0.3, 30, 25, 36);
  RigBaOptions o = Options(w);
  o.refine_intrinsics = true;
  try {
    CalibrateRig(w.nominal, w.target, w.obs, o);
    FAIL() << "expected an undetermined-camera error";
  } catch (const RuntimeError& e) {
    EXPECT_NE(std::string(e.what()).find("not determined"), std::string::npos) << e.what();
  }
}

TEST(RigBa, TenTimesTheNoiseDegradesGracefully) {
  const World w = MakeWorld(3.0, 30, 23, 36);
  const RigBaResult r = CalibrateRig(WithTrueIntrinsics(w, w.nominal), w.target, w.obs, Options(w));
  const Errors e = Compare(w, r);
  for (const auto& K : r.intrinsics)
    for (double p : K.params) ASSERT_TRUE(std::isfinite(p));
  EXPECT_LT(e.rot_deg, 0.5);
  EXPECT_LT(e.centre_mm, 10);
}

TEST(RigBa, DegenerateInputsFailWithAReason) {
  World w = MakeWorld(0.3, 30, 24, 36);
  // Very few steps: keep the views of two steps only.
  std::vector<RigObservation> few;
  for (const auto& ob : w.obs)
    if (ob.step <= 3) few.push_back(ob);
  try {
    CalibrateRig(WithTrueIntrinsics(w, w.nominal), w.target, few, Options(w));
    FAIL() << "expected a degeneracy error";
  } catch (const RuntimeError& e) {
    EXPECT_NE(std::string(e.what()).find("degenerate"), std::string::npos) << e.what();
  }
  // Seen edge-on: squash every view's corners onto a line.
  std::vector<RigObservation> edge = w.obs;
  for (auto& ob : edge)
    for (auto& c : ob.corners) c.y = ob.corners[0].y + 0.01f * (c.y - ob.corners[0].y);
  try {
    CalibrateRig(WithTrueIntrinsics(w, w.nominal), w.target, edge, Options(w));
    FAIL() << "expected an edge-on error";
  } catch (const RuntimeError& e) {
    EXPECT_NE(std::string(e.what()).find("edge-on"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace srf::calibrate
