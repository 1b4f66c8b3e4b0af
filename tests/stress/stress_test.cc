// The numerical stress suite: inputs at the edges where a method's arithmetic
// breaks — orientations over the whole sphere, near-singular and mirroring warps, degenerate
// ULR configurations, HDR pixels with no usable exposure, rank-deficient and constant PCA
// blocks, object scales from 1e-3 to 1e3 m, and single against double precision where single is
// stored. Every case asserts a bound and that nothing non-finite comes out; the largest errors are
// printed (and recorded as test properties) so a run shows how close each case is to its bound.
// Stage-specific stress (rig bundle adjustment, splatting, the renderer's warps) lives with the
// stage's tests.

#include <unistd.h>

#include <cmath>
#include <functional>
#include <numbers>
#include <random>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "acquire/hdr.h"
#include "build/pca.h"
#include "core/geometry.h"
#include "core/shading_frame.h"
#include "render/ulr.h"
#include "scan/surfels_ply.h"

namespace srf {
namespace {

void Report(const char* name, double value) {
  ::testing::Test::RecordProperty(name, std::to_string(value));
  std::printf("stress: %-48s %.3g\n", name, value);
}

Eigen::Vector3d Fibonacci(int i, int n) {
  const double z = 1 - 2 * (i + 0.5) / n, r = std::sqrt(std::max(0.0, 1 - z * z));
  const double a = i * std::numbers::pi * (3 - std::sqrt(5.0));
  return {r * std::cos(a), r * std::sin(a), z};
}

Eigen::Matrix3d FrameOf(const Eigen::Vector3d& n, double spin) {
  Eigen::Vector3d u, v;
  TangentFrame(n, &u, &v);
  const Eigen::Vector3d us = std::cos(spin) * u + std::sin(spin) * v;
  Eigen::Matrix3d r;
  r << us, n.cross(us), n;
  return r;
}

TEST(Stress, OrientationStorageOverTheWholeSphere) {
  // 20,000 normals, including the poles, times 8 tangent rotations.
  double worst = 0, worst_float = 0, largest_mrp = 0;
  const int n = 20000;
  for (int i = -2; i < n; ++i) {
    const Eigen::Vector3d normal = i == -2   ? Eigen::Vector3d(0, 0, -1)
                                   : i == -1 ? Eigen::Vector3d(0, 0, 1)
                                             : Fibonacci(i, n);
    for (int s = 0; s < 8; ++s) {
      const Eigen::Matrix3d r = FrameOf(normal, s * std::numbers::pi / 4);
      const Eigen::Vector3d sigma = RotationToMrp(Eigen::Quaterniond(r));
      ASSERT_TRUE(sigma.allFinite());
      largest_mrp = std::max(largest_mrp, sigma.norm());
      worst = std::max(worst, (MrpToRotation(sigma).toRotationMatrix() - r).norm());
      const Eigen::Vector3d sf = sigma.cast<float>().cast<double>();
      worst_float = std::max(worst_float, (MrpToRotation(sf).toRotationMatrix() - r).norm());
    }
  }
  Report("orientation round trip, double (Frobenius)", worst);
  Report("orientation round trip, float32 storage", worst_float);
  Report("largest |mrp|", largest_mrp);
  EXPECT_LT(worst, 1e-12);
  EXPECT_LT(worst_float, 1e-6);
  EXPECT_LE(largest_mrp, 1 + 1e-12);
}

// The warped frame for a Jacobian: always a rotation, the fall-back named.
struct FrameCase {
  const char* name;
  Eigen::Matrix3d j;
  FrameFallback expected;
};

TEST(Stress, WarpedFrameIsARotationForSingularFoldingAndMirroringWarps) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g;
  double worst_orthonormality = 0;
  const Eigen::Matrix3d id = Eigen::Matrix3d::Identity();
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Matrix3d r0 =
        Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized().toRotationMatrix();
    const Eigen::Vector3d u0 = r0.col(0), v0 = r0.col(1), n0 = r0.col(2);
    std::vector<FrameCase> cases = {
        {"identity", id, FrameFallback::kNone},
        {"rank 2 in the tangent plane", id - u0 * u0.transpose(), FrameFallback::kCollapsed},
        {"rank 1", u0 * u0.transpose(), FrameFallback::kCollapsed},
        {"zero", Eigen::Matrix3d::Zero(), FrameFallback::kCollapsed},
        {"fold (v onto -u)", id - v0 * v0.transpose() - u0 * v0.transpose(),
         FrameFallback::kFolded},
        {"mirror through the tangent plane", id - 2 * n0 * n0.transpose(),
         FrameFallback::kMirrored},
        {"near-singular 1e-12", 1e-12 * id + u0 * u0.transpose(), FrameFallback::kCollapsed},
        {"NaN", id * std::numeric_limits<double>::quiet_NaN(), FrameFallback::kNonFinite},
        {"Inf", id * std::numeric_limits<double>::infinity(), FrameFallback::kNonFinite},
    };
    for (const FrameCase& c : cases) {
      Eigen::Matrix3d l;
      const FrameFallback f = ShadingRotationFromJacobian(c.j, r0, &l);
      ASSERT_TRUE(l.allFinite()) << c.name;
      EXPECT_EQ(f, c.expected) << c.name << ": got " << FrameFallbackName(f);
      worst_orthonormality = std::max(worst_orthonormality, (l.transpose() * l - id).norm());
      EXPECT_NEAR(l.determinant(), 1, 1e-12) << c.name;
    }
  }
  Report("warped frame |LᵀL − I| over degenerate warps", worst_orthonormality);
  EXPECT_LT(worst_orthonormality, 1e-12);
}

