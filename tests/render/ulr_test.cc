#include "render/ulr.h"

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <new>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/rig.h"

// Counts every allocation through the global operator new of this test binary, so a test can
// check that a code path allocates nothing.
namespace {
std::atomic<int64_t> g_allocations{0};
}  // namespace

[[gnu::noinline]] void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace srf::render {
namespace {

// Keeps the probe allocation of QueriesDoNotAllocate from being optimised away.
volatile void* g_sink = nullptr;

Rig LoadTestRig(const std::string& name) {
  return LoadRig(fs::path(SRF_SOURCE_DIR) / "configs" / "rigs" / (name + ".yaml"));
}

Eigen::Vector3d RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  Eigen::Vector3d d(g(rng), g(rng), g(rng));
  return d.normalized();
}

// A point within `radius` of `centre`, uniform in the ball.
Eigen::Vector3d RandomPoint(std::mt19937_64& rng, const Eigen::Vector3d& centre, double radius) {
  std::uniform_real_distribution<double> u(0, 1);
  return centre + radius * std::cbrt(u(rng)) * RandomUnit(rng);
}

// A deterministic pseudo-random occlusion: view i is hidden from query q with probability about
// `hidden` at the strict test and half that at the relaxed one.
struct HashVisibility {
  uint64_t query;
  double hidden;
  bool operator()(int view, bool relaxed) const {
    uint64_t h = (query * 0x9E3779B97F4A7C15ull) ^ (uint64_t(view) * 0xC2B2AE3D27D4EB4Full);
    h ^= h >> 29;
    h *= 0xBF58476D1CE4E5B9ull;
    h ^= h >> 32;
    const double x = double(h % 1000000) / 1e6;
    return x >= (relaxed ? hidden / 2 : hidden);
  }
};

void ExpectWellFormed(const BlendList& b, int max_size) {
  ASSERT_GE(b.size, 1);
  ASSERT_LE(b.size, max_size);
  double sum = 0;
  for (int e = 0; e < b.size; ++e) {
    ASSERT_TRUE(std::isfinite(b[e].weight));
    ASSERT_GT(b[e].weight, 0);
    if (e > 0) {
      ASSERT_LE(b[e].weight, b[e - 1].weight + 1e-15);  // ascending penalty
    }
    sum += b[e].weight;
  }
  EXPECT_NEAR(sum, 1.0, 1e-12);
}

// Returns the largest weight difference; fails on any difference in views or path.
double ExpectSame(const BlendList& a, const BlendList& b) {
  EXPECT_EQ(a.size, b.size);
  EXPECT_EQ(int(a.path), int(b.path));
  double worst = 0;
  for (int e = 0; e < std::min(a.size, b.size); ++e) {
    EXPECT_EQ(a[e].index, b[e].index) << "entry " << e;
    worst = std::max(worst, std::abs(a[e].weight - b[e].weight));
  }
  EXPECT_LE(worst, 1e-12);
  return worst;
}

void ExpectSameStats(const BlendStats& a, const BlendStats& b) {
  EXPECT_EQ(a.queries, b.queries);
  EXPECT_EQ(a.regular, b.regular);
  EXPECT_EQ(a.exact, b.exact);
  EXPECT_EQ(a.few_valid, b.few_valid);
  EXPECT_EQ(a.uniform, b.uniform);
  EXPECT_EQ(a.relaxed, b.relaxed);
  EXPECT_EQ(a.nearest, b.nearest);
  EXPECT_EQ(a.invalid_input, b.invalid_input);
}

// The indexed lamp blend equals the brute force on random queries of every view of the rig.
void ExpectLampsEqualBruteForce(const Rig& rig, const BlendOptions& options) {
  const ViewSet views = ViewSet::FromRig(rig);
  const LampSet lamps = LampSet::FromRig(rig, views.ObjectCentre(), options);
  ASSERT_EQ(lamps.NumGroups(), rig.turntable.steps);
  ASSERT_EQ(lamps.NumLamps(0), rig.NumLampDirections());
  const bool failed_before = ::testing::Test::HasFailure();
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int> kd(1, 8), vd(0, views.size() - 1);
  // Random directions and near ties counted apart: every random query is a regular blend.
  BlendStats indexed, brute, tie_indexed, tie_brute;
  double worst = 0;
  const int n = 5000;
  int ties = 0;
  for (int q = 0; q < n; ++q) {
    const int view = vd(rng), k = kd(rng);
    Eigen::Vector3d l = RandomUnit(rng);
    const bool tie = q % 4 == 0;
    if (tie) {
      ++ties;
      // Halfway between two lamps: a tie in angle up to rounding, which the order must break
      // the same way in both searches.
      std::uniform_int_distribution<int> jd(0, lamps.NumLamps(view) - 1);
      l = (lamps.Direction(view, jd(rng)) + lamps.Direction(view, jd(rng))).normalized();
      if (!l.allFinite()) l = RandomUnit(rng);
    }
    BlendList a, b;
    lamps.Blend(view, l, k, &a, tie ? &tie_indexed : &indexed);
    lamps.BlendBruteForce(view, l, k, &b, tie ? &tie_brute : &brute);
    ExpectWellFormed(a, k);
    worst = std::max(worst, ExpectSame(a, b));
    if (::testing::Test::HasFailure() && !failed_before) FAIL() << "query " << q;
  }
  ExpectSameStats(indexed, brute);
  ExpectSameStats(tie_indexed, tie_brute);
  EXPECT_EQ(indexed.regular, n - ties);
  std::printf("[ %s ] %d lamp queries: max |w_indexed - w_brute| = %.3g, exhaustive %lld\n",
              rig.name.c_str(), n, worst, (long long)indexed.exhaustive);
}

class UlrRigTest : public ::testing::TestWithParam<std::string> {};

// The indexed search equals the brute force: points anywhere in the object's bounding ball
// (so the bound δ = asin(r / d_min) matters), any direction, k from 1 to 10, with and without
// the resolution term, and pseudo-random occlusion from none to all.
TEST_P(UlrRigTest, IndexedViewsEqualBruteForce) {
  const Rig rig = LoadTestRig(GetParam());
  const ViewSet views = ViewSet::FromRig(rig);
  ASSERT_EQ(views.size(), rig.NumViews());
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> kd(1, 10);
  std::uniform_real_distribution<double> u(0, 1);
  BlendStats indexed, brute;
  double worst = 0;
  const int n = 5000;
  for (int q = 0; q < n; ++q) {
    const Eigen::Vector3d p0 = RandomPoint(rng, views.ObjectCentre(), 0.3);
    const Eigen::Vector3d v = RandomUnit(rng);
    const int k = kd(rng);
    const double footprint = u(rng) < 0.5 ? 0.0 : 1e-3 * (0.5 + u(rng));
    // 10% of queries see nothing at the strict test, 2% nothing at all.
    const double hidden = q % 50 == 0 ? 2.0 : q % 10 == 0 ? 1.0 : 0.4 * u(rng);
    const HashVisibility vis{uint64_t(q), hidden};
    BlendList a, b;
    views.Blend(p0, v, k, vis, &a, &indexed, footprint);
    views.BlendBruteForce(p0, v, k, vis, &b, &brute, footprint);
    ExpectWellFormed(a, k);
    worst = std::max(worst, ExpectSame(a, b));
    if (HasFailure()) FAIL() << "query " << q;
  }
  ExpectSameStats(indexed, brute);
  EXPECT_EQ(indexed.queries, n);
  EXPECT_GT(indexed.regular, n / 2);
  EXPECT_GT(indexed.relaxed, 0);
  EXPECT_GT(indexed.nearest, 0);
  // Exhaustive scans: the all-occluded queries, and k-d searches that needed > 128 candidates.
  EXPECT_LT(indexed.exhaustive, n / 4);
  std::printf(
      "[ %s ] %d queries: max |w_indexed - w_brute| = %.3g, regular %lld, few_valid %lld, "
      "relaxed %lld, nearest %lld, exhaustive %lld\n",
      GetParam().c_str(), n, worst, (long long)indexed.regular, (long long)indexed.few_valid,
      (long long)indexed.relaxed, (long long)indexed.nearest, (long long)indexed.exhaustive);
}

// Both lamp searches: the dot-product scan (the default for these rigs' 24 and 60 lamps) and the
// k-d tree (lamp_scan_max = 0).
TEST_P(UlrRigTest, IndexedLampsEqualBruteForce) {
  for (const int scan_max : {256, 0}) {
    SCOPED_TRACE(scan_max);
    BlendOptions options;
    options.lamp_scan_max = scan_max;
    ExpectLampsEqualBruteForce(LoadTestRig(GetParam()), options);
  }
}

// Candidates for a cone of directions: a blend among them equals the brute force for every
// direction within eps of the cone's axis, up to the edge of the cone.
TEST_P(UlrRigTest, LampCandidatesCoverTheirCone) {
  const Rig rig = LoadTestRig(GetParam());
  const ViewSet views = ViewSet::FromRig(rig);
  const LampSet lamps = LampSet::FromRig(rig, views.ObjectCentre());
  std::mt19937_64 rng(13);
  std::uniform_int_distribution<int> kd(1, 6), vd(0, views.size() - 1);
  std::uniform_real_distribution<double> u(0, 1);
  int64_t compared = 0, fewer = 0;
  for (int c = 0; c < 400; ++c) {
    const int view = vd(rng), k = kd(rng);
    const double eps = c % 2 ? 0.03 : 0.2;
    const Eigen::Vector3d q0 = RandomUnit(rng);
    std::array<int32_t, 64> cand;
    const int count =
        lamps.GroupCandidates(lamps.GroupOfView(view), q0, k, eps, int(cand.size()), cand.data());
    ASSERT_GT(count, 0);
    fewer += count < lamps.NumLamps(view);
    for (int q = 0; q < 20; ++q) {
      // A direction at angle eps · s from q0 (s = 1 on the cone's edge for a quarter of them).
      const Eigen::Vector3d side = q0.cross(RandomUnit(rng)).normalized();
      const double s = q % 4 == 0 ? 1.0 : u(rng);
      const Eigen::Vector3d l = Eigen::AngleAxisd(eps * s, side) * q0;
      BlendList a, b;
      BlendStats sa, sb;
      lamps.BlendAmong(view, l, k, cand.data(), count, &a, &sa);
      lamps.BlendBruteForce(view, l, k, &b, &sb);
      ExpectSame(a, b);
      ++compared;
      if (HasFailure()) FAIL() << "cone " << c << " query " << q;
    }
  }
  EXPECT_EQ(compared, 400 * 20);
  EXPECT_GT(fewer, 300);  // the lists are shorter than the group: something was left out
}

// The cube-map cells: a blend through a direction's cell equals the brute force, for random
// directions and for directions on cell corners, cube edges and the axes (the cells' borders),
// with k from 1 to 6; most cells have candidates (the rest go to the full search).
TEST_P(UlrRigTest, LampCellsEqualBruteForce) {
  const Rig rig = LoadTestRig(GetParam());
  const ViewSet views = ViewSet::FromRig(rig);
  const LampSet lamps = LampSet::FromRig(rig, views.ObjectCentre());
  std::mt19937_64 rng(29);
  std::uniform_int_distribution<int> vd(0, views.size() - 1);
  for (int k = 1; k <= 6; k += 5) {
    const LampCells cells(lamps, k, 8);
    int64_t compared = 0;
    auto check = [&](const Eigen::Vector3d& l) {
      const int view = vd(rng);
      BlendList a, b;
      BlendStats sa, sb;
      cells.Blend(view, l.normalized(), &a, &sa);
      lamps.BlendBruteForce(view, l.normalized(), k, &b, &sb);
      ExpectSame(a, b);
      ++compared;
    };
    for (int i = 0; i < 3000; ++i) check(RandomUnit(rng));
    // Points on the cells' borders: every corner of the 8×8 grid of each face.
    for (int face = 0; face < 6; ++face)
      for (int r = 0; r <= 8; ++r)
        for (int c = 0; c <= 8; ++c) check(LampCells::CellPoint(face, -1 + r / 4.0, -1 + c / 4.0));
    if (HasFailure()) FAIL() << "k " << k;
    EXPECT_EQ(compared, 3000 + 6 * 81);
    EXPECT_GT(cells.FilledCells(), 0);
    // Cells 14° wide hold the few candidates of k = 1 nearly everywhere; k = 6 needs more than
    // fit in many of them (those go to the full search: still equal, as checked).
    if (k == 1) EXPECT_GT(cells.CellsWithCandidates(), cells.FilledCells() * 9 / 10);
  }
  // The renderer's cells (24 per face side) with its k = 2: candidates nearly everywhere.
  const LampCells cells(lamps, 2);
  BlendList a;
  BlendStats sa;
  for (int i = 0; i < 3000; ++i) cells.Blend(vd(rng), RandomUnit(rng), &a, &sa);
  std::printf("[ %s ] k = 2: %lld cells filled, %lld with candidates\n", GetParam().c_str(),
              (long long)cells.FilledCells(), (long long)cells.CellsWithCandidates());
  EXPECT_GT(cells.CellsWithCandidates(), cells.FilledCells() * 9 / 10);
}

// Against std::atan2: angles from 1e-14 rad to π, both signs of x, and around the reduction's
// borders (tan π/16, tan 3π/16, 1); within 3 units in the last place of the larger of the two.
TEST(UlrTest, Atan2NonNegativeMatchesStdAtan2) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(0, 1), exponent(-14, 2);
  auto check = [](double y, double x) {
    const double ours = ulr_detail::Atan2NonNegative(y, x), ref = std::atan2(y, x);
    const double ulp = std::nextafter(std::max(ours, ref), 10.0) - std::max(ours, ref);
    EXPECT_LE(std::abs(ours - ref), 3 * ulp) << "y " << y << " x " << x;
  };
  for (int i = 0; i < 200000; ++i) {
    const double y = unit(rng) * std::pow(10.0, exponent(rng));
    const double x = (unit(rng) - 0.5) * std::pow(10.0, exponent(rng));
    check(y, x);
    check(y, std::abs(x));
  }
  for (double t : {0.19891236737965800691, 0.66817863791929891999, 1.0})
    for (double f : {1 - 1e-15, 1.0, 1 + 1e-15}) {
      check(t * f, 1.0);
      check(1.0, t * f);
      check(t * f, -1.0);
    }
  // The edges std::atan2 defines: zeros, infinities, NaN.
  EXPECT_EQ(ulr_detail::Atan2NonNegative(0.0, 0.0), 0.0);
  EXPECT_EQ(ulr_detail::Atan2NonNegative(0.0, -0.0), std::numbers::pi);
  EXPECT_EQ(ulr_detail::Atan2NonNegative(0.0, -2.0), std::numbers::pi);
  EXPECT_EQ(ulr_detail::Atan2NonNegative(3.0, 0.0), std::numbers::pi / 2);
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(ulr_detail::Atan2NonNegative(inf, inf), std::atan2(inf, inf));
  EXPECT_EQ(ulr_detail::Atan2NonNegative(1.0, -inf), std::numbers::pi);
  EXPECT_TRUE(std::isnan(ulr_detail::Atan2NonNegative(1.0, std::nan(""))));
  EXPECT_TRUE(std::isnan(ulr_detail::Atan2NonNegative(std::nan(""), 1.0)));
}

