#include "sim/material.h"

#include <cmath>

#include <gtest/gtest.h>

namespace srf::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Directional albedo: integral over the hemisphere of f(wi, wo) cos(theta_i), by a midpoint rule
// in (cos theta, phi), which is exact in measure (d omega = d cos(theta) d phi).
Eigen::Vector3d Albedo(const Material& m, const Eigen::Vector3d& wo, int n = 400) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < 2 * n; ++j) {
      const double c = (i + 0.5) / n, phi = 2 * kPi * (j + 0.5) / (2 * n);
      const double s = std::sqrt(1 - c * c);
      const Eigen::Vector3d wi(s * std::cos(phi), s * std::sin(phi), c);
      sum += EvalBrdf(m, m.diffuse.a, wi, wo).cast<double>() * c;
    }
  return sum * (1.0 / n) * (2 * kPi / (2 * n));
}

Eigen::Vector3d Dir(double theta_deg, double phi_deg) {
  const double t = theta_deg * kPi / 180, p = phi_deg * kPi / 180;
  return Eigen::Vector3d(std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t));
}

TEST(Material, LambertAlbedoIsRho) {
  Material m;
  m.diffuse.a = Eigen::Vector3f(0.2f, 0.5f, 0.8f);
  const Eigen::Vector3d a = Albedo(m, Dir(30, 0));
  EXPECT_NEAR(a.x(), 0.2, 1e-4);
  EXPECT_NEAR(a.y(), 0.5, 1e-4);
  EXPECT_NEAR(a.z(), 0.8, 1e-4);
  // f = rho / pi exactly, and zero below the horizon.
  EXPECT_FLOAT_EQ(EvalBrdf(m, m.diffuse.a, Dir(10, 0), Dir(70, 90)).y(), float(0.5 / kPi));
  EXPECT_EQ(EvalBrdf(m, m.diffuse.a, Dir(100, 0), Dir(10, 0)).y(), 0.f);
}

TEST(Material, GlossyLobesConserveEnergyAndAreReciprocal) {
  for (LobeModel model : {LobeModel::kBlinnPhong, LobeModel::kWard}) {
    Material m;
    m.diffuse.a = Eigen::Vector3f::Zero();
    m.lobe = model;
    m.ks = Eigen::Vector3f::Constant(1.0f);
    m.exponent = 50;
    m.alpha_x = 0.1;
    m.alpha_y = 0.3;
    ASSERT_EQ(m.Check(), "");
    for (double theta : {0.0, 30.0, 60.0}) {
      const double a = Albedo(m, Dir(theta, 20)).x();
      EXPECT_LE(a, 1.02) << "model " << int(model) << " theta " << theta;
      EXPECT_GT(a, 0.2) << "model " << int(model) << " theta " << theta;
    }
    if (model == LobeModel::kBlinnPhong) EXPECT_NEAR(Albedo(m, Dir(0, 0), 800).x(), 1.0, 0.01);
    const Eigen::Vector3d wi = Dir(40, 10), wo = Dir(25, 200);
    EXPECT_NEAR(EvalBrdf(m, m.diffuse.a, wi, wo).x(), EvalBrdf(m, m.diffuse.a, wo, wi).x(), 1e-6);
  }
}

TEST(Material, WardNormalIncidenceAlbedoIsKs) {
  // For small roughness Ward's lobe integrates to about ks at normal incidence (Ward 1992).
  Material m;
  m.diffuse.a = Eigen::Vector3f::Zero();
  m.lobe = LobeModel::kWard;
  m.ks = Eigen::Vector3f::Constant(0.5f);
  m.alpha_x = m.alpha_y = 0.05;
  EXPECT_NEAR(Albedo(m, Dir(0, 0), 800).x(), 0.5, 0.02);
}

TEST(Material, WardAnisotropyFollowsTheTangent) {
  Material m;
  m.diffuse.a = Eigen::Vector3f::Zero();
  m.lobe = LobeModel::kWard;
  m.ks = Eigen::Vector3f::Constant(0.5f);
  m.alpha_x = 0.3;
  m.alpha_y = 0.05;
  // Moving the light off the mirror direction along the tangent (wide alpha_x) loses less than
  // moving it the same angle across (narrow alpha_y).
  const Eigen::Vector3d wo = Dir(30, 180);
  const float along = EvalBrdf(m, m.diffuse.a, Dir(40, 0), wo).x();
  const float across = EvalBrdf(m, m.diffuse.a, Dir(30, 20), wo).x();
  EXPECT_GT(along, 5 * across);
}

TEST(Material, CheckRejectsEnergyGain) {
  Material m;
  m.diffuse.a = Eigen::Vector3f::Constant(0.8f);
  m.lobe = LobeModel::kBlinnPhong;
  m.ks = Eigen::Vector3f::Constant(0.3f);
  EXPECT_NE(m.Check().find("energy"), std::string::npos);
  m.ks = Eigen::Vector3f::Constant(0.2f);
  EXPECT_EQ(m.Check(), "");
}

TEST(Material, TexturesVaryAndStayInRange) {
  for (TextureKind k : {TextureKind::kChecker, TextureKind::kStripes, TextureKind::kWood}) {
    Texture t;
    t.kind = k;
    t.a = Eigen::Vector3f(0.8f, 0.1f, 0.1f);
    t.b = Eigen::Vector3f(0.1f, 0.1f, 0.8f);
    t.scale_m = 0.01;
    float lo = 1, hi = 0;
    for (int i = 0; i < 200; ++i) {
      const Eigen::Vector3f c = t.Eval(Eigen::Vector3d(0.001 * i, 0.0003 * i, 0.0007 * i + 0.02));
      lo = std::min(lo, c.x());
      hi = std::max(hi, c.x());
      EXPECT_LE(c.maxCoeff(), t.MaxValue() + 1e-6f);
    }
    EXPECT_GT(hi - lo, 0.3f) << int(k);
  }
}

}  // namespace
}  // namespace srf::sim
