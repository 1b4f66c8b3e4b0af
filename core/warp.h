#pragma once
// Warps Ψ: R³ → R³ of the impostor geometry (paper eq. 1), shared by the
// simulator's truth and the renderer.
//
// A warp maps a point in the acquisition frame to object space: p* = Ψ(p0). Every warp type is a
// plain parameter struct with
//   template <typename T> Vec3T<T> Evaluate(const Vec3T<T>& p) const;   // Ψ(p)
//   template <typename T> Mat3T<T> Jacobian(const Vec3T<T>& p) const;   // ∂Ψ/∂p, exact
// written once over the scalar type, so the same code runs with double and with Ceres jets, and
// tests compare the exact Jacobian with central differences. Call Prepare() after changing
// parameters: it normalises axes and caches derived matrices (Warp and WarpStack do this).
//
// Warps compose in a Warp (steps applied in order, Jacobian by the chain rule). A WarpStack holds
// layers whose parameters are keyed over time; WarpStack::At(t) is the Warp of one frame.
//
//   WarpStack stack = LoadWarpStack("configs/anims/wave.yaml");
//   Warp warp = stack.At(0.5);
//   Eigen::Vector3d p_in_object = warp.Evaluate(p_in_acq);
//   Eigen::Matrix3d J = warp.Jacobian(p_in_acq);
//
// Warps need not be invertible: the renderer never inverts them (paper section IV-B).

#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/geometry.h"

namespace srf {

class YamlMap;

template <typename T>
using Vec3T = Eigen::Matrix<T, 3, 1>;
template <typename T>
using Mat3T = Eigen::Matrix<T, 3, 3>;

namespace warp_internal {

// sin(x)/x and (1 - cos x)/x, by their series near 0 so that a bend of zero curvature is exactly
// the identity and has no 0/0.
template <typename T>
T SinOverX(const T& x) {
  using std::abs;
  using std::sin;
  if (abs(x) < T(1e-4)) return T(1) - x * x / T(6);
  return sin(x) / x;
}
template <typename T>
T OneMinusCosOverX(const T& x) {
  using std::abs;
  using std::cos;
  if (abs(x) < T(1e-4)) return x / T(2) - x * x * x / T(24);
  return (T(1) - cos(x)) / x;
}
template <typename T>
T Clamp01(const T& x) {
  if (x < T(0)) return T(0);
  if (x > T(1)) return T(1);
  return x;
}

}  // namespace warp_internal

// Ψ(p) = R (p − c) + c + t: rotation R about the pivot c, then translation t.
struct RigidWarp {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d center_m = Eigen::Vector3d::Zero();

  void Prepare();
  template <typename T>
  Vec3T<T> Evaluate(const Vec3T<T>& p) const {
    return r_.cast<T>() * (p - center_m.cast<T>()) + (center_m + translation_m).cast<T>();
  }
  template <typename T>
  Mat3T<T> Jacobian(const Vec3T<T>&) const {
    return r_.cast<T>();
  }
  template <class V>
  void ForEachParam(V& v) {
    v.Rotation(rotation);
    v.Vector(translation_m);
    v.Vector(center_m);
  }

  Eigen::Matrix3d r_ = Eigen::Matrix3d::Identity();  // derived: rotation as a matrix
};

// Ψ(p) = A (p − c) + c + t for any 3×3 A: shear, non-uniform scale, and (det A < 0) mirroring.
struct AffineWarp {
  Eigen::Matrix3d matrix = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d center_m = Eigen::Vector3d::Zero();