TEST(UlrTest, LampCellOfAPointIsTheCellItWasMadeFrom) {
  constexpr int n = 5;
  for (int face = 0; face < 6; ++face)
    for (int row = 0; row < n; ++row)
      for (int col = 0; col < n; ++col) {
        const double a = -1 + 2.0 * (col + 0.5) / n, b = -1 + 2.0 * (row + 0.5) / n;
        EXPECT_EQ(LampCells::CellOf(LampCells::CellPoint(face, a, b), n),
                  (face * n + row) * n + col);
      }
  EXPECT_EQ(LampCells::CellOf(Eigen::Vector3d::Zero(), n), 0);
  EXPECT_EQ(LampCells::CellOf(Eigen::Vector3d(std::nan(""), 0, 1), n),
            LampCells::CellOf(Eigen::Vector3d(std::nan(""), 0, 1), n));
}

// A query exactly along a captured view (v = the unit direction from p0 to that camera centre)
// has angular penalty ~1e-16 ≤ exact_epsilon = 1e-9: that view alone, weight 1. A millionth of a
// radian off, it blends with its neighbours again.
TEST_P(UlrRigTest, QueryAlongCapturedViewGivesWeightOne) {
  const Rig rig = LoadTestRig(GetParam());
  const ViewSet views = ViewSet::FromRig(rig);
  std::mt19937_64 rng(3);
  BlendStats stats;
  for (int i = 0; i < views.size(); ++i) {
    const Eigen::Vector3d p0 = RandomPoint(rng, views.ObjectCentre(), 0.1);
    const Eigen::Vector3d v = (views.view(i).centre_in_acq - p0).normalized();
    BlendList b;
    views.Blend(p0, v, 4, AllVisible{}, &b, &stats);
    ASSERT_EQ(b.size, 1) << "view " << i;
    EXPECT_EQ(b[0].index, i);
    EXPECT_EQ(b[0].weight, 1.0);
    EXPECT_EQ(int(b.path), int(BlendPath::kExact));
    // A coarser output than the capture (footprint 1 cm/pixel) adds no resolution penalty.
    views.Blend(p0, v, 4, AllVisible{}, &b, &stats, 1e-2);
    EXPECT_EQ(b.size, 1);
    EXPECT_EQ(b[0].index, i);
    const Eigen::Vector3d off = Eigen::AngleAxisd(1e-6, v.unitOrthogonal()).toRotationMatrix() * v;
    views.Blend(p0, off, 4, AllVisible{}, &b, &stats);
    EXPECT_EQ(b.size, 4);
    EXPECT_EQ(b[0].index, i);
    EXPECT_GT(b[0].weight, 0.25);
    EXPECT_LT(b[0].weight, 1.0);
  }
  EXPECT_EQ(stats.exact, 2 * views.size());
}

