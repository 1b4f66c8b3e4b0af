#include "build/pca.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include <Imath/half.h>
#include <gtest/gtest.h>
#include <Eigen/Core>

#include "core/error.h"
#include "core/parallel.h"
#include "scan/crc32.h"
#include "tests/build/half_reference.h"
#include "tests/build/synthetic_reflectance.h"

namespace srf::build {
namespace {

using testing::MakeSphereView;
using testing::SyntheticView;

// e_b recomputed from the decoded images, independently of the compressor's bookkeeping.
struct Measured {
  double worst_block_error = 0;
  double psnr = 0;
};
Measured Measure(const SyntheticView& in, const CompressedView& v, const PcaOptions& o) {
  const int L = int(in.lamps.size()), W = v.width, H = v.height, B = v.block_size;
  std::vector<Image> dec;
  for (int l = 0; l < L; ++l) dec.push_back(DecodeLampImage(v, l));
  double view_sumsq = 0, view_n = 0;
  for (int by = 0; by < v.blocks_y; ++by)
    for (int bx = 0; bx < v.blocks_x; ++bx) {
      if (v.slot[by * v.blocks_x + bx] < 0) continue;
      for (int l = 0; l < L; ++l)
        for (int y = by * B; y < std::min(H, by * B + B); ++y)
          for (int x = bx * B; x < std::min(W, bx * B + B); ++x)
            for (int c = 0; c < 3; ++c) {
              view_sumsq += std::pow(in.lamps[l].at(x, y, c), 2);
              view_n += 1;
            }
    }
  const double view_rms = std::sqrt(view_sumsq / view_n);
  Measured m;
  double sse = 0, n = 0, peak = 0;
  for (int by = 0; by < v.blocks_y; ++by)
    for (int bx = 0; bx < v.blocks_x; ++bx) {
      const bool stored = v.slot[by * v.blocks_x + bx] >= 0;
      double err = 0, energy = 0, samples = 0;
      for (int l = 0; l < L; ++l)
        for (int y = by * B; y < std::min(H, by * B + B); ++y)
          for (int x = bx * B; x < std::min(W, bx * B + B); ++x)
            for (int c = 0; c < 3; ++c) {
              const double a = in.lamps[l].at(x, y, c), b = dec[l].at(x, y, c);
              if (!stored) {
                EXPECT_EQ(b, 0.0f);
                continue;
              }
              err += (a - b) * (a - b);
              energy += a * a;
              samples += 1;
              if (in.mask.at<uint8_t>(y, x)) {
                sse += (a - b) * (a - b);
                n += 1;
                peak = std::max(peak, std::abs(a));
              }
            }
      if (!stored) continue;
      const double ref = std::max(std::sqrt(energy / samples), o.pca_floor * view_rms);
      m.worst_block_error = std::max(m.worst_block_error, std::sqrt(err / samples) / ref);
    }
  m.psnr = 10 * std::log10(peak * peak / (sse / n));
  return m;
}

TEST(PcaTest, SphereCompressesTenfoldWithTargetMet) {
  PcaOptions o;  // 8x8 blocks, 1% error target
  PcaReport report;
  report.options = o;
  for (int view = 0; view < 3; ++view) {
    const SyntheticView in = MakeSphereView(100, 84, 32, view);
    PcaViewStats st;
    const CompressedView v = CompressView(in.lamps, in.mask, o, &st);
    report.Add(st);
    EXPECT_GE(st.Ratio(), 10.0) << "view " << view;
    EXPECT_EQ(st.target_missed_blocks, 0);
    EXPECT_LE(st.worst_block_error, o.pca_error);
    EXPECT_LT(st.stored_blocks, st.blocks);  // corners outside the disc are not stored
    EXPECT_LE(st.max_components, 31);
    const Measured m = Measure(in, v, o);
    EXPECT_LE(m.worst_block_error, o.pca_error * 1.001) << "view " << view;
    EXPECT_NEAR(m.psnr, st.Psnr(), 0.05) << "view " << view;
    EXPECT_GT(st.Psnr(), 40.0);
  }
  EXPECT_TRUE(report.TargetMet());
  EXPECT_GE(report.total.Ratio(), 10.0);
  std::printf("%s", report.Summary().c_str());
}

TEST(PcaTest, TighterTargetCostsComponents) {
  const SyntheticView in = MakeSphereView(64, 64, 24, 0);
  PcaViewStats loose, tight;
  PcaOptions o;
  o.pca_error = 0.05;
  CompressView(in.lamps, in.mask, o, &loose);
  o.pca_error = 0.002;
  CompressView(in.lamps, in.mask, o, &tight);
  EXPECT_GT(tight.components, loose.components);
  EXPECT_GT(tight.Psnr(), loose.Psnr() + 6);
  EXPECT_EQ(tight.target_missed_blocks, 0);
  std::printf("5%%: ratio %.1f PSNR %.1f dB; 0.2%%: ratio %.1f PSNR %.1f dB\n", loose.Ratio(),
              loose.Psnr(), tight.Ratio(), tight.Psnr());
}

// Images that are exactly mean + two lamp-dependent patterns: every block has rank 2.
TEST(PcaTest, RankDeficientBlocksKeepTheirRank) {
  const int W = 40, H = 24, L = 16;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.1f, 1.f);
  Image a(W, H, 3), b(W, H, 3), d(W, H, 3);
  for (size_t i = 0; i < a.data.size(); ++i) {
    a.data[i] = 5 * u(rng);
    b.data[i] = u(rng) - 0.5f;
    d.data[i] = u(rng) - 0.5f;
  }
  std::vector<Image> lamps(L, Image(W, H, 3));
  for (int l = 0; l < L; ++l)
    for (size_t i = 0; i < a.data.size(); ++i)
      lamps[l].data[i] = a.data[i] + std::sin(0.7f * l) * b.data[i] + 0.3f * l * d.data[i];
  const cv::Mat mask(H, W, CV_8UC1, cv::Scalar(255));
  PcaOptions o;
  o.pca_error = 1e-3;
  PcaViewStats st;
  const CompressedView v = CompressView(lamps, mask, o, &st);
  EXPECT_EQ(st.stored_blocks, st.blocks);
  EXPECT_EQ(st.max_components, 2);
  EXPECT_EQ(st.components, 2 * st.stored_blocks);
  EXPECT_EQ(st.target_missed_blocks, 0);
  EXPECT_GT(st.Psnr(), 60.0);
  std::printf("rank 2: PSNR %.1f dB, worst block error %.2e\n", st.Psnr(), st.worst_block_error);
  (void)v;
}

// Random data: the centred block has full rank min(L - 1, n); never more components.
TEST(PcaTest, AtMostLampsMinusOneComponents) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (const auto& [L, B] : {std::pair{3, 4}, std::pair{12, 1}}) {  // n = 48 > L; n = 3 < L
    std::vector<Image> lamps(L, Image(9, 7, 3));
    for (auto& im : lamps)
      for (float& x : im.data) x = u(rng);
    const cv::Mat mask(7, 9, CV_8UC1, cv::Scalar(255));
    PcaOptions o;
    o.pca_block = B;
    o.pca_error = 1e-3;
    PcaViewStats st;
    CompressView(lamps, mask, o, &st);
    const int kmax = std::min(L - 1, B * B * 3);
    EXPECT_EQ(st.max_components, kmax) << "L " << L << " B " << B;
    EXPECT_EQ(st.components, kmax * st.stored_blocks);
    EXPECT_EQ(st.target_missed_blocks, 0) << "L " << L << " B " << B;
  }
}

