#include "render/frame_renderer.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>

#include <fmt/format.h>
#include <Eigen/LU>

#include "core/check.h"
#include "core/error.h"
#include "core/parallel.h"
#include "scan/surfels_ply.h"

namespace srf::render {
namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// The two rigid mappings take directions through L itself; they differ in the impostor frames.
bool DirectionsByL(DirectionMapping m) {
  return m == DirectionMapping::kRigidL || m == DirectionMapping::kRigidBisector;
}

}  // namespace

// ---- scene ----

void RenderScene::Finish() {
  const int64_t n = surfels.size();
  centre = n > 0 ? Eigen::Vector3d(surfels.p0.rowwise().mean()) : Eigen::Vector3d::Zero();
  if (!centre.allFinite()) centre.setZero();
  views = std::make_unique<ViewSet>(ViewSet::FromCalibratedRig(rig, centre));
  lamp_distance_m = 1;
  if (rig.lamp_model == LampModel::kNear) {
    double sum = 0;
    int count = 0;
    for (const auto& step : rig.lamp_in_acq)
      for (const Eigen::Vector3d& l : step) {
        sum += (l - centre).norm();
        ++count;
      }
    if (count > 0 && sum > 0) lamp_distance_m = sum / count;
  }
}

std::string RenderScene::Check() const {
  if (std::string m = surfels.Check(); !m.empty()) return "surfels: " + m;
  if (n0.cols() != surfels.size()) return "normals and surfels differ in count";
  if (std::string m = rig.Check(); !m.empty()) return "rig: " + m;
  if (!reflectance) return "no reflectance file";
  if (reflectance->num_views() != rig.NumViews())
    return fmt::format("the reflectance file has {} views, the rig {}", reflectance->num_views(),
                       rig.NumViews());
  if (reflectance->num_lamps() != rig.NumLampDirections())
    return fmt::format("the reflectance file has {} lamps, the rig {} lamp directions",
                       reflectance->num_lamps(), rig.NumLampDirections());
  if (rig.NumViews() > 65535 || rig.NumLampDirections() > 65535)
    return "more than 65535 views or lamps";
  if (visibility.surfels() != surfels.size() || visibility.views() != rig.NumViews())
    return "visibility does not match the surfels and views";
  if (!views) return "Finish() was not called";
  return {};
}

RenderScene LoadRenderScene(const fs::path& root, const SceneOptions& options) {
  RenderScene scene;
  const fs::path ply = root / layout::kSurfels;
  if (!fs::exists(ply))
    throw InputError(ply.string(), "", "the build stage's surfels (run `srf build`)");
  const SurfelSet set = ReadSurfelsPly(ply);
  scene.surfels.p0 = set.p0;
  scene.surfels.r0_mrp = set.r0_mrp;
  scene.surfels.radius = set.radius;
  scene.n0.resize(3, set.size());
  for (int64_t i = 0; i < set.size(); ++i) scene.n0.col(i) = set.Normal(i);
  scene.rig = LoadCalibratedRig(root / layout::kCalibratedRig);
  const fs::path srfr = root / layout::kReflectance;
  if (!fs::exists(srfr))
    throw InputError(srfr.string(), "", "the build stage's reflectance file (run `srf build`)");
  scene.reflectance = std::make_unique<ReflectanceFile>(srfr);
  if (scene.reflectance->num_views() != scene.rig.NumViews() ||
      scene.reflectance->num_lamps() != scene.rig.NumLampDirections())
    throw InputError(srfr.string(), "views, lamps",
                     fmt::format("{} views and {} lamps as calib/rig.json", scene.rig.NumViews(),
                                 scene.rig.NumLampDirections()));
  const auto where = [&](int v) {
    const std::string& cam = scene.rig.cameras[scene.rig.CameraOfView(v)].id;
    return (root / layout::VisibilityMap(cam, scene.rig.StepOfView(v))).string();
  };
  scene.visibility = SurfelVisibility::FromDepthMaps(
      scene.rig, scene.surfels.p0, scene.n0,
      [&](int v) {
        const fs::path p = where(v);
        if (!fs::exists(p)) throw InputError(p.string(), "", "the build stage's depth map");
        return ReadExr(p);
      },
      where, options.visibility);
  scene.Finish();
  CHECK_MSG(scene.Check().empty(), "{}", scene.Check());
  return scene;
}

