#include "calibrate/lamps.h"

#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/options.h"
#include "core/rig.h"

namespace srf::calibrate {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct RayWorld {
  ArmModelInput arm;
  std::vector<Eigen::Vector3d> truth;  // per direction, true lamp position
  std::vector<LampRay> rays;
};

// The small rig's cameras and lamps; the true lamps and arm angles perturbed, the reflected rays
// of a sphere at the table centre computed exactly and then disturbed by `noise_deg`.
RayWorld MakeRays(double noise_deg, double elevation_override = -1, double distance = 0,
                  uint64_t seed = 3) {
  const Rig rig = LoadRig(fs::path(SRF_SOURCE_DIR) / "configs/rigs/sim-small.yaml");
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  RayWorld w;
  const int L = int(rig.lamps.size()), A = rig.NumArmPositions();
  w.arm.lamps = L;
  std::vector<LampConfig> lamps = rig.lamps, true_lamps = rig.lamps;
  for (int j = 0; j < L; ++j) {
    if (elevation_override >= 0) lamps[j].elevation_deg = elevation_override + 0.01 * j;
    if (distance > 0) lamps[j].distance_m = distance;
    true_lamps[j] = lamps[j];
    true_lamps[j].elevation_deg += 0.3 * g(rng);
    true_lamps[j].azimuth_deg += 0.3 * g(rng);
    true_lamps[j].distance_m *= 1 + 0.01 * g(rng);
  }
  for (int k = 0; k < A; ++k) {
    w.arm.arm_deg.push_back(rig.ArmDeg(k));
    const double true_arm = rig.ArmDeg(k) + (k ? 0.2 * g(rng) : 0.0);
    for (int j = 0; j < L; ++j) {
      w.arm.nominal_lamp.push_back(lamps[j].PositionInRig(rig.ArmDeg(k)));
      w.truth.push_back(true_lamps[j].PositionInRig(true_arm));
    }
  }
  const Eigen::Vector3d centre(0, 0, 0.025);
  const double radius = 0.025;
  for (int c = 0; c < int(rig.cameras.size()); ++c) {
    const Eigen::Vector3d eye = rig.cameras[c].cam_from_rig.Center();
    for (int d = 0; d < L * A; ++d) {
      // The specular point by the fixed-point iteration of the simulator's renderer.
      Eigen::Vector3d n = ((eye - centre).normalized() + (w.truth[d] - centre).normalized());
      if (n.norm() < 0.1) continue;
      n.normalize();
      for (int i = 0; i < 100; ++i) {
        const Eigen::Vector3d p = centre + radius * n;
        n = ((eye - p).normalized() + (w.truth[d] - p).normalized()).normalized();
      }
      const Eigen::Vector3d p = centre + radius * n;
      if (n.dot((eye - p).normalized()) < 0.2) continue;  // near the rim: rejected in images
      LampRay r;
      r.camera = c;
      r.direction = d;
      r.origin = p;
      const Eigen::Vector3d axis = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
      r.dir = Eigen::AngleAxisd(noise_deg * kDeg * g(rng), axis) * (w.truth[d] - p).normalized();
      w.rays.push_back(r);
    }
  }
  return w;
}

double MaxDirectionErrorDeg(const RayWorld& w, const LampFit& f) {
  double e = 0;
  for (size_t d = 0; d < w.truth.size(); ++d) {
    const Eigen::Vector3d a = w.truth[d].normalized(), b = f.lamp[d].normalized();
    e = std::max(e, std::atan2(a.cross(b).norm(), a.dot(b)) / kDeg);
  }
  return e;
}

TEST(Lamps, NearLampsFromNoisyRaysThroughTheArmModel) {
  const RayWorld w = MakeRays(0.3);
  LampOptions o;
  const LampFit f = FitLamps(w.rays, w.arm, o);
  ASSERT_TRUE(f.arm_model_used) << f.arm_note;
  const double err = MaxDirectionErrorDeg(w, f);
  RecordProperty("direction_error_deg", std::to_string(err));
  EXPECT_LT(err, 0.25);
  // A 0.3 degree rotation about a random axis moves the ray by 0.3 sqrt(2/3) degrees (RMS).
  EXPECT_NEAR(f.rms_deg, 0.3 * std::sqrt(2.0 / 3), 0.04);
  EXPECT_LT(f.axis_sigma_deg, 0.5);
  // Without the model (each direction alone) the error is larger: the model pools positions.
  LampOptions alone = o;
  alone.max_axis_sigma_deg = 1e-9;
  const LampFit g = FitLamps(w.rays, w.arm, alone);
  EXPECT_FALSE(g.arm_model_used);
  EXPECT_GT(MaxDirectionErrorDeg(w, g), err);
}

TEST(Lamps, DistantLampsAsDirections) {
  const RayWorld w = MakeRays(0.2, -1, 200);
  LampOptions o;
  o.lamp_model = LampModel::kDistant;
  const LampFit f = FitLamps(w.rays, w.arm, o);
  ASSERT_TRUE(f.arm_model_used) << f.arm_note;
  for (const auto& l : f.lamp) EXPECT_NEAR(l.norm(), 1, 1e-9);
  EXPECT_LT(MaxDirectionErrorDeg(w, f), 0.2);
}

// All lamps nearly collinear, on the arm's axis: turning the arm hardly moves them, so the arm
// angles rest on the stepper's prior. The fit must still give every direction (near and
// distant), finite and right, or say that the arm model was not determined and fuse each
// direction over its cameras.
TEST(Lamps, NearlyCollinearLampsOnTheArmAxisStillGiveTheirDirections) {
  const RayWorld w = MakeRays(0.3, 89.95);
  for (const LampModel model : {LampModel::kNear, LampModel::kDistant}) {
    LampOptions o;
    o.lamp_model = model;
    const LampFit f = FitLamps(w.rays, w.arm, o);
    if (!f.arm_model_used) {
      EXPECT_NE(f.arm_note.find("undetermined"), std::string::npos);
    }
    for (const auto& l : f.lamp) ASSERT_TRUE(l.allFinite());
    // Distant directions from the sphere differ from those from the origin by up to R / d.
    EXPECT_LT(MaxDirectionErrorDeg(w, f), model == LampModel::kNear ? 0.3 : 1.5) << NameOf(model);
  }
}

TEST(Lamps, TenTimesTheNoiseStaysFiniteAndNearTheTruth) {
  const RayWorld w = MakeRays(3.0);
  const LampFit f = FitLamps(w.rays, w.arm, LampOptions());
  for (const auto& l : f.lamp) ASSERT_TRUE(l.allFinite());
  EXPECT_LT(MaxDirectionErrorDeg(w, f), 2.5);
}

TEST(Lamps, AMissingDirectionWithoutAModelIsDegenerate) {
  RayWorld w = MakeRays(0.3);
  std::vector<LampRay> rays;
  for (const auto& r : w.rays)
    if (r.direction != 5) rays.push_back(r);
  // With the model the missing direction comes from the others.
  const LampFit f = FitLamps(rays, w.arm, LampOptions());
  ASSERT_TRUE(f.arm_model_used);
  EXPECT_EQ(f.rays_per_direction[5], 0);
  EXPECT_LT(MaxDirectionErrorDeg(w, f), 0.5);
  // One arm position only: no model, and the direction has nothing.
  ArmModelInput one = w.arm;
  one.arm_deg.resize(1);
  one.nominal_lamp.resize(one.lamps);
  std::vector<LampRay> first;
  for (const auto& r : w.rays)
    if (r.direction < one.lamps && r.direction != 1) first.push_back(r);
  try {
    FitLamps(first, one, LampOptions());
    FAIL() << "expected a degenerate-lamp error";
  } catch (const RuntimeError& e) {
    EXPECT_NE(std::string(e.what()).find("degenerate"), std::string::npos) << e.what();
  }
}

TEST(Lamps, OptionsAreChecked) {
  LampOptions o;
  EXPECT_EQ(o.Check(), "");
  EXPECT_THROW(ParseFlagValue("lamp_model", "far", &o.lamp_model), InputError);
}

}  // namespace
}  // namespace srf::calibrate
