#include "sim/tracer.h"

#include <array>
#include <cmath>
#include <iostream>

#include <gtest/gtest.h>

#include "core/parallel.h"
#include "core/warp.h"
#include "core/yaml_map.h"
#include "sim/warped_truth.h"
#include "tests/sim/surface_maps.h"

namespace srf::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

Scene SceneOf(const std::string& yaml) {
  return ParseScene(YamlMap::LoadString(yaml, "t.yaml"), "t.yaml", ".");
}

const char kSphere[] = R"(scene: {name: sphere, backdrop_radiance: 0, lamp_intensity: 1}
parts:
  - name: ball
    pose: {translation_m: [0.01, -0.005, 0.1]}
    shapes: [{type: sphere, radius_m: 0.05}]
    material: {diffuse: 0.6}
)";

CameraIntrinsics Distorted(int w, int h, double f) {
  CameraIntrinsics c = CameraIntrinsics::Pinhole(w, h, f, f, (w - 1) / 2.0, (h - 1) / 2.0);
  c.params[4] = -0.2;
  c.params[5] = 0.05;
  c.params[6] = 0.002;
  c.params[7] = -0.001;
  return c;
}

// Nearest t > 0 where o + t d meets the sphere |p - c| = r, or -1.
double HitSphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& c,
                 double r) {
  const Eigen::Vector3d oc = o - c;
  const double b = oc.dot(d), q = oc.squaredNorm() - r * r, disc = b * b - q;
  if (disc < 0) return -1;
  const double t = -b - std::sqrt(disc);
  return t > 0 ? t : -1;
}

TEST(Tracer, LambertSphereMatchesClosedForm) {
  const Scene scene = SceneOf(kSphere);
  TracerOptions opt;
  opt.samples_per_pixel = 1;  // the pixel centre, so every pixel has an exact closed form
  const Tracer tracer(scene, opt);
  const CameraIntrinsics cam = Distorted(96, 80, 160);
  const Rigid3d cam_from_acq =
      Rigid3d::LookAt({0.5, 0.05, 0.2}, {0, 0, 0.1}, Eigen::Vector3d::UnitZ());
  ViewGeometry view;
  tracer.TraceView(cam, cam_from_acq, &view);
  const Eigen::Vector3d lamp(0.6, 0.8, 0.9);
  std::vector<float> rgb(size_t(cam.width) * cam.height * 3, 0.f);
  tracer.ShadeLamp(view, lamp, Eigen::Vector3f::Ones(), rgb.data());

  const Eigen::Vector3d c(0.01, -0.005, 0.1), eye = cam_from_acq.Center();
  const Eigen::Matrix3d acq_from_cam = cam_from_acq.RotationMatrix().transpose();
  double worst = 0;
  int checked = 0, lit_zero = 0;
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const Eigen::Vector3d d = (acq_from_cam * cam.Unproject(Eigen::Vector2d(x, y))).normalized();
      const double t = HitSphere(eye, d, c, 0.05);
      const float got = rgb[3 * (size_t(y) * cam.width + x)];
      if (t < 0) {
        EXPECT_EQ(got, 0.f);
        continue;
      }
      const Eigen::Vector3d p = eye + t * d, n = (p - c).normalized();
      const Eigen::Vector3d l = lamp - p;
      const double cos_i = n.dot(l.normalized());
      // L = rho / pi * I cos(theta_i) / d^2 (a convex object never shadows itself).
      const double want = cos_i > 0 ? 0.6 / kPi * cos_i / l.squaredNorm() : 0.0;
      if (cos_i < 0.05) {
        lit_zero += cos_i <= 0 && got == 0.f;
        continue;  // the terminator, where a float position moves cos by more than 0.5%
      }
      worst = std::max(worst, std::abs(got - want) / want);
      ++checked;
    }
  std::cout << "[ figure ] Lambert sphere: " << checked << " pixels, max relative error "
            << 100 * worst << " %\n";
  EXPECT_GT(checked, 500);
  EXPECT_GT(lit_zero, 100);
  EXPECT_LT(worst, 0.005);
}

