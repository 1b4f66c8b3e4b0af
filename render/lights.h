#pragma once
// The lights of a rendered frame (paper section V-C, eq. 11), keyed over time.
//
// The reflectance field holds radiance under the capture lamps, so a light's strength is given
// relative to a capture lamp, and the renderer scales each lookup by
//   point light       I_p = SRF(p0, L l*, L v*) · A · I_l,   A = d_j² / |p* − p_l|²        (11)
//   directional light I_p = SRF(p0, L l*, L v*) · A · E_l,   A = d_j² / d_c²
// with I_l (colour · intensity) in units of one capture lamp's radiant intensity, E_l in units of
// the irradiance a capture lamp gives at the object centre, d_j the distance from p0 to capture
// lamp j (the lamp the lookup reads; 1 for distant lamps) and d_c the capture lamps' mean
// distance from the object centre. A point light of intensity 1 where a capture lamp stood
// reproduces that lamp's image.
//
// An environment map (lat-long EXR, linear RGB; column x at azimuth φ = 2π (x + ½) / W about +z
// from +x, row y at polar angle θ = π (y + ½) / H from +z, the acq frame's up) is sampled once into
// directional lights: the map is averaged over `rows` × 2·`rows` equal-angle cells, each cell's
// radiance times its solid angle ΔΩ = Δφ (cos θ₀ − cos θ₁) becomes one directional light at the
// cell's centre, and cells whose luminance · ΔΩ is below `threshold` times the map's total are
// dropped (their share is reported, not redistributed). The paper (V-C) notes that the lamp
// interpolation then acts as the reconstruction filter, so `rows` should match the capture lamps'
// spacing rather than the map's detail.
//
//   LightRig rig = ...;                       // from an animation file (render/animation.h)
//   std::vector<LightSample> now = rig.At(t); // every light of frame t, environment expanded

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/fs.h"
#include "core/image.h"

namespace srf::render {

enum class LightType { kPoint, kDirectional, kEnvironment };

// One key of an animated light; which fields mean something depends on the type.
struct LightKey {
  double time_s = 0;
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();  // point: position in object space
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();  // directional: towards the light
  double rotation_deg = 0;                               // environment: turn about +z
  Eigen::Vector3d color = Eigen::Vector3d::Ones();       // linear RGB factor
  double intensity = 1;                                  // scalar factor (see the header)
};

// The directional samples of an environment map, in the map's own frame (before rotation).
struct EnvironmentSamples {
  std::vector<Eigen::Vector3d> to_light;  // unit
  std::vector<Eigen::Vector3d> rgb;       // radiance · solid angle
  int cells = 0;                          // before the threshold
  double dropped_fraction = 0;            // luminance share of the dropped cells
};

struct EnvironmentOptions {
  int rows = 12;            // cells in θ (and 2·rows in φ)
  double threshold = 1e-3;  // drop cells below this share of the total luminance · ΔΩ
  std::string Check() const;
};

// Samples a lat-long map (3 channels). InputError naming `file` for a map of the wrong shape
// (width ≠ 2 · height, fewer rows than options.rows, or non-finite or negative pixels).
EnvironmentSamples SampleEnvironment(const Image& latlong, const EnvironmentOptions& options,
                                     const std::string& file);

struct AnimatedLight {
  LightType type = LightType::kPoint;
  std::vector<LightKey> keys;  // increasing times, at least one; linear between, held outside
  std::shared_ptr<const EnvironmentSamples> environment;  // kEnvironment only
  std::string name;                                       // for messages

  // The key values at time t.
  LightKey At(double time_s) const;
  // True when nothing about the light changes between the two times.
  bool StillBetween(double a_s, double b_s) const;
};

// One light of one frame: a point light, or a directional light (an environment's cells are
// directional lights too).
struct LightSample {
  bool point = true;
  Eigen::Vector3d position_or_direction;  // point: position; directional: unit, towards it
  Eigen::Vector3d rgb;                    // colour · intensity (· ΔΩ radiance for environments)
};

struct LightRig {
  std::vector<AnimatedLight> lights;

  // Every light at time t, environments expanded into their directional samples (rotated).
  // Lights whose rgb is zero are left out: they contribute nothing.
  std::vector<LightSample> At(double time_s) const;
  bool StillBetween(double a_s, double b_s) const;
};

// Relative luminance of linear RGB (Rec. 709).
inline double Luminance(const Eigen::Vector3d& rgb) {
  return 0.2126 * rgb.x() + 0.7152 * rgb.y() + 0.0722 * rgb.z();
}

}  // namespace srf::render