// ---- options ----

std::string RenderOptions::Check() const {
  if (k_views < 1 || k_views > kMaxBlend)
    return fmt::format("k_views must be in 1..{}, got {}", kMaxBlend, k_views);
  if (k_lamps < 1 || k_lamps > kMaxBlend)
    return fmt::format("k_lamps must be in 1..{}, got {}", kMaxBlend, k_lamps);
  if (batch_surfels < 1) return fmt::format("batch_surfels must be >= 1, got {}", batch_surfels);
  if (std::string m = ShadingOptions{cache_blocks}.Check(); !m.empty()) return m;
  // From the disc's edge (SplatOptions::disc_sigmas, 2): a splat cut inside its own disc would
  // leave holes between discs that close the surface.
  if (!(low_pass_variance_px2 >= 0.01 && low_pass_variance_px2 <= 4))
    return fmt::format("low_pass_variance_px2 must be in [0.01, 4], got {}", low_pass_variance_px2);
  if (!(cutoff_sigmas >= SplatOptions{}.disc_sigmas && cutoff_sigmas <= 4))
    return fmt::format("cutoff_sigmas must be in [{}, 4] (from the surfel disc's edge), got {}",
                       SplatOptions{}.disc_sigmas, cutoff_sigmas);
  if (!(depth_tolerance_rel >= 0 && depth_tolerance_rel < 1))
    return fmt::format("depth_tolerance_rel must be in [0, 1), got {}", depth_tolerance_rel);
  return {};
}

void RenderOptions::FromPreset(RenderPreset preset, RenderOptions* o) {
  // From the trade-off sweep of `srf bench --suite render --doll true`: each lies on the Pareto
  // front of run time (doll-scale rig) against the error of each frame and the temporal error
  // over an animation of novel views under a light sweeping 120° of azimuth, and blends at
  // least two lamps per view. fast: the nearest view, two lamps (pops under a light sweep);
  // balanced: two views, four lamps: it does not pop (its frames' second temporal difference
  // within 10 % of the truth's), blends views (1 view × 4 lamps is faster and does not pop
  // either, but shows one view alone) and has 0.9 dB less temporal error than the earlier
  // 4 views × 1 lamp; best: six views, four lamps, the most accurate in both measures.
  switch (preset) {
    case RenderPreset::kFast:
      o->k_views = 1;
      o->k_lamps = 2;
      break;
    case RenderPreset::kBalanced:
      o->k_views = 2;
      o->k_lamps = 4;
      break;
    case RenderPreset::kBest:
      o->k_views = 6;
      o->k_lamps = 4;
      break;
  }
  o->low_pass = true;
  o->low_pass_variance_px2 = 0.25;
  o->cutoff_sigmas = 2.0;
}

