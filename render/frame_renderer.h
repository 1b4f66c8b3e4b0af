#pragma once
// One frame of a deformed surface reflectance field (paper sections IV–V):
//
//   impostor   p* = Ψ(p0), tangents by central differences, L (render/impostor.h)
//   visibility which surfels reach the image: in the frustum, facing the camera (outward normal
//              Lᵀ n0), not hidden in a conservative depth buffer of the surfels' inner discs
//   queries    per visible surfel v* = (eye − p*)/|eye − p*| and, per light, l*; in acq L v*, L l*
//   ULR        k views at p0 (visibility bits, render/visibility.h), per view k lamps
//              (render/ulr.h), the lamp candidates of a query direction read from a cube map
//              of precomputed cells (LampCells, exact). Every light is shaded whatever the
//              impostor normal says (the captured images hold the shadows; light_cut, which no
//              preset uses, skips lights behind the surface, n̄ · l* ≤ 0)
//   lookups    one shading operation per view at p0's projection into the view, a term per
//              (light, lamp) of weight view weight × lamp weight × light colour × attenuation
//              (render/lights.h, eq. 11), the terms folded into the PCA coefficients, executed
//              deferred and sorted (render/shading.h) into surfel colours, clamped at zero
//   splat      EWA splatting of the visible surfels (render/splat.h)
//
// Point lights and near lamps. The lamps are indexed by their direction from the object centre
// o, and a query light at P seen from p* becomes, in acq, the point p0 + L (P − p*); the lamp
// query direction is from o to that point. Undeformed (L = I, p* = p0) this is exactly the
// direction of a capture lamp at P, so a captured lamp reproduces its own image. A directional
// light's query direction is L l*.
//
// Ablation (the paper's central claim): `mapping` replaces L for the directions by the normalised
// inverse Jacobian J⁻¹ x / |J⁻¹ x| (J from central differences along u0, v0, n0; Ψ⁻¹-style
// mapping) or by nothing (directions used as they are in object space).
//
// Between frames the renderer keeps the impostor frames when the caller says the warp did not
// move, and the whole image when warp, lights and camera are all still.
//
//   RenderScene scene = LoadRenderScene(scan_root, {});
//   FrameRenderer renderer(scene, options);
//   FrameStats stats = renderer.Render(frame, &image);

#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/calibrated_rig.h"
#include "core/camera.h"
#include "core/enum_names.h"
#include "core/fs.h"
#include "core/geometry.h"
#include "core/image.h"
#include "core/warp.h"
#include "render/impostor.h"
#include "render/lights.h"
#include "render/shading.h"
#include "render/splat.h"
#include "render/ulr.h"
#include "render/visibility.h"
#include "scan/reflectance_file.h"

namespace srf::render {

// What a scan gives the renderer; fixed over an animation.
struct RenderScene {
  ImpostorSurfels surfels;
  Eigen::Matrix3Xd n0;  // rest normals (the third column of R0)
  CalibratedRig rig;
  std::unique_ptr<ReflectanceFile> reflectance;
  // The views with BlendOptions' defaults, for callers outside the renderer (the bench's query
  // timing); a FrameRenderer builds its views and lamps with its own weights.
  std::unique_ptr<ViewSet> views;
  SurfelVisibility visibility;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // object centre o (mean of p0)
  double lamp_distance_m = 1;  // d_c: the lamps' mean distance from o (1 for distant lamps)

