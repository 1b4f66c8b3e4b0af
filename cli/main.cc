// srf: the srfkit program. `srf <stage> [options]`, in the manner of colmap and git.

#include <cstdio>
#include <cstdlib>
#include <exception>

#include <fmt/format.h>
#include <CLI/CLI.hpp>

#include "cli/command.h"
#include "cli/usage.h"
#include "core/error.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/version.h"

namespace {

int Run(int argc, char** argv) {
  CLI::App app{
      "srfkit: scan a real object on a turntable rig and render it relit and deformed.\n"
      "Stages chain through one scan folder; `srf <command> --help` describes each."};
  app.name("srf");
  app.set_version_flag("--version",
                       fmt::format("srf {} (git {})", srf::kVersion, srf::kGitRevision));
  int threads = 0;
  bool quiet = false;
  int verbose = 0;
  // Global flags: taken anywhere on the line, before or after the command (fallthrough passes a
  // flag a subcommand does not know to its parent), with one meaning in every command.
  app.add_option("--threads", threads, "worker threads (0: all cores)")
      ->check(srf::cli::IntegerAtLeast(0));
  app.add_flag("-q,--quiet", quiet,
               "errors only: nothing else on stdout or stderr (no summaries, tables, progress, "
               "warnings or outside programs' output)");
  app.add_flag("-v,--verbose", verbose, "the stages' detail lines too (-vv: trace)");
  app.require_subcommand(1);
  app.fallthrough();

  std::vector<srf::cli::Registered> commands;
  // In the order a user meets them: the whole chain, the rig, the stages, then the tools.
  for (auto reg : {srf::cli::RegisterRun, srf::cli::RegisterRig, srf::cli::RegisterHw,
                   srf::cli::RegisterAcquire, srf::cli::RegisterCalibrate, srf::cli::RegisterBuild,
                   srf::cli::RegisterRender, srf::cli::RegisterView, srf::cli::RegisterSlurm,
                   srf::cli::RegisterVerify, srf::cli::RegisterReport, srf::cli::RegisterBench,
                   srf::cli::RegisterSim, srf::cli::RegisterScan, srf::cli::RegisterImage}) {
    auto r = reg(&app);
    commands.insert(commands.end(), r.begin(), r.end());
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    return srf::cli::ReportUsageError(app, e);
  }
  // The docs test (tests/docs/docs_commands.py) checks that a command line parses without
  // running it: a capture or a build it shows cannot run there.
  if (const char* only = std::getenv("SRF_PARSE_ONLY"); only != nullptr && *only == '1') return 0;
  if (quiet) srf::SilenceAllButErrors();
  srf::InitLogging(quiet ? -1 : verbose);
  srf::SetThreadCount(threads);
  for (const auto& c : commands)
    if (c.app->parsed() && c.action) {
      // Run the most specific parsed subcommand: a parent with parsed children defers to them.
      bool child_parsed = false;
      for (const auto& d : commands)
        if (d.app != c.app && d.app->parsed() && d.app->get_parent() == c.app) child_parsed = true;
      if (!child_parsed) return c.action();
    }
  std::fprintf(srf::ErrorFile(), "srf: choose a command; run `srf --help`\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const srf::Error& e) {
    std::fprintf(srf::ErrorFile(), "srf: error: %s\n", e.what());
    return e.ExitCode();
  } catch (const std::exception& e) {
    std::fprintf(srf::ErrorFile(), "srf: error: %s\n", e.what());
    return 1;
  }
}
