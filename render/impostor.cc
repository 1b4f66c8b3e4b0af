#include "render/impostor.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "core/check.h"
#include "core/geometry.h"
#include "core/parallel.h"

namespace srf::render {
namespace {

// Points evaluated per surfel: p0, p0 ± εu0, p0 ± εv0, p0 ± εn0.
constexpr int kPointsPerSurfel = 7;

// R0 from modified Rodrigues parameters σ (core/geometry.h): with q = ((1 − |σ|²), 2σ)/(1 + |σ|²).
Eigen::Matrix3d FrameFromMrp(const Eigen::Vector3d& sigma) {
  return MrpToRotation(sigma).toRotationMatrix();
}

}  // namespace

std::string ImpostorOptions::Check() const {
  if (!(epsilon_per_radius > 0 && epsilon_per_radius <= 1))
    return fmt::format("epsilon_per_radius must be in (0, 1], got {}", epsilon_per_radius);
  if (batch_size < 1) return fmt::format("batch_size must be positive, got {}", batch_size);
  return "";
}

void ImpostorSurfels::SetFrames(const Eigen::Matrix<double, 9, Eigen::Dynamic>& r0) {
  r0_mrp.resize(3, r0.cols());
  for (int64_t i = 0; i < r0.cols(); ++i) {
    const Eigen::Map<const Eigen::Matrix3d> m(r0.col(i).data());
    r0_mrp.col(i) = RotationToMrp(Eigen::Quaterniond(m));
  }
}

std::string ImpostorSurfels::Check() const {
  if (r0_mrp.cols() != p0.cols() || radius.size() != p0.cols())
    return fmt::format("surfel arrays differ in size: p0 {}, r0_mrp {}, radius {}", p0.cols(),
                       r0_mrp.cols(), radius.size());
  return "";
}

void ImpostorStats::Add(FrameFallback f) {
  ++surfels;
  switch (f) {
    case FrameFallback::kNone:
      ++regular;
      break;
    case FrameFallback::kMirrored:
      ++mirrored;
      break;
    case FrameFallback::kCollapsed:
      ++collapsed;
      break;
    case FrameFallback::kFolded:
      ++folded;
      break;
    case FrameFallback::kNonFinite:
      ++non_finite;
      break;
  }
}

ImpostorStats& ImpostorStats::operator+=(const ImpostorStats& o) {
  surfels += o.surfels;
  regular += o.regular;
  mirrored += o.mirrored;
  collapsed += o.collapsed;
  folded += o.folded;
  non_finite += o.non_finite;
  return *this;
}

std::string ImpostorStats::Summary() const {
  return fmt::format("{} surfels: {} regular, {} mirrored, {} collapsed, {} folded, {} non-finite",
                     surfels, regular, mirrored, collapsed, folded, non_finite);
}

ImpostorStats ComputeImpostorFrames(const Warp& warp, const ImpostorSurfels& surfels,
                                    const ImpostorOptions& options, ImpostorFrames* frames) {
  const std::string options_error = options.Check();
  CHECK_MSG(options_error.empty(), "{}", options_error);
  const std::string surfels_error = surfels.Check();
  CHECK_MSG(surfels_error.empty(), "{}", surfels_error);
  const int64_t n = surfels.size();
  frames->p.resize(3, n);
  frames->u.resize(3, n);
  frames->v.resize(3, n);
  frames->acq_from_object.resize(9, n);
  frames->fallback.assign(n, FrameFallback::kNone);

  const int chunks = NumChunks(n);
  std::vector<ImpostorStats> chunk_stats(chunks);
  const int64_t batch = options.batch_size;
  ParallelForChunks(n, [&](int64_t begin, int64_t end, int thread) {
    // Per-chunk scratch, made once: the rest frames and the points to warp.
    std::vector<Eigen::Matrix3d> r0(batch);
    std::vector<Eigen::Vector3d> points(batch * kPointsPerSurfel);
    std::vector<unsigned char> bad(batch);
    ImpostorStats& stats = chunk_stats[thread];
    for (int64_t first = begin; first < end; first += batch) {
      const int64_t count = std::min(batch, end - first);
      for (int64_t k = 0; k < count; ++k) {
        const int64_t i = first + k;
        const Eigen::Vector3d p0 = surfels.p0.col(i);
        const double eps = options.epsilon_per_radius * surfels.radius[i];
        r0[k] = FrameFromMrp(surfels.r0_mrp.col(i));
        bad[k] = !(p0.allFinite() && r0[k].allFinite() && std::isfinite(eps) && eps > 0);
        Eigen::Vector3d* x = &points[k * kPointsPerSurfel];
        if (bad[k]) {
          for (int j = 0; j < kPointsPerSurfel; ++j) x[j].setZero();
          continue;
        }
        x[0] = p0;
        for (int axis = 0; axis < 3; ++axis) {
          const Eigen::Vector3d step = eps * r0[k].col(axis);
          x[1 + 2 * axis] = p0 + step;
          x[2 + 2 * axis] = p0 - step;
        }
      }
      warp.EvaluateInPlace(std::span(points.data(), count * kPointsPerSurfel));
      for (int64_t k = 0; k < count; ++k) {
        const int64_t i = first + k;
        const Eigen::Vector3d* x = &points[k * kPointsPerSurfel];
        Eigen::Map<Eigen::Matrix3d> acq_from_object(frames->acq_from_object.col(i).data());
        FrameFallback f = FrameFallback::kNonFinite;
        Eigen::Vector3d u = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero();
        if (!bad[k]) {
          // Eq. 6 for u and v; w only for the sign of det J.
          const double inv_2eps = 1.0 / (2 * options.epsilon_per_radius * surfels.radius[i]);
          u = (x[1] - x[2]) * inv_2eps;
          v = (x[3] - x[4]) * inv_2eps;
          const Eigen::Vector3d w = (x[5] - x[6]) * inv_2eps;
          Eigen::Matrix3d frame;
          f = x[0].allFinite() ? WarpedFrame(u, v, w, r0[k], &frame, options.construction)
                               : FrameFallback::kNonFinite;
          acq_from_object = f == FrameFallback::kNonFinite
                                ? Eigen::Matrix3d::Identity()
                                : Eigen::Matrix3d(r0[k] * frame.transpose());
        } else {
          acq_from_object.setIdentity();
        }
        if (f == FrameFallback::kNonFinite) {
          // Never a NaN out: the surfel stays where it was (or at 0), flat, and unrotated; the
          // splatter skips it by its fall-back code.
          const Eigen::Vector3d p0 = surfels.p0.col(i);
          frames->p.col(i) = p0.allFinite() ? p0 : Eigen::Vector3d::Zero();
          u.setZero();
          v.setZero();
        } else {
          frames->p.col(i) = x[0];
        }
        frames->u.col(i) = u;
        frames->v.col(i) = v;
        frames->fallback[i] = f;
        stats.Add(f);
      }
    }
  });
  ImpostorStats total;
  for (const ImpostorStats& s : chunk_stats) total += s;
  return total;
}

void MapDirections(const ImpostorFrames& frames, std::span<const int64_t> surfel,
                   const Eigen::Matrix3Xd& in_object, Eigen::Matrix3Xd* in_acq) {
  CHECK(int64_t(surfel.size()) == in_object.cols());
  in_acq->resize(3, in_object.cols());
  ParallelFor(in_object.cols(), [&](int64_t k) {
    in_acq->col(k) = frames.AcqFromObject(surfel[k]) * in_object.col(k);
  });
}

}  // namespace srf::render
