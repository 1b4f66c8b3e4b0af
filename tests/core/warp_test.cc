#include "core/warp.h"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include "core/error.h"
#include "core/shading_frame.h"

namespace srf {
namespace {

Eigen::Quaterniond AxisAngle(double deg, const Eigen::Vector3d& axis) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(deg * std::numbers::pi / 180, axis.normalized()));
}

// A lattice over [-0.5, 0.5]³ with 3×2×4 divisions and smooth random displacements.
LatticeWarp TestLattice() {
  LatticeWarp l;
  l.origin_m = Eigen::Vector3d(-0.5, -0.5, -0.5);
  l.size_m = Eigen::Vector3d(1.0, 1.0, 1.0);
  l.divisions = {3, 2, 4};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> d(-0.05, 0.05);
  l.displacements_m.resize(l.PointCount());
  for (auto& x : l.displacements_m) x = Eigen::Vector3d(d(rng), d(rng), d(rng));
  return l;
}

// Torso along +z from the origin, arm from the shoulder (0.1, 0, 0.4) along +x, lifted by 60°.
SkinningWarp TestSkinning() {
  SkinningWarp s;
  Bone torso;
  torso.acq_from_bone = Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d::Zero());
  torso.object_from_bone = torso.acq_from_bone;
  torso.length_m = 0.4;
  torso.falloff_m = 0.05;
  Bone arm;
  // Bone +z along acq +x.
  arm.acq_from_bone =
      Rigid3d(AxisAngle(90, Eigen::Vector3d::UnitY()), Eigen::Vector3d(0.1, 0, 0.4));
  arm.object_from_bone =
      Rigid3d(AxisAngle(-60, Eigen::Vector3d::UnitY()) * arm.acq_from_bone.rotation,
              arm.acq_from_bone.translation);
  arm.length_m = 0.3;
  arm.falloff_m = 0.05;
  s.bones = {torso, arm};
  return s;
}

struct NamedWarp {
  const char* name;
  WarpStep step;
};

std::vector<NamedWarp> AllWarps() {
  RigidWarp rigid;
  rigid.rotation = AxisAngle(37, Eigen::Vector3d(1, 2, 3));
  rigid.translation_m = Eigen::Vector3d(0.1, -0.2, 0.3);
  rigid.center_m = Eigen::Vector3d(0.05, 0, 0.1);
  AffineWarp affine;
  affine.matrix << 1.2, 0.4, -0.1, 0.0, 0.7, 0.3, 0.2, -0.5, 1.5;
  affine.translation_m = Eigen::Vector3d(0.01, 0.02, 0.03);
  SinusoidalWarp sine;
  sine.amplitude_m = 0.05;
  sine.wavelength_m = 0.3;
  sine.phase_rad = 0.4;
  sine.displacement_axis = Eigen::Vector3d(1, 0.2, 0);
  sine.along_axis = Eigen::Vector3d(0, 0.1, 1);
  BendWarp bend;
  bend.center_m = Eigen::Vector3d(0, 0, -0.5);
  bend.axis = Eigen::Vector3d(0, 0, 1);
  bend.toward = Eigen::Vector3d(1, 0, 0.3);  // not orthogonal: Prepare makes it so
  bend.curvature_rad_per_m = 1.2;
  TwistWarp twist;
  twist.center_m = Eigen::Vector3d(0.1, 0, 0);
  twist.axis = Eigen::Vector3d(0.2, 0, 1);
  twist.rate_rad_per_m = 2.5;
  TaperWarp taper;
  taper.axis = Eigen::Vector3d(0, 1, 1);
  taper.rate_per_m = 0.8;
  StretchWarp global;
  global.axes = AxisAngle(30, Eigen::Vector3d(0, 0, 1));
  global.scale = Eigen::Vector3d(2.0, 0.5, 1.2);
  StretchWarp local = global;
  local.inner_radius_m = 0.1;
  local.outer_radius_m = 0.6;
  return {{"rigid", rigid},           {"affine", affine},
          {"sinusoidal", sine},       {"bend", bend},
          {"twist", twist},           {"taper", taper},
          {"stretch global", global}, {"stretch local", local},
          {"lattice", TestLattice()}, {"skinning", TestSkinning()}};
}

