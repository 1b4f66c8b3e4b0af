#include "build/hull.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <unordered_map>

#include <fmt/format.h>
#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "core/check.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/progress.h"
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

SilhouettesOnDisk::SilhouettesOnDisk(int views, const std::function<SilhouetteView(int)>& make,
                                     const std::filesystem::path& dir)
    : geometry_(size_t(std::max(views, 0))), offset_(size_t(std::max(views, 0))), dir_(dir) {
  fd_ = ::open(dir.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
  if (fd_ < 0) {  // a file system without O_TMPFILE: a named file, unlinked at once
    std::string name = (dir / ".silhouettes-XXXXXX").string();
    fd_ = ::mkostemp(name.data(), O_CLOEXEC);
    if (fd_ >= 0) ::unlink(name.c_str());
  }
  if (fd_ < 0)
    throw RuntimeError(fmt::format("{}: cannot make a temporary file for the distance fields: {}",
                                   dir.string(), std::strerror(errno)));
  std::atomic<int64_t> end{0};
  try {
    ParallelFor(views, [&](int64_t v) {
      SilhouetteView view = make(int(v));
      const std::vector<int8_t>& field = view.sd_;
      const int64_t at = end.fetch_add(int64_t(field.size()));
      for (size_t done = 0; done < field.size();) {
        const ssize_t n =
            ::pwrite(fd_, field.data() + done, field.size() - done, off_t(at + int64_t(done)));
        if (n <= 0)
          throw RuntimeError(fmt::format("{}: cannot write the distance fields: {}", dir.string(),
                                         n < 0 ? std::strerror(errno) : "nothing written"));
        done += size_t(n);
      }
      offset_[v] = at;
      std::vector<int8_t>().swap(view.sd_);  // its memory given back
      geometry_[v] = std::move(view);
    });
  } catch (...) {
    ::close(fd_);
    throw;
  }
  bytes_ = end;
}

SilhouettesOnDisk::~SilhouettesOnDisk() { ::close(fd_); }

const SilhouetteView& SilhouettesOnDisk::Field(int v, SilhouetteView* scratch) const {
  std::vector<int8_t> field = std::move(scratch->sd_);  // its buffer, used again
  *scratch = geometry_[size_t(v)];
  field.resize(size_t(scratch->w_) * size_t(scratch->h_));
  for (size_t done = 0; done < field.size();) {
    const ssize_t n =
        ::pread(fd_, field.data() + done, field.size() - done, off_t(offset_[v] + int64_t(done)));
    if (n <= 0)
      throw RuntimeError(fmt::format("{}: cannot read the distance fields back: {}", dir_.string(),
                                     n < 0 ? std::strerror(errno) : "the file is short"));
    done += size_t(n);
  }
  scratch->sd_ = std::move(field);
  return *scratch;
}

Eigen::AlignedBox3d CommonViewBox(const SilhouetteViews& views, double floor_z) {
  if (views.size() == 0) throw InputError("<hull>", "views", "at least one view");
  // The point nearest to every optical axis (least squares).
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> centres;
  for (int n = 0; n < views.size(); ++n) {
    const SilhouetteView& v = views.Geometry(n);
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
      for (int n = 0; n < views.size(); ++n) {
        const SilhouetteView& v = views.Geometry(n);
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

// Adds x to the `keep` largest values seen so far: top[0 .. min(count, keep)) in descending
// order, count the values seen before x. Values are added in view order.
inline void KeepLargest(double* top, int count, int keep, double x) {
  int k;
  if (count < keep)
    k = count;
  else if (x > top[keep - 1])
    k = keep - 1;
  else
    return;
  while (k > 0 && top[k - 1] < x) top[k] = top[k - 1], --k;
  top[k] = x;
}

// The cube being carved and a cell's ball at a level.
struct CubeFrame {
  Eigen::Vector3d origin;
  double size = 0, margin_px = 0;
  double Side(int level) const { return size / double(int64_t(1) << level); }
  Eigen::Vector3d Centre(uint64_t key, double h) const {
    int64_t i, j, k;
    VisualHull::Unpack(key, &i, &j, &k);
    return origin + h * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
  }
};

// A view's verdict on a cell: its parent's when that is not undecided (a view that rejects a
// cell rejects its children, one that keeps it wholly keeps them), else the cell's own test.
int8_t Verdict(const SilhouetteView& view, const CubeFrame& f, uint64_t key, int level,
               int8_t parent) {
  if (parent != 0) return parent;
  const double h = f.Side(level);
  return int8_t(view.ClassifyBall(f.Centre(key, h), h * std::sqrt(3.0) / 2, f.margin_px));
}

// The view's verdicts on the split cells of levels 0 .. below-1 of the hull's tree, top down:
// (*verdicts)[l][s] for split_keys[l][s]. The parent of level l's tested cell t is split cell
// t / 8 of level l-1.
void SplitVerdicts(const SilhouetteView& view, const CubeFrame& f, const VisualHull& tree,
                   int below, std::vector<std::vector<int8_t>>* verdicts) {
  verdicts->resize(size_t(below));
  for (int l = 0; l < below; ++l) {
    const std::vector<uint64_t>& keys = tree.split_keys[l];
    const std::vector<uint32_t>& tested = tree.split_tested[l];
    std::vector<int8_t>& out = (*verdicts)[l];
    out.resize(keys.size());
    const int8_t* parent = l > 0 ? (*verdicts)[l - 1].data() : nullptr;
    ParallelFor(int64_t(keys.size()), [&](int64_t s) {
      out[s] = Verdict(view, f, keys[s], l, parent ? parent[tested[s] / 8] : int8_t(0));
    });
  }
}

// Parent verdict of level l's tested cell t.
int8_t ParentVerdict(const std::vector<std::vector<int8_t>>& verdicts, int level, uint32_t t) {
  return level > 0 ? verdicts[level - 1][t / 8] : int8_t(0);
}

// One carving of the cube (origin, size) to `depth`: each level is one pass over the views,
// counting per cell the views that reject it and those left undecided.
VisualHull CarveCube(const SilhouetteViews& views, const HullOptions& o,
                     const Eigen::Vector3d& origin, double size, int depth, Progress* progress) {
  VisualHull hull;
  hull.origin = origin;
  hull.size = size;
  hull.depth = depth;
  hull.tolerance_views = o.tolerance_views;
  hull.floor_z = o.floor_z;
  hull.margin_px = o.margin_px;
  hull.interior.resize(size_t(depth) + 1);
  hull.levels.resize(size_t(depth) + 1);
  const CubeFrame frame{origin, size, o.margin_px};
  const int nv = views.size();
  const int m = o.tolerance_views;
  CHECK(nv < 65536);
  std::vector<uint64_t> cells = {VisualHull::Pack(0, 0, 0)};  // the level's tested cells
  std::vector<std::pair<uint64_t, uint32_t>> leaves;          // key, place among the tested
  std::vector<std::vector<int8_t>> verdicts;
  SilhouetteView scratch;
  std::vector<uint16_t> rejects, undecided;
  std::vector<uint8_t> below_floor;
  for (int level = 0; level <= depth && !cells.empty(); ++level) {
    const double h = frame.Side(level);
    const int64_t n = int64_t(cells.size());
    below_floor.assign(size_t(n), 0);
    ParallelFor(
        n, [&](int64_t t) { below_floor[t] = frame.Centre(cells[t], h).z() + h / 2 <= o.floor_z; });
    rejects.assign(size_t(n), 0);
    undecided.assign(size_t(n), 0);
    for (int v = 0; v < nv; ++v) {
      const SilhouetteView& view = views.Field(v, &scratch);
      SplitVerdicts(view, frame, hull, level, &verdicts);
      ParallelFor(n, [&](int64_t t) {
        if (below_floor[t]) return;
        const int8_t r =
            Verdict(view, frame, cells[t], level, ParentVerdict(verdicts, level, uint32_t(t)));
        if (r < 0)
          ++rejects[t];
        else if (r == 0)
          ++undecided[t];
      });
      if (progress) progress->Advance();
    }
    HullLevelStats& st = hull.levels[level];
    std::vector<uint64_t> next;
    if (level < depth) hull.split_keys.emplace_back(), hull.split_tested.emplace_back();
    for (int64_t t = 0; t < n; ++t) {
      ++st.tested;
      if (below_floor[t] || rejects[t] > m) {
        ++st.carved;
        continue;
      }
      int64_t i, j, k;
      VisualHull::Unpack(cells[t], &i, &j, &k);
      if (undecided[t] == 0 && frame.Centre(cells[t], h).z() - h / 2 >= o.floor_z) {
        ++st.interior;
        hull.interior[level].push_back(cells[t]);
      } else if (level == depth) {
        ++st.kept;
        leaves.emplace_back(cells[t], uint32_t(t));
      } else {
        ++st.split;
        hull.split_keys[level].push_back(cells[t]);
        hull.split_tested[level].push_back(uint32_t(t));
        for (int d = 0; d < 8; ++d)
          next.push_back(
              VisualHull::Pack(2 * i + (d & 1), 2 * j + ((d >> 1) & 1), 2 * k + ((d >> 2) & 1)));
      }
    }
    std::sort(hull.interior[level].begin(), hull.interior[level].end());
    CHECK(next.size() < (size_t(1) << 32));
    cells = std::move(next);
  }
  std::sort(leaves.begin(), leaves.end());
  hull.boundary.reserve(leaves.size());
  hull.boundary_tested.reserve(leaves.size());
  for (const auto& leaf : leaves) {
    hull.boundary.push_back(leaf.first);
    hull.boundary_tested.push_back(leaf.second);
  }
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

int HullViewPasses(const HullOptions& options) {
  // The coarse carving's levels, the final carving's, and the surface's two passes.
  return std::min(5, options.depth) + 1 + options.depth + 1 + 2;
}

VisualHull CarveHull(const SilhouetteViews& views, const HullOptions& options, Progress* progress) {
  const std::string problem = options.Check();
  if (!problem.empty()) throw InputError("<options>", "", problem);
  if (views.size() == 0) throw InputError("<hull>", "views", "at least one view");
  const double start = Seconds();
  const Eigen::AlignedBox3d common = CommonViewBox(views, options.floor_z);
  const double side0 = common.sizes().maxCoeff();
  const Eigen::Vector3d origin0 = common.center() - Eigen::Vector3d::Constant(side0 / 2);
  const VisualHull coarse =
      CarveCube(views, options, origin0, side0, std::min(5, options.depth), progress);
  if (coarse.KeptCells() == 0)
    throw InputError(layout::kMasks, "silhouettes",
                     "silhouettes that agree on some region (nothing survived carving)");
  Eigen::AlignedBox3d box = KeptBox(coarse);
  box.min() -= Eigen::Vector3d::Constant(coarse.CellSize());
  box.max() += Eigen::Vector3d::Constant(coarse.CellSize());
  const double side = box.sizes().maxCoeff();
  const Eigen::Vector3d origin = box.center() - Eigen::Vector3d::Constant(side / 2);
  VisualHull hull = CarveCube(views, options, origin, side, options.depth, progress);
  hull.common_view = common;
  hull.seconds = Seconds() - start;
  if (hull.KeptCells() == 0)
    throw InputError(layout::kMasks, "silhouettes",
                     "silhouettes that agree on some region (nothing survived carving)");
  return hull;
}

VisualHull CarveHull(const std::vector<SilhouetteView>& views, const HullOptions& options) {
  return CarveHull(SilhouettesInMemory(views), options);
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
  for (const SilhouetteView& v : views) KeepLargest(top.data(), count++, keep, v.PointValue(p));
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
  SurfaceNets(const VisualHull& hull, const SilhouetteViews& views, Progress* progress)
      : hull_(hull), views_(views), progress_(progress), h_(hull.CellSize()) {}

  TriangleMeshF Run() {
    // phi at every corner of the finest undecided cells, over each cell's views; a corner shared
    // by cells takes the largest value.
    std::vector<std::pair<uint64_t, float>> corner = CornerValues();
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
    AddPointsAroundEdges(edges);

    for (uint64_t e : edges) {
      const uint64_t p = e >> 2;
      int64_t cells[4][3];
      CellsAroundEdge(e, cells);
      int32_t quad[4];
      for (int n = 0; n < 4; ++n) quad[n] = CellVertex(cells[n][0], cells[n][1], cells[n][2]);
      const bool inside_first =
          Phi(int64_t(p >> 40), int64_t((p >> 20) & 0xfffff), int64_t(p & 0xfffff)) < 0;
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
  // The cells around an edge, counter-clockwise seen from +axis: (-,-) (+,-) (+,+) (-,+).
  static void CellsAroundEdge(uint64_t e, int64_t cells[4][3]) {
    const int axis = int(e & 3);
    const uint64_t p = e >> 2;
    const int b = (axis + 1) % 3, c = (axis + 2) % 3;
    const int offs[4][2] = {{1, 1}, {0, 1}, {0, 0}, {1, 0}};
    for (int n = 0; n < 4; ++n) {
      cells[n][0] = int64_t(p >> 40), cells[n][1] = int64_t((p >> 20) & 0xfffff),
      cells[n][2] = int64_t(p & 0xfffff);
      cells[n][b] -= offs[n][0];
      cells[n][c] -= offs[n][1];
    }
  }

  // phi at the corners of the finest undecided cells: one pass over the views, each adding its
  // value at a cell's corners where it did not keep the cell wholly (the cell's view list, found
  // by descending the carving's tree). Listed views are added in view order.
  std::vector<std::pair<uint64_t, float>> CornerValues() {
    const int64_t cells = int64_t(hull_.boundary.size());
    const int keep = hull_.tolerance_views + 1;
    const CubeFrame frame{hull_.origin, hull_.size, hull_.margin_px};
    const int depth = hull_.depth;
    std::vector<double> top(size_t(cells) * 8 * size_t(keep));
    std::vector<uint8_t> listed(size_t(cells), 0);  // views listed so far, up to keep
    std::vector<std::vector<int8_t>> verdicts;
    SilhouetteView scratch;
    for (int v = 0; v < views_.size(); ++v) {
      const SilhouetteView& view = views_.Field(v, &scratch);
      SplitVerdicts(view, frame, hull_, depth, &verdicts);
      ParallelFor(cells, [&](int64_t n) {
        const int8_t parent = ParentVerdict(verdicts, depth, hull_.boundary_tested[n]);
        if (Verdict(view, frame, hull_.boundary[n], depth, parent) > 0) return;
        int64_t i, j, k;
        VisualHull::Unpack(hull_.boundary[n], &i, &j, &k);
        for (int c = 0; c < 8; ++c) {
          const Eigen::Vector3d p =
              PointPosition(PointKey(i + kCorner[c][0], j + kCorner[c][1], k + kCorner[c][2]));
          KeepLargest(&top[(size_t(n) * 8 + c) * keep], listed[n], keep, view.PointValue(p));
        }
        if (listed[n] < keep) ++listed[n];
      });
      if (progress_) progress_->Advance();
    }
    std::vector<std::pair<uint64_t, float>> corner(size_t(cells) * 8);
    ParallelFor(cells, [&](int64_t n) {
      int64_t i, j, k;
      VisualHull::Unpack(hull_.boundary[n], &i, &j, &k);
      for (int c = 0; c < 8; ++c) {
        const uint64_t key = PointKey(i + kCorner[c][0], j + kCorner[c][1], k + kCorner[c][2]);
        // Views not listed keep the cell wholly: their values are below zero there.
        const double phi = listed[n] >= keep ? top[(size_t(n) * 8 + c) * keep + keep - 1] : -1e-9;
        corner[8 * n + c] = {key, float(ClipToCube(hull_, PointPosition(key), phi))};
      }
    });
    return corner;
  }

  // phi, over every view, at the corners of the cells around the edges that the corner values
  // do not cover (cells beside the undecided ones): one more pass over the views.
  void AddPointsAroundEdges(const std::vector<uint64_t>& edges) {
    std::vector<uint64_t> points;
    for (uint64_t e : edges) {
      int64_t cells[4][3];
      CellsAroundEdge(e, cells);
      for (const auto& cell : cells)
        for (const auto& c : kCorner) {
          const uint64_t key = PointKey(cell[0] + c[0], cell[1] + c[1], cell[2] + c[2]);
          if (!phi_.contains(key)) points.push_back(key);
        }
    }
    std::sort(points.begin(), points.end());
    points.erase(std::unique(points.begin(), points.end()), points.end());
    const int keep = hull_.tolerance_views + 1;
    std::vector<double> top(points.size() * size_t(keep));
    SilhouetteView scratch;
    for (int v = 0; v < views_.size(); ++v) {
      const SilhouetteView& view = views_.Field(v, &scratch);
      ParallelFor(int64_t(points.size()), [&](int64_t n) {
        KeepLargest(&top[size_t(n) * keep], v, keep, view.PointValue(PointPosition(points[n])));
      });
      if (progress_) progress_->Advance();
    }
    for (size_t n = 0; n < points.size(); ++n) {
      const double phi = views_.size() >= keep ? top[n * keep + keep - 1] : -1.0;
      phi_.emplace(points[n], float(ClipToCube(hull_, PointPosition(points[n]), phi)));
    }
  }

  float Phi(int64_t i, int64_t j, int64_t k) const {
    const auto it = phi_.find(PointKey(i, j, k));
    CHECK(it != phi_.end());  // every point a vertex needs was added before
    return it->second;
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
  const SilhouetteViews& views_;
  Progress* progress_;
  double h_;
  std::unordered_map<uint64_t, float> phi_;
  std::unordered_map<uint64_t, int32_t> vertex_;
  TriangleMeshF mesh_;
};

}  // namespace

TriangleMeshF ExtractHullSurface(const VisualHull& hull, const SilhouetteViews& views,
                                 Progress* progress) {
  CHECK(hull.depth <= 12);
  CHECK(hull.boundary_tested.size() == hull.boundary.size());
  return SurfaceNets(hull, views, progress).Run();
}

TriangleMeshF ExtractHullSurface(const VisualHull& hull, const std::vector<SilhouetteView>& views) {
  return ExtractHullSurface(hull, SilhouettesInMemory(views));
}

}  // namespace srf::build
