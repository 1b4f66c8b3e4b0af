#pragma once
// Unstructured lumigraph blending (Buehler et al. 2001, "Unstructured Lumigraph Rendering",
// section 4) over the captured views and over each view's lamps (paper section V-B). A query comes
// from the impostor (render/impostor.h) already in the acquisition frame: the rest position p0 and
// the mapped directions L v*, L l*.
//
// Views. The penalty of view i at p0 for the desired unit direction v is
//   p_i = angle(c_i − p0, v) + α · max(0, ρ_i / ρ − 1),   ρ_i = |c_i − p0| / f_i,
// Buehler's angular penalty plus his resolution penalty in relative form: ρ_i is the
// footprint of one pixel of view i at p0 (metres per pixel, f_i the focal length in pixels) and
// ρ the footprint the output wants (0: no resolution term). Views that do not see p0 are out.
// With k wanted, the threshold t is the (k+1)-th smallest penalty and the k best get
//   w_i = 1 − p_i / t, normalised to sum 1 (Buehler section 4, "k nearest").
// Weights. That linear weight leaves the neighbours of a captured direction a share even at it
// (with k = 4 lamps on a ring of spacing s and t ≈ 1.4 s, each neighbour keeps about 0.3 against
// the nearest's 1): only the exact fall-back below returns the capture. BlendWeights::
// kInterpolating divides by the penalty, w̃_i = (1 − p_i / t) / p_i: the nearest's share tends
// to 1 as its penalty tends to 0, so the blend interpolates the captures, and every weight still
// falls to 0 at the threshold, so a candidate enters and leaves the blend without a jump. The
// renderer measures both (srf bench --suite render: the wave, novel-view and sweep figures).
// Lamps are cameras at infinity (paper V-B): p_j = angle(d_j, l) with d_j the unit direction from
// the object centre to lamp j at the view's table step and arm position; no visibility test
// (shadows are in the images). Same weighting and fall-backs.
//
// Lamp search. A view has a few dozen lamps (60 on the reference rig), too few for a tree to pay:
// a group of at most BlendOptions::lamp_scan_max lamps is scanned with one dot product per lamp
// (c_j = d_j · l, vectorised over the group's coordinates), and only the lamps within 1e-9 of the
// (k+1)-th largest c_j get the atan2 angle. That is exact against the brute force: with unit
// vectors |dθ| ≥ |dc|, so a lamp whose c_j is more than 1e-9 below k+1 others has an angle more
// than 1e-9 above theirs, beyond the rounding of both formulas (~1e-15), and cannot be among the
// k+1 best. Larger groups go through the k-d tree as the views do.
//
// Fall-backs, applied in this order and counted in BlendStats:
//   exact      the best penalty is ≤ exact_epsilon (1e-9 rad by default: the atan2 angle of two
//              parallel vectors is ~1e-16, any rig's spacing is > 1e-3): that view alone, weight 1.
//              Without it a query along a captured view would still blend in its neighbours.
//   few_valid  only n ≤ k valid candidates: t = p_max (1 + threshold_margin) + exact_epsilon, so
//              the worst valid one keeps a weight of about margin / (1 + margin) > 0.
//   uniform    the weight sum is zero (all k best tie at the threshold, e.g. coincident views
//              with k = 1, or t = 0): uniform weights over the k best.
//   relaxed    no view sees p0 at the strict test: the lowest-penalty view that sees it at the
//              caller's relaxed test, alone.
//   nearest    none at the relaxed test either: the lowest-penalty view regardless, alone.
//   invalid    v (or l) is zero or not finite: replaced by the direction from the object centre to
//              p0 (the view looking straight at it), or +z when p0 is the centre; a non-finite p0
//              is replaced by the object centre. The result is then well defined, never NaN.
// Ties in penalty are broken by the lower index, so the result is a total order's k+1 smallest
// and the same whatever order views are visited in: the indexed search equals the brute force
// bit for bit.
//
// Index: a k-d tree (nanoflann) over the unit directions u_i from the object centre o to the
// camera centres, not the rig's camera × step grid: calibration moves cameras and
// step angles off the nominal grid, and the tree needs no assumption about where they are. The
// penalty uses the direction from p0, not o; with r = |p0 − o| and d_min the nearest camera's
// distance from o, angle(c_i − p0, u_i) ≤ asin(r / d_min) =: δ (the sine rule in the triangle
// o, p0, c_i). So with θ_i = angle(u_i, v), penalty_i ≥ θ_i − δ (the resolution term is ≥ 0).
// A k-nearest search over the u_i finds k+1 valid views (growing ×4 while many are occluded),
// whose (k+1)-th penalty T bounds the answer; if the nearest direction not gathered is already
// beyond T + δ the search is complete, else a radius search gathers every view with θ_i < T + δ,
// a superset of those that could beat T (ulr_detail::IndexedBest). Past kMaxCandidates, or r ≥
// d_min, it scans all views (counted as exhaustive). The visibility test is only asked about
// candidates.
//
// No allocation per query: results are a fixed-capacity BlendList, the candidates live on the
// stack. The set is immutable after construction, so queries may run on many threads at once.
//
//   ViewSet views = ViewSet::FromRig(rig);
//   LampSet lamps = LampSet::FromRig(rig, views.ObjectCentre());
//   BlendList vb, lb;
//   views.Blend(p0, L * v_obj, 4, [&](int view, bool relaxed) { return Sees(view, p0, relaxed); },
//               &vb, &stats);
//   for (int e = 0; e < vb.size; ++e) lamps.Blend(vb[e].index, L * l_obj, 3, &lb, &lamp_stats);

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <numbers>
#include <vector>