  void Prepare() {}
  template <typename T>
  Vec3T<T> Evaluate(const Vec3T<T>& p) const {
    return matrix.cast<T>() * (p - center_m.cast<T>()) + (center_m + translation_m).cast<T>();
  }
  template <typename T>
  Mat3T<T> Jacobian(const Vec3T<T>&) const {
    return matrix.cast<T>();
  }
  template <class V>
  void ForEachParam(V& v) {
    for (int i = 0; i < 9; ++i) v.Scalar(matrix.data()[i]);
    v.Vector(translation_m);
    v.Vector(center_m);
  }
};

// The wave of the paper's Fig. 13: a displacement along d that is a sine of the position along a,
//   Ψ(p) = p + A d sin(2π (a·p)/λ + φ),   J = I + A (2π/λ) cos(2π (a·p)/λ + φ) d aᵀ.
struct SinusoidalWarp {
  Eigen::Vector3d displacement_axis = Eigen::Vector3d::UnitX();  // d, normalised by Prepare
  Eigen::Vector3d along_axis = Eigen::Vector3d::UnitZ();         // a, normalised by Prepare
  double amplitude_m = 0;                                        // A
  double wavelength_m = 1;                                       // λ > 0
  double phase_rad = 0;                                          // φ

  void Prepare();
  template <typename T>
  Vec3T<T> Evaluate(const Vec3T<T>& p) const {
    using std::sin;
    const T arg = T(k_) * along_axis.cast<T>().dot(p) + T(phase_rad);
    return p + displacement_axis.cast<T>() * (T(amplitude_m) * sin(arg));
  }
  template <typename T>
  Mat3T<T> Jacobian(const Vec3T<T>& p) const {
    using std::cos;
    const T arg = T(k_) * along_axis.cast<T>().dot(p) + T(phase_rad);
    return Mat3T<T>::Identity() + (T(amplitude_m * k_) * cos(arg)) * displacement_axis.cast<T>() *
                                      along_axis.cast<T>().transpose();
  }
  template <class V>
  void ForEachParam(V& v) {
    v.Axis(displacement_axis);
    v.Axis(along_axis);
    v.Scalar(amplitude_m);
    v.Positive(wavelength_m);
    v.Scalar(phase_rad);
  }

  double k_ = 2 * std::numbers::pi;  // derived: 2π/λ
};

// A bend of the spine axis a towards d with curvature κ (radians per metre of spine), after
// Barr (1984). With s = a·(p−c), h = d·(p−c), w = k·(p−c), k = a×d, θ = κ s:
//   Ψ(p) = c + w k + ((1 − cos θ)/κ + h cos θ) d + (sin θ/κ − h sin θ) a,
//   ∂Ψ/∂s = (1 − κh)(sin θ d + cos θ a),  ∂Ψ/∂h = cos θ d − sin θ a,  ∂Ψ/∂w = k,
// so det J = 1 − κh: points beyond the centre of curvature (h > 1/κ) are turned inside out.
struct BendWarp {
  Eigen::Vector3d center_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();    // a, the spine; normalised by Prepare
  Eigen::Vector3d toward = Eigen::Vector3d::UnitX();  // d, made orthonormal to a by Prepare
  double curvature_rad_per_m = 0;                     // κ

  void Prepare();
  template <typename T>
  Vec3T<T> Evaluate(const Vec3T<T>& p) const {
    using std::cos;
    using std::sin;
    const Vec3T<T> q = p - center_m.cast<T>();
    const T s = axis.cast<T>().dot(q), h = toward.cast<T>().dot(q), w = k_.cast<T>().dot(q);
    const T kappa(curvature_rad_per_m);
    const T theta = kappa * s;
    const T along = s * warp_internal::SinOverX(theta) - h * sin(theta);
    const T across = s * warp_internal::OneMinusCosOverX(theta) + h * cos(theta);
    return center_m.cast<T>() + w * k_.cast<T>() + across * toward.cast<T>() +
           along * axis.cast<T>();
  }
  template <typename T>
  Mat3T<T> Jacobian(const Vec3T<T>& p) const {
    using std::cos;
    using std::sin;
    const Vec3T<T> q = p - center_m.cast<T>();
    const T s = axis.cast<T>().dot(q), h = toward.cast<T>().dot(q);
    const T kappa(curvature_rad_per_m);
    const T theta = kappa * s, c = cos(theta), sn = sin(theta);
    const Vec3T<T> a = axis.cast<T>(), d = toward.cast<T>(), k = k_.cast<T>();
    const Vec3T<T> ds = (T(1) - kappa * h) * (sn * d + c * a);
    const Vec3T<T> dh = c * d - sn * a;
    return ds * a.transpose() + dh * d.transpose() + k * k.transpose();
  }
  template <class V>
  void ForEachParam(V& v) {
    v.Vector(center_m);
    v.Axis(axis);
    v.Axis(toward);
    v.Scalar(curvature_rad_per_m);
  }

