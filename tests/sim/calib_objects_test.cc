#include "sim/calib_objects.h"

#include <cmath>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include "core/error.h"
#include "sim/sim_world.h"

namespace srf::sim {
namespace {

std::unique_ptr<SimWorld> SmallWorld(const std::string& extra_sim = {}, double psf_px = 0.5) {
  YAML::Node root = YAML::LoadFile(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  root["sim"]["samples_per_pixel"] = 1;
  if (!extra_sim.empty()) root["sim"]["target_pose"] = YAML::Load(extra_sim);
  root["sim"]["psf_px"] = psf_px;
  return SimWorld::FromRig(ParseRig(YAML::Load(YAML::Dump(root)), "small.yaml"));
}

TEST(CalibObjects, SpecularNormalBisectsViewerAndLight) {
  const Eigen::Vector3d c(0.01, -0.02, 0.03), viewer(1, 0.2, 0.4), light(-0.3, 1.2, 0.9);
  Eigen::Vector3d n;
  ASSERT_TRUE(SpecularNormal(c, 0.025, viewer, light, &n));
  const Eigen::Vector3d p = c + 0.025 * n;
  const Eigen::Vector3d h = ((viewer - p).normalized() + (light - p).normalized()).normalized();
  EXPECT_LT((h - n).norm(), 1e-12);
  EXPECT_FALSE(SpecularNormal(c, 0.025, viewer, c - 2 * (viewer - c), &n));  // light behind
}

// The highlight's centroid is the projection of the specular point, to a small fraction of a
// pixel; the sphere's disc has the true radius. (A wide point spread here: the centroid of a
// spot narrower than a pixel is pulled towards the pixel's centre, which the calibration's
// detector avoids by fitting the pixel-integrated Gaussian instead.)
TEST(CalibObjects, MirrorSphereHighlightSitsAtTheSpecularPoint) {
  auto world = SmallWorld({}, 1.5);
  const Rig& rig = world->true_rig();
  const int camera = 2;
  WorldSnapshot s = world->ViewSnapshot(camera, 0, 5);  // arm position 1, lamp 1
  s.content = hw::TableContent::kMirrorSphere;
  const Image img = world->Render(camera, s);
  const Rigid3d cam_from_acq = world->CamFromAcq(camera, s.table_deg);
  const Eigen::Vector3d centre = rig.mirror_sphere->center_m;
  const double radius = rig.mirror_sphere->radius_m;
  Eigen::Vector3d n;
  ASSERT_TRUE(SpecularNormal(centre, radius, cam_from_acq.Inverse().translation,
                             world->LampInAcq(1, s.arm_deg, s.table_deg), &n));
  Eigen::Vector2d uv;
  ASSERT_TRUE(rig.cameras[camera].intrinsics.Project(cam_from_acq * (centre + radius * n), &uv));
  double sw = 0, sx = 0, sy = 0, peak = 0;
  const double room = 0.9 * world->config().room_radiance;
  for (int y = int(uv.y()) - 6; y <= int(uv.y()) + 6; ++y)
    for (int x = int(uv.x()) - 6; x <= int(uv.x()) + 6; ++x)
      peak = std::max(peak, img.at(x, y, 0) - room);
  // Above a small fraction of the peak only: the rim and the backdrop stay out of the centroid.
  for (int y = int(uv.y()) - 6; y <= int(uv.y()) + 6; ++y)
    for (int x = int(uv.x()) - 6; x <= int(uv.x()) + 6; ++x) {
      const double v = std::max(0.0, img.at(x, y, 0) - room - 0.001 * peak);
      sw += v, sx += v * x, sy += v * y;
    }
  EXPECT_GT(peak, 50 * room);

  EXPECT_LT((Eigen::Vector2d(sx / sw, sy / sw) - uv).norm(), 0.03);
  // Rim: the pixel at the projected centre is the mirror's room, far outside the backdrop.
  Eigen::Vector2d c_px;
  ASSERT_TRUE(rig.cameras[camera].intrinsics.Project(cam_from_acq * centre, &c_px));
  const double r_px = rig.cameras[camera].intrinsics.fx() * radius / (cam_from_acq * centre).norm();
  EXPECT_NEAR(img.at(int(c_px.x() - 0.6 * r_px), int(c_px.y()), 1), room, 0.01 * room);
  EXPECT_NEAR(img.at(int(c_px.x() - 1.5 * r_px), int(c_px.y()), 1),
              world->scene().backdrop_radiance[1], 1e-6);
}

// Inner corner (i, j) is where four squares meet: across it the dark and light squares swap,
// and the square beyond corner 0 is dark.
TEST(CalibObjects, TargetShowsItsSquaresWhereTheyProject) {
  auto world = SmallWorld();
  const Rig& rig = world->true_rig();
  const TargetConfig& t = *rig.target;
  const Rigid3d acq_from_target = TargetPoseInAcq(t, world->config().target_pose);
  const int camera = 1;
  WorldSnapshot s = world->ViewSnapshot(camera, 0, -1);
  s.content = hw::TableContent::kTarget;
  s.lamps_on.assign(rig.lamps.size(), true);
  const Image img = world->Render(camera, s);
  const Rigid3d cam_from_target = world->CamFromAcq(camera, s.table_deg) * acq_from_target;
  auto value = [&](double i, double j) {
    Eigen::Vector2d uv;
    EXPECT_TRUE(rig.cameras[camera].intrinsics.Project(
        cam_from_target * Eigen::Vector3d(i * t.square_m, j * t.square_m, 0), &uv));
    return img.at(int(std::lround(uv.x())), int(std::lround(uv.y())), 1);
  };
  int checked = 0;
  for (int j = -1; j < t.rows; ++j)
    for (int i = -1; i < t.cols; ++i) {
      const float v = value(i + 0.5, j + 0.5), right = value(i + 1.5, j + 0.5);
      if (i + 1 < t.cols) {
        if ((i + j) % 2 == 0)
          EXPECT_LT(v * 5, right) << i << "," << j;
        else
          EXPECT_GT(v, 5 * right) << i << "," << j;
        ++checked;
      }
    }
  EXPECT_EQ(checked, (t.cols) * (t.rows + 1));
  EXPECT_LT(value(-0.5, -0.5) * 5, value(t.cols - 0.5, t.rows - 0.5));
  // Outside the board: the backdrop.
  EXPECT_NEAR(value(-4, -4), world->scene().backdrop_radiance[1], 1e-6);
}

TEST(CalibObjects, TargetPoseFromTheRigFileAndItsChecks) {
  auto world = SmallWorld("{tilt_deg: 90, yaw_deg: 0, center_m: [0, 0, 0.001]}");
  const Rigid3d p = TargetPoseInAcq(*world->true_rig().target, world->config().target_pose);
  // Lying face up: the board frame's z points down into the table.
  EXPECT_NEAR((p.rotation * Eigen::Vector3d::UnitZ() + Eigen::Vector3d::UnitZ()).norm(), 0, 1e-12);
  EXPECT_NEAR(p.translation.z(), 0.001, 1e-12);
  EXPECT_THROW(SmallWorld("{tilt_deg: 120}"), InputError);
  EXPECT_THROW(SmallWorld("{tilted: 10}"), InputError);
  TargetConfig charuco = *world->true_rig().target;
  charuco.type = TargetType::kCharuco;
  EXPECT_THROW(TargetPoseInAcq(charuco, world->config().target_pose), InputError);
}

}  // namespace
}  // namespace srf::sim