TEST(Tracer, LambertSphereUnderDirectionalLight) {
  // The issue's closed form: radiance albedo / pi * cos(theta) * E everywhere on the lit side.
  const Scene scene = SceneOf(kSphere);
  TracerOptions opt;
  opt.samples_per_pixel = 1;
  const Tracer tracer(scene, opt);
  const CameraIntrinsics cam = Distorted(64, 64, 120);
  const Rigid3d cam_from_acq =
      Rigid3d::LookAt({0.4, -0.2, 0.3}, {0, 0, 0.1}, Eigen::Vector3d::UnitZ());
  ViewGeometry view;
  tracer.TraceView(cam, cam_from_acq, &view);
  const Eigen::Vector3d l = Eigen::Vector3d(0.2, -0.5, 0.8).normalized();
  std::vector<float> rgb(64 * 64 * 3, 0.f);
  tracer.ShadeDirectional(view, l, Eigen::Vector3f::Constant(2.5f), rgb.data());
  const Eigen::Vector3d c(0.01, -0.005, 0.1), eye = cam_from_acq.Center();
  const Eigen::Matrix3d acq_from_cam = cam_from_acq.RotationMatrix().transpose();
  double worst = 0;
  int checked = 0;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      const Eigen::Vector3d d = (acq_from_cam * cam.Unproject(Eigen::Vector2d(x, y))).normalized();
      const double t = HitSphere(eye, d, c, 0.05);
      if (t < 0) continue;
      const double cos_i = ((eye + t * d - c).normalized()).dot(l);
      if (cos_i < 0.05) continue;
      const double want = 0.6 / kPi * cos_i * 2.5;
      worst = std::max(worst, std::abs(rgb[3 * (size_t(y) * 64 + x) + 1] - want) / want);
      ++checked;
    }
  EXPECT_GT(checked, 300);
  EXPECT_LT(worst, 0.005);
}

TEST(Tracer, ShadowedPointIsBlack) {
  const Scene scene = SceneOf(R"(scene: {name: shadow, backdrop_radiance: 0, lamp_intensity: 1}
parts:
  - name: floor
    pose: {translation_m: [0, 0, -0.01]}
    shapes: [{type: box, size_m: [0.4, 0.4, 0.02]}]
    material: {diffuse: 0.5}
  - name: blocker
    pose: {translation_m: [0, 0, 0.1]}
    shapes: [{type: torus, major_radius_m: 0.03, minor_radius_m: 0.012},
             {type: sphere, radius_m: 0.02}]
    material: {diffuse: 0.5}
)");
  TracerOptions opt;
  opt.samples_per_pixel = 1;
  const Tracer tracer(scene, opt);
  const Eigen::Vector3d lamp(0, 0, 1.0);
  // Under the blocker the floor cannot see the lamp; 15 cm away it can.
  EXPECT_TRUE(tracer.Occluded({0, 0, 1e-5}, lamp));
  EXPECT_TRUE(tracer.Occluded({0.03, 0, 1e-5}, lamp));  // under the torus ring
  EXPECT_FALSE(tracer.Occluded({0.15, 0, 1e-5}, lamp));

  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(64, 64, 80, 80, 31.5, 31.5);
  const Rigid3d cam_from_acq =
      Rigid3d::LookAt({0.35, 0.0, 0.6}, {0, 0, 0}, Eigen::Vector3d::UnitZ());
  ViewGeometry view;
  tracer.TraceView(cam, cam_from_acq, &view);
  std::vector<float> rgb(64 * 64 * 3, 0.f);
  tracer.ShadeLamp(view, lamp, Eigen::Vector3f::Ones(), rgb.data());
  auto pixel = [&](const Eigen::Vector3d& p) {
    Eigen::Vector2d uv;
    EXPECT_TRUE(cam.Project(cam_from_acq * p, &uv));
    return std::array<int, 2>{int(std::lround(uv.x())), int(std::lround(uv.y()))};
  };
  // Floor points under the sphere and under the torus ring, both in the camera's sight.
  for (const Eigen::Vector3d q : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.03, 0, 0)}) {
    const auto px = pixel(q);
    const size_t i = size_t(px[1]) * 64 + px[0];
    EXPECT_EQ(view.material[i], 0);  // the camera sees the floor there
    for (int c = 0; c < 3; ++c) EXPECT_EQ(rgb[3 * i + c], 0.f);
  }
  const auto lit = pixel({0.12, -0.08, 0});
  const double d2 = Eigen::Vector3d(0.12, -0.08, -1.0).squaredNorm();
  const double want = 0.5 / kPi * (1.0 / std::sqrt(d2)) / d2;
  EXPECT_NEAR(rgb[3 * (size_t(lit[1]) * 64 + lit[0])], want, 0.01 * want);
}

