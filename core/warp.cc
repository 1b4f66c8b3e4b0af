#include "core/warp.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <type_traits>

#include <fmt/format.h>

#include "core/check.h"
#include "core/error.h"
#include "core/yaml_map.h"

namespace srf {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;
// Lower bound for positive parameters after an overshooting interpolation.
constexpr double kTinyPositive = 1e-12;

// Flattens a warp's keyed parameters (ForEachParam) into scalars and rotations, and back.
struct Packer {
  std::vector<double>* scalars;
  std::vector<Eigen::Quaterniond>* rotations;
  void Scalar(double& x) { scalars->push_back(x); }
  void Positive(double& x) { scalars->push_back(x); }
  void Vector(Eigen::Vector3d& x) { scalars->insert(scalars->end(), x.data(), x.data() + 3); }
  void Axis(Eigen::Vector3d& x) { Vector(x); }
  void Rotation(Eigen::Quaterniond& x) { rotations->push_back(x.normalized()); }
};

struct Unpacker {
  const double* scalars;
  const Eigen::Quaterniond* rotations;
  void Scalar(double& x) { x = *scalars++; }
  void Positive(double& x) { x = std::max(*scalars++, kTinyPositive); }
  void Vector(Eigen::Vector3d& x) {
    for (int i = 0; i < 3; ++i) x[i] = *scalars++;
  }
  void Axis(Eigen::Vector3d& x) { Vector(x); }
  void Rotation(Eigen::Quaterniond& x) { x = (rotations++)->normalized(); }
};

struct AxisCollector {
  std::vector<Eigen::Vector3d> axes;
  void Scalar(double&) {}
  void Positive(double&) {}
  void Vector(Eigen::Vector3d&) {}
  void Axis(Eigen::Vector3d& x) { axes.push_back(x); }
  void Rotation(Eigen::Quaterniond&) {}
};

void Pack(WarpStep step, std::vector<double>* scalars, std::vector<Eigen::Quaterniond>* rotations) {
  Packer p{scalars, rotations};
  std::visit([&](auto& w) { w.ForEachParam(p); }, step);
}

std::vector<Eigen::Vector3d> Axes(WarpStep step) {
  AxisCollector c;
  std::visit([&](auto& w) { w.ForEachParam(c); }, step);
  return c.axes;
}

// Spherical interpolation from a (x = 0) to b (x = 1) on the shorter arc; x outside [0, 1]
// extrapolates along the same great circle (needed by the Catmull-Rom phantom keys).
Eigen::Quaterniond Slerp(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b, double x) {
  Eigen::Quaterniond d = a.conjugate() * b;
  if (d.w() < 0) d.coeffs() = -d.coeffs();
  const Eigen::AngleAxisd aa(d);
  return (a * Eigen::Quaterniond(Eigen::AngleAxisd(x * aa.angle(), aa.axis()))).normalized();
}
double Lerp(double a, double b, double x) { return a + (b - a) * x; }

// Non-uniform Catmull-Rom through p1 (time t1) and p2 (t2) in the pyramidal form of Barry and
// Goldman (1988), which needs only interpolation between pairs, so the same code runs on scalars
// (Lerp) and rotations (Slerp).
template <typename V, typename L>
V BarryGoldman(const V* p, const double* t, double x, L lerp) {
  auto f = [x](double a, double b) { return (x - a) / (b - a); };
  const V a1 = lerp(p[0], p[1], f(t[0], t[1]));
  const V a2 = lerp(p[1], p[2], f(t[1], t[2]));
  const V a3 = lerp(p[2], p[3], f(t[2], t[3]));
  const V b1 = lerp(a1, a2, f(t[0], t[2]));
  const V b2 = lerp(a2, a3, f(t[1], t[3]));
  return lerp(b1, b2, f(t[1], t[2]));
}

bool AllFinite(WarpStep step) {
  std::vector<double> s;
  std::vector<Eigen::Quaterniond> q;
  Pack(std::move(step), &s, &q);
  for (double x : s)
    if (!std::isfinite(x)) return false;
  for (const auto& r : q)
    if (!r.coeffs().allFinite() || r.norm() < 1e-6) return false;
  return true;
}

}  // namespace

void RigidWarp::Prepare() {
  rotation.normalize();
  r_ = rotation.toRotationMatrix();
}