#include <Eigen/Core>

#include "core/calibrated_rig.h"
#include "core/enum_names.h"
#include "core/rig.h"

namespace srf::render {

// The most views or lamps one blend can return (k ≤ kMaxBlend).
inline constexpr int kMaxBlend = 16;
// Candidates the indexed search gathers before it falls back to scanning all.
inline constexpr int kMaxCandidates = 128;
// The largest lamp group BlendOptions::lamp_scan_max may ask to scan.
inline constexpr int kMaxLampScan = 1024;

enum class BlendPath : uint8_t { kRegular, kExact, kFewValid, kUniform, kRelaxed, kNearest };

struct BlendEntry {
  int32_t index = -1;  // into the ViewSet, or into the view's lamp group
  double weight = 0;
};

// The blend of one query: entries with weight > 0, in order of increasing penalty, sum 1.
struct BlendList {
  std::array<BlendEntry, kMaxBlend> entries;
  int size = 0;
  BlendPath path = BlendPath::kRegular;
  const BlendEntry& operator[](int i) const { return entries[i]; }
};

// How many queries took each path (every fall-back taken is counted and reported).
struct BlendStats {
  int64_t queries = 0;
  int64_t regular = 0;
  int64_t exact = 0;
  int64_t few_valid = 0;
  int64_t uniform = 0;
  int64_t relaxed = 0;
  int64_t nearest = 0;
  int64_t invalid_input = 0;  // a zero or non-finite direction, or a non-finite p0
  int64_t exhaustive = 0;     // the indexed search scanned all
  void Count(BlendPath path);
  BlendStats& operator+=(const BlendStats& o);
};

// The weight of a candidate below the threshold t (section comment above, "Weights").
enum class BlendWeights {
  kLinear,         // Buehler's w̃ = 1 − p / t
  kInterpolating,  // w̃ = (1 − p / t) / p
};
inline constexpr EnumName<BlendWeights> kBlendWeightsNames[] = {
    {BlendWeights::kLinear, "linear", "Buehler's 1 - p/t"},
    {BlendWeights::kInterpolating, "interpolating", "(1 - p/t)/p"}};
constexpr std::span<const EnumName<BlendWeights>> NamesOf(BlendWeights) {
  return kBlendWeightsNames;
}

struct BlendOptions {
  BlendWeights weights = BlendWeights::kLinear;
  double alpha = 0.05;             // α: radians of penalty per unit of relative footprint excess
  double exact_epsilon = 1e-9;     // radians
  double threshold_margin = 0.25;  // few_valid: t = p_max (1 + margin) + exact_epsilon
  int lamp_scan_max = 256;  // lamp groups up to this size (≤ kMaxLampScan) scanned, larger indexed
};

struct CapturedView {
  int32_t id = 0;                 // the caller's view id (FromRig: step · cameras + camera)
  Eigen::Vector3d centre_in_acq;  // camera centre, metres
  double focal_px = 1;            // (fx + fy) / 2
};

// Every view sees every point (tests, and the lamp-free case).
struct AllVisible {
  bool operator()(int, bool) const { return true; }
};

namespace ulr_detail {

class DirectionTree;  // a nanoflann k-d tree over unit vectors (ulr.cc)

// The n smallest (penalty, index) pairs seen so far, ascending in that lexicographic order.
struct TopList {
  int capacity = 0;
  int size = 0;
  std::array<double, kMaxBlend + 1> penalty;
  std::array<int32_t, kMaxBlend + 1> index;
  void Reset(int n) {
    capacity = n;
    size = 0;
  }
  // The penalty an item must not exceed to enter: the last one's when full, else +inf.
  double Bound() const {
    return size == capacity ? penalty[size - 1] : std::numeric_limits<double>::infinity();
  }
  void Insert(double p, int32_t i) {
    if (size == capacity &&
        !(p < penalty[size - 1] || (p == penalty[size - 1] && i < index[size - 1]))) {
      return;
    }
    int j = size < capacity ? size++ : size - 1;
    while (j > 0 && (p < penalty[j - 1] || (p == penalty[j - 1] && i < index[j - 1]))) {
      penalty[j] = penalty[j - 1];
      index[j] = index[j - 1];
      --j;
    }
    penalty[j] = p;
    index[j] = i;
  }
};

// atan2(y, x) for y ≥ 0, in [0, π], within 3 units in the last place of std::atan2 and about
// half its time (tests/render/ulr_test.cc, bench/render_bench.cc BM_Atan2): the angle
// queries make millions of them a frame. With n ≤ d the smaller and larger of y and |x|,
// atan(n / d) = j π/8 + atan u with u = (n − T d) / (d + T n), T = tan(j π/8) and j ∈ {0, 1, 2}
// the nearest multiple (n / d against tan π/16 and tan 3π/16), so |u| ≤ tan π/16 ≈ 0.199 and the
// odd Taylor series through u^21 leaves a remainder below u^23 / 23 < 2e-17 |u|. One division, no
// branch on the data; zeros, infinities and NaN go to std::atan2.
inline double Atan2NonNegative(double y, double x) {
  constexpr double kPi = std::numbers::pi;
  const double ax = std::abs(x);
  const double n = std::min(y, ax), d = std::max(y, ax);
  if (!(d > 0) || !std::isfinite(d) || !std::isfinite(x)) return std::atan2(y, x);
  const int j = int(n > 0.19891236737965800691 * d) + int(n > 0.66817863791929891999 * d);
  static constexpr double kTan[3] = {0.0, 0.41421356237309504880, 1.0};
  const double t = kTan[j];
  const double u = (n - t * d) / (d + t * n);
  const double z = u * u;
  // atan u = u + u z s, s = Σ_{i=1..10} c_i z^(i−1) with c_i = (−1)^i / (2i + 1), by Estrin's
  // scheme (pairs, then pairs of pairs: a short dependency chain, written out as -O2 does not
  // unroll a loop).
  constexpr double c1 = -1.0 / 3, c2 = 1.0 / 5, c3 = -1.0 / 7, c4 = 1.0 / 9, c5 = -1.0 / 11;
  constexpr double c6 = 1.0 / 13, c7 = -1.0 / 15, c8 = 1.0 / 17, c9 = -1.0 / 19, c10 = 1.0 / 21;
  const double z2 = z * z, z4 = z2 * z2, z8 = z4 * z4;
  const double s = ((c1 + c2 * z) + (c3 + c4 * z) * z2) +
                   ((c5 + c6 * z) + (c7 + c8 * z) * z2) * z4 + (c9 + c10 * z) * z8;
  const double a = j * (kPi / 8) + (u + u * z * s);
  // atan(y / |x|): a, or π/2 − a when y > |x|; then π minus that for x < 0. Selected by tables.
  static constexpr double kSign[2] = {1.0, -1.0}, kHalf[2] = {0.0, kPi / 2}, kFull[2] = {0.0, kPi};
  const int swap = int(y > ax), left = int(x < 0);
  const double r = kSign[swap] * a + kHalf[swap];
  return kSign[left] * r + kFull[left];
}

// Angle between a (any length) and unit b, in [0, π]; 0 for a = 0. atan2 of |a×b| and a·b is
// accurate near 0 and π, where acos of the normalised dot product loses half the digits.
inline double Angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return Atan2NonNegative(a.cross(b).norm(), a.dot(b));
}

// Weights from the k+1 (or fewer, when few_valid) best in `top`; top.size ≥ 1.
BlendPath Finish(const TopList& top, int k, const BlendOptions& options, BlendList* out);
// A single entry of weight 1.
void Single(int32_t index, BlendPath path, BlendList* out);
// Replaces a zero or non-finite direction (see the header comment); true when it did.
bool Sanitize(const Eigen::Vector3d& centre, Eigen::Vector3d* p0, Eigen::Vector3d* dir);
// The indices of the `count` unit directions nearest to `dir`, ascending by squared chord
// distance; returns how many were found.
int Nearest(const DirectionTree& tree, const Eigen::Vector3d& dir, int count, uint32_t* indices,
            double* chord2);
// The directions with squared chord distance to `dir` below `radius2`, unordered, at most
// `capacity`; returns how many, or -1 when there are more.
int Within(const DirectionTree& tree, const Eigen::Vector3d& dir, double radius2, int capacity,
           uint32_t* indices, double* chord2);

// The k+1 best valid candidates of an indexed set of n directions, into `top`, or false when the
// search gave up (more than kMaxCandidates needed). penalty(j, bound) is item j's penalty, or any
// value above `bound` when the item's penalty is certainly above it (an item above the bound
// cannot enter the list, so its exact penalty is not needed). Every item j satisfies
//   penalty(j) ≥ angle(u_j, dir) − delta,
// so, once k+1 valid ones are known with the (k+1)-th penalty T, every item that could beat T
// lies within the angle T + delta of dir: a k-nearest search (of `first` directions, growing)
// finds T, and a radius search the rest unless the k nearest already reach past T + delta.
// The 1e-12 covers the rounding between the chord distances of the tree and the atan2 angles.
template <class Penalty, class Valid>
bool IndexedBest(const DirectionTree& tree, int n, const Eigen::Vector3d& dir, int k, int first,
                 double delta, Penalty& penalty, Valid& valid, TopList* top) {
  if (k < 1 || k > kMaxBlend) return false;
  std::array<uint32_t, kMaxCandidates> idx, idx2;
  std::array<double, kMaxCandidates> chord2, chord2b;
  int got = 0;
  // Stage 1: nearest directions until k+1 valid ones are in (×4 while many are occluded).
  for (int count = std::min(n, first);; count = std::min(n, 4 * count)) {
    if (count > kMaxCandidates) return false;
    got = Nearest(tree, dir, count, idx.data(), chord2.data());
    top->Reset(k + 1);
    for (int j = 0; j < got; ++j) {
      if (valid(int(idx[j]))) top->Insert(penalty(int(idx[j]), top->Bound()), int32_t(idx[j]));
    }
    if (got == n) return true;  // all seen
    if (top->size == k + 1) break;
  }
  // Done when the nearest unseen direction (angle ≥ θ_last, chord c = 2 sin(θ/2)) cannot beat T.
  const double theta_last = 2 * std::asin(std::min(1.0, std::sqrt(chord2[got - 1]) / 2));
  if (theta_last - delta > top->penalty[k] + 1e-12) return true;
  // Stage 2: everything within T + delta. The `got` nearest are all those with chord² below the
  // last one's; only ties with it need a membership test.
  const double rho = top->penalty[k] + delta + 1e-12;
  if (rho >= std::numbers::pi) return false;
  const double c = 2 * std::sin(rho / 2);
  const int more =
      Within(tree, dir, c * c * (1 + 1e-12) + 1e-300, kMaxCandidates, idx2.data(), chord2b.data());
  if (more < 0) return false;
  const double last = chord2[got - 1];
  for (int m = 0; m < more; ++m) {
    if (chord2b[m] < last) continue;
    if (chord2b[m] == last &&
        std::find(idx.begin(), idx.begin() + got, idx2[m]) != idx.begin() + got) {
      continue;
    }
    if (valid(int(idx2[m]))) top->Insert(penalty(int(idx2[m]), top->Bound()), int32_t(idx2[m]));
  }
  return true;
}

}  // namespace ulr_detail

