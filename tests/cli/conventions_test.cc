// The command line's conventions, the same in every command: global flags anywhere on the line,
// -q silent but for errors, -v the stages' detail lines, parser errors in the program's one-line
// form with the command's own help, and one way to name the rig.

#include <unistd.h>

#include <functional>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/fs.h"
#include "tests/cli/run_srf.h"

namespace srf {
namespace {

using Result = testing::SrfResult;
using testing::Srf;

const std::string kRig = SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml";
const std::string kAnim = SRF_SOURCE_DIR "/configs/anims/wave.yaml";

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// The names under "Subcommands:" in a --help text.
std::vector<std::string> SubcommandsIn(const std::string& help) {
  std::vector<std::string> names;
  bool in_list = false;
  for (const std::string& line : Lines(help)) {
    if (line.rfind("Subcommands:", 0) == 0) {
      in_list = true;
      continue;
    }
    if (!in_list) continue;
    if (line.empty() || line[0] != ' ') break;
    std::istringstream words(line);
    std::string name;
    words >> name;
    names.push_back(name);
  }
  return names;
}

// Every command `srf --help` lists, and below it every subcommand its own --help lists.
std::vector<std::string> AllCommands() {
  std::vector<std::string> all;
  for (const std::string& c : SubcommandsIn(Srf("--help").out)) {
    all.push_back(c);
    for (const std::string& s : SubcommandsIn(Srf(c + " --help").out)) all.push_back(c + " " + s);
  }
  return all;
}

// A scan folder (4 table steps, no HDR images) and an EXR, made once for the tests below.
class Conventions : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / fmt::format("srf_cli_conv_{}", ::getpid()));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    std::string rig = ReadFile(kRig);
    rig.replace(rig.find("  steps: 12"), 11, "  steps: 4");
    WriteFileAtomic(*dir_ / "rig.yaml", rig);
    const Result scan = Srf(fmt::format("sim scan --rig {} --no-hdr --no-backgrounds --out {}",
                                        Path("rig.yaml"), Path("scan")));
    ASSERT_EQ(scan.code, 0) << scan.out;
    const Result view = Srf(fmt::format("sim render --rig {} --view 0:0 --lamp 0 --spp 1 --out {}",
                                        kRig, Path("v.exr")));
    ASSERT_EQ(view.code, 0) << view.out;
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static std::string Path(const std::string& name) { return (*dir_ / name).string(); }
  static fs::path* dir_;
};
fs::path* Conventions::dir_ = nullptr;

// Each command, with arguments that finish in a second or two: a successful form where one is
// cheap, else a form that fails on bad input (whose error -q must still print).
struct Case {
  std::string args;
  bool succeeds;
};

std::map<std::string, Case> CasesFor(const std::string& scan, const std::string& dir) {
  const std::string rig = dir + "/rig.yaml", exr = dir + "/v.exr", none = dir + "/none";
  return {
      {"run",
       {fmt::format("--rig {} --out {}/run --from calibrate --to calibrate", rig, none), false}},
      {"rig", {"", false}},
      {"rig show", {"--rig " + rig, true}},
      {"hw", {"", false}},
      {"hw list", {"", true}},
      {"hw check", {fmt::format("--rig {} --move-deg 0.5", rig), true}},
      {"acquire", {fmt::format("{} --dry-run", rig), true}},
      {"calibrate", {scan, false}},
      {"calibrate intrinsics",
       {fmt::format("--images {} --pattern chessboard:9x6:0.025 --out {}/c.json", none, dir),
        false}},
      {"build", {scan, false}},
      {"render",
       {fmt::format("{} --anim {} --out {}/frames --frames 0:1", scan, kAnim, dir), false}},
      // The truth scan has no surfels: the error alone (a view that starts runs until stopped).
      {"view", {fmt::format("{} --port 0", scan), false}},
      {"slurm", {"", false}},
      {"slurm render",
       {fmt::format("{} --anim {} --out {}/frames --tasks 2 --dry-run", scan, kAnim, dir), true}},
      {"slurm build", {fmt::format("{} --tasks 2 --dry-run", scan), true}},
      {"verify", {scan, true}},
      {"report", {fmt::format("{} --out {}/report", scan, dir), true}},
      {"bench", {fmt::format("--suite nope --out {}/bench", dir), false}},
      {"sim", {"", false}},
      {"sim render",
       {fmt::format("--rig {} --view 1:2 --lamp 3 --spp 1 --out {}/w.exr", rig, dir), true}},
      {"sim scan",
       {fmt::format("--rig {} --no-hdr --no-backgrounds --out {}/s{{}}", rig, dir), true}},
      {"sim compare", {scan, true}},
      // The truth scan has no surfels to render: the error alone.
      {"sim score",
       {fmt::format("{} --anim {}/configs/anims/captured_view.yaml", scan, SRF_SOURCE_DIR), false}},
      {"scan", {"", false}},
      {"scan info", {scan, true}},
      {"image", {"", false}},
      {"image info", {exr, true}},
      {"image tonemap", {fmt::format("{} {}/t.png", exr, dir), true}},
  };
}

