#include "build/hull.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

#include <unistd.h>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "build/mesh_ply.h"
#include "build/surfels.h"
#include "build/visibility.h"
#include "core/error.h"
#include "scan/surfels_ply.h"
#include "sim/truth_scan.h"
#include "tests/build/sim_fixture.h"

namespace srf::build {
namespace {

struct Carved {
  std::unique_ptr<sim::SimWorld> world;
  CalibratedRig rig;
  std::vector<SilhouetteView> views;
  VisualHull hull;
  TriangleMeshF mesh;
  SurfelSet surfels;
  Eigen::Matrix3Xd normals;  // the surfels' normals before MRP storage
};

// Carves the true masks of a cut-down small rig (6 cameras x steps) at `depth`.
Carved CarveTrueMasks(const std::string& scene, int steps, int side, int depth) {
  Carved c;
  const std::string text = testing::SmallRigYaml(steps, 1, side, scene);
  const Rig rig = ParseRig(YAML::Load(text), "small.yaml");
  c.world = sim::SimWorld::FromRig(rig);
  c.rig = sim::TrueCalibration(*c.world);
  for (int v = 0; v < c.rig.NumViews(); ++v)
    c.views.emplace_back(c.rig.Intrinsics(v), c.rig.cam_from_acq[v],
                         testing::TrueMask(*c.world, c.rig.CameraOfView(v), c.rig.StepOfView(v)));
  HullOptions o;
  o.depth = depth;
  c.hull = CarveHull(c.views, o);
  c.mesh = ExtractHullSurface(c.hull, c.views);
  c.surfels =
      SampleSurfels(c.mesh, c.hull.CellSize(), SurfelOptions().overlap, nullptr, &c.normals);
  return c;
}

std::vector<Eigen::Vector3d> FibonacciSphere(int n) {
  std::vector<Eigen::Vector3d> dirs;
  const double golden = M_PI * (3 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1 - 2 * (i + 0.5) / n, r = std::sqrt(1 - z * z);
    dirs.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
  return dirs;
}

// Rays from q along d that meet no surfel disc. The ray starts `behind` before q: the hull's
// surface is the zero set of silhouette distances whose pixel noise puts it up to a fraction of
// a pixel inside the true surface in places (the maximum over views of noisy values).
int64_t Misses(const SurfelSet& s, const std::vector<Eigen::Vector3d>& origins,
               const std::vector<Eigen::Vector3d>& dirs, double behind) {
  int64_t misses = 0;
  for (size_t k = 0; k < origins.size(); ++k) {
    bool hit = false;
    for (int64_t i = 0; i < s.size() && !hit; ++i) {
      const Eigen::Vector3d p = s.p0.col(i);
      if ((p - origins[k]).squaredNorm() > 0.09) continue;  // 30 cm
      const Eigen::Vector3d n = s.Normal(i);
      const double denom = n.dot(dirs[k]);
      if (std::abs(denom) < 1e-9) continue;
      const double t = n.dot(p - origins[k]) / denom;
      hit = t > -behind && (origins[k] + t * dirs[k] - p).norm() <= s.radius[i];
    }
    if (!hit && misses == 0) {
      int64_t best = -1;
      double bd = 1e9;
      for (int64_t i = 0; i < s.size(); ++i) {
        const double d = (s.p0.col(i) - origins[k]).norm();
        if (d < bd) bd = d, best = i;
      }
      std::printf("miss: nearest surfel %.3f mm, n.d %.3f, radius %.3f mm\n", bd * 1e3,
                  s.Normal(best).dot(dirs[k]), s.radius[best] * 1e3);
    }
    misses += !hit;
  }
  return misses;
}

// Largest |R(sigma) - R0| entry over the surfels, with R0 rebuilt from the generating normal.
double OrientationRoundTrip(const SurfelSet& s, const Eigen::Matrix3Xd& normals, int64_t* down) {
  double worst = 0;
  *down = 0;
  for (int64_t i = 0; i < s.size(); ++i) {
    Eigen::Vector3d u, v;
    const Eigen::Vector3d n = normals.col(i);
    TangentFrame(n, &u, &v);
    Eigen::Matrix3d r0;
    r0 << u, v, n;
    worst = std::max(worst, (s.Frame(i) - r0).cwiseAbs().maxCoeff());
    *down += n.z() < -0.99;
  }
  return worst;
}

TEST(Hull, SphereContainsTheSurfaceAndSurfelsLieOnIt) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_hull_sphere_{}", ::getpid());
  const fs::path scene = testing::WriteSphereScene(dir);
  Carved c = CarveTrueMasks(scene.string(), 12, 128, 7);
  const double cell = c.hull.CellSize();
  std::printf("sphere: cube %.4f m, cell %.3f mm, %lld kept cells, %lld surfels, %.2f s\n",
              c.hull.size, cell * 1e3, (long long)c.hull.KeptCells(), (long long)c.surfels.size(),
              c.hull.seconds);
  // Every true surface point is inside the hull.
  const std::vector<Eigen::Vector3d> dirs = FibonacciSphere(4000);
  std::vector<Eigen::Vector3d> points;
  int outside = 0;
  for (const auto& d : dirs) {
    points.push_back(testing::kSphereCentre + testing::kSphereRadius * d);
    outside += !c.hull.Contains(points.back());
  }
  EXPECT_EQ(outside, 0);
  // Hull surfels lie within one finest cell of the sphere on average.
  double sum = 0, worst = 0;
  for (int64_t i = 0; i < c.surfels.size(); ++i) {
    const double d =
        std::abs((c.surfels.p0.col(i) - testing::kSphereCentre).norm() - testing::kSphereRadius);
    sum += d, worst = std::max(worst, d);
  }
  const double mean = sum / double(c.surfels.size());
  {
    double asum = 0, amax = 0, vsum = 0, vmax = 0;
    for (int64_t i = 0; i < c.surfels.size(); ++i) {
      const Eigen::Vector3d t = (c.surfels.p0.col(i) - testing::kSphereCentre).normalized();
      const double a = std::acos(std::clamp(t.dot(c.surfels.Normal(i)), -1.0, 1.0));
      asum += a, amax = std::max(amax, a);
    }
    for (int64_t i = 0; i < c.mesh.NumVertices(); ++i) {
      const Eigen::Vector3d t = (c.mesh.Vertex(i) - testing::kSphereCentre).normalized();
      const Eigen::Vector3d n(c.mesh.normal[3 * i], c.mesh.normal[3 * i + 1],
                              c.mesh.normal[3 * i + 2]);
      const double a = std::acos(std::clamp(t.dot(n), -1.0, 1.0));
      vsum += a, vmax = std::max(vmax, a);
    }
    std::printf(
        "normal error: surfels mean %.2f max %.2f deg, mesh vertices mean %.2f max %.2f deg\n",
        asum / c.surfels.size() * 57.3, amax * 57.3, vsum / c.mesh.NumVertices() * 57.3,
        vmax * 57.3);
  }
  std::printf("sphere: surfel to surface mean %.3f mm, max %.3f mm (cell %.3f mm)\n", mean * 1e3,
              worst * 1e3, cell * 1e3);
  EXPECT_LE(mean, cell);
  // No holes: every ray from the true surface along its normal meets a surfel.
  std::vector<Eigen::Vector3d> sub_points, sub_dirs;
  for (size_t k = 0; k < dirs.size(); k += 4)
    sub_points.push_back(points[k]), sub_dirs.push_back(dirs[k]);
  EXPECT_EQ(Misses(c.surfels, sub_points, sub_dirs, 2 * cell), 0);
  // Orientation round trip for every surfel of the closed hull, downward normals included.
  int64_t down = 0;
  EXPECT_LT(OrientationRoundTrip(c.surfels, c.normals, &down), 1e-6);
  EXPECT_GT(down, 0);
  // ... and through the PLY file (float32).
  WriteSurfelsPly(dir / "surfels.ply", c.surfels);
  const SurfelSet back = ReadSurfelsPly(dir / "surfels.ply");
  ASSERT_EQ(back.size(), c.surfels.size());
  EXPECT_LT(OrientationRoundTrip(back, c.normals, &down), 1e-6);
  // The mesh survives its file.
  WriteMeshPly(dir / "hull.ply", c.mesh);
  const TriangleMeshF mesh = ReadMeshPly(dir / "hull.ply");
  EXPECT_EQ(mesh.NumFaces(), c.mesh.NumFaces());
  EXPECT_DOUBLE_EQ(mesh.cell_size, c.mesh.cell_size);
  fs::remove_all(dir);
}

TEST(Hull, MeshIsClosedAndFacesOutwards) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_hull_closed_{}", ::getpid());
  const fs::path scene = testing::WriteSphereScene(dir);
  Carved c = CarveTrueMasks(scene.string(), 6, 96, 6);
  // Closed: every directed edge is matched by as many faces using it the other way (surface
  // nets may join two sheets at a cell, so an edge can have four faces, never a border).
  std::map<std::pair<int, int>, int> edges;
  for (int64_t f = 0; f < c.mesh.NumFaces(); ++f)
    for (int a = 0; a < 3; ++a)
      ++edges[{c.mesh.faces[3 * f + a], c.mesh.faces[3 * f + (a + 1) % 3]}];
  int64_t open = 0, non_manifold = 0;
  for (const auto& [e, n] : edges) {
    auto twin = edges.find({e.second, e.first});
    open += twin == edges.end() || twin->second != n;
    non_manifold += n > 1;
  }
  EXPECT_EQ(open, 0);
  EXPECT_LE(double(non_manifold), 1e-3 * double(edges.size()));
  // Outwards: the divergence theorem gives a positive volume close to the sphere's.
  double volume = 0;
  for (int64_t f = 0; f < c.mesh.NumFaces(); ++f) {
    const Eigen::Vector3d a = c.mesh.Vertex(c.mesh.faces[3 * f]) - testing::kSphereCentre,
                          b = c.mesh.Vertex(c.mesh.faces[3 * f + 1]) - testing::kSphereCentre,
                          d = c.mesh.Vertex(c.mesh.faces[3 * f + 2]) - testing::kSphereCentre;
    volume += a.dot(b.cross(d)) / 6;
  }
  const double truth = 4.0 / 3 * M_PI * std::pow(testing::kSphereRadius, 3);
  EXPECT_GT(volume, 0.9 * truth);
  EXPECT_LT(volume, 1.3 * truth);
  fs::remove_all(dir);
}

TEST(Hull, DollContainsEveryVisibleSurfacePoint) {
  Carved c = CarveTrueMasks("doll", 8, 128, 7);
  // True surface points: the primary hits of every view, with their shading normals.
  std::vector<Eigen::Vector3d> points, normals, all;
  int64_t outside = 0, total = 0;
  double worst_phi = -1;
  for (int v = 0; v < c.rig.NumViews(); ++v) {
    const auto geo = c.world->View(c.rig.CameraOfView(v),
                                   c.world->true_rig().turntable.AngleDeg(c.rig.StepOfView(v)));
    for (size_t i = 0; i < geo->NumSamples(); i += 3) {
      if (geo->material[i] < 0) continue;
      const Eigen::Vector3d p(geo->px[i], geo->py[i], geo->pz[i]);
      ++total;
      all.push_back(p);
      if (!c.hull.Contains(p)) {
        ++outside;
        worst_phi = std::max(worst_phi, HullValue(c.hull, c.views, p));
      }
      if (i % 240 == 0)
        points.push_back(p), normals.emplace_back(geo->nx[i], geo->ny[i], geo->nz[i]);
    }
  }
  std::printf("doll: %lld surface points, %lld outside the hull; cell %.3f mm, %lld surfels\n",
              (long long)total, (long long)outside, c.hull.CellSize() * 1e3,
              (long long)c.surfels.size());
  EXPECT_EQ(outside, 0) << "worst phi " << worst_phi;
  // Mean distance from a surfel to the nearest true point (an upper bound of the distance to the
  // surface, the points being a sampling of it), stated.
  const double g = 0.004;
  std::map<std::array<int, 3>, std::vector<int>> grid;
  auto cell_of = [&](const Eigen::Vector3d& p) {
    return std::array<int, 3>{int(std::floor(p.x() / g)), int(std::floor(p.y() / g)),
                              int(std::floor(p.z() / g))};
  };
  for (size_t k = 0; k < all.size(); ++k) grid[cell_of(all[k])].push_back(int(k));
  double sum = 0;
  int64_t counted = 0;
  for (int64_t i = 0; i < c.surfels.size(); i += 5) {
    const Eigen::Vector3d p = c.surfels.p0.col(i);
    const auto k = cell_of(p);
    double best = 1e300;
    for (int dx = -2; dx <= 2; ++dx)
      for (int dy = -2; dy <= 2; ++dy)
        for (int dz = -2; dz <= 2; ++dz) {
          auto it = grid.find({k[0] + dx, k[1] + dy, k[2] + dz});
          if (it == grid.end()) continue;
          for (int q : it->second) best = std::min(best, (all[q] - p).squaredNorm());
        }
    if (best < 1e300) sum += std::sqrt(best), ++counted;
  }
  std::printf("doll: surfel to nearest true surface sample (within 8 mm), mean %.3f mm over %lld\n",
              1e3 * sum / double(std::max<int64_t>(counted, 1)), (long long)counted);
  EXPECT_EQ(Misses(c.surfels, points, normals, 2 * c.hull.CellSize()), 0);
}

TEST(Hull, ToleranceKeepsTheObjectWhenOneMaskIsCut) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_hull_tolerance_{}", ::getpid());
  const fs::path scene = testing::WriteSphereScene(dir);
  const std::string text = testing::SmallRigYaml(6, 1, 96, scene.string());
  auto world = sim::SimWorld::FromRig(ParseRig(YAML::Load(text), "small.yaml"));
  const CalibratedRig rig = sim::TrueCalibration(*world);
  std::vector<SilhouetteView> views;
  for (int v = 0; v < rig.NumViews(); ++v) {
    cv::Mat m = testing::TrueMask(*world, rig.CameraOfView(v), rig.StepOfView(v));
    if (v == 7) m(cv::Rect(0, 0, m.cols / 2, m.rows)).setTo(0);  // a bad mask: half missing
    views.emplace_back(rig.Intrinsics(v), rig.cam_from_acq[v], m);
  }
  HullOptions o;
  o.depth = 6;
  const auto outside = [&](const VisualHull& hull) {
    int n = 0;
    for (const auto& d : FibonacciSphere(2000))
      n += !hull.Contains(testing::kSphereCentre + testing::kSphereRadius * d);
    return n;
  };
  EXPECT_GT(outside(CarveHull(views, o)), 100);  // the bad mask cuts the sphere
  o.tolerance_views = 1;
  EXPECT_EQ(outside(CarveHull(views, o)), 0);
  fs::remove_all(dir);
}