class ViewSet {
 public:
  // centre: the object centre o of the index (any point works; near the object is fastest).
  ViewSet(std::vector<CapturedView> views, const Eigen::Vector3d& centre,
          BlendOptions options = {});
  ~ViewSet();
  ViewSet(ViewSet&&) noexcept;
  ViewSet& operator=(ViewSet&&) noexcept;

  // The nominal views of a rig, index = id = step · cameras + camera (capture order:
  // all cameras fire at each step), centred at the point nearest to all optical axes.
  static ViewSet FromRig(const Rig& rig, BlendOptions options = {});
  // The calibrated views (calib/rig.json), index = id = view index of the rig, centred at
  // `centre` (the renderer passes the surfels' centroid).
  static ViewSet FromCalibratedRig(const CalibratedRig& rig, const Eigen::Vector3d& centre,
                                   BlendOptions options = {});

  int size() const { return int(views_.size()); }
  const CapturedView& view(int index) const { return views_[index]; }
  const Eigen::Vector3d& ObjectCentre() const { return centre_; }
  const BlendOptions& options() const { return options_; }

  double Penalty(int i, const Eigen::Vector3d& p0, const Eigen::Vector3d& v,
                 double footprint_m) const {
    const Eigen::Vector3d a = views_[i].centre_in_acq - p0;
    double p = ulr_detail::Angle(a, v);
    if (footprint_m > 0) {
      p += options_.alpha * std::max(0.0, a.norm() / views_[i].focal_px / footprint_m - 1.0);
    }
    return p;
  }

