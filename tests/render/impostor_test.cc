#include "render/impostor.h"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/SVD>

#include "core/geometry.h"
#include "core/parallel.h"

namespace srf::render {
namespace {

using Frames9 = Eigen::Matrix<double, 9, Eigen::Dynamic>;

Eigen::Matrix3d FrameOf(const Eigen::Vector3d& n) {
  Eigen::Vector3d u, v;
  TangentFrame(n, &u, &v);
  Eigen::Matrix3d r;
  r << u, v, n;
  return r;
}

// Surfels on a sphere of radius `scale` about the origin (a Fibonacci lattice), plus the two
// poles, so normals straight up and straight down are always in the set. Radius: the spacing.
ImpostorSurfels Sphere(int n, double scale) {
  ImpostorSurfels s;
  s.p0.resize(3, n + 2);
  s.radius.resize(n + 2);
  Frames9 r0(9, n + 2);
  const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
  for (int i = 0; i < n + 2; ++i) {
    Eigen::Vector3d normal;
    if (i == n) {
      normal = Eigen::Vector3d(0, 0, -1);
    } else if (i == n + 1) {
      normal = Eigen::Vector3d(0, 0, 1);
    } else {
      const double z = 1 - 2 * (i + 0.5) / n, r = std::sqrt(1 - z * z);
      normal = Eigen::Vector3d(r * std::cos(golden * i), r * std::sin(golden * i), z);
    }
    s.p0.col(i) = scale * normal;
    s.radius[i] = scale * std::sqrt(4 * std::numbers::pi / n);
    Eigen::Map<Eigen::Matrix3d>(r0.col(i).data()) = FrameOf(normal);
  }
  s.SetFrames(r0);
  return s;
}

// Surfels on the faces of the cube [-scale, scale]³, `per_side`² per face, faces in the order
// +x, −x, +y, −y, +z, −z.
ImpostorSurfels Cube(int per_side, double scale) {
  const int n = 6 * per_side * per_side;
  ImpostorSurfels s;
  s.p0.resize(3, n);
  s.radius.setConstant(n, 2 * scale / per_side);
  Frames9 r0(9, n);
  int i = 0;
  for (int face = 0; face < 6; ++face) {
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    normal[face / 2] = face % 2 ? -1 : 1;
    const Eigen::Matrix3d frame = FrameOf(normal);
    for (int a = 0; a < per_side; ++a)
      for (int b = 0; b < per_side; ++b, ++i) {
        const double x = -1 + (a + 0.5) * 2.0 / per_side, y = -1 + (b + 0.5) * 2.0 / per_side;
        s.p0.col(i) = scale * (normal + x * frame.col(0) + y * frame.col(1));
        Eigen::Map<Eigen::Matrix3d>(r0.col(i).data()) = frame;
      }
  }
  s.SetFrames(r0);
  return s;
}

Eigen::Matrix3d R0(const ImpostorSurfels& s, int64_t i) {
  return MrpToRotation(s.r0_mrp.col(i)).toRotationMatrix();
}

void ExpectAllFinite(const ImpostorFrames& f) {
  EXPECT_TRUE(f.p.allFinite());
  EXPECT_TRUE(f.u.allFinite());
  EXPECT_TRUE(f.v.allFinite());
  EXPECT_TRUE(f.acq_from_object.allFinite());
}

double MaxRotationDefect(const ImpostorFrames& f) {
  double worst = 0;
  for (int64_t i = 0; i < f.size(); ++i) {
    const Eigen::Matrix3d l = f.AcqFromObject(i);
    worst = std::max(worst, (l.transpose() * l - Eigen::Matrix3d::Identity()).norm());
    worst = std::max(worst, std::abs(l.determinant() - 1));
  }
  return worst;
}

Eigen::Quaterniond AxisAngle(double deg, const Eigen::Vector3d& axis) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(deg * std::numbers::pi / 180, axis.normalized()));
}

