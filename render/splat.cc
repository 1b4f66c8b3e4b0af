#include "render/splat.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <fmt/format.h>

#include "core/check.h"
#include "core/parallel.h"

namespace srf::render {
namespace {

// One splat set up for rasterization. Kept as a record (not split per field) because the raster
// loop reads every field of one splat together: one or two cache lines per splat.
struct SplatSetup {
  float mx, my;      // centre in pixels
  float qa, qb, qc;  // conic Q = [qa qb; qb qc]
  float z, gx, gy;   // depth at the centre and its screen gradient (surfel plane)
  float z_range;     // |z − Z| is clamped to this (the plane far from the centre means nothing)
  float amp;         // the normalisation factor of the weight (1 without)
  float r, g, b;
  int x0, y0, x1, y1;  // inclusive pixel bounding box, clipped to the image
};

enum class Outcome {
  kSplatted,
  kSkipped,
  kNonFinite,
  kBehind,
  kBackface,
  kDegenerate,
  kHuge,
  kOff
};

void Count(Outcome o, SplatStats* s) {
  switch (o) {
    case Outcome::kSplatted:
      ++s->splatted;
      break;
    case Outcome::kSkipped:
      ++s->skipped;
      break;
    case Outcome::kNonFinite:
      ++s->non_finite;
      break;
    case Outcome::kBehind:
      ++s->behind;
      break;
    case Outcome::kBackface:
      ++s->backface;
      break;
    case Outcome::kDegenerate:
      ++s->degenerate;
      break;
    case Outcome::kHuge:
      ++s->huge;
      break;
    case Outcome::kOff:
      ++s->off_screen;
      break;
  }
}

bool Finite(const Eigen::Vector3d& a) { return a.allFinite(); }

Outcome SetUp(const SplatSurfels& in, int64_t i, const CameraIntrinsics& camera,
              const Eigen::Matrix3d& rot, const Eigen::Vector3d& trans, const SplatOptions& o,
              SplatSetup* s) {
  if (in.skip && (*in.skip)[i]) return Outcome::kSkipped;
  const double scale = in.radius ? (*in.radius)[i] : 1.0;
  const Eigen::Vector3d p = in.p->col(i);
  const Eigen::Vector3d u_w = in.u->col(i) * scale, v_w = in.v->col(i) * scale;
  if (!Finite(p) || !Finite(u_w) || !Finite(v_w) || !std::isfinite(scale))
    return Outcome::kNonFinite;
  std::array<float, 3> color{0.f, 0.f, 0.f};
  if (o.mode == SplatMode::kColor) {
    const Eigen::Vector3f c = in.color->col(i);
    if (!c.allFinite()) return Outcome::kNonFinite;
    color = {c.x(), c.y(), c.z()};
  }

  const Eigen::Vector3d pc = rot * p + trans;
  const Eigen::Vector3d u = rot * u_w, v = rot * v_w;
  if (!(pc.z() > 0)) return Outcome::kBehind;
  // The camera sits at the origin of its frame: the surfel faces away when its normal points
  // along the viewing ray pc.
  if (o.cull_backfaces && u.cross(v).dot(pc) > 0) return Outcome::kBackface;
  Eigen::Vector2d m;
  camera.Project(pc, &m);
  if (!m.allFinite()) return Outcome::kBehind;

  // J of the pinhole projection (fx X/Z + cx, fy Y/Z + cy) at pc, applied to u and v:
  // J a = (fx (a_x Z − X a_z) / Z², fy (a_y Z − Y a_z) / Z²).
  const double X = pc.x(), Y = pc.y(), Z = pc.z(), iz2 = 1.0 / (Z * Z);
  const double fx = camera.fx(), fy = camera.fy();
  const Eigen::Vector2d ju(fx * (u.x() * Z - X * u.z()) * iz2, fy * (u.y() * Z - Y * u.z()) * iz2);
  const Eigen::Vector2d jv(fx * (v.x() * Z - X * v.z()) * iz2, fy * (v.y() * Z - Y * v.z()) * iz2);
  // V = M Mᵀ with M = [Ju Jv] / k: the unit disc is the kσ ellipse of N(0, V).
  const double ik2 = 1.0 / (o.disc_sigmas * o.disc_sigmas);
  double vxx = (ju.x() * ju.x() + jv.x() * jv.x()) * ik2;
  double vxy = (ju.x() * ju.y() + jv.x() * jv.y()) * ik2;
  double vyy = (ju.y() * ju.y() + jv.y() * jv.y()) * ik2;
  if (o.low_pass) {
    vxx += o.low_pass_variance_px2;
    vyy += o.low_pass_variance_px2;
  }
  const double det = vxx * vyy - vxy * vxy;
  if (!std::isfinite(det) || !(det > (o.low_pass ? 0.0 : o.min_det_px4)))
    return Outcome::kDegenerate;
  // The c-σ ellipse dᵀV⁻¹d = c² spans ±c√Vxx in x and ±c√Vyy in y.
  const double c = o.cutoff_sigmas;
  const double ex = c * std::sqrt(vxx), ey = c * std::sqrt(vyy);
  if (!(std::max(ex, ey) <= o.max_radius_px)) return Outcome::kHuge;
  const double lo_x = m.x() - ex, hi_x = m.x() + ex, lo_y = m.y() - ey, hi_y = m.y() + ey;
  if (hi_x < 0 || hi_y < 0 || lo_x > camera.width - 1 || lo_y > camera.height - 1)
    return Outcome::kOff;
  s->x0 = std::max(0, int(std::ceil(lo_x)));
  s->x1 = std::min(camera.width - 1, int(std::floor(hi_x)));
  s->y0 = std::max(0, int(std::ceil(lo_y)));
  s->y1 = std::min(camera.height - 1, int(std::floor(hi_y)));
  if (s->x0 > s->x1 || s->y0 > s->y1) return Outcome::kOff;

  // |det J| / (2π √det V) with |det J| = |det [Ju Jv]| / r² (render/splat.h). A factor that is
  // not a positive finite float (an edge-on splat: det [Ju Jv] = 0) leaves the splat no weight.
  double amp = 1.0;
  if (o.normalize) {
    const double area = std::abs(ju.x() * jv.y() - jv.x() * ju.y()) / (scale * scale);
    amp = area / (2 * std::numbers::pi * std::sqrt(det));
    if (!(std::isfinite(amp) && float(amp) > 0 && std::isfinite(float(amp))))
      return Outcome::kDegenerate;
  }
  s->amp = float(amp);
  s->mx = float(m.x());
  s->my = float(m.y());
  s->qa = float(vyy / det);
  s->qb = float(-vxy / det);
  s->qc = float(vxx / det);
  // Depth over the surfel plane: a screen offset d has surfel coordinates (s, t) = [Ju Jv]⁻¹ d
  // (the dual basis), so z(d) = Z + (s, t)·(u_z, v_z) = Z + g·d with
  // g = (u_z, v_z) [Ju Jv]⁻¹ = (u_z Jv_y − v_z Ju_y, v_z Ju_x − u_z Jv_x) / det[Ju Jv].
  // Near edge-on the inverse blows up; the plane is then useless and the centre depth is used.
  const double det_m = ju.x() * jv.y() - jv.x() * ju.y();
  s->z = float(Z);
  s->gx = s->gy = 0.f;
  if (std::abs(det_m) > 1e-3 * ju.norm() * jv.norm()) {
    s->gx = float((u.z() * jv.y() - v.z() * ju.y()) / det_m);
    s->gy = float((v.z() * ju.x() - u.z() * jv.x()) / det_m);
  }
  // Within the cut-off, |(s, t)| ≤ c / k before the low-pass widening; beyond that the plane is
  // extrapolated, so the depth excursion is bounded by the surfel's own.
  s->z_range = float(c / o.disc_sigmas * std::hypot(u.z(), v.z()));

  if (o.mode == SplatMode::kStretchAnisotropy) {
    // Singular values of [u v]: square roots of the eigenvalues of the Gram matrix.
    const double guu = u.squaredNorm(), gvv = v.squaredNorm(), guv = u.dot(v);
    const double tr = guu + gvv,
                 disc = std::sqrt(std::max(0.0, (guu - gvv) * (guu - gvv) / 4 + guv * guv));
    const double l1 = tr / 2 + disc, l2 = tr / 2 - disc;
    const double ratio = l2 > 0 ? std::sqrt(l1 / l2) : std::numeric_limits<double>::infinity();
    color = StretchColor(ratio);
  }
  s->r = color[0];
  s->g = color[1];
  s->b = color[2];
  return Outcome::kSplatted;
}

// Per-thread pixel buffers of one tile.
struct TileScratch {
  std::vector<float> zmin, w, rgb;
  // The tile's splats copied together: both passes then read them contiguously instead of
  // gathering from the whole frame's setup twice.
  std::vector<SplatSetup> splats;
  void Resize(int n) {
    zmin.resize(n);
    w.resize(n);
    rgb.resize(3 * size_t(n));
  }
};

}  // namespace

// The frame's splat set-ups and tile lists, kept with the images between calls.
struct SplatScratch {
  std::vector<SplatSetup> setup;
  std::vector<uint8_t> valid;
  std::vector<int64_t> offset, cursor, list;
};

SplatImages::SplatImages() = default;
SplatImages::~SplatImages() = default;
SplatImages::SplatImages(SplatImages&&) noexcept = default;
SplatImages& SplatImages::operator=(SplatImages&&) noexcept = default;

std::string SplatOptions::Check() const {
  if (!(disc_sigmas > 0 && disc_sigmas <= 6))
    return fmt::format("disc_sigmas must be in (0, 6], got {}", disc_sigmas);
  // Beyond 6σ the weight exp(−18) is below float resolution against the centre's.
  if (!(cutoff_sigmas > 0 && cutoff_sigmas <= 6))
    return fmt::format("cutoff_sigmas must be in (0, 6], got {}", cutoff_sigmas);
  if (!(depth_tolerance_abs_m >= 0 && std::isfinite(depth_tolerance_abs_m)))
    return fmt::format("depth_tolerance_abs_m must be finite and >= 0, got {}",
                       depth_tolerance_abs_m);
  if (!(depth_tolerance_rel >= 0 && std::isfinite(depth_tolerance_rel)))
    return fmt::format("depth_tolerance_rel must be finite and >= 0, got {}", depth_tolerance_rel);
  if (!(low_pass_variance_px2 >= 0.01 && low_pass_variance_px2 <= 4))
    return fmt::format("low_pass_variance_px2 must be in [0.01, 4], got {}", low_pass_variance_px2);
  if (!(max_radius_px >= 1 && max_radius_px <= 1e5))
    return fmt::format("max_radius_px must be in [1, 1e5], got {}", max_radius_px);
  if (!(min_det_px4 > 0 && std::isfinite(min_det_px4)))
    return fmt::format("min_det_px4 must be finite and > 0, got {}", min_det_px4);
  if (tile_size < 4 || tile_size > 1024)
    return fmt::format("tile_size must be in [4, 1024], got {}", tile_size);
  for (float b : background)
    if (!std::isfinite(b)) return "background must be finite";
  return "";
}

std::string SplatSurfels::Check(SplatMode mode) const {
  if (!p || !u || !v) return "p, u and v are required";
  const int64_t n = p->cols();
  if (u->cols() != n || v->cols() != n)
    return fmt::format("u ({}) and v ({}) must have as many columns as p ({})", u->cols(),
                       v->cols(), n);
  if (mode == SplatMode::kColor && !color) return "color is required in colour mode";
  if (color && color->cols() != n)
    return fmt::format("color has {} columns, p has {}", color->cols(), n);
  if (radius && radius->size() != n)
    return fmt::format("radius has {} entries, p has {} columns", radius->size(), n);
  if (skip && int64_t(skip->size()) != n)
    return fmt::format("skip has {} entries, p has {} columns", skip->size(), n);
  return "";
}

std::string SplatStats::Summary() const {
  return fmt::format(
      "{} surfels: {} splatted, {} skipped, {} non-finite, {} behind, {} backface, {} degenerate, "
      "{} huge, {} off-screen; {} pixels covered",
      surfels, splatted, skipped, non_finite, behind, backface, degenerate, huge, off_screen,
      covered_pixels);
}

std::array<float, 3> StretchColor(double ratio) {
  // t = log₂(ratio) / 2: 0 at 1:1 (blue), 0.5 at 1:2 (green), 1 at 1:4 (red).
  double t = ratio > 1 ? std::log2(ratio) / 2 : 0.0;
  if (!(t < 1)) t = 1;  // also infinity and NaN (a collapsed axis): the most stretched colour
  if (t < 0.5) return {0.f, float(2 * t), float(1 - 2 * t)};
  return {float(2 * t - 1), float(2 - 2 * t), 0.f};
}

namespace {

// Draws one tile (pixels [tx0, tx1] × [ty0, ty1]) from its splats, sc->splats in surfel order:
// the nearest depth per pixel, then the splats within the depth tolerance of it blended. Writes
// every pixel of the tile; returns how many got weight.
int64_t RasterizeTile(const SplatOptions& options, int tx0, int ty0, int tx1, int ty1,
                      TileScratch* scratch, SplatImages* out) {
  TileScratch& sc = *scratch;
  const int ts = options.tile_size;
  const float c2 = float(options.cutoff_sigmas * options.cutoff_sigmas);
  const float tol_rel = float(options.depth_tolerance_rel);
  const float tol_abs = float(options.depth_tolerance_abs_m);
  const float inf = std::numeric_limits<float>::infinity();
  int64_t covered = 0;
  std::fill(sc.zmin.begin(), sc.zmin.end(), inf);
  std::fill(sc.w.begin(), sc.w.end(), 0.f);
  std::fill(sc.rgb.begin(), sc.rgb.end(), 0.f);
  // pass == 0: nearest depth per pixel; pass == 1: blend the splats within tolerance of it.
  for (int pass = 0; pass < 2; ++pass) {
    for (const SplatSetup& s : sc.splats) {
      const int x0 = std::max(s.x0, tx0), x1 = std::min(s.x1, tx1);
      const int y0 = std::max(s.y0, ty0), y1 = std::min(s.y1, ty1);
      for (int y = y0; y <= y1; ++y) {
        const float dy = float(y) - s.my;
        // The row's span inside the cut-off: qa dx² + 2 qb dy dx + qc dy² − c² ≤ 0.
        const float disc = s.qb * s.qb * dy * dy - s.qa * (s.qc * dy * dy - c2);
        if (!(disc >= 0)) continue;
        const float root = std::sqrt(disc), centre = s.mx - s.qb * dy / s.qa;
        // One pixel of slack each side; the test on q below decides, so rounding here
        // cannot change the result.
        const int xa = std::max(x0, int(std::floor(centre - root / s.qa)) - 1);
        const int xb = std::min(x1, int(std::ceil(centre + root / s.qa)) + 1);
        const int row = (y - ty0) * ts - tx0;
        for (int x = xa; x <= xb; ++x) {
          const float dx = float(x) - s.mx;
          const float q = s.qa * dx * dx + 2.f * s.qb * dx * dy + s.qc * dy * dy;
          if (!(q <= c2)) continue;
          const float dz = std::clamp(s.gx * dx + s.gy * dy, -s.z_range, s.z_range);
          const float z = s.z + dz;
          float& zmin = sc.zmin[size_t(row + x)];
          if (pass == 0) {
            zmin = std::min(zmin, z);
          } else if (z <= zmin + tol_abs + tol_rel * zmin) {
            const float w = s.amp * std::exp(-0.5f * q);
            sc.w[size_t(row + x)] += w;
            float* rgb = &sc.rgb[3 * size_t(row + x)];
            rgb[0] += w * s.r;
            rgb[1] += w * s.g;
            rgb[2] += w * s.b;
          }
        }
      }
    }
  }
  for (int y = ty0; y <= ty1; ++y) {
    for (int x = tx0; x <= tx1; ++x) {
      const size_t l = size_t((y - ty0) * ts + (x - tx0));
      const float w = sc.w[l];
      if (w > 0) {
        ++covered;
        const float iw = 1.f / w;
        for (int ch = 0; ch < 3; ++ch) out->color.at(x, y, ch) = sc.rgb[3 * l + ch] * iw;
        out->depth.at(x, y, 0) = sc.zmin[l];
        out->weight.at(x, y, 0) = w;
      } else {
        for (int ch = 0; ch < 3; ++ch) out->color.at(x, y, ch) = options.background[ch];
        out->depth.at(x, y, 0) = 0.f;
        out->weight.at(x, y, 0) = 0.f;
      }
    }
  }
  return covered;
}

}  // namespace

SplatStats Splat(const SplatSurfels& surfels, const CameraIntrinsics& camera,
                 const Rigid3d& cam_from_world, const SplatOptions& options, SplatImages* out) {
  const std::string options_error = options.Check();
  CHECK_MSG(options_error.empty(), "{}", options_error);
  const std::string surfels_error = surfels.Check(options.mode);
  CHECK_MSG(surfels_error.empty(), "{}", surfels_error);
  CHECK(camera.width > 0 && camera.height > 0);
  CHECK(out != nullptr);

  const int width = camera.width, height = camera.height;
  const int64_t n = surfels.size();
  const Eigen::Matrix3d rot = cam_from_world.RotationMatrix();
  const Eigen::Vector3d trans = cam_from_world.translation;

  // Phase 1: per-surfel setup, in parallel, each surfel written to its own slot.
  if (!out->scratch) out->scratch = std::make_unique<SplatScratch>();
  SplatScratch& scratch = *out->scratch;
  // resize keeps the capacity of the previous frame: a sequence allocates only when it grows.
  std::vector<SplatSetup>& setup = scratch.setup;
  std::vector<uint8_t>& valid = scratch.valid;
  setup.resize(size_t(n));
  valid.resize(size_t(n));
  std::vector<SplatStats> chunk_stats(size_t(NumChunks(n)));
  ParallelForChunks(n, [&](int64_t begin, int64_t end, int t) {
    SplatStats& st = chunk_stats[size_t(t)];
    for (int64_t i = begin; i < end; ++i) {
      const Outcome o = SetUp(surfels, i, camera, rot, trans, options, &setup[size_t(i)]);
      Count(o, &st);
      valid[size_t(i)] = o == Outcome::kSplatted;
    }
  });
  SplatStats stats;
  stats.surfels = n;
  for (const SplatStats& s : chunk_stats) {
    stats.splatted += s.splatted;
    stats.skipped += s.skipped;
    stats.non_finite += s.non_finite;
    stats.behind += s.behind;
    stats.backface += s.backface;
    stats.degenerate += s.degenerate;
    stats.huge += s.huge;
    stats.off_screen += s.off_screen;
  }

  // Phase 2: bin splats into tiles, in surfel order (counting sort), so that each tile's list
  // and hence each pixel's accumulation order is fixed whatever the thread count.
  const int ts = options.tile_size;
  const int tiles_x = (width + ts - 1) / ts, tiles_y = (height + ts - 1) / ts;
  const int64_t num_tiles = int64_t(tiles_x) * tiles_y;
  std::vector<int64_t>& offset = scratch.offset;
  offset.assign(size_t(num_tiles) + 1, 0);
  for (int64_t i = 0; i < n; ++i) {
    if (!valid[size_t(i)]) continue;
    const SplatSetup& s = setup[size_t(i)];
    for (int ty = s.y0 / ts; ty <= s.y1 / ts; ++ty)
      for (int tx = s.x0 / ts; tx <= s.x1 / ts; ++tx) ++offset[size_t(ty * tiles_x + tx) + 1];
  }
  int64_t max_per_tile = 0;
  for (int64_t t = 0; t < num_tiles; ++t) {
    max_per_tile = std::max(max_per_tile, offset[size_t(t) + 1]);
    offset[size_t(t) + 1] += offset[size_t(t)];
  }
  std::vector<int64_t>& cursor = scratch.cursor;
  std::vector<int64_t>& list = scratch.list;
  cursor.assign(offset.begin(), offset.end() - 1);
  list.resize(size_t(offset.back()));
  for (int64_t i = 0; i < n; ++i) {
    if (!valid[size_t(i)]) continue;
    const SplatSetup& s = setup[size_t(i)];
    for (int ty = s.y0 / ts; ty <= s.y1 / ts; ++ty)
      for (int tx = s.x0 / ts; tx <= s.x1 / ts; ++tx)
        list[size_t(cursor[size_t(ty * tiles_x + tx)]++)] = i;
  }

  // Phase 3: rasterize the tiles, in parallel; each pixel belongs to one tile.
  // Every pixel is written below, so images of the right size are reused as they are.
  const auto fit = [&](Image* im, int channels) {
    if (im->width != width || im->height != height || im->channels != channels)
      *im = Image(width, height, channels);
  };
  fit(&out->color, 3);
  fit(&out->depth, 1);
  fit(&out->weight, 1);
  std::vector<int64_t> chunk_covered(size_t(NumChunks(num_tiles)), 0);
  ParallelForChunks(num_tiles, [&](int64_t begin, int64_t end, int thread) {
    TileScratch sc;
    sc.Resize(ts * ts);
    sc.splats.reserve(size_t(max_per_tile));
    int64_t covered = 0;
    for (int64_t tile = begin; tile < end; ++tile) {
      const int tx0 = int(tile % tiles_x) * ts, ty0 = int(tile / tiles_x) * ts;
      const int tx1 = std::min(width, tx0 + ts) - 1, ty1 = std::min(height, ty0 + ts) - 1;
      sc.splats.clear();
      for (int64_t k = offset[size_t(tile)]; k < offset[size_t(tile) + 1]; ++k)
        sc.splats.push_back(setup[size_t(list[size_t(k)])]);  // within the reserved capacity
      covered += RasterizeTile(options, tx0, ty0, tx1, ty1, &sc, out);
    }
    chunk_covered[size_t(thread)] = covered;
  });
  for (int64_t c : chunk_covered) stats.covered_pixels += c;
  return stats;
}

}  // namespace srf::render
