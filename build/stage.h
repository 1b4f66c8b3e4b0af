#pragma once
// `srf build SCAN`: the build stage's steps on a calibrated scan (DESIGN.md 5.5), each a stage
// record in scan.json that is skipped when its options and inputs are unchanged and its outputs
// intact (core/scan.h), unless forced:
//
//   build-silhouettes  calib/rig.json hdr/ background/  ->  hull/masks/, hull/masks.png
//   build-hull         calib/rig.json hull/masks/       ->  hull/hull.ply
//   build-surfels      calib/rig.json hull/hull.ply hdr/ -> hull/surfels.ply, hull/visibility/
//   build-reflectance  calib/rig.json hull/masks/ hdr/  ->  srf/reflectance.srfr
//
// A scan without calib/rig.json is an InputError saying to run `srf calibrate`.

#include <string>
#include <vector>

#include "build/hull.h"
#include "build/pca.h"
#include "build/silhouette.h"
#include "build/surfels.h"
#include "core/fs.h"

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
  PcaReport pca;
  std::string Summary() const;
};

BuildReport RunBuild(const fs::path& scan_root, const BuildOptions& options, bool force);

// Relative paths of a view's files (docs/FORMATS.md): hdr image of lamp direction d, background
// plate, silhouette, visibility map.
std::string HdrPath(const std::string& cam, int step, int direction, int lamps_per_position);
std::string BackgroundPath(const std::string& cam, int step);
std::string MaskPath(const std::string& cam, int step);
std::string VisibilityPath(const std::string& cam, int step);

}  // namespace srf::build
