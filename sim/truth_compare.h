#pragma once
// A scan's results against the simulator's truth (`srf sim compare SCAN`): the calibrated rig
// (CompareWithTruth, target_captures.h) and the hull's surfels.
//
// Hull. The true surface points are every `stride`-th primary hit of every view of the true rig
// (the points some camera sees), mapped into the scan's acq frame by the calibration's gauge yaw
// (est_from_true; no other correction, so an error of the table top or of a camera shows). A
// visual hull is the set of points that project inside every silhouette, so a true point lies
// outside the hull when, with the scan's calibration, it projects outside some view's mask (or
// outside its image): by how much is the largest over views of its distance outside that mask,
// in pixels (exact Euclidean distance transform) times depth over focal length, in metres.
// Points within 1.5 pixels of a mask count as inside (the mask's and the sample's quantisation).
// Also the mean distance from each surfel to the nearest true point within four median surfel
// radii, and the surfels with none that near (concavities a visual hull cannot carve).

#include <cstdint>
#include <functional>

#include <optional>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "core/calibrated_rig.h"
#include "core/fs.h"
#include "core/geometry.h"
#include "core/surfels.h"
#include "sim/sim_world.h"
#include "sim/target_captures.h"

namespace srf::sim {

struct HullTruthComparison {
  int64_t points = 0;        // true surface points tested
  int64_t outside = 0;       // of them, over 1.5 pixels outside some view's silhouette
  double outside_p99_m = 0;  // 99th percentile of the outside distances (0 when none)
  double outside_max_m = 0;  // the largest
  int64_t surfels = 0;       // surfels compared
  double reach_m = 0;        // four median surfel radii
  double surfel_mean_m = 0;  // mean surfel distance to the nearest true point (those in reach)
  int64_t surfels_far = 0;   // surfels with no true point within reach
  double Fraction() const { return points ? double(outside) / double(points) : 0; }
};

// mask(v): view v's silhouette (CV_8UC1, non-zero inside) in `rig`'s view order, asked for in
// view order once per batch of about `batch_points` true points (whole views; one batch up to
// about 120 views of sim-paper.yaml, four at 432), so that one mask and its distance field, and
// one batch of points, are held at a time. The figures do not depend on the batch size.
using MaskOfView = std::function<cv::Mat(int view)>;
constexpr int64_t kTruthBatchPoints = int64_t(1) << 21;
HullTruthComparison CompareHullWithTruth(SimWorld& world, const CalibratedRig& rig,
                                         const MaskOfView& mask, const SurfelSet& surfels,
                                         const Rigid3d& est_from_true, int stride = 4,
                                         int64_t batch_points = kTruthBatchPoints);
// The same with every mask given: masks[v] is view v's.
HullTruthComparison CompareHullWithTruth(SimWorld& world, const CalibratedRig& rig,
                                         const std::vector<cv::Mat>& masks,
                                         const SurfelSet& surfels, const Rigid3d& est_from_true,
                                         int stride = 4);

// The same for the scan folder `scan`: its hull/masks and hull/surfels.ply (scan/layout.h), with
// the scan's calibration `rig`; InputError naming a missing or unreadable file.
HullTruthComparison CompareScanHull(const fs::path& scan, SimWorld& world, const CalibratedRig& rig,
                                    const Rigid3d& est_from_true, int stride = 4);

// A scan of a simulated rig against its truth, as report/truth.json holds it: the calibration,
// and the hull once the build stage has written hull/surfels.ply.
struct ScanTruth {
  TruthComparison calibration;
  std::optional<HullTruthComparison> hull;
};

// The rig file of a scan taken on a simulated rig (SCAN/rig.yaml); InputError when it is missing
// or not simulated, naming what needs the truth (`what`: "compare", "score").
Rig LoadSimulatedScanRig(const fs::path& scan, const std::string& what);

// Loads the scan's rig and calibration; InputError when the rig file is missing or not simulated,
// or the scan is not calibrated.
ScanTruth CompareScanWithTruth(const fs::path& scan, int stride = 4);

// report/truth.json's content (docs/FORMATS.md): "calibration" and, with a hull, "hull".
nlohmann::json ScanTruthToJson(const ScanTruth& truth);

}  // namespace srf::sim