Eigen::Matrix3d CentralDifferences(const Warp& w, const Eigen::Vector3d& p, double h) {
  Eigen::Matrix3d j;
  for (int c = 0; c < 3; ++c) {
    const Eigen::Vector3d e = h * Eigen::Vector3d::Unit(c);
    j.col(c) = (w.Evaluate(p + e) - w.Evaluate(p - e)) / (2 * h);
  }
  return j;
}

std::vector<Eigen::Vector3d> RandomPoints(int n, double half, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> d(-half, half);
  std::vector<Eigen::Vector3d> p(n);
  for (auto& x : p) x = Eigen::Vector3d(d(rng), d(rng), d(rng));
  return p;
}

// Exact Jacobian against central differences (h = 1e-6 m) on 500 points in [-0.45, 0.45]³.
// The difference quotient errs by about h² |Ψ'''| + 1e-16 |Ψ| / h, ~1e-10 here; where a warp
// is only C¹ (stretch fade radii, skinning segment ends, the lattice box) by O(h) at a few points.
// Bound: 1e-7 relative to max(1, |J|).
TEST(Warp, ExactJacobianMatchesCentralDifferences) {
  for (const auto& [name, step] : AllWarps()) {
    const Warp w({step});
    double worst = 0;
    for (const auto& p : RandomPoints(500, 0.45, 11)) {
      const Eigen::Matrix3d exact = w.Jacobian(p);
      const Eigen::Matrix3d numeric = CentralDifferences(w, p, 1e-6);
      worst = std::max(worst, (exact - numeric).cwiseAbs().maxCoeff() /
                                  std::max(1.0, exact.cwiseAbs().maxCoeff()));
    }
    std::printf("jacobian %-15s max relative error %.2e\n", name, worst);
    EXPECT_LT(worst, 1e-7) << name;
  }
}

// The exact Jacobian is the derivative of Evaluate itself: automatic differentiation with Ceres
// jets through the same template agrees to rounding (1e-12).
TEST(Warp, ExactJacobianMatchesJets) {
  using Jet = ceres::Jet<double, 3>;
  for (const auto& [name, step] : AllWarps()) {
    const Warp w({step});
    double worst = 0;
    for (const auto& p : RandomPoints(200, 0.45, 12)) {
      Vec3T<Jet> x;
      for (int c = 0; c < 3; ++c) x[c] = Jet(p[c], c);
      const Vec3T<Jet> y = w.Evaluate<Jet>(x);
      Eigen::Matrix3d auto_j;
      for (int r = 0; r < 3; ++r) auto_j.row(r) = y[r].v.transpose();
      worst = std::max(worst, (auto_j - w.Jacobian(p)).cwiseAbs().maxCoeff());
      EXPECT_LT((w.Evaluate(p) - Eigen::Vector3d(y[0].a, y[1].a, y[2].a)).norm(), 1e-15);
    }
    std::printf("jets     %-15s max error %.2e\n", name, worst);
    EXPECT_LT(worst, 1e-12) << name;
  }
}

TEST(Warp, NeutralParametersAreTheIdentity) {
  const std::vector<WarpStep> neutral = {RigidWarp{}, AffineWarp{}, SinusoidalWarp{}, BendWarp{},
                                         TwistWarp{}, TaperWarp{},  StretchWarp{}};
  for (const auto& step : neutral) {
    const Warp w({step});
    for (const auto& p : RandomPoints(50, 1.0, 3)) {
      EXPECT_LT((w.Evaluate(p) - p).norm(), 1e-15) << WarpTypeName(step);
      EXPECT_LT((w.Jacobian(p) - Eigen::Matrix3d::Identity()).norm(), 1e-15);
    }
  }
  LatticeWarp rest = TestLattice();
  for (auto& d : rest.displacements_m) d.setZero();
  const Warp lattice({rest});
  for (const auto& p : RandomPoints(50, 1.0, 4)) EXPECT_LT((lattice.Evaluate(p) - p).norm(), 1e-15);
}