// The identity warp maps every direction to itself: L = R0 R0ᵀ = I, so L v = v to rounding.
TEST(Impostor, IdentityWarpMapsDirectionsToThemselves) {
  for (double scale : {1e-3, 1.0, 1e3}) {
    const ImpostorSurfels s = Sphere(5000, scale);
    ImpostorFrames f;
    const ImpostorStats stats = ComputeImpostorFrames(Warp(), s, {}, &f);
    EXPECT_EQ(stats.regular, s.size()) << stats.Summary();
    std::mt19937 rng(1);
    std::normal_distribution<double> g;
    double worst = 0;
    for (int64_t i = 0; i < s.size(); ++i) {
      const Eigen::Vector3d d = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
      worst = std::max(worst, (f.AcqFromObject(i) * d - d).norm());
      EXPECT_EQ(f.p.col(i), s.p0.col(i));
    }
    std::printf("identity scale %g: max |L d - d| = %.2e\n", scale, worst);
    EXPECT_LT(worst, 1e-12);
  }
}

// A rigid warp R gives L = Rᵀ for every surfel, normals straight down included, at every scale.
TEST(Impostor, RigidWarpGivesTheInverseRotation) {
  RigidWarp rigid;
  rigid.rotation = AxisAngle(150, Eigen::Vector3d(1, -2, 0.5));
  const Eigen::Matrix3d rt = rigid.rotation.toRotationMatrix().transpose();
  for (double scale : {1e-3, 1.0, 1e3}) {
    rigid.translation_m = scale * Eigen::Vector3d(0.3, 2.0, -1.0);
    const ImpostorSurfels s = Sphere(5000, scale);
    ImpostorFrames f;
    const ImpostorStats stats = ComputeImpostorFrames(Warp({rigid}), s, {}, &f);
    EXPECT_EQ(stats.regular, s.size()) << stats.Summary();
    double worst = 0;
    for (int64_t i = 0; i < s.size(); ++i)
      worst = std::max(worst, (f.AcqFromObject(i) - rt).norm());
    // The two poles (normal ±z) are the last surfels.
    EXPECT_LT((f.AcqFromObject(s.size() - 2) - rt).norm(), 1e-12);
    std::printf("rigid scale %g: max |L - R^T| = %.2e\n", scale, worst);
    EXPECT_LT(worst, 1e-12);
  }
}

std::vector<std::pair<const char*, Warp>> ShearAndStretchWarps() {
  AffineWarp shear;
  shear.matrix << 1, 0.8, 0.3, 0, 1, -0.5, 0, 0, 1;
  AffineWarp squash;
  squash.matrix = Eigen::Vector3d(3.0, 0.4, 1.0).asDiagonal();
  SinusoidalWarp wave;
  wave.amplitude_m = 0.1;
  wave.wavelength_m = 0.7;
  StretchWarp local;
  local.axes = AxisAngle(20, Eigen::Vector3d(1, 1, 0));
  local.scale = Eigen::Vector3d(2.0, 1, 0.6);  // min det J on the sphere: 0.25
  local.outer_radius_m = 2.0;
  local.inner_radius_m = 0.3;
  local.center_m = Eigen::Vector3d(0.5, 0, 0.5);
  TwistWarp twist;
  twist.rate_rad_per_m = 1.0;
  return {{"shear", Warp({shear})},
          {"squash", Warp({squash})},
          {"sinusoidal", Warp({wave})},
          {"local stretch", Warp({local})},
          {"shear+wave+twist", Warp({shear, wave, twist})}};
}