// `srf -q CMD ...` and `srf CMD ... -q` print nothing but errors, for every command: a command that
// succeeds prints nothing at all; one that fails prints its error (and the hint to its help) and
// exits as it does without -q.
TEST_F(Conventions, QuietPrintsNothingButErrorsInEveryCommand) {
  const std::map<std::string, Case> cases = CasesFor(Path("scan"), dir_->string());
  const std::vector<std::string> commands = AllCommands();
  ASSERT_GE(commands.size(), 20u);
  int run = 0;
  for (const std::string& command : commands) {
    const auto it = cases.find(command);
    ASSERT_NE(it, cases.end()) << "no -q case for `srf " << command << "`: add one here";
    for (const bool before : {true, false}) {
      // sim scan writes a new folder each time.
      const std::string args = fmt::format(fmt::runtime(it->second.args), run++);
      const std::string line =
          before ? fmt::format("-q {} {}", command, args) : fmt::format("{} {} -q", command, args);
      const Result q = Srf(line);
      SCOPED_TRACE("srf " + line);
      if (it->second.succeeds) {
        EXPECT_EQ(q.code, 0) << q.out;
        EXPECT_EQ(q.out, "");
        continue;
      }
      EXPECT_NE(q.code, 0) << q.out;
      EXPECT_EQ(q.code, Srf(fmt::format("{} {}", command, args)).code)
          << "-q changes the exit code";
      EXPECT_NE(q.out.find("srf: error: "), std::string::npos) << q.out;
      for (const std::string& l : Lines(q.out))
        EXPECT_TRUE(l.rfind("srf: error: ", 0) == 0 || l.rfind("srf: run `srf ", 0) == 0) << l;
    }
  }
}

// -v gives each stage's detail lines (spdlog debug), wherever it stands on the line; without it
// there are none.
TEST_F(Conventions, VerboseShowsTheStagesDetailLines) {
  const fs::path images = *dir_ / "images";
  fs::create_directories(images);
  for (int i = 1; i <= 14; ++i) {
    const fs::path p = fmt::format("/usr/share/doc/opencv-doc/examples/data/left{:02}.jpg", i);
    if (fs::exists(p)) fs::copy_file(p, images / p.filename(), fs::copy_options::skip_existing);
  }
  const std::vector<std::pair<std::string, std::string>> cases = {
      {fmt::format("hw check --rig {} --move-deg 0.5", kRig), "srf: debug: hw check: turntable"},
      {fmt::format("sim scan --rig {} --no-hdr --no-backgrounds --out {}", Path("rig.yaml"),
                   Path("v{}")),
       "srf: debug: truth scan: cam0 step 3"},
      {fmt::format("calibrate intrinsics --images {} --pattern chessboard:9x6:0.025 --out {}",
                   images.string(), Path("camera{}.json")),
       "srf: debug: detect: left0"},
  };
  int n = 0;
  for (const auto& [args, line] : cases) {
    const Result plain = Srf(fmt::format(fmt::runtime(args), n++));
    EXPECT_EQ(plain.code, 0) << plain.out;
    EXPECT_EQ(plain.out.find("srf: debug: "), std::string::npos) << plain.out;
    for (const std::string form : {"-v {}", "{} -v"}) {
      const Result v = Srf(fmt::format(fmt::runtime(form), fmt::format(fmt::runtime(args), n++)));
      EXPECT_EQ(v.code, 0) << v.out;
      EXPECT_NE(v.out.find(line), std::string::npos) << form << ": " << v.out;
    }
  }
}

// Every error of the command line is one line "srf: error: ..." naming the flag as typed and what
// was expected, then the hint to the help of the command being typed.
TEST_F(Conventions, UsageErrorsNameTheFlagAndTheCommandsHelp) {
  const std::string scan = Path("scan");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {fmt::format("render {} --anim {} --threads -1", scan, kAnim),
       "srf: error: --threads: expected an integer >= 0, got \"-1\"\n"
       "srf: run `srf render --help` for usage\n"},
      {fmt::format("render {} --anim {} --out {} --frame 0:2", scan, kAnim, Path("f")),
       "srf: error: --frame: expected a number >= 0, got \"0:2\"\n"
       "srf: run `srf render --help` for usage\n"},
      {fmt::format("hw check --rig {} --move-deg 95", kRig),
       "srf: error: --move-deg: expected a number from 0.01 to 90, got \"95\"\n"
       "srf: run `srf hw check --help` for usage\n"},
      {"rendr " + scan,
       "srf: error: unknown command \"rendr\"; did you mean \"render\"?\n"
       "srf: run `srf --help` for usage\n"},
      {"rig shw",
       "srf: error: unknown command \"rig shw\"; did you mean \"rig show\"?\n"
       "srf: run `srf rig --help` for usage\n"},
      {fmt::format("render {} --anim {} --out {} --framez 0:1", scan, kAnim, Path("f")),
       "srf: error: unknown flag --framez for `srf render`; did you mean --frames?\n"
       "srf: run `srf render --help` for usage\n"},
      {fmt::format("sim render --rig {} --view 0:0 --out {} --spp many", kRig, Path("x.exr")),
       "srf: error: --spp: expected an integer from 1 to 1024, got \"many\"\n"
       "srf: run `srf sim render --help` for usage\n"},
  };
  for (const auto& [args, expected] : cases) {
    const Result r = Srf(args);
    EXPECT_EQ(r.code, 2) << args;
    EXPECT_EQ(r.out, expected) << args;
  }
}