// Determinants the header promises: bend 1 − κh, twist 1, taper f².
TEST(Warp, Determinants) {
  const auto warps = AllWarps();
  const BendWarp& bend = std::get<BendWarp>(warps[3].step);
  const TaperWarp& taper = std::get<TaperWarp>(warps[5].step);
  const Warp b({bend}), tw({warps[4].step}), ta({taper});
  const BendWarp prepared = [&] {
    BendWarp x = bend;
    x.Prepare();
    return x;
  }();
  const Eigen::Vector3d taper_axis = taper.axis.normalized();
  for (const auto& p : RandomPoints(100, 0.45, 5)) {
    const double h = prepared.toward.dot(p - prepared.center_m);
    EXPECT_NEAR(b.Jacobian(p).determinant(), 1 - bend.curvature_rad_per_m * h, 1e-12);
    EXPECT_NEAR(tw.Jacobian(p).determinant(), 1.0, 1e-12);
    const double f = 1 + taper.rate_per_m * taper_axis.dot(p);
    EXPECT_NEAR(ta.Jacobian(p).determinant(), f * f, 1e-12);
  }
}

// Lifting an arm: a point by the arm turns with it, a point by the torso stays.
TEST(Warp, SkinningLiftsTheArm) {
  const Warp w({TestSkinning()});
  const Eigen::Vector3d shoulder(0.1, 0, 0.4);
  const Eigen::Matrix3d lift = AxisAngle(-60, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d hand(0.38, 0.01, 0.41), hip(0.0, 0.02, 0.05);
  const Eigen::Vector3d expect_hand = shoulder + lift * (hand - shoulder);
  EXPECT_LT((w.Evaluate(hand) - expect_hand).norm(), 1e-6);
  EXPECT_LT((w.Evaluate(hip) - hip).norm(), 1e-9);
  EXPECT_LT((w.Jacobian(hand) - lift).norm(), 1e-4);
  // Lifted by 60° about y, the hand rises: z grows by about 0.28 sin 60°.
  EXPECT_GT(w.Evaluate(hand).z(), 0.6);
}

// Far from every bone the softmax weights still sum to one: no 0/0.
TEST(Warp, SkinningFarFromBonesIsFinite) {
  const Warp w({TestSkinning()});
  const Eigen::Vector3d far(50, -40, 30);
  EXPECT_TRUE(w.Evaluate(far).allFinite());
  EXPECT_TRUE(w.Jacobian(far).allFinite());
}

TEST(Warp, CompositionFollowsTheChainRule) {
  const auto all = AllWarps();
  std::vector<WarpStep> steps;
  for (const auto& [name, step] : all) steps.push_back(step);
  const Warp stack(steps);
  double worst = 0;
  for (const auto& p : RandomPoints(200, 0.4, 6)) {
    Eigen::Vector3d x = p;
    Eigen::Matrix3d j = Eigen::Matrix3d::Identity();
    for (const auto& step : steps) {
      const Warp one({step});
      j = one.Jacobian(x) * j;
      x = one.Evaluate(x);
    }
    EXPECT_LT((stack.Evaluate(p) - x).norm(), 1e-14);
    EXPECT_LT((stack.Jacobian(p) - j).norm(), 1e-12 * j.norm());
    const Eigen::Matrix3d numeric = CentralDifferences(stack, p, 1e-6);
    worst = std::max(worst, (stack.Jacobian(p) - numeric).cwiseAbs().maxCoeff() /
                                std::max(1.0, j.cwiseAbs().maxCoeff()));
  }
  std::printf("jacobian stack of 10 max relative error %.2e\n", worst);
  EXPECT_LT(worst, 1e-6);
}

TEST(Warp, BatchEvaluationEqualsPointwise) {
  std::vector<WarpStep> steps;
  for (const auto& [name, step] : AllWarps()) steps.push_back(step);
  const Warp stack(steps);
  auto points = RandomPoints(300, 0.4, 8);
  const auto original = points;
  stack.EvaluateInPlace(points);
  for (size_t i = 0; i < points.size(); ++i) EXPECT_EQ(points[i], stack.Evaluate(original[i])) << i;
}

// ---------------------------------------------------------------------------------------------
// Keys over time.

KeyedWarp SineKeys(Interpolation interpolation) {
  KeyedWarp k;
  k.interpolation = interpolation;
  k.times_s = {0.0, 1.0, 1.5, 3.0};
  for (double a : {0.0, 0.02, -0.01, 0.03}) {
    SinusoidalWarp s;
    s.amplitude_m = a;
    s.wavelength_m = 0.25;
    k.keys.push_back(s);
  }
  return k;
}

double Amplitude(const Warp& w) { return std::get<SinusoidalWarp>(w.steps()[0]).amplitude_m; }

TEST(WarpStack, KeysAreHitExactlyAndHeldOutside) {
  for (auto interp :
       {Interpolation::kLinear, Interpolation::kSmoothstep, Interpolation::kCatmullRom}) {
    WarpStack stack;
    const KeyedWarp keys = SineKeys(interp);
    stack.Add(keys);
    for (size_t i = 0; i < keys.times_s.size(); ++i)
      EXPECT_NEAR(Amplitude(stack.At(keys.times_s[i])),
                  std::get<SinusoidalWarp>(keys.keys[i]).amplitude_m, 1e-15);
    EXPECT_EQ(Amplitude(stack.At(-5.0)), 0.0);
    EXPECT_EQ(Amplitude(stack.At(9.0)), 0.03);
  }
}

// C⁰ everywhere; at an interior key the one-sided slopes agree for Catmull-Rom (C¹), are both
// zero for smoothstep, and differ for linear (a test that linear really is piecewise).
TEST(WarpStack, ContinuityAtKeys) {
  const double d = 1e-6;
  for (auto interp :
       {Interpolation::kLinear, Interpolation::kSmoothstep, Interpolation::kCatmullRom}) {
    WarpStack stack;
    stack.Add(SineKeys(interp));
    for (double t : {1.0, 1.5}) {
      const double a = Amplitude(stack.At(t));
      const double left = (a - Amplitude(stack.At(t - d))) / d;
      const double right = (Amplitude(stack.At(t + d)) - a) / d;
      EXPECT_LT(std::abs(Amplitude(stack.At(t - d)) - a), 1e-6 * 0.1);
      EXPECT_LT(std::abs(Amplitude(stack.At(t + d)) - a), 1e-6 * 0.1);
      if (interp == Interpolation::kCatmullRom) {
        EXPECT_NEAR(left, right, 1e-4);
      }
      if (interp == Interpolation::kSmoothstep) {
        EXPECT_NEAR(left, 0, 1e-4);
        EXPECT_NEAR(right, 0, 1e-4);
      }
      if (interp == Interpolation::kLinear) {
        EXPECT_GT(std::abs(left - right), 0.01);
      }
    }
  }
}

// Catmull-Rom in the Barry-Goldman form with the key times reproduces motion linear in time,
// even for uneven key spacing.
TEST(WarpStack, CatmullRomReproducesLinearMotion) {
  KeyedWarp k;
  k.interpolation = Interpolation::kCatmullRom;
  k.times_s = {0.0, 0.3, 1.0, 2.5};
  for (double t : k.times_s) {
    TwistWarp w;
    w.rate_rad_per_m = 2.0 * t;
    k.keys.push_back(w);
  }
  WarpStack stack;
  stack.Add(k);
  for (double t = 0; t <= 2.5; t += 0.05)
    EXPECT_NEAR(std::get<TwistWarp>(stack.At(t).steps()[0]).rate_rad_per_m, 2.0 * t, 1e-12);
}

TEST(WarpStack, RotationsAreSlerped) {
  KeyedWarp k;
  k.times_s = {0.0, 2.0};
  RigidWarp a, b;
  b.rotation = AxisAngle(90, Eigen::Vector3d::UnitZ());
  k.keys = {a, b};
  WarpStack stack;
  stack.Add(k);
  const Warp half = stack.At(1.0);
  const Eigen::Vector3d x = half.Evaluate(Eigen::Vector3d(1, 0, 0));
  EXPECT_NEAR(std::atan2(x.y(), x.x()), std::numbers::pi / 4, 1e-12);
  EXPECT_NEAR(x.norm(), 1.0, 1e-12);
  // Catmull-Rom on rotations with evenly spaced keys about one axis turns at constant rate.
  k.interpolation = Interpolation::kCatmullRom;
  k.times_s = {0.0, 1.0, 2.0};
  k.keys = {a, b, b};
  k.keys[1] = [] {
    RigidWarp r;
    r.rotation = AxisAngle(60, Eigen::Vector3d::UnitZ());
    return r;
  }();
  k.keys[2] = [] {
    RigidWarp r;
    r.rotation = AxisAngle(120, Eigen::Vector3d::UnitZ());
    return r;
  }();
  WarpStack cr;
  cr.Add(k);
  for (double t = 0; t <= 2.0; t += 0.125) {
    const Eigen::Vector3d y = cr.At(t).Evaluate(Eigen::Vector3d(1, 0, 0));
    EXPECT_NEAR(std::atan2(y.y(), y.x()), 60.0 * t * std::numbers::pi / 180, 1e-9) << t;
  }
}

// A lattice and a skinning warp keyed over time: interpolated structures keep their sizes.
TEST(WarpStack, StructuredWarpsInterpolate) {
  KeyedWarp k;
  k.times_s = {0.0, 1.0};
  LatticeWarp rest = TestLattice();
  for (auto& d : rest.displacements_m) d.setZero();
  k.keys = {rest, TestLattice()};
  WarpStack stack;
  stack.Add(k);
  const Eigen::Vector3d p(0.1, -0.2, 0.05);
  const Eigen::Vector3d full = Warp({TestLattice()}).Evaluate(p);
  // The FFD is linear in its displacements, so halfway in time is halfway in space.
  EXPECT_LT((stack.At(0.5).Evaluate(p) - (p + 0.5 * (full - p))).norm(), 1e-15);

  KeyedWarp s;
  s.times_s = {0.0, 1.0};
  SkinningWarp unposed = TestSkinning();
  unposed.bones[1].object_from_bone = unposed.bones[1].acq_from_bone;
  s.keys = {unposed, TestSkinning()};
  WarpStack skin;
  skin.Add(s);
  const Eigen::Vector3d hand(0.38, 0.0, 0.4), shoulder(0.1, 0, 0.4);
  const Eigen::Vector3d mid = skin.At(0.5).Evaluate(hand);
  const Eigen::Vector3d expect =
      shoulder + AxisAngle(-30, Eigen::Vector3d::UnitY()).toRotationMatrix() * (hand - shoulder);
  EXPECT_LT((mid - expect).norm(), 1e-6);
}

TEST(WarpStack, CheckRejectsBadLayers) {
  KeyedWarp k = SineKeys(Interpolation::kLinear);
  EXPECT_EQ(CheckKeyedWarp(k), "");
  KeyedWarp unsorted = k;
  unsorted.times_s[2] = 0.5;
  EXPECT_NE(CheckKeyedWarp(unsorted), "");
  KeyedWarp mixed = k;
  mixed.keys[1] = TwistWarp{};
  EXPECT_NE(CheckKeyedWarp(mixed), "");
  KeyedWarp flipped = k;
  std::get<SinusoidalWarp>(flipped.keys[1]).along_axis = -Eigen::Vector3d::UnitZ();
  EXPECT_NE(CheckKeyedWarp(flipped), "");
  KeyedWarp bad_wavelength = k;
  std::get<SinusoidalWarp>(bad_wavelength.keys[0]).wavelength_m = 0;
  EXPECT_NE(CheckKeyedWarp(bad_wavelength), "");
}

// ---------------------------------------------------------------------------------------------
// YAML.

const char* kAllTypes = R"(warps:
  - type: rigid
    rotation_axis: [0, 0, 1]
    rotation_deg: 30
    translation_m: [0.1, 0, 0]
  - type: affine
    matrix: [1, 0.2, 0, 0, 1, 0, 0, 0, 1]
  - type: sinusoidal
    amplitude_m: 0.01
    wavelength_m: 0.2
    phase_deg: 90
  - type: bend
    angle_deg_per_m: 45
  - type: twist
    interpolation: catmull_rom
    keys:
      - {time_s: 0, angle_deg_per_m: 0}
      - {time_s: 1, angle_deg_per_m: 90, axis: [0, 0.1, 1]}
      - {time_s: 2}
  - type: taper
    rate_per_m: 0.5
  - type: stretch
    scale: [2, 1, 1]
    inner_radius_m: 0.1
    outer_radius_m: 0.3
  - type: lattice
    origin_m: [-1, -1, -1]
    size_m: [2, 2, 2]
    divisions: [1, 1, 1]
    displacements_m: [[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0.1]]
  - type: skinning
    keys:
      - time_s: 0
        bones:
          - {name: torso, length_m: 0.4, falloff_m: 0.1, rest: {translation_m: [0, 0, 0]}}
          - name: arm
            length_m: 0.3
            falloff_m: 0.1
            rest: {rotation_axis: [0, 1, 0], rotation_deg: 90, translation_m: [0.1, 0, 0.4]}
      - time_s: 1
        bones:
          - {}
          - posed: {rotation_axis: [0, 1, 0], rotation_deg: 30, translation_m: [0.1, 0, 0.4]}
)";