TEST_P(UlrRigTest, LampQueryAlongCapturedLampGivesWeightOne) {
  const Rig rig = LoadTestRig(GetParam());
  const ViewSet views = ViewSet::FromRig(rig);
  const LampSet lamps = LampSet::FromRig(rig, views.ObjectCentre());
  BlendStats stats;
  for (int view = 0; view < views.size(); view += 5) {
    for (int j = 0; j < lamps.NumLamps(view); ++j) {
      BlendList b;
      lamps.Blend(view, lamps.Direction(view, j), 3, &b, &stats);
      ASSERT_EQ(b.size, 1);
      EXPECT_EQ(b[0].index, j);
      EXPECT_EQ(b[0].weight, 1.0);
    }
  }
  EXPECT_EQ(stats.exact, stats.queries);
  // The lamp directions follow the table: the same lamp differs between steps (the object turns
  // under the arm), and agrees with Rig::LampPositionInAcq.
  const Eigen::Vector3d d0 = lamps.Direction(0, 0);
  const Eigen::Vector3d d1 = lamps.Direction(int(rig.cameras.size()), 0);
  EXPECT_GT(std::acos(std::clamp(d0.dot(d1), -1.0, 1.0)), 1e-3);
  EXPECT_LT((d1 - (rig.LampPositionInAcq(0, 0, 1) - views.ObjectCentre()).normalized()).norm(),
            1e-15);
}

