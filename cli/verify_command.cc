// srf verify SCAN: every file against the manifest's digests and the files' own checksums.

#include <fmt/format.h>

#include "build/verify.h"
#include "cli/command.h"

namespace srf::cli {

std::vector<Registered> RegisterVerify(CLI::App* parent) {
  CLI::App* app = parent->add_subcommand(
      "verify", "Check every file of a scan against scan.json's digests and its own checksums");
  auto scan = std::make_shared<std::string>();
  app->add_option("scan", *scan, "the scan folder")->required();
  return {{app, [scan] {
             const build::VerifyReport r = build::VerifyScan(*scan);
             fmt::print("{}", r.Summary());
             return r.ok() ? 0 : 1;
           }}};
}

}  // namespace srf::cli