// The sphere's outline as the camera model projects it: the circle where the cone from the
// camera centre touches the sphere, each point through Project (forward distortion).
std::vector<Eigen::Vector2d> Outline(const CameraIntrinsics& cam, const Rigid3d& cam_from_acq,
                                     const Eigen::Vector3d& c, double r) {
  const Eigen::Vector3d e = cam_from_acq.Center();
  const Eigen::Vector3d axis = (c - e).normalized();
  const double dist = (c - e).norm();
  const Eigen::Vector3d q = e + axis * (dist - r * r / dist);
  const double rho = r * std::sqrt(dist * dist - r * r) / dist;
  Eigen::Vector3d u, v;
  TangentFrame(axis, &u, &v);
  std::vector<Eigen::Vector2d> pts;
  for (int i = 0; i < 4000; ++i) {
    const double a = 2 * kPi * i / 4000;
    Eigen::Vector2d uv;
    cam.Project(cam_from_acq * (q + rho * (std::cos(a) * u + std::sin(a) * v)), &uv);
    pts.push_back(uv);
  }
  return pts;
}

bool InsidePolygon(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p) {
  bool in = false;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++)
    if ((poly[i].y() > p.y()) != (poly[j].y() > p.y()) &&
        p.x() < (poly[j].x() - poly[i].x()) * (p.y() - poly[i].y()) / (poly[j].y() - poly[i].y()) +
                    poly[i].x())
      in = !in;
  return in;
}

double DistanceToPolygon(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& p) {
  double best = 1e300;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    const Eigen::Vector2d a = poly[j], b = poly[i];
    const double t =
        std::clamp((p - a).dot(b - a) / std::max((b - a).squaredNorm(), 1e-300), 0.0, 1.0);
    best = std::min(best, (a + t * (b - a) - p).norm());
  }
  return best;
}

TEST(Tracer, SilhouetteMatchesAnalyticProjectionWithDistortion) {
  const Scene scene = SceneOf(kSphere);
  TracerOptions opt;
  opt.samples_per_pixel = 16;
  const Tracer tracer(scene, opt);
  const CameraIntrinsics cam = Distorted(160, 120, 150);
  // Off centre, so the outline crosses strongly distorted parts of the image.
  const Rigid3d cam_from_acq =
      Rigid3d::LookAt({0.3, 0.0, 0.1}, {0.0, 0.12, 0.16}, Eigen::Vector3d::UnitZ());
  ViewGeometry view;
  tracer.TraceView(cam, cam_from_acq, &view);
  const auto outline = Outline(cam, cam_from_acq, {0.01, -0.005, 0.1}, 0.05);
  double worst = 0;
  int inside = 0, mismatched = 0;
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      const Eigen::Vector2d p(x, y);
      const bool want = InsidePolygon(outline, p);
      const bool got = view.alpha[size_t(y) * cam.width + x] >= 0.5f;
      inside += want;
      if (want != got) {
        ++mismatched;
        worst = std::max(worst, DistanceToPolygon(outline, p));
      }
    }
  // How far the outline is from a pinhole projection: the distortion matters here.
  const CameraIntrinsics pinhole = CameraIntrinsics::Pinhole(160, 120, 150, 150, 79.5, 59.5);
  const auto undistorted = Outline(pinhole, cam_from_acq, {0.01, -0.005, 0.1}, 0.05);
  double shift = 0;
  for (size_t i = 0; i < outline.size(); ++i)
    shift = std::max(shift, (outline[i] - undistorted[i]).norm());
  std::cout << "[ figure ] silhouette: " << inside << " pixels inside, " << mismatched
            << " mismatched, max distance to the analytic outline " << worst
            << " px (distortion moves the outline up to " << shift << " px)\n";
  EXPECT_GT(inside, 1000);
  EXPECT_GT(shift, 3.0);
  EXPECT_LE(worst, 1.0);
}

