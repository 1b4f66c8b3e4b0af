#pragma once
// Which captured views see each surfel: ULR leaves out a view that does not
// see p0. Matusik et al. stored one visibility bit per point and image; so does this, made once
// per scan from the build stage's depth maps (hull/visibility/<cam>/sSSS.exr, the nearest
// surfel's depth along the camera's z axis, 0 where there is none; docs/FORMATS.md), so a frame
// tests a bit instead of projecting into a depth map. Visibility is a property of the rest state
// (p0 in acq), so it does not change with the warp.
//
// View i sees surfel s at the strict test when
//   z_s > 0, the projection lands in the image, n0 · (c_i − p0) > 0 (it faces the camera), and
//   z_s ≤ D(x) (1 + rel) + abs       D at the nearest pixel, D > 0
// and at the relaxed test (the fall-back of render/ulr.h when no view passes the strict one) when
//   z_s ≤ max over the 3×3 pixels of D · (1 + relaxed_rel) + abs,  without the facing test.
// z_s is the surfel's own depth in view i, so `rel` is a fraction of the distance: one setting
// serves every object scale.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/calibrated_rig.h"
#include "core/fs.h"
#include "core/image.h"
#include "scan/layout.h"

namespace srf::render {

struct VisibilityOptions {
  double rel = 0.01;          // strict depth tolerance, fraction of the depth
  double relaxed_rel = 0.05;  // relaxed depth tolerance
  double abs_m = 0;           // added to both, metres
  std::string Check() const;
};

class SurfelVisibility {
 public:
  SurfelVisibility() = default;
  SurfelVisibility(int64_t surfels, int views);

  int64_t surfels() const { return surfels_; }
  int views() const { return views_; }
  bool Sees(int64_t surfel, int view, bool relaxed) const {
    const uint64_t w = (relaxed ? relaxed_ : strict_)[surfel * words_ + (view >> 6)];
    return (w >> (view & 63)) & 1;
  }
  void Set(int64_t surfel, int view, bool strict, bool relaxed);
  // Surfels seen by no view at the strict test.
  int64_t CountUnseen() const;
  size_t bytes() const { return (strict_.size() + relaxed_.size()) * sizeof(uint64_t); }

  // Tests every surfel (p0, normal n0 in acq) against every view's depth map; depth(view) gives
  // the map (1 channel, the view's image size; InputError otherwise, naming `where(view)`).
  // One map is in memory at a time.
  static SurfelVisibility FromDepthMaps(const CalibratedRig& rig, const Eigen::Matrix3Xd& p0,
                                        const Eigen::Matrix3Xd& n0,
                                        const std::function<Image(int view)>& depth,
                                        const std::function<std::string(int view)>& where,
                                        const VisibilityOptions& options);

 private:
  int64_t surfels_ = 0;
  int views_ = 0, words_ = 0;
  std::vector<uint64_t> strict_, relaxed_;
};

}  // namespace srf::render