  // The k best views (1 ≤ k ≤ kMaxBlend, clamped) for p0 and unit v, through the index.
  // visible(index, relaxed) says whether view `index` sees p0 (the caller binds p0).
  template <class Visible>
  void Blend(Eigen::Vector3d p0, Eigen::Vector3d v, int k, Visible&& visible, BlendList* out,
             BlendStats* stats, double footprint_m = 0) const;
  // The same by scanning every view: the reference for tests and the benchmark.
  template <class Visible>
  void BlendBruteForce(Eigen::Vector3d p0, Eigen::Vector3d v, int k, Visible&& visible,
                       BlendList* out, BlendStats* stats, double footprint_m = 0) const;

 private:
  template <class Visible>
  void ScanAndFinish(const Eigen::Vector3d& p0, const Eigen::Vector3d& v, int k, Visible& visible,
                     double footprint_m, BlendList* out, BlendStats* stats) const;

  std::vector<CapturedView> views_;
  Eigen::Vector3d centre_;
  double min_distance_ = 0;  // d_min: the nearest camera centre's distance from centre_
  BlendOptions options_;
  std::unique_ptr<ulr_detail::DirectionTree> tree_;
};

// The lamp directions of each view, grouped: the views of one table step share the lamps' acq
// directions (the arm and the table move, the cameras do not move the lamps).
class LampSet {
 public:
  // directions[g][j]: unit direction to lamp j in group g; group_of_view[view index] = g.
  LampSet(std::vector<std::vector<Eigen::Vector3d>> directions, std::vector<int> group_of_view,
          BlendOptions options = {});
  ~LampSet();
  LampSet(LampSet&&) noexcept;
  LampSet& operator=(LampSet&&) noexcept;