void SinusoidalWarp::Prepare() {
  displacement_axis.normalize();
  along_axis.normalize();
  k_ = 2 * std::numbers::pi / wavelength_m;
}

void BendWarp::Prepare() {
  axis.normalize();
  toward = (toward - toward.dot(axis) * axis).normalized();
  k_ = axis.cross(toward);
}

void TwistWarp::Prepare() { axis.normalize(); }

void TaperWarp::Prepare() { axis.normalize(); }

void StretchWarp::Prepare() {
  axes.normalize();
  const Eigen::Matrix3d q = axes.toRotationMatrix();
  s_minus_i_ = q * (scale - Eigen::Vector3d::Ones()).asDiagonal() * q.transpose();
}

void LatticeWarp::Prepare() {
  for (int d : divisions) CHECK(d >= 1 && d <= kMaxDivisions);
  CHECK(int(displacements_m.size()) == PointCount());
  for (int n = 0; n <= kMaxDivisions; ++n) {
    binomial_[n][0] = 1;
    for (int i = 1; i <= n; ++i) binomial_[n][i] = binomial_[n][i - 1] * (n - i + 1) / i;
  }
}

void SkinningWarp::Prepare() {
  CHECK(!bones.empty());
  derived_.clear();
  for (const Bone& b : bones) {
    const Rigid3d m = b.object_from_bone * b.acq_from_bone.Inverse();
    derived_.push_back({m.RotationMatrix(), m.translation, b.acq_from_bone.translation,
                        b.acq_from_bone.rotation * Eigen::Vector3d(0, 0, b.length_m)});
  }
}

const char* WarpTypeName(const WarpStep& step) {
  static constexpr const char* kNames[] = {"rigid", "affine",  "sinusoidal", "bend",    "twist",
                                           "taper", "stretch", "lattice",    "skinning"};
  static_assert(std::size(kNames) == std::variant_size_v<WarpStep>);
  return kNames[step.index()];
}

std::string CheckWarpStep(const WarpStep& step) {
  if (!AllFinite(step)) return "a parameter is not finite";
  for (const auto& a : Axes(step))
    if (!(a.norm() > 1e-12)) return "an axis has zero length";
  if (const auto* s = std::get_if<SinusoidalWarp>(&step); s && !(s->wavelength_m > 0))
    return "wavelength_m must be positive";
  if (const auto* b = std::get_if<BendWarp>(&step);
      b && !(b->toward.normalized().cross(b->axis.normalized()).norm() > 1e-6))
    return "toward must not be parallel to axis";
  if (const auto* s = std::get_if<StretchWarp>(&step)) {
    if (s->inner_radius_m < 0 || s->outer_radius_m < 0) return "radii must not be negative";
    if (s->outer_radius_m > 0 && !(s->outer_radius_m > s->inner_radius_m))
      return "outer_radius_m must exceed inner_radius_m";
  }
  if (const auto* l = std::get_if<LatticeWarp>(&step)) {
    for (int d : l->divisions)
      if (d < 1 || d > LatticeWarp::kMaxDivisions)
        return fmt::format("divisions must be 1..{}", LatticeWarp::kMaxDivisions);
    if (!(l->size_m.minCoeff() > 0)) return "size_m must be positive";
    if (int(l->displacements_m.size()) != l->PointCount())
      return fmt::format("expected {} displacements, got {}", l->PointCount(),
                         l->displacements_m.size());
  }
  if (const auto* s = std::get_if<SkinningWarp>(&step)) {
    if (s->bones.empty()) return "at least one bone is needed";
    for (const Bone& b : s->bones)
      if (!(b.falloff_m > 0) || !(b.length_m >= 0))
        return "a bone needs falloff_m > 0 and length_m >= 0";
  }
  return "";
}

Warp::Warp(std::vector<WarpStep> steps) : steps_(std::move(steps)) {
  for (WarpStep& step : steps_) {
    const std::string error = CheckWarpStep(step);
    CHECK_MSG(error.empty(), "{} warp: {}", WarpTypeName(step), error);
    std::visit([](auto& w) { w.Prepare(); }, step);
  }
}

void Warp::EvaluateInPlace(std::span<Eigen::Vector3d> points) const {
  for (const WarpStep& step : steps_)
    std::visit(
        [&](const auto& w) {
          for (Eigen::Vector3d& p : points) p = w.template Evaluate<double>(p);
        },
        step);
}

