#pragma once
// `srf build SCAN`: the build stage's steps on a calibrated scan, each a stage
// record in scan.json that is skipped when its options and inputs are unchanged and its outputs
// intact (scan/scan_folder.h), unless forced:
//
//   build-silhouettes  calib/rig.json hdr/ background/  ->  hull/masks/, hull/masks.png
//   build-hull         calib/rig.json hull/masks/       ->  hull/hull.ply
//   build-surfels      calib/rig.json hull/hull.ply hdr/ -> hull/surfels.ply, hull/visibility/
//   build-reflectance  calib/rig.json hull/masks/ hdr/  ->  srf/reflectance.srfr
//
// A scan without calib/rig.json is an InputError saying to run `srf calibrate`.
//
// Sharded compression (build/shard.h, docs/CLUSTER.md): RunBuildShard compresses shard I/N's
// views into part files; build-reflectance then merges every current part (compressing the rest
// itself, or with `require_parts` refusing) into the file a single process would have written.

#include <string>
#include <vector>

#include "build/hull.h"
#include "build/pca.h"
#include "build/silhouette.h"
#include "build/surfels.h"
#include "core/enum_names.h"
#include "core/force.h"
#include "core/fs.h"
#include "core/shard.h"

namespace srf::build {

struct BuildOptions {
  SilhouetteOptions silhouette;
  HullOptions hull;
  SurfelOptions surfel;
  PcaOptions pca;
  template <typename V>
  void Visit(V&& v) {
    silhouette.Visit(v);
    hull.Visit(v);
    surfel.Visit(v);
    pca.Visit(v);
  }
  std::string Check() const;
};

struct BuildReport {
  std::vector<std::string> ran, skipped;  // step names
  // Filled by the steps that ran.
  std::vector<HullLevelStats> hull_levels;
  double hull_seconds = 0, hull_cell = 0, hull_volume = 0;
  int64_t hull_vertices = 0, hull_faces = 0;
  int64_t surfels = 0, coloured = 0;
  SurfelStats surfel_stats;
  bool compressed = false;
  int views_from_parts = 0;  // build-reflectance: views merged from shard parts
  PcaReport pca;
  std::string Summary() const;
};

// The steps in their order; each is the stage record "build-<name>".
enum class BuildStep { kSilhouettes, kHull, kSurfels, kReflectance };
inline constexpr EnumName<BuildStep> kBuildStepNames[] = {{BuildStep::kSilhouettes, "silhouettes"},
                                                          {BuildStep::kHull, "hull"},
                                                          {BuildStep::kSurfels, "surfels"},
                                                          {BuildStep::kReflectance, "reflectance"}};
constexpr std::span<const EnumName<BuildStep>> NamesOf(BuildStep) { return kBuildStepNames; }
// "build-silhouettes", ...: the step's stage record in scan.json.
std::string StepRecordName(BuildStep step);

// Which steps a run takes (all by default) and how build-reflectance treats shard parts.
struct BuildSteps {
  bool silhouettes = true, hull = true, surfels = true, reflectance = true;
  // build-reflectance takes every view from a current part and fails (RuntimeError naming the
  // missing shards) when one has none, instead of compressing it here.
  bool require_parts = false;
  // A comma-separated list of step names (any subset); false for an unknown name.
  bool Parse(const std::string& list);
  bool Wants(BuildStep step) const;
};

BuildReport RunBuild(const fs::path& scan_root, const BuildOptions& options,
                     Force force = Force::kIfStale, const BuildSteps& steps = {});

struct BuildShardReport {
  Shard shard;
  std::vector<int> views;  // this shard's views
  int reused = 0;          // views whose current part was kept (not compressed again)
  PcaReport pca;           // the views compressed now
  std::string Summary() const;
};

// Shard `shard` of the compression: every view v with v % N == I into srf/parts/ (build/shard.h),
// then the shard's marker. Needs build-silhouettes to have run (InputError saying how
// otherwise); takes no scan lock and leaves scan.json alone. A view whose part is current is
// kept unless `force` is kAlways.
BuildShardReport RunBuildShard(const fs::path& scan_root, const BuildOptions& options,
                               const Shard& shard, Force force = Force::kIfStale);

}  // namespace srf::build
