// srf bench --suite NAME|all --out DIR: run time against error, with targets, in one results file.

#include <fmt/format.h>

#include "bench/harness.h"
#include "cli/command.h"
#include "core/fs.h"
#include "core/options.h"

namespace srf::cli {
namespace {

struct BenchArgs {
  std::string suite = "all", out;
  bench::BenchOptions defaults;
  OptionFlags flags;
};

int RunBenchCommand(const BenchArgs& a) {
  bench::BenchOptions o = a.defaults;
  ApplyOptionFlags(a.flags, &o);
  CheckOptions(o, "<command line>");
  RequireParentFolder(a.out, "--out");
  const auto r = bench::RunBench(a.suite, a.out, o);
  int met = 0, missed = 0;
  for (const auto& [name, suite] : r["suites"].items()) {
    fmt::print("{} ({:.1f} s)\n", name, suite["seconds"].get<double>());
    for (const auto& f : suite["figures"])
      fmt::print("  {:<58} {:>12.6g} {}\n", f["name"].get<std::string>(), f["value"].get<double>(),
                 f["unit"].get<std::string>());
    for (const auto& t : suite["targets"]) {
      const bool ok = t["met"].get<bool>();
      (ok ? met : missed)++;
      fmt::print("  target {:<51} {:>12.6g} {} {:.6g}  {}\n", t["name"].get<std::string>(),
                 t["value"].get<double>(), t["op"].get<std::string>(), t["target"].get<double>(),
                 ok ? "met" : "MISSED");
    }
  }
  fmt::print("{} targets met, {} missed; wrote {}/results.json and summary.md\n", met, missed,
             a.out);
  return 0;
}

}  // namespace

std::vector<Registered> RegisterBench(CLI::App* parent) {
  CLI::App* b = parent->add_subcommand("bench", "Benchmark run time against error, with targets");
  auto args = std::make_shared<BenchArgs>();
  std::string names;
  for (const auto& [n, f] : bench::Suites()) names += (names.empty() ? "" : ", ") + n;
  b->add_option("--suite", args->suite, fmt::format("all, or one of {} (default: all)", names));
  b->add_option("--out", args->out, "folder for results.json and summary.md")->required();
  AddOptionFlags(b, args->defaults, &args->flags);
  return {{b, [args] { return RunBenchCommand(*args); }}};
}

}  // namespace srf::cli
