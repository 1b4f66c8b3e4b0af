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

// Primary hits of one view as arrays of attributes, one entry per sample; sample s of pixel
// (x, y) is entry (y * width + x) * spp + s.
struct ViewGeometry {
  int width = 0, height = 0, spp = 0;
  Eigen::Vector3d camera_center_in_acq = Eigen::Vector3d::Zero();
  std::vector<int32_t> material;  // -1: the ray missed the object
  std::vector<float> px, py, pz;  // hit point in acq (deformed space under a warp)
  std::vector<float> gx, gy, gz;  // geometric normal facing the camera (shadow-ray offset)
  std::vector<float> nx, ny, nz;  // shading normal
  std::vector<float> tx, ty, tz;  // shading tangent, orthogonal to n
  std::vector<float> ar, ag, ab;  // diffuse albedo at the point
  std::vector<float> alpha;       // per pixel: fraction of samples on the object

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
  //   L = f(wi, wo) * intensity * max(0, n.wi) / d^2, zero when the lamp is hidden.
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
  // Adds `radiance` times the fraction of each pixel's samples that missed the object.
  void AddBackground(const ViewGeometry& view, const Eigen::Vector3f& radiance, float* rgb) const;
  // True when the segment from `from` to `to` (both in acq) is blocked.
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
