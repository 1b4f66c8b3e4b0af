#include "build/surfels.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include <fmt/format.h>

#include "core/check.h"
#include "core/error.h"
#include "core/parallel.h"
#include "scan/layout.h"

namespace srf::build {
namespace {

double Seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Samples {
  std::vector<float> xyz, normal;
  std::vector<std::pair<uint64_t, uint32_t>> keyed;  // grid cell, sample index
};

// Dense samples of the mesh at spacing <= delta (sub-triangle centroids).
void DenseSamples(const TriangleMeshF& mesh, double delta, Samples* s) {
  const int64_t nf = mesh.NumFaces();
  std::vector<int64_t> first(size_t(nf) + 1, 0);
  std::vector<int> subdiv(static_cast<size_t>(nf));
  for (int64_t f = 0; f < nf; ++f) {
    const Eigen::Vector3d a = mesh.Vertex(mesh.faces[3 * f]),
                          b = mesh.Vertex(mesh.faces[3 * f + 1]),
                          c = mesh.Vertex(mesh.faces[3 * f + 2]);
    const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    subdiv[f] = std::max(1, int(std::ceil(longest / delta)));
    first[f + 1] = first[f] + int64_t(subdiv[f]) * subdiv[f];
  }
  const int64_t total = first[nf];
  if (total > (int64_t(1) << 31))
    throw InputError("<surfels>", "spacing", "a spacing giving fewer than 2^31 dense samples");
  s->xyz.resize(size_t(total) * 3);
  s->normal.resize(size_t(total) * 3);
  ParallelFor(nf, [&](int64_t f) {
    const int32_t* t = &mesh.faces[3 * f];
    const Eigen::Vector3d a = mesh.Vertex(t[0]), b = mesh.Vertex(t[1]), c = mesh.Vertex(t[2]);
    const Eigen::Map<const Eigen::Vector3f> na(&mesh.normal[3 * t[0]]), nb(&mesh.normal[3 * t[1]]),
        nc(&mesh.normal[3 * t[2]]);
    const int n = subdiv[f];
    int64_t out = first[f];
    auto emit = [&](double u, double v) {
      const Eigen::Vector3d p = a + u * (b - a) + v * (c - a);
      Eigen::Vector3f nn = float(1 - u - v) * na + float(u) * nb + float(v) * nc;
      const float len = nn.norm();
      if (len > 0) nn /= len;
      for (int d = 0; d < 3; ++d) {
        s->xyz[3 * out + d] = float(p[d]);
        s->normal[3 * out + d] = nn[d];
      }
      ++out;
    };
    for (int i = 0; i < n; ++i)
      for (int j = 0; i + j < n; ++j) {
        emit((i + 1.0 / 3) / n, (j + 1.0 / 3) / n);
        if (i + j <= n - 2) emit((i + 2.0 / 3) / n, (j + 2.0 / 3) / n);
      }
    CHECK(out == first[f + 1]);
  });
}

}  // namespace

std::string SurfelOptions::Check() const {
  if (surfels < 0) return "surfels must be >= 0";
  if (!(spacing >= 0) || !std::isfinite(spacing)) return "spacing must be >= 0";
  if (!(overlap >= 1 && overlap <= 4)) return "overlap must be in [1, 4]";
  return "";
}

SurfelSet SampleSurfels(const TriangleMeshF& mesh, double spacing, double overlap,
                        SurfelStats* stats, Eigen::Matrix3Xd* normals) {
  CHECK(spacing > 0 && overlap >= 1);
  const double start = Seconds();
  if (mesh.NumFaces() == 0) throw InputError(layout::kHullMesh, "faces", "a non-empty mesh");
  const double delta = spacing / 3;
  Samples s;
  DenseSamples(mesh, delta, &s);
  const int64_t n = int64_t(s.xyz.size() / 3);
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f);
  for (int64_t i = 0; i < n; ++i)
    lo = lo.cwiseMin(Eigen::Map<const Eigen::Vector3f>(&s.xyz[3 * i]));
  s.keyed.resize(size_t(n));
  ParallelFor(n, [&](int64_t i) {
    uint64_t key = 0;
    for (int d = 0; d < 3; ++d)
      key = (key << 21) |
            uint64_t(std::clamp(int64_t(std::floor((s.xyz[3 * i + d] - lo[d]) / spacing)),
                                int64_t(0), int64_t((1 << 21) - 1)));
    s.keyed[i] = {key, uint32_t(i)};
  });
  std::sort(s.keyed.begin(), s.keyed.end());
  std::vector<int64_t> group_start;
  for (int64_t i = 0; i < n; ++i)
    if (i == 0 || s.keyed[i].first != s.keyed[i - 1].first) group_start.push_back(i);
  const int64_t m = int64_t(group_start.size());
  group_start.push_back(n);
  SurfelSet out;
  out.Resize(m);
  if (normals) normals->resize(3, m);
  ParallelFor(m, [&](int64_t g) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero(), nsum = Eigen::Vector3d::Zero();
    for (int64_t k = group_start[g]; k < group_start[g + 1]; ++k) {
      const uint32_t i = s.keyed[k].second;
      mean += Eigen::Map<const Eigen::Vector3f>(&s.xyz[3 * i]).cast<double>();
      nsum += Eigen::Map<const Eigen::Vector3f>(&s.normal[3 * i]).cast<double>();
    }
    mean /= double(group_start[g + 1] - group_start[g]);
    uint32_t best = s.keyed[group_start[g]].second;
    double best_d = 1e300;
    for (int64_t k = group_start[g]; k < group_start[g + 1]; ++k) {
      const uint32_t i = s.keyed[k].second;
      const double d =
          (Eigen::Map<const Eigen::Vector3f>(&s.xyz[3 * i]).cast<double>() - mean).squaredNorm();
      if (d < best_d) best_d = d, best = i;
    }
    const Eigen::Vector3d p = Eigen::Map<const Eigen::Vector3f>(&s.xyz[3 * best]).cast<double>();
    double r2 = 0;
    for (int64_t k = group_start[g]; k < group_start[g + 1]; ++k) {
      const uint32_t i = s.keyed[k].second;
      r2 = std::max(
          r2, (Eigen::Map<const Eigen::Vector3f>(&s.xyz[3 * i]).cast<double>() - p).squaredNorm());
    }
    Eigen::Vector3d normal =
        nsum.norm() > 1e-12
            ? Eigen::Vector3d(nsum.normalized())
            : Eigen::Map<const Eigen::Vector3f>(&s.normal[3 * best]).cast<double>().normalized();
    Eigen::Vector3d u, v;
    TangentFrame(normal, &u, &v);
    Eigen::Matrix3d frame;
    frame << u, v, normal;
    out.p0.col(g) = p;
    out.SetFrame(g, frame);
    if (normals) normals->col(g) = normal;
    out.radius[g] = overlap * (std::sqrt(r2) + delta);
    out.colour.col(g).setConstant(128);
  });
  if (stats) {
    stats->spacing = spacing;
    stats->samples = n;
    stats->mean_radius = out.radius.mean();
    stats->max_radius = out.radius.maxCoeff();
    stats->seconds = Seconds() - start;
  }
  return out;
}