// The paper's claim in miniature (section IV-A): under shear and stretch L is a rotation that
// takes the warped normal n̄ to the rest normal n0 and the orthogonalised tangents ū, v̄ to u0, v0,
// so the angles of l* and v* to the normal, and between them, are kept exactly. With eqs. 8–9
// (kBisector) ū and v̄ lie symmetric about u and v; with the polar tangents (kPolar, the
// renderer's default) (ū, v̄) is the rotation nearest the tangent map (a 2×2 SVD here), and L
// does not change when the rest basis (u0, v0) is turned in its plane. n̄ is the true normal of the
// warped surface (J⁻ᵀ n0 from the exact Jacobian) to central-difference accuracy, and the whole L
// agrees with the simulator's truth (ShadingRotationFromJacobian on the exact Jacobian). Mapping
// with the normalised inverse Jacobian, by contrast, changes the angle to the normal.
//
// Central differences err by about ε²|Ψ⁽³⁾|/6; with ε = 1e-3 radius (5.6e-5 m here)
// and |Ψ⁽³⁾| < 100 /m² that is below 1e-7, so n̄ and L must match the exact Jacobian
// to 1e-6. At the renderer's default ε (0.1 radius) the same comparison is printed and bounded
// by 1e-2.
TEST(Impostor, ShearAndStretchKeepAnglesToTheNormal) {
  const ImpostorSurfels s = Sphere(4000, 1.0);
  std::mt19937 rng(2);
  std::normal_distribution<double> g;
  for (const FrameConstruction fc : {FrameConstruction::kPolar, FrameConstruction::kBisector})
    for (const auto& [name, warp] : ShearAndStretchWarps()) {
      const bool polar = fc == FrameConstruction::kPolar;
      ImpostorFrames f, coarse;
      const ImpostorStats stats =
          ComputeImpostorFrames(warp, s, {.epsilon_per_radius = 1e-3, .construction = fc}, &f);
      ComputeImpostorFrames(warp, s, {.construction = fc}, &coarse);
      double coarse_err = 0;
      EXPECT_EQ(stats.regular, s.size()) << name << ": " << stats.Summary();
      EXPECT_LT(MaxRotationDefect(f), 1e-12) << name;
      double normal_err = 0, tangent_err = 0, angle_err = 0, symmetry_err = 0, true_normal_err = 0,
             truth_err = 0, inverse_j_err = 0, basis_err = 0;
      for (int64_t i = 0; i < s.size(); ++i) {
        const Eigen::Matrix3d l = f.AcqFromObject(i), r0 = R0(s, i);
        const Eigen::Vector3d u = f.u.col(i), v = f.v.col(i);
        const Eigen::Vector3d nbar = u.cross(v).normalized();
        Eigen::Vector3d ubar, vbar;
        if (polar) {
          // The tangent map in (u0, v0) -> (e1, e2) coordinates and its nearest rotation.
          const Eigen::Vector3d e1 = u.normalized(), e2 = nbar.cross(e1);
          Eigen::Matrix2d a;
          a << e1.dot(u), e1.dot(v), e2.dot(u), e2.dot(v);
          const Eigen::JacobiSVD<Eigen::Matrix2d> svd(a, Eigen::ComputeFullU | Eigen::ComputeFullV);
          const Eigen::Matrix2d q = svd.matrixU() * svd.matrixV().transpose();
          ubar = q(0, 0) * e1 + q(1, 0) * e2;
          vbar = q(0, 1) * e1 + q(1, 1) * e2;
        } else {
          const Eigen::Vector3d b = (u.normalized() + v.normalized()).normalized();
          ubar = (b + b.cross(nbar)) / std::sqrt(2.0);
          vbar = (b + nbar.cross(b)) / std::sqrt(2.0);
        }
        normal_err = std::max(normal_err, (l * nbar - r0.col(2)).norm());
        tangent_err = std::max(tangent_err, (l * ubar - r0.col(0)).norm());
        tangent_err = std::max(tangent_err, (l * vbar - r0.col(1)).norm());
        symmetry_err = std::max(
            symmetry_err, std::abs(std::acos(std::clamp(ubar.dot(u.normalized()), -1.0, 1.0)) -
                                   std::acos(std::clamp(vbar.dot(v.normalized()), -1.0, 1.0))));
        const Eigen::Vector3d d1 = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
        const Eigen::Vector3d d2 = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
        angle_err = std::max(angle_err, std::abs((l * d1).dot(r0.col(2)) - d1.dot(nbar)));
        angle_err = std::max(angle_err, std::abs((l * d1).dot(l * d2) - d1.dot(d2)));
        const Eigen::Matrix3d j = warp.Jacobian(Eigen::Vector3d(s.p0.col(i)));
        const Eigen::Vector3d true_n = (j.inverse().transpose() * r0.col(2)).normalized();
        true_normal_err = std::max(true_normal_err, (true_n - nbar).norm());
        Eigen::Matrix3d truth;
        ShadingRotationFromJacobian(j, r0, &truth, fc);
        truth_err = std::max(truth_err, (truth - l).norm());
        // The rest basis turned by an arbitrary angle in its plane.
        const double phi = 0.3 + 0.001 * double(i);
        Eigen::Matrix3d turned = r0;
        turned.col(0) = std::cos(phi) * r0.col(0) + std::sin(phi) * r0.col(1);
        turned.col(1) = -std::sin(phi) * r0.col(0) + std::cos(phi) * r0.col(1);
        Eigen::Matrix3d l_turned;
        ShadingRotationFromJacobian(j, turned, &l_turned, fc);
        basis_err = std::max(basis_err, (l_turned - truth).norm());
        coarse_err = std::max(coarse_err, (truth - coarse.AcqFromObject(i)).norm());
        // Ψ⁻¹-style mapping of a direction: J⁻¹ d / |J⁻¹ d|.
        const Eigen::Vector3d mapped = (j.inverse() * d1).normalized();
        inverse_j_err = std::max(inverse_j_err, std::abs(mapped.dot(r0.col(2)) - d1.dot(true_n)));
      }
      std::printf(
          "%-8s %-16s |L nbar - n0| %.1e  |L ubar - u0| %.1e  angle %.1e  symmetry %.1e  "
          "nbar vs true normal %.1e  L vs truth %.1e (default eps %.1e)  basis turned %.1e | "
          "inverse-J cos error %.3f\n",
          polar ? "polar" : "bisector", name, normal_err, tangent_err, angle_err, symmetry_err,
          true_normal_err, truth_err, coarse_err, basis_err, inverse_j_err);
      EXPECT_LT(normal_err, 1e-12) << name;
      EXPECT_LT(tangent_err, 1e-12) << name;
      EXPECT_LT(angle_err, 1e-12) << name;
      // Eqs. 8–9 follow the basis (why the renderer uses the polar tangents).
      if (polar) {
        EXPECT_LT(basis_err, 1e-12) << name;
      } else {
        EXPECT_LT(symmetry_err, 1e-7) << name;
        EXPECT_GT(basis_err, 0.05) << name;
      }
      EXPECT_LT(true_normal_err, 1e-6) << name;
      EXPECT_LT(truth_err, 1e-6) << name;
      EXPECT_LT(coarse_err, 1e-2) << name;
      EXPECT_GT(inverse_j_err, 0.05) << name;
    }
}