std::string FrameStats::Summary() const {
  return fmt::format(
      "impostor: {}\n"
      "visibility: {} surfels, {} visible, {} outside, {} backface, {} hidden\n"
      "views: {} queries, {} regular, {} exact, {} few-valid, {} uniform, {} relaxed, {} nearest, "
      "{} invalid, {} exhaustive; {} unprojectable\n"
      "lamps: {} queries, {} regular, {} exact, {} few-valid, {} uniform, {} invalid; {} lights, "
      "{} (surfel, light) pairs skipped\n"
      "shading: {} ops ({} lamp terms), {} taps, {} block decodes, {} unstored, {} clamped at "
      "zero; {} of {} batches sorted\n"
      "splat: {}\n"
      "time: impostor {:.3f} s, visibility {:.3f} s, queries {:.3f} s, shading {:.3f} s, splat "
      "{:.3f} s, total {:.3f} s{}{}; non-finite pixels {}",
      impostor.Summary(), surfels, visible, outside, backface, hidden, view_blend.queries,
      view_blend.regular, view_blend.exact, view_blend.few_valid, view_blend.uniform,
      view_blend.relaxed, view_blend.nearest, view_blend.invalid_input, view_blend.exhaustive,
      unprojectable, lamp_blend.queries, lamp_blend.regular, lamp_blend.exact, lamp_blend.few_valid,
      lamp_blend.uniform, lamp_blend.invalid_input, lights, light_skips, shading.ops, shading.terms,
      shading.taps, shading.decodes, shading.unstored, shading.clamped, shading.sorted_batches,
      shading.batches, splat.Summary(), seconds_impostor, seconds_visibility, seconds_queries,
      seconds_shading, seconds_splat, seconds_total, reused_geometry ? " (geometry reused)" : "",
      reused_image ? " (image reused)" : "", non_finite_pixels);
}

Eigen::Vector3f IndexColor(int index) {
  // A hash of the index to a hue, full saturation and value, so neighbouring views differ.
  uint32_t h = uint32_t(index) * 2654435761u;
  h ^= h >> 16;
  const float hue = float(h % 3600) / 600.f;  // [0, 6)
  const int sector = int(hue);
  const float f = hue - float(sector);
  switch (sector) {
    case 0:
      return {1, f, 0};
    case 1:
      return {1 - f, 1, 0};
    case 2:
      return {0, 1, f};
    case 3:
      return {0, 1 - f, 1};
    case 4:
      return {f, 0, 1};
    default:
      return {1, 0, 1 - f};
  }
}

// One light prepared for a surfel.
struct FrameRenderer::SurfelLight {
  Eigen::Vector3d query;  // the lamp query direction in acq
  double inv_d2 = 0;      // point: 1 / |P − p*|²; directional: 1 / d_c²
  int index = 0;
  // The lamp blend of the last table step asked for: the views of one step share their lamps,
  // and the k views of a surfel are often cameras of one step.
  int step = -1;
  BlendList lamps;
};

struct FrameRenderer::OpScratch {
  ShadingBatch batch;
  // Per lamp index, its term in the operation being made (-1: none yet): lights that pick the
  // same lamp of a view share one term, so an operation has at most the view's lamp count of
  // terms however many lights the frame has (an environment map's hundreds).
  std::vector<int32_t> term_of_lamp;
  std::vector<SurfelLight> lights;
  BlendStats views, lamps;
  int64_t light_skips = 0, unprojectable = 0;
};

// ---- renderer ----

FrameRenderer::FrameRenderer(const RenderScene& scene, const RenderOptions& options)
    : scene_(scene),
      options_(options),
      mapping_(options.mapping),
      mode_(options.mode),
      views_(ViewSet::FromCalibratedRig(scene.rig, scene.centre, {options.view_weights})),
      lamps_(LampSet::FromCalibratedRig(scene.rig, scene.centre, {options.lamp_weights})),
      lamp_cells_(lamps_, options.k_lamps) {
  CHECK_MSG(options_.Check().empty(), "{}", options_.Check());
  CHECK_MSG(scene_.Check().empty(), "{}", scene_.Check());
}

FrameRenderer::~FrameRenderer() = default;