SurfelSet SurfelsOnHull(const TriangleMeshF& mesh, const SurfelOptions& options,
                        double default_spacing, SurfelStats* stats) {
  const std::string problem = options.Check();
  if (!problem.empty()) throw InputError("<options>", "", problem);
  if (options.surfels == 0)
    return SampleSurfels(mesh, options.spacing > 0 ? options.spacing : default_spacing,
                         options.overlap, stats);
  // count(s) ~ c / s^2: start from the mesh area, then correct by the count reached.
  double spacing = std::sqrt(mesh.Area() / double(options.surfels));
  SurfelSet best;
  SurfelStats best_stats;
  double best_err = 1e300;
  for (int iter = 0; iter < 6; ++iter) {
    SurfelStats st;
    SurfelSet s = SampleSurfels(mesh, spacing, options.overlap, &st);
    const double err = std::abs(double(s.size()) / double(options.surfels) - 1);
    if (err < best_err) best_err = err, best = std::move(s), best_stats = st;
    if (best_err < 0.01) break;
    spacing *= std::sqrt(double(best.size()) / double(options.surfels));
  }
  if (stats) *stats = best_stats;
  return best;
}

SurfelColourer::SurfelColourer(const SurfelSet& surfels)
    : surfels_(surfels), sum_(size_t(surfels.size()) * 3, 0.0), weight_(size_t(surfels.size())) {}

void SurfelColourer::AddView(const CameraIntrinsics& camera, const Rigid3d& cam_from_acq,
                             const Image& mean_rgb, const Image& depth) {
  CHECK(mean_rgb.channels == 3 && depth.channels == 1);
  CHECK(mean_rgb.width == camera.width && depth.width == camera.width);
  const Eigen::Matrix3d r = cam_from_acq.RotationMatrix();
  const Eigen::Vector3d centre = cam_from_acq.Center();
  ParallelFor(surfels_.size(), [&](int64_t i) {
    const Eigen::Vector3d p = surfels_.p0.col(i);
    const Eigen::Vector3d n = surfels_.Normal(i);
    const Eigen::Vector3d to_cam = (centre - p).normalized();
    const double cosine = n.dot(to_cam);
    if (cosine <= 0.2) return;
    Eigen::Vector2d uv;
    const Eigen::Vector3d pc = r * p + cam_from_acq.translation;
    if (!camera.Project(pc, &uv)) return;
    const int x = int(std::lround(uv.x())), y = int(std::lround(uv.y()));
    if (x < 0 || y < 0 || x >= camera.width || y >= camera.height) return;
    const float z = depth.at(x, y, 0);
    if (z <= 0 || std::abs(double(z) - pc.z()) > 2 * surfels_.radius[i]) return;
    for (int c = 0; c < 3; ++c) sum_[3 * i + c] += cosine * mean_rgb.at(x, y, c);
    weight_[i] += cosine;
  });
}

int64_t SurfelColourer::Apply(SurfelSet* surfels) const {
  CHECK(surfels->size() == surfels_.size());
  std::vector<float> lum;
  for (int64_t i = 0; i < surfels->size(); ++i)
    if (weight_[i] > 0)
      lum.push_back(float((sum_[3 * i] + sum_[3 * i + 1] + sum_[3 * i + 2]) / (3 * weight_[i])));
  if (lum.empty()) return 0;
  const int64_t seen = int64_t(lum.size());
  const size_t k = size_t(0.99 * double(lum.size() - 1));
  std::nth_element(lum.begin(), lum.begin() + k, lum.end());
  const double scale = lum[k] > 0 ? 0.8 / lum[k] : 1.0;
  auto srgb = [](double v) {
    v = std::clamp(v, 0.0, 1.0);
    const double e = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
    return uint8_t(std::lround(255 * e));
  };
  for (int64_t i = 0; i < surfels->size(); ++i) {
    if (weight_[i] <= 0) continue;
    for (int c = 0; c < 3; ++c) surfels->colour(c, i) = srgb(scale * sum_[3 * i + c] / weight_[i]);
  }
  return seen;
}

}  // namespace srf::build