  Eigen::Vector3d k_ = Eigen::Vector3d::UnitY();  // derived: a × d
};

// A twist about the axis a through c by τ radians per metre along a (Barr 1984): with
// q = p − c, θ = τ a·q and R(θ) the rotation about a,
//   Ψ(p) = c + R(θ) q,   J = R(θ) + τ (a × R(θ) q) aᵀ,   det J = 1.
struct TwistWarp {
  Eigen::Vector3d center_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  // normalised by Prepare
  double rate_rad_per_m = 0;                        // τ

  void Prepare();
  template <typename T>
  Vec3T<T> Evaluate(const Vec3T<T>& p) const {
    const Vec3T<T> q = p - center_m.cast<T>();
    return center_m.cast<T>() + Rotate(q, T(rate_rad_per_m) * axis.cast<T>().dot(q));
  }
  template <typename T>
  Mat3T<T> Jacobian(const Vec3T<T>& p) const {
    const Vec3T<T> q = p - center_m.cast<T>(), a = axis.cast<T>();
    const T theta = T(rate_rad_per_m) * a.dot(q);
    Mat3T<T> r;
    for (int i = 0; i < 3; ++i) r.col(i) = Rotate(Vec3T<T>(Mat3T<T>::Identity().col(i)), theta);
    return r + (T(rate_rad_per_m) * a.cross(Rotate(q, theta))) * a.transpose();
  }
  template <class V>
  void ForEachParam(V& v) {
    v.Vector(center_m);
    v.Axis(axis);
    v.Scalar(rate_rad_per_m);
  }

 private:
  // Rodrigues' formula: R(θ) x = x cos θ + (a × x) sin θ + a (a·x)(1 − cos θ).
  template <typename T>
  Vec3T<T> Rotate(const Vec3T<T>& x, const T& theta) const {
    using std::cos;
    using std::sin;
    const Vec3T<T> a = axis.cast<T>();
    const T c = cos(theta);
    return x * c + a.cross(x) * sin(theta) + a * (a.dot(x) * (T(1) - c));
  }
};

// A linear taper: the cross-section perpendicular to a is scaled by f(s) = 1 + r s about the
// axis, s = a·(p − c):
//   Ψ(p) = c + s a + f(s) (q − s a),   J = a aᵀ + f(s)(I − a aᵀ) + r (q − s a) aᵀ,  det J = f².
// The cross-section collapses where f = 0 (s = −1/r).
struct TaperWarp {
  Eigen::Vector3d center_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  // normalised by Prepare
  double rate_per_m = 0;                            // r

  void Prepare();
  template <typename T>
  Vec3T<T> Evaluate(const Vec3T<T>& p) const {
    const Vec3T<T> q = p - center_m.cast<T>(), a = axis.cast<T>();
    const T s = a.dot(q);
    return center_m.cast<T>() + s * a + (T(1) + T(rate_per_m) * s) * (q - s * a);
  }
  template <typename T>
  Mat3T<T> Jacobian(const Vec3T<T>& p) const {
    const Vec3T<T> q = p - center_m.cast<T>(), a = axis.cast<T>();
    const T s = a.dot(q), f = T(1) + T(rate_per_m) * s;
    const Mat3T<T> aa = a * a.transpose();
    return aa + f * (Mat3T<T>::Identity() - aa) + (T(rate_per_m) * (q - s * a)) * a.transpose();
  }
  template <class V>
  void ForEachParam(V& v) {
    v.Vector(center_m);
    v.Axis(axis);
    v.Scalar(rate_per_m);
  }
};

// Anisotropic stretch (the paper's Fig. 15): scale factors along the axes of a rotated frame
// about c, S = Q diag(scale) Qᵀ, faded out with distance r = |p − c| between the inner and outer
// radius so that only a part of the object stretches:
//   Ψ(p) = p + m(p) (S − I)(p − c),   m = 1 − smoothstep((r − r_in)/(r_out − r_in)),
//   J = I + m (S − I) + (S − I)(p − c) ∇mᵀ.
// outer_radius_m = 0 stretches everywhere (m = 1), which is an affine warp.
struct StretchWarp {
  Eigen::Vector3d center_m = Eigen::Vector3d::Zero();
  Eigen::Quaterniond axes = Eigen::Quaterniond::Identity();  // Q: its columns are the axes
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  double inner_radius_m = 0;
  double outer_radius_m = 0;