TEST(WarpYaml, ParsesEveryType) {
  const WarpStack stack = LoadWarpStackFromString(kAllTypes, "anim.yaml");
  ASSERT_EQ(stack.size(), 9u);
  const Warp w = stack.At(0.5);
  ASSERT_EQ(w.steps().size(), 9u);
  EXPECT_STREQ(WarpTypeName(w.steps()[8]), "skinning");
  const auto& rigid = std::get<RigidWarp>(w.steps()[0]);
  EXPECT_NEAR(Eigen::AngleAxisd(rigid.rotation).angle(), 30 * std::numbers::pi / 180, 1e-12);
  EXPECT_NEAR(std::get<SinusoidalWarp>(w.steps()[2]).phase_rad, std::numbers::pi / 2, 1e-12);
  EXPECT_NEAR(std::get<AffineWarp>(w.steps()[1]).matrix(0, 1), 0.2, 0);
  // The third twist key left its rate out and kept 90°/m; its axis kept the second key's.
  const auto& twist_layer = stack.layer(4);
  EXPECT_NEAR(std::get<TwistWarp>(twist_layer.keys[2]).rate_rad_per_m, std::numbers::pi / 2, 1e-12);
  EXPECT_EQ(twist_layer.interpolation, Interpolation::kCatmullRom);
  const auto& skin = std::get<SkinningWarp>(stack.layer(8).keys[1]);
  EXPECT_NEAR(skin.bones[1].length_m, 0.3, 0);
  EXPECT_NEAR(Eigen::AngleAxisd(skin.bones[1].object_from_bone.rotation).angle(),
              30 * std::numbers::pi / 180, 1e-12);
  const Eigen::Vector3d p(0.1, 0.2, 0.3);
  EXPECT_TRUE(w.Evaluate(p).allFinite());
}

