#pragma once
// Submitting sharded work to Slurm (docs/CLUSTER.md): a chain of batch jobs, each an sbatch script
// written into a folder of the scan (shared storage: every node sees the scan folder at the same
// path) and submitted with `sbatch --parsable` through RunProcess, later ones depending on
// earlier ones with --dependency=afterok:<ids> and --kill-on-invalid-dep=yes (a job whose
// dependency failed is cancelled, not left waiting).
//
//   SlurmPlan plan;
//   plan.folder = scan / "slurm";
//   plan.jobs.push_back({"prep", {srf, "build", scan, "--steps", "silhouettes"}});
//   plan.jobs.push_back({"shards", {srf, "build", scan, "--shard", "slurm"}, 4, true, {0}});
//   plan.jobs.push_back({"merge", {srf, "build", scan, "--merge"}, 1, false, {1}});
//   SlurmSubmission s = SubmitSlurmPlan(plan, /*dry_run=*/false);
//
// An array job (--array=0-<tasks-1>): Slurm runs its command once per
// task with SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT set, which `--shard slurm` reads
// (core/shard.h). Every job is submitted with --requeue, so a task whose node fails or that is
// pre-empted runs again from the start; the commands write only through atomic renames and skip
// or repeat work deterministically, so a rerun gives the same bytes.

#include <string>
#include <vector>

#include "core/fs.h"

namespace srf {

struct SlurmJobOptions {
  std::string partition;           // --partition, "" for the cluster's default
  std::string time;                // --time limit per task (e.g. "1:00:00"), "" for the default
  std::string account;             // --account, ""
  std::string mem;                 // --mem per node (e.g. "8G"), ""
  int cpus_per_task = 1;           // --cpus-per-task; the commands run with --threads of this
  std::vector<std::string> extra;  // further sbatch options, each one argument ("--qos=low")
  std::string Check() const;       // "" when valid
};

struct SlurmJob {
  std::string name;               // short step name, part of the job and script names
  std::vector<std::string> argv;  // the command each task runs (argv[0] an absolute path)
  int tasks = 1;                  // array tasks
  bool array = false;             // an array job of `tasks` tasks (also when tasks == 1)
  std::vector<int> after;         // indices of earlier jobs of the plan this one waits for
};

struct SlurmPlan {
  std::string name;  // job name prefix, e.g. "srf-build-doll"
  fs::path folder;   // scripts and logs (absolute)
  std::vector<SlurmJob> jobs;
  SlurmJobOptions options;
};

// The sbatch script of job `index` of the plan (a bash script: #SBATCH lines, then the command
// with every argument single-quoted). Dependencies are given on the sbatch command line.
std::string SbatchScript(const SlurmPlan& plan, int index);

struct SlurmSubmission {
  std::vector<fs::path> scripts;                      // one per job
  std::vector<std::string> job_ids;                   // one per job ("" in a dry run)
  std::vector<std::vector<std::string>> sbatch_argv;  // the commands run (or that would run)
};

// Writes every script into plan.folder (atomically) and, unless dry_run, submits them in order.
// RuntimeError when sbatch is missing (package slurm-client) or refuses a job (with its output);
// the jobs submitted before are named in the message so that they can be cancelled.
SlurmSubmission SubmitSlurmPlan(const SlurmPlan& plan, bool dry_run);

// Quotes one argument for bash: 'it'\''s'.
std::string ShellQuote(const std::string& arg);

}  // namespace srf
