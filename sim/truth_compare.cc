#include "sim/truth_compare.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <unordered_map>
#include <vector>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "core/error.h"
#include "core/parallel.h"

namespace srf::sim {
namespace {

// Points binned in a uniform grid of cell g; Nearest searches the 27 cells around a query, so
// it finds every point within g.
class PointGrid {
 public:
  PointGrid(const std::vector<Eigen::Vector3d>& points, double g) : points_(points), g_(g) {
    for (size_t i = 0; i < points.size(); ++i) cells_[Key(points[i])].push_back(int64_t(i));
  }
  // Index of the nearest point within g (-1 when none) and its squared distance.
  int64_t Nearest(const Eigen::Vector3d& p, double* d2) const {
    const Key3 c = Cell(p);
    int64_t best = -1;
    double bd = g_ * g_;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = cells_.find(Pack({c[0] + dx, c[1] + dy, c[2] + dz}));
          if (it == cells_.end()) continue;
          for (int64_t q : it->second) {
            const double d = (points_[q] - p).squaredNorm();
            if (d < bd) bd = d, best = q;
          }
        }
    *d2 = bd;
    return best;
  }

 private:
  using Key3 = std::array<int64_t, 3>;
  Key3 Cell(const Eigen::Vector3d& p) const {
    return {int64_t(std::floor(p.x() / g_)), int64_t(std::floor(p.y() / g_)),
            int64_t(std::floor(p.z() / g_))};
  }
  static uint64_t Pack(const Key3& k) {
    // 21 bits per axis: cells of a millimetre cover +-1 km.
    auto u = [](int64_t v) { return uint64_t(v + (int64_t(1) << 20)) & ((uint64_t(1) << 21) - 1); };
    return u(k[0]) | (u(k[1]) << 21) | (u(k[2]) << 42);
  }
  uint64_t Key(const Eigen::Vector3d& p) const { return Pack(Cell(p)); }

  const std::vector<Eigen::Vector3d>& points_;
  double g_;
  std::unordered_map<uint64_t, std::vector<int64_t>> cells_;
};

}  // namespace

HullTruthComparison CompareHullWithTruth(SimWorld& world, const CalibratedRig& rig,
                                         const std::vector<cv::Mat>& masks,
                                         const SurfelSet& surfels, const Rigid3d& est_from_true,
                                         int stride) {
  CHECK(stride >= 1);
  if (int(masks.size()) != rig.NumViews())
    throw InputError("<hull masks>", "views", fmt::format("{} masks", rig.NumViews()));
  if (surfels.size() == 0) throw InputError("<surfels>", "vertex", "at least one surfel");
  HullTruthComparison out;

  const Rig& truth = world.true_rig();
  std::vector<Eigen::Vector3d> truth_points;
  for (int s = 0; s < truth.turntable.steps; ++s)
    for (int c = 0; c < int(truth.cameras.size()); ++c) {
      const auto geo = world.View(c, truth.turntable.AngleDeg(s));
      for (size_t i = 0; i < geo->NumSamples(); i += size_t(stride))
        if (geo->material[i] >= 0)
          truth_points.push_back(est_from_true *
                                 Eigen::Vector3d(geo->px[i], geo->py[i], geo->pz[i]));
    }
  out.points = int64_t(truth_points.size());

  // Distance outside each silhouette, in pixels (0 inside).
  std::vector<cv::Mat> outside_px(masks.size());
  for (size_t v = 0; v < masks.size(); ++v) {
    const CameraIntrinsics& K = rig.Intrinsics(int(v));
    if (masks[v].type() != CV_8UC1 || masks[v].cols != K.width || masks[v].rows != K.height)
      throw InputError("<hull masks>", fmt::format("view {}", v),
                       fmt::format("an 8-bit mask of {}x{}", K.width, K.height));
    cv::Mat background = masks[v] == 0;
    cv::distanceTransform(background, outside_px[v], cv::DIST_L2, cv::DIST_MASK_PRECISE);
  }
  // A sample near the rim of its pixel rounds to the next pixel, diagonally at most sqrt 2 away.
  constexpr double kTolerancePx = 1.5;
  std::vector<double> distance(truth_points.size(), 0.0);
  ParallelFor(int64_t(truth_points.size()), [&](int64_t i) {
    double worst = 0;
    for (int v = 0; v < rig.NumViews(); ++v) {
      const CameraIntrinsics& K = rig.Intrinsics(v);
      const Eigen::Vector3d pc = rig.cam_from_acq[v] * truth_points[i];
      Eigen::Vector2d uv;
      const int x = K.Project(pc, &uv) ? int(std::lround(uv.x())) : -1;
      const int y = int(std::lround(uv.y()));
      double px = 0;
      if (x < 0 || y < 0 || x >= K.width || y >= K.height)
        px = 1e9;  // outside the image: outside the hull, by an unknown amount
      else
        px = outside_px[v].at<float>(y, x);
      if (px > kTolerancePx) worst = std::max(worst, px >= 1e9 ? 1.0 : px * pc.z() / K.fx());
    }
    distance[i] = worst;
  });
  std::vector<double> outside;
  for (double d : distance)
    if (d > 0) outside.push_back(d);
  out.outside = int64_t(outside.size());
  if (!outside.empty()) {
    std::sort(outside.begin(), outside.end());
    out.outside_p99_m = outside[std::min(outside.size() - 1, size_t(0.99 * outside.size()))];
    out.outside_max_m = outside.back();
  }

  out.surfels = surfels.size();
  std::vector<double> radii(surfels.radius.data(), surfels.radius.data() + surfels.size());
  std::nth_element(radii.begin(), radii.begin() + radii.size() / 2, radii.end());
  out.reach_m = 4 * radii[radii.size() / 2];
  const PointGrid truth_grid(truth_points, out.reach_m);
  double sum = 0;
  int64_t near = 0;
  for (int64_t i = 0; i < surfels.size(); ++i) {
    double d2 = 0;
    if (truth_grid.Nearest(surfels.p0.col(i), &d2) >= 0)
      sum += std::sqrt(d2), ++near;
    else
      ++out.surfels_far;
  }
  out.surfel_mean_m = near ? sum / double(near) : 0;
  return out;
}

}  // namespace srf::sim