  // Lamp index = arm_position · lamps + lamp (capture order); one group per table
  // step; direction from `centre` to Rig::LampPositionInAcq. Views as in ViewSet::FromRig.
  static LampSet FromRig(const Rig& rig, const Eigen::Vector3d& centre, BlendOptions options = {});
  // The calibrated lamps: one group per table step, lamp index d = arm_position · L + lamp;
  // near lamps by their direction from `centre`, distant lamps by their stored direction.
  static LampSet FromCalibratedRig(const CalibratedRig& rig, const Eigen::Vector3d& centre,
                                   BlendOptions options = {});

  int NumGroups() const { return int(groups_.size()); }
  int NumLamps(int view) const { return int(groups_[group_of_view_[view]].directions.size()); }
  const Eigen::Vector3d& Direction(int view, int lamp) const {
    return groups_[group_of_view_[view]].directions[lamp];
  }

  // The k best lamps of view `view` for the unit light direction l in acq, through the index.
  void Blend(int view, Eigen::Vector3d l, int k, BlendList* out, BlendStats* stats) const;

  // Reuse over nearby queries (LampCells). GroupCandidates() writes the lamps of lamp group
  // `group` (0 ≤ group < NumGroups()) that can be among the k+1 best for any unit direction within
  // the angle eps of the unit q0: with θ_m the (k+1)-th smallest angle at q0, those with angle ≤
  // θ_m + 2 eps (+1e-7 for rounding), since each angle moves by at most eps. It returns their
  // count, or -1 when there are more than `capacity` or the group has more than kMaxLampScan lamps.
  // BlendAmong() for a view of that group over such a list then equals Blend() for any l within eps
  // of q0: the k+1 best are among the candidates, and their penalties are the same atan2 angles.
  int GroupCandidates(int group, const Eigen::Vector3d& q0, int k, double eps, int capacity,
                      int32_t* out) const;
  void BlendAmong(int view, Eigen::Vector3d l, int k, const int32_t* candidates, int count,
                  BlendList* out, BlendStats* stats) const;
  int GroupOfView(int view) const { return group_of_view_[view]; }
  void BlendBruteForce(int view, Eigen::Vector3d l, int k, BlendList* out, BlendStats* stats) const;