// Options of a stage given as flags are named as flags in their errors, enum or not.
TEST_F(Conventions, OptionErrorsNameTheFlagAsTyped) {
  const Result exposures = Srf(fmt::format("acquire {} --dry-run --exposures-us abc", kRig));
  EXPECT_EQ(exposures.code, 2);
  EXPECT_NE(exposures.out.find("--exposures-us: expected positive numbers"), std::string::npos)
      << exposures.out;
  const Result lamp = Srf(fmt::format("calibrate {} --lamp-model far", Path("scan")));
  EXPECT_EQ(lamp.code, 2);
  EXPECT_NE(lamp.out.find("--lamp-model: expected near or distant, got \"far\""), std::string::npos)
      << lamp.out;
  EXPECT_EQ(lamp.out.find("lamp_model"), std::string::npos) << lamp.out;
}

// A file or folder that is not there is said to be missing, with what was expected there.
TEST_F(Conventions, MissingFilesAreSaidToBeMissing) {
  const Result anim = Srf(fmt::format("render {} --anim nosuch.yaml", Path("scan")));
  EXPECT_EQ(anim.code, 2);
  EXPECT_EQ(anim.out,
            "srf: error: nosuch.yaml: no such file (expected an animation file, "
            "configs/anims/*.yaml)\n");
  const Result dir = Srf(fmt::format("calibrate {} --intrinsics-dir nosuchdir", Path("scan")));
  EXPECT_EQ(dir.code, 2);
  EXPECT_NE(dir.out.find("srf: error: nosuchdir: no such folder (expected --intrinsics-dir"),
            std::string::npos)
      << dir.out;
  const Result rig = Srf("rig show --rig nosuch-rig.yaml");
  EXPECT_EQ(rig.code, 2);
  EXPECT_EQ(rig.out, "srf: error: nosuch-rig.yaml: no such file\n");
}

// A misspelt required key is named as the unknown key it is, with the key it should be.
TEST_F(Conventions, MisspeltRequiredKeyIsNamed) {
  std::string anim = ReadFile(kAnim);
  anim.replace(anim.find("amplitude_m"), 11, "amplitud_m");
  WriteFileAtomic(*dir_ / "typo.yaml", anim);
  const Result r = Srf(fmt::format("sim render --rig {} --view 0:0 --warp {} --out {}", kRig,
                                   Path("typo.yaml"), Path("typo.exr")));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("amplitud_m: unknown key; did you mean \"amplitude_m\"?"), std::string::npos)
      << r.out;
}

// The rig is named the same way in every command that takes one: as the first argument or with
// --rig; both with different files is an error.
TEST_F(Conventions, EveryCommandTakesTheRigEitherWay) {
  const std::string rig = Path("rig.yaml");
  int n = 0;
  // The arguments after the rig; each sim scan writes a new folder.
  const std::vector<std::pair<std::string, std::function<std::string()>>> commands = {
      {"rig show", [] { return std::string(); }},
      {"hw check", [] { return std::string("--move-deg 0.5"); }},
      {"acquire", [] { return std::string("--dry-run"); }},
      {"sim render", [] { return fmt::format("--view 0:0 --spp 1 --out {}", Path("r.exr")); }},
      {"sim scan",
       [&n] {
         return fmt::format("--no-hdr --no-backgrounds --out {}", Path(fmt::format("r{}", n++)));
       }},
  };
  for (const auto& [command, rest] : commands) {
    for (const std::string& named : {rig, "--rig " + rig, rig + " --rig " + rig}) {
      const std::string line = fmt::format("{} {} {}", command, named, rest());
      const Result r = Srf(line);
      EXPECT_EQ(r.code, 0) << line << "\n" << r.out;
    }
    const std::string line = fmt::format("{} {} --rig {} {}", command, rig, kRig, rest());
    const Result both = Srf(line);
    EXPECT_EQ(both.code, 2) << line << "\n" << both.out;
    EXPECT_NE(both.out.find("srf: error: --rig: the rig given twice"), std::string::npos)
        << both.out;
  }
  // srf run takes it the same way: its usage error names the scan flag, not the rig.
  const Result run = Srf(fmt::format("run {}", rig));
  EXPECT_EQ(run.code, 2);
  EXPECT_NE(run.out.find("--out is required"), std::string::npos) << run.out;
  const Result none = Srf("rig show");
  EXPECT_EQ(none.code, 2);
  EXPECT_NE(none.out.find("srf: error: a rig file (`srf rig show RIG` or --rig RIG) is required"),
            std::string::npos)
      << none.out;
}

}  // namespace
}  // namespace srf