// Near-black noise (1e-4 of the bright half) costs nothing with the floor, and the full rank of
// its blocks without it; the bright half is unaffected.
TEST(PcaTest, FloorKeepsDarkNoiseFromBuyingComponents) {
  const int W = 32, H = 16, L = 12;
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::vector<Image> lamps(L, Image(W, H, 3));
  for (int l = 0; l < L; ++l)
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        for (int c = 0; c < 3; ++c)
          lamps[l].at(x, y, c) = x < 16 ? 1e-4f * u(rng) : 10.f * (1 + std::sin(0.5f * l + x));
  const cv::Mat mask(H, W, CV_8UC1, cv::Scalar(255));
  PcaOptions o;
  PcaViewStats with_floor, without;
  const CompressedView a = CompressView(lamps, mask, o, &with_floor);
  o.pca_floor = 0;
  const CompressedView b = CompressView(lamps, mask, o, &without);
  for (int by = 0; by < 2; ++by) {
    EXPECT_EQ(a.num_components[a.slot[by * 4]], 0);      // dark: the mean alone
    EXPECT_EQ(b.num_components[b.slot[by * 4]], L - 1);  // dark: full rank for 1% of noise
    EXPECT_EQ(a.num_components[a.slot[by * 4 + 2]], 2);  // bright: sin = two components
    EXPECT_EQ(b.num_components[b.slot[by * 4 + 2]], 2);
  }
  EXPECT_EQ(with_floor.target_missed_blocks, 0);
  EXPECT_EQ(without.target_missed_blocks, 0);
  EXPECT_GT(with_floor.Ratio(), without.Ratio());
}