  void Prepare();
  template <typename T>
  Vec3T<T> Evaluate(const Vec3T<T>& p) const {
    const Vec3T<T> q = p - center_m.cast<T>();
    T m;
    Vec3T<T> grad;
    Mask(q, &m, &grad);
    return p + m * (s_minus_i_.cast<T>() * q);
  }
  template <typename T>
  Mat3T<T> Jacobian(const Vec3T<T>& p) const {
    const Vec3T<T> q = p - center_m.cast<T>();
    T m;
    Vec3T<T> grad;
    Mask(q, &m, &grad);
    const Mat3T<T> s = s_minus_i_.cast<T>();
    return Mat3T<T>::Identity() + m * s + (s * q) * grad.transpose();
  }
  template <class V>
  void ForEachParam(V& v) {
    v.Vector(center_m);
    v.Rotation(axes);
    v.Vector(scale);
    v.Scalar(inner_radius_m);
    v.Scalar(outer_radius_m);
  }

  Eigen::Matrix3d s_minus_i_ = Eigen::Matrix3d::Zero();  // derived: S − I

 private:
  template <typename T>
  void Mask(const Vec3T<T>& q, T* m, Vec3T<T>* grad) const {
    using std::sqrt;
    grad->setZero();
    *m = T(1);
    if (!(outer_radius_m > 0)) return;
    const T r2 = q.squaredNorm();
    if (r2 <= T(inner_radius_m * inner_radius_m)) return;
    if (r2 >= T(outer_radius_m * outer_radius_m)) {
      *m = T(0);
      return;
    }
    const T r = sqrt(r2);
    const T width(outer_radius_m - inner_radius_m);
    const T x = (r - T(inner_radius_m)) / width;
    *m = T(1) - x * x * (T(3) - T(2) * x);
    // dm/dr = −6x(1 − x)/width, ∇r = q/r.
    *grad = q * (-T(6) * x * (T(1) - x) / (width * r));
  }
};

// Free-form deformation on a box lattice (Sederberg and Parry 1986): with local coordinates
// s = (p − origin)/size in [0,1]³ and control-point displacements D_ijk,
//   Ψ(p) = p + Σ_ijk B_i^l(s_x) B_j^m(s_y) B_k^n(s_z) D_ijk,
// B the Bernstein polynomials. A point outside the box moves with the nearest point of the box
// (local coordinates clamped), so Ψ is continuous everywhere; keep the displacements on the
// box's faces zero to leave the outside still. Displacement (i, j, k) is at index
// i + (l+1)(j + (m+1) k).
struct LatticeWarp {
  static constexpr int kMaxDivisions = 15;  // Bernstein degrees above this lose precision

  Eigen::Vector3d origin_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d size_m = Eigen::Vector3d::Ones();
  std::array<int, 3> divisions = {1, 1, 1};  // (l, m, n), 1..kMaxDivisions
  std::vector<Eigen::Vector3d> displacements_m;

  void Prepare();
  int PointCount() const { return (divisions[0] + 1) * (divisions[1] + 1) * (divisions[2] + 1); }

