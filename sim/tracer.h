#pragma once
// The ground-truth ray tracer, on Embree 3. Analytic solids are Embree user
// geometry intersected in closed form (sphere, ellipsoid, cylinder, box) or by sphere tracing
// their exact distance function (torus); meshes are Embree triangles with smooth normals.
//
// Work is split the way a capture reuses it: TraceView casts the primary rays of one view once
// (through the camera model, distortion included, several jittered samples per pixel) and keeps
// what shading needs per sample; ShadeLamp then adds one lamp's radiance, which costs a shadow
// ray and a BRDF evaluation per lit sample. A pixel is the box-filtered mean of its samples, in
// linear radiance; the backdrop (or the backlit plate) fills the samples that miss the object.
//
// Glass and translucent objects (sim/material.h). A primary ray that meets a dielectric follows
// its specular chain: at each interface it splits into the reflected ray (weight F, the exact
// unpolarised Fresnel factor) and the refracted one (1 - F, bent by Snell's law), with
// Beer-Lambert absorption along every segment inside; a branch ends when it reaches a surface of
// another material (a chain vertex, shaded like a primary hit with the chain's weight), leaves the
// scene (an escape, which sees the background, the backlit plate or a lamp), passes
// TracerOptions::max_specular_depth interfaces (then it is dropped), or its weight falls below
// min_throughput. Radiance is not rescaled by eta^2 across interfaces: exact when both ends of a
// chain are in air, as every chain here is. Shadow rays are not bent: each crossing of a
// dielectric interface multiplies them by 1 - F, F taken at the ray's angle as if on the
// interface's thinner side (so a parallel slab passes (1 - F)^2, and there is no total internal
// reflection), and by the absorption along the straight path inside; so a lamp's light reaches
// what is inside or behind glass, without caustics. A lamp is seen in a chain's escape as a sphere
// of lamp_radius_m (radiance I / (pi r^2), the same lamp model as the mirror sphere's,
// sim/calib_objects.h); the directional and environment lights are deltas, which no escape meets.
//
// Warps plug in through SurfaceMap: with one, TraceView stores
// the hit in the deformed space p* for shadow rays, and evaluates the material at the
// undeformed point p0 in the frame rotated by L(p0), i.e. shading uses L^T n0 and L^T t0 so that
// f(p0; L l*, L v*) is what is computed.

#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/geometry.h"
#include "sim/scene.h"

namespace srf::sim {

// A surface point reached through a specular chain (sim/tracer.h's header comment), or a chain
// ray that left the scene. `weight` is the chain's throughput per channel for one sample (the
// pixel's 1/spp is applied when shading).
struct ChainVertex {
  uint32_t pixel = 0;  // y * width + x
  int32_t material = 0;
  float weight[3] = {0, 0, 0};
  float p[3], g[3], n[3], t[3], albedo[3];  // as ViewGeometry's per-sample attributes
  float wo[3];                              // unit, towards where the chain came from
};
struct ChainEscape {
  uint32_t pixel = 0;
  float weight[3] = {0, 0, 0};
  float origin[3], dir[3];  // in acq; dir unit
};

// Primary hits of one view as arrays of attributes, one entry per sample; sample s of pixel
// (x, y) is entry (y * width + x) * spp + s.
struct ViewGeometry {
  int width = 0, height = 0, spp = 0;
  Eigen::Vector3d camera_center_in_acq = Eigen::Vector3d::Zero();
  CameraIntrinsics camera;  // the traced camera (for the backlit plate's extent)
  Rigid3d cam_from_acq;
  std::vector<int32_t> material;  // -1: the ray missed the object
  std::vector<float> px, py, pz;  // hit point in acq (deformed space under a warp)
  std::vector<float> gx, gy, gz;  // geometric normal facing the camera (shadow-ray offset)
  std::vector<float> nx, ny, nz;  // shading normal
  std::vector<float> tx, ty, tz;  // shading tangent, orthogonal to n
  std::vector<float> ar, ag, ab;  // diffuse albedo at the point
  std::vector<float> alpha;       // per pixel: fraction of samples on the object
  // Specular chains, in pixel order: row y's entries are [chain_row[y], chain_row[y + 1]) (and
  // likewise escape_row). Empty when the view meets no dielectric.
  std::vector<ChainVertex> chain;
  std::vector<ChainEscape> escapes;
  std::vector<uint32_t> chain_row, escape_row;