  // Builds views, centre and lamp distance from rig and surfels (the others given).
  void Finish();
  // "" when the parts agree (views, surfel counts), else what is wrong.
  std::string Check() const;
};

struct SceneOptions {
  VisibilityOptions visibility;
};

// Reads hull/surfels.ply, calib/rig.json, hull/visibility/ and srf/reflectance.srfr of a scan;
// InputError naming the file for anything missing or inconsistent.
RenderScene LoadRenderScene(const fs::path& scan_root, const SceneOptions& options);

// How the eye's and the lights' directions are taken back to the capture's (the ablation above).
enum class DirectionMapping { kRigidL, kRigidBisector, kInverseJacobian, kNone };
inline constexpr EnumName<DirectionMapping> kDirectionMappingNames[] = {
    {DirectionMapping::kRigidL, "rigid", "the paper's L, polar tangents"},
    {DirectionMapping::kRigidBisector, "rigid_bisector", "L with eqs. 8-9 on the surfel's basis"},
    {DirectionMapping::kInverseJacobian, "inverse_jacobian"},
    {DirectionMapping::kNone, "none"}};
constexpr std::span<const EnumName<DirectionMapping>> NamesOf(DirectionMapping) {
  return kDirectionMappingNames;
}

// What a frame shows: the relit colour, or a diagnostic picture that reads no reflectance.
enum class RenderMode { kColor, kStretchAnisotropy, kViewField, kLampField };
inline constexpr EnumName<RenderMode> kRenderModeNames[] = {
    {RenderMode::kColor, "color"},
    {RenderMode::kStretchAnisotropy, "stretch", "anisotropy"},
    {RenderMode::kViewField, "view_field"},
    {RenderMode::kLampField, "lamp_field"}};
constexpr std::span<const EnumName<RenderMode>> NamesOf(RenderMode) { return kRenderModeNames; }

// k, batch, cache and filter settings from the trade-off sweep (RenderOptions::FromPreset).
enum class RenderPreset { kFast, kBalanced, kBest };
inline constexpr EnumName<RenderPreset> kRenderPresetNames[] = {
    {RenderPreset::kFast, "fast"},
    {RenderPreset::kBalanced, "balanced"},
    {RenderPreset::kBest, "best"}};
constexpr std::span<const EnumName<RenderPreset>> NamesOf(RenderPreset) {
  return kRenderPresetNames;
}

struct RenderOptions {
  int k_views = 2;              // ULR views per surfel (the balanced preset)
  int k_lamps = 4;              // ULR lamps per view
  bool resolution_term = true;  // ULR's resolution penalty against the output's pixel footprint
  // ULR weights of the views and of the lamps (render/ulr.h, "Weights").
  BlendWeights view_weights = BlendWeights::kInterpolating;
  BlendWeights lamp_weights = BlendWeights::kInterpolating;
  int batch_surfels = 16384;  // a tile of the shading pass: its operations are ordered and
                              // executed together, by one thread
  int cache_blocks = 256;     // decoded blocks per thread (render/shading.h)
  ShadingOrder order = ShadingOrder::kAuto;  // shading order (render/shading.h)
  bool fold_lamps = true;  // false: each lamp its own look-up (render/shading.h, reference)
  // Skip a light where the impostor normal faces away from it. No preset uses it: the normal has
  // no say in the reflectance (paper IV-D, V-B), the captured images hold the shadows.
  bool light_cut = false;
  double cutoff_sigmas = 2.0;  // EWA cut-off radius (render/splat.h)
  bool low_pass = true;        // EWA's one-pixel low-pass filter
  // Its variance, 0.25 px² (σ = ½ pixel) in every preset: Zwicker's 1 px² blurs a captured view
  // rendered at its own resolution to 39.6 dB against the truth, 0.25 keeps 43.0 dB (doll, small
  // rig, `srf sim score` with configs/anims/captured_view.yaml), while a splat stays at least a
  // pixel across (no holes) and the wave and fig17 animations' temporal error does not change.
  double low_pass_variance_px2 = 0.25;
  bool ewa_normalization = true;  // EWA's 1/|J⁻¹| · 1/(2π√det V) splat weight (render/splat.h)
  double depth_tolerance_rel = 0.01;  // fuzzy depth test and the visibility pass
  DirectionMapping mapping = DirectionMapping::kRigidL;
  RenderMode mode = RenderMode::kColor;

  template <typename V>
  void Visit(V&& v) {
    v("k_views", k_views, "ULR views blended per surfel (1..16)");
    v("k_lamps", k_lamps, "ULR lamps blended per view (1..16)");
    v("resolution_term", resolution_term, "ULR resolution penalty against the output pixel size");
    v("view_weights", view_weights, "ULR weights of the views");
    v("lamp_weights", lamp_weights, "ULR weights of the lamps");
    v("batch_surfels", batch_surfels,
      "surfels per tile of the shading pass (its operations ordered and executed together)");
    v("cache_blocks", cache_blocks, "decoded blocks cached per thread, per-lamp path (power of 2)");
    v("order", order, "shading order (auto: sorted where the naive order misses the cache)");
    v("fold_lamps", fold_lamps,
      "fold the lamp weights into the PCA coefficients (false: per lamp)");
    v("light_cut", light_cut, "skip lights the impostor normal faces away from (no preset)");
    v("cutoff_sigmas", cutoff_sigmas,
      "EWA splat cut-off radius in standard deviations (2..4: from the disc's edge)");
    v("low_pass", low_pass, "EWA one-pixel low-pass filter");
    v("low_pass_variance_px2", low_pass_variance_px2,
      "variance of the EWA low-pass filter in pixels^2 (0.01..4; Zwicker's is 1)");
    v("ewa_normalization", ewa_normalization, "EWA splat weight by projected area (Zwicker)");
    v("depth_tolerance_rel", depth_tolerance_rel, "fuzzy depth test tolerance, fraction of depth");
    v("mapping", mapping, "direction mapping");
    v("mode", mode, "picture");
  }
  std::string Check() const;
  // k, batch, cache and filter settings of a preset (balanced: the defaults).
  static void FromPreset(RenderPreset preset, RenderOptions* options);
};

// The camera of one frame, in object space.
struct FrameCamera {
  CameraIntrinsics intrinsics;
  Rigid3d cam_from_object;
};

struct FrameSpec {
  double time_s = 0;
  Warp warp;
  FrameCamera camera;
  std::vector<LightSample> lights;
  // Reuse hints from the animation (render/animation.h): the warp did not move since the previous
  // frame rendered by this renderer; warp, lights and camera did not move.
  bool warp_still = false;
  bool all_still = false;
};

struct FrameStats {
  ImpostorStats impostor;
  int64_t surfels = 0;
  int64_t visible = 0;
  int64_t outside = 0;        // behind the camera or outside the frustum
  int64_t backface = 0;       // facing away
  int64_t hidden = 0;         // behind the depth buffer
  int64_t lights = 0;         // lights in the frame
  int64_t light_skips = 0;    // (surfel, light) pairs skipped: the light is behind the surface
  int64_t unprojectable = 0;  // (surfel, view) pairs whose p0 does not project into the view
  BlendStats view_blend, lamp_blend;
  ShadingStats shading;
  SplatStats splat;
  bool reused_geometry = false, reused_image = false;
  // Wall times. The shading pass makes and executes each tile's operations in turn: its wall time
  // is split between seconds_queries and seconds_shading as its threads' time was.
  double seconds_impostor = 0, seconds_visibility = 0, seconds_queries = 0, seconds_shading = 0,
         seconds_splat = 0, seconds_total = 0;
  int64_t non_finite_pixels = 0;  // NaN or Inf in the image (should be 0)
  // One line per stage with its fall-backs.
  std::string Summary() const;
};

class FrameRenderer {
 public:
  // The scene must outlive the renderer. CHECKs options.Check().
  FrameRenderer(const RenderScene& scene, const RenderOptions& options);
  ~FrameRenderer();