 private:
  struct Group {
    std::vector<Eigen::Vector3d> directions;
    std::vector<double> x, y, z;  // the directions' coordinates, for the dot-product scan
    std::unique_ptr<ulr_detail::DirectionTree> tree;
  };
  // The k+1 best lamps of a group of at most lamp_scan_max by the dot-product scan.
  void ScanBest(const Group& g, const Eigen::Vector3d& l, int k, ulr_detail::TopList* top) const;
  void ScanAndFinish(const Group& g, const Eigen::Vector3d& l, int k, BlendList* out,
                     BlendStats* stats) const;
  std::vector<Group> groups_;
  std::vector<int> group_of_view_;
  BlendOptions options_;
};

// The lamp candidates of every lamp group on a cube map of query directions: cell c of a group
// holds the lamps that can be among the k+1 best for any unit direction inside it
// (LampSet::GroupCandidates at the cell's centre, eps its angular radius). A cell is a square of
// a cube face, so on the sphere a quadrilateral of great-circle arcs; the angle from its centre
// is largest at a corner (on a short great-circle arc the angle to a fixed nearby point peaks at
// an end, and inside the cell at the boundary), so eps = the largest centre-to-corner angle.
// LampSet::BlendAmong over a cell's list therefore equals LampSet::Blend for every direction in
// the cell: a query costs a cell look-up instead of a candidate search, and the lists are short
// (cells a few degrees wide, lamps tens of degrees apart).
//
// A cell is filled on its first query (a frame touches a few per cent of them), under an atomic
// state: the thread that claims it fills it; a query meeting a cell another thread is filling,
// or one with more than kCapacity candidates, takes LampSet::Blend, which gives the same blend.
// Safe to query from many threads at once.
class LampCells {
 public:
  static constexpr int kCapacity = 12;
  // face_cells: cells along a cube face's side.
  LampCells(const LampSet& lamps, int k, int face_cells = 24);
  ~LampCells();

  int k() const { return k_; }
  // LampSet::Blend(view, q, k) through q's cell (q unit and finite).
  void Blend(int view, const Eigen::Vector3d& q, BlendList* out, BlendStats* stats) const;
  // Cube-map cell of a direction: face · n² + row · n + column (0 for a zero or non-finite q).
  static int CellOf(const Eigen::Vector3d& q, int n);
  // The unit direction of the point (a, b) ∈ [-1, 1]² of face f.
  static Eigen::Vector3d CellPoint(int face, double a, double b);
  // Cells filled so far, and those of them with candidates (the rest go to LampSet::Blend).
  int64_t FilledCells() const;
  int64_t CellsWithCandidates() const;

