#include "core/camera.h"

#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "core/error.h"

namespace srf {
namespace {

CameraIntrinsics Distorted() {
  CameraIntrinsics c;
  c.width = 1360;
  c.height = 1032;
  c.params = {1510.5, 1498.25, 679.3, 517.8, -0.21, 0.083, 0.0011, -0.0007, -0.012};
  return c;
}

TEST(Camera, MatchesOpenCvProjectPoints) {
  const CameraIntrinsics c = Distorted();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> xy(-0.4, 0.4), z(0.5, 3.0);
  std::vector<cv::Point3d> pts;
  for (int i = 0; i < 2000; ++i) {
    const double zz = z(rng);
    pts.emplace_back(xy(rng) * zz, xy(rng) * zz, zz);
  }
  const cv::Matx33d K(c.params[0], 0, c.params[2], 0, c.params[1], c.params[3], 0, 0, 1);
  const std::vector<double> dist(c.params.begin() + 4, c.params.end());
  std::vector<cv::Point2d> cv_uv;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, dist, cv_uv);
  double worst = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    Eigen::Vector2d uv;
    ASSERT_TRUE(c.Project({pts[i].x, pts[i].y, pts[i].z}, &uv));
    worst = std::max(worst, (uv - Eigen::Vector2d(cv_uv[i].x, cv_uv[i].y)).norm());
  }
  EXPECT_LT(worst, 1e-9) << "largest pixel difference to cv::projectPoints";
}

TEST(Camera, BehindCameraRejected) {
  Eigen::Vector2d uv;
  EXPECT_FALSE(Distorted().Project({0.1, 0.1, -1.0}, &uv));
  EXPECT_FALSE(Distorted().Project({0.1, 0.1, 0.0}, &uv));
}

TEST(Camera, UnprojectInvertsProjectOverTheImage) {
  const CameraIntrinsics c = Distorted();
  double worst = 0;
  for (int y = 0; y < c.height; y += 37)
    for (int x = 0; x < c.width; x += 41) {
      const Eigen::Vector3d ray = c.Unproject({double(x), double(y)});
      Eigen::Vector2d uv;
      ASSERT_TRUE(c.Project(ray * 2.5, &uv));
      worst = std::max(worst, (uv - Eigen::Vector2d(x, y)).norm());
    }
  EXPECT_LT(worst, 1e-8);
}

TEST(Camera, ColmapRoundTripWithHalfPixelShift) {
  const CameraIntrinsics c = Distorted();
  EXPECT_EQ(c.ColmapModel(), "FULL_OPENCV");
  const auto p = c.ColmapParams();
  ASSERT_EQ(p.size(), 12u);
  EXPECT_DOUBLE_EQ(p[2], c.params[2] + 0.5);
  const CameraIntrinsics back =
      CameraIntrinsics::FromColmap(c.ColmapModel(), p, c.width, c.height, "t");
  for (int i = 0; i < kCameraNumParams; ++i) EXPECT_NEAR(back.params[i], c.params[i], 1e-12);
  CameraIntrinsics pin = CameraIntrinsics::Pinhole(640, 480, 500, 500, 319.5, 239.5);
  EXPECT_EQ(pin.ColmapModel(), "OPENCV");
  EXPECT_EQ(pin.ColmapParams().size(), 8u);
}

TEST(Camera, ColmapRejectsUnknownModelAndRationalTerms) {
  EXPECT_THROW(CameraIntrinsics::FromColmap("FISHEYE", {1, 2, 3}, 10, 10, "c.txt"), InputError);
  EXPECT_THROW(CameraIntrinsics::FromColmap("PINHOLE", {1, 2, 3}, 10, 10, "c.txt"), InputError);
  EXPECT_THROW(CameraIntrinsics::FromColmap("FULL_OPENCV", {1, 1, 1, 1, 0, 0, 0, 0, 0, 0.1, 0, 0},
                                            10, 10, "c.txt"),
               InputError);
  try {
    CameraIntrinsics::FromColmap("FISHEYE", {1}, 10, 10, "cameras.txt:3");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cameras.txt:3"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("FISHEYE"), std::string::npos);
  }
}

}  // namespace
}  // namespace srf
