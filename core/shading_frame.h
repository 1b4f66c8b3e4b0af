#pragma once
// The rigid rotation of a surface frame under a warp: the paper's local impostor
// parameterization, eqs. 7–10. One construction for both users: the renderer feeds it tangents
// from central differences (eq. 6), the simulator's truth feeds it the exact Jacobian
// (sim/warped_truth.h), so the two agree by construction for the same rest frame and construction.
//
// Given the rest frame R0 = (u0, v0, n0) at p0 (acquisition space) and the warped tangents
// u = J u0, v = J v0 at p* = Ψ(p0):
//   n̄ = u×v / |u×v|                                              (7)
//   b = u/|u| + v/|v|,  b̄ = b/|b|                                 (8)
//   ū = (b̄ + b̄×n̄)/√2,  v̄ = (b̄ + n̄×b̄)/√2                        (9)
//   L(x) = R0 (ū, v̄, n̄)ᵀ x   maps an object-space direction to acquisition space   (10)
// (ū, v̄, n̄) is right-handed and orthonormal for every unit b̄ ⟂ n̄, so L is a rotation; it maps
// n̄ to n0, ū to u0 and v̄ to v0, and ū, v̄ lie symmetric about the bisector of u and v.
//
// Eqs. 8–9 depend on which orthonormal (u0, v0) the rest frame happens to have: when the warp
// stretches u0 and v0 by different amounts, turning (u0, v0) in the tangent plane turns the
// resulting ū by a different angle, so an anisotropic material's principal axis would follow the
// arbitrary basis the build chose (core TangentFrame) rather than the surface. FrameConstruction
// kPolar replaces eqs. 8–9 by the rotation part of the tangent map (the polar decomposition
// A = R S of the 2×2 map from (u0, v0) to an orthonormal basis (e1, e2) of the warped plane): with
// e1 = u/|u|, e2 = n̄×e1, A = [[|u|, e1·v], [0, e2·v]] and R's angle θ has
//   cos θ = (|u| + e2·v)/h,  sin θ = −(e1·v)/h,  h = |(|u| + e2·v, e1·v)|  (> 0: e2·v > 0),
//   ū = cos θ e1 + sin θ e2,  v̄ = −sin θ e1 + cos θ e2.
// R is the rotation nearest A, the same for every orthonormal choice of (u0, v0) (turning the
// basis by φ turns A by φ on the right, R likewise), and equal to eqs. 8–9 whenever |u| = |v|
// (conformal warps, and stretches symmetric about the bisector). It is still a rigid L that maps
// n̄ to n0. kBisector is eqs. 8–9 as printed; the simulator's truth uses it on the material's own
// tangent frame (a fibre direction is a physical choice, not an arbitrary one), the renderer uses
// kPolar on the surfels' frames. Mirrored warps (below) use eqs. 8–9 in both.
//
// Degenerate warps, each counted by the caller through the returned FrameFallback:
//   kMirrored   det J < 0, seen as (u×v)·w < 0 with w = J n0. The paper assumes L is a rotation
//               and leaves reflections out. u×v then points into the warped solid (the outward
//               normal is sign(det J) (u×v), since (Ja)×(Jb) = cof(J)(a×b)), so we take
//               n̄ = −u×v/|u×v| and keep eqs. 8–9: the frame stays right-handed and L a rotation,
//               the normal and the angles to it are right, and the tangent azimuth is mirrored
//               (ū lies nearer v, v̄ nearer u), which no rotation can avoid.
//   kCollapsed  the tangent plane collapses: |u| or |v| below kMinStretch, or the angle between
//               u and v below asin(kMinSine) with u·v ≥ 0. n̄ is undefined, so L is the inverse of
//               the rotation nearest to J ≈ (u, v, w) R0ᵀ (polar decomposition, by SVD); when J
//               vanishes altogether, L = identity.
//   kFolded     u and v antiparallel within asin(kMinSine) (then b ≈ 0, eq. 8 has no direction):
//               the surface folds over itself. Same fall-back as kCollapsed.
//   kNonFinite  any input NaN or Inf: L = identity.
// No path returns a NaN for finite input.

#include <cstdint>

#include <Eigen/Core>

namespace srf {

enum class FrameFallback : uint8_t { kNone = 0, kMirrored, kCollapsed, kFolded, kNonFinite };
const char* FrameFallbackName(FrameFallback f);

// How the orthogonalised tangents (ū, v̄) are chosen on the regular path (see above).
enum class FrameConstruction : uint8_t { kPolar, kBisector };

// Thresholds of the fall-backs. Derivatives of a warp are dimensionless (lengths over lengths),
// so the thresholds hold at every object scale.
inline constexpr double kMinStretch = 1e-9;  // |u|, |v| below this: the tangent vanished
inline constexpr double kMinSine = 1e-6;     // |u×v| / (|u||v|) below this: u ∥ v

// The warped frame F = (ū, v̄, n̄) in object space from u = J u0, v = J v0, w = J n0 and
// r0 = (u0, v0, n0). *frame is always a rotation matrix.
FrameFallback WarpedFrame(const Eigen::Vector3d& u, const Eigen::Vector3d& v,
                          const Eigen::Vector3d& w, const Eigen::Matrix3d& r0,
                          Eigen::Matrix3d* frame,
                          FrameConstruction construction = FrameConstruction::kPolar);

// L = acq_from_object = R0 Fᵀ (eq. 10) from the exact Jacobian J at p0, for the simulator's truth.
FrameFallback ShadingRotationFromJacobian(
    const Eigen::Matrix3d& jacobian, const Eigen::Matrix3d& r0, Eigen::Matrix3d* acq_from_object,
    FrameConstruction construction = FrameConstruction::kPolar);

}  // namespace srf
