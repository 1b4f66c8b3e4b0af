#pragma once
// EWA surface splatting (Zwicker, Pfister, van Baar, Gross 2001, "Surface Splatting") of the
// elliptical surfels of the paper (section V-A, Fig. 9): a surfel is the ellipse
//   p* + s u + t v,  s² + t² ≤ 1,
// with u and v the warped tangents, allowed to be skewed and of any length (render/impostor.h).
//
// Per splat, with X = cam_from_world p* = (X, Y, Z) and the pinhole part of the camera,
//   J = [fx/Z, 0, −fx X/Z²;  0, fy/Z, −fy Y/Z²]          (2×3, the affine approximation of the
//                                                        projection at p*, Zwicker et al. eq. 9)
//   M = [J R u, J R v] / k                              (R = cam_from_world's rotation, k =
//                                                        disc_sigmas: the disc edge lies at kσ)
//   V = M Mᵀ (+ I with the low-pass filter)             (Zwicker et al. eq. 19: reconstruction
//                                                        kernel convolved with a unit Gaussian)
//   Q = V⁻¹, w(x) = exp(−½ dᵀ Q d), d = x − m           (m: the centre projected with the full
//                                                        model, distortion included)
// cut off where dᵀ Q d > c² (c = cutoff_sigmas). Pixel x has the colour Σ wᵢ cᵢ / Σ wᵢ over the
// splats that pass the fuzzy depth test; a pixel no splat reaches gets the background.
//
// Normalisation (Zwicker et al. eq. 19, normalize = true): the weight is the resampling kernel
//   ρ(x) = 1/|J⁻¹| · 1/(2π√det V) · exp(−½ dᵀ Q d),
// with J the 2×2 map from the surfel's tangent plane (metres, the rest radius r) to pixels,
// |det J| = |det [Ju Jv]| / r², and the object-space kernel a unit-mass Gaussian of r/k metres.
// A splat thus weighs by the area it covers: magnified (V ≈ J Vʳ Jᵀ) every splat peaks at the
// object-space kernel's k²/(2π r²); minified (V ≈ I) its weight shrinks with its projected area,
// where without the factor every sub-pixel splat would count as much as a large one.
//
// Skewed tangents: the surfel coordinates (s, t) of a screen offset d are M⁻¹ d, the dual basis
// of the columns of M, NOT the projections (d·Ju/|Ju|², d·Jv/|Jv|²), which agree only when Ju ⊥
// Jv. Without the low-pass filter, dᵀQd = |M⁻¹d|² = k²(s² + t²), so the cut-off follows the
// sheared ellipse exactly; the splat depth is interpolated over the surfel plane with the same
// dual coordinates, z(d) = Z + (s, t)·(u_z, v_z).
//
// Fuzzy z-buffer, two passes per tile: pass 1 keeps each pixel's nearest splat depth, pass 2
// accumulates the splats within depth_tolerance of it. The result therefore does not depend on
// the order splats arrive in (a single-pass buffer that resets on a clearly nearer splat would
// keep far splats that arrived first only until then, and depend on order otherwise).
//
// Parallel over image tiles; each tile takes its splats in surfel order, so images are identical
// bit for bit for any thread count. Nothing is allocated per splat or per pixel.
//
//   SplatSurfels in{&frames.p, &frames.u, &frames.v, &colours};
//   in.radius = &surfels.radius;  // the impostor's splat is p* + radius (s u + t v)
//   SplatImages images;
//   SplatStats stats = Splat(in, camera, cam_from_world, {}, &images);

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/geometry.h"
#include "core/image.h"

