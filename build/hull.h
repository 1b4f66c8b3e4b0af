#pragma once
// The visual hull by octree carving, and its surface.
//
// Each silhouette is turned into a signed distance sd(u) in pixels (negative inside the mask,
// the boundary half-way between an inside and an outside pixel centre; exact Euclidean distance
// transform, bilinear between pixel centres, stored in quarter pixels and saturated at 31.75 px
// in a crop around the mask). A cell of the octree (centre c, half-diagonal R) is tested against
// view v by projecting c to u and bounding the projection of its ball of radius R by a disc of
// radius r(c) (the pinhole's magnification at c's depth and field angle, times the largest
// stretch of the lens distortion over the image, plus margin_px). Then, conservatively:
//
//   sd(u) >= r   the whole cell projects outside the silhouette: v rejects it
//   sd(u) <= -r  the whole cell projects inside the silhouette: v keeps it wholly
//   otherwise    the projection touches the silhouette's edge: undecided
//
// A point outside the image is outside every silhouette; a cell reaching behind a camera is
// undecided. A cell is carved when more than `tolerance_views` views reject it (so one bad
// mask does not cut the object), interior when every view that does not reject it keeps it
// wholly, and otherwise split, down to `depth`, where undecided cells are kept. Hence every
// point that projects inside all silhouettes but at most M is inside the kept cells: the hull
// contains the object whenever the masks contain it.
//
// A view that keeps a cell wholly keeps its children, one that rejects it rejects them: a cell
// is tested only by the views its parent left undecided, so near the surface a cell meets only
// the few views whose silhouette edge it straddles.
//
// The views are streamed: each level is one pass over the views, in view order, and a pass
// holds one view's distance field. A view's verdict on a cell is found by descending the tree
// carved so far (the split cells of every level above, which the pass tests again where the
// parent left the view undecided), so no cell keeps a list of views and nothing held grows with
// the number of views but their cameras. The fields live in a temporary file
// (SilhouettesOnDisk) and are read back once per pass.
//
// The root cube: the region every camera sees (grid points in front of every camera, inside
// every image, above the table top z = floor_z) gives a box; a carving to depth 5 inside it
// gives the hull's bounding box, and the final carving runs in the cube around that. The
// effective resolution is 2^depth cells along the cube's side.
//
// Surface: the hull's implicit function, in metres,
//
//   phi(p) = max( the (M+1)-th largest over views of sd_v(u_v(p)) z_v(p) / f_v,
//                 floor_z - p.z,  distance outside the cube )
//
// (phi < 0 inside) is sampled at the corners of the finest undecided cells (over the views that
// left the cell undecided or rejected it: the others hold it inside, so they cannot change the
// sign; a corner shared by cells takes the largest of their values; one more pass over the
// views), and the surface is
// extracted by naive surface nets: one vertex per finest cell whose corners change sign, at the
// mean of its edges' zero crossings; one quad per sign-changing lattice edge, joining the four
// cells around it, split into two triangles, facing outwards. The mesh is closed.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>

#include "core/camera.h"
#include "core/geometry.h"

namespace srf {
class Progress;
}

namespace srf::build {

struct HullOptions {
  int depth = 8;            // octree depth of the finest cell: 2^depth cells per side
  int tolerance_views = 0;  // a cell survives when at most this many views reject it
  double margin_px = 1.0;   // added to every projected cell radius
  double floor_z = 0.0;     // the table top in acq (nothing below it is the object)
  template <typename V>
  void Visit(V&& v) {
    v("depth", depth, "hull: octree depth (2^depth cells along the hull's bounding cube)");
    v("tolerance_views", tolerance_views,
      "hull: a cell survives when at most this many views reject it");
    v("margin_px", margin_px, "hull: pixels added to every projected cell radius");
    v("floor_z", floor_z, "hull: height of the table top in the acq frame, metres");
  }
  std::string Check() const;
};

// One view's silhouette as the carving uses it.
class SilhouetteView {
 public:
  SilhouetteView() = default;
  // mask: CV_8UC1, non-zero inside, the camera's image size (CHECK).
  SilhouetteView(const CameraIntrinsics& camera, const Rigid3d& cam_from_acq, const cv::Mat& mask);

