// The sbatch scripts and submission commands of core/slurm.h, without a cluster (dry runs).

#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/error.h"
#include "core/fs.h"
#include "core/process.h"
#include "core/slurm.h"
#include "scan/scan_folder.h"

namespace srf {
namespace {

TEST(SlurmScript, QuotesEveryArgumentForBash) {
  EXPECT_EQ(ShellQuote("plain"), "'plain'");
  EXPECT_EQ(ShellQuote("it's $HOME; rm -rf /"), "'it'\\''s $HOME; rm -rf /'");
  EXPECT_EQ(ShellQuote(""), "''");
}

SlurmPlan Plan(const fs::path& folder) {
  SlurmPlan plan;
  plan.name = "srf-build-doll";
  plan.folder = folder;
  plan.options.cpus_per_task = 4;
  plan.options.partition = "batch";
  plan.options.time = "1:00:00";
  plan.options.extra = {"--qos=low"};
  plan.jobs.push_back(
      {"prep", {"/opt/srf", "build", "/shared/doll", "--steps", "silhouettes"}, 1, false, {}});
  plan.jobs.push_back(
      {"shards", {"/opt/srf", "build", "/shared/doll", "--shard", "slurm"}, 6, true, {0}});
  plan.jobs.push_back(
      {"merge", {"/opt/srf", "build", "/shared/doll's", "--merge"}, 1, false, {0, 1}});
  return plan;
}

TEST(SlurmScript, ArrayJobsRequeueAndRunTheQuotedCommand) {
  const SlurmPlan plan = Plan("/shared/doll/slurm");
  const std::string prep = SbatchScript(plan, 0), shards = SbatchScript(plan, 1),
                    merge = SbatchScript(plan, 2);
  EXPECT_EQ(prep.find("#SBATCH --array"), std::string::npos) << prep;
  EXPECT_NE(shards.find("#SBATCH --array=0-5\n"), std::string::npos) << shards;
  EXPECT_NE(shards.find("#SBATCH --output=/shared/doll/slurm/srf-build-doll-shards-%A_%a.log\n"),
            std::string::npos)
      << shards;
  EXPECT_NE(prep.find("#SBATCH --output=/shared/doll/slurm/srf-build-doll-prep-%j.log\n"),
            std::string::npos)
      << prep;
  for (const std::string* s : {&prep, &shards, &merge}) {
    EXPECT_EQ(s->rfind("#!/bin/bash\n", 0), 0u) << *s;
    for (const char* line :
         {"#SBATCH --requeue\n", "#SBATCH --cpus-per-task=4\n", "#SBATCH --partition=batch\n",
          "#SBATCH --time=1:00:00\n", "#SBATCH --qos=low\n", "#SBATCH --job-name=srf-build-doll-"})
      EXPECT_NE(s->find(line), std::string::npos) << line << "\n" << *s;
  }
  EXPECT_NE(shards.find("\nexec '/opt/srf' 'build' '/shared/doll' '--shard' 'slurm'\n"),
            std::string::npos)
      << shards;
  EXPECT_NE(merge.find("'/shared/doll'\\''s'"), std::string::npos) << merge;
}

TEST(SlurmScript, DryRunWritesTheScriptsAndNamesTheDependencies) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_slurm_script_{}", ::getpid());
  fs::remove_all(dir);
  const SlurmPlan plan = Plan(dir / "slurm");
  const SlurmSubmission s = SubmitSlurmPlan(plan, /*dry_run=*/true);
  ASSERT_EQ(s.scripts.size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(ReadFile(s.scripts[size_t(i)]), SbatchScript(plan, i));
  EXPECT_EQ(s.scripts[1].filename(), "srf-build-doll-shards.sbatch");
  EXPECT_EQ(s.sbatch_argv[0],
            (std::vector<std::string>{"sbatch", "--parsable", s.scripts[0].string()}));
  EXPECT_EQ(s.sbatch_argv[1][2], "--dependency=afterok:<prep>");
  EXPECT_EQ(s.sbatch_argv[2][2], "--dependency=afterok:<prep>:<shards>");
  EXPECT_EQ(s.sbatch_argv[2][3], "--kill-on-invalid-dep=yes");
  EXPECT_EQ(s.sbatch_argv[2].size(), 5u);
  EXPECT_TRUE((fs::status(s.scripts[0]).permissions() & fs::perms::owner_exec) != fs::perms::none);
  fs::remove_all(dir);
}

TEST(SlurmScript, OptionsThatWouldBreakTheScriptAreRefused) {
  SlurmJobOptions o;
  EXPECT_EQ(o.Check(), "");
  o.extra = {"qos=low"};
  EXPECT_NE(o.Check(), "");
  o.extra = {"--qos=low\n#SBATCH --x"};
  EXPECT_NE(o.Check(), "");
  o.extra.clear();
  o.partition = "a b";
  EXPECT_NE(o.Check(), "");
  o.partition.clear();
  o.cpus_per_task = 0;
  EXPECT_NE(o.Check(), "");
  SlurmPlan plan = Plan("/tmp/x");
  plan.options = o;
  EXPECT_THROW(SubmitSlurmPlan(plan, true), InputError);
}

// `srf slurm build|render --dry-run`: the jobs, their order and dependencies, and the commands.
TEST(SlurmCommand, DryRunsPlanTheBuildAndRenderJobs) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_slurm_cmd_{}", ::getpid());
  fs::remove_all(dir);
  ScanFolder::Create(dir / "doll");
  const std::string srf = SRF_BINARY_DIR "/cli/srf";
  ProcessResult r = RunProcess({srf, "slurm", "build", (dir / "doll").string(), "--tasks", "3",
                                "--cpus", "2", "--dry-run", "--", "--depth", "6"},
                               "");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  for (const char* line :
       {"would submit silhouettes: sbatch --parsable ",
        "would submit shards (array of 3): sbatch --parsable "
        "--dependency=afterok:<silhouettes> --kill-on-invalid-dep=yes ",
        "would submit hull: sbatch --parsable --dependency=afterok:<silhouettes> ",
        "would submit merge: sbatch --parsable "
        "--dependency=afterok:<shards>:<hull> --kill-on-invalid-dep=yes "})
    EXPECT_NE(r.output.find(line), std::string::npos) << line << "\n" << r.output;
  const fs::path slurm = dir / "doll" / "slurm";
  const std::string shards = ReadFile(slurm / "srf-build-doll-shards.sbatch");
  EXPECT_NE(shards.find("#SBATCH --array=0-2\n"), std::string::npos) << shards;
  EXPECT_NE(shards.find(fmt::format("exec '{}' '--threads' '2' 'build' '{}' '--shard' 'slurm' "
                                    "'--depth' '6'\n",
                                    srf, (dir / "doll").string())),
            std::string::npos)
      << shards;
  EXPECT_NE(ReadFile(slurm / "srf-build-doll-merge.sbatch").find("'--merge'"), std::string::npos);
  EXPECT_NE(ReadFile(slurm / "srf-build-doll-hull.sbatch").find("'--steps' 'hull,surfels'"),
            std::string::npos);

  r = RunProcess(
      {srf, "slurm", "render", (dir / "doll").string(), "--anim", "a.yaml", "--out",
       (dir / "frames").string(), "--video", (dir / "a.mp4").string(), "--tasks", "5", "--dry-run"},
      "");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::string encode = ReadFile(slurm / "srf-render-doll-encode.sbatch");
  EXPECT_NE(encode.find("'--shard' '0/5' '--encode-only' '--video' '" + (dir / "a.mp4").string()),
            std::string::npos)
      << encode;
  EXPECT_NE(ReadFile(slurm / "srf-render-doll-frames.sbatch").find("#SBATCH --array=0-4\n"),
            std::string::npos);
  // Not a scan folder: exit code 2 and nothing written.
  r = RunProcess({srf, "slurm", "build", (dir / "none").string(), "--dry-run"}, "");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_FALSE(fs::exists(dir / "none"));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace srf