std::string CheckKeyedWarp(const KeyedWarp& layer) {
  if (layer.keys.empty()) return "a layer needs at least one key";
  if (layer.times_s.size() != layer.keys.size()) return "one time per key is needed";
  std::vector<double> s0, s;
  std::vector<Eigen::Quaterniond> q0, q;
  Pack(layer.keys[0], &s0, &q0);
  for (size_t i = 0; i < layer.keys.size(); ++i) {
    if (!std::isfinite(layer.times_s[i])) return "key times must be finite";
    if (i > 0 && !(layer.times_s[i] > layer.times_s[i - 1]))
      return "key times must increase strictly";
    if (layer.keys[i].index() != layer.keys[0].index()) return "all keys must have the same type";
    const std::string error = CheckWarpStep(layer.keys[i]);
    if (!error.empty()) return fmt::format("key {}: {}", i, error);
    s.clear();
    q.clear();
    Pack(layer.keys[i], &s, &q);
    if (s.size() != s0.size() || q.size() != q0.size())
      return fmt::format("key {} has a different structure (lattice size, bone count)", i);
    if (const auto* l = std::get_if<LatticeWarp>(&layer.keys[i]);
        l && l->divisions != std::get<LatticeWarp>(layer.keys[0]).divisions)
      return fmt::format("key {}: divisions cannot change between keys", i);
    if (i > 0) {
      const auto a = Axes(layer.keys[i - 1]), b = Axes(layer.keys[i]);
      for (size_t k = 0; k < a.size(); ++k)
        if (!(a[k].normalized().dot(b[k].normalized()) > 0))
          return fmt::format("key {}: an axis turns by 90 degrees or more from the previous key",
                             i);
    }
  }
  return "";
}

void WarpStack::Add(KeyedWarp layer) {
  const std::string error = CheckKeyedWarp(layer);
  CHECK_MSG(error.empty(), "{}", error);
  Layer l;
  for (const WarpStep& key : layer.keys) {
    l.scalars.emplace_back();
    l.rotations.emplace_back();
    Pack(key, &l.scalars.back(), &l.rotations.back());
  }
  l.keyed = std::move(layer);
  layers_.push_back(std::move(l));
}

namespace {

std::string YamlVec(const Eigen::Vector3d& v) {
  return fmt::format("[{}, {}, {}]", v[0], v[1], v[2]);
}

// rotation_axis and rotation_deg of a rotation (the identity about +z).
std::string YamlRotation(const Eigen::Quaterniond& q) {
  const Eigen::AngleAxisd aa(q.normalized());
  const bool none = !(aa.angle() > 0);
  return fmt::format("rotation_axis: {}, rotation_deg: {}",
                     YamlVec(none ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d(aa.axis())),
                     none ? 0.0 : aa.angle() / kDegToRad);
}

}  // namespace