  template <typename T>
  Vec3T<T> Evaluate(const Vec3T<T>& p) const {
    Basis<T> b[3];
    Bases(p, b);
    return p + Sum(b[0].value, b[1].value, b[2].value);
  }
  template <typename T>
  Mat3T<T> Jacobian(const Vec3T<T>& p) const {
    Basis<T> b[3];
    Bases(p, b);
    Mat3T<T> j = Mat3T<T>::Identity();
    j.col(0) += Sum(b[0].slope, b[1].value, b[2].value) / T(size_m.x());
    j.col(1) += Sum(b[0].value, b[1].slope, b[2].value) / T(size_m.y());
    j.col(2) += Sum(b[0].value, b[1].value, b[2].slope) / T(size_m.z());
    return j;
  }
  template <class V>
  void ForEachParam(V& v) {
    v.Vector(origin_m);
    v.Positive(size_m.x());
    v.Positive(size_m.y());
    v.Positive(size_m.z());
    for (auto& d : displacements_m) v.Vector(d);
  }

 private:
  template <typename T>
  struct Basis {
    std::array<T, kMaxDivisions + 1> value, slope;  // B_i(s) and dB_i/ds
  };
  // B_i^n(s) = C(n,i) s^i (1−s)^(n−i);  dB_i^n/ds = n (B_{i−1}^{n−1} − B_i^{n−1}), zero where the
  // coordinate is clamped.
  template <typename T>
  void Bases(const Vec3T<T>& p, Basis<T>* b) const {
    for (int axis = 0; axis < 3; ++axis) {
      const int n = divisions[axis];
      const T raw = (p[axis] - T(origin_m[axis])) / T(size_m[axis]);
      const T s = warp_internal::Clamp01(raw);
      const bool clamped = raw < T(0) || raw > T(1);
      std::array<T, kMaxDivisions + 2> pow_s, pow_t;
      pow_s[0] = T(1);
      pow_t[0] = T(1);
      for (int i = 1; i <= n; ++i) {
        pow_s[i] = pow_s[i - 1] * s;
        pow_t[i] = pow_t[i - 1] * (T(1) - s);
      }
      for (int i = 0; i <= n; ++i) b[axis].value[i] = T(binomial_[n][i]) * pow_s[i] * pow_t[n - i];
      for (int i = 0; i <= n; ++i) {
        T lower(0), upper(0);  // B_{i−1}^{n−1}, B_i^{n−1}
        if (i >= 1) lower = T(binomial_[n - 1][i - 1]) * pow_s[i - 1] * pow_t[n - i];
        if (i <= n - 1) upper = T(binomial_[n - 1][i]) * pow_s[i] * pow_t[n - 1 - i];
        b[axis].slope[i] = clamped ? T(0) : T(n) * (lower - upper);
      }
    }
  }
  template <typename T>
  Vec3T<T> Sum(const std::array<T, kMaxDivisions + 1>& bx,
               const std::array<T, kMaxDivisions + 1>& by,
               const std::array<T, kMaxDivisions + 1>& bz) const {
    Vec3T<T> out = Vec3T<T>::Zero();
    const int nx = divisions[0] + 1, ny = divisions[1] + 1, nz = divisions[2] + 1;
    for (int k = 0; k < nz; ++k)
      for (int j = 0; j < ny; ++j) {
        const T wjk = by[j] * bz[k];
        for (int i = 0; i < nx; ++i)
          out += (bx[i] * wjk) * displacements_m[i + nx * (j + ny * k)].cast<T>();
      }
    return out;
  }

  double binomial_[kMaxDivisions + 1][kMaxDivisions + 1] = {};  // derived: C(n, i)
};

// Linear blend skinning with bones. A bone has a rest pose acq_from_bone and a posed pose
// object_from_bone; its segment runs from the bone origin along the bone's +z for length_m.
// Weights come from position, so no per-vertex data is needed: with d_b the distance from the
// rest point p to bone b's rest segment and r_b its falloff,
//   w_b ∝ exp(−d_b² / 2r_b²), Σ_b w_b = 1 (a softmax, shifted by the largest exponent so it never
//   underflows far from every bone),
//   Ψ(p) = Σ_b w_b M_b p,  M_b = object_from_bone_b · (acq_from_bone_b)⁻¹,
//   J = Σ_b w_b R_b + Σ_b (M_b p)(∇w_b)ᵀ,  ∇w_b = w_b (g_b − Σ_c w_c g_c),  g_b = −(p − c_b)/r_b²
// with c_b the nearest point of the segment (d² is C¹ everywhere, so J is continuous).
struct Bone {
  Rigid3d acq_from_bone;     // rest pose
  Rigid3d object_from_bone;  // posed
  double length_m = 0;
  double falloff_m = 0.1;  // r_b > 0
};

struct SkinningWarp {
  std::vector<Bone> bones;  // at least one

