// Glass and translucent materials in the tracer against closed forms (sim/tracer.h,
// sim/material.h): the Fresnel reflectance at normal incidence, a glass slab's reflected and
// transmitted radiance with its internal reflections and absorption, the shadow through a slab, and
// a translucent sheet lit from behind.

#include <array>
#include <cmath>
#include <iostream>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/yaml_map.h"
#include "sim/tracer.h"
#include "tests/sim/surface_maps.h"

namespace srf::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

Scene SceneOf(const std::string& yaml) {
  return ParseScene(YamlMap::LoadString(yaml, "t.yaml"), "t.yaml", ".");
}

// A slab 0.02 m thick, 0.2 m wide, in the plane z = 0 (faces at z = +-0.01), of glass with index
// 1.5 and absorption sigma per metre (one number or [r, g, b]).
Scene Slab(const std::string& sigma) {
  return SceneOf(fmt::format(R"(scene: {{name: slab, backdrop_radiance: 0, lamp_intensity: 1}}
parts:
  - name: slab
    shapes: [{{type: box, size_m: [0.2, 0.2, 0.02]}}]
    material: {{dielectric: {{ior: 1.5, absorption_per_m: {}}}}}
)",
                             sigma));
}

TracerOptions OneSample() {
  TracerOptions opt;
  opt.samples_per_pixel = 1;  // the pixel centre
  return opt;
}

// A narrow camera 1 m above the origin looking down -z: every pixel within 0.3 degrees of normal
// incidence.
CameraIntrinsics Narrow() { return CameraIntrinsics::Pinhole(9, 9, 2000, 2000, 4, 4); }
Rigid3d Above() { return Rigid3d::LookAt({0, 0, 1}, {0, 0, 0}, Eigen::Vector3d::UnitY()); }

ViewGeometry TraceAbove(const Tracer& tracer) {
  ViewGeometry view;
  tracer.TraceView(Narrow(), Above(), &view);
  return view;
}

double Centre(const std::vector<float>& rgb, int channel = 0) {
  return rgb[3 * (4 * 9 + 4) + channel];
}

// F at normal incidence for n = 1.5: ((n - 1) / (n + 1))^2 = 0.04.
constexpr double kF = 0.04;

TEST(Glass, FresnelMatchesItsClosedForms) {
  EXPECT_NEAR(FresnelDielectric(1, 1, 1.5), kF, 1e-15);
  EXPECT_NEAR(FresnelDielectric(1, 1.5, 1), kF, 1e-15);
  // At Brewster's angle r_p vanishes: F = r_s^2 / 2 with r_s = cos(2 theta_B).
  const double tb = std::atan(1.5), cos_t = std::cos(kPi / 2 - tb);
  double got_cos_t;
  EXPECT_NEAR(FresnelDielectric(std::cos(tb), 1, 1.5, &got_cos_t),
              0.5 * std::pow(std::cos(2 * tb), 2), 1e-12);
  EXPECT_NEAR(got_cos_t, cos_t, 1e-12);
  // Beyond the critical angle asin(1/1.5) inside glass: total internal reflection.
  EXPECT_EQ(FresnelDielectric(std::cos(std::asin(1 / 1.5) + 1e-6), 1.5, 1), 1.0);
  EXPECT_LT(FresnelDielectric(std::cos(std::asin(1 / 1.5) - 1e-3), 1.5, 1), 1.0);
  // Grazing: everything is reflected.
  EXPECT_NEAR(FresnelDielectric(1e-9, 1, 1.5), 1.0, 1e-6);
}

// Reflection of a lamp in the slab: a lamp sphere at the camera, seen by the chains' escapes.
double ReflectedLamp(const std::string& sigma) {
  const Scene scene = Slab(sigma);
  TracerOptions opt = OneSample();
  opt.lamp_radius_m = 0.05;
  const Tracer tracer(scene, opt);
  const ViewGeometry view = TraceAbove(tracer);
  std::vector<float> rgb(9 * 9 * 3, 0.f);
  tracer.ShadeLamp(view, {0, 0, 1}, Eigen::Vector3f::Ones(), rgb.data());
  return Centre(rgb) / (1 / (kPi * 0.05 * 0.05));  // radiance over the lamp's
}

