// The sharded render and build through a real Slurm cluster of one node (docs/CLUSTER.md): the
// test writes a munge key and a minimal slurm.conf into a temporary folder, starts munged,
// slurmctld and slurmd in the foreground on free loopback ports, submits `srf slurm build` (a
// 4-task compression array between its silhouette, hull and merge jobs) and `srf slurm render`
// (a 4-task frame array and the encode job) of a small simulated scan, waits for the last job of
// each, and compares the reflectance file and every frame byte for byte with a single-process
// run. The daemons are stopped by their process ids when the test ends, also when it fails.
//
// Needs Debian's slurm-wlm and munge (scripts/install-deps). Slow (LABEL e2e): under a minute on
// two cores, most of it Slurm's scheduling; run it with `ctest --test-dir out -R SlurmCluster`.

#include <fcntl.h>
#include <netinet/in.h>
#include <pwd.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <regex>
#include <thread>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/fs.h"
#include "core/process.h"
#include "scan/layout.h"
#include "tests/build/sim_fixture.h"

extern char** environ;

namespace srf {
namespace {

using Clock = std::chrono::steady_clock;

// A program run in the background with its output in a log, stopped (SIGTERM, then SIGKILL
// after 10 s) and reaped when the object goes.
class Daemon {
 public:
  Daemon(const std::vector<std::string>& argv, const fs::path& log) : name_(argv[0]), log_(log) {
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    const int err = posix_spawnp(&pid_, argv[0].c_str(), &actions, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (err != 0) pid_ = -1;
  }
  ~Daemon() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGTERM);
    int status = 0;
    for (int i = 0; i < 100; ++i) {
      if (::waitpid(pid_, &status, WNOHANG) == pid_) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, &status, 0);
  }
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;
  bool Running() const { return pid_ > 0 && ::waitpid(pid_, nullptr, WNOHANG) == 0; }
  std::string Log() const { return fs::exists(log_) ? ReadFile(log_) : ""; }
  const std::string& name() const { return name_; }

 private:
  std::string name_;
  fs::path log_;
  pid_t pid_ = -1;
};

// A loopback TCP port nobody listens on now.
int FreePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof(a);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0 ||
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
    ::close(fd);
    return -1;
  }
  ::close(fd);
  return ntohs(a.sin_port);
}

std::string Hostname() {
  char h[256] = {};
  ::gethostname(h, sizeof(h) - 1);
  return h;
}

ProcessResult Slurm(const std::vector<std::string>& argv) {
  return RunProcess(argv, "slurm-client");
}

std::string Srf() { return SRF_BINARY_DIR "/cli/srf"; }

// The job ids that `srf slurm` printed ("job 12 merge: ...") by step name.
std::map<std::string, std::string> JobIds(const std::string& out) {
  std::map<std::string, std::string> ids;
  static const std::regex line(R"(job (\d+) ([a-z]+)[ :])");
  for (std::sregex_iterator it(out.begin(), out.end(), line), end; it != end; ++it)
    ids[(*it)[2]] = (*it)[1];
  return ids;
}

