#include "render/visibility.h"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "core/check.h"
#include "core/error.h"
#include "core/parallel.h"

namespace srf::render {

std::string VisibilityOptions::Check() const {
  if (!(rel >= 0 && rel < 1)) return fmt::format("rel must be in [0, 1), got {}", rel);
  if (!(relaxed_rel >= rel && relaxed_rel < 10))
    return fmt::format("relaxed_rel must be in [rel, 10), got {}", relaxed_rel);
  if (!(abs_m >= 0 && std::isfinite(abs_m)))
    return fmt::format("abs_m must be finite and >= 0, got {}", abs_m);
  return {};
}

SurfelVisibility::SurfelVisibility(int64_t surfels, int views)
    : surfels_(surfels), views_(views), words_((views + 63) / 64) {
  strict_.assign(size_t(surfels) * words_, 0);
  relaxed_.assign(size_t(surfels) * words_, 0);
}

void SurfelVisibility::Set(int64_t s, int view, bool strict, bool relaxed) {
  const uint64_t bit = uint64_t(1) << (view & 63);
  const size_t w = size_t(s) * words_ + (view >> 6);
  strict_[w] = strict ? strict_[w] | bit : strict_[w] & ~bit;
  relaxed_[w] = relaxed ? relaxed_[w] | bit : relaxed_[w] & ~bit;
}

int64_t SurfelVisibility::CountUnseen() const {
  int64_t n = 0;
  for (int64_t s = 0; s < surfels_; ++s) {
    bool any = false;
    for (int w = 0; w < words_ && !any; ++w) any = strict_[s * words_ + w] != 0;
    n += !any;
  }
  return n;
}

SurfelVisibility SurfelVisibility::FromDepthMaps(const CalibratedRig& rig,
                                                 const Eigen::Matrix3Xd& p0,
                                                 const Eigen::Matrix3Xd& n0,
                                                 const std::function<Image(int)>& depth,
                                                 const std::function<std::string(int)>& where,
                                                 const VisibilityOptions& options) {
  CHECK_MSG(options.Check().empty(), "{}", options.Check());
  CHECK(p0.cols() == n0.cols());
  const int views = rig.NumViews();
  SurfelVisibility vis(p0.cols(), views);
  for (int v = 0; v < views; ++v) {
    const CameraIntrinsics& k = rig.Intrinsics(v);
    const Image map = depth(v);
    if (map.width != k.width || map.height != k.height || map.channels != 1)
      throw InputError(where(v), "size",
                       fmt::format("a 1-channel depth map of {}×{}, got {}×{}×{}", k.width,
                                   k.height, map.width, map.height, map.channels));
    const Rigid3d& cam_from_acq = rig.cam_from_acq[v];
    const Eigen::Vector3d centre = cam_from_acq.Center();
    const int bit = v & 63;
    const auto word = size_t(v >> 6);
    // Each surfel's words are written by its own item only, one view at a time.
    ParallelFor(p0.cols(), [&](int64_t s) {
      const Eigen::Vector3d p = p0.col(s);
      const Eigen::Vector3d x = cam_from_acq * p;
      Eigen::Vector2d uv;
      bool strict = false, relaxed = false;
      if (x.z() > 0 && std::isfinite(x.z()) && k.Project(x, &uv) && uv.allFinite()) {
        const int px = int(std::lround(uv.x())), py = int(std::lround(uv.y()));
        if (px >= 0 && py >= 0 && px < k.width && py < k.height) {
          const float d = map.at(px, py, 0);
          const bool facing = n0.col(s).dot(centre - p) > 0;
          strict = facing && d > 0 && x.z() <= d * (1 + options.rel) + options.abs_m;
          float dmax = 0;
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              const int qx = std::clamp(px + dx, 0, k.width - 1);
              const int qy = std::clamp(py + dy, 0, k.height - 1);
              dmax = std::max(dmax, map.at(qx, qy, 0));
            }
          relaxed =
              strict || (dmax > 0 && x.z() <= dmax * (1 + options.relaxed_rel) + options.abs_m);
        }
      }
      const uint64_t b = uint64_t(1) << bit;
      const size_t w = size_t(s) * vis.words_ + word;
      if (strict) vis.strict_[w] |= b;
      if (relaxed) vis.relaxed_[w] |= b;
    });
  }
  return vis;
}

}  // namespace srf::render
