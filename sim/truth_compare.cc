#include "sim/truth_compare.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <fmt/format.h>
#include <nanoflann.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/point_cloud.h"
#include "core/rig.h"
#include "scan/layout.h"
#include "scan/surfels_ply.h"

namespace srf::sim {
namespace {

// A k-d tree over the points; Nearest finds the nearest point closer than `reach`.
class PointTree {
 public:
  PointTree(const std::vector<Eigen::Vector3d>& points, double reach)
      : cloud_{&points}, reach2_(reach * reach), index_(3, cloud_, Params(16)) {
    index_.buildIndex();
  }
  // Index of the nearest point closer than reach (-1 when none) and its squared distance
  // (reach² when none).
  int64_t Nearest(const Eigen::Vector3d& p, double* d2) const {
    uint32_t best = 0;
    double bd = 0;
    nanoflann::KNNResultSet<double, uint32_t> result(1);
    result.init(&best, &bd);
    if (cloud_.points->empty() ||
        !index_.findNeighbors(result, p.data(), nanoflann::SearchParams()) || !(bd < reach2_)) {
      *d2 = reach2_;
      return -1;
    }
    *d2 = bd;
    return int64_t(best);
  }

 private:
  using Params = nanoflann::KDTreeSingleIndexAdaptorParams;
  using Index =
      nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PointCloud3d>,
                                          PointCloud3d, 3, uint32_t>;
  PointCloud3d cloud_;
  double reach2_;
  Index index_;
};

}  // namespace

HullTruthComparison CompareHullWithTruth(SimWorld& world, const CalibratedRig& rig,
                                         const std::vector<cv::Mat>& masks,
                                         const SurfelSet& surfels, const Rigid3d& est_from_true,
                                         int stride) {
  if (int(masks.size()) != rig.NumViews())
    throw InputError("<hull masks>", "views", fmt::format("{} masks", rig.NumViews()));
  return CompareHullWithTruth(
      world, rig, [&](int v) { return masks[size_t(v)]; }, surfels, est_from_true, stride);
}

HullTruthComparison CompareHullWithTruth(SimWorld& world, const CalibratedRig& rig,
                                         const MaskOfView& mask_of_view, const SurfelSet& surfels,
                                         const Rigid3d& est_from_true, int stride,
                                         int64_t batch_points) {
  CHECK(stride >= 1 && batch_points >= 1);
  if (surfels.size() == 0) throw InputError("<surfels>", "vertex", "at least one surfel");
  HullTruthComparison out;

  // The surfels' reach: four median radii.
  out.surfels = surfels.size();
  std::vector<double> radii(surfels.radius.data(), surfels.radius.data() + surfels.size());
  std::nth_element(radii.begin(), radii.begin() + radii.size() / 2, radii.end());
  out.reach_m = 4 * radii[radii.size() / 2];

  // The true surface points of every view, in batches of about batch_points (views whole): a
  // batch is tested against every view's mask and searched for each surfel's nearest point,
  // then dropped, so at 432 views (6.9 M points) memory holds a batch, not every point. The
  // figures are those of one batch of all the points: a point's distance is its own, the
  // outside distances are sorted together, and a surfel's nearest point is the nearest of each
  // batch's nearest.
  const Rig& truth = world.true_rig();
  const double reach2 = out.reach_m * out.reach_m;
  std::vector<double> nearest2(size_t(surfels.size()), reach2);  // reach2: none within reach
  std::vector<double> outside;
  std::vector<Eigen::Vector3d> batch;
  // Each point's distance outside the silhouettes: the largest over the views, each view's
  // distance field (pixels outside its mask, 0 inside) made and used in turn.
  // A sample near the rim of its pixel rounds to the next pixel, diagonally at most sqrt 2 away.
  constexpr double kTolerancePx = 1.5;
  auto test_batch = [&] {
    std::vector<double> distance(batch.size(), 0.0);
    for (int v = 0; v < rig.NumViews(); ++v) {
      const CameraIntrinsics& K = rig.Intrinsics(v);
      const cv::Mat mask = mask_of_view(v);
      if (mask.type() != CV_8UC1 || mask.cols != K.width || mask.rows != K.height)
        throw InputError("<hull masks>", fmt::format("view {}", v),
                         fmt::format("an 8-bit mask of {}x{}", K.width, K.height));
      cv::Mat outside_px;
      cv::distanceTransform(mask == 0, outside_px, cv::DIST_L2, cv::DIST_MASK_PRECISE);
      const Rigid3d& cam_from_acq = rig.cam_from_acq[v];
      ParallelFor(int64_t(batch.size()), [&](int64_t i) {
        const Eigen::Vector3d pc = cam_from_acq * batch[i];
        Eigen::Vector2d uv;
        const int x = K.Project(pc, &uv) ? int(std::lround(uv.x())) : -1;
        const int y = int(std::lround(uv.y()));
        double px = 0;
        if (x < 0 || y < 0 || x >= K.width || y >= K.height)
          px = 1e9;  // outside the image: outside the hull, by an unknown amount
        else
          px = outside_px.at<float>(y, x);
        if (px > kTolerancePx)
          distance[i] = std::max(distance[i], px >= 1e9 ? 1.0 : px * pc.z() / K.fx());
      });
    }
    for (double d : distance)
      if (d > 0) outside.push_back(d);
    const PointTree tree(batch, out.reach_m);
    for (int64_t i = 0; i < surfels.size(); ++i) {
      double d2 = 0;
      if (tree.Nearest(surfels.p0.col(i), &d2) >= 0)
        nearest2[size_t(i)] = std::min(nearest2[size_t(i)], d2);
    }
    out.points += int64_t(batch.size());
    batch.clear();
  };
  for (int s = 0; s < truth.turntable.steps; ++s)
    for (int c = 0; c < int(truth.cameras.size()); ++c) {
      const auto geo = world.View(c, truth.turntable.AngleDeg(s));
      for (size_t i = 0; i < geo->NumSamples(); i += size_t(stride))
        if (geo->material[i] >= 0)
          batch.push_back(est_from_true * Eigen::Vector3d(geo->px[i], geo->py[i], geo->pz[i]));
      // Reserved once the first view is in: a batch's views are alike (the object turns).
      if (s == 0 && c == 0) batch.reserve(size_t(batch_points) + 2 * batch.size() + 1024);
      if (batch.size() >= size_t(batch_points)) test_batch();
    }
  if (!batch.empty() || out.points == 0) test_batch();
  out.outside = int64_t(outside.size());
  if (!outside.empty()) {
    std::sort(outside.begin(), outside.end());
    out.outside_p99_m = outside[std::min(outside.size() - 1, size_t(0.99 * outside.size()))];
    out.outside_max_m = outside.back();
  }
  double sum = 0;
  int64_t near = 0;
  for (double d2 : nearest2)
    if (d2 < reach2)
      sum += std::sqrt(d2), ++near;
    else
      ++out.surfels_far;
  out.surfel_mean_m = near ? sum / double(near) : 0;
  return out;
}

HullTruthComparison CompareScanHull(const fs::path& scan, SimWorld& world, const CalibratedRig& rig,
                                    const Rigid3d& est_from_true, int stride) {
  // Each mask is read when its view is compared; a missing one is found before any tracing.
  const auto mask_path = [&](int v) {
    return scan / layout::Mask(rig.cameras[rig.CameraOfView(v)].id, rig.StepOfView(v));
  };
  for (int v = 0; v < rig.NumViews(); ++v)
    if (!fs::is_regular_file(mask_path(v)))
      throw InputError(mask_path(v).string(), "", "a silhouette PNG (run `srf build`)");
  const SurfelSet surfels = ReadSurfelsPly(scan / layout::kSurfels);
  return CompareHullWithTruth(
      world, rig,
      [&](int v) {
        cv::Mat m = cv::imread(mask_path(v).string(), cv::IMREAD_GRAYSCALE);
        if (m.empty())
          throw InputError(mask_path(v).string(), "", "a silhouette PNG (run `srf build`)");
        return m;
      },
      surfels, est_from_true, stride);
}

Rig LoadSimulatedScanRig(const fs::path& scan, const std::string& what) {
  const fs::path rig_file = scan / layout::kRig;
  if (!fs::exists(rig_file))
    throw InputError(rig_file.string(), "", "the scan's rig file (is this a scan folder?)");
  Rig rig = LoadRig(rig_file);
  if (!rig.sim.IsDefined())
    throw InputError(rig_file.string(), "sim",
                     fmt::format("a simulated rig: only it has a truth to {}", what));
  return rig;
}

ScanTruth CompareScanWithTruth(const fs::path& scan, int stride) {
  const Rig rig = LoadSimulatedScanRig(scan, "compare");
  const fs::path calib = scan / layout::kCalibratedRig;
  if (!fs::exists(calib))
    throw InputError(calib.string(), "", "a calibrated rig: run `srf calibrate SCAN` first");
  auto world = SimWorld::FromRig(rig);
  const CalibratedRig est = LoadCalibratedRig(calib);
  ScanTruth t;
  t.calibration = CompareWithTruth(*world, est);
  if (fs::exists(scan / layout::kSurfels))
    t.hull = CompareScanHull(scan, *world, est, t.calibration.est_from_true, stride);
  return t;
}

nlohmann::json ScanTruthToJson(const ScanTruth& truth) {
  const TruthComparison& e = truth.calibration;
  nlohmann::json j;
  j["calibration"] = {{"camera_rotation_error_deg", e.rotation_deg},
                      {"camera_centre_error_m", e.centre_m},
                      {"focal_error_rel", e.focal_rel},
                      {"lamp_direction_error_deg", e.lamp_deg}};
  if (truth.hull) {
    const HullTruthComparison& h = *truth.hull;
    j["hull"] = {{"true_points", h.points},
                 {"outside", h.outside},
                 {"outside_fraction", h.Fraction()},
                 {"outside_p99_m", h.outside_p99_m},
                 {"outside_max_m", h.outside_max_m},
                 {"surfels", h.surfels},
                 {"surfel_mean_distance_m", h.surfel_mean_m},
                 {"surfels_far", h.surfels_far},
                 {"reach_m", h.reach_m}};
  }
  return j;
}

}  // namespace srf::sim
