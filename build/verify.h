#pragma once
// `srf verify SCAN`: every file a stage recorded in scan.json against its recorded SHA-256, and
// the files with their own checks: the reflectance file's header, view table and every chunk's
// CRC (scan/reflectance_file.h), the surfel and hull PLY files' structure.
//
// A file recorded as a stage's output that is absent is "missing"; one whose digest differs is
// "changed since <stage> ran" with the command that reruns that stage (the stage that wrote it
// makes it again). A stage's input that differs from what the stage read, when no stage produced
// it or its producer recorded another digest, is also "changed since <stage> ran" (the stage's
// outputs are stale; rerun it). A file that fails its own check is "damaged: ...".
//
// Temporary files of a killed writer (`<name>.tmp.<pid>.<n>`, core/fs.h) are warnings, not
// problems: the real file is intact, and the next run of the stage that writes it removes them
// (ScanFolder::BeginStage). One whose pid still runs is a write in progress.
//
// While a sharded compression is in progress (srf/parts/, build/shard.h), each shard that has not
// finished is a problem on its marker's path: "shard 2/4 missing: no intact part for views ...".

#include <string>
#include <vector>

#include "core/fs.h"

namespace srf::build {

struct VerifyProblem {
  std::string path;  // relative to the scan
  std::string what;  // "missing", "damaged: ...", "changed since build-hull ran"
};

struct VerifyReport {
  int64_t files_checked = 0;
  std::vector<VerifyProblem> problems;
  std::vector<VerifyProblem> warnings;  // do not make the scan fail
  bool ok() const { return problems.empty(); }
  std::string Summary() const;
};

// InputError when SCAN/scan.json cannot be read.
VerifyReport VerifyScan(const fs::path& scan_root);

}  // namespace srf::build