void FrameRenderer::ComputeDirectionMaps(const Warp& warp) {
  const int64_t n = scene_.surfels.size();
  normal_.resize(3, n);
  ParallelFor(n, [&](int64_t i) {
    normal_.col(i) = frames_.AcqFromObject(i).transpose() * scene_.n0.col(i);
  });
  if (DirectionsByL(mapping_)) {
    direction_map_.resize(9, 0);
    return;
  }
  direction_map_.resize(9, n);
  ParallelFor(n, [&](int64_t i) {
    Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
    if (mapping_ == DirectionMapping::kInverseJacobian) {
      // J = (u, v, w) R0ᵀ with w = (Ψ(p0 + ε n0) − Ψ(p0 − ε n0)) / 2ε, as eq. 6 for u and v.
      const Eigen::Vector3d p0 = scene_.surfels.p0.col(i), n0 = scene_.n0.col(i);
      const double eps = 0.1 * scene_.surfels.radius[i];
      const Eigen::Vector3d w = (warp.Evaluate(Eigen::Vector3d(p0 + eps * n0)) -
                                 warp.Evaluate(Eigen::Vector3d(p0 - eps * n0))) /
                                (2 * eps);
      Eigen::Matrix3d uvw;
      uvw << frames_.u.col(i), frames_.v.col(i), w;
      const Eigen::Matrix3d r0 = MrpToRotation(scene_.surfels.r0_mrp.col(i)).toRotationMatrix();
      const Eigen::Matrix3d j = uvw * r0.transpose();
      const double det = j.determinant();
      if (std::isfinite(det) && std::abs(det) > 1e-12) m = j.inverse();
    }
    Eigen::Map<Eigen::Matrix3d>(direction_map_.col(i).data()) = m;
  });
}

void FrameRenderer::VisibilityPass(const FrameCamera& camera, FrameStats* stats) {
  const int64_t n = scene_.surfels.size();
  const CameraIntrinsics& k = camera.intrinsics;
  const int w = k.width, h = k.height;
  const Eigen::Vector3d eye = camera.cam_from_object.Center();
  const double f = 0.5 * (k.fx() + k.fy());
  skip_.assign(n, 1);
  // Pass 1: frustum and facing, and each candidate's inner disc into a per-thread depth buffer.
  enum : uint8_t { kVisible = 0, kOutside = 1, kBackface = 2, kHidden = 3 };
  std::vector<uint8_t>& state = pass_state_;
  std::vector<float>& depth = pass_depth_;
  std::vector<int32_t>& pixel = pass_pixel_;
  state.assign(n, kOutside);
  depth.assign(n, 0.f);
  pixel.assign(n, -1);
  const int threads = ThreadCount();
  zbuffer_.assign(size_t(threads) * w * h, std::numeric_limits<float>::infinity());
  ParallelFor(n, [&](int64_t i, int t) {
    const Eigen::Vector3d p = frames_.p.col(i);
    const Eigen::Vector3d x = camera.cam_from_object * p;
    if (!(x.z() > 0) || !x.allFinite()) return;
    Eigen::Vector2d uv;
    if (!k.Project(x, &uv) || !uv.allFinite()) return;
    const double stretch = std::max(frames_.u.col(i).norm(), frames_.v.col(i).norm());
    const double r = f * scene_.surfels.radius[i] * stretch / x.z() + 1.0;
    if (!std::isfinite(r) || uv.x() + r < -0.5 || uv.y() + r < -0.5 || uv.x() - r > w - 0.5 ||
        uv.y() - r > h - 0.5)
      return;
    if (normal_.col(i).dot(eye - p) <= 0) {
      state[i] = kBackface;
      return;
    }
    state[i] = kVisible;
    depth[i] = float(x.z());
    const int px = int(std::lround(uv.x())), py = int(std::lround(uv.y()));
    if (px < 0 || py < 0 || px >= w || py >= h) return;  // near the edge: kept, never hides
    pixel[i] = py * w + px;
    const int ri = std::min(64, int(0.5 * (r - 1.0)));
    float* zb = zbuffer_.data() + size_t(t) * w * h;
    for (int y = std::max(0, py - ri); y <= std::min(h - 1, py + ri); ++y)
      for (int xx = std::max(0, px - ri); xx <= std::min(w - 1, px + ri); ++xx) {
        float& z = zb[size_t(y) * w + xx];
        z = std::min(z, float(x.z()));
      }
  });
  for (int t = 1; t < threads; ++t) {
    const float* zb = zbuffer_.data() + size_t(t) * w * h;
    for (size_t j = 0; j < size_t(w) * h; ++j) zbuffer_[j] = std::min(zbuffer_[j], zb[j]);
  }
  // Pass 2: hidden when clearly behind the nearest inner disc at the centre pixel.
  const double tol = 2 * options_.depth_tolerance_rel;
  for (int64_t i = 0; i < n; ++i) {
    if (state[i] == kVisible && pixel[i] >= 0 &&
        double(depth[i]) > double(zbuffer_[pixel[i]]) * (1 + tol))
      state[i] = kHidden;
    switch (state[i]) {
      case kVisible:
        ++stats->visible;
        skip_[i] = 0;
        break;
      case kOutside:
        ++stats->outside;
        break;
      case kBackface:
        ++stats->backface;
        break;
      default:
        ++stats->hidden;
        break;
    }
  }
}