  void Prepare();
  template <typename T>
  Vec3T<T> Evaluate(const Vec3T<T>& p) const {
    using std::exp;
    // One pass (the renderer's hot path): the sums are rescaled whenever a larger exponent
    // appears, so every exp() argument is <= 0.
    Vec3T<T> sum_x = Vec3T<T>::Zero();
    T sum_w(0), top(0);
    for (size_t b = 0; b < bones.size(); ++b) {
      Vec3T<T> c;
      const T e = Exponent(b, p, &c);
      if (b == 0) {
        top = e;
      } else if (e > top) {
        const T rescale = exp(top - e);
        sum_w *= rescale;
        sum_x *= rescale;
        top = e;
      }
      const T w = exp(e - top);
      sum_w += w;
      sum_x += w * Moved(b, p);
    }
    return sum_x / sum_w;
  }
  template <typename T>
  Mat3T<T> Jacobian(const Vec3T<T>& p) const {
    Vec3T<T> sum_x = Vec3T<T>::Zero(), sum_g = Vec3T<T>::Zero();
    Mat3T<T> sum_r = Mat3T<T>::Zero(), sum_xg = Mat3T<T>::Zero();
    T sum_w(0);
    const T top = TopExponent(p);
    for (size_t b = 0; b < bones.size(); ++b) {
      Vec3T<T> c;
      const T w = Weight(b, p, top, &c);
      const Vec3T<T> x = Moved(b, p);
      const Vec3T<T> g = -(p - c) / T(bones[b].falloff_m * bones[b].falloff_m);
      sum_w += w;
      sum_x += w * x;
      sum_g += w * g;
      sum_r += w * derived_[b].r.cast<T>();
      sum_xg += (w * x) * g.transpose();
    }
    return (sum_r + sum_xg - sum_x * (sum_g / sum_w).transpose()) / sum_w;
  }
  template <class V>
  void ForEachParam(V& v) {
    for (auto& b : bones) {
      v.Rotation(b.acq_from_bone.rotation);
      v.Vector(b.acq_from_bone.translation);
      v.Rotation(b.object_from_bone.rotation);
      v.Vector(b.object_from_bone.translation);
      v.Positive(b.length_m);
      v.Positive(b.falloff_m);
    }
  }

 private:
  struct Derived {
    Eigen::Matrix3d r;              // rotation of M_b
    Eigen::Vector3d t;              // translation of M_b
    Eigen::Vector3d head, segment;  // rest segment: head + [0,1] segment
  };
  template <typename T>
  Vec3T<T> Moved(size_t b, const Vec3T<T>& p) const {
    return derived_[b].r.cast<T>() * p + derived_[b].t.cast<T>();
  }
  // Nearest point c of bone b's rest segment to p, and −|p − c|²/2r².
  template <typename T>
  T Exponent(size_t b, const Vec3T<T>& p, Vec3T<T>* c) const {
    const Derived& d = derived_[b];
    const double len2 = d.segment.squaredNorm();
    T t(0);
    if (len2 > 0)
      t = warp_internal::Clamp01(d.segment.cast<T>().dot(p - d.head.cast<T>()) / T(len2));
    *c = d.head.cast<T>() + t * d.segment.cast<T>();
    return -(p - *c).squaredNorm() / T(2 * bones[b].falloff_m * bones[b].falloff_m);
  }
  template <typename T>
  T TopExponent(const Vec3T<T>& p) const {
    Vec3T<T> c;
    T top = Exponent(0, p, &c);
    for (size_t b = 1; b < bones.size(); ++b) {
      const T e = Exponent(b, p, &c);
      if (e > top) top = e;
    }
    return top;
  }
  template <typename T>
  T Weight(size_t b, const Vec3T<T>& p, const T& top, Vec3T<T>* c) const {
    using std::exp;
    return exp(Exponent(b, p, c) - top);
  }

