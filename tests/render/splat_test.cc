#include "render/splat.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <random>

#include <gtest/gtest.h>

#include "core/geometry.h"
#include "core/parallel.h"

namespace srf::render {
namespace {

// Owned surfel arrays and a view onto them.
struct Cloud {
  Eigen::Matrix3Xd p, u, v;
  Eigen::Matrix3Xf color;
  std::vector<uint8_t> skip;

  void Resize(int64_t n) {
    p.resize(3, n);
    u.resize(3, n);
    v.resize(3, n);
    color.resize(3, n);
  }
  SplatSurfels View() const {
    SplatSurfels s{&p, &u, &v, &color};
    if (!skip.empty()) s.skip = &skip;
    return s;
  }
  void Append(const Cloud& o) {
    const int64_t n = p.cols(), m = o.p.cols();
    Cloud c;
    c.Resize(n + m);
    c.p << p, o.p;
    c.u << u, o.u;
    c.v << v, o.v;
    c.color << color, o.color;
    *this = c;
  }
};

// A square grid of (2 half + 1)² surfels at depth z, spacing h, facing the camera at the origin
// (normal u × v = −z). Disc radius 0.75 h closes the grid: every point lies within h/√2 of a
// grid point.
Cloud Plane(int half, double h, double z, const Eigen::Vector3f& color) {
  Cloud c;
  const int side = 2 * half + 1;
  c.Resize(int64_t(side) * side);
  const double r = 0.75 * h;
  int64_t k = 0;
  for (int j = -half; j <= half; ++j) {
    for (int i = -half; i <= half; ++i, ++k) {
      c.p.col(k) = Eigen::Vector3d(i * h, j * h, z);
      c.u.col(k) = Eigen::Vector3d(r, 0, 0);
      c.v.col(k) = Eigen::Vector3d(0, -r, 0);
      c.color.col(k) = color;
    }
  }
  return c;
}

// Fibonacci sphere of n surfels, radius R about `centre`; disc radius the mean spacing
// √(4πR²/n), which closes the surface (a hexagonal lattice needs 0.62 of it).
Cloud Sphere(int n, double R, const Eigen::Vector3d& centre) {
  Cloud c;
  c.Resize(n);
  const double golden = std::numbers::pi * (3 - std::sqrt(5.0));
  const double r = R * std::sqrt(4 * std::numbers::pi / n);
  for (int i = 0; i < n; ++i) {
    const double z = 1 - 2 * (i + 0.5) / n, s = std::sqrt(1 - z * z);
    const Eigen::Vector3d normal(s * std::cos(golden * i), s * std::sin(golden * i), z);
    Eigen::Vector3d u, v;
    TangentFrame(normal, &u, &v);
    c.p.col(i) = centre + R * normal;
    c.u.col(i) = r * u;
    c.v.col(i) = r * v;
    c.color.col(i) = Eigen::Vector3f(0.8f, 0.5f, 0.2f);
  }
  return c;
}

bool AllFinite(const Image& im) {
  return std::all_of(im.data.begin(), im.data.end(), [](float x) { return std::isfinite(x); });
}

TEST(SplatTest, PlaneHeadOnIsConstantWithNoHoles) {
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(128, 128, 200, 200, 63.5, 63.5);
  const Eigen::Vector3f color(0.3f, 0.6f, 0.9f);
  // 41 × 41 surfels, spacing 0.01 m at 1 m: 2 px apart, the grid spans ±40 px.
  const Cloud plane = Plane(20, 0.01, 1.0, color);
  SplatImages im;
  const SplatStats st = Splat(plane.View(), cam, Rigid3d(), {}, &im);
  EXPECT_EQ(st.splatted, st.surfels) << st.Summary();
  int inside = 0, holes = 0;
  float min_w = 1e30f, max_err = 0;
  for (int y = 0; y < 128; ++y) {
    for (int x = 0; x < 128; ++x) {
      const double ex = std::abs(x - 63.5), ey = std::abs(y - 63.5);
      if (ex <= 40 && ey <= 40) {
        ++inside;
        const float w = im.weight.at(x, y, 0);
        min_w = std::min(min_w, w);
        if (!(w > 0)) ++holes;
        for (int c = 0; c < 3; ++c)
          max_err = std::max(max_err, std::abs(im.color.at(x, y, c) - color[c]));
        EXPECT_NEAR(im.depth.at(x, y, 0), 1.0f, 1e-6f);
      } else if (ex > 46 || ey > 46) {
        // Beyond the last disc (1.5 px) plus the cut-off of the widened kernel (< 5 px).
        EXPECT_EQ(im.weight.at(x, y, 0), 0.f) << x << "," << y;
        EXPECT_EQ(im.color.at(x, y, 0), 0.f);
      }
    }
  }
  std::printf("plane: %d pixels inside, %d holes, min weight %.4f, max colour error %.2e\n", inside,
              holes, min_w, max_err);
  EXPECT_EQ(holes, 0);
  EXPECT_LE(max_err, 1e-4f);
}

// The silhouette error of a render of a disc of radius r_px about (c, c): the largest distance
// by which a covered pixel lies outside the disc, and by which an uncovered one lies inside.
std::pair<double, double> SilhouetteError(const Image& weight, double c, double r_px) {
  double outside = -1e9, inside = -1e9;
  for (int y = 0; y < weight.height; ++y) {
    for (int x = 0; x < weight.width; ++x) {
      const double d = std::hypot(x - c, y - c);
      if (weight.at(x, y, 0) > 0) {
        outside = std::max(outside, d - r_px);
      } else {
        inside = std::max(inside, r_px - d);
      }
    }
  }
  return {outside, inside};
}

TEST(SplatTest, SphereHasNoHolesAndMatchesTheSilhouette) {
  const double f = 300, R = 0.1, D = 0.5;
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(256, 256, f, f, 127.5, 127.5);
  const Cloud sphere = Sphere(20000, R, Eigen::Vector3d(0, 0, D));
  // A sphere on the optical axis projects to a disc of radius f tan(asin(R/D)) = 61.24 px.
  const double r_px = f * R / std::sqrt(D * D - R * R);
  SplatOptions no_lp;
  no_lp.low_pass = false;
  for (const SplatOptions& opt : {SplatOptions{}, no_lp}) {
    SplatImages im;
    const SplatStats st = Splat(sphere.View(), cam, Rigid3d(), opt, &im);
    EXPECT_EQ(st.non_finite + st.huge + st.behind, 0) << st.Summary();
    int holes = 0;
    float max_err = 0;
    for (int y = 0; y < 256; ++y) {
      for (int x = 0; x < 256; ++x) {
        if (std::hypot(x - 127.5, y - 127.5) > r_px - 1) continue;
        if (!(im.weight.at(x, y, 0) > 0)) ++holes;
        for (int c = 0; c < 3; ++c)
          max_err = std::max(max_err, std::abs(im.color.at(x, y, c) - sphere.color(c, 0)));
      }
    }
    const auto [outside, inside] = SilhouetteError(im.weight, 127.5, r_px);
    std::printf(
        "sphere (low-pass %s): r = %.2f px, %d holes, max colour error %.2e, covered pixels reach "
        "%.2f px beyond the silhouette, uncovered ones %.2f px inside; %lld degenerate\n",
        opt.low_pass ? "on" : "off", r_px, holes, max_err, outside, inside,
        static_cast<long long>(st.degenerate));
    EXPECT_EQ(holes, 0);
    EXPECT_LE(max_err, 1e-4f);
    EXPECT_LE(inside, 1.0);
    // Without the low-pass filter the footprints are the discs themselves; with it, an edge-on
    // rim splat is the unit Gaussian cut off at 2σ, so coverage reaches 2 px beyond the rim.
    EXPECT_LE(outside, opt.low_pass ? 2.5 : 1.0);
  }
}

// Counts pixels without weight inside the rectangle |x − c| ≤ hx, |y − c| ≤ hy.
int Holes(const SplatImages& im, double c, double hx, double hy) {
  int holes = 0;
  for (int y = 0; y < im.weight.height; ++y)
    for (int x = 0; x < im.weight.width; ++x)
      if (std::abs(x - c) <= hx && std::abs(y - c) <= hy && !(im.weight.at(x, y, 0) > 0)) ++holes;
  return holes;
}

TEST(SplatTest, StretchedPlaneHasNoHolesWhenTheTangentsFollow) {
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(256, 256, 200, 200, 127.5, 127.5);
  const Eigen::Vector3f color(0.2f, 0.4f, 0.6f);
  Cloud plane = Plane(10, 0.01, 1.0, color);  // spans ±20 px, stretched to ±80 px in x
  Cloud circular = plane;
  // The warp (x, y, z) → (4x, y, z): J = diag(4, 1, 1) applied to p and to the tangents.
  plane.p.row(0) *= 4;
  plane.u.row(0) *= 4;
  plane.v.row(0) *= 4;
  circular.p.row(0) *= 4;  // positions moved, tangents not: the paper's Fig. 8 (a)
  SplatImages im, im_circular;
  Splat(plane.View(), cam, Rigid3d(), {}, &im);
  Splat(circular.View(), cam, Rigid3d(), {}, &im_circular);
  const int holes = Holes(im, 127.5, 80, 20);
  const int holes_circular = Holes(im_circular, 127.5, 80, 20);
  float max_err = 0;
  for (int y = 108; y <= 147; ++y)
    for (int x = 48; x <= 207; ++x)
      for (int c = 0; c < 3; ++c)
        max_err = std::max(max_err, std::abs(im.color.at(x, y, c) - color[c]));
  std::printf("stretched plane: %d holes (circular splats: %d), max colour error %.2e\n", holes,
              holes_circular, max_err);
  EXPECT_EQ(holes, 0);
  EXPECT_GT(holes_circular, 100);  // the check can fail: splats that do not follow leave holes
  EXPECT_LE(max_err, 1e-4f);
}

TEST(SplatTest, SkewedTangentsUseTheDualBasis) {
  // One surfel at 1 m, f = 100: Ju = (10, 0) px, Jv = (7, 5) px, 45° off orthogonal.
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(64, 64, 100, 100, 32, 32);
  Cloud c;
  c.Resize(1);
  c.p.col(0) = Eigen::Vector3d(0, 0, 1);
  c.u.col(0) = Eigen::Vector3d(0.1, 0, 0);
  c.v.col(0) = Eigen::Vector3d(0.07, 0.05, 0);
  c.color.col(0) = Eigen::Vector3f(1, 1, 1);
  SplatOptions opt;
  opt.low_pass = false;  // the footprint is then exactly the k-σ ellipse of the surfel
  SplatImages im;
  ASSERT_EQ(Splat(c.View(), cam, Rigid3d(), opt, &im).splatted, 1);
  Eigen::Matrix2d m;
  m << 10, 7, 0, 5;
  const Eigen::Matrix2d dual = m.inverse();
  const Eigen::Vector2d ju = m.col(0), jv = m.col(1);
  int checked = 0, naive_disagrees = 0, x_min = 64, x_max = -1;
  double max_err = 0;
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) {
      const Eigen::Vector2d d(x - 32.0, y - 32.0);
      const double r2 = (dual * d).squaredNorm();  // s² + t²
      const double naive =
          std::pow(d.dot(ju) / ju.squaredNorm(), 2) + std::pow(d.dot(jv) / jv.squaredNorm(), 2);
      const float w = im.weight.at(x, y, 0);
      if (w > 0) x_min = std::min(x_min, x), x_max = std::max(x_max, x);
      if (std::abs(r2 - 1) < 1e-4) continue;  // on the rim: rounding decides
      if ((naive <= 1) != (r2 <= 1)) ++naive_disagrees;
      // k = disc_sigmas = 2; Zwicker's factor |det J| / (2π √det V) with V = M Mᵀ / k²:
      // |det m| / (2π |det m| / k²) = k² / 2π, the object-space kernel's peak.
      const double expected = r2 <= 1 ? 4 / (2 * std::numbers::pi) * std::exp(-0.5 * 4 * r2) : 0.0;
      max_err = std::max(max_err, std::abs(w - expected));
      ++checked;
    }
  }
  std::printf("skewed: %d pixels, max weight error %.2e, naive projections wrong at %d, x %d..%d\n",
              checked, max_err, naive_disagrees, x_min, x_max);
  EXPECT_LE(max_err, 1e-5);
  EXPECT_GT(naive_disagrees, 10);  // the naive coordinates would fail this test
  // Extent in x of the ellipse {M (s, t): s² + t² ≤ 1}: ±|(Ju_x, Jv_x)| = ±12.2 px.
  EXPECT_EQ(x_min, 32 - 12);
  EXPECT_EQ(x_max, 32 + 12);

