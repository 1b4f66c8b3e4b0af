// srf scan info SCAN: what a scan folder holds and which stages have run.

#include <string>
#include <vector>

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
  // Pipeline order, each column as wide as its widest entry, so rows line up.
  struct Row {
    std::string stage, status, started, seconds, inputs, outputs;
  };
  std::vector<Row> rows;
  Row wide;
  const auto widen = [](std::string* w, const std::string& v) {
    if (v.size() > w->size()) w->resize(v.size(), ' ');
  };
  for (const nlohmann::json* s : scan.StagesInPipelineOrder()) {
    Row r{s->value("stage", "?"),
          s->value("status", "?"),
          s->value("started_utc", "?"),
          fmt::format("{:.1f}", s->value("seconds", 0.0)),
          std::to_string(s->contains("inputs") ? (*s)["inputs"].size() : 0),
          std::to_string(OutputFiles(*s))};
    widen(&wide.stage, r.stage);
    widen(&wide.status, r.status);
    widen(&wide.started, r.started);
    widen(&wide.seconds, r.seconds);
    widen(&wide.inputs, r.inputs);
    widen(&wide.outputs, r.outputs);
    rows.push_back(std::move(r));
  }
  for (const Row& r : rows)
    fmt::print("  {:<{}} {:<{}} {:<{}}  {:>{}} s  {:>{}} inputs, {:>{}} outputs\n", r.stage,
               wide.stage.size(), r.status, wide.status.size(), r.started, wide.started.size(),
               r.seconds, wide.seconds.size(), r.inputs, wide.inputs.size(), r.outputs,
               wide.outputs.size());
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