  // Signed distance in pixels at pixel coordinates (u, v), saturated at +-kSaturation.
  float SignedDistance(double u, double v) const;
  static constexpr float kSaturation = 31.75f;

  // The view's test of a ball: -1 rejects (outside), +1 keeps wholly (inside), 0 undecided.
  int ClassifyBall(const Eigen::Vector3d& c_in_acq, double radius, double margin_px) const;
  // sd at the projection of p, in metres at p's depth (sd * z / f); +1 behind the camera.
  double PointValue(const Eigen::Vector3d& p_in_acq) const;

  const CameraIntrinsics& camera() const { return camera_; }
  Eigen::Vector3d Centre() const { return -(r_.transpose() * t_); }  // in acq
  Eigen::Vector3d Axis() const { return r_.row(2).transpose(); }     // optical axis in acq
  // Projects p; false when behind the camera.
  bool Project(const Eigen::Vector3d& p_in_acq, Eigen::Vector2d* uv, double* z) const;

 private:
  CameraIntrinsics camera_;
  Eigen::Matrix3d r_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t_ = Eigen::Vector3d::Zero();
  double f_max_ = 0, stretch_ = 1;
  int x0_ = 0, y0_ = 0, w_ = 0, h_ = 0;  // the crop in pixel coordinates (may pass the edge)
  std::vector<int8_t> sd_;               // quarter pixels, row-major over the crop

  friend class SilhouettesOnDisk;
};

// The views as the carving and the surface read them: Field(v) one at a time, in view order, and
// Geometry(v) (camera and pose: Project, Centre, Axis) at any time.
class SilhouetteViews {
 public:
  virtual ~SilhouetteViews() = default;
  virtual int size() const = 0;
  // View v; its distance field may be missing (SignedDistance, ClassifyBall and PointValue are
  // not to be called on it).
  virtual const SilhouetteView& Geometry(int v) const = 0;
  // View v whole. `scratch` may be used to hold it: the reference lasts until scratch's next use.
  virtual const SilhouetteView& Field(int v, SilhouetteView* scratch) const = 0;
};

// Views held in memory by the caller (tests, benchmarks, small rigs).
class SilhouettesInMemory final : public SilhouetteViews {
 public:
  explicit SilhouettesInMemory(const std::vector<SilhouetteView>& views) : views_(views) {}
  int size() const override { return int(views_.size()); }
  const SilhouetteView& Geometry(int v) const override { return views_[size_t(v)]; }
  const SilhouetteView& Field(int v, SilhouetteView*) const override { return views_[size_t(v)]; }

 private:
  const std::vector<SilhouetteView>& views_;
};

// Every view's distance field in an unnamed temporary file in `dir` (O_TMPFILE, or a file
// unlinked as soon as it is made: nothing is left behind, even by a killed process); Field(v)
// reads one view's back. Only the cameras stay in memory.
class SilhouettesOnDisk final : public SilhouetteViews {
 public:
  // make(v): view v's silhouette, called once per view, on several threads. RuntimeError when
  // the file cannot be made, written or read.
  SilhouettesOnDisk(int views, const std::function<SilhouetteView(int)>& make,
                    const std::filesystem::path& dir);
  ~SilhouettesOnDisk() override;
  SilhouettesOnDisk(const SilhouettesOnDisk&) = delete;
  SilhouettesOnDisk& operator=(const SilhouettesOnDisk&) = delete;

  int size() const override { return int(geometry_.size()); }
  const SilhouetteView& Geometry(int v) const override { return geometry_[size_t(v)]; }
  const SilhouetteView& Field(int v, SilhouetteView* scratch) const override;
  int64_t FileBytes() const { return bytes_; }