  std::vector<Derived> derived_;
};

using WarpStep = std::variant<RigidWarp, AffineWarp, SinusoidalWarp, BendWarp, TwistWarp, TaperWarp,
                              StretchWarp, LatticeWarp, SkinningWarp>;

// The type name used in config files ("rigid", "sinusoidal", ...).
const char* WarpTypeName(const WarpStep& step);

// Why a warp's parameters are invalid (not finite, a zero axis, a non-positive wavelength, a
// lattice with the wrong number of displacements ...), or "" when they are valid.
std::string CheckWarpStep(const WarpStep& step);

// The step scaled in its parameters by `amount`: 0 is the identity, 1 the step itself, between
// and beyond a proportion of it (srf view's warp sliders). What is scaled, per type: rigid and
// skinning rotations are slerped from the identity (the rest pose) and their translations
// scaled; affine I + a (A − I) and a t; sinusoidal the amplitude, bend the curvature, twist and
// taper the rate; stretch the scale as s^a (per axis, so it stays positive; 1 + a (s − 1) for
// a scale ≤ 0); lattice the
// displacements. Centres, axes, wavelengths and lattice extents are kept, so for a finite
// amount the result is valid (CheckWarpStep) whenever the step is; like a warp file, it may fold
// space (an affine of det ≤ 0 at some amount, a taper through zero), which the renderer takes.
WarpStep WarpAmount(const WarpStep& step, double amount);

// The step as one YAML flow map in the format ParseWarpStack reads, a layer without keys
// ("{type: bend, angle_deg_per_m: 90, ...}"): every parameter written, numbers in the shortest
// form that reads back to the same double (rotations through their axis and angle, so they read
// back to within rounding).
std::string WarpStepToYaml(const WarpStep& step);

// A composition Ψ = Ψ_n ∘ … ∘ Ψ_1 of warps, applied in order; the empty warp is the identity.
class Warp {
 public:
  Warp() = default;
  // CHECKs every step with CheckWarpStep, then calls its Prepare().
  explicit Warp(std::vector<WarpStep> steps);

  template <typename T>
  Vec3T<T> Evaluate(const Vec3T<T>& p) const {
    Vec3T<T> x = p;
    for (const WarpStep& step : steps_)
      x = std::visit([&](const auto& w) -> Vec3T<T> { return w.template Evaluate<T>(x); }, step);
    return x;
  }
  Eigen::Vector3d Evaluate(const Eigen::Vector3d& p) const { return Evaluate<double>(p); }

  // Chain rule: J = J_n(x_{n−1}) ⋯ J_1(p), x_k the point after step k.
  template <typename T>
  Mat3T<T> Jacobian(const Vec3T<T>& p) const {
    Vec3T<T> x = p;
    Mat3T<T> j = Mat3T<T>::Identity();
    for (const WarpStep& step : steps_) {
      std::visit(
          [&](const auto& w) {
            j = w.template Jacobian<T>(x) * j;
            x = w.template Evaluate<T>(x);
          },
          step);
    }
    return j;
  }
  Eigen::Matrix3d Jacobian(const Eigen::Vector3d& p) const { return Jacobian<double>(p); }

  // Warps many points in place, dispatching once per step rather than once per point, so the
  // loop over points has no indirect call.
  void EvaluateInPlace(std::span<Eigen::Vector3d> points) const;

  bool IsIdentity() const { return steps_.empty(); }
  const std::vector<WarpStep>& steps() const { return steps_; }

