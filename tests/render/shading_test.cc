// The shader (render/shading.h) on a small reflectance file of seeded random blocks: the folded
// path and the per-lamp path against a reference written from the definition (every term and tap
// through ReflectanceView::Lookup, one lamp at a time), in both orders; the clamp of negative
// sums; the batch's term bookkeeping.

#include <algorithm>
#include <cmath>
#include <random>

#include <Imath/half.h>
#include <fmt/format.h>
#include <gtest/gtest.h>

#include "render/shading.h"
#include "scan/reflectance_file.h"

namespace srf::render {
namespace {

constexpr int kW = 37, kH = 29, kB = 8, kLamps = 9, kViews = 3;

// Views of kW×kH with blocks stored except a few, K = 1..4 components, random data; `offset` is
// added to the means (a negative one makes sums below zero common).
fs::path WriteFile(const std::string& name, float offset) {
  fs::path path = fs::temp_directory_path() / fmt::format("{}_{}.srfr", name, ::getpid());
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  ReflectanceWriter w(path, kViews, kLamps, kB);
  for (int v = 0; v < kViews; ++v) {
    CompressedView cv;
    cv.width = kW;
    cv.height = kH;
    cv.lamps = kLamps;
    cv.block_size = kB;
    cv.blocks_x = (kW + kB - 1) / kB;
    cv.blocks_y = (kH + kB - 1) / kB;
    cv.slot.assign(cv.blocks_x * cv.blocks_y, -1);
    const int n = cv.BlockSamples();
    for (int g = 0; g < cv.blocks_x * cv.blocks_y; ++g) {
      if ((g + v) % 5 == 3) continue;  // not stored
      const int K = 1 + (g + v) % 4;
      cv.slot[g] = int32_t(cv.num_components.size());
      cv.num_components.push_back(uint16_t(K));
      cv.mean_scale.push_back(0.8f);
      cv.sigma_offset.push_back(uint32_t(cv.sigma.size()));
      cv.half_offset.push_back(uint64_t(cv.halves.size()));
      for (int k = 0; k < K; ++k) cv.sigma.push_back(0.7f / float(k + 1));
      for (int j = 0; j < n + kLamps * K + n * K; ++j)
        cv.halves.push_back(imath_float_to_half(j < n ? 0.5f + offset + 0.3f * u(rng) : u(rng)));
    }
    w.Add(cv);
  }
  w.Commit();
  return path;
}

// Random operations over surfels [0, surfels): positions inside, on and beyond the edges.
ShadingBatch RandomBatch(int ops, int surfels, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> px(-3.f, float(kW) + 2.f), py(-3.f, float(kH) + 2.f);
  std::uniform_real_distribution<float> wt(0.f, 1.f);
  ShadingBatch batch;
  for (int i = 0; i < ops; ++i) {
    const int terms = 1 + int(rng() % 7);
    for (int t = 0; t < terms; ++t)
      batch.terms.push_back({uint16_t(rng() % kLamps), {wt(rng), wt(rng), wt(rng)}});
    batch.AddOp(int32_t(rng() % surfels), uint16_t(rng() % kViews), px(rng), py(rng));
  }
  return batch;
}

// The definition: bilinear taps clamped to the image, taps of unstored blocks left out and the
// rest renormalised, every term looked up alone, the operation's sum clamped at zero.
Eigen::Matrix3Xf Reference(const ReflectanceFile& file, const ShadingBatch& batch, int surfels,
                           bool clamp) {
  Eigen::Matrix3Xf out = Eigen::Matrix3Xf::Zero(3, surfels);
  for (const ShadingOp& op : batch.ops) {
    const ReflectanceView& rv = file.View(op.view);
    const double fx0 = std::floor(double(op.x)), fy0 = std::floor(double(op.y));
    const double ax = std::clamp(op.x - fx0, 0.0, 1.0), ay = std::clamp(op.y - fy0, 0.0, 1.0);
    double sum[3] = {0, 0, 0}, wsum = 0;
    for (int tap = 0; tap < 4; ++tap) {
      const int dx = tap & 1, dy = tap >> 1;
      const double w = (dx ? ax : 1 - ax) * (dy ? ay : 1 - ay);
      if (w <= 0) continue;
      const int x = std::clamp(int(fx0) + dx, 0, kW - 1), y = std::clamp(int(fy0) + dy, 0, kH - 1);
      bool stored = false;
      for (int t = 0; t < op.num_terms; ++t) {
        const ShadingTerm& term = batch.terms[op.first_term + t];
        const LampWeight one{term.lamp, 1.f};
        float rgb[3];
        stored = rv.Lookup(x, y, {&one, 1}, rgb);
        for (int c = 0; c < 3; ++c) sum[c] += w * term.weight[c] * rgb[c];
      }
      if (stored) wsum += w;
    }
    if (wsum <= 0) continue;
    for (int c = 0; c < 3; ++c) {
      const double v = sum[c] / wsum;
      out(c, op.surfel) += float(clamp ? std::max(0.0, v) : v);
    }
  }
  return out;
}

double WorstDifference(const Eigen::Matrix3Xf& a, const Eigen::Matrix3Xf& b) {
  return double((a - b).cwiseAbs().maxCoeff()) / std::max(1e-3f, b.cwiseAbs().maxCoeff());
}

TEST(ShaderTest, FoldedAndPerLampEqualTheDefinitionInBothOrders) {
  const fs::path path = WriteFile("srf_shading_test", 0.f);
  const ReflectanceFile file(path);
  constexpr int kSurfels = 50;
  const ShadingBatch batch = RandomBatch(3000, kSurfels, 5);
  const Eigen::Matrix3Xf want = Reference(file, batch, kSurfels, true);
  ASSERT_GT(want.cwiseAbs().maxCoeff(), 0.1f);
  for (bool fold : {true, false})
    for (ShadingOrder order : {ShadingOrder::kSorted, ShadingOrder::kNaive}) {
      ShadingOptions o;
      o.fold_lamps = fold;
      o.order = order;
      o.cache_blocks = 8;
      Shader shader(file, o);
      ShadingBatch b = batch;
      Eigen::Matrix3Xf got = Eigen::Matrix3Xf::Zero(3, kSurfels);
      const ShadingStats st = shader.Execute(&b, 0, kSurfels, &got);
      EXPECT_TRUE(b.empty());
      EXPECT_EQ(st.ops, 3000);
      EXPECT_EQ(st.terms, int64_t(batch.terms.size()));
      EXPECT_GT(st.unstored, 0);  // some positions fall in unstored blocks only
      EXPECT_LT(WorstDifference(got, want), 2e-5)
          << (fold ? "folded" : "per lamp") << (order == ShadingOrder::kSorted ? " sorted" : "");
    }
  fs::remove(path);
}

TEST(ShaderTest, NegativeSumsAreClampedToZeroAndCounted) {
  const fs::path path = WriteFile("srf_shading_test_negative", -0.6f);
  const ReflectanceFile file(path);
  constexpr int kSurfels = 3000;
  ShadingBatch batch;
  std::mt19937 rng(3);
  for (int i = 0; i < kSurfels; ++i) {  // one operation per surfel: each sum is visible alone
    batch.terms.push_back({uint16_t(rng() % kLamps), {1.f, 0.5f, 0.25f}});
    batch.AddOp(i, uint16_t(i % kViews), float(rng() % kW) + 0.3f, float(rng() % kH) + 0.6f);
  }
  const Eigen::Matrix3Xf raw = Reference(file, batch, kSurfels, false);
  ASSERT_LT(raw.minCoeff(), -0.05f);  // the data rings below zero
  for (bool fold : {true, false}) {
    for (bool clamp : {true, false}) {
      ShadingOptions o;
      o.fold_lamps = fold;
      o.clamp_negative = clamp;
      Shader shader(file, o);
      ShadingBatch b = batch;
      Eigen::Matrix3Xf got = Eigen::Matrix3Xf::Zero(3, kSurfels);
      const ShadingStats st = shader.Execute(&b, 0, kSurfels, &got);
      if (clamp) {
        EXPECT_GE(got.minCoeff(), 0.f);
        EXPECT_GT(st.clamped, 0);
        EXPECT_LT(WorstDifference(got, Reference(file, batch, kSurfels, true)), 2e-5);
      } else {
        EXPECT_EQ(st.clamped, 0);
        EXPECT_LT(WorstDifference(got, raw), 2e-5);
      }
    }
  }
  fs::remove(path);
}

TEST(ShaderTest, AnOperationTakesTheTermsAddedSinceThePreviousOne) {
  ShadingBatch a;
  a.AddOp(0, 0, 1, 1);  // no terms: nothing
  EXPECT_TRUE(a.empty());
  a.terms.push_back({1, {1, 1, 1}});
  a.terms.push_back({2, {1, 1, 1}});
  a.AddOp(3, 0, 1, 1);
  a.terms.push_back({4, {1, 1, 1}});
  a.AddOp(4, 1, 2, 2);
  ASSERT_EQ(a.ops.size(), 2u);
  EXPECT_EQ(a.ops[0].first_term, 0u);
  EXPECT_EQ(a.ops[0].num_terms, 2);
  EXPECT_EQ(a.ops[1].first_term, 2u);
  EXPECT_EQ(a.ops[1].num_terms, 1);
}

}  // namespace
}  // namespace srf::render