INSTANTIATE_TEST_SUITE_P(Rigs, UlrRigTest, ::testing::Values("sim-small", "sim-doll"));

// Three views on a circle about z, 30 degrees apart.
ViewSet ThreeViews(double scale = 1) {
  std::vector<CapturedView> v;
  for (int i = 0; i < 3; ++i) {
    const double a = i * std::numbers::pi / 6;
    v.push_back({i, scale * Eigen::Vector3d(std::cos(a), std::sin(a), 0), 800});
  }
  return ViewSet(v, Eigen::Vector3d::Zero());
}

TEST(UlrTest, KLargerThanTheViewsUsesAllWithAMargin) {
  const ViewSet views = ThreeViews();
  const Eigen::Vector3d v = Eigen::Vector3d(1, 0.2, 0).normalized();
  for (int k : {3, 8, 100}) {
    BlendList a, b;
    BlendStats sa, sb;
    views.Blend(Eigen::Vector3d::Zero(), v, k, AllVisible{}, &a, &sa);
    views.BlendBruteForce(Eigen::Vector3d::Zero(), v, k, AllVisible{}, &b, &sb);
    ExpectSame(a, b);
    ASSERT_EQ(a.size, 3);  // all three, the worst with a positive weight
    EXPECT_EQ(int(a.path), int(BlendPath::kFewValid));
    ExpectWellFormed(a, 3);
    EXPECT_EQ(sa.few_valid, 1);
    // p = angles to 0, 30, 60 degrees; t = p_max · 1.25 + 1e-9.
    const double p[3] = {std::atan2(0.2, 1), std::numbers::pi / 6 - std::atan2(0.2, 1),
                         std::numbers::pi / 3 - std::atan2(0.2, 1)};
    const double t = p[2] * 1.25 + 1e-9;
    double w[3], s = 0;
    for (int i = 0; i < 3; ++i) s += w[i] = 1 - p[i] / t;
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(a[i].weight, w[i] / s, 1e-12);
  }
  // With k = 2 the third view sets the threshold and gets no weight.
  BlendList b;
  BlendStats s;
  views.Blend(Eigen::Vector3d::Zero(), v, 2, AllVisible{}, &b, &s);
  EXPECT_EQ(b.size, 2);
  EXPECT_EQ(int(b.path), int(BlendPath::kRegular));
}