// Polls `scontrol show job` until the job is COMPLETED (true) or cannot complete any more (false:
// failed, cancelled, or waiting on a dependency that failed); *state gets the last state line.
bool WaitForJob(const std::string& id, double timeout_s, std::string* state) {
  const auto until = Clock::now() + std::chrono::duration<double>(timeout_s);
  static const std::regex field(R"(JobState=(\S+) Reason=(\S+))");
  while (Clock::now() < until) {
    const ProcessResult r = Slurm({"scontrol", "show", "job", id});
    std::smatch m;
    if (r.exit_code == 0 && std::regex_search(r.output, m, field)) {
      *state = m[0];
      const std::string s = m[1], reason = m[2];
      if (s == "COMPLETED") return true;
      if (s == "FAILED" || s == "CANCELLED" || s == "TIMEOUT" || s == "NODE_FAIL" ||
          s == "OUT_OF_MEMORY" || reason == "DependencyNeverSatisfied")
        return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  *state += " (timed out)";
  return false;
}

std::string Logs(const fs::path& folder) {
  std::string s;
  if (!fs::is_directory(folder)) return s;
  for (const auto& e : fs::directory_iterator(folder))
    if (e.path().extension() == ".log")
      s += fmt::format("--- {}\n{}", e.path().filename().string(), ReadFile(e.path()));
  return s;
}

class SlurmCluster : public ::testing::Test {
 protected:
  void SetUp() override {
    for (const char* p : {"munged", "mungekey", "slurmctld", "slurmd", "sbatch", "scontrol"})
      ASSERT_FALSE(FindProgram(p).empty()) << p << " is not installed (scripts/install-deps)";
    dir_ = fs::temp_directory_path() / fmt::format("srf_slurm_{}", ::getpid());
    fs::remove_all(dir_);
    for (const char* d : {"munge", "state", "spool", "log"}) fs::create_directories(dir_ / d);
    fs::permissions(dir_ / "munge", fs::perms::owner_all, fs::perm_options::replace);
    // munged refuses a socket folder others cannot enter, and slurmd's job steps run as us.
    fs::permissions(dir_, fs::perms::owner_all | fs::perms::group_exec | fs::perms::others_exec,
                    fs::perm_options::replace);
    const fs::path key = dir_ / "munge/munge.key", socket = dir_ / "munge/munge.socket";
    ASSERT_EQ(RunProcess({"mungekey", "--create", "--keyfile=" + key.string()}, "munge").exit_code,
              0);
    munged_ = std::make_unique<Daemon>(
        std::vector<std::string>{"munged", "-F", "-f", "--socket=" + socket.string(),
                                 "--key-file=" + key.string(),
                                 "--pid-file=" + (dir_ / "munge/munged.pid").string(),
                                 "--seed-file=" + (dir_ / "munge/munged.seed").string(),
                                 "--log-file=" + (dir_ / "log/munged.log").string()},
        dir_ / "log/munged.out");
    const std::string host = Hostname();
    const passwd* pw = ::getpwuid(::getuid());
    ASSERT_NE(pw, nullptr);
    const std::string d = dir_.string();
    const std::string conf = fmt::format(
        "ClusterName=srftest\nSlurmctldHost={0}(127.0.0.1)\nSlurmctldPort={1}\nSlurmdPort={2}\n"
        "SlurmUser={3}\nSlurmdUser={3}\nAuthType=auth/munge\nCredType=cred/munge\n"
        "AuthInfo=socket={4}\nStateSaveLocation={5}/state\nSlurmdSpoolDir={5}/spool\n"
        "SlurmctldPidFile={5}/slurmctld.pid\nSlurmdPidFile={5}/slurmd.pid\n"
        "SlurmctldLogFile={5}/log/slurmctld.log\nSlurmdLogFile={5}/log/slurmd.log\n"
        "ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n"
        "JobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n"
        "JobCompType=jobcomp/none\nMpiDefault=none\nSchedulerType=sched/builtin\n"
        "SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\nReturnToService=2\n"
        "MailProg=/bin/true\nMinJobAge=3600\n"
        "NodeName={0} NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN\n"
        "PartitionName=test Nodes={0} Default=YES MaxTime=INFINITE State=UP\n",
        host, FreePort(), FreePort(), pw->pw_name, socket.string(), d);
    WriteFileAtomic(dir_ / "slurm.conf", conf);
    ::setenv("SLURM_CONF", (dir_ / "slurm.conf").c_str(), 1);
    // munged creates its socket before the controller authenticates anything.
    for (int i = 0; i < 100 && !fs::exists(socket); ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    ASSERT_TRUE(fs::exists(socket)) << munged_->Log();
    slurmctld_ = std::make_unique<Daemon>(
        std::vector<std::string>{"slurmctld", "-D", "-f", (dir_ / "slurm.conf").string()},
        dir_ / "log/slurmctld.out");
    slurmd_ = std::make_unique<Daemon>(
        std::vector<std::string>{"slurmd", "-D", "-f", (dir_ / "slurm.conf").string()},
        dir_ / "log/slurmd.out");
    // The node is up when sinfo says idle.
    std::string state;
    for (int i = 0; i < 120; ++i) {
      const ProcessResult r = Slurm({"sinfo", "-h", "-o", "%T"});
      state = r.output;
      if (r.exit_code == 0 && state.find("idle") != std::string::npos) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
    ASSERT_NE(state.find("idle"), std::string::npos) << "node state: " << state << "\nslurmctld:\n"
                                                     << slurmctld_->Log() << "\nslurmd:\n"
                                                     << slurmd_->Log();
  }
  void TearDown() override {
    // slurmd first (it ends its job steps), then the controller, then munge.
    slurmd_.reset();
    slurmctld_.reset();
    munged_.reset();
    ::unsetenv("SLURM_CONF");
    if (!HasFailure())
      fs::remove_all(dir_);
    else
      std::printf("left %s for inspection\n", dir_.c_str());
  }
  std::string DaemonLogs() const {
    return fmt::format("slurmctld:\n{}\nslurmd:\n{}", ReadFile(dir_ / "log/slurmctld.log"),
                       ReadFile(dir_ / "log/slurmd.log"));
  }
  fs::path dir_;
  std::unique_ptr<Daemon> munged_, slurmctld_, slurmd_;
};

TEST_F(SlurmCluster, ArrayJobsRenderAndBuildLikeOneProcess) {
  const auto start = Clock::now();
  // A small simulated scan (sim-small cut to 3 steps, 2 arm positions, 96 px: 18 views), one copy
  // built and rendered by one process, one through Slurm.
  const fs::path rig = dir_ / "rig.yaml", single = dir_ / "single", sharded = dir_ / "sharded";
  WriteFileAtomic(rig, build::testing::SmallRigYaml(3, 2, 96, "doll"));
  ProcessResult r =
      RunProcess({Srf(), "-q", "sim", "scan", "--rig", rig.string(), "--out", single.string()}, "");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  fs::copy(single, sharded, fs::copy_options::recursive);
  r = RunProcess({Srf(), "-q", "--threads", "1", "build", single.string(), "--depth", "6"}, "");
  ASSERT_EQ(r.exit_code, 0) << r.output;

  r = RunProcess({Srf(), "slurm", "build", sharded.string(), "--tasks", "4", "--", "--depth", "6"},
                 "");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::map<std::string, std::string> ids = JobIds(r.output);
  ASSERT_EQ(ids.size(), 4u) << r.output;
  std::string state;
  ASSERT_TRUE(WaitForJob(ids["merge"], 600, &state))
      << state << "\n"
      << Logs(sharded / layout::kSlurm) << DaemonLogs();
  // Every task of the array ran, each its own shard.
  const std::string logs = Logs(sharded / layout::kSlurm);
  for (int i = 0; i < 4; ++i)
    EXPECT_NE(logs.find(fmt::format("shard {}/4: ", i)), std::string::npos) << logs;
  EXPECT_EQ(ReadFile(sharded / layout::kReflectance), ReadFile(single / layout::kReflectance));
  for (const char* f : {"hull/hull.ply", "hull/surfels.ply", "hull/visibility/cam2/s001.exr"})
    EXPECT_EQ(ReadFile(sharded / f), ReadFile(single / f)) << f;
  EXPECT_FALSE(fs::exists(sharded / layout::kParts));
  r = RunProcess({Srf(), "verify", sharded.string()}, "");
  EXPECT_EQ(r.exit_code, 0) << r.output;

  // Render: 8 frames in 4 tasks, then the MP4.
  const fs::path anim = dir_ / "anim.yaml";
  WriteFileAtomic(anim,
                  "fps: 8\nframes: 8\ncamera: {view: 4, width: 64, height: 64}\n"
                  "lights:\n  - {type: point, position_m: [1, 0.5, 1], color: [1, 0.6, 0.3]}\n"
                  "warps:\n  - type: twist\n    keys:\n"
                  "      - {time_s: 0, angle_deg_per_m: 0}\n"
                  "      - {time_s: 1, angle_deg_per_m: 300}\n");
  r = RunProcess({Srf(), "-q", "--threads", "1", "render", single.string(), "--anim", anim.string(),
                  "--out", (dir_ / "frames_single").string()},
                 "");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const fs::path frames = dir_ / "frames_sharded", video = dir_ / "sharded.mp4";
  r = RunProcess({Srf(), "slurm", "render", sharded.string(), "--anim", anim.string(), "--out",
                  frames.string(), "--video", video.string(), "--tasks", "4"},
                 "");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  ids = JobIds(r.output);
  ASSERT_EQ(ids.size(), 2u) << r.output;
  ASSERT_TRUE(WaitForJob(ids["encode"], 600, &state))
      << state << "\n"
      << Logs(sharded / layout::kSlurm) << DaemonLogs();
  for (int i = 0; i < 8; ++i)
    for (const char* ext : {"exr", "png"}) {
      const std::string f = fmt::format("frame_{:05}.{}", i, ext);
      ASSERT_TRUE(fs::exists(frames / f)) << f;
      EXPECT_EQ(ReadFile(frames / f), ReadFile(dir_ / "frames_single" / f)) << f;
    }
  for (int i = 0; i < 4; ++i)
    EXPECT_TRUE(fs::exists(frames / fmt::format("render.shard{}of4.json", i))) << i;
  EXPECT_GT(fs::file_size(video), 0u);

  // Slurm runs a task again (as after a node failure or pre-emption): task 1 renders frames 1
  // and 5 a second time, over the first ones, to the same bytes.
  const std::string task = ids["frames"] + "_1";
  const fs::path task_log =
      sharded / layout::kSlurm / fmt::format("srf-render-sharded-frames-{}_1.log", ids["frames"]);
  ASSERT_TRUE(fs::exists(task_log)) << Logs(sharded / layout::kSlurm);
  const auto written = fs::last_write_time(frames / "frame_00005.exr");
  r = Slurm({"scontrol", "requeue", task});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // Slurm holds a requeued job back by two minutes (its begin time); let it start now.
  r = Slurm({"scontrol", "update", "JobId=" + task, "StartTime=now"});
  EXPECT_EQ(r.exit_code, 0) << r.output;
  bool rerun = false;
  for (int i = 0; i < 600 && !rerun; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    const std::string log = fs::exists(task_log) ? ReadFile(task_log) : "";
    const ProcessResult show = Slurm({"scontrol", "show", "job", task});
    rerun = log.find("restart 1") != std::string::npos &&
            show.output.find("JobState=COMPLETED") != std::string::npos;
  }
  ASSERT_TRUE(rerun) << Logs(sharded / layout::kSlurm) << DaemonLogs();
  EXPECT_NE(fs::last_write_time(frames / "frame_00005.exr"), written);
  for (int i : {1, 5})
    for (const char* ext : {"exr", "png"}) {
      const std::string f = fmt::format("frame_{:05}.{}", i, ext);
      EXPECT_EQ(ReadFile(frames / f), ReadFile(dir_ / "frames_single" / f)) << f;
    }
  std::printf("slurm: build, render and a requeued task of 18 views and 8 frames in %.0f s\n",
              std::chrono::duration<double>(Clock::now() - start).count());
}

}  // namespace
}  // namespace srf