std::string WarpStepToYaml(const WarpStep& step) {
  const std::string body = std::visit(
      [](const auto& w) -> std::string {
        using W = std::decay_t<decltype(w)>;
        if constexpr (std::is_same_v<W, RigidWarp>) {
          return fmt::format("{}, translation_m: {}, center_m: {}", YamlRotation(w.rotation),
                             YamlVec(w.translation_m), YamlVec(w.center_m));
        } else if constexpr (std::is_same_v<W, AffineWarp>) {
          const Eigen::Matrix3d& a = w.matrix;
          return fmt::format(
              "matrix: [{}, {}, {}, {}, {}, {}, {}, {}, {}], translation_m: {}, "
              "center_m: {}",
              a(0, 0), a(0, 1), a(0, 2), a(1, 0), a(1, 1), a(1, 2), a(2, 0), a(2, 1), a(2, 2),
              YamlVec(w.translation_m), YamlVec(w.center_m));
        } else if constexpr (std::is_same_v<W, SinusoidalWarp>) {
          return fmt::format(
              "amplitude_m: {}, wavelength_m: {}, phase_deg: {}, "
              "displacement_axis: {}, along_axis: {}",
              w.amplitude_m, w.wavelength_m, w.phase_rad / kDegToRad, YamlVec(w.displacement_axis),
              YamlVec(w.along_axis));
        } else if constexpr (std::is_same_v<W, BendWarp>) {
          return fmt::format("angle_deg_per_m: {}, center_m: {}, axis: {}, toward: {}",
                             w.curvature_rad_per_m / kDegToRad, YamlVec(w.center_m),
                             YamlVec(w.axis), YamlVec(w.toward));
        } else if constexpr (std::is_same_v<W, TwistWarp>) {
          return fmt::format("angle_deg_per_m: {}, center_m: {}, axis: {}",
                             w.rate_rad_per_m / kDegToRad, YamlVec(w.center_m), YamlVec(w.axis));
        } else if constexpr (std::is_same_v<W, TaperWarp>) {
          return fmt::format("rate_per_m: {}, center_m: {}, axis: {}", w.rate_per_m,
                             YamlVec(w.center_m), YamlVec(w.axis));
        } else if constexpr (std::is_same_v<W, StretchWarp>) {
          return fmt::format("scale: {}, center_m: {}, {}, inner_radius_m: {}, outer_radius_m: {}",
                             YamlVec(w.scale), YamlVec(w.center_m), YamlRotation(w.axes),
                             w.inner_radius_m, w.outer_radius_m);
        } else if constexpr (std::is_same_v<W, LatticeWarp>) {
          std::string d;
          for (const Eigen::Vector3d& x : w.displacements_m)
            d += (d.empty() ? "" : ", ") + YamlVec(x);
          return fmt::format(
              "origin_m: {}, size_m: {}, divisions: [{}, {}, {}], "
              "displacements_m: [{}]",
              YamlVec(w.origin_m), YamlVec(w.size_m), w.divisions[0], w.divisions[1],
              w.divisions[2], d);
        } else {
          static_assert(std::is_same_v<W, SkinningWarp>);
          std::string bones;
          for (const Bone& b : w.bones)
            bones += fmt::format(
                "{}{{length_m: {}, falloff_m: {}, rest: {{{}, translation_m: {}}}, "
                "posed: {{{}, translation_m: {}}}}}",
                bones.empty() ? "" : ", ", b.length_m, b.falloff_m,
                YamlRotation(b.acq_from_bone.rotation), YamlVec(b.acq_from_bone.translation),
                YamlRotation(b.object_from_bone.rotation), YamlVec(b.object_from_bone.translation));
          return fmt::format("bones: [{}]", bones);
        }
      },
      step);
  return fmt::format("{{type: {}, {}}}", WarpTypeName(step), body);
}

WarpStep WarpAmount(const WarpStep& step, double a) {
  WarpStep out = step;
  const auto from_identity = [a](const Eigen::Quaterniond& q) {
    return Slerp(Eigen::Quaterniond::Identity(), q, a);
  };
  std::visit(
      [&](auto& w) {
        using W = std::decay_t<decltype(w)>;
        if constexpr (std::is_same_v<W, RigidWarp>) {
          w.rotation = from_identity(w.rotation);
          w.translation_m *= a;
        } else if constexpr (std::is_same_v<W, AffineWarp>) {
          w.matrix = Eigen::Matrix3d::Identity() + a * (w.matrix - Eigen::Matrix3d::Identity());
          w.translation_m *= a;
        } else if constexpr (std::is_same_v<W, SinusoidalWarp>) {
          w.amplitude_m *= a;
        } else if constexpr (std::is_same_v<W, BendWarp>) {
          w.curvature_rad_per_m *= a;
        } else if constexpr (std::is_same_v<W, TwistWarp>) {
          w.rate_rad_per_m *= a;
        } else if constexpr (std::is_same_v<W, TaperWarp>) {
          w.rate_per_m *= a;
        } else if constexpr (std::is_same_v<W, StretchWarp>) {
          // s^a keeps a positive scale positive; a file may hold a zero or negative one, which
          // is scaled linearly instead (s^a would be infinite or NaN).
          for (int i = 0; i < 3; ++i)
            w.scale[i] = w.scale[i] > 0 ? std::pow(w.scale[i], a) : 1 + a * (w.scale[i] - 1);
        } else if constexpr (std::is_same_v<W, LatticeWarp>) {
          for (Eigen::Vector3d& d : w.displacements_m) d *= a;
        } else if constexpr (std::is_same_v<W, SkinningWarp>) {
          for (Bone& b : w.bones) {
            const Rigid3d& rest = b.acq_from_bone;
            b.object_from_bone =
                Rigid3d(Slerp(rest.rotation, b.object_from_bone.rotation, a),
                        rest.translation + a * (b.object_from_bone.translation - rest.translation));
          }
        } else {
          static_assert(sizeof(W) == 0, "WarpAmount: a warp type without its amount");
        }
      },
      out);
  return out;
}