// WarpStepToYaml writes a layer that ParseWarpStack reads back to the same warp: every type, at
// points around the lattice and the bones.
TEST(WarpYaml, EveryTypeWritesAndReadsBack) {
  const Warp w = LoadWarpStackFromString(kAllTypes, "anim.yaml").At(0.5);
  std::string doc = "warps:\n";
  for (const WarpStep& s : w.steps()) doc += "  - " + WarpStepToYaml(s) + "\n";
  const Warp back = LoadWarpStackFromString(doc, "written.yaml").At(0);
  ASSERT_EQ(back.steps().size(), w.steps().size()) << doc;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (size_t i = 0; i < w.steps().size(); ++i) {
    const Warp one({w.steps()[i]}), one_back({back.steps()[i]});
    for (int k = 0; k < 50; ++k) {
      const Eigen::Vector3d p(u(rng), u(rng), u(rng) + 0.3);
      EXPECT_LT((one.Evaluate(p) - one_back.Evaluate(p)).norm(), 1e-12)
          << WarpTypeName(w.steps()[i]) << " at " << p.transpose() << "\n"
          << doc;
    }
  }
}

// WarpAmount: 1 is the step, 0 the identity, and in between the parameters scale (a half bend
// is a bend of half the curvature).
TEST(WarpAmount, OneIsTheStepZeroTheIdentity) {
  const WarpStack stack = LoadWarpStackFromString(kAllTypes, "anim.yaml");
  const Warp w = stack.At(0.5);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (const WarpStep& s : w.steps()) {
    const Warp full({WarpAmount(s, 1)}), none({WarpAmount(s, 0)}), step({s});
    for (int k = 0; k < 20; ++k) {
      const Eigen::Vector3d p(u(rng), u(rng), u(rng) + 0.3);
      EXPECT_LT((full.Evaluate(p) - step.Evaluate(p)).norm(), 1e-12) << WarpTypeName(s);
      EXPECT_LT((none.Evaluate(p) - p).norm(), 1e-12) << WarpTypeName(s);
    }
  }
  BendWarp bend;
  bend.curvature_rad_per_m = 2;
  EXPECT_EQ(std::get<BendWarp>(WarpAmount(bend, 0.5)).curvature_rad_per_m, 1);
  StretchWarp stretch;
  stretch.scale = {4, 1, 0.25};
  EXPECT_LT(
      (std::get<StretchWarp>(WarpAmount(stretch, 0.5)).scale - Eigen::Vector3d(2, 1, 0.5)).norm(),
      1e-15);
  // The stack: all amounts 1 is At(t) itself, bit for bit.
  const std::vector<double> ones(stack.size(), 1.0);
  const Eigen::Vector3d p(0.1, -0.2, 0.35);
  EXPECT_EQ(stack.At(0.5, ones).Evaluate(p), w.Evaluate(p));
  std::vector<double> half(stack.size(), 1.0);
  half[3] = 0.5;  // the bend
  const Warp halved = stack.At(0.5, half);
  EXPECT_EQ(std::get<BendWarp>(halved.steps()[3]).curvature_rad_per_m,
            0.5 * std::get<BendWarp>(w.steps()[3]).curvature_rad_per_m);
}

