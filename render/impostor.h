#pragma once
// The local impostor parameterization (paper section IV-B, Table I, eqs. 6–10) over many surfels.
//
// Per surfel the rest state is fixed (Table I): the position p0 and the tangent frame
// R0 = (u0, v0, n0) in the acquisition frame, R0 stored as modified Rodrigues parameters
// (core/geometry.h), and the surfel radius. For a frame's warp Ψ this computes
//   p* = Ψ(p0),
//   u = (Ψ(p0 + εu0) − Ψ(p0 − εu0)) / 2ε,  v likewise   (eq. 6, in double, ε = fraction · radius)
//   w = (Ψ(p0 + εn0) − Ψ(p0 − εn0)) / 2ε                (only to detect mirroring, det J < 0)
// and L = acq_from_object = R0 (ū, v̄, n̄)ᵀ (eqs. 7–10, core/shading_frame.h, where the
// fall-backs for collapsing, folding, mirroring and non-finite warps are described). A reflectance
// query (p*, l*, v*) in object space becomes (p0, L l*, L v*) in acquisition space (eqs. 3, 4).
//
// Data are arrays of attributes (one 3×N or 9×N array per attribute), as the surfels of the build
// stage. The warp is evaluated in batches, one dispatch per warp step per batch, so the loop over
// surfels has no indirect call and allocates nothing. Results do not depend on the thread count.
//
//   ImpostorFrames frames;
//   ImpostorStats stats = ComputeImpostorFrames(stack.At(t), surfels, {}, &frames);
//   Eigen::Vector3d l_in_acq = frames.AcqFromObject(i) * l_in_object;

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/shading_frame.h"
#include "core/warp.h"

namespace srf::render {

struct ImpostorOptions {
  // ε of eq. 6 as a fraction of the surfel radius: small against the warp's features, large
  // against rounding (the error of u is about 1e-16 |p| / ε).
  double epsilon_per_radius = 0.1;
  // How ū, v̄ are chosen (core/shading_frame.h): kPolar does not depend on the surfels' arbitrary
  // tangent basis; kBisector is eqs. 8–9 as printed.
  FrameConstruction construction = FrameConstruction::kPolar;
  // Surfels per warp batch (points per batch: 7 times this).
  int batch_size = 256;

  // "" when valid, else what is wrong.
  std::string Check() const;
};

// The rest state of the surfels, fixed over an animation (Table I: p0, r0).
struct ImpostorSurfels {
  Eigen::Matrix3Xd p0;      // position in acq, metres
  Eigen::Matrix3Xd r0_mrp;  // R0 = (u0, v0, n0) as modified Rodrigues parameters
  Eigen::VectorXd radius;   // metres, > 0

  int64_t size() const { return p0.cols(); }
  // Fills r0_mrp from per-surfel rotation matrices (columns u0, v0, n0) given as a 9×N array.
  void SetFrames(const Eigen::Matrix<double, 9, Eigen::Dynamic>& r0);
  // "" when the arrays agree in size, else what is wrong.
  std::string Check() const;
};

// The warped state of one frame.
struct ImpostorFrames {
  Eigen::Matrix3Xd p;  // p* = Ψ(p0); p0 for a non-finite surfel with finite p0, else 0
  // Warped tangents u = J u0, v = J v0 (eq. 6), dimensionless; the splat is p* + radius (s u + t
  // v). Zero for a non-finite surfel.
  Eigen::Matrix3Xd u, v;
  // L = acq_from_object (eq. 10), a rotation, column-major 3×3 per column.
  Eigen::Matrix<double, 9, Eigen::Dynamic> acq_from_object;
  std::vector<FrameFallback> fallback;  // the fall-back taken per surfel

  int64_t size() const { return p.cols(); }
  Eigen::Map<const Eigen::Matrix3d> AcqFromObject(int64_t i) const {
    return Eigen::Map<const Eigen::Matrix3d>(acq_from_object.col(i).data());
  }
};

// How many surfels took each path.
struct ImpostorStats {
  int64_t surfels = 0;
  int64_t regular = 0;
  int64_t mirrored = 0;
  int64_t collapsed = 0;
  int64_t folded = 0;
  int64_t non_finite = 0;

  void Add(FrameFallback f);
  ImpostorStats& operator+=(const ImpostorStats& o);
  // "530000 surfels: 529990 regular, 4 mirrored, 6 collapsed, 0 folded, 0 non-finite".
  std::string Summary() const;
};

// Fills *frames (resized to the surfel count) for the warp of one frame. CHECKs options.Check()
// and surfels.Check().
ImpostorStats ComputeImpostorFrames(const Warp& warp, const ImpostorSurfels& surfels,
                                    const ImpostorOptions& options, ImpostorFrames* frames);

// One reflectance query mapped to acquisition space (paper eq. 2).
struct AcqQuery {
  Eigen::Vector3d p0, l, v;
};
// (p*, l*, v*) → (p0, L l*, L v*) for surfel i; p* is implied by the surfel.
inline AcqQuery MapQuery(const ImpostorSurfels& surfels, const ImpostorFrames& frames, int64_t i,
                         const Eigen::Vector3d& l_in_object, const Eigen::Vector3d& v_in_object) {
  const auto acq_from_object = frames.AcqFromObject(i);
  return {surfels.p0.col(i), acq_from_object * l_in_object, acq_from_object * v_in_object};
}

// Batch form: direction k of surfel surfel[k], mapped with that surfel's L, in parallel.
void MapDirections(const ImpostorFrames& frames, std::span<const int64_t> surfel,
                   const Eigen::Matrix3Xd& in_object, Eigen::Matrix3Xd* in_acq);

}  // namespace srf::render
