// srf slurm render|build SCAN --tasks N ...: the sharded render or build as Slurm jobs
// (core/slurm.h, docs/CLUSTER.md). Arguments after `--` go to every `srf render` / `srf build`.

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "cli/command.h"
#include "core/error.h"
#include "core/slurm.h"
#include "scan/layout.h"
#include "scan/scan_folder.h"

namespace srf::cli {
namespace {

struct SlurmArgs {
  std::string scan, anim, out, video, frames, srf;
  int tasks = 4;
  bool dry_run = false;
  SlurmJobOptions job;
  std::vector<std::string> pass;  // after --
};

// The srf that runs the tasks: --srf, else this program (the same path on every node).
std::string SrfPath(const SlurmArgs& a) {
  if (!a.srf.empty()) return fs::absolute(a.srf).string();
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw RuntimeError("cannot find this program's path (/proc/self/exe); give --srf");
  return self.string();
}

std::vector<std::string> Srf(const SlurmArgs& a, std::vector<std::string> args) {
  std::vector<std::string> argv = {SrfPath(a), "--threads", fmt::format("{}", a.job.cpus_per_task)};
  argv.insert(argv.end(), args.begin(), args.end());
  argv.insert(argv.end(), a.pass.begin(), a.pass.end());
  return argv;
}

SlurmPlan MakePlan(const SlurmArgs& a, const std::string& what, const fs::path& scan) {
  if (a.tasks < 1) throw InputError("<flags>", "--tasks", fmt::format(">= 1, got {}", a.tasks));
  ScanFolder::Open(scan);  // a scan folder, or an InputError saying so
  SlurmPlan plan;
  plan.name = fmt::format("srf-{}-{}", what, scan.filename().string());
  plan.folder = scan / layout::kSlurm;
  plan.options = a.job;
  return plan;
}

int Submit(const SlurmArgs& a, const SlurmPlan& plan) {
  const SlurmSubmission s = SubmitSlurmPlan(plan, a.dry_run);
  for (size_t i = 0; i < plan.jobs.size(); ++i) {
    const SlurmJob& j = plan.jobs[i];
    fmt::print("{} {}{}: {}\n", a.dry_run ? "would submit" : fmt::format("job {}", s.job_ids[i]),
               j.name, j.array ? fmt::format(" (array of {})", j.tasks) : "",
               fmt::join(s.sbatch_argv[i], " "));
  }
  fmt::print("scripts and logs in {}\n", plan.folder.string());
  return 0;
}

int SlurmRender(const SlurmArgs& a) {
  const fs::path scan = fs::absolute(a.scan);
  SlurmPlan plan = MakePlan(a, "render", scan);
  std::vector<std::string> common = {"render", scan.string(),
                                     "--anim", fs::absolute(a.anim).string(),
                                     "--out",  fs::absolute(a.out).string()};
  if (!a.frames.empty()) common.insert(common.end(), {"--frames", a.frames});
  std::vector<std::string> frames = common, encode = common;
  frames.insert(frames.end(), {"--shard", "slurm"});
  encode.insert(encode.end(), {"--shard", fmt::format("0/{}", a.tasks), "--encode-only"});
  if (!a.video.empty()) encode.insert(encode.end(), {"--video", fs::absolute(a.video).string()});
  plan.jobs.push_back({"frames", Srf(a, frames), a.tasks, true, {}});
  plan.jobs.push_back({"encode", Srf(a, encode), 1, false, {0}});
  return Submit(a, plan);
}

int SlurmBuild(const SlurmArgs& a) {
  const fs::path scan = fs::absolute(a.scan);
  SlurmPlan plan = MakePlan(a, "build", scan);
  const std::string s = scan.string();
  // Silhouettes first (the shards read the masks); the hull and surfels beside the shards'
  // compression; the merge when both are done.
  plan.jobs.push_back(
      {"silhouettes", Srf(a, {"build", s, "--steps", "silhouettes"}), 1, false, {}});
  plan.jobs.push_back({"shards", Srf(a, {"build", s, "--shard", "slurm"}), a.tasks, true, {0}});
  plan.jobs.push_back({"hull", Srf(a, {"build", s, "--steps", "hull,surfels"}), 1, false, {0}});
  plan.jobs.push_back({"merge", Srf(a, {"build", s, "--merge"}), 1, false, {1, 2}});
  return Submit(a, plan);
}

void AddCommon(CLI::App* cmd, const std::shared_ptr<SlurmArgs>& a) {
  cmd->add_option("scan", a->scan, "the scan folder, on storage every node shares")->required();
  cmd->add_option("--tasks", a->tasks, "array tasks, one shard each (default 4)");
  cmd->add_option("--cpus", a->job.cpus_per_task,
                  "CPUs per task (--cpus-per-task; srf runs with --threads of it; default 1)");
  cmd->add_option("--partition", a->job.partition, "Slurm partition");
  cmd->add_option("--time", a->job.time, "time limit per task (e.g. 2:00:00)");
  cmd->add_option("--account", a->job.account, "Slurm account");
  cmd->add_option("--mem", a->job.mem, "memory per task (sbatch --mem, e.g. 8G)");
  cmd->add_option("--sbatch-option", a->job.extra,
                  "another #SBATCH option, one argument each (--sbatch-option=--qos=low)");
  cmd->add_option("--srf", a->srf, "the srf program the tasks run (default: this one)");
  cmd->add_flag("--dry-run", a->dry_run, "write the scripts into SCAN/slurm/, submit nothing");
  cmd->add_option("args", a->pass, "after --: flags for every srf render / srf build it runs");
}

}  // namespace

std::vector<Registered> RegisterSlurm(CLI::App* parent) {
  CLI::App* slurm = parent->add_subcommand(
      "slurm", "Run a sharded render or build as Slurm array jobs on a cluster (sbatch)");
  slurm->require_subcommand(1);
  auto r = std::make_shared<SlurmArgs>();
  CLI::App* render = slurm->add_subcommand(
      "render", "Frames as an array job (one shard a task), then the MP4 in a dependent job");
  AddCommon(render, r);
  render->add_option("--anim", r->anim, "animation file")->required();
  render->add_option("--out", r->out, "output folder for the frames (shared storage)")->required();
  render->add_option("--video", r->video, "the MP4 the dependent job encodes");
  render->add_option("--frames", r->frames, "frames A <= i < B only (A:B)");
  auto b = std::make_shared<SlurmArgs>();
  CLI::App* build = slurm->add_subcommand(
      "build",
      "Silhouettes, then compression as an array job beside hull and surfels, then the merge");
  AddCommon(build, b);
  return {{render, [r] { return SlurmRender(*r); }}, {build, [b] { return SlurmBuild(*b); }}};
}

}  // namespace srf::cli