  // With the low-pass filter of variance s²: w = exp(−½ dᵀ (M Mᵀ / k² + s² I)⁻¹ d).
  SplatOptions lp;
  Splat(c.View(), cam, Rigid3d(), lp, &im);
  const Eigen::Matrix2d v_lp =
      m * m.transpose() / 4 + lp.low_pass_variance_px2 * Eigen::Matrix2d::Identity();
  const Eigen::Matrix2d q = v_lp.inverse();
  const double amp =
      std::abs(m.determinant()) / (2 * std::numbers::pi * std::sqrt(v_lp.determinant()));
  double max_err_lp = 0;
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) {
      const Eigen::Vector2d d(x - 32.0, y - 32.0);
      const double e = d.dot(q * d);
      if (std::abs(e - 4) < 1e-4) continue;
      max_err_lp = std::max(
          max_err_lp, std::abs(im.weight.at(x, y, 0) - (e <= 4 ? amp * std::exp(-0.5 * e) : 0.0)));
    }
  }
  EXPECT_LE(max_err_lp, 1e-5);
}

TEST(SplatTest, MinifiedSplatsWeighByTheirProjectedArea) {
  // Two sub-pixel surfels at one point, 10 m away (f = 100: a 1 cm disc is 0.1 px): one faces
  // the camera (red), one is turned 60° about y (blue), so its projected area is half. Zwicker's
  // normalisation weighs them 2 : 1; the unnormalised weight, both one-pixel Gaussians, 1 : 1.
  // Zwicker's unit low-pass, against which the discs (0.1 px) are negligible.
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(16, 16, 100, 100, 8, 8);
  Cloud c;
  c.Resize(2);
  const double r = 0.01, a = std::numbers::pi / 3;
  c.p.col(0) = c.p.col(1) = Eigen::Vector3d(0, 0, 10);
  c.u.col(0) = Eigen::Vector3d(r, 0, 0);
  c.v.col(0) = c.v.col(1) = Eigen::Vector3d(0, -r, 0);
  c.u.col(1) = Eigen::Vector3d(r * std::cos(a), 0, r * std::sin(a));
  c.color.col(0) = Eigen::Vector3f(1, 0, 0);
  c.color.col(1) = Eigen::Vector3f(0, 0, 1);
  for (bool normalize : {true, false}) {
    SplatOptions o;
    o.normalize = normalize;
    o.low_pass_variance_px2 = 1.0;
    SplatImages im;
    ASSERT_EQ(Splat(c.View(), cam, Rigid3d(), o, &im).splatted, 2);
    const float red = im.color.at(8, 8, 0), blue = im.color.at(8, 8, 2);
    ASSERT_GT(red + blue, 0.99f);
    EXPECT_NEAR(red / blue, normalize ? 2.0 : 1.0, 2e-3) << "normalize " << normalize;
  }
}