TEST(Tracer, AnalyticShapesHaveTheirClosedFormSize) {
  // Seen straight down by an orthographic-like distant camera, each shape's alpha area equals
  // its silhouette area: cylinder and box footprints, torus annulus.
  const Scene scene = SceneOf(R"(scene: {name: shapes}
parts:
  - name: c
    pose: {translation_m: [-0.05, -0.05, 0]}
    shapes: [{type: cylinder, radius_m: 0.03, height_m: 0.02}]
    material: {diffuse: 0.5}
  - name: b
    pose: {translation_m: [0.05, -0.05, 0], rotation_deg: [0, 0, 30]}
    shapes: [{type: box, size_m: [0.04, 0.03, 0.02]}]
    material: {diffuse: 0.5}
  - name: t
    pose: {translation_m: [0.0, 0.06, 0]}
    shapes: [{type: torus, major_radius_m: 0.03, minor_radius_m: 0.01}]
    material: {diffuse: 0.5}
)");
  TracerOptions opt;
  opt.samples_per_pixel = 4;
  const Tracer tracer(scene, opt);
  // 200 m away with a long focal length: nearly orthographic, 0.25 mm per pixel.
  const double f = 200 / 0.00025;
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(800, 800, f, f, 399.5, 399.5);
  const Rigid3d cam_from_acq = Rigid3d::LookAt({0, 0, 200}, {0, 0, 0}, Eigen::Vector3d::UnitY());
  ViewGeometry view;
  tracer.TraceView(cam, cam_from_acq, &view);
  const double px_area = 0.00025 * 0.00025;
  double area[3] = {0, 0, 0};
  for (size_t i = 0; i < view.NumSamples(); ++i)
    if (view.material[i] >= 0) area[view.material[i]] += px_area / view.spp;
  EXPECT_NEAR(area[0], kPi * 0.03 * 0.03, 0.01 * kPi * 0.03 * 0.03);
  EXPECT_NEAR(area[1], 0.04 * 0.03, 0.01 * 0.04 * 0.03);
  const double annulus = kPi * (0.04 * 0.04 - 0.02 * 0.02);
  EXPECT_NEAR(area[2], annulus, 0.01 * annulus);
}

// A glossy ellipsoid with an anisotropic lobe and a post: the scene of the warp tests.
Scene WarpTestScene() {
  return SceneOf(R"(scene: {name: w, backdrop_radiance: 0, lamp_intensity: 1}
parts:
  - name: ball
    pose: {translation_m: [0, 0, 0.1]}
    shapes: [{type: ellipsoid, radii_m: [0.05, 0.04, 0.03]}]
    material:
      diffuse: {texture: checker, a: 0.7, b: 0.2, scale_m: 0.01}
      specular: {model: ward, ks: 0.2, alpha_x: 0.1, alpha_y: 0.3, tangent: circumferential}
  - name: post
    pose: {translation_m: [0.02, 0.05, 0.05], rotation_deg: [20, 0, 0]}
    shapes: [{type: cylinder, radius_m: 0.01, height_m: 0.1}]
    material: {diffuse: 0.4, specular: {model: blinn_phong, ks: 0.3, exponent: 30}}
)");
}

TEST(Tracer, RigidWarpTruthEqualsMovedCameraAndLamp) {
  // Warp invariance: the truth of the scene warped by a rigid motion W, seen from
  // camera C with lamp P, equals the unwarped truth seen from C W with lamp W^-1 P.
  const Scene scene = WarpTestScene();
  const Rigid3d W(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())),
                  Eigen::Vector3d(0.03, -0.02, 0.05));
  const SurfaceMap identity = testing::IdentitySurfaceMap();
  const SurfaceMap rigid = testing::RigidSurfaceMap(W);
  TracerOptions opt;
  opt.samples_per_pixel = 1;
  opt.tessellation = 96;
  const Tracer warped(scene, opt, &rigid);
  const Tracer plain(scene, opt, &identity);
  const CameraIntrinsics cam = Distorted(80, 64, 120);
  const Rigid3d C = Rigid3d::LookAt({0.4, 0.2, 0.3}, {0.02, 0.0, 0.12}, Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d P(0.5, -0.4, 0.8);
  ViewGeometry vw, vp;
  warped.TraceView(cam, C, &vw);
  plain.TraceView(cam, C * W, &vp);
  std::vector<float> a(80 * 64 * 3, 0.f), b(80 * 64 * 3, 0.f);
  warped.ShadeLamp(vw, P, Eigen::Vector3f::Ones(), a.data());
  plain.ShadeLamp(vp, W.Inverse() * P, Eigen::Vector3f::Ones(), b.data());
  double peak = 0, worst = 0;
  int same_mask = 0, lit = 0;
  for (size_t i = 0; i < vw.alpha.size(); ++i) {
    same_mask += vw.alpha[i] == vp.alpha[i];
    for (int k = 0; k < 3; ++k) {
      peak = std::max(peak, double(b[3 * i + k]));
      worst = std::max(worst, double(std::abs(a[3 * i + k] - b[3 * i + k])));
    }
    lit += b[3 * i] > 0;
  }
  std::cout << "[ figure ] rigid warp invariance: max difference " << worst / peak
            << " of the peak radiance, " << vw.alpha.size() - same_mask << " mask pixels differ\n";
  EXPECT_GT(lit, 300);
  EXPECT_GE(same_mask, int(vw.alpha.size()) - 2);
  EXPECT_LT(worst, 1e-3 * peak);
}

