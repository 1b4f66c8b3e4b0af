// Runs the srf program as a user would and checks its output and exit codes.

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/fs.h"
#include "core/image.h"

namespace srf {
namespace {

struct Result {
  int code;
  std::string out;
};

Result Srf(const std::string& args) {
  const std::string cmd = fmt::format("{}/cli/srf {} 2>&1", SRF_BINARY_DIR, args);
  FILE* p = ::popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  const int status = ::pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

TEST(Cli, HelpListsWorkingCommandsOnly) {
  const Result r = Srf("--help");
  EXPECT_EQ(r.code, 0);
  for (const char* c : {"rig", "scan", "image", "sim", "--threads", "--quiet"})
    EXPECT_NE(r.out.find(c), std::string::npos) << c << "\n" << r.out;
  EXPECT_EQ(r.out.find("not implemented"), std::string::npos);
}

TEST(Cli, VersionNamesGitRevision) {
  const Result r = Srf("--version");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("srf 0."), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("(git "), std::string::npos) << r.out;
}

TEST(Cli, BadUsageExitsTwo) {
  EXPECT_EQ(Srf("--no-such-flag").code, 2);
  EXPECT_EQ(Srf("frobnicate").code, 2);
  EXPECT_EQ(Srf("rig show").code, 2);  // --rig is required
}

TEST(Cli, RigShowAndBadRigNamesTheKey) {
  const Result ok =
      Srf(fmt::format("rig show --rig {}/configs/rigs/sim-small.yaml", SRF_SOURCE_DIR));
  EXPECT_EQ(ok.code, 0) << ok.out;
  EXPECT_NE(ok.out.find("72 views"), std::string::npos) << ok.out;

  const fs::path bad = fs::temp_directory_path() / fmt::format("srf_cli_bad_{}.yaml", ::getpid());
  std::string text = ReadFile(fs::path(SRF_SOURCE_DIR) / "configs/rigs/sim-small.yaml");
  text.replace(text.find("steps: 12"), 9, "steps: -12");
  WriteFileAtomic(bad, text);
  const Result r = Srf("rig show --rig " + bad.string());
  fs::remove(bad);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("turntable.steps"), std::string::npos) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << "one clear line:\n" << r.out;
}

TEST(Cli, ScanInfoOnMissingScanExitsTwo) {
  const Result r = Srf("scan info /nonexistent/scan");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("scan.json"), std::string::npos) << r.out;
}

TEST(Cli, SimRenderWritesLinearTruth) {
  const fs::path out = fs::temp_directory_path() / fmt::format("srf_cli_sim_{}.exr", ::getpid());
  const fs::path alpha = fs::temp_directory_path() / fmt::format("srf_cli_simA_{}.exr", ::getpid());
  const std::string rig = fmt::format("{}/configs/rigs/sim-small.yaml", SRF_SOURCE_DIR);
  const Result r =
      Srf(fmt::format("sim render --rig {} --view cam2:3 --lamp 9 --spp 1 --out {} "
                      "--alpha {}",
                      rig, out.string(), alpha.string()));
  ASSERT_EQ(r.code, 0) << r.out;
  const Image img = ReadExr(out);
  EXPECT_EQ(img.width, 256);
  EXPECT_EQ(img.channels, 3);
  EXPECT_EQ(img.metadata.at("srf.scene"), "doll");
  const Image a = ReadExr(alpha);
  double lit = 0, covered = 0;
  for (size_t p = 0; p < img.pixels(); ++p) {
    lit += img.data[3 * p] > 0.02f;
    covered += a.data[p] > 0.5f;
  }
  EXPECT_GT(lit, 500);
  EXPECT_GT(covered, 2000);
  fs::remove(out);
  fs::remove(alpha);
  // Bad views and lamps are usage errors, leave no file, and name the flag.
  const Result bad = Srf(fmt::format("sim render --rig {} --view 9:0 --out {}", rig, out.string()));
  EXPECT_EQ(bad.code, 2) << bad.out;
  EXPECT_NE(bad.out.find("--view"), std::string::npos) << bad.out;
  EXPECT_EQ(
      Srf(fmt::format("sim render --rig {} --view 0:0 --lamp 99 --out {}", rig, out.string())).code,
      2);
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace srf