 private:
  std::vector<WarpStep> steps_;
};

// How a keyed parameter moves between keys. Rotations are slerped along the shorter arc, so key
// a turn in steps of less than 180 degrees.
enum class Interpolation {
  kLinear,      // piecewise linear; rotations slerped
  kSmoothstep,  // eased at every key (3u² − 2u³), velocity zero at keys
  kCatmullRom,  // C¹ through the keys (Barry-Goldman form with the key times, slerps for
                // rotations); may overshoot, positive parameters are kept above zero
};

// One layer of a stack: the same warp type at increasing key times.
struct KeyedWarp {
  std::vector<double> times_s;
  std::vector<WarpStep> keys;  // same type and structure (lattice size, bone count) in all
  Interpolation interpolation = Interpolation::kLinear;
};

// Why a layer is invalid, or "" when it is valid: empty, types or structure differ between keys,
// times not strictly increasing, an axis turning by 90° or more between keys (it would pass near
// zero length when interpolated).
std::string CheckKeyedWarp(const KeyedWarp& layer);

// Layers keyed over time; At(t) is the warp of frame time t (held constant before the first and
// after the last key).
class WarpStack {
 public:
  // CHECKs CheckKeyedWarp(layer) is "".
  void Add(KeyedWarp layer);
  Warp At(double time_s) const;
  // The same with layer i scaled by amounts[i] (WarpAmount; amounts.size() == size() and finite
  // amounts, CHECKed). All amounts 1: At(t) itself.
  Warp At(double time_s, std::span<const double> amounts) const;
  size_t size() const { return layers_.size(); }
  const KeyedWarp& layer(size_t i) const { return layers_[i].keyed; }

 private:
  struct Layer {
    KeyedWarp keyed;
    std::vector<std::vector<double>> scalars;                // per key, the flattened parameters
    std::vector<std::vector<Eigen::Quaterniond>> rotations;  // per key, the rotations
  };
  std::vector<Layer> layers_;
};

// Parses a list of warp layers under `key` of `parent`:
//
//   warps:
//     - type: sinusoidal               # rigid affine sinusoidal bend twist taper stretch
//       amplitude_m: 0.01              #   lattice skinning
//       wavelength_m: 0.2
//     - type: twist
//       interpolation: catmull_rom     # linear (default), smoothstep, catmull_rom
//       keys:
//         - {time_s: 0, angle_deg_per_m: 0}
//         - {time_s: 2, angle_deg_per_m: 90}
//
// A layer without `keys` holds its parameters directly. In a keyed layer a key may leave out a
// parameter; it keeps the previous key's value. Unknown keys, wrong types and invalid values throw
// InputError naming the key and its line. Parameters per type (defaults in brackets; a key
// without a default is required in the first key of a layer):
//   rigid       rotation_axis [0,0,1], rotation_deg [0], translation_m [0,0,0], center_m [0,0,0]
//   affine      matrix (9 numbers, row-major) [identity], translation_m, center_m [0,0,0]
//   sinusoidal  amplitude_m, wavelength_m (> 0), phase_deg [0], displacement_axis [1,0,0],
//               along_axis [0,0,1]
//   bend        angle_deg_per_m, center_m [0,0,0], axis [0,0,1], toward [1,0,0]
//   twist       angle_deg_per_m, center_m [0,0,0], axis [0,0,1]
//   taper       rate_per_m, center_m [0,0,0], axis [0,0,1]
//   stretch     scale (3 numbers), center_m [0,0,0], rotation_axis, rotation_deg [0],
//               inner_radius_m [0], outer_radius_m [0 = everywhere]
//   lattice     origin_m, size_m (> 0), divisions (3 integers 1..15), displacements_m (a list
//               of [x,y,z], one per control point)
//   skinning    bones: a list of {name, length_m, falloff_m (> 0), rest: {rotation_axis,
//               rotation_deg, translation_m}, posed: {same}}
WarpStack ParseWarpStack(YamlMap& parent, const std::string& key = "warps");
// A file whose top level holds `warps:` only.
WarpStack LoadWarpStack(const std::string& file);
// The same from text; `file` names it in errors.
WarpStack LoadWarpStackFromString(const std::string& text, const std::string& file);

}  // namespace srf
