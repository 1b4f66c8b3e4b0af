#include "render/ulr.h"

#include <algorithm>
#include <array>
#include <limits>
#include <numbers>
#include <utility>

#include <Eigen/Dense>
#include <nanoflann.hpp>

#include "core/check.h"
#include "core/point_cloud.h"

namespace srf::render {

void BlendStats::Count(BlendPath path) {
  ++queries;
  switch (path) {
    case BlendPath::kRegular:
      ++regular;
      break;
    case BlendPath::kExact:
      ++exact;
      break;
    case BlendPath::kFewValid:
      ++few_valid;
      break;
    case BlendPath::kUniform:
      ++uniform;
      break;
    case BlendPath::kRelaxed:
      ++relaxed;
      break;
    case BlendPath::kNearest:
      ++nearest;
      break;
  }
}

BlendStats& BlendStats::operator+=(const BlendStats& o) {
  queries += o.queries;
  regular += o.regular;
  exact += o.exact;
  few_valid += o.few_valid;
  uniform += o.uniform;
  relaxed += o.relaxed;
  nearest += o.nearest;
  invalid_input += o.invalid_input;
  exhaustive += o.exhaustive;
  return *this;
}

namespace ulr_detail {

// Unit vectors as a nanoflann dataset.
using DirectionCloud = PointCloud3d;

class DirectionTree {
 public:
  using Index =
      nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, DirectionCloud>,
                                          DirectionCloud, 3, uint32_t>;
  explicit DirectionTree(std::vector<Eigen::Vector3d> points)
      : points_(std::move(points)),
        cloud_{&points_},
        index_(3, cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(8)) {
    index_.buildIndex();
  }
  int Nearest(const Eigen::Vector3d& dir, int count, uint32_t* indices, double* chord2) const {
    // KNNResultSet writes into the caller's arrays; findNeighbors with a fixed dimension keeps
    // its per-axis distances in a std::array: nothing here allocates.
    nanoflann::KNNResultSet<double, uint32_t> result(count);
    result.init(indices, chord2);
    index_.findNeighbors(result, dir.data(), nanoflann::SearchParams());
    return int(result.size());
  }
  int Within(const Eigen::Vector3d& dir, double radius2, int capacity, uint32_t* indices,
             double* chord2) const {
    FixedRadiusSet result{radius2, capacity, 0, false, indices, chord2};
    index_.findNeighbors(result, dir.data(), nanoflann::SearchParams());
    return result.overflow ? -1 : result.count;
  }

