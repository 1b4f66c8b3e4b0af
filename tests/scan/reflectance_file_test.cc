#include "scan/reflectance_file.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>

#include <unistd.h>

#include <gtest/gtest.h>

#include "build/pca.h"
#include "core/error.h"
#include "scan/crc32.h"
#include "tests/build/synthetic_reflectance.h"

namespace srf {
namespace {

// The test views come from the build stage's compressor.
using build::CompressReflectance;
using build::CompressView;
using build::DecodeLampImage;
using build::PcaOptions;
using build::PcaReport;
using build::ReflectanceViewInput;
using build::testing::MakeSphereView;
using build::testing::SyntheticView;

constexpr int kViews = 3, kLamps = 16, kW = 52, kH = 44;

class ReflectanceFileTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // One folder per process: ctest runs each test in its own process, several at a time.
    dir_ = new fs::path(fs::path(SRF_BINARY_DIR) / "test_tmp" /
                        ("reflectance_file." + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    views_ = new std::vector<CompressedView>;
    for (int v = 0; v < kViews; ++v) {
      const SyntheticView in = MakeSphereView(kW, kH, kLamps, v);
      views_->push_back(CompressView(in.lamps, in.mask, PcaOptions{}));
    }
    WriteReflectanceFile(*dir_ / "good.srfr", *views_);
    bytes_ = new std::string(ReadFile(*dir_ / "good.srfr"));
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
    delete views_;
    delete bytes_;
  }
  // A plain write: thousands of damaged copies, no need for the fsyncs of WriteFileAtomic.
  static fs::path Write(const std::string& name, const std::string& bytes) {
    const fs::path p = *dir_ / name;
    std::ofstream(p, std::ios::binary | std::ios::trunc).write(bytes.data(), bytes.size());
    return p;
  }
  // Opens and verifies every chunk; returns the InputError's field, or "" when it is accepted.
  static std::string Rejection(const fs::path& p) {
    try {
      ReflectanceFile f(p);
      f.VerifyAll();
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), p.string());
      return e.field().empty() ? std::string("<file>") : e.field();
    }
    return "";
  }
  template <typename T>
  static T Get(const std::string& b, size_t at) {
    T v;
    std::memcpy(&v, b.data() + at, sizeof(T));
    return v;
  }
  template <typename T>
  static void Put(std::string& b, size_t at, T v) {
    std::memcpy(b.data() + at, &v, sizeof(T));
  }
  // Recomputes the CRCs of chunks, view table and header, as a hostile writer would.
  static void FixCrcs(std::string& b) {
    const uint64_t table = Get<uint64_t>(b, 40), tb = Get<uint64_t>(b, 48);
    const uint32_t views = Get<uint32_t>(b, 16);
    const bool table_inside = tb <= b.size() && table <= b.size() - tb && tb == 32ull * views;
    for (uint32_t i = 0; table_inside && i < views; ++i) {
      const size_t e = table + 32 * i;
      const uint64_t off = Get<uint64_t>(b, e), size = Get<uint64_t>(b, e + 8);
      if (size <= b.size() && off <= b.size() - size)
        Put<uint32_t>(b, e + 24, Crc32(b.data() + off, size));
    }
    if (table_inside) Put<uint32_t>(b, 56, Crc32(b.data() + table, tb));
    Put<uint32_t>(b, 60, Crc32(b.data(), 60));
  }
  static uint64_t ChunkOffset(const std::string& b, int view) {
    return Get<uint64_t>(b, Get<uint64_t>(b, 40) + 32 * view);
  }

  static fs::path* dir_;
  static std::vector<CompressedView>* views_;
  static std::string* bytes_;
};
fs::path* ReflectanceFileTest::dir_;
std::vector<CompressedView>* ReflectanceFileTest::views_;
std::string* ReflectanceFileTest::bytes_;