// The two weightings on three views 30° apart, k = 2 (the third view sets t): at a query an
// angle a from view 0 toward view 1, linear gives w̃ = 1 − p/t and interpolating (1 − p/t)/p, as
// the header writes them. Near the capture the interpolating share of view 0 tends to 1; the
// linear one stays near 2/3 (view 1 keeps 1 − 30/60).
TEST(UlrTest, InterpolatingWeightsTendToTheCapture) {
  std::vector<CapturedView> cams;
  for (int i = 0; i < 3; ++i) {
    const double a = i * std::numbers::pi / 6;
    cams.push_back({i, Eigen::Vector3d(std::cos(a), std::sin(a), 0), 800});
  }
  BlendOptions interpolating;
  interpolating.weights = BlendWeights::kInterpolating;
  const ViewSet linear_set(cams, Eigen::Vector3d::Zero()),
      interp_set(cams, Eigen::Vector3d::Zero(), interpolating);
  for (double a : {1e-6, 1e-3, 0.1, 0.25}) {
    const Eigen::Vector3d v(std::cos(a), std::sin(a), 0);
    const double p[2] = {a, std::numbers::pi / 6 - a}, t = std::numbers::pi / 3 - a;
    BlendList lin, in;
    BlendStats s;
    linear_set.Blend(Eigen::Vector3d::Zero(), v, 2, AllVisible{}, &lin, &s);
    interp_set.Blend(Eigen::Vector3d::Zero(), v, 2, AllVisible{}, &in, &s);
    ASSERT_EQ(lin.size, 2);
    ASSERT_EQ(in.size, 2);
    ExpectWellFormed(in, 2);
    const double l0 = 1 - p[0] / t, l1 = 1 - p[1] / t;
    const double i0 = l0 / p[0], i1 = l1 / p[1];
    EXPECT_NEAR(lin[0].weight, l0 / (l0 + l1), 1e-12) << a;
    EXPECT_NEAR(in[0].weight, i0 / (i0 + i1), 1e-12) << a;
    if (a <= 1e-3) {
      EXPECT_GT(in[0].weight, 0.997) << a;
      EXPECT_LT(lin[0].weight, 0.67) << a;
    }
  }
}