// SilhouettesOnDisk, with the order of the views it is asked for.
class RecordingViews final : public SilhouetteViews {
 public:
  RecordingViews(const std::vector<SilhouetteView>& views, const fs::path& dir)
      : disk_(
            int(views.size()), [&](int v) { return views[size_t(v)]; }, dir) {}
  int size() const override { return disk_.size(); }
  const SilhouetteView& Geometry(int v) const override { return disk_.Geometry(v); }
  const SilhouetteView& Field(int v, SilhouetteView* scratch) const override {
    asked.push_back(v);
    return disk_.Field(v, scratch);
  }
  int64_t FileBytes() const { return disk_.FileBytes(); }
  mutable std::vector<int> asked;

 private:
  SilhouettesOnDisk disk_;
};

// The carving's rule written directly, cell by cell with each cell's verdicts in hand (the
// parent's where it is not undecided, else the cell's own test): interior and boundary cells of
// the cube that `hull` was carved in.
void CarveByRecursion(const std::vector<SilhouetteView>& views, const VisualHull& hull,
                      const HullOptions& o, uint64_t key, int level, const std::vector<int>& parent,
                      std::vector<std::vector<uint64_t>>* interior,
                      std::vector<uint64_t>* boundary) {
  int64_t i, j, k;
  VisualHull::Unpack(key, &i, &j, &k);
  const double h = hull.size / double(int64_t(1) << level);
  const Eigen::Vector3d c = hull.origin + h * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
  if (c.z() + h / 2 <= o.floor_z) return;
  std::vector<int> verdict(views.size());
  int rejects = 0, undecided = 0;
  for (size_t v = 0; v < views.size(); ++v) {
    verdict[v] =
        parent[v] != 0 ? parent[v] : views[v].ClassifyBall(c, h * std::sqrt(3.0) / 2, o.margin_px);
    rejects += verdict[v] < 0, undecided += verdict[v] == 0;
  }
  if (rejects > o.tolerance_views) return;
  if (undecided == 0 && c.z() - h / 2 >= o.floor_z) {
    (*interior)[size_t(level)].push_back(key);
  } else if (level == hull.depth) {
    boundary->push_back(key);
  } else {
    for (int d = 0; d < 8; ++d)
      CarveByRecursion(
          views, hull, o,
          VisualHull::Pack(2 * i + (d & 1), 2 * j + ((d >> 1) & 1), 2 * k + ((d >> 2) & 1)),
          level + 1, verdict, interior, boundary);
  }
}