// What every surfel of a frame shares.
struct FrameRenderer::ShadeContext {
  Eigen::Vector3d eye;
  double f_out = 0;    // the output camera's focal length in pixels
  bool near = false;   // lamps at their calibrated positions (else distant)
  double inv_dc2 = 0;  // directional lights: 1 / d_c²
};

// One surfel's place in the frame: p (deformed), p0 (as captured) and the direction map m from
// the deformed object frame to the acq frame.
struct FrameRenderer::SurfelGeometry {
  Eigen::Vector3d p, p0;
  Eigen::Matrix3d m;
};

void FrameRenderer::PrepareSurfel(const FrameSpec& frame, const ShadeContext& ctx, int64_t i,
                                  OpScratch& sc, SurfelGeometry* g, BlendList* vb) const {
  const RenderScene& s = scene_;
  g->p = frames_.p.col(i);
  g->p0 = s.surfels.p0.col(i);
  g->m = DirectionsByL(mapping_)
             ? Eigen::Matrix3d(frames_.AcqFromObject(i))
             : Eigen::Matrix3d(Eigen::Map<const Eigen::Matrix3d>(direction_map_.col(i).data()));
  const Eigen::Vector3d& p = g->p;
  const Eigen::Matrix3d& m = g->m;
  const Eigen::Vector3d v_acq = m * (ctx.eye - p).normalized();
  const double footprint = options_.resolution_term ? (ctx.eye - p).norm() / ctx.f_out : 0.0;
  views_.Blend(
      g->p0, v_acq.normalized(), options_.k_views,
      [&](int view, bool relaxed) { return s.visibility.Sees(i, view, relaxed); }, vb, &sc.views,
      footprint);
  // The lights this surfel faces, with their lamp query directions.
  sc.lights.clear();
  for (int li = 0; li < int(frame.lights.size()); ++li) {
    const LightSample& light = frame.lights[li];
    SurfelLight sl;
    sl.index = li;
    Eigen::Vector3d to_light;
    if (light.point) {
      const Eigen::Vector3d d = light.position_or_direction - p;
      const double d2 = d.squaredNorm();
      if (!(d2 > 0) || !std::isfinite(d2)) {
        ++sc.light_skips;  // a light on the surfel: no direction, no finite attenuation
        continue;
      }
      to_light = d / std::sqrt(d2);
      sl.inv_d2 = 1.0 / d2;
      const Eigen::Vector3d virtual_light = g->p0 + m * d;
      sl.query = ctx.near ? Eigen::Vector3d(virtual_light - s.centre) : Eigen::Vector3d(m * d);
    } else {
      to_light = light.position_or_direction;
      sl.inv_d2 = ctx.inv_dc2;
      sl.query = m * to_light;
    }
    if (options_.light_cut && normal_.col(i).dot(to_light) <= 0) {
      ++sc.light_skips;
      continue;
    }
    const double qn = sl.query.norm();
    if (!(qn > 0) || !std::isfinite(qn)) {
      ++sc.light_skips;
      continue;
    }
    sl.query /= qn;
    sc.lights.push_back(sl);
  }
}