// Mirroring (det J < 0): every surfel is counted, L stays a rotation and n̄ is the outward
// normal of the mirrored sphere (p*/|p*|), not the inward u×v.
TEST(Impostor, MirroringKeepsTheOutwardNormal) {
  AffineWarp mirror;
  mirror.matrix = Eigen::Vector3d(-1, 1.5, 1).asDiagonal();
  const ImpostorSurfels s = Sphere(3000, 1.0);
  ImpostorFrames f;
  const ImpostorStats stats = ComputeImpostorFrames(Warp({mirror}), s, {}, &f);
  std::printf("mirror: %s\n", stats.Summary().c_str());
  EXPECT_EQ(stats.mirrored, s.size());
  ExpectAllFinite(f);
  EXPECT_LT(MaxRotationDefect(f), 1e-12);
  const Eigen::Matrix3d a = mirror.matrix;
  double worst = 0;
  for (int64_t i = 0; i < s.size(); ++i) {
    const Eigen::Matrix3d l = f.AcqFromObject(i);
    const Eigen::Vector3d nbar = l.transpose() * R0(s, i).col(2);
    // Outward normal of the warped ellipsoid at p* = A p0: A⁻ᵀ p0 normalised.
    const Eigen::Vector3d outward = (a.inverse().transpose() * s.p0.col(i)).normalized();
    worst = std::max(worst, (nbar - outward).norm());
  }
  std::printf("mirror: max |nbar - outward normal| = %.2e\n", worst);
  EXPECT_LT(worst, 1e-9);
}

