// srf report SCAN [--bench DIR] [--frames DIR] [--out DIR]: one HTML page with the scan's
// pictures and the benchmark's tables (bench/report.h).

#include <fmt/format.h>

#include "bench/report.h"
#include "cli/command.h"
#include "core/fs.h"
#include "core/options.h"

namespace srf::cli {
namespace {

struct ReportArgs {
  std::string scan;
  bench::ReportOptions defaults;
  OptionFlags flags;
};

int RunReport(const ReportArgs& a) {
  bench::ReportOptions o = a.defaults;
  ApplyOptionFlags(a.flags, &o);
  CheckOptions(o, "<command line>");
  if (!o.out.empty()) RequireParentFolder(o.out, "--out");
  const bench::ReportSummary s = bench::WriteReport(a.scan, o);
  fmt::print("wrote {} ({} sections, {} pictures; {} not made yet)\n", s.index.string(), s.sections,
             s.pictures, s.missing);
  return 0;
}

}  // namespace

std::vector<Registered> RegisterReport(CLI::App* parent) {
  CLI::App* r = parent->add_subcommand(
      "report", "Write an HTML page with a scan's pictures and the benchmark's tables");
  auto args = std::make_shared<ReportArgs>();
  r->add_option("scan", args->scan, "the scan folder")->required();
  AddOptionFlags(r, args->defaults, &args->flags);
  return {{r, [args] { return RunReport(*args); }}};
}

}  // namespace srf::cli