TEST(SplatTest, NearerPlaneWinsAndPlanesWithinToleranceBlend) {
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(128, 128, 200, 200, 63.5, 63.5);
  const Eigen::Vector3f red(1, 0, 0), blue(0, 0, 1);
  const Cloud near_plane = Plane(10, 0.01, 1.0, red);  // ±20 px
  const Cloud far_plane = Plane(20, 0.02, 2.0, blue);  // ±40 px
  // Far first and near first give the same picture: the depth test does not depend on order.
  Cloud far_first = far_plane, near_first = near_plane;
  far_first.Append(near_plane);
  near_first.Append(far_plane);
  SplatImages a, b;
  Splat(far_first.View(), cam, Rigid3d(), {}, &a);
  Splat(near_first.View(), cam, Rigid3d(), {}, &b);
  EXPECT_EQ(a.color.data, b.color.data);
  float max_err_near = 0, max_err_far = 0;
  for (int y = 0; y < 128; ++y) {
    for (int x = 0; x < 128; ++x) {
      const double e = std::max(std::abs(x - 63.5), std::abs(y - 63.5));
      for (int c = 0; c < 3; ++c) {
        if (e <= 19) max_err_near = std::max(max_err_near, std::abs(a.color.at(x, y, c) - red[c]));
        if (e >= 26 && e <= 40)
          max_err_far = std::max(max_err_far, std::abs(a.color.at(x, y, c) - blue[c]));
      }
      if (e <= 19) {
        EXPECT_NEAR(a.depth.at(x, y, 0), 1.0f, 1e-6f);
      }
    }
  }
  EXPECT_LE(max_err_near, 1e-6f);
  EXPECT_LE(max_err_far, 1e-4f);

  // Two planes 1 mm apart at 1 m: within a 1% tolerance they blend half and half, within 0.01%
  // the nearer wins.
  Cloud twin = Plane(10, 0.01, 1.001, blue);
  Cloud both = near_plane;
  both.Append(twin);
  SplatImages blend, strict;
  Splat(both.View(), cam, Rigid3d(), {}, &blend);
  SplatOptions tight;
  tight.depth_tolerance_rel = 1e-4;
  Splat(both.View(), cam, Rigid3d(), tight, &strict);
  float max_err_blend = 0, max_err_strict = 0;
  for (int y = 48; y <= 79; ++y) {
    for (int x = 48; x <= 79; ++x) {
      max_err_blend = std::max({max_err_blend, std::abs(blend.color.at(x, y, 0) - 0.5f),
                                std::abs(blend.color.at(x, y, 2) - 0.5f)});
      max_err_strict = std::max({max_err_strict, std::abs(strict.color.at(x, y, 0) - 1.f),
                                 std::abs(strict.color.at(x, y, 2))});
    }
  }
  std::printf("occlusion: near %.2e, far %.2e; blend off 0.5 by %.2e, strict off red by %.2e\n",
              max_err_near, max_err_far, max_err_blend, max_err_strict);
  EXPECT_LE(max_err_blend, 0.02f);
  EXPECT_LE(max_err_strict, 1e-6f);
}