TEST(PcaTest, ConstantAndBlackBlocksStoreTheMeanAlone) {
  const int W = 32, H = 16, L = 8;
  Image base(W, H, 3);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      for (int c = 0; c < 3; ++c) base.at(x, y, c) = x < 16 ? 0.f : 1000.f * (1 + x + y + c);
  const std::vector<Image> lamps(L, base);  // the same under every lamp
  const cv::Mat mask(H, W, CV_8UC1, cv::Scalar(255));
  PcaViewStats st;
  const CompressedView v = CompressView(lamps, mask, PcaOptions{}, &st);
  EXPECT_EQ(st.mean_only_blocks, st.stored_blocks);
  EXPECT_EQ(st.components, 0);
  EXPECT_TRUE(v.sigma.empty());
  EXPECT_EQ(v.halves.size(), size_t(st.stored_blocks) * 8 * 8 * 3);
  for (int by = 0; by < 2; ++by) EXPECT_EQ(v.mean_scale[v.slot[by * 4 + 0]], 0.f);  // black
  const Image d = DecodeLampImage(v, 5);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      for (int c = 0; c < 3; ++c) {
        if (x < 16) {
          EXPECT_EQ(d.at(x, y, c), 0.f);
        } else {
          EXPECT_NEAR(d.at(x, y, c), base.at(x, y, c), base.at(x, y, c) * 1e-3);
        }
      }
}

TEST(PcaTest, SignsFixedAndResultIndependentOfThreads) {
  const SyntheticView in = MakeSphereView(72, 56, 20, 1);
  PcaOptions o;
  o.pca_error = 0.005;
  std::vector<CompressedView> runs;
  for (int threads : {1, 2, 3}) {
    SetThreadCount(threads);
    runs.push_back(CompressView(in.lamps, in.mask, o));
  }
  SetThreadCount(0);
  for (size_t r = 1; r < runs.size(); ++r) {
    EXPECT_EQ(runs[r].slot, runs[0].slot);
    EXPECT_EQ(runs[r].num_components, runs[0].num_components);
    EXPECT_EQ(runs[r].mean_scale, runs[0].mean_scale);
    EXPECT_EQ(runs[r].sigma_offset, runs[0].sigma_offset);
    EXPECT_EQ(runs[r].half_offset, runs[0].half_offset);
    EXPECT_EQ(runs[r].sigma, runs[0].sigma);
    EXPECT_EQ(runs[r].halves, runs[0].halves);
  }
  // Every component's largest-magnitude entry (the first on a tie, before quantisation) is
  // positive; after rounding to half, the largest stored entry is still >= 0 and at least as
  // large as the negation of the smallest.
  const CompressedView& v = runs[0];
  int64_t checked = 0;
  for (int64_t s = 0; s < v.StoredBlocks(); ++s) {
    const PcaBlock b = v.Block(s);
    for (int k = 0; k < b.num_components; ++k) {
      float hi = -1e30f, lo = 1e30f;
      for (int j = 0; j < b.samples; ++j) {
        const float e = imath_half_to_float(b.e[size_t(j) * b.num_components + k]);
        hi = std::max(hi, e);
        lo = std::min(lo, e);
      }
      EXPECT_GE(hi, -lo) << "block " << s << " component " << k;
      ++checked;
    }
  }
  EXPECT_GT(checked, 100);
}