namespace srf::render {

enum class SplatMode {
  kColor,  // the surfels' colours
  // Paper Fig. 15: each splat coloured by its stretch anisotropy, the ratio σ₁/σ₂ of the singular
  // values of [u v] (the principal axes of its ellipse in object space): blue 1:1, green 1:2,
  // red 1:4 or more, linear in log₂ of the ratio between.
  kStretchAnisotropy,
};

struct SplatOptions {
  // The surfel's disc edge (s² + t² = 1) lies at this many standard deviations of its Gaussian.
  double disc_sigmas = 2.0;
  // The kernel is cut off at this Mahalanobis radius of V (low-pass included). With
  // cutoff_sigmas ≥ disc_sigmas every splat covers at least its projected disc, so discs that
  // close the surface leave no holes.
  double cutoff_sigmas = 2.0;
  // A splat joins a pixel's blend when its depth ≤ nearest + abs + rel · nearest (metres, camera
  // z). Relative, so one setting serves object scales from 1e-3 to 1e3 m.
  double depth_tolerance_abs_m = 0.0;
  double depth_tolerance_rel = 0.01;
  // Adds the unit-variance screen-space low-pass filter (the "+ I" of Zwicker et al.): splats
  // smaller than a pixel are widened to one, which removes aliasing and keeps edge-on splats
  // from vanishing between pixel centres.
  bool low_pass = true;
  // Its variance in pixels² (Zwicker's is 1): smaller keeps more of a captured image's detail at
  // its own resolution; a splat stays at least 2 σ = 2 √variance pixels across.
  double low_pass_variance_px2 = 0.25;
  // Weights each splat by the normalisation above; false: exp(−½ dᵀ Q d) alone (the earlier
  // weight, for comparisons).
  bool normalize = true;
  // Skips surfels whose normal u × v faces away from the camera.
  bool cull_backfaces = false;
  // Splats whose screen bounding box half-width exceeds this many pixels are skipped and counted
  // as huge (a surfel grazing the camera plane): they would cost the whole image and mean nothing.
  double max_radius_px = 256.0;
  // Without the low-pass filter, det V below this (pixels⁴) is degenerate (an edge-on or
  // collapsed splat has no inverse covariance).
  double min_det_px4 = 1e-10;
  SplatMode mode = SplatMode::kColor;
  std::array<float, 3> background{0.f, 0.f, 0.f};
  int tile_size = 32;  // pixels; the unit of parallel work

  // "" when valid, else what is wrong.
  std::string Check() const;
};

// The surfels, as views onto arrays the caller owns (3×N each, one column per surfel; the
// layout of render/impostor.h). p, u, v in world coordinates; colour linear RGB.
struct SplatSurfels {
  const Eigen::Matrix3Xd* p = nullptr;
  const Eigen::Matrix3Xd* u = nullptr;
  const Eigen::Matrix3Xd* v = nullptr;
  const Eigen::Matrix3Xf* color = nullptr;     // may be null in kStretchAnisotropy mode
  const Eigen::VectorXd* radius = nullptr;     // optional: u, v scaled by radius[i]
  const std::vector<uint8_t>* skip = nullptr;  // optional: nonzero skips surfel i

  int64_t size() const { return p ? p->cols() : 0; }
  // "" when the arrays are present and agree in size, else what is wrong.
  std::string Check(SplatMode mode) const;
};

struct SplatScratch;

// Images of the camera's size, resized by Splat. Rendering a sequence into the same SplatImages
// reuses the images and the per-frame buffers (scratch): nothing is allocated after the first
// frame unless the image size or the surfel count grows.
struct SplatImages {
  Image color;   // 3 channels: Σ w c / Σ w, the background where Σ w = 0
  Image depth;   // 1 channel: nearest splat depth (camera z, metres), 0 where nothing was drawn
  Image weight;  // 1 channel: Σ w over the accepted splats
  std::unique_ptr<SplatScratch> scratch;  // splat set-ups and tile lists, owned by Splat

  SplatImages();
  ~SplatImages();
  SplatImages(SplatImages&&) noexcept;
  SplatImages& operator=(SplatImages&&) noexcept;
};

// What happened to the surfels. Every surfel lands in exactly one of the categories below
// `surfels`, and `splatted` ones reached at least one tile.
struct SplatStats {
  int64_t surfels = 0;
  int64_t splatted = 0;
  int64_t skipped = 0;         // skip flag set
  int64_t non_finite = 0;      // NaN or Inf in p, u, v, radius or colour
  int64_t behind = 0;          // camera z ≤ 0, or the projection of the centre is not finite
  int64_t backface = 0;        // culled (cull_backfaces)
  int64_t degenerate = 0;      // singular or non-finite screen covariance
  int64_t huge = 0;            // wider than max_radius_px
  int64_t off_screen = 0;      // bounding box outside the image
  int64_t covered_pixels = 0;  // pixels with Σ w > 0

  // "1000 surfels: 990 splatted, 0 skipped, 1 non-finite, 2 behind, ...".
  std::string Summary() const;
};

// Renders the surfels. CHECKs options.Check(), surfels.Check() and the camera size.
SplatStats Splat(const SplatSurfels& surfels, const CameraIntrinsics& camera,
                 const Rigid3d& cam_from_world, const SplatOptions& options, SplatImages* out);

// The colour of a stretch ratio (≥ 1) in kStretchAnisotropy mode.
std::array<float, 3> StretchColor(double ratio);

}  // namespace srf::render