// Each bad document fails with an InputError naming the key path and line.
TEST(WarpYaml, ErrorsNameKeyAndLine) {
  struct Case {
    const char* text;
    const char* field;
    int line;
    const char* says;
  };
  const Case cases[] = {
      {"warps:\n  - type: twist\n    angle_deg_per_m: 10\n    axes: [0, 0, 1]\n", "warps[0].axes",
       4, "unknown key"},
      {"warps:\n  - type: twist\n    angle_deg_per_m: fast\n", "warps[0].angle_deg_per_m", 3,
       "expected a number"},
      {"warps:\n  - type: twist\n    angle_deg_per_m: 1\n    center_m: [0, 0]\n",
       "warps[0].center_m", 4, "list of 3 numbers"},
      {"warps:\n  - type: twist\n    axis: [0, 0, 1]\n", "warps[0].angle_deg_per_m", 2,
       "required key is missing"},
      {"warps:\n  - type: wobble\n", "warps[0].type", 2, "expected one of"},
      {"warps:\n  - type: sinusoidal\n    amplitude_m: 0.1\n    wavelength_m: -1\n",
       "warps[0].wavelength_m", 4, "positive"},
      {"warps:\n  - type: twist\n    interpolation: cubic\n    angle_deg_per_m: 1\n",
       "warps[0].interpolation", 3, "catmull_rom"},
      {"warps:\n  - type: twist\n    keys:\n      - {time_s: 1, angle_deg_per_m: 0}\n"
       "      - {time_s: 1, angle_deg_per_m: 5}\n",
       "warps[0].keys[1].time_s", 5, "after the previous key"},
      {"warps:\n  - type: twist\n    keys:\n      - {time_s: 0, angle_deg_per_m: 0}\n"
       "      - {time_s: 1, angle_deg_per_m: 5, axis: [0, 0, -1]}\n",
       "warps[0].keys", 4, "90 degrees"},
      {"warps:\n  - type: lattice\n    origin_m: [0, 0, 0]\n    size_m: [1, 1, 1]\n"
       "    divisions: [1, 1, 1]\n    displacements_m: [[0, 0, 0]]\n",
       "warps[0].displacements_m", 6, "list of 8"},
      {"warps:\n  - type: lattice\n    origin_m: [0, 0, 0]\n    size_m: [1, 1, 1]\n"
       "    divisions: [1, 1, 40]\n    displacements_m: []\n",
       "warps[0].divisions", 5, "1..15"},
      {"warps:\n  - type: skinning\n    keys:\n      - time_s: 0\n        bones:\n"
       "          - {length_m: 1, falloff_m: 0.1, rest: {}}\n      - time_s: 1\n"
       "        bones: [{}, {}]\n",
       "warps[0].keys[1].bones", 8, "expected 1 bones"},
      {"warps:\n  - type: skinning\n    bones:\n      - {length_m: 1, falloff_m: 0.1, rest: "
       "{rotation_degs: 4}}\n",
       "warps[0].bones[0].rest.rotation_degs", 4, "unknown key"},
      {"warps:\n  - type: bend\n    angle_deg_per_m: 3\n    toward: [0, 0, 2]\n", "warps[0].toward",
       4, "parallel"},
      {"warp:\n  - type: bend\n", "warp", 1, "did you mean \"warps\"?"},
  };
  for (const Case& c : cases) {
    try {
      LoadWarpStackFromString(c.text, "anim.yaml");
      ADD_FAILURE() << "no error for:\n" << c.text;
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), "anim.yaml");
      EXPECT_EQ(e.field(), c.field) << e.what();
      EXPECT_EQ(e.line(), c.line) << e.what();
      EXPECT_NE(std::string(e.what()).find(c.says), std::string::npos) << e.what();
    }
  }
}

