#include "scan/surfels_ply.h"

#include <unistd.h>

#include <random>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "core/error.h"
#include "core/geometry.h"

namespace srf {
namespace {

SurfelSet RandomSurfels(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0.001, 0.01);
  SurfelSet s;
  s.Resize(n);
  for (int i = 0; i < n; ++i) {
    s.p0.col(i) = Eigen::Vector3d(g(rng), g(rng), g(rng)) * 0.1;
    Eigen::Vector3d normal(g(rng), g(rng), g(rng));
    if (i == 0) normal = -Eigen::Vector3d::UnitZ();  // straight down: the paper's singular case
    normal.normalize();
    Eigen::Vector3d t, b;
    TangentFrame(normal, &t, &b);
    Eigen::Matrix3d r;
    r << t, b, normal;
    s.SetFrame(i, r);
    s.radius[i] = u(rng);
    s.colour.col(i) << uint8_t(i), uint8_t(2 * i), uint8_t(3 * i);
  }
  return s;
}

TEST(Surfels, PlyRoundTripKeepsEveryAttributeToFloatPrecision) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_surfels_test_{}", ::getpid());
  fs::remove_all(dir);
  const SurfelSet s = RandomSurfels(500, 3);
  WriteSurfelsPly(dir / "surfels.ply", s);
  const SurfelSet back = ReadSurfelsPly(dir / "surfels.ply");
  ASSERT_EQ(back.size(), s.size());
  for (int64_t i = 0; i < s.size(); ++i) {
    EXPECT_LT((back.p0.col(i) - s.p0.col(i)).norm(), 1e-7);
    EXPECT_LT((back.Frame(i) - s.Frame(i)).norm(), 1e-6) << i;
    EXPECT_NEAR(back.radius[i], s.radius[i], 1e-9);
    EXPECT_EQ(back.colour.col(i), s.colour.col(i));
  }
  EXPECT_LT((back.Normal(0) + Eigen::Vector3d::UnitZ()).norm(), 1e-6);
  fs::remove_all(dir);
}

TEST(Surfels, RejectsTruncatedInflatedAndForeignFiles) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_surfels_bad_{}", ::getpid());
  fs::remove_all(dir);
  WriteSurfelsPly(dir / "s.ply", RandomSurfels(10, 1));
  const std::string good = ReadFile(dir / "s.ply");
  auto rejects = [&](const std::string& bytes, const std::string& what) {
    WriteFileAtomic(dir / "bad.ply", bytes);
    try {
      ReadSurfelsPly(dir / "bad.ply");
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
      return;
    }
    ADD_FAILURE() << "accepted a file that should name " << what;
  };
  rejects(good.substr(0, good.size() - 7), "records");
  std::string inflated = good;
  inflated.replace(inflated.find("element vertex 10"), 17, "element vertex 1152921504606846976");
  rejects(inflated, "records");
  std::string ascii = good;
  ascii.replace(ascii.find("binary_little_endian"), 20, "ascii");
  rejects(ascii, "binary_little_endian");
  rejects("solid stl\n", "PLY");
  std::string noradius = good;
  noradius.replace(noradius.find("property float radius"), 21, "property float rdius_");
  rejects(noradius, "radius");
  SurfelSet nan = RandomSurfels(3, 2);
  nan.radius[1] = -1;
  EXPECT_THROW(WriteSurfelsPly(dir / "neg.ply", nan), InputError);
  EXPECT_FALSE(fs::exists(dir / "neg.ply"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace srf
