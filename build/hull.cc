#include "build/hull.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <unordered_map>

#include <fmt/format.h>
#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "core/error.h"
#include "core/parallel.h"
#include "scan/layout.h"

namespace srf::build {
namespace {

// Crop padding around the mask's bounding box: more than the saturation distance.
constexpr int kPad = 34;

double Seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

std::string HullOptions::Check() const {
  if (depth < 1 || depth > 12) return fmt::format("depth must be in 1..12, got {}", depth);
  if (tolerance_views < 0 || tolerance_views > 15)
    return fmt::format("tolerance_views must be in 0..15, got {}", tolerance_views);
  if (!(margin_px >= 0) || !std::isfinite(margin_px)) return "margin_px must be >= 0";
  if (!std::isfinite(floor_z)) return "floor_z must be finite";
  return "";
}

double DistortionStretch(const CameraIntrinsics& camera) {
  if (!camera.HasDistortion()) return 1.0;
  double worst = 1.0;
  const int n = 24;
  for (int a = 0; a <= n; ++a)
    for (int b = 0; b <= n; ++b) {
      const Eigen::Vector2d uv(-0.1 * camera.width + 1.2 * camera.width * a / n,
                               -0.1 * camera.height + 1.2 * camera.height * b / n);
      const Eigen::Vector3d ray = camera.Unproject(uv);
      const double eps = 1e-6;
      Eigen::Matrix2d j;
      for (int k = 0; k < 2; ++k) {
        double xp = ray.x(), yp = ray.y(), xm = ray.x(), ym = ray.y();
        (k == 0 ? xp : yp) += eps;
        (k == 0 ? xm : ym) -= eps;
        double dxp, dyp, dxm, dym;
        DistortNormalized(camera.params.data(), xp, yp, &dxp, &dyp);
        DistortNormalized(camera.params.data(), xm, ym, &dxm, &dym);
        j(0, k) = (dxp - dxm) / (2 * eps);
        j(1, k) = (dyp - dym) / (2 * eps);
      }
      const double s = Eigen::JacobiSVD<Eigen::Matrix2d>(j).singularValues()(0);
      if (std::isfinite(s)) worst = std::max(worst, s);
    }
  return worst * 1.02;
}

SilhouetteView::SilhouetteView(const CameraIntrinsics& camera, const Rigid3d& cam_from_acq,
                               const cv::Mat& mask)
    : camera_(camera),
      r_(cam_from_acq.RotationMatrix()),
      t_(cam_from_acq.translation),
      f_max_(std::max(camera.fx(), camera.fy())),
      stretch_(DistortionStretch(camera)) {
  CHECK(mask.type() == CV_8UC1 && mask.cols == camera.width && mask.rows == camera.height);
  std::vector<cv::Point> nz;
  cv::findNonZero(mask, nz);
  if (nz.empty()) return;
  const cv::Rect box = cv::boundingRect(nz);
  x0_ = box.x - kPad, y0_ = box.y - kPad, w_ = box.width + 2 * kPad, h_ = box.height + 2 * kPad;
  cv::Mat inside = cv::Mat::zeros(h_, w_, CV_8UC1);
  const cv::Rect in_image = cv::Rect(x0_, y0_, w_, h_) & cv::Rect(0, 0, mask.cols, mask.rows);
  mask(in_image).copyTo(
      inside(cv::Rect(in_image.x - x0_, in_image.y - y0_, in_image.width, in_image.height)));
  cv::Mat outside;
  cv::compare(inside, 0, outside, cv::CMP_EQ);  // 255 outside the mask
  cv::compare(inside, 0, inside, cv::CMP_NE);   // 255 inside
  cv::Mat d_out, d_in;
  cv::distanceTransform(outside, d_out, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::distanceTransform(inside, d_in, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  sd_.resize(size_t(w_) * h_);
  for (int y = 0; y < h_; ++y)
    for (int x = 0; x < w_; ++x) {
      const float sd =
          inside.at<uint8_t>(y, x) ? -(d_in.at<float>(y, x) - 0.5f) : d_out.at<float>(y, x) - 0.5f;
      sd_[size_t(y) * w_ + x] = int8_t(std::clamp(std::lround(sd * 4), -127L, 127L));
    }
}

float SilhouetteView::SignedDistance(double u, double v) const {
  if (w_ == 0) return 1e9f;  // an empty mask: everything is outside
  // Distance to the mask's bounding box: a lower bound of sd outside it.
  const double bx0 = x0_ + kPad, by0 = y0_ + kPad, bx1 = x0_ + w_ - 1 - kPad,
               by1 = y0_ + h_ - 1 - kPad;
  const double dx = std::max({bx0 - u, 0.0, u - bx1}), dy = std::max({by0 - v, 0.0, v - by1});
  const float bound = float(std::sqrt(dx * dx + dy * dy) - 0.5);
  const double fx = u - x0_, fy = v - y0_;
  if (!(fx >= 0 && fy >= 0 && fx <= w_ - 1 && fy <= h_ - 1)) return std::max(bound, kSaturation);
  const int ix = std::min(int(fx), w_ - 2), iy = std::min(int(fy), h_ - 2);
  const float ax = float(fx - ix), ay = float(fy - iy);
  const int8_t* p = &sd_[size_t(iy) * w_ + ix];
  const float top = p[0] + ax * (p[1] - p[0]);
  const float bottom = p[w_] + ax * (p[w_ + 1] - p[w_]);
  const float sd = 0.25f * (top + ay * (bottom - top));
  return sd >= kSaturation - 0.25f ? std::max(bound, sd) : sd;
}

bool SilhouetteView::Project(const Eigen::Vector3d& p_in_acq, Eigen::Vector2d* uv,
                             double* z) const {
  const Eigen::Vector3d p = r_ * p_in_acq + t_;
  *z = p.z();
  if (p.z() <= 1e-9) return false;
  double in[3] = {p.x(), p.y(), p.z()}, out[2];
  ProjectPoint(camera_.params.data(), in, out);
  *uv = {out[0], out[1]};
  return true;
}

int SilhouetteView::ClassifyBall(const Eigen::Vector3d& c_in_acq, double radius,
                                 double margin_px) const {
  const Eigen::Vector3d p = r_ * c_in_acq + t_;
  const double zmin = p.z() - radius;
  if (zmin <= 1e-6) return 0;
  const double x = p.x() / p.z(), y = p.y() / p.z(), t = radius / zmin;
  const double ex = std::abs(x) + t, ey = std::abs(y) + t;
  const double r = f_max_ * stretch_ * std::sqrt(1 + ex * ex + ey * ey) * t + margin_px;
  double in[3] = {p.x(), p.y(), p.z()}, uv[2];
  ProjectPoint(camera_.params.data(), in, uv);
  // Beyond the image by more than r: outside every silhouette, whatever the crop says.
  const double ox = std::max({-0.5 - uv[0], 0.0, uv[0] - (camera_.width - 0.5)});
  const double oy = std::max({-0.5 - uv[1], 0.0, uv[1] - (camera_.height - 0.5)});
  if (ox * ox + oy * oy >= r * r) return -1;
  const float sd = SignedDistance(uv[0], uv[1]);
  if (sd >= r) return -1;
  if (-sd >= r && ox == 0 && oy == 0) return 1;
  return 0;
}

double SilhouetteView::PointValue(const Eigen::Vector3d& p_in_acq) const {
  Eigen::Vector2d uv;
  double z;
  if (!Project(p_in_acq, &uv, &z)) return 1.0;
  double sd = SignedDistance(uv.x(), uv.y());
  // Outside the image counts as outside the silhouette.
  const double ox = std::max({-0.5 - uv.x(), 0.0, uv.x() - (camera_.width - 0.5)});
  const double oy = std::max({-0.5 - uv.y(), 0.0, uv.y() - (camera_.height - 0.5)});
  if (ox > 0 || oy > 0) sd = std::max(sd, std::sqrt(ox * ox + oy * oy));
  return sd * z / f_max_;
}

Eigen::AlignedBox3d CommonViewBox(const std::vector<SilhouetteView>& views, double floor_z) {
  if (views.empty()) throw InputError("<hull>", "views", "at least one view");
  // The point nearest to every optical axis (least squares).
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> centres;
  for (const SilhouetteView& v : views) {
    const Eigen::Vector3d centre = v.Centre(), dir = v.Axis();
    const Eigen::Matrix3d m = Eigen::Matrix3d::Identity() - dir * dir.transpose();
    a += m;
    b += m * centre;
    centres.push_back(centre);
  }
  const Eigen::Vector3d c0 = a.ldlt().solve(b);
  double reach = 1e300;
  for (const Eigen::Vector3d& c : centres) reach = std::min(reach, (c - c0).norm());
  const double half = 0.9 * reach;
  const int n = 48;
  const double step = 2 * half / n;
  std::vector<Eigen::AlignedBox3d> boxes(size_t(NumChunks(int64_t(n) * n * n)));
  ParallelForChunks(int64_t(n) * n * n, [&](int64_t begin, int64_t end, int thread) {
    for (int64_t g = begin; g < end; ++g) {
      const int64_t gx = g % n, gy = (g / n) % n, gz = g / (int64_t(n) * n);
      const Eigen::Vector3d p =
          c0 + Eigen::Vector3d(-half + step * (double(gx) + 0.5), -half + step * (double(gy) + 0.5),
                               -half + step * (double(gz) + 0.5));
      if (p.z() < floor_z) continue;
      bool seen = true;
      for (const SilhouetteView& v : views) {
        Eigen::Vector2d uv;
        double z;
        if (!v.Project(p, &uv, &z) || uv.x() < -0.5 || uv.y() < -0.5 ||
            uv.x() > v.camera().width - 0.5 || uv.y() > v.camera().height - 0.5) {
          seen = false;
          break;
        }
      }
      if (seen) boxes[thread].extend(p);
    }
  });
  Eigen::AlignedBox3d box;
  for (const auto& b2 : boxes)
    if (!b2.isEmpty()) box.extend(b2);
  if (box.isEmpty())
    throw InputError(layout::kCalibratedRig, "cameras", "a region that every camera sees");
  box.min() -= Eigen::Vector3d::Constant(step);
  box.max() += Eigen::Vector3d::Constant(step);
  box.min().z() = std::max(box.min().z(), floor_z - step);
  return box;
}

namespace {

// View lists: a cell carries the views still undecided for it and, flagged, the views that
// reject it (a view that keeps the parent wholly keeps every child, and one that rejects it
// rejects every child), so a cell is tested only against the views its parent left open.
constexpr uint16_t kRejected = 0x8000;

// The (M+1)-th largest of the listed views' values at p (flagged views included).
double ListValue(const std::vector<SilhouetteView>& views, const uint16_t* list, int n, int keep,
                 const Eigen::Vector3d& p) {
  std::array<double, 16> top;
  int count = 0;
  for (int i = 0; i < n; ++i) {
    const double x = views[list[i] & ~kRejected].PointValue(p);
    if (count < keep) {
      int k = count++;
      while (k > 0 && top[k - 1] < x) top[k] = top[k - 1], --k;
      top[k] = x;
    } else if (x > top[keep - 1]) {
      int k = keep - 1;
      while (k > 0 && top[k - 1] < x) top[k] = top[k - 1], --k;
      top[k] = x;
    }
  }
  // Views not listed keep the cell wholly: their values are below zero there.
  return count >= keep ? top[keep - 1] : -1e-9;
}

// One carving of the cube (origin, size) to `depth`. leaf_lists (optional) gets each finest
// undecided cell's view list, in the order of hull.boundary.
VisualHull CarveCube(const std::vector<SilhouetteView>& views, const HullOptions& o,
                     const Eigen::Vector3d& origin, double size, int depth,
                     std::vector<std::vector<uint16_t>>* leaf_lists) {
  VisualHull hull;
  hull.origin = origin;
  hull.size = size;
  hull.depth = depth;
  hull.tolerance_views = o.tolerance_views;
  hull.floor_z = o.floor_z;
  hull.interior.resize(size_t(depth) + 1);
  hull.levels.resize(size_t(depth) + 1);
  const int nv = int(views.size());
  const int m = o.tolerance_views;
  CHECK(nv < int(kRejected));
  std::vector<uint64_t> cells = {VisualHull::Pack(0, 0, 0)};
  // Per cell: its list in `pool` (shared by the eight children of one parent).
  std::vector<uint16_t> pool(static_cast<size_t>(nv));
  for (int v = 0; v < nv; ++v) pool[v] = uint16_t(v);
  std::vector<uint32_t> list_start = {0}, list_len = {uint32_t(nv)};
  std::vector<std::pair<uint64_t, std::vector<uint16_t>>> leaves;
  for (int level = 0; level <= depth && !cells.empty(); ++level) {
    const double h = size / double(int64_t(1) << level);
    const double radius = h * std::sqrt(3.0) / 2;
    const int chunks = NumChunks(int64_t(cells.size()));
    struct Out {
      std::vector<uint64_t> next, interior;
      std::vector<uint32_t> next_start, next_len;
      std::vector<uint16_t> pool;
      std::vector<std::pair<uint64_t, std::vector<uint16_t>>> leaves;
      HullLevelStats stats;
    };
    std::vector<Out> out(chunks);
    ParallelForChunks(int64_t(cells.size()), [&](int64_t begin, int64_t end, int t) {
      Out& o_t = out[t];
      HullLevelStats& st = o_t.stats;
      std::vector<uint16_t> list;
      int hint = 0;  // the view that carved the last cell often carves its neighbours
      for (int64_t ci = begin; ci < end; ++ci) {
        int64_t i, j, k;
        VisualHull::Unpack(cells[ci], &i, &j, &k);
        const Eigen::Vector3d c = origin + h * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
        ++st.tested;
        if (c.z() + h / 2 <= o.floor_z) {
          ++st.carved;
          continue;
        }
        const uint16_t* parent = &pool[list_start[ci]];
        const int n = int(list_len[ci]);
        int rejects = 0, undecided = 0;
        for (int a = 0; a < n; ++a) rejects += (parent[a] & kRejected) != 0;
        bool carved = rejects > m;
        list.clear();
        // Start at the hint's place in the (sorted) list.
        int first = 0;
        while (first < n && (parent[first] & ~kRejected) < hint) ++first;
        for (int a = 0; a < n && !carved; ++a) {
          const uint16_t e = parent[(first + a) % n];
          if (e & kRejected) {
            list.push_back(e);
            continue;
          }
          const int r = views[e].ClassifyBall(c, radius, o.margin_px);
          if (r < 0) {
            list.push_back(e | kRejected);
            if (++rejects > m) {
              hint = e;
              carved = true;
            }
          } else if (r == 0) {
            list.push_back(e);
            ++undecided;
          }
        }
        if (carved) {
          ++st.carved;
          continue;
        }
        std::sort(list.begin(), list.end(),
                  [](uint16_t x, uint16_t y) { return (x & ~kRejected) < (y & ~kRejected); });
        if (undecided == 0 && c.z() - h / 2 >= o.floor_z) {
          ++st.interior;
          o_t.interior.push_back(cells[ci]);
        } else if (level == depth) {
          ++st.kept;
          o_t.leaves.emplace_back(cells[ci], list);
        } else {
          ++st.split;
          const uint32_t start = uint32_t(o_t.pool.size());
          o_t.pool.insert(o_t.pool.end(), list.begin(), list.end());
          for (int d = 0; d < 8; ++d) {
            o_t.next.push_back(
                VisualHull::Pack(2 * i + (d & 1), 2 * j + ((d >> 1) & 1), 2 * k + ((d >> 2) & 1)));
            o_t.next_start.push_back(start);
            o_t.next_len.push_back(uint32_t(list.size()));
          }
        }
      }
    });
    cells.clear();
    std::vector<uint16_t> next_pool;
    list_start.clear();
    list_len.clear();
    for (int t = 0; t < chunks; ++t) {
      Out& o_t = out[t];
      const uint32_t shift = uint32_t(next_pool.size());
      next_pool.insert(next_pool.end(), o_t.pool.begin(), o_t.pool.end());
      cells.insert(cells.end(), o_t.next.begin(), o_t.next.end());
      for (size_t a = 0; a < o_t.next.size(); ++a) {
        list_start.push_back(o_t.next_start[a] + shift);
        list_len.push_back(o_t.next_len[a]);
      }
      hull.interior[level].insert(hull.interior[level].end(), o_t.interior.begin(),
                                  o_t.interior.end());
      for (auto& leaf : o_t.leaves) leaves.push_back(std::move(leaf));
      HullLevelStats& s2 = hull.levels[level];
      s2.tested += o_t.stats.tested, s2.carved += o_t.stats.carved;
      s2.interior += o_t.stats.interior, s2.split += o_t.stats.split, s2.kept += o_t.stats.kept;
    }
    pool = std::move(next_pool);
    std::sort(hull.interior[level].begin(), hull.interior[level].end());
  }
  std::sort(leaves.begin(), leaves.end(),
            [](const auto& x, const auto& y) { return x.first < y.first; });
  hull.boundary.reserve(leaves.size());
  for (const auto& leaf : leaves) hull.boundary.push_back(leaf.first);
  if (leaf_lists)
    for (auto& leaf : leaves) leaf_lists->push_back(std::move(leaf.second));
  return hull;
}

Eigen::AlignedBox3d KeptBox(const VisualHull& hull) {
  Eigen::AlignedBox3d box;
  auto add = [&](uint64_t key, int level) {
    int64_t i, j, k;
    VisualHull::Unpack(key, &i, &j, &k);
    const double h = hull.size / double(int64_t(1) << level);
    const Eigen::Vector3d lo = hull.origin + h * Eigen::Vector3d(double(i), double(j), double(k));
    box.extend(lo);
    box.extend(Eigen::Vector3d(lo + Eigen::Vector3d::Constant(h)));
  };
  for (int level = 0; level <= hull.depth; ++level)
    for (uint64_t key : hull.interior[level]) add(key, level);
  for (uint64_t key : hull.boundary) add(key, hull.depth);
  return box;
}

}  // namespace

VisualHull CarveHull(const std::vector<SilhouetteView>& views, const HullOptions& options) {
  const std::string problem = options.Check();
  if (!problem.empty()) throw InputError("<options>", "", problem);
  if (views.empty()) throw InputError("<hull>", "views", "at least one view");
  const double start = Seconds();
  const Eigen::AlignedBox3d common = CommonViewBox(views, options.floor_z);
  const double side0 = common.sizes().maxCoeff();
  const Eigen::Vector3d origin0 = common.center() - Eigen::Vector3d::Constant(side0 / 2);
  const VisualHull coarse =
      CarveCube(views, options, origin0, side0, std::min(5, options.depth), nullptr);
  if (coarse.KeptCells() == 0)
    throw InputError(layout::kMasks, "silhouettes",
                     "silhouettes that agree on some region (nothing survived carving)");
  Eigen::AlignedBox3d box = KeptBox(coarse);
  box.min() -= Eigen::Vector3d::Constant(coarse.CellSize());
  box.max() += Eigen::Vector3d::Constant(coarse.CellSize());
  const double side = box.sizes().maxCoeff();
  const Eigen::Vector3d origin = box.center() - Eigen::Vector3d::Constant(side / 2);
  std::vector<std::vector<uint16_t>> lists;
  VisualHull hull = CarveCube(views, options, origin, side, options.depth, &lists);
  hull.boundary_views = std::move(lists);
  hull.common_view = common;
  hull.seconds = Seconds() - start;
  if (hull.KeptCells() == 0)
    throw InputError(layout::kMasks, "silhouettes",
                     "silhouettes that agree on some region (nothing survived carving)");
  return hull;
}

bool VisualHull::Contains(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d q = (p - origin) / size;
  if (!(q.minCoeff() >= 0 && q.maxCoeff() < 1)) return false;
  for (int level = 0; level <= depth; ++level) {
    const double n = double(int64_t(1) << level);
    const uint64_t key = Pack(int64_t(q.x() * n), int64_t(q.y() * n), int64_t(q.z() * n));
    if (std::binary_search(interior[level].begin(), interior[level].end(), key)) return true;
    if (level == depth) return std::binary_search(boundary.begin(), boundary.end(), key);
  }
  return false;
}

int64_t VisualHull::KeptCells() const {
  int64_t n = int64_t(boundary.size());
  for (const auto& l : interior) n += int64_t(l.size());
  return n;
}

double VisualHull::Volume() const {
  double v = double(boundary.size()) * std::pow(CellSize(), 3);
  for (int level = 0; level <= depth; ++level)
    v += double(interior[level].size()) * std::pow(size / double(int64_t(1) << level), 3);
  return v;
}

double HullValue(const VisualHull& hull, const std::vector<SilhouetteView>& views,
                 const Eigen::Vector3d& p) {
  // The (M+1)-th largest view value, by a small insertion-sorted list of the M+1 largest.
  const int keep = hull.tolerance_views + 1;
  std::array<double, 16> top;
  int count = 0;
  const int cap = keep;
  for (const SilhouetteView& v : views) {
    const double x = v.PointValue(p);
    if (count < cap) {
      int i = count++;
      while (i > 0 && top[i - 1] < x) top[i] = top[i - 1], --i;
      top[i] = x;
    } else if (x > top[cap - 1]) {
      int i = cap - 1;
      while (i > 0 && top[i - 1] < x) top[i] = top[i - 1], --i;
      top[i] = x;
    }
  }
  return ClipToCube(hull, p, count >= keep ? top[keep - 1] : -1.0);
}

double ClipToCube(const VisualHull& hull, const Eigen::Vector3d& p, double phi) {
  const Eigen::Vector3d lo = hull.origin - p;
  const Eigen::Vector3d hi = p - (hull.origin + Eigen::Vector3d::Constant(hull.size));
  const double box = lo.cwiseMax(hi).maxCoeff();
  return std::max({phi, box, hull.floor_z - p.z()});
}

double TriangleMeshF::Area() const {
  double a = 0;
  for (int64_t f = 0; f < NumFaces(); ++f) {
    const Eigen::Vector3d p0 = Vertex(faces[3 * f]), p1 = Vertex(faces[3 * f + 1]),
                          p2 = Vertex(faces[3 * f + 2]);
    a += 0.5 * (p1 - p0).cross(p2 - p0).norm();
  }
  return a;
}

namespace {

// Lattice points and edges of the finest level: 20 bits per coordinate (depth <= 12).
uint64_t PointKey(int64_t i, int64_t j, int64_t k) {
  return (uint64_t(i) << 40) | (uint64_t(j) << 20) | uint64_t(k);
}

constexpr int kCorner[8][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0},
                               {0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1}};
// The 12 edges of a cell as pairs of corner indices.
constexpr int kEdge[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                              {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};

class SurfaceNets {
 public:
  SurfaceNets(const VisualHull& hull, const std::vector<SilhouetteView>& views)
      : hull_(hull), views_(views), h_(hull.CellSize()) {}

  TriangleMeshF Run() {
    // phi at every corner of the finest undecided cells, in parallel, over each cell's views;
    // a corner shared by cells takes the largest value.
    const bool lists = hull_.boundary_views.size() == hull_.boundary.size();
    std::vector<std::pair<uint64_t, float>> corner(hull_.boundary.size() * 8);
    ParallelFor(int64_t(hull_.boundary.size()), [&](int64_t n) {
      int64_t i, j, k;
      VisualHull::Unpack(hull_.boundary[n], &i, &j, &k);
      for (int c = 0; c < 8; ++c) {
        const uint64_t key = PointKey(i + kCorner[c][0], j + kCorner[c][1], k + kCorner[c][2]);
        const Eigen::Vector3d p = PointPosition(key);
        const double v = lists ? ClipToCube(hull_, p,
                                            ListValue(views_, hull_.boundary_views[n].data(),
                                                      int(hull_.boundary_views[n].size()),
                                                      hull_.tolerance_views + 1, p))
                               : HullValue(hull_, views_, p);
        corner[8 * n + c] = {key, float(v)};
      }
    });
    std::sort(corner.begin(), corner.end());
    phi_.reserve(corner.size() / 2);
    for (size_t n = 0; n < corner.size(); ++n)
      if (n + 1 == corner.size() || corner[n + 1].first != corner[n].first)
        phi_.emplace(corner[n].first, corner[n].second);  // the largest of the key's values

    // Sign-changing edges of the cells, each once.
    std::vector<uint64_t> edges;
    for (uint64_t key : hull_.boundary) {
      int64_t i, j, k;
      VisualHull::Unpack(key, &i, &j, &k);
      float v[8];
      for (int c = 0; c < 8; ++c)
        v[c] = Phi(i + kCorner[c][0], j + kCorner[c][1], k + kCorner[c][2]);
      for (const auto& e : kEdge) {
        if ((v[e[0]] < 0) == (v[e[1]] < 0)) continue;
        const int* a = kCorner[e[0]];
        const int axis = kCorner[e[1]][0] != a[0] ? 0 : kCorner[e[1]][1] != a[1] ? 1 : 2;
        edges.push_back((PointKey(i + a[0], j + a[1], k + a[2]) << 2) | uint64_t(axis));
      }
    }
    std::sort(edges.begin(), edges.end());
    edges.erase(std::unique(edges.begin(), edges.end()), edges.end());

    for (uint64_t e : edges) {
      const int axis = int(e & 3);
      const uint64_t p = e >> 2;
      const int64_t pi = int64_t(p >> 40), pj = int64_t((p >> 20) & 0xfffff),
                    pk = int64_t(p & 0xfffff);
      const int64_t q[3] = {pi, pj, pk};
      const int b = (axis + 1) % 3, c = (axis + 2) % 3;
      int32_t quad[4];
      // Cells around the edge, counter-clockwise seen from +axis: (-,-) (+,-) (+,+) (-,+).
      const int offs[4][2] = {{1, 1}, {0, 1}, {0, 0}, {1, 0}};
      for (int n = 0; n < 4; ++n) {
        int64_t cell[3] = {q[0], q[1], q[2]};
        cell[b] -= offs[n][0];
        cell[c] -= offs[n][1];
        quad[n] = CellVertex(cell[0], cell[1], cell[2]);
      }
      const bool inside_first = Phi(q[0], q[1], q[2]) < 0;
      if (!inside_first) std::swap(quad[1], quad[3]);
      // Split along the shorter diagonal.
      const float d02 = Dist2(quad[0], quad[2]), d13 = Dist2(quad[1], quad[3]);
      if (d02 <= d13) {
        AddFace(quad[0], quad[1], quad[2]);
        AddFace(quad[0], quad[2], quad[3]);
      } else {
        AddFace(quad[0], quad[1], quad[3]);
        AddFace(quad[1], quad[2], quad[3]);
      }
    }
    // Vertex normals: area-weighted face normals.
    mesh_.normal.assign(mesh_.xyz.size(), 0.f);
    for (int64_t f = 0; f < mesh_.NumFaces(); ++f) {
      const int32_t* t = &mesh_.faces[3 * f];
      const Eigen::Vector3d n =
          (mesh_.Vertex(t[1]) - mesh_.Vertex(t[0])).cross(mesh_.Vertex(t[2]) - mesh_.Vertex(t[0]));
      for (int a = 0; a < 3; ++a)
        for (int d = 0; d < 3; ++d) mesh_.normal[3 * t[a] + d] += float(n[d]);
    }
    for (int64_t v = 0; v < mesh_.NumVertices(); ++v) {
      Eigen::Map<Eigen::Vector3f> n(&mesh_.normal[3 * v]);
      const float len = n.norm();
      if (len > 0)
        n /= len;
      else
        n = Eigen::Vector3f::UnitZ();
    }
    mesh_.cell_size = h_;
    return std::move(mesh_);
  }

 private:
  Eigen::Vector3d PointPosition(uint64_t key) const {
    return hull_.origin + h_ * Eigen::Vector3d(double(key >> 40), double((key >> 20) & 0xfffff),
                                               double(key & 0xfffff));
  }
  float Phi(int64_t i, int64_t j, int64_t k) {
    const uint64_t key = PointKey(i, j, k);
    auto it = phi_.find(key);
    if (it != phi_.end()) return it->second;
    const float v = float(HullValue(hull_, views_, PointPosition(key)));
    phi_.emplace(key, v);
    return v;
  }
  int32_t CellVertex(int64_t i, int64_t j, int64_t k) {
    const uint64_t key = PointKey(i, j, k);
    auto it = vertex_.find(key);
    if (it != vertex_.end()) return it->second;
    float v[8];
    for (int c = 0; c < 8; ++c) v[c] = Phi(i + kCorner[c][0], j + kCorner[c][1], k + kCorner[c][2]);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int n = 0;
    for (const auto& e : kEdge) {
      const float a = v[e[0]], b = v[e[1]];
      if ((a < 0) == (b < 0)) continue;
      const double t = double(a) / (double(a) - double(b));
      const Eigen::Vector3d pa(kCorner[e[0]][0], kCorner[e[0]][1], kCorner[e[0]][2]);
      const Eigen::Vector3d pb(kCorner[e[1]][0], kCorner[e[1]][1], kCorner[e[1]][2]);
      sum += pa + t * (pb - pa);
      ++n;
    }
    const Eigen::Vector3d local = n > 0 ? Eigen::Vector3d(sum / n) : Eigen::Vector3d::Constant(0.5);
    const Eigen::Vector3d p =
        hull_.origin + h_ * (Eigen::Vector3d(double(i), double(j), double(k)) + local);
    const int32_t index = int32_t(mesh_.NumVertices());
    for (int d = 0; d < 3; ++d) mesh_.xyz.push_back(float(p[d]));
    vertex_.emplace(key, index);
    return index;
  }
  float Dist2(int32_t a, int32_t b) const {
    float s = 0;
    for (int d = 0; d < 3; ++d) {
      const float x = mesh_.xyz[3 * a + d] - mesh_.xyz[3 * b + d];
      s += x * x;
    }
    return s;
  }
  void AddFace(int32_t a, int32_t b, int32_t c) {
    mesh_.faces.push_back(a);
    mesh_.faces.push_back(b);
    mesh_.faces.push_back(c);
  }

  const VisualHull& hull_;
  const std::vector<SilhouetteView>& views_;
  double h_;
  std::unordered_map<uint64_t, float> phi_;
  std::unordered_map<uint64_t, int32_t> vertex_;
  TriangleMeshF mesh_;
};

}  // namespace

TriangleMeshF ExtractHullSurface(const VisualHull& hull, const std::vector<SilhouetteView>& views) {
  CHECK(hull.depth <= 12);
  return SurfaceNets(hull, views).Run();
}

}  // namespace srf::build