TEST(UlrTest, AllOccludedFallsBackToRelaxedThenNearest) {
  const Rig rig = LoadTestRig("sim-small");
  const ViewSet views = ViewSet::FromRig(rig);
  const Eigen::Vector3d p0 = views.ObjectCentre() + Eigen::Vector3d(0.05, 0, 0.02);
  const Eigen::Vector3d v = Eigen::Vector3d(0.3, 0.8, 0.5).normalized();
  int best = -1, best_odd = -1;
  for (int i = 0; i < views.size(); ++i) {
    const double p = views.Penalty(i, p0, v, 0);
    if (best < 0 || p < views.Penalty(best, p0, v, 0)) best = i;
    if (i % 2 == 1 && (best_odd < 0 || p < views.Penalty(best_odd, p0, v, 0))) best_odd = i;
  }
  ASSERT_EQ(best % 2, 0) << "pick a direction whose best view is even";
  BlendStats stats;
  BlendList b;
  // Strictly nothing visible; relaxed, the odd views.
  auto odd_relaxed = [](int i, bool relaxed) { return relaxed && i % 2 == 1; };
  views.Blend(p0, v, 4, odd_relaxed, &b, &stats);
  ASSERT_EQ(b.size, 1);
  EXPECT_EQ(b[0].index, best_odd);
  EXPECT_EQ(b[0].weight, 1.0);
  EXPECT_EQ(int(b.path), int(BlendPath::kRelaxed));
  auto none = [](int, bool) { return false; };
  views.Blend(p0, v, 4, none, &b, &stats);
  ASSERT_EQ(b.size, 1);
  EXPECT_EQ(b[0].index, best);
  EXPECT_EQ(int(b.path), int(BlendPath::kNearest));
  EXPECT_EQ(stats.relaxed, 1);
  EXPECT_EQ(stats.nearest, 1);
  EXPECT_EQ(stats.queries, 2);
  // One visible view: that one alone, through the few_valid path (the margin gives it weight 1).
  auto only7 = [](int i, bool) { return i == 7; };
  views.Blend(p0, v, 4, only7, &b, &stats);
  ASSERT_EQ(b.size, 1);
  EXPECT_EQ(b[0].index, 7);
  EXPECT_EQ(b[0].weight, 1.0);
  EXPECT_EQ(stats.few_valid, 1);
}