TEST_F(ReflectanceFileTest, FileDecodeEqualsInMemoryDecode) {
  ReflectanceFile f(*dir_ / "good.srfr");
  ASSERT_EQ(f.num_views(), kViews);
  ASSERT_EQ(f.num_lamps(), kLamps);
  uint64_t chunks = 64 + 32 * kViews;
  for (int v = 0; v < kViews; ++v) {
    const ReflectanceView& rv = f.View(v);
    chunks += ViewChunkBytes((*views_)[v]);
    for (int l = 0; l < kLamps; l += 5) {
      const Image ref = DecodeLampImage((*views_)[v], l);
      const LampWeight w{l, 1.f};
      for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) {
          float rgb[3];
          const bool stored = rv.Lookup(x, y, std::span(&w, 1), rgb);
          EXPECT_EQ(stored, (*views_)[v].slot[(y / 8) * rv.blocks_x() + x / 8] >= 0);
          for (int c = 0; c < 3; ++c) ASSERT_EQ(rgb[c], ref.at(x, y, c));
        }
    }
  }
  EXPECT_EQ(f.file_bytes(), chunks);
}

// One view of one file is read without the others: view 0 damaged, view 2 still decodes, and
// its single-pixel lookups equal its whole-block decode.
TEST_F(ReflectanceFileTest, RandomAccessToOneBlockOfOneView) {
  std::string b = *bytes_;
  b[ChunkOffset(b, 0) + 100] ^= 0x10;
  const fs::path p = Write("view0_damaged.srfr", b);
  ReflectanceFile f(p);
  const ReflectanceView& v2 = f.View(2);
  const LampWeight w[] = {{3, 0.5f}, {4, 0.25f}, {11, 1.5f}};
  std::vector<float> block(8 * 8 * 3);
  int stored_blocks = 0;
  for (int by = 0; by < v2.blocks_y(); ++by)
    for (int bx = 0; bx < v2.blocks_x(); ++bx) {
      const bool stored = v2.DecodeBlock(bx, by, w, block.data());
      stored_blocks += stored;
      for (int py = 0; py < 8; ++py)
        for (int px = 0; px < 8; ++px) {
          const int x = bx * 8 + px, y = by * 8 + py;
          if (x >= kW || y >= kH) continue;
          float rgb[3];
          EXPECT_EQ(v2.Lookup(x, y, w, rgb), stored);
          for (int c = 0; c < 3; ++c) ASSERT_EQ(rgb[c], block[3 * (py * 8 + px) + c]);
        }
    }
  EXPECT_GT(stored_blocks, 0);
  try {
    f.View(0);
    ADD_FAILURE() << "damaged view 0 accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "view 0");
    EXPECT_NE(std::string(e.what()).find("CRC-32"), std::string::npos) << e.what();
  }
  EXPECT_THROW(f.View(0), InputError);  // again, not cached as good
  EXPECT_THROW(f.View(kViews), InputError);
}

TEST_F(ReflectanceFileTest, WeightedLookupEqualsWeightedSumOfLampImages) {
  ReflectanceFile f(*dir_ / "good.srfr");
  std::mt19937 rng(11);
  std::uniform_int_distribution<int> lamp(0, kLamps - 1), count(1, 6);
  std::uniform_real_distribution<float> weight(0.f, 2.f);
  double worst = 0;
  for (int v = 0; v < kViews; ++v) {
    std::vector<Image> lamps;
    for (int l = 0; l < kLamps; ++l) lamps.push_back(DecodeLampImage((*views_)[v], l));
    const ReflectanceView& rv = f.View(v);
    for (int trial = 0; trial < 200; ++trial) {
      std::vector<LampWeight> w(count(rng));
      for (auto& lw : w) lw = {lamp(rng), weight(rng)};
      const int x = trial * 7 % kW, y = trial * 13 % kH;
      float rgb[3];
      rv.Lookup(x, y, w, rgb);
      for (int c = 0; c < 3; ++c) {
        double ref = 0, mag = 0;
        for (const auto& lw : w) {
          ref += double(lw.weight) * lamps[lw.lamp].at(x, y, c);
          mag += std::abs(double(lw.weight) * lamps[lw.lamp].at(x, y, c));
        }
        const double rel = std::abs(rgb[c] - ref) / std::max(mag, 1e-20);
        worst = std::max(worst, mag > 0 ? rel : std::abs(rgb[c] - ref));
      }
    }
  }
  EXPECT_LE(worst, 1e-5);
  std::printf("weighted lookup: worst relative difference %.2e\n", worst);
}

TEST_F(ReflectanceFileTest, TruncatedFilesAreRejected) {
  const std::string& g = *bytes_;
  for (size_t len : {size_t(0), size_t(1), size_t(63), size_t(64), size_t(200), g.size() / 2,
                     g.size() - 33, g.size() - 1}) {
    const std::string field = Rejection(Write("truncated.srfr", g.substr(0, len)));
    EXPECT_EQ(field, "header") << "length " << len;
  }
  EXPECT_EQ(Rejection(Write("good_copy.srfr", g)), "");
}