TEST(WarpYaml, LoadsFromAFile) {
  const std::string path = std::string(SRF_BINARY_DIR) + "/warp_test_stack.yaml";
  {
    FILE* f = std::fopen(path.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs("warps:\n  - type: taper\n    rate_per_m: 0.5\n", f);
    std::fclose(f);
  }
  EXPECT_EQ(LoadWarpStack(path).size(), 1u);
  EXPECT_THROW(LoadWarpStack(path + ".missing"), InputError);
}

// ---------------------------------------------------------------------------------------------
// The shading-frame rotation of the simulator's truth (core/shading_frame.h).

Eigen::Matrix3d Frame(const Eigen::Vector3d& n) {
  Eigen::Vector3d u, v;
  TangentFrame(n, &u, &v);
  Eigen::Matrix3d r;
  r << u, v, n;
  return r;
}

TEST(ShadingFrame, RigidJacobianGivesItsInverse) {
  const Eigen::Matrix3d r = AxisAngle(123, Eigen::Vector3d(1, -1, 2)).toRotationMatrix();
  for (const Eigen::Vector3d& n : {Eigen::Vector3d(0, 0, -1), Eigen::Vector3d(0, 0, 1),
                                   Eigen::Vector3d(1, 2, -3).normalized()}) {
    Eigen::Matrix3d l;
    EXPECT_EQ(ShadingRotationFromJacobian(r, Frame(n), &l), FrameFallback::kNone);
    EXPECT_LT((l - r.transpose()).norm(), 1e-14);
  }
}

TEST(ShadingFrame, DegenerateJacobiansGiveRotations) {
  const Eigen::Matrix3d r0 = Frame(Eigen::Vector3d(0, 0, 1));
  struct Case {
    Eigen::Matrix3d j;
    FrameFallback expect;
  };
  Eigen::Matrix3d fold;
  fold << 1, -1, 0, 0, 0, 0, 0, 0, 1;
  const Case cases[] = {
      {Eigen::Vector3d(1, 1, -1).asDiagonal(), FrameFallback::kMirrored},
      {Eigen::Vector3d(1, 0, 1).asDiagonal(), FrameFallback::kCollapsed},
      {Eigen::Matrix3d::Zero(), FrameFallback::kCollapsed},
      {fold, FrameFallback::kFolded},
      {Eigen::Matrix3d::Constant(NAN), FrameFallback::kNonFinite},
  };
  for (const Case& c : cases) {
    Eigen::Matrix3d l;
    EXPECT_EQ(ShadingRotationFromJacobian(c.j, r0, &l), c.expect) << FrameFallbackName(c.expect);
    EXPECT_TRUE(l.allFinite());
    EXPECT_LT((l.transpose() * l - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(l.determinant(), 1.0, 1e-12);
  }
}

}  // namespace
}  // namespace srf

namespace srf {
namespace {

// Found by the warp fuzzer: a YAML complex key must be an input error, not a yaml-cpp exception.
TEST(WarpYaml, ComplexKeyIsAnInputError) {
  try {
    LoadWarpStackFromString(
        "warps:\n  - type: twist\n    angle_deg_per_m: 1\n    ? [a, b]\n    : 1\n", "w.yaml");
    ADD_FAILURE() << "accepted a complex key";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("plain key"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace srf