Warp WarpStack::At(double time_s, std::span<const double> amounts) const {
  CHECK(amounts.size() == layers_.size());
  Warp w = At(time_s);
  if (std::all_of(amounts.begin(), amounts.end(), [](double a) { return a == 1; })) return w;
  std::vector<WarpStep> steps;
  for (size_t i = 0; i < amounts.size(); ++i)
    steps.push_back(amounts[i] == 1 ? w.steps()[i] : WarpAmount(w.steps()[i], amounts[i]));
  return Warp(std::move(steps));
}

Warp WarpStack::At(double time_s) const {
  std::vector<WarpStep> steps;
  steps.reserve(layers_.size());
  for (const Layer& l : layers_) {
    const auto& times = l.keyed.times_s;
    const size_t n = times.size();
    if (n == 1 || !(time_s > times.front())) {
      steps.push_back(l.keyed.keys.front());
      continue;
    }
    if (time_s >= times.back()) {
      steps.push_back(l.keyed.keys.back());
      continue;
    }
    // Segment i with times[i] <= t < times[i + 1].
    const size_t i = std::upper_bound(times.begin(), times.end(), time_s) - times.begin() - 1;
    const double x = (time_s - times[i]) / (times[i + 1] - times[i]);
    const size_t ns = l.scalars[0].size(), nq = l.rotations[0].size();
    std::vector<double> s(ns);
    std::vector<Eigen::Quaterniond> q(nq);
    if (l.keyed.interpolation == Interpolation::kCatmullRom) {
      // Keys i−1 .. i+2; past either end a phantom key continues the end segment linearly.
      double t[4];
      t[1] = times[i];
      t[2] = times[i + 1];
      t[0] = i > 0 ? times[i - 1] : 2 * t[1] - t[2];
      t[3] = i + 2 < n ? times[i + 2] : 2 * t[2] - t[1];
      for (size_t k = 0; k < ns; ++k) {
        double p[4];
        p[1] = l.scalars[i][k];
        p[2] = l.scalars[i + 1][k];
        p[0] = i > 0 ? l.scalars[i - 1][k] : Lerp(p[1], p[2], -1);
        p[3] = i + 2 < n ? l.scalars[i + 2][k] : Lerp(p[2], p[1], -1);
        s[k] = BarryGoldman(p, t, time_s, Lerp);
      }
      for (size_t k = 0; k < nq; ++k) {
        Eigen::Quaterniond p[4];
        p[1] = l.rotations[i][k];
        p[2] = l.rotations[i + 1][k];
        p[0] = i > 0 ? l.rotations[i - 1][k] : Slerp(p[1], p[2], -1);
        p[3] = i + 2 < n ? l.rotations[i + 2][k] : Slerp(p[2], p[1], -1);
        q[k] = BarryGoldman(p, t, time_s, Slerp);
      }
    } else {
      const double y =
          l.keyed.interpolation == Interpolation::kSmoothstep ? x * x * (3 - 2 * x) : x;
      for (size_t k = 0; k < ns; ++k) s[k] = Lerp(l.scalars[i][k], l.scalars[i + 1][k], y);
      for (size_t k = 0; k < nq; ++k) q[k] = Slerp(l.rotations[i][k], l.rotations[i + 1][k], y);
    }
    WarpStep step = l.keyed.keys[i];
    Unpacker u{s.data(), q.data()};
    std::visit([&](auto& w) { w.ForEachParam(u); }, step);
    steps.push_back(std::move(step));
  }
  return Warp(std::move(steps));
}

// ---------------------------------------------------------------------------------------------
// YAML

