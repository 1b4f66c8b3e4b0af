// Output files are written in the format their extension names, where srf can write it, and
// refused with one error naming the flag and the extensions where it cannot; a missing parent
// folder of an output is refused, never created.

#include <unistd.h>

#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/fs.h"
#include "core/image.h"
#include "tests/cli/run_srf.h"
#include "tests/cli/temp_dir.h"
#include "tests/render/sim_scan_fixture.h"

namespace srf {
namespace {

using testing::Srf;
using testing::TempDir;

bool StartsWith(const fs::path& file, const std::string& magic) {
  return ReadFile(file).rfind(magic, 0) == 0;
}

const std::string kPng = "\x89PNG\r\n\x1a\n";
const std::string kJpeg = "\xff\xd8\xff";
const std::string kExr = "\x76\x2f\x31\x01";

fs::path WriteTestExr(const fs::path& dir) {
  Image img(8, 6, 3);
  for (size_t i = 0; i < img.data.size(); ++i) img.data[i] = 0.01f * float(i % 50);
  WriteExr(dir / "in.exr", img, ExrPixelType::kFloat);
  return dir / "in.exr";
}

TEST(CliOutputs, TonemapWritesTheFormatItsExtensionNames) {
  TempDir dir("tonemap");
  const fs::path in = WriteTestExr(dir.path);
  for (const auto& [name, magic] : std::vector<std::pair<std::string, std::string>>{
           {"o.png", kPng}, {"o.jpg", kJpeg}, {"o.JPEG", kJpeg}, {"o.exr", kExr}}) {
    const auto r = Srf(
        fmt::format("image tonemap {} {} --exposure 1", in.string(), (dir.path / name).string()));
    ASSERT_EQ(r.code, 0) << name << ": " << r.out;
    EXPECT_TRUE(StartsWith(dir.path / name, magic)) << name;
  }
  // EXR: the linear image scaled by 2^exposure.
  const Image src = ReadExr(in), out = ReadExr(dir.path / "o.exr");
  ASSERT_EQ(src.data.size(), out.data.size());
  for (size_t i = 0; i < src.data.size(); ++i) EXPECT_NEAR(out.data[i], 2 * src.data[i], 2e-3);
  for (const std::string name : {"o.bmp", "o"}) {
    const auto r = Srf(fmt::format("image tonemap {} {}", in.string(), (dir.path / name).string()));
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("OUT: a file name ending in .png, .jpg, .jpeg or .exr"), std::string::npos)
        << r.out;
    EXPECT_FALSE(fs::exists(dir.path / name));
  }
}

// A missing parent folder is an error naming the flag; nothing is created.
TEST(CliOutputs, AMissingParentFolderIsRefused) {
  TempDir dir("parent");
  const fs::path in = WriteTestExr(dir.path);
  const fs::path out = dir.path / "nosuch/sub/o.png";
  const auto r = Srf(fmt::format("image tonemap {} {}", in.string(), out.string()));
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("no such folder"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(dir.path / "nosuch"));
  const auto sim =
      Srf(fmt::format("sim render --rig {}/configs/rigs/sim-small.yaml --view 0:0 --spp 1 --out {}",
                      SRF_SOURCE_DIR, (dir.path / "nosuch/t.exr").string()));
  EXPECT_EQ(sim.code, 2) << sim.out;
  EXPECT_NE(sim.out.find("--out: no such folder"), std::string::npos) << sim.out;
  EXPECT_FALSE(fs::exists(dir.path / "nosuch"));
}

// A small renderable scan (the simulator's truth) and a two-frame animation.
struct RenderFixture {
  TempDir dir{"video"};
  fs::path scan = dir.path / "scan", anim = dir.path / "spin.yaml";
  RenderFixture() {
    const std::string yaml = render::testing::TinyRigYaml(32, 2, 3, 2, 1);
    auto world = sim::SimWorld::FromRig(ParseRig(YAML::Load(yaml), "tiny.yaml"));
    render::testing::SimScanOptions so;
    so.spacing_m = 0.006;
    render::testing::WriteSimScan(*world, yaml, scan, so);
    WriteFileAtomic(anim, "fps: 4\nframes: 2\ncamera: {view: 1, width: 32, height: 32}\n");
  }
  testing::SrfResult Render(const std::string& out, const std::string& video) {
    return Srf(fmt::format("render {} --anim {} --out {} --exposure 0 --video {}", scan.string(),
                           anim.string(), (dir.path / out).string(), video));
  }
};

TEST(CliOutputs, RenderVideoContainerFollowsTheExtension) {
  RenderFixture f;
  const std::vector<std::pair<std::string, std::string>> kinds = {
      {"o.mp4", std::string("\0\0\0", 3)},  // an ISO BMFF box size, then "ftyp"
      {"o.mkv", "\x1a\x45\xdf\xa3"},        // EBML
      {"o.webm", "\x1a\x45\xdf\xa3"},
      {"o.gif", "GIF89a"}};
  for (const auto& [name, magic] : kinds) {
    const fs::path video = f.dir.path / name;
    const auto r = f.Render("frames_" + name, video.string());
    ASSERT_EQ(r.code, 0) << name << ": " << r.out;
    EXPECT_TRUE(StartsWith(video, magic)) << name;
  }
  EXPECT_EQ(ReadFile(f.dir.path / "o.mp4").substr(4, 4), "ftyp");
  EXPECT_NE(ReadFile(f.dir.path / "o.webm").find("webm"), std::string::npos);
  EXPECT_EQ(ReadFile(f.dir.path / "o.mkv").find("webm"), std::string::npos);  // matroska
  // No extension, or one ffmpeg is not asked to write: refused before any frame is rendered.
  for (const std::string name : {"ovid", "o.avi"}) {
    const auto r = f.Render("frames_bad", (f.dir.path / name).string());
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("--video: a file name ending in .mp4, .mkv, .mov, .webm or .gif"),
              std::string::npos)
        << r.out;
    EXPECT_FALSE(fs::exists(f.dir.path / name));
    EXPECT_FALSE(fs::exists(f.dir.path / "frames_bad/frame_00000.png"));
  }
  // A video in a folder that does not exist: refused, not created.
  const auto r = f.Render("frames_nodir", (f.dir.path / "nosuch/o.mp4").string());
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_FALSE(fs::exists(f.dir.path / "nosuch"));
}

}  // namespace
}  // namespace srf