// A local stretch that fades out too fast folds the volume over (the fade's gradient term drives
// det J below zero): exactly the surfels where the exact Jacobian's determinant is negative are
// mirrored.
TEST(Impostor, MirroredWhereTheExactDeterminantIsNegative) {
  StretchWarp local;
  local.axes = AxisAngle(20, Eigen::Vector3d(1, 1, 0));
  local.scale = Eigen::Vector3d(2.5, 1, 0.6);
  local.outer_radius_m = 1.5;
  local.inner_radius_m = 0.3;
  local.center_m = Eigen::Vector3d(0.5, 0, 0.5);
  const Warp warp({local});
  const ImpostorSurfels s = Sphere(4000, 1.0);
  ImpostorFrames f;
  const ImpostorStats stats = ComputeImpostorFrames(warp, s, {}, &f);
  int64_t negative = 0, agree = 0;
  for (int64_t i = 0; i < s.size(); ++i) {
    const bool neg = warp.Jacobian(Eigen::Vector3d(s.p0.col(i))).determinant() < 0;
    negative += neg;
    agree += neg == (f.fallback[i] == FrameFallback::kMirrored);
  }
  std::printf("folding local stretch: %s (det J < 0 at %ld)\n", stats.Summary().c_str(),
              long(negative));
  EXPECT_GT(negative, 100);
  EXPECT_EQ(stats.mirrored, negative);
  EXPECT_EQ(agree, s.size());
  ExpectAllFinite(f);
  EXPECT_LT(MaxRotationDefect(f), 1e-12);
}

// Collapse: squashing z to nothing collapses the tangent planes of the ±x and ±y faces
// (u ∥ v or one of them zero); the ±z faces stay regular.
TEST(Impostor, CollapsingWarpIsCounted) {
  AffineWarp flat;
  flat.matrix = Eigen::Vector3d(1, 1, 0).asDiagonal();
  const ImpostorSurfels s = Cube(20, 0.5);
  ImpostorFrames f;
  const ImpostorStats stats = ComputeImpostorFrames(Warp({flat}), s, {}, &f);
  std::printf("collapse: %s\n", stats.Summary().c_str());
  EXPECT_EQ(stats.collapsed, 4 * 400);
  EXPECT_EQ(stats.regular, 2 * 400);
  ExpectAllFinite(f);
  EXPECT_LT(MaxRotationDefect(f), 1e-12);
}

// Fold: u0 and v0 of the +z face are sent to opposite directions, b = 0 (eq. 8).
TEST(Impostor, FoldingWarpIsCounted) {
  AffineWarp fold;
  fold.matrix << 1, -1, 0, 0, 0, 0, 0, 0, 1;
  const ImpostorSurfels s = Cube(10, 1.0);
  ImpostorFrames f;
  const ImpostorStats stats = ComputeImpostorFrames(Warp({fold}), s, {}, &f);
  std::printf("fold: %s\n", stats.Summary().c_str());
  // +z face: (u0, v0) = (x, y) go to (e1, −e1): folded. −z: (x, −y) go to (e1, e1): collapsed.
  // ±x, ±y faces keep one tangent along z and one along e1: regular (det J = 0 is not mirroring).
  EXPECT_EQ(stats.folded, 100);
  EXPECT_EQ(stats.collapsed, 100);
  EXPECT_EQ(stats.regular, 400);
  ExpectAllFinite(f);
  EXPECT_LT(MaxRotationDefect(f), 1e-12);
}