namespace {

// A number; required when there is no fallback (the first key of a layer).
double Num(YamlMap& m, const std::string& key, std::optional<double> fallback,
           Check check = Check::kAny) {
  return fallback ? m.Get<double>(key, *fallback, check) : m.Get<double>(key, check);
}

Eigen::Vector3d Vec(YamlMap& m, const std::string& key, std::optional<Eigen::Vector3d> fallback) {
  if (!m.Has(key)) {
    m.Raw(key);  // a present but empty key is known, not "unknown"
    if (fallback) return *fallback;
    throw InputError(m.file(), m.KeyPath(key), "required key is missing", m.line());
  }
  const std::vector<double> v = m.GetVector(key, 3);
  return {v[0], v[1], v[2]};
}

Eigen::Vector3d Direction(YamlMap& m, const std::string& key, const Eigen::Vector3d& fallback) {
  const Eigen::Vector3d v = Vec(m, key, fallback);
  if (!(v.norm() > 1e-12)) throw m.ErrorAt(key, "expected a non-zero direction [x, y, z]");
  return v.normalized();
}

// rotation_axis + rotation_deg; the axis defaults to the previous rotation's axis, else +z.
Eigen::Quaterniond Rotation(YamlMap& m, const Eigen::Quaterniond& previous) {
  const bool has_axis = m.Has("rotation_axis"), has_angle = m.Has("rotation_deg");
  if (has_axis && !has_angle) throw m.ErrorAt("rotation_axis", "needs rotation_deg beside it");
  if (!has_angle) {
    m.Raw("rotation_axis");
    m.Raw("rotation_deg");
    return previous;
  }
  const Eigen::AngleAxisd prev(previous);
  const Eigen::Vector3d fallback_axis =
      prev.angle() > 1e-12 ? Eigen::Vector3d(prev.axis()) : Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d axis = Direction(m, "rotation_axis", fallback_axis);
  const double angle = m.Get<double>("rotation_deg") * kDegToRad;
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, axis));
}

void ParseRigid(YamlMap& m, bool, RigidWarp* w) {
  w->rotation = Rotation(m, w->rotation);
  w->translation_m = Vec(m, "translation_m", w->translation_m);
  w->center_m = Vec(m, "center_m", w->center_m);
}

void ParseAffine(YamlMap& m, bool, AffineWarp* w) {
  if (m.Has("matrix")) {
    const std::vector<double> a = m.GetVector("matrix", 9);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) w->matrix(r, c) = a[3 * r + c];
  } else {
    m.Raw("matrix");
  }
  w->translation_m = Vec(m, "translation_m", w->translation_m);
  w->center_m = Vec(m, "center_m", w->center_m);
}

void ParseSinusoidal(YamlMap& m, bool first, SinusoidalWarp* w) {
  auto keep = [&](double v) { return first ? std::nullopt : std::optional<double>(v); };
  w->amplitude_m = Num(m, "amplitude_m", keep(w->amplitude_m));
  w->wavelength_m = Num(m, "wavelength_m", keep(w->wavelength_m), Check::kPositive);
  w->phase_rad = Num(m, "phase_deg", w->phase_rad / kDegToRad) * kDegToRad;
  w->displacement_axis = Direction(m, "displacement_axis", w->displacement_axis);
  w->along_axis = Direction(m, "along_axis", w->along_axis);
}

void ParseBend(YamlMap& m, bool first, BendWarp* w) {
  const auto keep =
      first ? std::nullopt : std::optional<double>(w->curvature_rad_per_m / kDegToRad);
  w->curvature_rad_per_m = Num(m, "angle_deg_per_m", keep) * kDegToRad;
  w->center_m = Vec(m, "center_m", w->center_m);
  w->axis = Direction(m, "axis", w->axis);
  w->toward = Direction(m, "toward", w->toward);
  if (!(w->toward.cross(w->axis).norm() > 1e-6))
    throw m.ErrorAt(m.Has("toward") ? "toward" : "axis", "toward must not be parallel to axis");
}

void ParseTwist(YamlMap& m, bool first, TwistWarp* w) {
  const auto keep = first ? std::nullopt : std::optional<double>(w->rate_rad_per_m / kDegToRad);
  w->rate_rad_per_m = Num(m, "angle_deg_per_m", keep) * kDegToRad;
  w->center_m = Vec(m, "center_m", w->center_m);
  w->axis = Direction(m, "axis", w->axis);
}

void ParseTaper(YamlMap& m, bool first, TaperWarp* w) {
  w->rate_per_m = Num(m, "rate_per_m", first ? std::nullopt : std::optional<double>(w->rate_per_m));
  w->center_m = Vec(m, "center_m", w->center_m);
  w->axis = Direction(m, "axis", w->axis);
}