TEST(SplatTest, SameImageAtObjectScalesFromMillimetresToKilometres) {
  // The two-plane scene of the occlusion test scaled by 1e-3 and 1e3 (positions and tangents;
  // the camera's intrinsics unchanged): the projection, the relative depth tolerance and hence
  // the image are the same.
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(96, 96, 150, 150, 47.5, 47.5);
  Cloud scene = Plane(10, 0.01, 1.0, Eigen::Vector3f(1, 0, 0));
  scene.Append(Plane(20, 0.02, 2.0, Eigen::Vector3f(0, 0, 1)));
  scene.Append(Plane(10, 0.01, 1.004, Eigen::Vector3f(0, 1, 0)));  // blends with the first
  SplatImages ref;
  Splat(scene.View(), cam, Rigid3d(), {}, &ref);
  for (double scale : {1e-3, 1e3}) {
    Cloud scaled = scene;
    scaled.p *= scale;
    scaled.u *= scale;
    scaled.v *= scale;
    SplatImages im;
    const SplatStats st = Splat(scaled.View(), cam, Rigid3d(), {}, &im);
    EXPECT_EQ(st.splatted, st.surfels);
    float max_err = 0;
    int coverage_differs = 0;
    for (size_t i = 0; i < ref.color.data.size(); ++i)
      max_err = std::max(max_err, std::abs(im.color.data[i] - ref.color.data[i]));
    for (size_t i = 0; i < ref.weight.data.size(); ++i)
      coverage_differs += (im.weight.data[i] > 0) != (ref.weight.data[i] > 0);
    std::printf("scale %g: max colour difference %.2e, %d pixels differ in coverage\n", scale,
                max_err, coverage_differs);
    EXPECT_LE(max_err, 1e-3f);
    EXPECT_EQ(coverage_differs, 0);
    EXPECT_TRUE(AllFinite(im.color) && AllFinite(im.depth) && AllFinite(im.weight));
  }
}