 private:
  struct Cell;
  const LampSet* lamps_;
  int k_ = 1, n_ = 24;
  int64_t cells_per_group_ = 0;
  std::unique_ptr<Cell[]> cells_;
};

// ---- implementation of the templates ----

template <class Visible>
void ViewSet::ScanAndFinish(const Eigen::Vector3d& p0, const Eigen::Vector3d& v, int k,
                            Visible& visible, double footprint_m, BlendList* out,
                            BlendStats* stats) const {
  ulr_detail::TopList top;
  top.Reset(k + 1);
  for (int i = 0; i < size(); ++i) {
    if (visible(i, false)) top.Insert(Penalty(i, p0, v, footprint_m), i);
  }
  BlendPath path;
  if (top.size > 0) {
    path = ulr_detail::Finish(top, k, options_, out);
  } else {
    // Every view occluded: the nearest at the relaxed test, then the nearest regardless.
    top.Reset(1);
    for (int i = 0; i < size(); ++i) {
      if (visible(i, true)) top.Insert(Penalty(i, p0, v, footprint_m), i);
    }
    path = BlendPath::kRelaxed;
    if (top.size == 0) {
      for (int i = 0; i < size(); ++i) top.Insert(Penalty(i, p0, v, footprint_m), i);
      path = BlendPath::kNearest;
    }
    ulr_detail::Single(top.index[0], path, out);
  }
  stats->Count(path);
}

template <class Visible>
void ViewSet::BlendBruteForce(Eigen::Vector3d p0, Eigen::Vector3d v, int k, Visible&& visible,
                              BlendList* out, BlendStats* stats, double footprint_m) const {
  k = std::clamp(k, 1, kMaxBlend);
  if (ulr_detail::Sanitize(centre_, &p0, &v)) ++stats->invalid_input;
  if (!(footprint_m > 0) || !std::isfinite(footprint_m)) footprint_m = 0;
  ScanAndFinish(p0, v, k, visible, footprint_m, out, stats);
}

template <class Visible>
void ViewSet::Blend(Eigen::Vector3d p0, Eigen::Vector3d v, int k, Visible&& visible, BlendList* out,
                    BlendStats* stats, double footprint_m) const {
  k = std::clamp(k, 1, kMaxBlend);
  if (ulr_detail::Sanitize(centre_, &p0, &v)) ++stats->invalid_input;
  if (!(footprint_m > 0) || !std::isfinite(footprint_m)) footprint_m = 0;
  const double r = (p0 - centre_).norm();
  if (r < min_distance_) {
    // δ bounds angle(c_i − p0, u_i) for every view (sine rule); 1e-12 for its rounding.
    const double delta = std::asin(r / min_distance_) + 1e-12;
    // The angle alone bounds the penalty from below (the resolution term is ≥ 0): a candidate
    // with cos angle(c_i − p0, v) below cos(bound) by more than rounding is out without its atan2.
    // cos(bound) is kept until the bound changes.
    double cos_bound = -2, cached_bound = std::numeric_limits<double>::quiet_NaN();
    auto penalty = [&](int i, double bound) {
      if (bound < std::numbers::pi) {
        if (bound != cached_bound) {
          cached_bound = bound;
          cos_bound = std::cos(bound);
        }
        const Eigen::Vector3d a = views_[i].centre_in_acq - p0;
        const double an = a.norm();
        if (a.dot(v) < (cos_bound - 1e-9) * an) return std::numeric_limits<double>::infinity();
      }
      return Penalty(i, p0, v, footprint_m);
    };
    auto valid = [&](int i) { return bool(visible(i, false)); };
    ulr_detail::TopList top;
    if (ulr_detail::IndexedBest(*tree_, size(), v, k, 2 * (k + 1) + 4, delta, penalty, valid,
                                &top) &&
        top.size > 0) {
      stats->Count(ulr_detail::Finish(top, k, options_, out));
      return;
    }
  }
  // Given up, or every view occluded (the fall-backs need all views at the relaxed test).
  ++stats->exhaustive;
  ScanAndFinish(p0, v, k, visible, footprint_m, out, stats);
}

}  // namespace srf::render