bool FrameRenderer::ProjectIntoView(int view, const Eigen::Vector3d& p0, Eigen::Vector2d* uv,
                                    OpScratch& sc) const {
  const Eigen::Vector3d x = scene_.rig.cam_from_acq[view] * p0;
  if (!(x.z() > 0) || !scene_.rig.Intrinsics(view).Project(x, uv) || !uv->allFinite()) {
    ++sc.unprojectable;
    return false;
  }
  return true;
}

void FrameRenderer::BlendLamps(int view, int step, SurfelLight& sl, OpScratch& sc) const {
  if (sl.step == step) return;
  lamp_cells_.Blend(view, sl.query, &sl.lamps, &sc.lamps);
  sl.step = step;
}

void FrameRenderer::EmitShadingOps(const FrameSpec& frame, const ShadeContext& ctx, int64_t i,
                                   const SurfelGeometry& g, const BlendList& vb,
                                   OpScratch& sc) const {
  const RenderScene& s = scene_;
  for (int e = 0; e < vb.size; ++e) {
    const int view = vb[e].index;
    const double vw = vb[e].weight;
    Eigen::Vector2d uv;
    if (!ProjectIntoView(view, g.p0, &uv, sc)) continue;
    const int step = s.rig.StepOfView(view);
    // One operation per view: the lamps of every light are its terms (render/shading.h).
    std::vector<ShadingTerm>& terms = sc.batch.terms;
    const size_t first = terms.size();
    for (SurfelLight& sl : sc.lights) {
      BlendLamps(view, step, sl, sc);
      const BlendList& lb = sl.lamps;
      const Eigen::Vector3d& rgb = frame.lights[sl.index].rgb;
      for (int j = 0; j < lb.size; ++j) {
        const int lamp = lb[j].index;
        const double dj2 = ctx.near ? (s.rig.lamp_in_acq[step][lamp] - g.p0).squaredNorm() : 1.0;
        const double w = vw * lb[j].weight * dj2 * sl.inv_d2;
        int32_t& at = sc.term_of_lamp[lamp];
        if (at < 0) {
          at = int32_t(terms.size() - first);
          terms.push_back({uint16_t(lamp), {0, 0, 0}});
        }
        ShadingTerm& term = terms[first + at];
        for (int c = 0; c < 3; ++c) term.weight[c] += float(w * rgb[c]);
      }
    }
    for (size_t t = first; t < terms.size(); ++t) sc.term_of_lamp[terms[t].lamp] = -1;
    sc.batch.AddOp(int32_t(i), uint16_t(view), float(uv.x()), float(uv.y()));
  }
}

Eigen::Vector3f FrameRenderer::BlendingField(const SurfelGeometry& g, const BlendList& vb,
                                             OpScratch& sc) const {
  Eigen::Vector3f field = Eigen::Vector3f::Zero();
  for (int e = 0; e < vb.size; ++e) {
    const int view = vb[e].index;
    const double vw = vb[e].weight;
    if (mode_ == RenderMode::kViewField) {
      field += float(vw) * IndexColor(view);
      continue;
    }
    // kLampField: the lamp blend of the first light the surfel faces, weighted by the views'.
    Eigen::Vector2d uv;
    if (!ProjectIntoView(view, g.p0, &uv, sc)) continue;
    const int step = scene_.rig.StepOfView(view);
    for (SurfelLight& sl : sc.lights) {
      BlendLamps(view, step, sl, sc);
      if (&sl != &sc.lights.front()) continue;
      const BlendList& lb = sl.lamps;
      for (int j = 0; j < lb.size; ++j) field += float(vw * lb[j].weight) * IndexColor(lb[j].index);
    }
  }
  return field;
}