// Two cameras at one centre (and a third elsewhere): equal penalties tie-break by index, so the
// result is deterministic, and a k = 1 tie at the threshold gives the uniform fall-back.
TEST(UlrTest, CoincidentViews) {
  std::vector<CapturedView> v = {{10, Eigen::Vector3d(1, 0, 0), 800},
                                 {11, Eigen::Vector3d(1, 0, 0), 800},
                                 {12, Eigen::Vector3d(0, 1, 0), 800},
                                 {13, Eigen::Vector3d(0, 1, 0), 800}};
  const ViewSet views(v, Eigen::Vector3d::Zero());
  const Eigen::Vector3d dir = Eigen::Vector3d(1, 0.3, 0).normalized();
  BlendList a, b;
  BlendStats sa, sb;
  views.Blend(Eigen::Vector3d::Zero(), dir, 1, AllVisible{}, &a, &sa);
  views.BlendBruteForce(Eigen::Vector3d::Zero(), dir, 1, AllVisible{}, &b, &sb);
  ExpectSame(a, b);
  ASSERT_EQ(a.size, 1);
  EXPECT_EQ(a[0].index, 0);
  EXPECT_EQ(int(a.path), int(BlendPath::kUniform));
  EXPECT_EQ(sa.uniform, 1);
  // k = 2: the pair shares the weight equally; k = 3: the far pair's first sets the threshold.
  for (int k : {2, 3}) {
    views.Blend(Eigen::Vector3d::Zero(), dir, k, AllVisible{}, &a, &sa);
    views.BlendBruteForce(Eigen::Vector3d::Zero(), dir, k, AllVisible{}, &b, &sb);
    ExpectSame(a, b);
    ExpectWellFormed(a, k);
    ASSERT_EQ(a.size, 2);
    EXPECT_EQ(a[0].index, 0);
    EXPECT_EQ(a[1].index, 1);
    EXPECT_EQ(a[0].weight, 0.5);
    EXPECT_EQ(a[1].weight, 0.5);
  }
  // Exactly along the pair: the lower index alone.
  views.Blend(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), 3, AllVisible{}, &a, &sa);
  ASSERT_EQ(a.size, 1);
  EXPECT_EQ(a[0].index, 0);
}

// No NaN or Inf for any input: zero, NaN and infinite directions, a non-finite p0, p0 on a camera
// centre, p0 far outside the rig (δ undefined: the exhaustive scan), and a zero light direction.
TEST(UlrTest, DegenerateInputsGiveFiniteWeights) {
  const Rig rig = LoadTestRig("sim-small");
  const ViewSet views = ViewSet::FromRig(rig);
  const LampSet lamps = LampSet::FromRig(rig, views.ObjectCentre());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const Eigen::Vector3d c = views.ObjectCentre();
  const Eigen::Vector3d dirs[] = {Eigen::Vector3d::Zero(), Eigen::Vector3d(nan, 0, 1),
                                  Eigen::Vector3d(inf, 0, 0), Eigen::Vector3d(1e-300, 0, 0),
                                  Eigen::Vector3d(0, 0, 1)};
  const Eigen::Vector3d points[] = {c,
                                    c + Eigen::Vector3d(0.1, 0, 0),
                                    Eigen::Vector3d(nan, 0, 0),
                                    Eigen::Vector3d(0, inf, 0),
                                    views.view(5).centre_in_acq,
                                    Eigen::Vector3d(1e3, -1e3, 1e3),
                                    c + Eigen::Vector3d(1e-12, 0, 0)};
  BlendStats stats, lamp_stats;
  for (const auto& p0 : points) {
    for (const auto& d : dirs) {
      for (double footprint : {0.0, 1e-3, nan, -1.0}) {
        BlendList a, b;
        BlendStats s2;
        views.Blend(p0, d, 4, AllVisible{}, &a, &stats, footprint);
        views.BlendBruteForce(p0, d, 4, AllVisible{}, &b, &s2, footprint);
        ExpectWellFormed(a, 4);
        ExpectSame(a, b);
      }
      BlendList l;
      lamps.Blend(3, d, 3, &l, &lamp_stats);
      ExpectWellFormed(l, 3);
    }
  }
  // Zero direction: towards p0 from the centre, or +z at the centre.
  BlendList a, b;
  views.Blend(c, Eigen::Vector3d::Zero(), 4, AllVisible{}, &a, &stats);
  views.Blend(c, Eigen::Vector3d::UnitZ(), 4, AllVisible{}, &b, &stats);
  ExpectSame(a, b);
  EXPECT_GT(stats.invalid_input, 0);
  EXPECT_GT(stats.exhaustive, 0);  // the far point
  EXPECT_EQ(lamp_stats.invalid_input, 3 * 7);
}