TEST(PcaTest, RejectsBadInputAndOptions) {
  SyntheticView in = MakeSphereView(16, 16, 4, 0);
  PcaOptions o;
  o.pca_block = 0;
  EXPECT_THROW(CompressView(in.lamps, in.mask, o), InputError);
  o = PcaOptions{};
  o.pca_error = -1;
  EXPECT_FALSE(o.Check().empty());
  EXPECT_THROW(CompressView({}, in.mask, PcaOptions{}), InputError);
  EXPECT_THROW(CompressView(in.lamps, cv::Mat(16, 15, CV_8UC1), PcaOptions{}), InputError);
  EXPECT_THROW(CompressView(in.lamps, cv::Mat(16, 16, CV_32FC1), PcaOptions{}), InputError);
  SyntheticView nan = in;
  nan.lamps[1].at(8, 8, 1) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(CompressView(nan.lamps, nan.mask, PcaOptions{}), InputError);
  in.lamps[2] = Image(16, 16, 1);
  EXPECT_THROW(CompressView(in.lamps, in.mask, PcaOptions{}), InputError);
}

bool IsNanHalf(uint16_t h) { return (h & 0x7c00u) == 0x7c00u && (h & 0x3ffu) != 0; }

TEST(HalfTest, MatchesEigenHalf) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<uint32_t> bits;
  for (int i = 0; i < 200000; ++i) {
    const float f = std::bit_cast<float>(bits(rng));
    if (std::isnan(f)) continue;
    const Eigen::half h(f);
    EXPECT_EQ(imath_float_to_half(f), std::bit_cast<uint16_t>(h)) << f;
  }
  for (uint32_t h = 0; h < 65536; ++h) {
    const float f = imath_half_to_float(uint16_t(h));
    const float ref = float(std::bit_cast<Eigen::half>(uint16_t(h)));
    if (std::isnan(ref)) {
      EXPECT_TRUE(std::isnan(f));
    } else {
      EXPECT_EQ(f, ref) << h;
      EXPECT_EQ(imath_float_to_half(f), h);  // exact round trip
    }
  }
}

// Imath's conversions against the hand-made ones the build used before
// (tests/build/half_reference.h): every half decodes to the same bits and round-trips, and
// rounding agrees on every float the compressor can store. The one difference is NaN: the old
// code made every NaN the canonical quiet NaN (0x7e00 with the sign; 0x7fc00000 when decoding),
// Imath keeps the sign and the payload's top bits (at least one set). The compressor rejects NaN
// input, so no stored half is a NaN and the files are identical.
TEST(HalfTest, ImathMatchesTheOldConversionBitForBit) {
  int64_t nan_halves = 0;
  for (uint32_t h = 0; h < 65536; ++h) {
    const float f = imath_half_to_float(uint16_t(h));
    const float ref = srf::testing::ReferenceHalfToFloat(uint16_t(h));
    if (IsNanHalf(uint16_t(h))) {
      ++nan_halves;
      ASSERT_TRUE(std::isnan(f) && std::isnan(ref)) << h;
      // Imath keeps sign and payload, so even a NaN round-trips bit for bit (the old code did
      // not: every NaN came back as 0x7e00).
      EXPECT_EQ(imath_float_to_half(f), h) << h;
      continue;
    }
    ASSERT_EQ(std::bit_cast<uint32_t>(f), std::bit_cast<uint32_t>(ref)) << h;
    ASSERT_EQ(imath_float_to_half(f), h);  // exact round trip, -0 and the infinities included
    ASSERT_EQ(srf::testing::ReferenceFloatToHalf(ref), h);
  }
  EXPECT_EQ(nan_halves, 2 * 1023);

  auto same = [](float f) {
    const uint16_t got = imath_float_to_half(f), want = srf::testing::ReferenceFloatToHalf(f);
    if (std::isnan(f)) {
      EXPECT_TRUE(IsNanHalf(got) && IsNanHalf(want)) << std::bit_cast<uint32_t>(f);
      EXPECT_EQ(got & 0x8000u, want & 0x8000u) << std::bit_cast<uint32_t>(f);
      return;
    }
    EXPECT_EQ(got, want) << std::hexfloat << f << " bits 0x" << std::hex
                         << std::bit_cast<uint32_t>(f);
  };
  // Every float whose magnitude lies below 2^-13 (bit patterns 0 .. 0x39000000: zero, float
  // subnormals, the half subnormals and their rounding to zero or to 2^-14), with both signs.
  for (uint32_t x = 0; x <= 0x39000000u; x += 0x3f) {
    same(std::bit_cast<float>(x));
    same(std::bit_cast<float>(x | 0x80000000u));
  }
  // Each finite half's neighbourhood: itself, the tie halfway to the next half (ties to even),
  // one float ulp either side of both; the last tie, 65520, is the overflow edge.
  for (uint32_t h = 0; h < 0x7c00u; ++h) {
    const double v = srf::testing::ReferenceHalfToFloat(uint16_t(h));
    const double next = h < 0x7bffu ? srf::testing::ReferenceHalfToFloat(uint16_t(h + 1)) : 65536.0;
    const auto x = std::bit_cast<uint32_t>(float(v));
    const auto tie = std::bit_cast<uint32_t>(float((v + next) / 2));  // exact in float
    for (uint32_t y : {x, x + 1, x - 1, tie, tie - 1, tie + 1}) {
      same(std::bit_cast<float>(y));
      same(std::bit_cast<float>(y | 0x80000000u));
    }
  }
  for (float f : {65504.f, 65519.996f, 65520.f, 65536.f, 1e30f,
                  std::numeric_limits<float>::infinity(), std::numeric_limits<float>::max(),
                  std::numeric_limits<float>::denorm_min(), std::numeric_limits<float>::min()}) {
    same(f);
    same(-f);
  }
  // A large random sample of every float bit pattern, NaNs included.
  std::mt19937 rng(18);
  std::uniform_int_distribution<uint32_t> bits;
  for (int i = 0; i < 2000000; ++i) same(std::bit_cast<float>(bits(rng)));
  // NaNs: the old code wrote 0x7e00 | sign; Imath keeps the top payload bits.
  EXPECT_EQ(srf::testing::ReferenceFloatToHalf(std::bit_cast<float>(0x7fc00000u)), 0x7e00u);
  EXPECT_EQ(imath_float_to_half(std::bit_cast<float>(0x7fc00000u)), 0x7e00u);
  EXPECT_EQ(srf::testing::ReferenceFloatToHalf(std::bit_cast<float>(0xffa00000u)), 0xfe00u);
  EXPECT_EQ(imath_float_to_half(std::bit_cast<float>(0xffa00000u)), 0xfd00u);
}