TEST(Glass, ReflectanceAtNormalIncidenceMatchesFresnel) {
  // A slab that absorbs everything that enters it reflects F; a clear one 2F / (1 + F), its
  // two faces and every internal reflection between them.
  const double opaque = ReflectedLamp("5000"), clear = ReflectedLamp("0");
  std::cout << "[ figure ] reflectance at normal incidence: absorbing slab " << opaque
            << " (closed form " << kF << "), clear slab " << clear << " (" << 2 * kF / (1 + kF)
            << ")\n";
  EXPECT_NEAR(opaque, kF, 0.005 * kF);
  EXPECT_NEAR(clear, 2 * kF / (1 + kF), 0.005 * 2 * kF / (1 + kF));
}

TEST(Glass, SlabTransmitsItsClosedForm) {
  // Seen through the slab, the backlit plate: T = (1 - F)^2 tau / (1 - F^2 tau^2) with
  // tau = exp(-sigma d) per channel; the reflected rays go back up and see the (black) room.
  const Scene scene = Slab("[0, 20, 80]");
  const Tracer tracer(scene, OneSample());
  const ViewGeometry view = TraceAbove(tracer);
  std::vector<float> rgb(9 * 9 * 3, 0.f);
  BacklightPlate plate;
  plate.room_radiance = Eigen::Vector3f::Zero();
  tracer.AddBackground(view, Eigen::Vector3f::Constant(2.f), rgb.data(), &plate);
  for (int c = 0; c < 3; ++c) {
    const double tau = std::exp(-std::array<double, 3>{0, 20, 80}[c] * 0.02);
    const double want = 2 * (1 - kF) * (1 - kF) * tau / (1 - kF * kF * tau * tau);
    std::cout << "[ figure ] slab transmission, channel " << c << ": " << Centre(rgb, c) / 2
              << " (closed form " << want / 2 << ")\n";
    EXPECT_NEAR(Centre(rgb, c), want, 0.005 * want);
  }
  // Without the plate the backdrop is all around: reflected and transmitted light add up to
  // everything for the clear channel.
  std::vector<float> all(9 * 9 * 3, 0.f);
  tracer.AddBackground(view, Eigen::Vector3f::Constant(2.f), all.data());
  EXPECT_NEAR(Centre(all, 0), 2.0, 0.005 * 2);
}

TEST(Glass, ShadowThroughASlabIsAttenuatedByFresnelAndAbsorption) {
  // A Lambert floor at z = -0.1, lit by a lamp straight above through the slab; the camera sees
  // the floor from the side, not through the glass. L = rho / pi * I / d^2 * (1 - F)^2 tau.
  const Scene scene = SceneOf(R"(scene: {name: shadow, backdrop_radiance: 0, lamp_intensity: 1}
parts:
  - name: slab
    shapes: [{type: box, size_m: [0.1, 0.1, 0.02]}]
    material: {dielectric: {ior: 1.5, absorption_per_m: 30}}
  - name: floor
    pose: {translation_m: [0, 0, -0.11]}
    shapes: [{type: box, size_m: [1, 1, 0.02]}]
    material: {diffuse: 0.5}
)");
  TracerOptions opt;
  opt.samples_per_pixel = 1;
  const Tracer tracer(scene, opt);
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(9, 9, 4000, 4000, 4, 4);
  ViewGeometry view;
  tracer.TraceView(cam, Rigid3d::LookAt({1, 0, 0.5}, {0, 0, -0.1}, Eigen::Vector3d::UnitZ()),
                   &view);
  std::vector<float> rgb(9 * 9 * 3, 0.f);
  tracer.ShadeLamp(view, {0, 0, 0.4}, Eigen::Vector3f::Ones(), rgb.data());
  const double want = 0.5 / kPi / (0.5 * 0.5) * (1 - kF) * (1 - kF) * std::exp(-30 * 0.02);
  std::cout << "[ figure ] floor under the slab: " << Centre(rgb) << " (closed form " << want
            << ")\n";
  EXPECT_NEAR(Centre(rgb), want, 0.005 * want);
}