void ParseStretch(YamlMap& m, bool first, StretchWarp* w) {
  w->scale = Vec(m, "scale", first ? std::nullopt : std::optional<Eigen::Vector3d>(w->scale));
  w->center_m = Vec(m, "center_m", w->center_m);
  w->axes = Rotation(m, w->axes);
  w->inner_radius_m = Num(m, "inner_radius_m", w->inner_radius_m, Check::kNonNegative);
  w->outer_radius_m = Num(m, "outer_radius_m", w->outer_radius_m, Check::kNonNegative);
  if (w->outer_radius_m > 0 && !(w->outer_radius_m > w->inner_radius_m))
    throw m.ErrorAt("outer_radius_m", "expected more than inner_radius_m (or 0 for everywhere)");
}

void ParseLattice(YamlMap& m, bool first, LatticeWarp* w) {
  using V = std::optional<Eigen::Vector3d>;
  w->origin_m = Vec(m, "origin_m", first ? V() : V(w->origin_m));
  w->size_m = Vec(m, "size_m", first ? V() : V(w->size_m));
  if (!(w->size_m.minCoeff() > 0)) throw m.ErrorAt("size_m", "expected three positive sizes");
  if (first || m.Has("divisions")) {
    const std::vector<int> d = m.GetList<int>("divisions");
    if (d.size() != 3) throw m.ErrorAt("divisions", "expected a list of 3 integers");
    const std::array<int, 3> div = {d[0], d[1], d[2]};
    for (int x : div)
      if (x < 1 || x > LatticeWarp::kMaxDivisions)
        throw m.ErrorAt("divisions",
                        fmt::format("expected integers 1..{}", LatticeWarp::kMaxDivisions));
    if (!first && div != w->divisions)
      throw m.ErrorAt("divisions", "divisions cannot change between keys");
    w->divisions = div;
  } else {
    m.Raw("divisions");
  }
  if (!m.Has("displacements_m")) {
    m.Raw("displacements_m");
    if (first)
      throw InputError(m.file(), m.KeyPath("displacements_m"), "required key is missing", m.line());
    return;
  }
  const YAML::Node list = m.Raw("displacements_m");
  const int count = w->PointCount();
  if (!list.IsSequence() || int(list.size()) != count)
    throw m.ErrorAt(
        "displacements_m",
        fmt::format("expected a list of {} [x, y, z] displacements (one per control "
                    "point of a {}x{}x{} lattice)",
                    count, w->divisions[0] + 1, w->divisions[1] + 1, w->divisions[2] + 1));
  w->displacements_m.assign(count, Eigen::Vector3d::Zero());
  for (int i = 0; i < count; ++i) {
    const std::string where = fmt::format("{}[{}]", m.KeyPath("displacements_m"), i);
    const YAML::Node p = list[i];
    if (!p.IsSequence() || p.size() != 3)
      throw InputError(m.file(), where, "expected [x, y, z]", p.Mark().line + 1);
    for (int c = 0; c < 3; ++c)
      w->displacements_m[i][c] = ConvertScalar<double>(p[c], m.file(), where);
  }
}

Rigid3d ParsePose(YamlMap& m, const Rigid3d& previous) {
  Rigid3d pose = previous;
  pose.rotation = Rotation(m, previous.rotation);
  pose.translation = Vec(m, "translation_m", previous.translation);
  m.Finish();
  return pose;
}

void ParseSkinning(YamlMap& m, bool first, SkinningWarp* w) {
  if (!first && !m.Has("bones")) {
    m.Raw("bones");
    return;
  }
  std::vector<YamlMap> bones = m.MapList("bones");
  if (bones.empty()) throw m.ErrorAt("bones", "expected at least one bone");
  if (!first && bones.size() != w->bones.size())
    throw m.ErrorAt("bones", fmt::format("expected {} bones as in the first key, got {}",
                                         w->bones.size(), bones.size()));
  if (first) w->bones.assign(bones.size(), Bone{});
  for (size_t i = 0; i < bones.size(); ++i) {
    YamlMap& bm = bones[i];
    Bone& b = w->bones[i];
    auto keep = [&](double v) { return first ? std::nullopt : std::optional<double>(v); };
    bm.Get<std::string>("name", std::string());
    b.length_m = Num(bm, "length_m", keep(b.length_m), Check::kNonNegative);
    b.falloff_m = Num(bm, "falloff_m", keep(b.falloff_m), Check::kPositive);
    if (auto rest = bm.OptionalMap("rest")) {
      b.acq_from_bone = ParsePose(*rest, b.acq_from_bone);
    } else if (first) {
      throw InputError(bm.file(), bm.KeyPath("rest"), "required section is missing", bm.line());
    }
    if (auto posed = bm.OptionalMap("posed")) {
      b.object_from_bone = ParsePose(*posed, first ? b.acq_from_bone : b.object_from_bone);
    } else if (first) {
      b.object_from_bone = b.acq_from_bone;  // unposed
    }
    bm.Finish();
  }
}