// A bend folds the volume through itself beyond its centre of curvature: det J = 1 − κh < 0
// there, so exactly the surfels with h > 1/κ are mirrored.
TEST(Impostor, BendPastTheCentreOfCurvatureIsMirrored) {
  BendWarp bend;
  bend.curvature_rad_per_m = 1 / 0.37;  // centre of curvature at h = 0.37, between surfels
  const ImpostorSurfels s = Cube(20, 0.5);
  int64_t beyond = 0;
  for (int64_t i = 0; i < s.size(); ++i) beyond += s.p0(0, i) > 0.37;
  ImpostorFrames f;
  const ImpostorStats stats = ComputeImpostorFrames(Warp({bend}), s, {}, &f);
  std::printf("bend past centre: %s (expected %ld mirrored)\n", stats.Summary().c_str(),
              long(beyond));
  EXPECT_GT(beyond, 0);
  EXPECT_EQ(stats.mirrored, beyond);
  EXPECT_EQ(stats.regular, s.size() - beyond);
  ExpectAllFinite(f);
}

// A taper whose cross-section shrinks to a point at z = 0.25: the ring of surfels there loses its
// circumferential tangent (collapsed); no NaN anywhere.
TEST(Impostor, TaperToAPointCollapses) {
  TaperWarp taper;
  taper.rate_per_m = -4;  // f(z) = 1 − 4z = 0 at z = 0.25
  const int rings = 9, per_ring = 64;
  ImpostorSurfels s;
  s.p0.resize(3, rings * per_ring);
  s.radius.setConstant(rings * per_ring, 0.01);
  Frames9 r0(9, rings * per_ring);
  for (int k = 0; k < rings; ++k)
    for (int j = 0; j < per_ring; ++j) {
      const int i = k * per_ring + j;
      const double a = 2 * std::numbers::pi * j / per_ring;
      const Eigen::Vector3d n(std::cos(a), std::sin(a), 0);
      s.p0.col(i) = Eigen::Vector3d(0.1 * n.x(), 0.1 * n.y(), 0.0625 * k);
      // u0 around the ring, v0 = +z up the axis, n0 outward.
      Eigen::Matrix3d frame;
      frame << Eigen::Vector3d::UnitZ().cross(n), Eigen::Vector3d::UnitZ(), n;
      Eigen::Map<Eigen::Matrix3d>(r0.col(i).data()) = frame;
    }
  s.SetFrames(r0);
  ImpostorFrames f;
  const ImpostorStats stats = ComputeImpostorFrames(Warp({taper}), s, {}, &f);
  std::printf("taper to a point: %s\n", stats.Summary().c_str());
  EXPECT_EQ(stats.collapsed, per_ring);  // ring k = 4 at z = 0.25
  EXPECT_EQ(stats.regular, (rings - 1) * per_ring);
  for (int j = 0; j < per_ring; ++j)
    EXPECT_EQ(f.fallback[4 * per_ring + j], FrameFallback::kCollapsed);
  ExpectAllFinite(f);
}

// NaN and Inf in the input, and a warp that overflows: counted, and nothing non-finite out.
TEST(Impostor, NonFiniteInputsAreCountedAndNeverEmitted) {
  ImpostorSurfels s = Sphere(100, 1.0);
  s.p0(0, 3) = NAN;
  s.r0_mrp(1, 7) = INFINITY;
  s.radius[11] = NAN;
  s.radius[12] = 0;
  s.radius[13] = -1;
  ImpostorFrames f;
  ImpostorStats stats = ComputeImpostorFrames(Warp(), s, {}, &f);
  std::printf("non-finite inputs: %s\n", stats.Summary().c_str());
  EXPECT_EQ(stats.non_finite, 5);
  EXPECT_EQ(stats.regular, s.size() - 5);
  ExpectAllFinite(f);
  EXPECT_EQ(f.fallback[3], FrameFallback::kNonFinite);
  EXPECT_EQ(f.p.col(3), Eigen::Vector3d::Zero());
  EXPECT_EQ(f.p.col(11), s.p0.col(11));

  AffineWarp overflow;
  overflow.matrix = 1e308 * Eigen::Matrix3d::Identity();
  const ImpostorSurfels big = Sphere(100, 10.0);
  stats = ComputeImpostorFrames(Warp({overflow}), big, {}, &f);
  std::printf("overflowing warp: %s\n", stats.Summary().c_str());
  EXPECT_EQ(stats.non_finite, big.size());
  ExpectAllFinite(f);
}

