#include "core/slurm.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "core/check.h"
#include "core/error.h"
#include "core/process.h"

namespace srf {

std::string SlurmJobOptions::Check() const {
  if (cpus_per_task < 1) return fmt::format("cpus_per_task >= 1, got {}", cpus_per_task);
  for (const std::string& e : extra)
    if (e.rfind("--", 0) != 0 || e.find('\n') != std::string::npos)
      return fmt::format(R"(each extra sbatch option as one "--name=value" argument, got "{}")", e);
  for (const std::string* s : {&partition, &time, &account, &mem})
    if (s->find_first_of("\n ") != std::string::npos)
      return fmt::format("no spaces or newlines in \"{}\"", *s);
  return "";
}

std::string ShellQuote(const std::string& arg) {
  std::string out = "'";
  for (char c : arg) {
    if (c == '\'')
      out += "'\\''";
    else
      out += c;
  }
  return out + "'";
}

std::string SbatchScript(const SlurmPlan& plan, int index) {
  CHECK(index >= 0 && index < int(plan.jobs.size()));
  const SlurmJob& job = plan.jobs[size_t(index)];
  CHECK(!job.argv.empty() && job.tasks >= 1);
  const SlurmJobOptions& o = plan.options;
  const std::string name = fmt::format("{}-{}", plan.name, job.name);
  // %A_%a: array job id and task index; %j: job id.
  const std::string log =
      (plan.folder / (job.array ? name + "-%A_%a.log" : name + "-%j.log")).string();
  std::string s = "#!/bin/bash\n";
  s += fmt::format("# Written by srf slurm; submitted with sbatch (docs/CLUSTER.md).\n");
  s += fmt::format("#SBATCH --job-name={}\n", name);
  s += fmt::format("#SBATCH --output={}\n", log);
  if (job.array) s += fmt::format("#SBATCH --array=0-{}\n", job.tasks - 1);
  s += "#SBATCH --ntasks=1\n";
  s += fmt::format("#SBATCH --cpus-per-task={}\n", o.cpus_per_task);
  s += "#SBATCH --requeue\n";
  if (!o.partition.empty()) s += fmt::format("#SBATCH --partition={}\n", o.partition);
  if (!o.time.empty()) s += fmt::format("#SBATCH --time={}\n", o.time);
  if (!o.account.empty()) s += fmt::format("#SBATCH --account={}\n", o.account);
  if (!o.mem.empty()) s += fmt::format("#SBATCH --mem={}\n", o.mem);
  for (const std::string& e : o.extra) s += fmt::format("#SBATCH {}\n", e);
  s += "set -euo pipefail\n";
  s += "echo \"srf slurm: job ${SLURM_JOB_ID} task ${SLURM_ARRAY_TASK_ID:-none} of "
       "${SLURM_ARRAY_TASK_COUNT:-1} on $(hostname), restart ${SLURM_RESTART_COUNT:-0}\"\n";
  std::string command = "exec";
  for (const std::string& a : job.argv) command += " " + ShellQuote(a);
  return s + command + "\n";
}

SlurmSubmission SubmitSlurmPlan(const SlurmPlan& plan, bool dry_run) {
  if (std::string m = plan.options.Check(); !m.empty()) throw InputError("<flags>", "", m);
  CHECK(plan.folder.is_absolute());
  fs::create_directories(plan.folder);
  SlurmSubmission out;
  for (size_t i = 0; i < plan.jobs.size(); ++i) {
    const fs::path script = plan.folder / fmt::format("{}-{}.sbatch", plan.name, plan.jobs[i].name);
    WriteFileAtomic(script, SbatchScript(plan, int(i)));
    fs::permissions(script, fs::perms::owner_exec | fs::perms::group_exec, fs::perm_options::add);
    out.scripts.push_back(script);
    std::vector<std::string> argv = {"sbatch", "--parsable"};
    std::vector<std::string> deps;
    for (int d : plan.jobs[i].after) {
      CHECK(d >= 0 && size_t(d) < i);
      deps.push_back(dry_run ? fmt::format("<{}>", plan.jobs[size_t(d)].name)
                             : out.job_ids[size_t(d)]);
    }
    if (!deps.empty()) {
      argv.push_back(fmt::format("--dependency=afterok:{}", fmt::join(deps, ":")));
      // A job whose dependency failed is cancelled rather than left pending for ever.
      argv.emplace_back("--kill-on-invalid-dep=yes");
    }
    argv.push_back(script.string());
    out.sbatch_argv.push_back(argv);
    if (dry_run) {
      out.job_ids.emplace_back();
      continue;
    }
    const ProcessResult r = RunProcess(argv, "slurm-client");
    // --parsable prints "<id>" or "<id>;<cluster>".
    std::string id = r.output.substr(0, r.output.find_first_of(";\n"));
    const bool numeric = !id.empty() && id.find_first_not_of("0123456789") == std::string::npos;
    if (r.exit_code != 0 || !numeric)
      throw RuntimeError(
          fmt::format("sbatch {} failed (exit {}): {}{}", script.string(), r.exit_code, r.output,
                      out.job_ids.empty() ? ""
                                          : fmt::format("; already submitted: {} (scancel them)",
                                                        fmt::join(out.job_ids, " "))));
    out.job_ids.push_back(id);
  }
  return out;
}

}  // namespace srf