  size_t NumSamples() const { return material.size(); }
  void Resize(int w, int h, int samples);
};

// A deformation for truth of deformed frames. Both functions take the undeformed point p0 in acq.
struct SurfaceMap {
  std::function<Eigen::Vector3d(const Eigen::Vector3d&)> point;  // p* = Psi(p0)
  // L(p0): maps a direction in the deformed (object) space to the acquisition space. Given the
  // rest point p0 with its unit normal n0 and unit tangent t0 (the material's tangent), since
  // the paper's construction (eqs. 7-10) depends on the rest frame, not on p0 alone.
  std::function<Eigen::Matrix3d(const Eigen::Vector3d& p0, const Eigen::Vector3d& n0,
                                const Eigen::Vector3d& t0)>
      rotation;
};

struct TracerOptions {
  int samples_per_pixel = 4;  // jittered samples per pixel (R2 sequence; sample 0 is the centre)
  double shadow_offset_m = 1e-5;  // shadow rays start this far off the surface
  // Triangles per unit circle when analytic shapes are tessellated for a warp.
  int tessellation = 128;
  // Specular chains through dielectrics: at most this many interfaces, and branches whose
  // throughput falls below min_throughput are dropped (a glass slab's third internal reflection
  // carries R^4 ~ 3e-6 of the light).
  int max_specular_depth = 8;
  double min_throughput = 1e-3;
  // Radius of the sphere a lamp is seen as by a chain's escape (0: lamps are points, never seen).
  double lamp_radius_m = 0;
};

// The backlit plate as escapes through glass see it: a plane facing the camera, `distance_m`
// beyond the acq origin along the camera's optical axis, as wide as the camera's view at that
// depth (so every ray that misses the object sees it, as without glass); a chain ray that
// crosses the plane outside that frame, or never reaches it, sees the room instead.
struct BacklightPlate {
  double distance_m = 0.3;
  Eigen::Vector3f room_radiance{0.01f, 0.01f, 0.01f};
};

class Tracer {
 public:
  // Builds the Embree scene. `warp`, when given, deforms the scene (analytic parts are
  // tessellated at options.tessellation, then every vertex is mapped).
  explicit Tracer(const Scene& scene, TracerOptions options = {}, const SurfaceMap* warp = nullptr);
  ~Tracer();
  Tracer(const Tracer&) = delete;
  Tracer& operator=(const Tracer&) = delete;

  const Scene& scene() const { return scene_; }
  const TracerOptions& options() const { return options_; }

  // Primary hits of a camera with intrinsics `camera` (distortion included) at cam_from_acq.
  void TraceView(const CameraIntrinsics& camera, const Rigid3d& cam_from_acq,
                 ViewGeometry* view) const;
  // Adds the radiance of a point lamp at lamp_in_acq with radiant intensity `intensity`
  // (W/sr per channel) to rgb (width * height * 3, interleaved): per sample
  //   L = f(wi, wo) * intensity * max(0, n.wi) / d^2 * T, T the shadow ray's transmittance
  // (0 when the lamp is hidden; |n.wi| for a translucent material's transmission), and the lamp's
  // sphere where a chain's escape meets it.
  void ShadeLamp(const ViewGeometry& view, const Eigen::Vector3d& lamp_in_acq,
                 const Eigen::Vector3f& intensity, float* rgb) const;
  // Adds a directional light (towards `to_light`, irradiance at normal incidence per channel):
  //   L = f(wi, wo) * irradiance * max(0, n.wi), zero when the direction is blocked.
  // An environment map is many of these, weighted by solid angle.
  void ShadeDirectional(const ViewGeometry& view, const Eigen::Vector3d& to_light,
                        const Eigen::Vector3f& irradiance, float* rgb) const;
  // Adds an environment given as directional samples: direction i (towards the light) carries
  // radiance times its solid angle (irradiance at normal incidence), e.g. an environment map
  // cut into cells. Each sample is a shadowed directional light:
  //   L = sum_i f(wi, wo) * E_i * max(0, n.wi).
  void ShadeEnvironment(const ViewGeometry& view, const std::vector<Eigen::Vector3d>& to_light,
                        const std::vector<Eigen::Vector3f>& irradiance, float* rgb) const;
  // Adds `radiance` times the fraction of each pixel's samples that missed the object, and what
  // the chains' escapes see: `radiance` too without a plate, or with one, `radiance` where they
  // reach the plate and plate->room_radiance elsewhere.
  void AddBackground(const ViewGeometry& view, const Eigen::Vector3f& radiance, float* rgb,
                     const BacklightPlate* plate = nullptr) const;
  // True when the segment from `from` to `to` (both in acq) meets any surface (glass too).
  bool Occluded(const Eigen::Vector3d& from, const Eigen::Vector3d& to) const;

  struct Impl;

 private:
  const Scene& scene_;
  TracerOptions options_;
  std::unique_ptr<Impl> impl_;
};

// Sub-pixel offset of sample s (in pixels, within [-0.5, 0.5)): the R2 low-discrepancy sequence
// (Roberts 2018), shifted so that sample 0 is the pixel centre.
Eigen::Vector2d SampleOffset(int s);

}  // namespace srf::sim