// Scales from 1 mm to 1 km: a warp scaled with the object gives the same L, no fall-back.
TEST(Impostor, ScaleInvariance) {
  ImpostorFrames reference;
  for (double scale : {1e-3, 1.0, 1e3}) {
    SinusoidalWarp wave;
    wave.amplitude_m = 0.1 * scale;
    wave.wavelength_m = 0.8 * scale;
    TwistWarp twist;
    twist.rate_rad_per_m = 1.5 / scale;
    BendWarp bend;
    bend.curvature_rad_per_m = 0.5 / scale;
    const ImpostorSurfels s = Sphere(3000, scale);
    ImpostorFrames f;
    const ImpostorStats stats = ComputeImpostorFrames(Warp({wave, twist, bend}), s, {}, &f);
    EXPECT_EQ(stats.regular, s.size()) << stats.Summary();
    ExpectAllFinite(f);
    if (scale == 1e-3) {
      reference = f;
      continue;
    }
    const double diff = (f.acq_from_object - reference.acq_from_object).cwiseAbs().maxCoeff();
    std::printf("scale %g vs 1e-3: max |L - L_ref| = %.2e\n", scale, diff);
    EXPECT_LT(diff, 1e-8);
  }
}

TEST(Impostor, ResultsDoNotDependOnThreadCount) {
  const ImpostorSurfels s = Sphere(20000, 1.0);
  const Warp warp = ShearAndStretchWarps().back().second;
  ImpostorFrames one, two;
  SetThreadCount(1);
  ComputeImpostorFrames(warp, s, {}, &one);
  SetThreadCount(3);
  ComputeImpostorFrames(warp, s, {.batch_size = 7}, &two);
  SetThreadCount(0);
  EXPECT_EQ(one.acq_from_object, two.acq_from_object);
  EXPECT_EQ(one.p, two.p);
  EXPECT_EQ(one.u, two.u);
}

TEST(Impostor, QueriesMapToAcquisitionSpace) {
  const ImpostorSurfels s = Sphere(500, 1.0);
  RigidWarp rigid;
  rigid.rotation = AxisAngle(70, Eigen::Vector3d(0, 1, 1));
  ImpostorFrames f;
  ComputeImpostorFrames(Warp({rigid}), s, {}, &f);
  const Eigen::Matrix3d rt = rigid.rotation.toRotationMatrix().transpose();
  const Eigen::Vector3d l(0.6, 0, 0.8), v(0, 1, 0);
  const AcqQuery q = MapQuery(s, f, 42, l, v);
  EXPECT_EQ(q.p0, s.p0.col(42));
  EXPECT_LT((q.l - rt * l).norm(), 1e-12);
  EXPECT_LT((q.v - rt * v).norm(), 1e-12);

  const std::vector<int64_t> which = {0, 42, 501};
  Eigen::Matrix3Xd dirs(3, 3), out;
  dirs << l, v, l;
  MapDirections(f, which, dirs, &out);
  for (int k = 0; k < 3; ++k) EXPECT_LT((out.col(k) - rt * dirs.col(k)).norm(), 1e-12);
}

TEST(Impostor, OptionsCheck) {
  EXPECT_EQ(ImpostorOptions{}.Check(), "");
  EXPECT_NE((ImpostorOptions{.epsilon_per_radius = 0}).Check(), "");
  EXPECT_NE((ImpostorOptions{.batch_size = 0}).Check(), "");
  ImpostorSurfels s = Sphere(10, 1.0);
  EXPECT_EQ(s.Check(), "");
  s.radius.resize(3);
  EXPECT_NE(s.Check(), "");
}

}  // namespace
}  // namespace srf::render
