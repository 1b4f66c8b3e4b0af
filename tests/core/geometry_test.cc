#include "core/geometry.h"

#include <cmath>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

namespace srf {
namespace {

Rigid3d RandomPose(std::mt19937& rng) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  return {q.normalized(), Eigen::Vector3d(n(rng), n(rng), n(rng))};
}

TEST(Rigid3d, ComposeMatchesMatrices) {
  std::mt19937 rng(1);
  for (int i = 0; i < 100; ++i) {
    const Rigid3d a = RandomPose(rng), b = RandomPose(rng);
    const Eigen::Vector3d p(0.3 * i, -1.0, 2.0);
    const Eigen::Matrix4d ma = (Eigen::Matrix4d() << a.Matrix3x4(), 0, 0, 0, 1).finished();
    const Eigen::Matrix4d mb = (Eigen::Matrix4d() << b.Matrix3x4(), 0, 0, 0, 1).finished();
    const Eigen::Vector4d expect = ma * mb * p.homogeneous();
    EXPECT_LT(((a * b) * p - expect.head<3>()).norm(), 1e-12);
    EXPECT_LT((a * (b * p) - (a * b) * p).norm(), 1e-12);
  }
}

TEST(Rigid3d, InverseUndoes) {
  std::mt19937 rng(2);
  for (int i = 0; i < 100; ++i) {
    const Rigid3d a = RandomPose(rng);
    const Eigen::Vector3d p(1.5, -0.25, 4.0);
    EXPECT_LT((a.Inverse() * (a * p) - p).norm(), 1e-12);
    const Rigid3d id = a * a.Inverse();
    EXPECT_LT(id.translation.norm(), 1e-12);
    EXPECT_LT(RotationAngleBetween(id.rotation, Eigen::Quaterniond::Identity()), 1e-7);
  }
}

TEST(Rigid3d, TemplatedTransformMatchesEigen) {
  std::mt19937 rng(3);
  const Rigid3d a = RandomPose(rng);
  const Eigen::Vector3d p(0.1, 0.2, 0.3);
  Eigen::Vector3d out;
  TransformPoint(a.rotation.coeffs().data(), a.translation.data(), p.data(), out.data());
  EXPECT_LT((out - a * p).norm(), 1e-14);
}

TEST(Rigid3d, LookAtSeesTargetOnAxis) {
  const Eigen::Vector3d eye(1, 0.5, 0.7), target(0, 0, 0.1);
  const Rigid3d cam_from_world = Rigid3d::LookAt(eye, target, Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d t = cam_from_world * target;
  EXPECT_NEAR(t.x(), 0, 1e-12);
  EXPECT_NEAR(t.y(), 0, 1e-12);
  EXPECT_NEAR(t.z(), (target - eye).norm(), 1e-12);
  EXPECT_LT((cam_from_world.Center() - eye).norm(), 1e-12);
  // World up projects to image up (negative y in OpenCV's frame).
  EXPECT_LT((cam_from_world.rotation * Eigen::Vector3d::UnitZ()).y(), 0);
}

// The round trip rotation -> MRP -> rotation for surfel frames over the whole sphere of normals,
// including normals pointing straight down, where the tan(theta/2) Rodrigues vector is infinite.
TEST(Mrp, RoundTripEveryNormalIncludingStraightDown) {
  double worst = 0, worst_norm = 0;
  std::vector<Eigen::Vector3d> normals = {-Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitZ(),
                                          Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitY()};
  for (int i = 0; i <= 180; ++i)
    for (int j = 0; j < 72; ++j) {
      const double th = std::numbers::pi * i / 180, ph = 2 * std::numbers::pi * j / 72;
      normals.emplace_back(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
    }
  for (const auto& n0 : normals) {
    const Eigen::Vector3d n = n0.normalized();
    Eigen::Vector3d u, v;
    TangentFrame(n, &u, &v);
    // Also every rotation of the tangent frame about the normal (the paper's free choice of u0).
    for (int k = 0; k < 8; ++k) {
      const double a = 2 * std::numbers::pi * k / 8;
      const Eigen::Vector3d uk = std::cos(a) * u + std::sin(a) * v;
      const Eigen::Vector3d vk = n.cross(uk);
      const Eigen::Quaterniond q = FrameToRotation(uk, vk, n);
      const Eigen::Vector3d s = RotationToMrp(q);
      worst_norm = std::max(worst_norm, s.norm());
      const Eigen::Matrix3d back = MrpToRotation(s).toRotationMatrix();
      Eigen::Matrix3d expect;
      expect << uk, vk, n;
      worst = std::max(worst, (back - expect).cwiseAbs().maxCoeff());
    }
  }
  EXPECT_LT(worst, 1e-6);
  EXPECT_LE(worst_norm, 1.0 + 1e-12);
}

TEST(Mrp, SinglePrecisionStorageStaysBelow1e6) {
  // Surfel files store the three MRP numbers as float32.
  Eigen::Vector3d u, v;
  const Eigen::Vector3d n = Eigen::Vector3d(1e-9, 0, -1).normalized();
  TangentFrame(n, &u, &v);
  const Eigen::Vector3d s = RotationToMrp(FrameToRotation(u, v, n));
  const Eigen::Vector3d sf = s.cast<float>().cast<double>();
  Eigen::Matrix3d expect;
  expect << u, v, n;
  EXPECT_LT((MrpToRotation(sf).toRotationMatrix() - expect).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(Mrp, TanHalfRodriguesWouldBlowUp) {
  // The reason for MRP (core/geometry.h): |k tan(theta/2)| for a frame whose normal is 179 degrees
  // from +z exceeds 100, while |MRP| stays <= 1.
  const double t = 179.0 * std::numbers::pi / 180;
  const Eigen::Vector3d n(std::sin(t), 0, std::cos(t));
  Eigen::Vector3d u, v;
  TangentFrame(n, &u, &v);
  const Eigen::AngleAxisd aa(FrameToRotation(u, v, n));
  EXPECT_GT(std::tan(aa.angle() / 2), 100);
  EXPECT_LE(RotationToMrp(FrameToRotation(u, v, n)).norm(), 1.0);
}

TEST(TangentFrame, OrthonormalRightHanded) {
  std::mt19937 rng(4);
  std::normal_distribution<double> g(0, 1);
  for (int i = 0; i < 10000; ++i) {
    const Eigen::Vector3d n = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    Eigen::Vector3d u, v;
    TangentFrame(n, &u, &v);
    EXPECT_NEAR(u.norm(), 1, 1e-12);
    EXPECT_NEAR(v.norm(), 1, 1e-12);
    EXPECT_NEAR(u.dot(n), 0, 1e-12);
    EXPECT_LT((u.cross(v) - n).norm(), 1e-12);
  }
}

}  // namespace
}  // namespace srf