TEST(SplatTest, DegenerateSplatsAreCountedAndWriteNoNaN) {
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(64, 64, 100, 100, 32, 32);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  Cloud c;
  c.Resize(10);
  for (int i = 0; i < 10; ++i) {
    c.p.col(i) = Eigen::Vector3d(0, 0, 1);
    c.u.col(i) = Eigen::Vector3d(0.05, 0, 0);
    c.v.col(i) = Eigen::Vector3d(0, -0.05, 0);
    c.color.col(i) = Eigen::Vector3f(0.5f, 0.5f, 0.5f);
  }
  c.p(0, 1) = nan;             // non-finite position
  c.u(2, 2) = inf;             // non-finite tangent
  c.color(1, 3) = float(nan);  // non-finite colour
  c.p(2, 4) = -1;              // behind the camera
  c.u.col(5).setZero();        // collapsed: singular without the low-pass
  c.v.col(5).setZero();
  c.p(2, 6) = 1e-4;                          // grazing the camera plane: 50000 px wide
  c.p(0, 7) = 10;                            // projects 1000 px off the image
  c.v.col(8) = Eigen::Vector3d(0, 0.05, 0);  // faces away
  c.skip.assign(10, 0);
  c.skip[9] = 1;
  SplatOptions opt;
  opt.low_pass = false;
  opt.cull_backfaces = true;
  SplatImages im;
  const SplatStats st = Splat(c.View(), cam, Rigid3d(), opt, &im);
  std::printf("degenerate: %s\n", st.Summary().c_str());
  EXPECT_EQ(st.surfels, 10);
  EXPECT_EQ(st.splatted, 1);
  EXPECT_EQ(st.non_finite, 3);
  EXPECT_EQ(st.behind, 1);
  EXPECT_EQ(st.degenerate, 1);
  EXPECT_EQ(st.huge, 1);
  EXPECT_EQ(st.off_screen, 1);
  EXPECT_EQ(st.backface, 1);
  EXPECT_EQ(st.skipped, 1);
  EXPECT_TRUE(AllFinite(im.color) && AllFinite(im.depth) && AllFinite(im.weight));
  EXPECT_NEAR(im.color.at(32, 32, 0), 0.5f, 1e-6f);
  // With the low-pass filter the collapsed surfel has a covariance, but no area: the EWA
  // normalisation gives it no weight, so it is still degenerate. Without the normalisation it is
  // a one-pixel Gaussian dot.
  opt.low_pass = true;
  const SplatStats st_lp = Splat(c.View(), cam, Rigid3d(), opt, &im);
  EXPECT_EQ(st_lp.splatted, 1);
  EXPECT_EQ(st_lp.degenerate, 1);
  EXPECT_TRUE(AllFinite(im.color) && AllFinite(im.depth) && AllFinite(im.weight));
  opt.normalize = false;
  const SplatStats st_dot = Splat(c.View(), cam, Rigid3d(), opt, &im);
  EXPECT_EQ(st_dot.splatted, 2);
  EXPECT_EQ(st_dot.degenerate, 0);
  EXPECT_TRUE(AllFinite(im.color) && AllFinite(im.depth) && AllFinite(im.weight));
}