TEST(Stress, WarpedFrameDoesNotDependOnTheObjectScale) {
  // A sheared, stretched Jacobian at scales 1e-3 .. 1e3: derivatives are dimensionless, and a
  // uniform scale of J must leave L unchanged.
  const Eigen::Matrix3d r0 = FrameOf(Eigen::Vector3d(0.3, -0.5, 0.8).normalized(), 0.4);
  Eigen::Matrix3d j;
  j << 1.3, 0.4, 0, -0.1, 0.8, 0.2, 0.05, 0, 1.1;
  Eigen::Matrix3d reference;
  ShadingRotationFromJacobian(j, r0, &reference);
  double worst = 0;
  for (double scale = 1e-3; scale <= 1e3 * 1.001; scale *= 10) {
    Eigen::Matrix3d l;
    EXPECT_EQ(ShadingRotationFromJacobian(scale * j, r0, &l), FrameFallback::kNone);
    worst = std::max(worst, (l - reference).norm());
  }
  Report("warped frame change over scales 1e-3..1e3", worst);
  EXPECT_LT(worst, 1e-13);
}

TEST(Stress, UlrWeightsStayFiniteForCoincidentOccludedAndTooFewViews) {
  using render::BlendList;
  using render::BlendStats;
  using render::CapturedView;
  // Views: 6 coincident cameras, then a ring of 8; the tests ask for more views than exist, for
  // none visible, and for directions that are zero or NaN.
  std::vector<CapturedView> views;
  for (int i = 0; i < 6; ++i) views.push_back({i, Eigen::Vector3d(1, 0, 0.2), 800});
  for (int i = 0; i < 8; ++i) {
    const double a = 2 * std::numbers::pi * i / 8;
    views.push_back({6 + i, Eigen::Vector3d(std::cos(a), std::sin(a), 0.3), 800});
  }
  for (double scale : {1e-3, 1.0, 1e3}) {
    std::vector<CapturedView> scaled = views;
    for (auto& v : scaled) v.centre_in_acq *= scale;
    const render::ViewSet set(scaled, Eigen::Vector3d::Zero());
    BlendStats stats;
    int queries = 0;
    for (int k : {1, 4, 13, 14, render::kMaxBlend}) {
      for (int occlusion = 0; occlusion < 3; ++occlusion) {
        auto visible = [&](int index, bool relaxed) {
          if (occlusion == 0) return true;
          if (occlusion == 1) return false;  // every view occluded
          return relaxed || index < 6;       // only the coincident ones, strictly
        };
        for (const Eigen::Vector3d& dir :
             {Eigen::Vector3d(1, 0, 0.2), Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 0, 0),
              Eigen::Vector3d(std::nan(""), 0, 1)}) {
          BlendList out;
          set.Blend(Eigen::Vector3d(0.01, 0, 0.02) * scale, dir, k, visible, &out, &stats);
          ++queries;
          double sum = 0;
          ASSERT_LE(out.size, k);
          for (int e = 0; e < out.size; ++e) {
            ASSERT_TRUE(std::isfinite(out[e].weight));
            ASSERT_GE(out[e].weight, 0);
            ASSERT_GE(out[e].index, 0);
            ASSERT_LT(out[e].index, set.size());
            sum += out[e].weight;
          }
          if (out.size > 0) EXPECT_NEAR(sum, 1, 1e-12);
        }
      }
    }
    EXPECT_EQ(stats.queries, queries);
    EXPECT_EQ(stats.regular + stats.exact + stats.few_valid + stats.uniform + stats.relaxed +
                  stats.nearest,
              stats.queries);
    EXPECT_GT(stats.invalid_input, 0);
  }
}