// Every byte is under a CRC: flipping any bit is caught and blamed on the chunk that holds it.
TEST_F(ReflectanceFileTest, FlippedBitsAreRejectedNamingTheChunk) {
  const std::string& g = *bytes_;
  const uint64_t table = Get<uint64_t>(g, 40);
  auto owner = [&](size_t at) -> std::string {
    if (at < 64) return "header";
    if (at >= table) return "view table";
    for (int v = kViews - 1; v >= 0; --v)
      if (at >= ChunkOffset(g, v)) return "view " + std::to_string(v);
    return "?";
  };
  std::mt19937 rng(13);
  int tried = 0;
  for (size_t at = 0; at < g.size(); at += (at < 64 || at >= table) ? 1 : 211) {
    std::string b = g;
    b[at] ^= char(1 << (rng() % 8));
    EXPECT_EQ(Rejection(Write("flipped.srfr", b)), owner(at)) << "byte " << at;
    ++tried;
  }
  EXPECT_GT(tried, 800);
}

// Sizes set to 2^60 (and other lies), with the CRCs left stale and with them recomputed the
// way a hostile writer would: rejected by the size checks, naming the chunk, without a huge
// allocation or an out-of-bounds read.
TEST_F(ReflectanceFileTest, InflatedSizesAreRejected) {
  const std::string& g = *bytes_;
  const uint64_t big = uint64_t(1) << 60;
  const uint64_t table = Get<uint64_t>(g, 40), c1 = ChunkOffset(g, 1);
  struct Lie {
    const char* what;
    size_t at;
    int width;  // bytes
    uint64_t value;
    const char* field;        // with the CRCs recomputed: the size check names this
    const char* stale_field;  // with stale CRCs: the checksum of this chunk fails first
  };
  const Lie lies[] = {
      {"view count", 16, 4, 0xffffffffu, "header", "header"},
      {"lamp count", 20, 4, 0xffffffffu, "header", "header"},
      {"block size", 24, 4, 1u << 20, "header", "header"},
      {"table offset", 40, 8, big, "header", "header"},
      {"table bytes", 48, 8, big, "header", "header"},
      {"chunk offset", table + 32, 8, big, "view 1", "view table"},
      {"chunk bytes", table + 32 + 8, 8, big, "view 1", "view table"},
      {"chunk width", table + 32 + 16, 4, 0xffffffffu, "view 1", "view table"},
      {"stored blocks", c1 + 24, 4, 0xffffffffu, "view 1", "view 1"},
      {"blocks_x", c1 + 16, 4, 0xffffffffu, "view 1", "view 1"},
      {"sigma count", c1 + 32, 8, big, "view 1", "view 1"},
      {"half count", c1 + 40, 8, big, "view 1", "view 1"},
      {"first half offset", 0, 8, big, "view 1", "view 1"},
  };
  // The half_offset array of view 1 sits after slot, num_components, mean_scale, sigma_offset.
  const CompressedView& v1 = (*views_)[1];
  auto align8 = [](uint64_t x) { return (x + 7) & ~uint64_t(7); };
  uint64_t at = 64;
  at = align8(at + 4 * v1.slot.size());
  at = align8(at + 2 * v1.StoredBlocks());
  at = align8(at + 4 * v1.StoredBlocks());
  at = align8(at + 4 * v1.StoredBlocks());
  const size_t half_offset_1 = c1 + at + 8;  // second block's offset
  for (Lie lie : lies) {
    if (std::string(lie.what) == "first half offset") lie.at = half_offset_1;
    for (bool fix : {false, true}) {
      std::string b = g;
      if (lie.width == 4)
        Put<uint32_t>(b, lie.at, uint32_t(lie.value));
      else
        Put<uint64_t>(b, lie.at, lie.value);
      if (fix) FixCrcs(b);
      const fs::path p = Write("inflated.srfr", b);
      std::string message;
      try {
        ReflectanceFile f(p);
        f.VerifyAll();
      } catch (const InputError& e) {
        message = e.what();
        EXPECT_EQ(e.field(), fix ? lie.field : lie.stale_field)
            << lie.what << (fix ? " (CRCs fixed): " : ": ") << message;
      }
      EXPECT_FALSE(message.empty()) << lie.what << " accepted" << (fix ? " (CRCs fixed)" : "");
      if (fix) {
        EXPECT_EQ(message.find("CRC"), std::string::npos) << lie.what << ": " << message;
      }
    }
  }
}