// What a tile of the shading pass needs besides the frame: taken from the pool by the thread
// that runs the tile, so a worker serves one tile at a time and tiles need no barrier between
// their queries and their shading.
struct FrameRenderer::TileWorker {
  OpScratch sc;
  Shader shader;  // on the calling thread (threads = 1)
  ShadingStats shading;
  double seconds_queries = 0, seconds_shading = 0;
  TileWorker(const ReflectanceFile& file, const ShadingOptions& options)
      : shader(file, options, 1) {}
};

std::unique_ptr<FrameRenderer::TileWorker> FrameRenderer::MakeWorker() const {
  return std::make_unique<TileWorker>(
      *scene_.reflectance,
      ShadingOptions{options_.cache_blocks, options_.order, options_.fold_lamps});
}

FrameRenderer::TileWorker* FrameRenderer::TakeWorker() {
  std::lock_guard<std::mutex> lock(pool_mutex_);
  if (free_workers_.empty()) {
    // More tiles at once than ThreadCount() workers (a loop's threads are at most that many, so
    // this is not expected): one more worker, kept like the others.
    workers_.push_back(MakeWorker());
    ResetWorker(*workers_.back());
    return workers_.back().get();
  }
  TileWorker* w = free_workers_.back();
  free_workers_.pop_back();
  return w;
}

void FrameRenderer::ResetWorker(TileWorker& w) const {
  OpScratch& sc = w.sc;
  sc.batch.clear();
  sc.term_of_lamp.assign(size_t(scene_.rig.NumLampDirections()), -1);
  sc.views = sc.lamps = {};
  sc.light_skips = sc.unprojectable = 0;
  w.shading = {};
  w.seconds_queries = w.seconds_shading = 0;
}

void FrameRenderer::ReturnWorker(TileWorker* w) {
  std::lock_guard<std::mutex> lock(pool_mutex_);
  free_workers_.push_back(w);
}

void FrameRenderer::ShadeSurfels(const FrameSpec& frame, FrameStats* stats) {
  const int64_t n = scene_.surfels.size();
  const RenderScene& s = scene_;
  ShadeContext ctx;
  ctx.eye = frame.camera.cam_from_object.Center();
  ctx.f_out = 0.5 * (frame.camera.intrinsics.fx() + frame.camera.intrinsics.fy());
  ctx.near = s.rig.lamp_model == LampModel::kNear;
  ctx.inv_dc2 = 1.0 / (s.lamp_distance_m * s.lamp_distance_m);
  colours_.setZero(3, n);
  // One worker per thread, kept between frames (cleared, not freed: a tile's operations are
  // megabytes).
  while (int(workers_.size()) < ThreadCount()) workers_.push_back(MakeWorker());
  free_workers_.clear();
  for (auto& w : workers_) {
    ResetWorker(*w);
    free_workers_.push_back(w.get());
  }
  // The colour mode shades through lookups; the blending-field pictures colour surfels directly.
  const bool lookups = mode_ == RenderMode::kColor;
  // Tiles of batch_surfels surfels, taken by whichever thread is free (work stealing): a tile's
  // operations are made and executed by one worker into the tile's own columns of colours_, so
  // the colours do not depend on the thread count or on which thread ran a tile.
  const int64_t tile = options_.batch_surfels;
  const auto pass_start = std::chrono::steady_clock::now();
  ParallelFor((n + tile - 1) / tile, [&](int64_t t) {
    TileWorker* w = TakeWorker();
    struct Return {
      FrameRenderer* r;
      TileWorker* w;
      ~Return() { r->ReturnWorker(w); }
    } give_back{this, w};
    OpScratch& sc = w->sc;
    const int64_t begin = t * tile, end = std::min(n, begin + tile);
    const auto t0 = std::chrono::steady_clock::now();
    BlendList vb;
    SurfelGeometry g;
    for (int64_t i = begin; i < end; ++i) {
      if (skip_[i]) continue;
      PrepareSurfel(frame, ctx, i, sc, &g, &vb);
      if (lookups)
        EmitShadingOps(frame, ctx, i, g, vb, sc);
      else
        colours_.col(i) = BlendingField(g, vb, sc);
    }
    w->seconds_queries += Seconds(t0);
    const auto t1 = std::chrono::steady_clock::now();
    if (!sc.batch.empty()) w->shading += w->shader.Execute(&sc.batch, begin, end, &colours_);
    w->seconds_shading += Seconds(t1);
  });
  // The pass's wall time, split between queries and shading as the workers' time was.
  const double wall = Seconds(pass_start);
  double queries = 0, shading = 0;
  for (const auto& w : workers_) {
    const OpScratch& sc = w->sc;
    stats->view_blend += sc.views;
    stats->lamp_blend += sc.lamps;
    stats->light_skips += sc.light_skips;
    stats->unprojectable += sc.unprojectable;
    stats->shading += w->shading;
    queries += w->seconds_queries;
    shading += w->seconds_shading;
  }
  const double busy = queries + shading;
  stats->seconds_queries += busy > 0 ? wall * queries / busy : wall;
  stats->seconds_shading += busy > 0 ? wall * shading / busy : 0;
}