// The bit-at-a-time definition of CRC-32 (ISO-HDLC), independent of zlib's tables.
uint32_t BitwiseCrc32(const uint8_t* p, size_t n) {
  uint32_t c = 0xffffffffu;
  for (size_t i = 0; i < n; ++i) {
    c ^= p[i];
    for (int b = 0; b < 8; ++b) c = (c & 1u) ? (c >> 1) ^ 0xEDB88320u : c >> 1;
  }
  return ~c;
}

TEST(Crc32Test, CheckValueAndChaining) {
  EXPECT_EQ(Crc32("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(Crc32("", 0), 0u);
  const std::string s = "The quick brown fox jumps over the lazy dog, 0123456789";
  for (size_t cut = 0; cut <= s.size(); ++cut)
    EXPECT_EQ(Crc32(s.data() + cut, s.size() - cut, Crc32(s.data(), cut)),
              Crc32(s.data(), s.size()));
  EXPECT_EQ(Crc32("The quick brown fox jumps over the lazy dog", 43), 0x414FA339u);
}

// zlib's crc32_z against the polynomial's definition on random data of every length up to 4 KiB
// and at every alignment (its word-at-a-time loop and the byte tail), and chained at random cuts.
TEST(Crc32Test, ZlibEqualsTheBitwiseDefinition) {
  std::mt19937 rng(32);
  std::vector<uint8_t> data(8192 + 16);
  for (auto& b : data) b = uint8_t(rng());
  for (size_t n = 0; n <= 4096; n += (n < 64 ? 1 : 37))
    for (size_t off = 0; off < 8; ++off)
      ASSERT_EQ(Crc32(data.data() + off, n), BitwiseCrc32(data.data() + off, n)) << n << " " << off;
  const uint32_t whole = BitwiseCrc32(data.data(), data.size());
  for (int i = 0; i < 100; ++i) {
    const size_t cut = rng() % data.size();
    EXPECT_EQ(Crc32(data.data() + cut, data.size() - cut, Crc32(data.data(), cut)), whole);
  }
}

}  // namespace
}  // namespace srf::build