TEST(Glass, TranslucentSheetLitFromBehind) {
  // A sheet 1 mm thick in z = 0, a lamp 0.3 m below it, the camera above: the sheet transmits
  // rho_t / pi * I cos / d^2 (cos = 1 at the centre, d from the lamp to the top face). Lit from
  // the camera's side it reflects rho_d / pi * I / d^2 instead.
  const Scene scene = SceneOf(R"(scene: {name: sheet, backdrop_radiance: 0, lamp_intensity: 1}
parts:
  - name: leaf
    shapes: [{type: box, size_m: [0.2, 0.2, 0.001]}]
    material: {diffuse: [0.1, 0.2, 0.05], transmission: [0.3, 0.6, 0.15]}
  - name: post
    pose: {translation_m: [0.3, 0, -0.1]}
    shapes: [{type: sphere, radius_m: 0.01}]
    material: {diffuse: 0.5}
)");
  const Tracer tracer(scene, OneSample());
  const ViewGeometry view = TraceAbove(tracer);
  std::vector<float> back(9 * 9 * 3, 0.f), front(9 * 9 * 3, 0.f);
  tracer.ShadeLamp(view, {0, 0, -0.3}, Eigen::Vector3f::Ones(), back.data());
  tracer.ShadeLamp(view, {0, 0, 0.3}, Eigen::Vector3f::Ones(), front.data());
  const double d_back = 0.3005, d_front = 0.2995;
  for (int c = 0; c < 3; ++c) {
    const double rho_t = std::array<double, 3>{0.3, 0.6, 0.15}[c];
    const double rho_d = std::array<double, 3>{0.1, 0.2, 0.05}[c];
    const double want_back = rho_t / kPi / (d_back * d_back);
    const double want_front = rho_d / kPi / (d_front * d_front);
    EXPECT_NEAR(Centre(back, c), want_back, 0.005 * want_back) << c;
    EXPECT_NEAR(Centre(front, c), want_front, 0.005 * want_front) << c;
  }
  std::cout << "[ figure ] translucent sheet lit from behind: " << Centre(back, 1)
            << " (closed form " << 0.6 / kPi / (d_back * d_back) << ")\n";
  // Another part behind the sheet gets no straight light through it: the sheet diffuses it.
  EXPECT_TRUE(tracer.Occluded({0, 0, -0.3}, {0, 0, 0.3}));
}

TEST(Glass, BacklitGlassSphereIsDarkAtItsRimAndBrightInside) {
  // The silhouette problem of Fig. 14: against the backlit plate a glass ball passes most of
  // the plate's light through its middle, while near its rim the rays refract (or reflect)
  // away from the plate and see the dark room.
  const Scene scene = SceneOf(R"(scene: {name: ball, backdrop_radiance: 0, lamp_intensity: 1}
parts:
  - name: ball
    shapes: [{type: sphere, radius_m: 0.05}]
    material: {dielectric: {ior: 1.5}}
)");
  TracerOptions opt;
  opt.samples_per_pixel = 1;
  const Tracer tracer(scene, opt);
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(101, 101, 600, 600, 50, 50);
  ViewGeometry view;
  tracer.TraceView(cam, Rigid3d::LookAt({0, -1, 0}, {0, 0, 0}, Eigen::Vector3d::UnitZ()), &view);
  std::vector<float> rgb(101 * 101 * 3, 0.f);
  BacklightPlate plate;
  plate.room_radiance = Eigen::Vector3f::Zero();
  tracer.AddBackground(view, Eigen::Vector3f::Ones(), rgb.data(), &plate);
  auto at = [&](int x) { return rgb[3 * (50 * 101 + x)]; };
  // The ball spans about 600 * 0.05 = 30 px of radius; its centre passes (1 - F)^2 and more.
  EXPECT_GT(at(50), 0.85);
  EXPECT_LT(at(50), 1.0);
  int dark = 0;
  for (int x = 50; x < 101; ++x) dark += view.alpha[50 * 101 + x] > 0.99f && at(x) < 0.2f;
  EXPECT_GT(dark, 3);      // a dark ring inside the silhouette
  EXPECT_EQ(at(0), 1.0f);  // the plate beside the ball
}

// A glass cup with a red ball standing on its inner floor: the mug of configs/scenes/mug.yaml
// in small.
const char kCup[] = R"(scene: {name: cup, backdrop_radiance: 0.05, lamp_intensity: 1}
parts:
  - name: glass
    pose: {translation_m: [0, 0, 0.05]}
    shapes: [{type: cup, radius_m: 0.04, inner_radius_m: 0.036, height_m: 0.1, floor_m: 0.008}]
    material: {dielectric: {ior: 1.5, absorption_per_m: [1, 2, 4]}}
  - name: ball
    pose: {translation_m: [0, 0, 0.028]}
    shapes: [{type: sphere, radius_m: 0.02}]
    material: {diffuse: [0.7, 0.1, 0.1], specular: {model: blinn_phong, ks: 0.2, exponent: 60}}
)";