  // Renders one frame into *out (the camera's size, RGB linear; background 0).
  FrameStats Render(const FrameSpec& frame, Image* out);
  // Per-surfel colours of the last frame (3×N; zero for surfels not shaded).
  const Eigen::Matrix3Xf& colours() const { return colours_; }
  const ImpostorFrames& frames() const { return frames_; }
  const std::vector<uint8_t>& skip() const { return skip_; }

 private:
  void ComputeDirectionMaps(const Warp& warp);
  void VisibilityPass(const FrameCamera& camera, FrameStats* stats);
  // The shading pass: per surfel, the view blend, the lights it faces and either one shading
  // operation per (view, lamp, light) (colour mode) or the blending field's colour.
  struct ShadeContext;
  struct SurfelGeometry;
  struct SurfelLight;
  struct OpScratch;
  struct TileWorker;
  std::unique_ptr<TileWorker> MakeWorker() const;
  TileWorker* TakeWorker();
  void ResetWorker(TileWorker& w) const;
  void ReturnWorker(TileWorker* w);
  void ShadeSurfels(const FrameSpec& frame, FrameStats* stats);
  void PrepareSurfel(const FrameSpec& frame, const ShadeContext& ctx, int64_t i, OpScratch& sc,
                     SurfelGeometry* g, BlendList* vb) const;
  bool ProjectIntoView(int view, const Eigen::Vector3d& p0, Eigen::Vector2d* uv,
                       OpScratch& sc) const;
  void BlendLamps(int view, int step, SurfelLight& sl, OpScratch& sc) const;
  void EmitShadingOps(const FrameSpec& frame, const ShadeContext& ctx, int64_t i,
                      const SurfelGeometry& g, const BlendList& vb, OpScratch& sc) const;
  Eigen::Vector3f BlendingField(const SurfelGeometry& g, const BlendList& vb, OpScratch& sc) const;

  const RenderScene& scene_;
  RenderOptions options_;
  DirectionMapping mapping_;
  RenderMode mode_;
  ImpostorFrames frames_;
  Eigen::Matrix<double, 9, Eigen::Dynamic> direction_map_;  // ablation modes only
  Eigen::Matrix3Xd normal_;                                 // outward n̄ = Lᵀ n0
  Eigen::Matrix3Xf colours_;
  std::vector<uint8_t> skip_;
  std::vector<float> zbuffer_;
  // Buffers of the visibility pass and the shading operations, kept between frames.
  std::vector<uint8_t> pass_state_;
  std::vector<float> pass_depth_;
  std::vector<int32_t> pass_pixel_;
  // The scene's views and lamps with this renderer's weights, and the lamp candidates per query
  // direction.
  ViewSet views_;
  LampSet lamps_;
  LampCells lamp_cells_;
  // The shading pass's workers, one per thread, and those no tile holds.
  std::vector<std::unique_ptr<TileWorker>> workers_;
  std::vector<TileWorker*> free_workers_;
  std::mutex pool_mutex_;
  SplatImages splat_images_;
  bool have_frame_ = false;
  Image last_image_;
};

// A random but fixed colour per index (the blending-field pictures, paper Fig. 16).
Eigen::Vector3f IndexColor(int index);

}  // namespace srf::render