TEST(Stress, HdrMergeOfPixelsSaturatedOrBlackInEveryExposure) {
  // 4 exposures over 1e-6 .. 1 s; columns: saturated in all, black in all, alternating, normal.
  const int w = 4, h = 2;
  acquire::Bracket b;
  for (double t : {1e-6, 1e-4, 1e-2, 1.0}) {
    cv::Mat m(h, w, CV_16UC3);
    for (int y = 0; y < h; ++y) {
      m.at<cv::Vec3w>(y, 0) = cv::Vec3w(4095, 4095, 4095);
      m.at<cv::Vec3w>(y, 1) = cv::Vec3w(0, 0, 0);
      m.at<cv::Vec3w>(y, 2) = t < 1e-3 ? cv::Vec3w(0, 0, 0) : cv::Vec3w(4095, 4095, 4095);
      const double v = std::min(4095.0, 100 + 3000 * t);
      m.at<cv::Vec3w>(y, 3) = cv::Vec3w(uint16_t(v), uint16_t(v), uint16_t(v));
    }
    b.images.push_back(m);
    b.exposure_s.push_back(t);
  }
  const acquire::ResponseCurve linear = acquire::ResponseCurve::Linear(4096, 3, 16, 4000);
  const acquire::HdrResult r = acquire::MergeHdr(b, linear);
  for (float v : r.radiance.data) ASSERT_TRUE(std::isfinite(v));
  for (int y = 0; y < h; ++y) {
    EXPECT_EQ(r.flags.at<uint8_t>(y, 0), acquire::kHdrSaturated);
    EXPECT_EQ(r.flags.at<uint8_t>(y, 1), acquire::kHdrBlack);
    EXPECT_NE(r.flags.at<uint8_t>(y, 2), acquire::kHdrOk);
    EXPECT_EQ(r.flags.at<uint8_t>(y, 3), acquire::kHdrOk);
    EXPECT_GT(r.radiance.at(0, y, 0), 0);  // clamped to the bracket's limit, not 0 or Inf
    EXPECT_EQ(r.radiance.at(1, y, 0), 0);
  }
  // The alternating column (black when short, saturated when long) has no usable exposure either.
  EXPECT_EQ(r.saturated_pixels + r.black_pixels, 3 * h);
  EXPECT_GE(r.saturated_pixels, h);
  EXPECT_GE(r.black_pixels, h);
}

// Compresses a 16x16 view of `lamps` images made by value(l, x, y, c) and returns, per 8x8
// block, the error measure of build/pca.h: the RMS error over lamps, pixels and channels relative
// to max(block RMS, pca_floor × view RMS). Checks every decoded value is finite.
std::vector<double> PcaBlockErrors(int lamps, const std::function<float(int, int, int, int)>& value,
                                   CompressedView* view) {
  const int size = 16;
  std::vector<Image> images(lamps, Image(size, size, 3));
  double view_sq = 0;
  for (int l = 0; l < lamps; ++l)
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x)
        for (int c = 0; c < 3; ++c) {
          images[l].at(x, y, c) = value(l, x, y, c);
          view_sq += double(images[l].at(x, y, c)) * images[l].at(x, y, c);
        }
  const double floor =
      build::PcaOptions{}.pca_floor * std::sqrt(view_sq / (lamps * size * size * 3));
  *view = build::CompressView(images, cv::Mat(size, size, CV_8UC1, cv::Scalar(255)), {});
  std::vector<double> errors;
  for (int by = 0; by < 2; ++by)
    for (int bx = 0; bx < 2; ++bx) {
      double err = 0, ref = 0;
      for (int l = 0; l < lamps; ++l) {
        const Image d = build::DecodeLampImage(*view, l);
        for (int y = 8 * by; y < 8 * by + 8; ++y)
          for (int x = 8 * bx; x < 8 * bx + 8; ++x)
            for (int c = 0; c < 3; ++c) {
              const double t = images[l].at(x, y, c), e = d.at(x, y, c) - t;
              EXPECT_TRUE(std::isfinite(d.at(x, y, c)));
              err += e * e;
              ref += t * t;
            }
      }
      const double n = lamps * 64 * 3;
      errors.push_back(std::sqrt(err / n) / std::max(std::sqrt(ref / n), floor));
    }
  return errors;
}

