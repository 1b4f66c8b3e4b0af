// srf scan info SCAN: what a scan folder holds and which stages have run.

#include <fmt/format.h>

#include "cli/command.h"
#include "scan/scan_folder.h"

namespace srf::cli {
namespace {

int ScanInfo(const std::string& root) {
  const ScanFolder scan = ScanFolder::Open(root);
  const auto& m = scan.manifest();
  fmt::print("scan {} (format {}, created {} by srfkit {})\n", root, m["format_version"].get<int>(),
             m.value("created_utc", "?"), m.value("tool_version", "?"));
  if (m["stages"].empty()) fmt::print("  no stage has run yet\n");
  for (const auto& s : m["stages"]) {
    fmt::print("  {:<10} {:<7} {}  {:8.1f} s  {} inputs, {} outputs\n", s.value("stage", "?"),
               s.value("status", "?"), s.value("started_utc", "?"), s.value("seconds", 0.0),
               s.contains("inputs") ? s["inputs"].size() : 0,
               s.contains("outputs") ? s["outputs"].size() : 0);
  }
  return 0;
}

}  // namespace

std::vector<Registered> RegisterScan(CLI::App* parent) {
  CLI::App* scan = parent->add_subcommand("scan", "Inspect scan folders");
  scan->require_subcommand(1);
  CLI::App* info =
      scan->add_subcommand("info", "Print a scan's manifest: stages run, status, times");
  auto root = std::make_shared<std::string>();
  info->add_option("SCAN", *root, "scan folder")->required();
  return {{scan, nullptr}, {info, [root] { return ScanInfo(*root); }}};
}

}  // namespace srf::cli
