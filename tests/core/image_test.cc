#include "core/image.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <random>

#include <fmt/format.h>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "core/error.h"

namespace srf {
namespace {

class ImageTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / fmt::format("srf_image_test_{}", ::getpid());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

Image Ramp(int w, int h, int c) {
  Image img(w, h, c);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (size_t i = 0; i < img.data.size(); ++i)
    img.data[i] = u(rng) * 1000.f * float(i % 7 + 1) / 7.f;
  return img;
}

TEST_F(ImageTest, ExrFloatRoundTripIsExact) {
  for (int c : {1, 3}) {
    Image img = Ramp(37, 23, c);
    img.metadata["exposure_us"] = "1250";
    const fs::path p = dir_ / fmt::format("f{}.exr", c);
    WriteExr(p, img, ExrPixelType::kFloat);
    const Image back = ReadExr(p);
    ASSERT_EQ(back.width, 37);
    ASSERT_EQ(back.height, 23);
    ASSERT_EQ(back.channels, c);
    EXPECT_EQ(back.data, img.data);
    EXPECT_EQ(back.metadata.at("exposure_us"), "1250");
  }
}

TEST_F(ImageTest, ExrHalfRoundTripWithinHalfPrecision) {
  const Image img = Ramp(64, 48, 3);
  const fs::path p = dir_ / "h.exr";
  WriteExr(p, img);
  const Image back = ReadExr(p);
  ASSERT_EQ(back.data.size(), img.data.size());
  double worst = 0;
  for (size_t i = 0; i < img.data.size(); ++i)
    worst = std::max(worst,
                     std::abs(double(back.data[i]) - img.data[i]) / std::max(1e-3f, img.data[i]));
  EXPECT_LT(worst, 1.0 / 1024);  // half has an 11-bit significand
}

TEST_F(ImageTest, TruncatedExrIsTypedError) {
  const fs::path p = dir_ / "t.exr";
  WriteExr(p, Ramp(128, 128, 3), ExrPixelType::kFloat);
  const auto size = fs::file_size(p);
  for (double frac : {0.9, 0.5, 0.1, 0.01}) {
    fs::copy_file(p, dir_ / "cut.exr", fs::copy_options::overwrite_existing);
    fs::resize_file(dir_ / "cut.exr", uintmax_t(size * frac));
    EXPECT_THROW(ReadExr(dir_ / "cut.exr"), InputError) << frac;
  }
  try {
    ReadExr(dir_ / "cut.exr");
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cut.exr"), std::string::npos);
  }
}

TEST_F(ImageTest, GarbageAndMissingExrAreTypedErrors) {
  WriteFileAtomic(dir_ / "g.exr", std::string(1000, 'x'));
  EXPECT_THROW(ReadExr(dir_ / "g.exr"), InputError);
  EXPECT_THROW(ReadExr(dir_ / "absent.exr"), InputError);
}

// Found by the image fuzzer (tests/fuzz): OpenEXR allocates the sizes a header declares before it
// reads them, so the reader checks them against the file first.
TEST_F(ImageTest, ExrWithInflatedHeaderSizesIsRejectedBeforeAllocation) {
  const fs::path p = dir_ / "h.exr";
  WriteExr(p, Ramp(16, 8, 3));
  const std::string good = ReadFile(p);
  auto rejects = [&](std::string bytes, const std::string& field) {
    WriteFileAtomic(dir_ / "bad.exr", bytes);
    try {
      ReadExr(dir_ / "bad.exr");
      ADD_FAILURE() << "accepted; expected a message naming " << field;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  // The size field of the first attribute ("channels", type "chlist") set to 1.6 GB.
  std::string inflated = good;
  const size_t at = inflated.find("chlist") + 7;
  const int32_t huge = 1685213029;
  std::memcpy(inflated.data() + at, &huge, 4);
  rejects(inflated, "channels");
  // A data window of 2^31 lines.
  std::string tall = good;
  const size_t dw = tall.find("dataWindow") + 11 + 6 + 4;
  const int32_t max_y = 0x7ffffff0;
  std::memcpy(tall.data() + dw + 12, &max_y, 4);
  rejects(tall, "dataWindow");
  // Not EXR at all, and a multi-part flag.
  rejects(std::string("\x76\x2f\x31\x01\x02\x10\x00\x00", 8), "multi-part");
}

// Bytes this process has read through read calls (Linux /proc/self/io "rchar").
int64_t BytesReadSoFar() {
  std::ifstream io("/proc/self/io");
  std::string key;
  int64_t value = 0;
  while (io >> key >> value)
    if (key == "rchar:") return value;
  return -1;
}

// The header walk reads only as far as the header, not 1 MiB up front: at the half-resolution
// rig's 1.2 MB images the build read every image almost twice. A header longer than the first
// read (a 200 kB attribute) is still walked to its end.
TEST_F(ImageTest, ExrReaderReadsTheFileAboutOnceWhateverItsHeader) {
  Image noise = Ramp(400, 300, 3);  // float noise: ZIP leaves it near 1.4 MB
  const fs::path p = dir_ / "n.exr";
  WriteExr(p, noise, ExrPixelType::kFloat);
  const auto size = int64_t(fs::file_size(p));
  ASSERT_GT(size, int64_t(1) << 20);
  const int64_t before = BytesReadSoFar();
  ASSERT_GE(before, 0) << "no /proc/self/io";
  const Image back = ReadExr(p);
  const int64_t read = BytesReadSoFar() - before;
  EXPECT_EQ(back.data, noise.data);
  EXPECT_GE(read, size);
  EXPECT_LT(read, size + size / 10) << "read " << read << " bytes of a " << size << "-byte file";

  noise.metadata["notes"] = std::string(200'000, 'n');
  WriteExr(p, noise, ExrPixelType::kFloat);
  EXPECT_EQ(ReadExr(p).metadata.at("notes").size(), 200'000u);
}

TEST_F(ImageTest, Png8And16RoundTrip) {
  cv::Mat m16(20, 30, CV_16UC3), m8(20, 30, CV_8UC1);
  cv::randu(m16, 0, 65535);
  cv::randu(m8, 0, 255);
  WritePng(dir_ / "a.png", m16, R"({"exposure_us": 100})");
  WritePng(dir_ / "b.png", m8);
  const cv::Mat b16 = ReadPng(dir_ / "a.png"), b8 = ReadPng(dir_ / "b.png");
  EXPECT_EQ(b16.type(), CV_16UC3);
  EXPECT_EQ(b8.type(), CV_8UC1);
  EXPECT_EQ(cv::norm(b16, m16, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(b8, m8, cv::NORM_INF), 0);
  EXPECT_EQ(ReadFile(dir_ / "a.png.json"), R"({"exposure_us": 100})");
}

TEST_F(ImageTest, TruncatedOrHostilePngIsTypedError) {
  cv::Mat m(64, 64, CV_16UC1);
  cv::randu(m, 0, 65535);
  WritePng(dir_ / "p.png", m);
  std::string bytes = ReadFile(dir_ / "p.png");
  WriteFileAtomic(dir_ / "cut.png", bytes.substr(0, bytes.size() / 2));
  EXPECT_THROW(ReadPng(dir_ / "cut.png"), InputError);
  // IHDR claiming 2^31 x 2^31 pixels: rejected before any allocation.
  std::string big = bytes;
  big[16] = big[20] = char(0x7f);
  WriteFileAtomic(dir_ / "big.png", big);
  EXPECT_THROW(ReadPng(dir_ / "big.png"), InputError);
  WriteFileAtomic(dir_ / "x.png", "not a png");
  EXPECT_THROW(ReadPng(dir_ / "x.png"), InputError);
}

TEST(Tonemap, SrgbEndpoints) {
  Image img(2, 1, 3);
  img.at(1, 0, 0) = img.at(1, 0, 1) = img.at(1, 0, 2) = 1.f;
  const cv::Mat m = TonemapToSrgb8(img);
  EXPECT_EQ(m.at<cv::Vec3b>(0, 0)[0], 0);
  EXPECT_EQ(m.at<cv::Vec3b>(0, 1)[0], 255);
  img.at(1, 0, 0) = 0.214f;  // sRGB(0.214) ~ 0.5
  EXPECT_NEAR(TonemapToSrgb8(img).at<cv::Vec3b>(0, 1)[2], 128, 1);
}

}  // namespace
}  // namespace srf