TEST(Stress, PcaOfConstantRankDeficientZeroAndExtremeBlocks) {
  // Blocks, raster order: constant over the lamps, rank one, zero, and a pattern that alternates
  // with the lamp (rank one after the mean).
  CompressedView view;
  std::vector<double> e = PcaBlockErrors(
      12,
      [](int l, int x, int y, int c) {
        if (x < 8 && y < 8) return 0.3f + 0.01f * float(x + c);
        if (x >= 8 && y < 8) return float(l + 1) * 0.02f * float(1 + y + c);
        if (x < 8) return 0.0f;
        return (x + y + l) % 2 ? 2.0f : 0.1f;
      },
      &view);
  EXPECT_EQ(view.num_components[view.slot[0]], 0);  // constant: the mean alone
  EXPECT_LE(view.num_components[view.slot[1]], 1);  // rank one
  EXPECT_EQ(view.mean_scale[view.slot[2]], 0);      // zero: black
  EXPECT_LE(view.num_components[view.slot[3]], 1);
  double worst = *std::max_element(e.begin(), e.end());
  // Values from 1e-20 to 1e6, beyond half-float range before the block's scale: the same bound.
  std::vector<double> extreme = PcaBlockErrors(
      12,
      [](int l, int x, int y, int c) {
        if (x < 8 && y < 8) return 1e-20f * float(1 + c);
        if (x >= 8 && y < 8) return 1e6f * float(1 + (l % 3));
        return (x + y + l + c) % 2 ? 1e6f : 1e-20f;
      },
      &view);
  worst = std::max(worst, *std::max_element(extreme.begin(), extreme.end()));
  Report("PCA worst block error (build/pca.h measure)", worst);
  EXPECT_LT(worst, build::PcaOptions{}.pca_error + 1e-3);  // the target, after half storage
}

TEST(Stress, SinglePrecisionStorageAgainstDouble) {
  // Surfel positions are stored as float32 in hull/surfels.ply: the largest difference from the
  // double values over object sizes 1e-3 .. 1e3 m must stay below 1e-6 of the object size.
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_stress_float_{}", ::getpid());
  double worst_relative = 0;
  for (double scale = 1e-3; scale <= 1e3 * 1.001; scale *= 10) {
    SurfelSet s;
    s.Resize(1000);
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u(-1, 1);
    for (int i = 0; i < 1000; ++i) {
      s.p0.col(i) = scale * Eigen::Vector3d(u(rng), u(rng), u(rng));
      s.SetFrame(i, FrameOf(Fibonacci(i, 1000), 0.3 * i));
      s.radius[i] = 0.01 * scale;
      s.colour.col(i).setConstant(128);
    }
    WriteSurfelsPly(dir / "s.ply", s);
    const SurfelSet back = ReadSurfelsPly(dir / "s.ply");
    for (int i = 0; i < 1000; ++i) {
      worst_relative = std::max(worst_relative, (back.p0.col(i) - s.p0.col(i)).norm() / scale);
      ASSERT_NEAR(back.radius[i] / s.radius[i], 1, 1e-6);
    }
  }
  fs::remove_all(dir);
  Report("surfel position float32 vs double, relative to size", worst_relative);
  EXPECT_LT(worst_relative, 1e-6);
}

}  // namespace
}  // namespace srf