TEST(Hull, StreamedViewsCarveAsEachCellsOwnVerdictsWould) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_hull_stream_{}", ::getpid());
  fs::create_directories(dir);
  Carved c = CarveTrueMasks("doll", 4, 64, 6);
  for (int tolerance : {0, 2}) {
    HullOptions o;
    o.depth = 6;
    o.tolerance_views = tolerance;
    const RecordingViews disk(c.views, dir);
    EXPECT_GT(disk.FileBytes(), 0);
    EXPECT_TRUE(fs::is_empty(dir));  // the fields' file has no name
    const VisualHull hull = CarveHull(disk, o);
    const TriangleMeshF mesh = ExtractHullSurface(hull, disk);
    // Each pass asks for every view once, in order: one field is held at a time.
    const int n = int(c.views.size());
    ASSERT_EQ(disk.asked.size() % size_t(n), 0u);
    EXPECT_LE(int(disk.asked.size()) / n, HullViewPasses(o));
    for (size_t a = 0; a < disk.asked.size(); ++a) EXPECT_EQ(disk.asked[a], int(a % size_t(n)));
    // The fields read back from the file carve and mesh as the views in memory do.
    const VisualHull in_memory = CarveHull(c.views, o);
    EXPECT_EQ(hull.boundary, in_memory.boundary);
    EXPECT_EQ(hull.interior, in_memory.interior);
    const TriangleMeshF mesh_in_memory = ExtractHullSurface(in_memory, c.views);
    EXPECT_EQ(mesh.xyz, mesh_in_memory.xyz);
    EXPECT_EQ(mesh.faces, mesh_in_memory.faces);
    // And as the rule applied cell by cell, with every cell's verdicts in hand.
    std::vector<std::vector<uint64_t>> interior(size_t(hull.depth) + 1);
    std::vector<uint64_t> boundary;
    CarveByRecursion(c.views, hull, o, 0, 0, std::vector<int>(c.views.size(), 0), &interior,
                     &boundary);
    for (auto& level : interior) std::sort(level.begin(), level.end());
    std::sort(boundary.begin(), boundary.end());
    EXPECT_EQ(hull.boundary, boundary) << "tolerance " << tolerance;
    EXPECT_EQ(hull.interior, interior) << "tolerance " << tolerance;
    EXPECT_GT(hull.boundary.size(), 100u);
  }
  EXPECT_THROW(RecordingViews(c.views, dir / "missing"), RuntimeError);
  fs::remove_all(dir);
}