TEST(SplatTest, CentreIsProjectedWithTheDistortionModel) {
  CameraIntrinsics cam = CameraIntrinsics::Pinhole(128, 128, 100, 100, 64, 64);
  cam.params[4] = 0.3;  // k1: moves a point at x = 0.5 out by 0.3 · 0.25 · 50 px ≈ 4 px
  Cloud c;
  c.Resize(1);
  c.p.col(0) = Eigen::Vector3d(0.5, 0, 1);
  c.u.col(0) = Eigen::Vector3d(0.02, 0, 0);
  c.v.col(0) = Eigen::Vector3d(0, -0.02, 0);
  c.color.col(0) = Eigen::Vector3f(1, 1, 1);
  SplatImages im;
  Splat(c.View(), cam, Rigid3d(), {}, &im);
  Eigen::Vector2d m;
  ASSERT_TRUE(cam.Project(c.p.col(0), &m));
  int bx = 0, by = 0;
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x)
      if (im.weight.at(x, y, 0) > im.weight.at(bx, by, 0)) bx = x, by = y;
  EXPECT_NEAR(m.x(), 114 + 0.3 * 0.25 * 50, 1e-9);
  EXPECT_EQ(bx, int(std::lround(m.x())));
  EXPECT_EQ(by, int(std::lround(m.y())));
}