// Angles do not change with the scale of the scene, so the blend of a 1 mm and of a 1 km rig
// equals that of the 1 m rig (footprints scaled alike).
TEST(UlrTest, ScaleInvariant) {
  std::mt19937_64 rng(5);
  const Rig rig = LoadTestRig("sim-doll");
  const ViewSet unit = ViewSet::FromRig(rig);
  for (double scale : {1e-3, 1e3}) {
    std::vector<CapturedView> v;
    for (int i = 0; i < unit.size(); ++i) {
      CapturedView cv = unit.view(i);
      cv.centre_in_acq *= scale;
      v.push_back(cv);
    }
    const ViewSet scaled(v, scale * unit.ObjectCentre());
    BlendStats s1, s2;
    for (int q = 0; q < 500; ++q) {
      const Eigen::Vector3d p0 = RandomPoint(rng, unit.ObjectCentre(), 0.2);
      const Eigen::Vector3d d = RandomUnit(rng);
      BlendList a, b;
      unit.Blend(p0, d, 4, AllVisible{}, &a, &s1, 1e-3);
      scaled.Blend(scale * p0, d, 4, AllVisible{}, &b, &s2, scale * 1e-3);
      ASSERT_EQ(a.size, b.size);
      for (int e = 0; e < a.size; ++e) {
        EXPECT_EQ(a[e].index, b[e].index);
        EXPECT_NEAR(a[e].weight, b[e].weight, 1e-9);
      }
    }
  }
}

// Queries allocate nothing: views (indexed, brute force, every fall-back) and lamps.
TEST(UlrTest, QueriesDoNotAllocate) {
  const Rig rig = LoadTestRig("sim-doll");
  const ViewSet views = ViewSet::FromRig(rig);
  const LampSet lamps = LampSet::FromRig(rig, views.ObjectCentre());
  std::mt19937_64 rng(9);
  std::vector<Eigen::Vector3d> p0, dir;
  for (int q = 0; q < 1000; ++q) {
    p0.push_back(RandomPoint(rng, views.ObjectCentre(), 0.3));
    dir.push_back(RandomUnit(rng));
  }
  BlendStats stats;
  BlendList b;
  const int64_t before = g_allocations.load();
  for (int q = 0; q < 1000; ++q) {
    const HashVisibility vis{uint64_t(q), q % 10 == 0 ? 2.0 : 0.3};
    views.Blend(p0[q], dir[q], 1 + q % 10, vis, &b, &stats, q % 2 ? 1e-3 : 0.0);
    views.BlendBruteForce(p0[q], dir[q], 1 + q % 10, vis, &b, &stats);
    lamps.Blend(q % views.size(), dir[q], 1 + q % 6, &b, &stats);
    lamps.BlendBruteForce(q % views.size(), dir[q], 1 + q % 6, &b, &stats);
  }
  const int64_t allocations = g_allocations.load() - before;
  EXPECT_EQ(allocations, 0);
  EXPECT_GT(stats.nearest, 0);
  EXPECT_GT(stats.exhaustive, 0);
  // The counter works: one vector is one allocation.
  const int64_t mark = g_allocations.load();
  std::vector<double> probe(10);
  g_sink = probe.data();
  EXPECT_EQ(g_allocations.load() - mark, 1);
}

}  // namespace
}  // namespace srf::render