 private:
  // nanoflann's RadiusResultSet grows a std::vector; this one fills the caller's arrays and stops
  // the search when they are full.
  struct FixedRadiusSet {
    double radius2;
    int capacity, count;
    bool overflow;
    uint32_t* indices;
    double* dists;
    double worstDist() const { return radius2; }
    bool full() const { return true; }
    bool addPoint(double d, uint32_t i) {
      if (d >= radius2) return true;
      if (count == capacity) {
        overflow = true;
        return false;
      }
      indices[count] = i;
      dists[count++] = d;
      return true;
    }
  };
  std::vector<Eigen::Vector3d> points_;
  DirectionCloud cloud_;
  Index index_;
};

int Within(const DirectionTree& tree, const Eigen::Vector3d& dir, double radius2, int capacity,
           uint32_t* indices, double* chord2) {
  return tree.Within(dir, radius2, capacity, indices, chord2);
}

int Nearest(const DirectionTree& tree, const Eigen::Vector3d& dir, int count, uint32_t* indices,
            double* chord2) {
  return tree.Nearest(dir, count, indices, chord2);
}

void Single(int32_t index, BlendPath path, BlendList* out) {
  out->size = 1;
  out->entries[0] = {index, 1.0};
  out->path = path;
}

BlendPath Finish(const TopList& top, int k, const BlendOptions& options, BlendList* out) {
  CHECK(top.size >= 1);
  if (top.penalty[0] <= options.exact_epsilon) {
    Single(top.index[0], BlendPath::kExact, out);
    return BlendPath::kExact;
  }
  BlendPath path = BlendPath::kRegular;
  int m = k;
  double threshold = 0;
  if (top.size == k + 1) {
    threshold = top.penalty[k];
  } else {
    // Fewer valid candidates than k + 1: no (k+1)-th penalty exists, so the threshold is put a
    // margin beyond the worst valid one and every valid one keeps a weight.
    path = BlendPath::kFewValid;
    m = top.size;
    threshold = top.penalty[m - 1] * (1 + options.threshold_margin) + options.exact_epsilon;
  }
  double sum = 0;
  int size = 0;
  for (int i = 0; i < m; ++i) {
    double w = threshold > 0 ? 1.0 - top.penalty[i] / threshold : 0.0;
    // penalty[i] ≥ penalty[0] > exact_epsilon ≥ 0 here, so the quotient is finite.
    if (options.weights == BlendWeights::kInterpolating && w > 0) w /= top.penalty[i];
    if (w > 0) {
      out->entries[size++] = {top.index[i], w};
      sum += w;
    }
  }
  if (!(sum > 0) || !std::isfinite(sum)) {
    // All k best at the threshold (a tie, e.g. coincident views): uniform over them.
    for (int i = 0; i < m; ++i) out->entries[i] = {top.index[i], 1.0 / m};
    out->size = m;
    out->path = BlendPath::kUniform;
    return BlendPath::kUniform;
  }
  for (int i = 0; i < size; ++i) out->entries[i].weight /= sum;
  out->size = size;
  out->path = path;
  return path;
}

bool Sanitize(const Eigen::Vector3d& centre, Eigen::Vector3d* p0, Eigen::Vector3d* dir) {
  bool replaced = false;
  if (!p0->allFinite()) {
    *p0 = centre;
    replaced = true;
  }
  // |d|² under- or overflows for components beyond about 1e±154; stableNorm rescales (slower,
  // so only then).
  const double n2 = dir->squaredNorm();
  const double n = n2 > 1e-200 && n2 < 1e200 ? std::sqrt(n2) : dir->stableNorm();
  if (n > 0 && std::isfinite(n)) {
    // Callers pass unit vectors; renormalising keeps the penalty an angle regardless.
    if (std::abs(n - 1) > 1e-12) *dir /= n;
    return replaced;
  }
  const Eigen::Vector3d outward = *p0 - centre;
  const double m = outward.norm();
  *dir = m > 0 && std::isfinite(m) ? Eigen::Vector3d(outward / m) : Eigen::Vector3d::UnitZ();
  return true;
}

}  // namespace ulr_detail

// ---- views ----

ViewSet::ViewSet(std::vector<CapturedView> views, const Eigen::Vector3d& centre,
                 BlendOptions options)
    : views_(std::move(views)), centre_(centre), options_(options) {
  CHECK_MSG(!views_.empty(), "a view set needs views");
  CHECK(centre_.allFinite());
  CHECK(options_.alpha >= 0 && options_.exact_epsilon >= 0 && options_.threshold_margin > 0);
  std::vector<Eigen::Vector3d> dirs;
  dirs.reserve(views_.size());
  min_distance_ = std::numeric_limits<double>::infinity();
  for (const CapturedView& v : views_) {
    CHECK_MSG(v.centre_in_acq.allFinite() && v.focal_px > 0, "view {}", v.id);
    const Eigen::Vector3d d = v.centre_in_acq - centre_;
    const double n = d.norm();
    min_distance_ = std::min(min_distance_, n);
    // A camera at the centre has no direction; +z keeps the tree defined and d_min = 0 sends
    // every query to the exhaustive scan, which is still exact.
    dirs.push_back(n > 0 ? Eigen::Vector3d(d / n) : Eigen::Vector3d::UnitZ());
  }
  tree_ = std::make_unique<ulr_detail::DirectionTree>(std::move(dirs));
}

ViewSet::~ViewSet() = default;
ViewSet::ViewSet(ViewSet&&) noexcept = default;
ViewSet& ViewSet::operator=(ViewSet&&) noexcept = default;

ViewSet ViewSet::FromRig(const Rig& rig, BlendOptions options) {
  const int cams = int(rig.cameras.size());
  std::vector<CapturedView> views;
  views.reserve(rig.NumViews());
  // The object centre: the point nearest to all optical axes in least squares,
  //   Σ (I − a aᵀ) x = Σ (I − a aᵀ) c   (a the unit axis, c the centre of each view).
  Eigen::Matrix3d lhs = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (int s = 0; s < rig.turntable.steps; ++s) {
    for (int c = 0; c < cams; ++c) {
      const Rigid3d cam_from_acq = rig.CamFromAcq(c, s);
      const auto& p = rig.cameras[c].intrinsics.params;
      CapturedView v;
      v.id = s * cams + c;
      v.centre_in_acq = cam_from_acq.Center();
      v.focal_px = 0.5 * (p[0] + p[1]);
      views.push_back(v);
      const Eigen::Vector3d axis = cam_from_acq.rotation.conjugate() * Eigen::Vector3d::UnitZ();
      const Eigen::Matrix3d proj = Eigen::Matrix3d::Identity() - axis * axis.transpose();
      lhs += proj;
      rhs += proj * v.centre_in_acq;
    }
  }
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(lhs);
  if (lu.isInvertible()) centre = lu.solve(rhs);  // parallel axes: the acq origin
  return ViewSet(std::move(views), centre, options);
}

ViewSet ViewSet::FromCalibratedRig(const CalibratedRig& rig, const Eigen::Vector3d& centre,
                                   BlendOptions options) {
  std::vector<CapturedView> views(rig.NumViews());
  for (int v = 0; v < rig.NumViews(); ++v) {
    const CameraIntrinsics& k = rig.Intrinsics(v);
    views[v].id = v;
    views[v].centre_in_acq = rig.cam_from_acq[v].Center();
    views[v].focal_px = 0.5 * (k.fx() + k.fy());
  }
  return ViewSet(std::move(views), centre, options);
}

// ---- lamps ----

LampSet::LampSet(std::vector<std::vector<Eigen::Vector3d>> directions,
                 std::vector<int> group_of_view, BlendOptions options)
    : group_of_view_(std::move(group_of_view)), options_(options) {
  CHECK(options_.lamp_scan_max >= 0 && options_.lamp_scan_max <= kMaxLampScan);
  CHECK(options_.exact_epsilon >= 0 && options_.threshold_margin > 0);
  for (auto& dirs : directions) {
    CHECK_MSG(!dirs.empty(), "a lamp group needs lamps");
    for (Eigen::Vector3d& d : dirs) {
      const double n = d.norm();
      CHECK_MSG(n > 0 && std::isfinite(n), "a lamp direction must be finite and non-zero");
      d /= n;
    }
    Group g;
    for (const Eigen::Vector3d& d : dirs) {
      g.x.push_back(d.x());
      g.y.push_back(d.y());
      g.z.push_back(d.z());
    }
    g.tree = std::make_unique<ulr_detail::DirectionTree>(dirs);
    g.directions = std::move(dirs);
    groups_.push_back(std::move(g));
  }
  for (int g : group_of_view_) CHECK(g >= 0 && g < int(groups_.size()));
}

LampSet::~LampSet() = default;
LampSet::LampSet(LampSet&&) noexcept = default;
LampSet& LampSet::operator=(LampSet&&) noexcept = default;

LampSet LampSet::FromRig(const Rig& rig, const Eigen::Vector3d& centre, BlendOptions options) {
  const int cams = int(rig.cameras.size());
  std::vector<std::vector<Eigen::Vector3d>> groups(rig.turntable.steps);
  std::vector<int> group_of_view(rig.NumViews());
  for (int s = 0; s < rig.turntable.steps; ++s) {
    for (int a = 0; a < rig.NumArmPositions(); ++a) {
      for (int j = 0; j < int(rig.lamps.size()); ++j) {
        groups[s].push_back(rig.LampPositionInAcq(j, a, s) - centre);
      }
    }
    for (int c = 0; c < cams; ++c) group_of_view[s * cams + c] = s;
  }
  return LampSet(std::move(groups), std::move(group_of_view), options);
}

LampSet LampSet::FromCalibratedRig(const CalibratedRig& rig, const Eigen::Vector3d& centre,
                                   BlendOptions options) {
  std::vector<std::vector<Eigen::Vector3d>> groups(rig.steps);
  std::vector<int> group_of_view(rig.NumViews());
  for (int s = 0; s < rig.steps; ++s) {
    for (int d = 0; d < rig.NumLampDirections(); ++d) {
      const Eigen::Vector3d& l = rig.lamp_in_acq[s][d];
      groups[s].push_back(rig.lamp_model == LampModel::kNear ? Eigen::Vector3d(l - centre) : l);
    }
    for (int c = 0; c < rig.NumCameras(); ++c) group_of_view[rig.ViewIndex(c, s)] = s;
  }
  return LampSet(std::move(groups), std::move(group_of_view), options);
}

void LampSet::ScanAndFinish(const Group& g, const Eigen::Vector3d& l, int k, BlendList* out,
                            BlendStats* stats) const {
  ulr_detail::TopList top;
  top.Reset(k + 1);
  for (int j = 0; j < int(g.directions.size()); ++j) {
    top.Insert(ulr_detail::Angle(g.directions[j], l), j);
  }
  stats->Count(ulr_detail::Finish(top, k, options_, out));
}

namespace {

// The m-th largest distinct value of x[0, n) (x has room for n rounded up to 4) by m
// branch-free passes of "the largest below the previous one". With ties it is at most the m-th
// largest value, so a cut at it only lets more through; -inf with fewer than m distinct values.
double MthLargest(double* x, int n, int m) {
  constexpr double kNone = -std::numeric_limits<double>::infinity();
  const int n4 = (n + 3) & ~3;
  for (int j = n; j < n4; ++j) x[j] = kNone;
  double prev = std::numeric_limits<double>::infinity(), mth = kNone;
  for (int pass = 0; pass < m; ++pass) {
    double b0 = kNone, b1 = kNone, b2 = kNone, b3 = kNone;
    for (int j = 0; j < n4; j += 4) {
      b0 = std::max(b0, x[j] < prev ? x[j] : kNone);
      b1 = std::max(b1, x[j + 1] < prev ? x[j + 1] : kNone);
      b2 = std::max(b2, x[j + 2] < prev ? x[j + 2] : kNone);
      b3 = std::max(b3, x[j + 3] < prev ? x[j + 3] : kNone);
    }
    mth = std::max(std::max(b0, b1), std::max(b2, b3));
    if (mth == kNone) break;
    prev = mth;
  }
  return mth;
}

}  // namespace

void LampSet::ScanBest(const Group& g, const Eigen::Vector3d& l, int k,
                       ulr_detail::TopList* top) const {
  const int n = int(g.directions.size());
  const int m = std::min(n, k + 1);
  top->Reset(k + 1);
  std::array<double, kMaxLampScan> dot;
  const double lx = l.x(), ly = l.y(), lz = l.z();
  for (int j = 0; j < n; ++j) dot[j] = g.x[j] * lx + g.y[j] * ly + g.z[j] * lz;
  const double cut = MthLargest(dot.data(), n, m) - 1e-9;
  for (int j = 0; j < n; ++j) {
    if (dot[j] >= cut) top->Insert(ulr_detail::Angle(g.directions[j], l), j);
  }
}

int LampSet::GroupCandidates(int group, const Eigen::Vector3d& q0, int k, double eps, int capacity,
                             int32_t* out) const {
  k = std::clamp(k, 1, kMaxBlend);
  CHECK(group >= 0 && group < NumGroups());
  const Group& g = groups_[group];
  const int n = int(g.directions.size());
  if (n > kMaxLampScan) return -1;
  if (n <= k + 1) {
    if (n > capacity) return -1;
    for (int j = 0; j < n; ++j) out[j] = j;
    return n;
  }
  // θ_m from the (k+1)-th largest dot product, an upper bound (ties only lower it).
  std::array<double, kMaxLampScan> dot;
  const double lx = q0.x(), ly = q0.y(), lz = q0.z();
  for (int j = 0; j < n; ++j) dot[j] = g.x[j] * lx + g.y[j] * ly + g.z[j] * lz;
  const double c_m = MthLargest(dot.data(), n, k + 1);
  const double theta_m = c_m == -std::numeric_limits<double>::infinity()
                             ? std::numbers::pi
                             : std::acos(std::clamp(c_m, -1.0, 1.0));
  const double reach = theta_m + 2 * eps + 1e-7;
  if (reach >= std::numbers::pi) {
    if (n > capacity) return -1;
    for (int j = 0; j < n; ++j) out[j] = j;
    return n;
  }
  const double cut = std::cos(reach) - 1e-9;
  int count = 0;
  for (int j = 0; j < n; ++j) {
    if (dot[j] >= cut) {
      if (count == capacity) return -1;
      out[count++] = j;
    }
  }
  return count;
}

void LampSet::BlendAmong(int view, Eigen::Vector3d l, int k, const int32_t* candidates, int count,
                         BlendList* out, BlendStats* stats) const {
  k = std::clamp(k, 1, kMaxBlend);
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  if (ulr_detail::Sanitize(Eigen::Vector3d::Zero(), &origin, &l)) ++stats->invalid_input;
  const Group& g = groups_[group_of_view_[view]];
  ulr_detail::TopList top;
  top.Reset(k + 1);
  // As ScanBest: the angle (atan2) only for candidates whose dot product is within 1e-9 of the
  // (k+1)-th largest; the others cannot be among the k+1 best (the angle falls as the dot
  // product rises, and 1e-9 is far beyond either formula's rounding).
  const int m = std::min(count, k + 1);
  if (count > m && count <= kMaxLampScan) {
    std::array<double, kMaxLampScan> dot;
    const double lx = l.x(), ly = l.y(), lz = l.z();
    for (int c = 0; c < count; ++c) {
      const int j = candidates[c];
      dot[c] = g.x[j] * lx + g.y[j] * ly + g.z[j] * lz;
    }
    // The m-th largest dot product: by insertion into the m largest for a short list (a lamp
    // cell's), else MthLargest (which pads dot past count and leaves dot[0, count) as it is).
    double cut;
    if (count <= 16) {
      std::array<double, kMaxBlend + 1> top_dot;
      int size = 0;
      for (int c = 0; c < count; ++c) {
        const double d = dot[c];
        if (size == m && !(d > top_dot[m - 1])) continue;
        int j = size < m ? size++ : m - 1;
        while (j > 0 && top_dot[j - 1] < d) {
          top_dot[j] = top_dot[j - 1];
          --j;
        }
        top_dot[j] = d;
      }
      cut = top_dot[m - 1] - 1e-9;
    } else {
      cut = MthLargest(dot.data(), count, m) - 1e-9;
    }
    for (int c = 0; c < count; ++c)
      if (dot[c] >= cut)
        top.Insert(ulr_detail::Angle(g.directions[candidates[c]], l), candidates[c]);
  } else {
    for (int c = 0; c < count; ++c) {
      const int j = candidates[c];
      top.Insert(ulr_detail::Angle(g.directions[j], l), j);
    }
  }
  CHECK(top.size > 0);
  stats->Count(ulr_detail::Finish(top, k, options_, out));
}

void LampSet::BlendBruteForce(int view, Eigen::Vector3d l, int k, BlendList* out,
                              BlendStats* stats) const {
  k = std::clamp(k, 1, kMaxBlend);
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  if (ulr_detail::Sanitize(Eigen::Vector3d::Zero(), &origin, &l)) ++stats->invalid_input;
  ScanAndFinish(groups_[group_of_view_[view]], l, k, out, stats);
}

void LampSet::Blend(int view, Eigen::Vector3d l, int k, BlendList* out, BlendStats* stats) const {
  k = std::clamp(k, 1, kMaxBlend);
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  if (ulr_detail::Sanitize(Eigen::Vector3d::Zero(), &origin, &l)) ++stats->invalid_input;
  const Group& g = groups_[group_of_view_[view]];
  if (int(g.directions.size()) <= options_.lamp_scan_max) {
    ulr_detail::TopList top;
    ScanBest(g, l, k, &top);
    stats->Count(ulr_detail::Finish(top, k, options_, out));
    return;
  }
  // Lamps are at infinity: the penalty is the angle to the indexed direction itself, δ = 0 up to
  // the rounding of the two angle formulas.
  auto penalty = [&](int j, double) { return ulr_detail::Angle(g.directions[j], l); };
  auto valid = [](int) { return true; };
  ulr_detail::TopList top;
  if (ulr_detail::IndexedBest(*g.tree, int(g.directions.size()), l, k, k + 5, 1e-12, penalty, valid,
                              &top)) {
    stats->Count(ulr_detail::Finish(top, k, options_, out));
    return;
  }
  ++stats->exhaustive;
  ScanAndFinish(g, l, k, out, stats);
}

// ---- lamp cells ----

Eigen::Vector3d LampCells::CellPoint(int face, double a, double b) {
  const int axis = face >> 1;
  Eigen::Vector3d d;
  d[axis] = (face & 1) ? -1.0 : 1.0;
  d[(axis + 1) % 3] = a;
  d[(axis + 2) % 3] = b;
  return d.normalized();
}

int LampCells::CellOf(const Eigen::Vector3d& q, int n) {
  const double ax = std::abs(q.x()), ay = std::abs(q.y()), az = std::abs(q.z());
  const int axis = ax >= ay && ax >= az ? 0 : (ay >= az ? 1 : 2);
  const double major = q[axis];
  const int face = 2 * axis + (major < 0 ? 1 : 0);
  const double inv = 1.0 / std::abs(major);
  auto index = [&](double c) {
    const double t = (c * inv + 1.0) * 0.5 * n;
    if (!(t > 0)) return 0;  // also NaN (a zero or non-finite q)
    return t >= n ? n - 1 : int(t);
  };
  const int col = index(q[(axis + 1) % 3]), row = index(q[(axis + 2) % 3]);
  return (face * n + row) * n + col;
}

struct LampCells::Cell {
  std::atomic<uint8_t> state{0};  // kEmpty, kFilling, kReady, kNone
  uint8_t count = 0;
  std::array<uint16_t, kCapacity> lamps{};
};

namespace {
enum : uint8_t { kEmpty = 0, kFilling = 1, kReady = 2, kNone = 3 };
}  // namespace

LampCells::LampCells(const LampSet& lamps, int k, int face_cells)
    : lamps_(&lamps),
      k_(std::clamp(k, 1, kMaxBlend)),
      n_(face_cells),
      cells_per_group_(6 * int64_t(face_cells) * face_cells) {
  CHECK(n_ >= 1 && n_ <= 1024);
  cells_ = std::make_unique<Cell[]>(size_t(lamps.NumGroups() * cells_per_group_));
}

LampCells::~LampCells() = default;

void LampCells::Blend(int view, const Eigen::Vector3d& q, BlendList* out, BlendStats* stats) const {
  const int group = lamps_->GroupOfView(view);
  const int cell = CellOf(q, n_);
  Cell& c = cells_[size_t(group * cells_per_group_ + cell)];
  uint8_t state = c.state.load(std::memory_order_acquire);
  if (state == kEmpty &&
      c.state.compare_exchange_strong(state, kFilling, std::memory_order_acq_rel)) {
    // The cell's centre and angular radius (its largest angle to a corner).
    const int face = cell / (n_ * n_), row = cell / n_ % n_, col = cell % n_;
    const double a0 = -1 + 2.0 * col / n_, a1 = -1 + 2.0 * (col + 1) / n_;
    const double b0 = -1 + 2.0 * row / n_, b1 = -1 + 2.0 * (row + 1) / n_;
    const Eigen::Vector3d centre = CellPoint(face, 0.5 * (a0 + a1), 0.5 * (b0 + b1));
    double radius = 0;
    for (double a : {a0, a1})
      for (double b : {b0, b1})
        radius = std::max(radius, ulr_detail::Angle(CellPoint(face, a, b), centre));
    std::array<int32_t, kCapacity> found;
    const int count = lamps_->GroupCandidates(group, centre, k_, radius, kCapacity, found.data());
    if (count > 0) {
      c.count = uint8_t(count);
      for (int j = 0; j < count; ++j) c.lamps[j] = uint16_t(found[j]);
    }
    state = count > 0 ? kReady : kNone;
    c.state.store(state, std::memory_order_release);
  }
  if (state == kReady) {
    std::array<int32_t, kCapacity> list;
    for (int j = 0; j < c.count; ++j) list[j] = c.lamps[j];
    lamps_->BlendAmong(view, q, k_, list.data(), c.count, out, stats);
    return;
  }
  lamps_->Blend(view, q, k_, out, stats);  // being filled by another thread, or too many
}

int64_t LampCells::FilledCells() const {
  int64_t n = 0;
  for (int64_t i = 0; i < lamps_->NumGroups() * cells_per_group_; ++i) {
    const uint8_t s = cells_[size_t(i)].state.load(std::memory_order_acquire);
    n += s == kReady || s == kNone;
  }
  return n;
}

int64_t LampCells::CellsWithCandidates() const {
  int64_t n = 0;
  for (int64_t i = 0; i < lamps_->NumGroups() * cells_per_group_; ++i)
    n += cells_[size_t(i)].state.load(std::memory_order_acquire) == kReady;
  return n;
}

}  // namespace srf::render