TEST(SplatTest, DeterministicForThreadCountsAndTiles) {
  // Overlapping random surfels at random depths and colours: every pixel blends many.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(-1, 1);
  Cloud c;
  const int n = 20000;
  c.Resize(n);
  for (int i = 0; i < n; ++i) {
    c.p.col(i) = Eigen::Vector3d(0.5 * uni(rng), 0.5 * uni(rng), 1.5 + 0.01 * uni(rng));
    c.u.col(i) = Eigen::Vector3d(0.05 * uni(rng), 0.05 * uni(rng), 0.01 * uni(rng));
    c.v.col(i) = Eigen::Vector3d(0.05 * uni(rng), 0.05 * uni(rng), 0.01 * uni(rng));
    c.color.col(i) = Eigen::Vector3f(float(uni(rng)) + 1, float(uni(rng)) + 1, 0.5f);
  }
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(200, 150, 150, 150, 99.5, 74.5);
  const Rigid3d pose = Rigid3d::LookAt(Eigen::Vector3d(0.05, -0.1, 0.5), Eigen::Vector3d(0, 0, 1.5),
                                       Eigen::Vector3d(0, -1, 0));
  SplatImages one, three, tiles;
  SetThreadCount(1);
  const SplatStats s1 = Splat(c.View(), cam, pose, {}, &one);
  SetThreadCount(3);
  const SplatStats s3 = Splat(c.View(), cam, pose, {}, &three);
  SplatOptions t16;
  t16.tile_size = 16;
  // A different frame first: the reused images and buffers must not leak into the next one.
  Splat(Plane(30, 0.01, 1.0, Eigen::Vector3f(5, 5, 5)).View(), cam, Rigid3d(), {}, &tiles);
  Splat(c.View(), cam, pose, t16, &tiles);
  SetThreadCount(0);
  EXPECT_GT(s1.covered_pixels, 15000);
  std::printf("determinism: %lld splatted, %lld pixels covered\n",
              static_cast<long long>(s1.splatted), static_cast<long long>(s1.covered_pixels));
  EXPECT_EQ(s1.covered_pixels, s3.covered_pixels);
  EXPECT_EQ(s1.splatted, s3.splatted);
  for (const auto& [x, y] : {std::pair{&one.color, &three.color},
                             {&one.depth, &three.depth},
                             {&one.weight, &three.weight},
                             {&one.color, &tiles.color}}) {
    ASSERT_EQ(x->data.size(), y->data.size());
    EXPECT_EQ(std::memcmp(x->data.data(), y->data.data(), x->data.size() * sizeof(float)), 0);
  }
}

TEST(SplatTest, StretchAnisotropyMode) {
  const CameraIntrinsics cam = CameraIntrinsics::Pinhole(256, 64, 200, 200, 127.5, 31.5);
  SplatOptions opt;
  opt.mode = SplatMode::kStretchAnisotropy;
  for (const auto& [stretch, expected] : {std::pair{1.0, Eigen::Vector3f(0, 0, 1)},
                                          {2.0, Eigen::Vector3f(0, 1, 0)},
                                          {4.0, Eigen::Vector3f(1, 0, 0)},
                                          {8.0, Eigen::Vector3f(1, 0, 0)}}) {
    Cloud plane = Plane(5, 0.01, 1.0, Eigen::Vector3f(9, 9, 9));  // colours are ignored
    plane.p.row(0) *= stretch;
    plane.u.row(0) *= stretch;
    plane.v.row(0) *= stretch;
    SplatImages im;
    Splat(plane.View(), cam, Rigid3d(), opt, &im);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(im.color.at(127, 31, c), expected[c], 1e-5) << stretch;
  }
  const auto mid = StretchColor(std::sqrt(2.0));  // halfway from blue to green
  EXPECT_NEAR(mid[1], 0.5f, 1e-6f);
  EXPECT_NEAR(mid[2], 0.5f, 1e-6f);
}

TEST(SplatTest, RejectsBadInput) {
  SplatOptions o;
  o.cutoff_sigmas = 0;
  EXPECT_NE(o.Check(), "");
  o = {};
  o.depth_tolerance_rel = -1;
  EXPECT_NE(o.Check(), "");
  EXPECT_EQ(SplatOptions{}.Check(), "");
  Cloud c = Plane(1, 0.01, 1, Eigen::Vector3f(1, 1, 1));
  SplatSurfels s = c.View();
  EXPECT_EQ(s.Check(SplatMode::kColor), "");
  s.color = nullptr;
  EXPECT_NE(s.Check(SplatMode::kColor), "");
  EXPECT_EQ(s.Check(SplatMode::kStretchAnisotropy), "");
  Eigen::VectorXd radius(2);
  s.radius = &radius;
  EXPECT_NE(s.Check(SplatMode::kStretchAnisotropy), "");
}

}  // namespace
}  // namespace srf::render