TEST(Tracer, WarpSurfaceMapOfCoreWarpsMatchesTheRigidTruthAndStaysFinite) {
  // The adapter from core/warp.h: a rigid core warp must give the hand-made rigid map's image
  // (L = R^T from the exact Jacobian), and a strong wave must render with no NaN.
  const Scene scene = WarpTestScene();
  const Rigid3d W(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())),
                  Eigen::Vector3d(0.03, -0.02, 0.05));
  const Eigen::Matrix3d R = W.RotationMatrix();
  RigidWarp rw;
  rw.rotation = W.rotation;
  rw.translation_m = W.translation;
  const SurfaceMap from_core = WarpSurfaceMap(Warp({rw}));
  const SurfaceMap by_hand{[W](const Eigen::Vector3d& p) { return W * p; },
                           [R](const Eigen::Vector3d&, const Eigen::Vector3d&,
                               const Eigen::Vector3d&) { return Eigen::Matrix3d(R.transpose()); }};
  TracerOptions opt;
  opt.samples_per_pixel = 1;
  opt.tessellation = 96;
  const CameraIntrinsics cam = Distorted(80, 64, 120);
  const Rigid3d C = Rigid3d::LookAt({0.4, 0.2, 0.3}, {0.02, 0.0, 0.12}, Eigen::Vector3d::UnitZ());
  const Eigen::Vector3d P(0.5, -0.4, 0.8);
  std::vector<float> a(80 * 64 * 3, 0.f), b(80 * 64 * 3, 0.f);
  {
    const Tracer t1(scene, opt, &from_core), t2(scene, opt, &by_hand);
    ViewGeometry v1, v2;
    t1.TraceView(cam, C, &v1);
    t2.TraceView(cam, C, &v2);
    t1.ShadeLamp(v1, P, Eigen::Vector3f::Ones(), a.data());
    t2.ShadeLamp(v2, P, Eigen::Vector3f::Ones(), b.data());
  }
  double peak = 0, worst = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    peak = std::max(peak, double(b[i]));
    worst = std::max(worst, double(std::abs(a[i] - b[i])));
  }
  std::cout << "[ figure ] core rigid warp through WarpSurfaceMap vs by hand: " << worst / peak
            << " of the peak\n";
  EXPECT_GT(peak, 0);
  EXPECT_LT(worst, 1e-5 * peak);

  SinusoidalWarp wave;
  wave.amplitude_m = 0.01;
  wave.wavelength_m = 0.05;
  const SurfaceMap waved = WarpSurfaceMap(Warp({wave}));
  // L is a rotation at every rest frame.
  Eigen::Vector3d t0, b0;
  const Eigen::Vector3d n0 = Eigen::Vector3d(0.3, -0.2, 0.9).normalized();
  TangentFrame(n0, &t0, &b0);
  const Eigen::Matrix3d L = waved.rotation(Eigen::Vector3d(0.01, 0.02, 0.1), n0, t0);
  EXPECT_LT((L.transpose() * L - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(L.determinant(), 1.0, 1e-12);
  const Tracer tw(scene, opt, &waved);
  ViewGeometry vw;
  tw.TraceView(cam, C, &vw);
  std::vector<float> c(80 * 64 * 3, 0.f);
  tw.ShadeLamp(vw, P, Eigen::Vector3f::Ones(), c.data());
  double lit = 0;
  for (float x : c) {
    ASSERT_TRUE(std::isfinite(x));
    lit += x > 0;
  }
  EXPECT_GT(lit, 300);
}

TEST(Tracer, UniformSkyGivesAlbedoTimesRadianceAndOcclusionDarkens) {
  // A Lambertian floor under a uniform sky of radiance Le has irradiance pi Le, so radiance
  // rho Le (closed form); a blocker above a point removes the sky it covers.
  const Scene scene = SceneOf(R"(scene: {name: sky, backdrop_radiance: 0}
parts:
  - name: floor
    pose: {translation_m: [0, 0, -0.01]}
    shapes: [{type: box, size_m: [2, 2, 0.02]}]
    material: {diffuse: 0.5}
  - name: blocker
    pose: {translation_m: [0, 0, 0.05]}
    shapes: [{type: sphere, radius_m: 0.03}]
    material: {diffuse: 0.5}
)");
  TracerOptions opt;
  opt.samples_per_pixel = 1;
  const Tracer tracer(scene, opt);
  // Sky samples: stratified in (cos theta, phi) over the upper hemisphere, equal solid angle.
  std::vector<Eigen::Vector3d> dirs;
  std::vector<Eigen::Vector3f> irr;
  const int nt = 24, np = 48;
  const float le = 1.5f;
  for (int i = 0; i < nt; ++i)
    for (int j = 0; j < np; ++j) {
      const double c = (i + 0.5) / nt, phi = 2 * kPi * (j + 0.5) / np, sn = std::sqrt(1 - c * c);
      dirs.emplace_back(sn * std::cos(phi), sn * std::sin(phi), c);
      irr.push_back(Eigen::Vector3f::Constant(float(le * 2 * kPi / (nt * np))));
    }
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(48, 48, 60, 60, 23.5, 23.5);
  const Rigid3d cam_from_acq =
      Rigid3d::LookAt({0.0, -0.5, 0.5}, {0, 0, 0}, Eigen::Vector3d::UnitZ());
  ViewGeometry view;
  tracer.TraceView(cam, cam_from_acq, &view);
  std::vector<float> rgb(48 * 48 * 3, 0.f);
  tracer.ShadeEnvironment(view, dirs, irr, rgb.data());
  Eigen::Vector2d far_uv, near_uv;
  ASSERT_TRUE(cam.Project(cam_from_acq * Eigen::Vector3d(0.25, 0.1, 0), &far_uv));
  ASSERT_TRUE(cam.Project(cam_from_acq * Eigen::Vector3d(0.0, 0.0, 0), &near_uv));
  auto at = [&](const Eigen::Vector2d& uv) {
    return rgb[3 * (size_t(std::lround(uv.y())) * 48 + size_t(std::lround(uv.x())))];
  };
  // The far point still loses the sky behind the blocker (a small solid angle): within 2%.
  EXPECT_NEAR(at(far_uv), 0.5 * le, 0.02 * 0.5 * le);
  // Straight under the sphere (distance d = 0.05, radius r = 0.03, at the zenith) the blocked
  // fraction of cosine-weighted sky is sin^2(asin(r / d)) = (r / d)^2 = 0.36.
  EXPECT_NEAR(at(near_uv), 0.5 * le * (1 - 0.36), 0.04 * 0.5 * le * 0.64);
}

TEST(Tracer, ResultsDoNotDependOnTheThreadCount) {
  const Scene scene = LoadScene(fs::path(SRF_SOURCE_DIR) / "configs/scenes/doll.yaml");
  TracerOptions opt;
  opt.samples_per_pixel = 2;
  const Tracer tracer(scene, opt);
  const CameraIntrinsics cam = Distorted(64, 64, 220);
  const Rigid3d cam_from_acq =
      Rigid3d::LookAt({0.9, 0.3, 0.4}, {0, 0, 0.1}, Eigen::Vector3d::UnitZ());
  std::vector<float> img[2];
  for (int t : {1, 2}) {
    SetThreadCount(t);
    ViewGeometry view;
    tracer.TraceView(cam, cam_from_acq, &view);
    img[t - 1].assign(64 * 64 * 3, 0.f);
    tracer.ShadeLamp(view, {0.8, -0.9, 1.0}, Eigen::Vector3f::Constant(4.f), img[t - 1].data());
  }
  SetThreadCount(0);
  EXPECT_EQ(img[0], img[1]);
  EXPECT_GT(*std::max_element(img[0].begin(), img[0].end()), 0.01f);
}

TEST(Tracer, SampleOffsetsStartAtTheCentreAndFillThePixel) {
  EXPECT_EQ(SampleOffset(0), Eigen::Vector2d(0, 0));
  double sx = 0, sy = 0;
  for (int s = 0; s < 64; ++s) {
    const Eigen::Vector2d o = SampleOffset(s);
    EXPECT_GE(o.x(), -0.5);
    EXPECT_LT(o.x(), 0.5);
    sx += o.x();
    sy += o.y();
  }
  EXPECT_NEAR(sx / 64, 0, 0.02);
  EXPECT_NEAR(sy / 64, 0, 0.02);
}

}  // namespace
}  // namespace srf::sim
