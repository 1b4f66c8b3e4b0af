// The real `srf acquire` as a child process: killed (SIGKILL) at several points and resumed, and
// stopped with SIGINT and resumed; the resumed scans are byte-identical to an uninterrupted one.

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include <gtest/gtest.h>

#include "capture_fixture.h"
#include "scan/layout.h"

namespace srf::acquire {
namespace {

using testing::DataFiles;
using testing::JournalContent;
using testing::TempDir;
using testing::TinyRigYaml;
using testing::WriteText;

const char* kSrf = SRF_BINARY_DIR "/cli/srf";

struct Child {
  pid_t pid = -1;
  fs::path log;
};

Child Start(const std::vector<std::string>& args, const fs::path& log) {
  Child c;
  c.log = log;
  c.pid = ::fork();
  if (c.pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(kSrf));
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(kSrf, argv.data());
    ::_exit(127);
  }
  return c;
}

// Exit code, or 128 + signal.
int Wait(const Child& c) {
  int status = 0;
  ::waitpid(c.pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

int JournalLines(const fs::path& scan) {
  std::error_code ec;
  if (!fs::exists(scan / layout::kJournal, ec)) return 0;
  const std::string t = ReadFile(scan / layout::kJournal);
  return int(std::count(t.begin(), t.end(), '\n'));
}

// Sends `sig` once the journal has at least `lines` lines (or the child ended first).
int SignalAfter(const Child& c, const fs::path& scan, int lines, int sig) {
  for (;;) {
    int status = 0;
    if (::waitpid(c.pid, &status, WNOHANG) == c.pid)
      return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    if (JournalLines(scan) >= lines) {
      ::kill(c.pid, sig);
      return Wait(c);
    }
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
}

class Resume : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(fs::exists(kSrf)) << kSrf;
    WriteText(dir_.path / "tiny.yaml", TinyRigYaml());
    const Child ref = Start({"acquire", rig(), "--no-targets", "--quiet", "--out", ref_dir()},
                            dir_.path / "ref.log");
    ASSERT_EQ(Wait(ref), 0) << ReadFile(dir_.path / "ref.log");
    ASSERT_EQ(JournalLines(ref_dir()), kLines);
  }
  std::string rig() const { return (dir_.path / "tiny.yaml").string(); }
  std::string ref_dir() const { return (dir_.path / "ref").string(); }
  void ExpectSameAsReference(const fs::path& scan) {
    const auto a = DataFiles(scan), b = DataFiles(ref_dir());
    EXPECT_EQ(a.size(), b.size());
    for (const auto& [path, bytes] : b) {
      auto it = a.find(path);
      ASSERT_NE(it, a.end()) << path;
      EXPECT_TRUE(it->second == bytes) << path << " differs";
    }
    EXPECT_EQ(JournalContent(scan), JournalContent(ref_dir()));
    for (const auto& e : fs::recursive_directory_iterator(scan))
      EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
  }
  // Header, two responses, twelve units.
  static constexpr int kLines = 15;
  TempDir dir_;
};

TEST_F(Resume, KilledAtSeveralPointsTheResumedScanIsByteIdentical) {
  // Each case: kill after these journal line counts in turn (the resumes killed again), then
  // resume to the end.
  const std::vector<std::vector<int>> cases = {{1}, {3, 6}, {9, 13}};
  for (size_t k = 0; k < cases.size(); ++k) {
    const fs::path scan = dir_.path / fmt::format("scan{}", k);
    for (size_t i = 0; i < cases[k].size(); ++i) {
      std::vector<std::string> args = {"acquire", "--quiet", "--sim-speed", "5"};
      if (i == 0)
        args.insert(args.end(), {rig(), "--no-targets", "--out", scan.string()});
      else
        args.insert(args.end(), {"--resume", scan.string()});
      const Child c = Start(args, dir_.path / "kill.log");
      const int rc = SignalAfter(c, scan, cases[k][i], SIGKILL);
      EXPECT_EQ(rc, 128 + SIGKILL)
          << "the capture ended before the kill: " << ReadFile(dir_.path / "kill.log");
      EXPECT_LT(JournalLines(scan), kLines);
    }
    const Child c =
        Start({"acquire", "--quiet", "--resume", scan.string()}, dir_.path / "resume.log");
    ASSERT_EQ(Wait(c), 0) << ReadFile(dir_.path / "resume.log");
    ExpectSameAsReference(scan);
  }
}

TEST_F(Resume, InterruptStopsAfterTheCurrentUnitAndResumes) {
  const fs::path scan = dir_.path / "scan";
  const Child c =
      Start({"acquire", rig(), "--no-targets", "--sim-speed", "5", "--out", scan.string()},
            dir_.path / "int.log");
  EXPECT_EQ(SignalAfter(c, scan, 6, SIGINT), 130) << ReadFile(dir_.path / "int.log");
  const std::string log = ReadFile(dir_.path / "int.log");
  EXPECT_NE(log.find("resume with: srf acquire --resume"), std::string::npos) << log;
  const int lines = JournalLines(scan);
  EXPECT_GE(lines, 6);
  EXPECT_LT(lines, kLines);
  const Child r =
      Start({"acquire", "--quiet", "--resume", scan.string()}, dir_.path / "resume.log");
  ASSERT_EQ(Wait(r), 0) << ReadFile(dir_.path / "resume.log");
  ExpectSameAsReference(scan);
}

TEST_F(Resume, ResumeOfACompleteScanWritesNothingNew) {
  const Child c = Start({"acquire", "--resume", ref_dir()}, dir_.path / "again.log");
  ASSERT_EQ(Wait(c), 0) << ReadFile(dir_.path / "again.log");
  EXPECT_EQ(JournalLines(ref_dir()), kLines);
  EXPECT_NE(ReadFile(dir_.path / "again.log").find("0 written, 12 already done"), std::string::npos)
      << ReadFile(dir_.path / "again.log");
}

}  // namespace
}  // namespace srf::acquire