TEST_F(ReflectanceFileTest, WriterLeavesNothingWithoutCommit) {
  const fs::path p = *dir_ / "uncommitted.srfr";
  {
    ReflectanceWriter w(p, 2, kLamps, 8);
    w.Add((*views_)[0]);
  }
  EXPECT_FALSE(fs::exists(p));
  for (const auto& entry : fs::directory_iterator(*dir_))
    EXPECT_EQ(entry.path().string().find(".tmp."), std::string::npos) << entry.path();
}

TEST_F(ReflectanceFileTest, CompressReflectanceWritesTheFileAndReports) {
  const fs::path p = *dir_ / "srf" / "reflectance.srfr";
  const PcaReport report = CompressReflectance(
      p, 2,
      [](int v) {
        SyntheticView in = MakeSphereView(kW, kH, kLamps, v);
        return ReflectanceViewInput{std::move(in.lamps), in.mask};
      },
      PcaOptions{});
  ASSERT_EQ(report.views.size(), 2u);
  EXPECT_TRUE(report.TargetMet());
  ReflectanceFile f(p);
  EXPECT_EQ(double(f.file_bytes()), report.total.compressed_bytes + 64 + 2 * 32);
  EXPECT_EQ(ViewChunkBytes((*views_)[1]), uint64_t(report.views[1].compressed_bytes));
  const LampWeight w{7, 1.f};
  float rgb[3];
  f.View(1).Lookup(kW / 2, kH / 2, std::span(&w, 1), rgb);
  const Image ref = DecodeLampImage((*views_)[1], 7);
  for (int c = 0; c < 3; ++c) EXPECT_EQ(rgb[c], ref.at(kW / 2, kH / 2, c));
  EXPECT_THROW(CompressReflectance(
                   *dir_ / "bad.srfr", 2,
                   [](int v) {
                     SyntheticView in = MakeSphereView(kW, kH, v == 0 ? kLamps : kLamps - 1, v);
                     return ReflectanceViewInput{std::move(in.lamps), in.mask};
                   },
                   PcaOptions{}),
               InputError);
  EXPECT_FALSE(fs::exists(*dir_ / "bad.srfr"));
  std::printf("%s", report.Summary().c_str());
}

// Resident pages of the mapping of `file` in this process (/proc/self/smaps), KB.
int64_t MappedResidentKb(const fs::path& file) {
  std::ifstream smaps("/proc/self/smaps");
  std::string line;
  bool in = false;
  int64_t kb = 0;
  while (std::getline(smaps, line)) {
    if (!line.empty() && std::isxdigit(static_cast<unsigned char>(line[0])) &&
        line.find('-') != std::string::npos && line.find(' ') != std::string::npos)
      in = line.ends_with(file.string());
    else if (in && line.starts_with("Rss:"))
      kb += std::stoll(line.substr(4));
  }
  return kb;
}

TEST_F(ReflectanceFileTest, VerifyAllGivesEachViewsPagesBack) {
  // Chunks larger than the fault-around window (64 KB), enough of them that 56 KB left mapped a
  // view (the first read of a chunk maps the previous chunk's tail again) would show.
  const SyntheticView in = MakeSphereView(128, 128, 24, 0);
  const CompressedView one = CompressView(in.lamps, in.mask, PcaOptions{});
  const std::vector<CompressedView> views(160, one);
  const fs::path p = *dir_ / "many.srfr";
  WriteReflectanceFile(p, views);
  const int64_t chunk_kb = int64_t(fs::file_size(p) / views.size() / 1024);
  ASSERT_GT(chunk_kb, 128);
  ReflectanceFile f(p);
  f.VerifyAll();
  const int64_t kb = MappedResidentKb(fs::canonical(p));
  std::printf("%lld KB of the %lld KB file still mapped, chunks of %lld KB\n", (long long)kb,
              (long long)(fs::file_size(p) / 1024), (long long)chunk_kb);
  EXPECT_LE(kb, 2048 + 2 * chunk_kb);
  fs::remove(p);
}

}  // namespace
}  // namespace srf