template <typename W>
WarpStep ParseAs(YamlMap& m, const WarpStep* previous, void (*parse)(YamlMap&, bool, W*)) {
  W w = previous ? std::get<W>(*previous) : W{};
  parse(m, previous == nullptr, &w);
  return w;
}

WarpStep ParseStep(const std::string& type, YamlMap& m, const WarpStep* previous) {
  if (type == "rigid") return ParseAs(m, previous, ParseRigid);
  if (type == "affine") return ParseAs(m, previous, ParseAffine);
  if (type == "sinusoidal") return ParseAs(m, previous, ParseSinusoidal);
  if (type == "bend") return ParseAs(m, previous, ParseBend);
  if (type == "twist") return ParseAs(m, previous, ParseTwist);
  if (type == "taper") return ParseAs(m, previous, ParseTaper);
  if (type == "stretch") return ParseAs(m, previous, ParseStretch);
  if (type == "lattice") return ParseAs(m, previous, ParseLattice);
  return ParseAs(m, previous, ParseSkinning);
}

Interpolation ParseInterpolation(YamlMap& m) {
  const std::string s = m.Get<std::string>("interpolation", std::string("linear"));
  if (s == "linear") return Interpolation::kLinear;
  if (s == "smoothstep") return Interpolation::kSmoothstep;
  if (s == "catmull_rom") return Interpolation::kCatmullRom;
  throw m.ErrorAt("interpolation",
                  fmt::format("expected linear, smoothstep or catmull_rom, got \"{}\"", s));
}

}  // namespace

WarpStack ParseWarpStack(YamlMap& parent, const std::string& key) {
  static const std::vector<std::string> kTypes = {
      "rigid", "affine", "sinusoidal", "bend", "twist", "taper", "stretch", "lattice", "skinning"};
  WarpStack stack;
  for (YamlMap& layer : parent.MapList(key)) {
    const std::string type = layer.Get<std::string>("type");
    if (std::find(kTypes.begin(), kTypes.end(), type) == kTypes.end())
      throw layer.ErrorAt("type",
                          fmt::format("expected one of rigid, affine, sinusoidal, bend, "
                                      "twist, taper, stretch, lattice, skinning; got \"{}\"",
                                      type));
    KeyedWarp keyed;
    keyed.interpolation = ParseInterpolation(layer);
    if (layer.Has("keys")) {
      std::vector<YamlMap> keys = layer.MapList("keys");
      if (keys.empty()) throw layer.ErrorAt("keys", "expected at least one key");
      for (YamlMap& k : keys) {
        const double t = k.Get<double>("time_s");
        if (!keyed.times_s.empty() && !(t > keyed.times_s.back()))
          throw k.ErrorAt("time_s", fmt::format("expected a time after the previous key's {} s",
                                                keyed.times_s.back()));
        WarpStep step = ParseStep(type, k, keyed.keys.empty() ? nullptr : &keyed.keys.back());
        k.Finish();
        const std::string error = CheckWarpStep(step);
        if (!error.empty()) throw k.ErrorAt("time_s", error);
        keyed.times_s.push_back(t);
        keyed.keys.push_back(std::move(step));
      }
    } else {
      keyed.times_s = {0.0};
      keyed.keys.push_back(ParseStep(type, layer, nullptr));
    }
    layer.Finish();
    const std::string error = CheckKeyedWarp(keyed);
    if (!error.empty()) throw layer.ErrorAt(layer.Has("keys") ? "keys" : "type", error);
    stack.Add(std::move(keyed));
  }
  return stack;
}

WarpStack LoadWarpStack(const std::string& file) {
  YamlMap root(YamlMap::LoadFile(file), file);
  WarpStack stack = ParseWarpStack(root);
  root.Finish();
  return stack;
}

WarpStack LoadWarpStackFromString(const std::string& text, const std::string& file) {
  YamlMap root(YamlMap::LoadString(text, file), file);
  WarpStack stack = ParseWarpStack(root);
  root.Finish();
  return stack;
}

}  // namespace srf