 private:
  std::vector<SilhouetteView> geometry_;  // sd_ empty
  std::vector<int64_t> offset_;           // of each view's field in the file
  std::filesystem::path dir_;
  int fd_ = -1;
  int64_t bytes_ = 0;
};

// The largest singular value of the lens distortion's Jacobian (normalized to distorted
// coordinates) over the image and a margin around it; 1 for a pinhole. Used to bound a ball's
// projected radius.
double DistortionStretch(const CameraIntrinsics& camera);

struct HullLevelStats {
  int64_t tested = 0, carved = 0, interior = 0, split = 0, kept = 0;
};

struct VisualHull {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // the root cube's lowest corner
  double size = 0;                                   // the root cube's side
  int depth = 0;
  int tolerance_views = 0;
  double floor_z = 0;
  double margin_px = 0;
  Eigen::AlignedBox3d common_view;  // the box every camera sees
  // Kept leaves as packed integer coordinates at their level (Pack below), sorted, per level:
  // interior[k] at level k, and the undecided cells of the finest level.
  std::vector<std::vector<uint64_t>> interior;
  std::vector<uint64_t> boundary;
  // The tree as carved, for the passes that find a view's verdict on a cell by descending it.
  // Level l's tested cells are the children of level l-1's split cells, eight each in order
  // (level 0: the root). split_keys[l] are level l's split cells, split_tested[l] their places
  // among its tested cells; boundary_tested[n] is boundary[n]'s place among the finest level's.
  std::vector<std::vector<uint64_t>> split_keys;
  std::vector<std::vector<uint32_t>> split_tested;
  std::vector<uint32_t> boundary_tested;
  std::vector<HullLevelStats> levels;
  double seconds = 0;

  double CellSize() const { return size / double(int64_t(1) << depth); }
  // True when p lies in a kept cell.
  bool Contains(const Eigen::Vector3d& p) const;
  int64_t KeptCells() const;
  // Volume of the kept cells, m^3.
  double Volume() const;

  static uint64_t Pack(int64_t i, int64_t j, int64_t k) {
    return (uint64_t(i) << 42) | (uint64_t(j) << 21) | uint64_t(k);
  }
  static void Unpack(uint64_t key, int64_t* i, int64_t* j, int64_t* k) {
    *i = int64_t(key >> 42), *j = int64_t((key >> 21) & 0x1fffff), *k = int64_t(key & 0x1fffff);
  }
};

// The box that every view sees above floor_z (see the header comment).
Eigen::AlignedBox3d CommonViewBox(const SilhouetteViews& views, double floor_z);

// The passes over the views that CarveHull and ExtractHullSurface make together, for a progress
// count of views (the carving may end a level or two early, when no cell is left undecided).
int HullViewPasses(const HullOptions& options);

// Carves the hull from the views' silhouettes (views streamed, parallel over cells,
// deterministic). InputError when there is no view, or when nothing survives (the masks do not
// agree). `progress`, when given, advances by one per view of each pass.
VisualHull CarveHull(const SilhouetteViews& views, const HullOptions& options,
                     Progress* progress = nullptr);
VisualHull CarveHull(const std::vector<SilhouetteView>& views, const HullOptions& options);

// A triangle mesh: positions and unit normals per vertex, three vertex indices per face.
struct TriangleMeshF {
  double cell_size = 0;  // the finest cell of the hull it came from (0: unknown)
  std::vector<float> xyz, normal;
  std::vector<int32_t> faces;
  int64_t NumVertices() const { return int64_t(xyz.size() / 3); }
  int64_t NumFaces() const { return int64_t(faces.size() / 3); }
  Eigen::Vector3d Vertex(int64_t i) const { return {xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]}; }
  double Area() const;
};

// The hull's surface by surface nets over phi (header comment): two passes over the views.
TriangleMeshF ExtractHullSurface(const VisualHull& hull, const SilhouetteViews& views,
                                 Progress* progress = nullptr);
TriangleMeshF ExtractHullSurface(const VisualHull& hull, const std::vector<SilhouetteView>& views);

// The hull's implicit function phi at p (metres, negative inside), over every view.
double HullValue(const VisualHull& hull, const std::vector<SilhouetteView>& views,
                 const Eigen::Vector3d& p);
// max(phi, the table and the cube's walls): positive below floor_z and outside the cube.
double ClipToCube(const VisualHull& hull, const Eigen::Vector3d& p, double phi);

}  // namespace srf::build