FrameStats FrameRenderer::Render(const FrameSpec& frame, Image* out) {
  const auto start = std::chrono::steady_clock::now();
  FrameStats stats;
  stats.surfels = scene_.surfels.size();
  stats.lights = int64_t(frame.lights.size());
  if (have_frame_ && frame.all_still) {
    *out = last_image_;
    stats.reused_geometry = stats.reused_image = true;
    stats.seconds_total = Seconds(start);
    return stats;
  }
  auto t = std::chrono::steady_clock::now();
  if (!(have_frame_ && frame.warp_still)) {
    ImpostorOptions io;
    if (mapping_ == DirectionMapping::kRigidBisector)
      io.construction = FrameConstruction::kBisector;
    stats.impostor = ComputeImpostorFrames(frame.warp, scene_.surfels, io, &frames_);
    ComputeDirectionMaps(frame.warp);
  } else {
    stats.reused_geometry = true;
  }
  stats.seconds_impostor = Seconds(t);
  t = std::chrono::steady_clock::now();
  VisibilityPass(frame.camera, &stats);
  stats.seconds_visibility = Seconds(t);
  if (mode_ != RenderMode::kStretchAnisotropy) {
    ShadeSurfels(frame, &stats);
  } else {
    colours_.setZero(3, scene_.surfels.size());
  }
  t = std::chrono::steady_clock::now();
  SplatSurfels in;
  in.p = &frames_.p;
  in.u = &frames_.u;
  in.v = &frames_.v;
  in.color = &colours_;
  in.radius = &scene_.surfels.radius;
  in.skip = &skip_;
  SplatOptions so;
  so.cutoff_sigmas = options_.cutoff_sigmas;  // >= so.disc_sigmas (Check)
  so.low_pass = options_.low_pass;
  so.low_pass_variance_px2 = options_.low_pass_variance_px2;
  so.normalize = options_.ewa_normalization;
  so.depth_tolerance_rel = options_.depth_tolerance_rel;
  so.mode =
      mode_ == RenderMode::kStretchAnisotropy ? SplatMode::kStretchAnisotropy : SplatMode::kColor;
  stats.splat =
      Splat(in, frame.camera.intrinsics, frame.camera.cam_from_object, so, &splat_images_);
  stats.seconds_splat = Seconds(t);
  *out = splat_images_.color;
  for (float& x : out->data)
    if (!std::isfinite(x)) {
      ++stats.non_finite_pixels;
      x = 0;
    }
  last_image_ = *out;
  have_frame_ = true;
  stats.seconds_total = Seconds(start);
  return stats;
}

}  // namespace srf::render