TEST(Hull, SignedDistanceOfADisc) {
  cv::Mat m = cv::Mat::zeros(64, 64, CV_8UC1);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x)
      if ((x - 32) * (x - 32) + (y - 32) * (y - 32) <= 100) m.at<uint8_t>(y, x) = 255;
  const SilhouetteView v(CameraIntrinsics::Pinhole(64, 64, 64, 64, 31.5, 31.5), Rigid3d(), m);
  EXPECT_NEAR(v.SignedDistance(32, 32), 0.5 - std::sqrt(101.0), 0.3);
  EXPECT_NEAR(v.SignedDistance(32 + 15, 32), 4.5, 0.3);
  EXPECT_NEAR(v.SignedDistance(32, 32 - 10.5), 0, 0.3);
  EXPECT_GE(v.SignedDistance(1000, 32), 900);  // far outside: the bound, not the saturation
  EXPECT_GT(v.SignedDistance(63, 63), 20);
}

TEST(Hull, MeshReaderRejectsHostileCounts) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("srf_hull_ply_{}", ::getpid());
  fs::create_directories(dir);
  WriteFileAtomic(dir / "bad.ply",
                  "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\n"
                  "property float x\nproperty float y\nproperty float z\n"
                  "property float nx\nproperty float ny\nproperty float nz\n"
                  "element face 0\nproperty list uchar int vertex_indices\nend_header\n");
  try {
    ReadMeshPly(dir / "bad.ply");
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("element counts"), std::string::npos) << e.what();
  }
  TriangleMeshF mesh;
  mesh.xyz = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  mesh.normal = {0, 0, 1, 0, 0, 1, 0, 0, 1};
  mesh.faces = {0, 1, 7};  // index out of range
  WriteMeshPly(dir / "index.ply", mesh);
  EXPECT_THROW(ReadMeshPly(dir / "index.ply"), InputError);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace srf::build