TEST(Glass, CupHasItsClosedFormShape) {
  const Scene scene = SceneOf(kCup);
  TracerOptions opt;
  opt.samples_per_pixel = 4;
  const Tracer tracer(scene, opt);
  // Nearly orthographic views from above and from the side, 0.25 mm per pixel.
  const double f = 200 / 0.00025;
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(400, 400, f, f, 199.5, 199.5);
  auto area = [&](const Rigid3d& pose) {
    ViewGeometry view;
    tracer.TraceView(cam, pose, &view);
    double a = 0;
    for (size_t i = 0; i < view.NumSamples(); ++i)
      a += view.material[i] >= 0 ? 0.00025 * 0.00025 / view.spp : 0;
    return a;
  };
  const double top = area(Rigid3d::LookAt({0, 0, 200}, {0, 0, 0.05}, Eigen::Vector3d::UnitY()));
  const double side = area(Rigid3d::LookAt({200, 0, 0.05}, {0, 0, 0.05}, Eigen::Vector3d::UnitZ()));
  EXPECT_NEAR(top, kPi * 0.04 * 0.04,
              0.01 * kPi * 0.04 * 0.04);  // the rim, and inside it the floor and the ball
  EXPECT_NEAR(side, 0.08 * 0.1, 0.01 * 0.08 * 0.1);
  // Hollow: from the ball's top, the way up out of the cup is free; sideways the wall is in it.
  EXPECT_FALSE(tracer.Occluded({0, 0, 0.07}, {0, 0, 0.5}));
  EXPECT_TRUE(tracer.Occluded({0, 0, 0.07}, {0.5, 0, 0.07}));
  EXPECT_TRUE(tracer.Occluded({0.03, 0, 0.02}, {0.03, 0, -0.5}));  // the floor and bottom
}

TEST(Glass, RigidWarpOfGlassEqualsMovedCameraAndLamp) {
  // Warp invariance through the specular chains: the cup warped by a rigid W, seen from C with
  // lamp P (a sphere, as chains see it), equals the cup seen from C W with lamp W^-1 P. Both are
  // tessellated, so their glass bends rays through the same (moved) triangles.
  const Scene scene = SceneOf(kCup);
  const Rigid3d W(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.5, Eigen::Vector3d(1, -2, 2).normalized())),
      Eigen::Vector3d(0.02, 0.01, -0.03));
  const SurfaceMap identity = testing::IdentitySurfaceMap();
  const SurfaceMap rigid = testing::RigidSurfaceMap(W);
  TracerOptions opt;
  opt.samples_per_pixel = 1;
  opt.tessellation = 96;
  opt.lamp_radius_m = 0.03;
  const Tracer warped(scene, opt, &rigid);
  const Tracer plain(scene, opt, &identity);
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(80, 80, 300, 300, 39.5, 39.5);
  const Rigid3d C = Rigid3d::LookAt({0.35, 0.2, 0.25}, {0.0, 0.0, 0.04}, Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d P(0.3, -0.3, 0.5);
  ViewGeometry vw, vp;
  warped.TraceView(cam, C, &vw);
  plain.TraceView(cam, C * W, &vp);
  std::vector<float> a(80 * 80 * 3, 0.f), b(80 * 80 * 3, 0.f);
  warped.ShadeLamp(vw, P, Eigen::Vector3f::Ones(), a.data());
  plain.ShadeLamp(vp, W.Inverse() * P, Eigen::Vector3f::Ones(), b.data());
  warped.AddBackground(vw, Eigen::Vector3f::Constant(0.05f), a.data());
  plain.AddBackground(vp, Eigen::Vector3f::Constant(0.05f), b.data());
  ASSERT_GT(vw.chain.size(), 1000u);
  ASSERT_GT(vw.escapes.size(), 1000u);
  // Pixels whose chains differ (a ray grazing a triangle edge on one side only) are few.
  int differ = 0, lit = 0;
  for (size_t i = 0; i < vw.alpha.size(); ++i) {
    const double d = std::abs(a[3 * i] - b[3 * i]);
    differ += d > 1e-3 * std::max(1e-3f, b[3 * i]);
    lit += vw.alpha[i] > 0 && b[3 * i] > 0.06f;
  }
  std::cout << "[ figure ] rigid warp of glass: " << differ << " of " << vw.alpha.size()
            << " pixels differ by more than 0.1 %, " << lit << " lit pixels on the cup\n";
  EXPECT_GT(lit, 300);
  EXPECT_LT(differ, int(vw.alpha.size()) / 100);
}

}  // namespace
}  // namespace srf::sim
