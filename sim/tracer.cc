#include "sim/tracer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <list>
#include <mutex>

#include <embree3/rtcore.h>
#include <fmt/format.h>

#include "core/check.h"
#include "core/error.h"
#include "core/parallel.h"

namespace srf::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

// One Embree geometry: an analytic shape, or a triangle mesh (a mesh shape, or any shape
// tessellated under a warp).
struct Geom {
  const Part* part = nullptr;
  const Shape* shape = nullptr;
  const Material* material = nullptr;
  int material_index = 0;
  Rigid3d part_from_acq;
  Rigid3d shape_from_acq;
  Eigen::Matrix3d acq_from_shape_rot;
  bool triangles = false;
  // Triangles: the undeformed vertices and normals in acq (p0, n0) and the indices; under a
  // warp also the deformed mesh's smooth outward normals (nd), which bend specular chains.
  std::vector<float> p0, n0, nd;
  std::vector<uint32_t> indices;
};

// Roots of a t^2 + b t + c = 0 in increasing order; false when there are none.
bool SolveQuadratic(double a, double b, double c, double* t0, double* t1) {
  const double disc = b * b - 4 * a * c;
  if (disc < 0 || a == 0) return false;
  // Numerically stable form (Press et al., Numerical Recipes 5.6).
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  double r0 = q / a, r1 = q != 0 ? c / q : r0;
  if (r0 > r1) std::swap(r0, r1);
  *t0 = r0;
  *t1 = r1;
  return true;
}

// Slab test against the box |p_i| <= e_i; [t0, t1] where the ray is inside.
bool SlabBox(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& e,
             double* t0, double* t1) {
  double lo = -kInf, hi = kInf;
  for (int k = 0; k < 3; ++k) {
    if (d[k] == 0) {
      if (std::abs(o[k]) > e[k]) return false;
      continue;
    }
    double a = (-e[k] - o[k]) / d[k], b = (e[k] - o[k]) / d[k];
    if (a > b) std::swap(a, b);
    lo = std::max(lo, a);
    hi = std::min(hi, b);
  }
  *t0 = lo;
  *t1 = hi;
  return lo <= hi;
}

double TorusDistance(const Eigen::Vector3d& p, double big, double small) {
  return std::hypot(std::hypot(p.x(), p.y()) - big, p.z()) - small;
}

// Nearest intersection of the ray o + t d (shape frame) with t in (tmin, tmax).
// floor_m: a cup's floor thickness (Shape::floor_m), unused by the other shapes.
bool IntersectLocal(ShapeKind kind, const Eigen::Vector3d& e, double floor_m,
                    const Eigen::Vector3d& o, const Eigen::Vector3d& d, double tmin, double tmax,
                    double* t_hit) {
  double best = kInf;
  auto offer = [&](double t) {
    if (t > tmin && t < tmax && t < best) best = t;
  };
  switch (kind) {
    case ShapeKind::kSphere:
    case ShapeKind::kEllipsoid: {
      // |(o + t d) / e|^2 = 1.
      const Eigen::Vector3d os = o.cwiseQuotient(e), ds = d.cwiseQuotient(e);
      double t0, t1;
      if (SolveQuadratic(ds.squaredNorm(), 2 * os.dot(ds), os.squaredNorm() - 1, &t0, &t1)) {
        offer(t0);
        offer(t1);
      }
      break;
    }
    case ShapeKind::kCylinder: {
      const double r = e.x(), h = e.z();
      double t0, t1;
      if (SolveQuadratic(d.x() * d.x() + d.y() * d.y(), 2 * (o.x() * d.x() + o.y() * d.y()),
                         o.x() * o.x() + o.y() * o.y() - r * r, &t0, &t1)) {
        for (double t : {t0, t1})
          if (std::abs(o.z() + t * d.z()) <= h) offer(t);
      }
      if (d.z() != 0)
        for (double zc : {-h, h}) {
          const double t = (zc - o.z()) / d.z();
          const double x = o.x() + t * d.x(), y = o.y() + t * d.y();
          if (x * x + y * y <= r * r) offer(t);
        }
      break;
    }
    case ShapeKind::kCup: {
      // Outer wall, inner wall, rim, bottom and inner floor, each in closed form.
      const double big = e.x(), small = e.y(), h = e.z(), floor_z = -h + floor_m;
      const double a = d.x() * d.x() + d.y() * d.y(), b = 2 * (o.x() * d.x() + o.y() * d.y());
      const double c = o.x() * o.x() + o.y() * o.y();
      double t0, t1;
      if (SolveQuadratic(a, b, c - big * big, &t0, &t1))
        for (double t : {t0, t1})
          if (std::abs(o.z() + t * d.z()) <= h) offer(t);
      if (SolveQuadratic(a, b, c - small * small, &t0, &t1))
        for (double t : {t0, t1}) {
          const double z = o.z() + t * d.z();
          if (z >= floor_z && z <= h) offer(t);
        }
      if (d.z() != 0) {
        auto disc = [&](double zc, double r_lo, double r_hi) {
          const double t = (zc - o.z()) / d.z();
          const double x = o.x() + t * d.x(), y = o.y() + t * d.y(), r2 = x * x + y * y;
          if (r2 >= r_lo * r_lo && r2 <= r_hi * r_hi) offer(t);
        };
        disc(h, small, big);      // rim
        disc(-h, 0, big);         // bottom
        disc(floor_z, 0, small);  // inner floor
      }
      break;
    }
    case ShapeKind::kBox: {
      double t0, t1;
      if (SlabBox(o, d, e, &t0, &t1)) {
        offer(t0);
        offer(t1);
      }
      break;
    }
    case ShapeKind::kTorus: {
      const double big = e.x(), small = e.y();
      double t0, t1;
      if (!SlabBox(o, d, Eigen::Vector3d(big + small, big + small, small), &t0, &t1)) break;
      t0 = std::max(t0, tmin);
      t1 = std::min(t1, tmax);
      const double dn = d.norm();
      const double eps = 1e-9 * big;
      // Sphere tracing the exact distance function: each step is safe because the distance is
      // 1-Lipschitz, so the first root along the ray is never skipped.
      double t = t0;
      for (int i = 0; i < 500 && t <= t1; ++i) {
        const double f = TorusDistance(o + t * d, big, small);
        if (f < eps) {
          if (i == 0 && f < -eps) break;  // the ray starts inside: not a surface crossing here
          offer(t);
          break;
        }
        t += f / dn;
      }
      break;
    }
    case ShapeKind::kMesh:
      break;
  }
  if (best == kInf) return false;
  *t_hit = best;
  return true;
}

// The outward normal of the cup's surface nearest to p.
Eigen::Vector3d CupNormal(const Eigen::Vector3d& e, double floor_m, const Eigen::Vector3d& p) {
  const double big = e.x(), small = e.y(), h = e.z(), floor_z = -h + floor_m;
  const double rxy = std::hypot(p.x(), p.y());
  const Eigen::Vector3d radial =
      rxy > 0 ? Eigen::Vector3d(p.x() / rxy, p.y() / rxy, 0) : Eigen::Vector3d::UnitX();
  // Distance to each face, infinite where p is beyond the face's extent.
  const double d_outer = std::abs(rxy - big);
  const double d_inner = p.z() >= floor_z ? std::abs(rxy - small) : kInf;
  const double d_rim = rxy >= small ? std::abs(p.z() - h) : kInf;
  const double d_bottom = std::abs(p.z() + h);
  const double d_floor = rxy <= small ? std::abs(p.z() - floor_z) : kInf;
  const double best = std::min({d_outer, d_inner, d_rim, d_bottom, d_floor});
  if (best == d_outer) return radial;
  if (best == d_inner) return -radial;
  if (best == d_bottom) return -Eigen::Vector3d::UnitZ();
  return Eigen::Vector3d::UnitZ();  // rim or inner floor
}

Eigen::Vector3d NormalLocal(const Shape& s, const Eigen::Vector3d& p) {
  const ShapeKind kind = s.kind;
  const Eigen::Vector3d& e = s.size;
  switch (kind) {
    case ShapeKind::kCup:
      return CupNormal(e, s.floor_m, p);
    case ShapeKind::kSphere:
    case ShapeKind::kEllipsoid:
      return p.cwiseQuotient(e.cwiseProduct(e)).normalized();
    case ShapeKind::kCylinder: {
      const double rxy = std::hypot(p.x(), p.y());
      if (std::abs(std::abs(p.z()) - e.z()) < std::abs(rxy - e.x()))
        return Eigen::Vector3d(0, 0, p.z() > 0 ? 1 : -1);
      return Eigen::Vector3d(p.x(), p.y(), 0) / std::max(rxy, 1e-300);
    }
    case ShapeKind::kBox: {
      int k = 0;
      double best = -1;
      for (int i = 0; i < 3; ++i) {
        const double r = std::abs(p[i]) / e[i];
        if (r > best) best = r, k = i;
      }
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      n[k] = p[k] > 0 ? 1 : -1;
      return n;
    }
    case ShapeKind::kTorus: {
      const double rxy = std::max(std::hypot(p.x(), p.y()), 1e-300);
      const Eigen::Vector3d q(p.x() / rxy * e.x(), p.y() / rxy * e.x(), 0);
      return (p - q).normalized();
    }
    case ShapeKind::kMesh:
      break;
  }
  return Eigen::Vector3d::UnitZ();
}

Eigen::Vector3d LocalBound(const Shape& s) {
  if (s.kind == ShapeKind::kTorus)
    return Eigen::Vector3d(s.size.x() + s.size.y(), s.size.x() + s.size.y(), s.size.y());
  if (s.kind == ShapeKind::kCup) return Eigen::Vector3d(s.size.x(), s.size.x(), s.size.z());
  return s.size;
}

void BoundsFunc(const RTCBoundsFunctionArguments* args) {
  const Geom& g = *static_cast<const Geom*>(args->geometryUserPtr);
  const Eigen::Vector3d e = LocalBound(*g.shape);
  const Rigid3d acq_from_shape = g.shape_from_acq.Inverse();
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(kInf), hi = -lo;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d corner((c & 1) ? e.x() : -e.x(), (c & 2) ? e.y() : -e.y(),
                                 (c & 4) ? e.z() : -e.z());
    const Eigen::Vector3d p = acq_from_shape * corner;
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  // Pad by a relative epsilon: Embree's float boxes must contain the double surface.
  const double pad = 1e-6 * (hi - lo).norm() + 1e-7;
  RTCBounds* b = args->bounds_o;
  b->lower_x = float(lo.x() - pad);
  b->lower_y = float(lo.y() - pad);
  b->lower_z = float(lo.z() - pad);
  b->upper_x = float(hi.x() + pad);
  b->upper_y = float(hi.y() + pad);
  b->upper_z = float(hi.z() + pad);
}

bool IntersectGeom(const Geom& g, const Eigen::Vector3d& o_acq, const Eigen::Vector3d& d_acq,
                   double tmin, double tmax, double* t) {
  const Eigen::Vector3d o = g.shape_from_acq * o_acq;
  const Eigen::Vector3d d = g.shape_from_acq.rotation * d_acq;
  return IntersectLocal(g.shape->kind, g.shape->size, g.shape->floor_m, o, d, tmin, tmax, t);
}

void IntersectFunc(const RTCIntersectFunctionNArguments* args) {
  const Geom& g = *static_cast<const Geom*>(args->geometryUserPtr);
  RTCRayN* ray = RTCRayHitN_RayN(args->rayhit, args->N);
  RTCHitN* hit = RTCRayHitN_HitN(args->rayhit, args->N);
  const unsigned N = args->N;
  for (unsigned i = 0; i < N; ++i) {
    if (args->valid[i] != -1) continue;
    const Eigen::Vector3d o(RTCRayN_org_x(ray, N, i), RTCRayN_org_y(ray, N, i),
                            RTCRayN_org_z(ray, N, i));
    const Eigen::Vector3d d(RTCRayN_dir_x(ray, N, i), RTCRayN_dir_y(ray, N, i),
                            RTCRayN_dir_z(ray, N, i));
    double t;
    if (!IntersectGeom(g, o, d, RTCRayN_tnear(ray, N, i), RTCRayN_tfar(ray, N, i), &t)) continue;
    const Eigen::Vector3d n =
        g.acq_from_shape_rot * NormalLocal(*g.shape, g.shape_from_acq * (o + t * d));
    RTCRayN_tfar(ray, N, i) = float(t);
    RTCHitN_Ng_x(hit, N, i) = float(n.x());
    RTCHitN_Ng_y(hit, N, i) = float(n.y());
    RTCHitN_Ng_z(hit, N, i) = float(n.z());
    RTCHitN_u(hit, N, i) = 0;
    RTCHitN_v(hit, N, i) = 0;
    RTCHitN_primID(hit, N, i) = args->primID;
    RTCHitN_geomID(hit, N, i) = args->geomID;
    RTCHitN_instID(hit, N, i, 0) = args->context->instID[0];
  }
}

void OccludedFunc(const RTCOccludedFunctionNArguments* args) {
  const Geom& g = *static_cast<const Geom*>(args->geometryUserPtr);
  RTCRayN* ray = args->ray;
  const unsigned N = args->N;
  for (unsigned i = 0; i < N; ++i) {
    if (args->valid[i] != -1) continue;
    const Eigen::Vector3d o(RTCRayN_org_x(ray, N, i), RTCRayN_org_y(ray, N, i),
                            RTCRayN_org_z(ray, N, i));
    const Eigen::Vector3d d(RTCRayN_dir_x(ray, N, i), RTCRayN_dir_y(ray, N, i),
                            RTCRayN_dir_z(ray, N, i));
    double t;
    if (IntersectGeom(g, o, d, RTCRayN_tnear(ray, N, i), RTCRayN_tfar(ray, N, i), &t))
      RTCRayN_tfar(ray, N, i) = -std::numeric_limits<float>::infinity();
  }
}

// Tessellates an analytic shape in its own frame (for warps): a (u, v) grid over its surface.
void Tessellate(const Shape& s, int res, std::vector<Eigen::Vector3d>* pts,
                std::vector<uint32_t>* idx) {
  auto grid = [&](int nu, int nv, const std::function<Eigen::Vector3d(double, double)>& f) {
    const uint32_t base = uint32_t(pts->size());
    for (int j = 0; j <= nv; ++j)
      for (int i = 0; i <= nu; ++i) pts->push_back(f(double(i) / nu, double(j) / nv));
    for (int j = 0; j < nv; ++j)
      for (int i = 0; i < nu; ++i) {
        const uint32_t a = base + j * (nu + 1) + i, b = a + 1, c = a + nu + 1, d = c + 1;
        idx->insert(idx->end(), {a, b, d, a, d, c});
      }
  };
  const Eigen::Vector3d e = s.size;
  switch (s.kind) {
    case ShapeKind::kSphere:
    case ShapeKind::kEllipsoid:
      grid(res, res / 2, [&](double u, double v) {
        const double ph = 2 * kPi * u, th = kPi * v;
        return Eigen::Vector3d(e.x() * std::sin(th) * std::cos(ph),
                               e.y() * std::sin(th) * std::sin(ph), -e.z() * std::cos(th));
      });
      break;
    case ShapeKind::kCylinder:
      grid(res, std::max(2, res / 4), [&](double u, double v) {
        const double ph = 2 * kPi * u;
        return Eigen::Vector3d(e.x() * std::cos(ph), e.x() * std::sin(ph), e.z() * (2 * v - 1));
      });
      for (double zs : {-1.0, 1.0})
        grid(res, std::max(2, res / 8), [&, zs](double u, double v) {
          const double ph = 2 * kPi * u * zs;
          return Eigen::Vector3d(e.x() * v * std::cos(ph), e.x() * v * std::sin(ph), zs * e.z());
        });
      break;
    case ShapeKind::kCup: {
      const double big = e.x(), small = e.y(), h = e.z(), floor_z = -h + s.floor_m;
      auto wall = [&](double r, double z0) {
        grid(res, std::max(2, res / 4), [&, r, z0](double u, double v) {
          const double ph = 2 * kPi * u;
          return Eigen::Vector3d(r * std::cos(ph), r * std::sin(ph), z0 + (h - z0) * v);
        });
      };
      auto ring = [&](double z, double r_lo, double r_hi) {
        grid(res, std::max(2, res / 8), [&, z, r_lo, r_hi](double u, double v) {
          const double ph = 2 * kPi * u, r = r_lo + (r_hi - r_lo) * v;
          return Eigen::Vector3d(r * std::cos(ph), r * std::sin(ph), z);
        });
      };
      wall(big, -h);
      wall(small, floor_z);
      ring(h, small, big);
      ring(-h, 0, big);
      ring(floor_z, 0, small);
      break;
    }
    case ShapeKind::kBox:
      for (int axis = 0; axis < 3; ++axis)
        for (double sgn : {-1.0, 1.0})
          grid(res / 4, res / 4, [&, axis, sgn](double u, double v) {
            Eigen::Vector3d p;
            const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
            p[axis] = sgn * e[axis];
            p[a1] = e[a1] * (2 * u - 1) * sgn;
            p[a2] = e[a2] * (2 * v - 1);
            return p;
          });
      break;
    case ShapeKind::kTorus:
      grid(res, res / 2, [&](double u, double v) {
        const double ph = 2 * kPi * u, th = 2 * kPi * v;
        const double r = e.x() + e.y() * std::cos(th);
        return Eigen::Vector3d(r * std::cos(ph), r * std::sin(ph), e.y() * std::sin(th));
      });
      break;
    case ShapeKind::kMesh:
      break;
  }
}

Eigen::Vector3d V3(const std::vector<float>& a, size_t i) {
  return Eigen::Vector3d(a[3 * i], a[3 * i + 1], a[3 * i + 2]);
}

}  // namespace

struct Tracer::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  std::vector<std::unique_ptr<Geom>> geoms;  // by Embree geometry id
  const SurfaceMap* warp = nullptr;
  // Some material lets light through: shadow rays then follow the scene's surfaces one by one
  // (Transmittance) instead of a single occlusion query.
  bool transmissive = false;
  bool dielectric = false;
  // Unit ray directions in the camera frame per sample, per camera model: a rig's camera is
  // traced at every table step, and undistorting each sample (Newton) is a large part of a trace.
  struct Rays {
    CameraIntrinsics camera;
    int spp;
    std::vector<float> x, y, z;
  };
  std::mutex rays_mu;
  std::list<std::shared_ptr<const Rays>> rays;  // most recent first, at most kMaxRays

  static constexpr size_t kMaxRays = 16;
  std::shared_ptr<const Rays> RaysFor(const CameraIntrinsics& c, int spp) {
    {
      std::lock_guard lock(rays_mu);
      for (const auto& r : rays)
        if (r->spp == spp && r->camera.width == c.width && r->camera.height == c.height &&
            r->camera.params == c.params)
          return r;
    }
    auto r = std::make_shared<Rays>();
    r->camera = c;
    r->spp = spp;
    const size_t n = size_t(c.width) * c.height * spp;
    r->x.resize(n);
    r->y.resize(n);
    r->z.resize(n);
    ParallelFor(c.height, [&](int64_t y) {
      for (int x = 0; x < c.width; ++x)
        for (int s = 0; s < spp; ++s) {
          const size_t i = (size_t(y) * c.width + x) * spp + s;
          const Eigen::Vector3d d =
              c.Unproject(Eigen::Vector2d(x, double(y)) + SampleOffset(s)).normalized();
          r->x[i] = float(d.x()), r->y[i] = float(d.y()), r->z[i] = float(d.z());
        }
    });
    std::lock_guard lock(rays_mu);
    rays.push_front(r);
    if (rays.size() > kMaxRays) rays.pop_back();
    return r;
  }

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }

  void CheckDevice(const char* what) const {
    const RTCError err = rtcGetDeviceError(device);
    if (err != RTC_ERROR_NONE)
      throw RuntimeError(fmt::format("Embree: {} failed ({})", what, int(err)));
  }

  void AddTriangles(Geom* g, const Rigid3d& acq_from_shape, std::vector<Eigen::Vector3d> pts,
                    std::vector<uint32_t> idx) {
    g->triangles = true;
    const size_t nv = pts.size();
    g->p0.resize(3 * nv);
    g->n0.assign(3 * nv, 0.f);
    for (size_t i = 0; i < nv; ++i) {
      const Eigen::Vector3d p = acq_from_shape * pts[i];
      for (int k = 0; k < 3; ++k) g->p0[3 * i + k] = float(p[k]);
    }
    // Smooth normals: analytic where the shape has them, else area-weighted face normals.
    std::vector<Eigen::Vector3d> acc(nv, Eigen::Vector3d::Zero());
    if (g->shape->kind != ShapeKind::kMesh) {
      for (size_t i = 0; i < nv; ++i)
        acc[i] = g->acq_from_shape_rot * NormalLocal(*g->shape, pts[i]);
    } else {
      for (size_t f = 0; f + 2 < idx.size(); f += 3) {
        const Eigen::Vector3d a = V3(g->p0, idx[f]), b = V3(g->p0, idx[f + 1]),
                              c = V3(g->p0, idx[f + 2]);
        const Eigen::Vector3d n = (b - a).cross(c - a);
        for (int k = 0; k < 3; ++k) acc[idx[f + k]] += n;
      }
    }
    for (size_t i = 0; i < nv; ++i) {
      const double len = acc[i].norm();
      const Eigen::Vector3d n = len > 0 ? Eigen::Vector3d(acc[i] / len) : Eigen::Vector3d::UnitZ();
      for (int k = 0; k < 3; ++k) g->n0[3 * i + k] = float(n[k]);
    }
    g->indices = std::move(idx);
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    float* vb = static_cast<float*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv));
    for (size_t i = 0; i < nv; ++i) {
      const Eigen::Vector3d p = warp ? warp->point(V3(g->p0, i)) : V3(g->p0, i);
      if (!p.allFinite()) throw RuntimeError("the warp maps a scene vertex to a non-finite point");
      for (int k = 0; k < 3; ++k) vb[3 * i + k] = float(p[k]);
    }
    if (warp) {
      // Deformed normals: area-weighted faces of the deformed vertices, each face turned to the
      // side its undeformed vertex normals face (a warp preserves orientation: det J > 0).
      std::vector<Eigen::Vector3d> def(nv, Eigen::Vector3d::Zero());
      for (size_t f = 0; f + 2 < g->indices.size(); f += 3) {
        const uint32_t* t = &g->indices[f];
        auto at = [&](uint32_t k) {
          return Eigen::Vector3d(vb[3 * k], vb[3 * k + 1], vb[3 * k + 2]);
        };
        const Eigen::Vector3d rest =
            (V3(g->p0, t[1]) - V3(g->p0, t[0])).cross(V3(g->p0, t[2]) - V3(g->p0, t[0]));
        const Eigen::Vector3d rest_n = V3(g->n0, t[0]) + V3(g->n0, t[1]) + V3(g->n0, t[2]);
        Eigen::Vector3d n = (at(t[1]) - at(t[0])).cross(at(t[2]) - at(t[0]));
        if (rest.dot(rest_n) < 0) n = -n;
        for (int k = 0; k < 3; ++k) def[t[k]] += n;
      }
      g->nd.resize(3 * nv);
      for (size_t i = 0; i < nv; ++i) {
        const double len = def[i].norm();
        const Eigen::Vector3d n = len > 0 ? Eigen::Vector3d(def[i] / len) : V3(g->n0, i);
        for (int k = 0; k < 3; ++k) g->nd[3 * i + k] = float(n[k]);
      }
    }
    uint32_t* ib = static_cast<uint32_t*>(
        rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                3 * sizeof(uint32_t), g->indices.size() / 3));
    std::copy(g->indices.begin(), g->indices.end(), ib);
    rtcCommitGeometry(geom);
    const unsigned id = rtcAttachGeometry(scene, geom);
    rtcReleaseGeometry(geom);
    CHECK(id == geoms.size());
  }
};

Eigen::Vector2d SampleOffset(int s) {
  // R2: alpha = (1/g, 1/g^2) with g the plastic number, the root of x^3 = x + 1.
  constexpr double g = 1.32471795724474602596;
  const double a1 = 1.0 / g, a2 = 1.0 / (g * g);
  auto wrap = [](double x) { return x - std::floor(x + 0.5); };
  return Eigen::Vector2d(wrap(s * a1), wrap(s * a2));
}

void ViewGeometry::Resize(int w, int h, int samples) {
  width = w;
  height = h;
  spp = samples;
  const size_t n = size_t(w) * h * samples;
  // The arrays are allocated and zero-filled side by side, one a task: 24 MB a view at
  // sim-paper's 340x258 with 4 samples, whose page faults one thread took about 50 ms to serve,
  // the serial part of a view's trace.
  std::vector<float>* arrays[] = {&px, &py, &pz, &gx, &gy, &gz, &nx, &ny,
                                  &nz, &tx, &ty, &tz, &ar, &ag, &ab, &alpha};
  constexpr int64_t kArrays = int64_t(std::size(arrays));
  ParallelFor(kArrays + 1, [&](int64_t k) {
    if (k == kArrays)
      material.assign(n, -1);
    else
      arrays[k]->assign(arrays[k] == &alpha ? size_t(w) * h : n, 0.f);
  });
  chain.clear();
  escapes.clear();
  chain_row.clear();
  escape_row.clear();
}

Tracer::Tracer(const Scene& scene, TracerOptions options, const SurfaceMap* warp)
    : scene_(scene), options_(options), impl_(std::make_unique<Impl>()) {
  if (options_.samples_per_pixel < 1 || options_.samples_per_pixel > 1024)
    throw RuntimeError("samples_per_pixel must be in 1..1024");
  if (warp && (!warp->point || !warp->rotation))
    throw RuntimeError("a SurfaceMap needs both its point and rotation functions");
  impl_->warp = warp;
  if (options_.max_specular_depth < 1 || options_.max_specular_depth > 64)
    throw RuntimeError("max_specular_depth must be in 1..64");
  if (!(options_.min_throughput > 0 && options_.min_throughput < 1))
    throw RuntimeError("min_throughput must be in (0, 1)");
  if (!(options_.lamp_radius_m >= 0)) throw RuntimeError("lamp_radius_m must be non-negative");
  for (const Material& m : scene.materials) {
    impl_->dielectric |= m.dielectric();
    impl_->transmissive |= m.dielectric() || m.translucent();
  }
  impl_->device = rtcNewDevice(nullptr);
  if (!impl_->device) throw RuntimeError("Embree: cannot create a device");
  impl_->scene = rtcNewScene(impl_->device);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);
  for (const Part& part : scene.parts)
    for (const Shape& shape : part.shapes) {
      auto g = std::make_unique<Geom>();
      g->part = &part;
      g->shape = &shape;
      g->material_index = part.material;
      g->material = &scene.materials.at(part.material);
      const Rigid3d acq_from_shape = part.acq_from_part * shape.part_from_shape;
      g->part_from_acq = part.acq_from_part.Inverse();
      g->shape_from_acq = acq_from_shape.Inverse();
      g->acq_from_shape_rot = acq_from_shape.RotationMatrix();
      if (shape.kind == ShapeKind::kMesh) {
        std::vector<Eigen::Vector3d> pts(shape.mesh->NumVertices());
        for (size_t i = 0; i < pts.size(); ++i) pts[i] = V3(shape.mesh->positions, i);
        impl_->AddTriangles(g.get(), acq_from_shape, std::move(pts), shape.mesh->indices);
      } else if (warp) {
        std::vector<Eigen::Vector3d> pts;
        std::vector<uint32_t> idx;
        Tessellate(shape, std::max(8, options_.tessellation), &pts, &idx);
        impl_->AddTriangles(g.get(), acq_from_shape, std::move(pts), std::move(idx));
      } else {
        RTCGeometry geom = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_USER);
        rtcSetGeometryUserPrimitiveCount(geom, 1);
        rtcSetGeometryUserData(geom, g.get());
        rtcSetGeometryBoundsFunction(geom, BoundsFunc, nullptr);
        rtcSetGeometryIntersectFunction(geom, IntersectFunc);
        rtcSetGeometryOccludedFunction(geom, OccludedFunc);
        rtcCommitGeometry(geom);
        const unsigned id = rtcAttachGeometry(impl_->scene, geom);
        rtcReleaseGeometry(geom);
        CHECK(id == impl_->geoms.size());
      }
      impl_->geoms.push_back(std::move(g));
    }
  rtcCommitScene(impl_->scene);
  impl_->CheckDevice("building the scene");
}

Tracer::~Tracer() = default;

namespace {

// A ray's first hit, resolved into what shading and specular chains need.
struct Hit {
  const Geom* g = nullptr;
  Eigen::Vector3d p, geo, n, t;  // point (deformed space), normals facing wo, shading tangent
  Eigen::Vector3d n_out;         // the surface's outward normal (deformed under a warp)
  Eigen::Vector3f albedo;
};

RTCRayHit MakeRay(const Eigen::Vector3d& o, const Eigen::Vector3d& d, float tfar) {
  RTCRayHit rh;
  rh.ray.org_x = float(o.x());
  rh.ray.org_y = float(o.y());
  rh.ray.org_z = float(o.z());
  rh.ray.dir_x = float(d.x());
  rh.ray.dir_y = float(d.y());
  rh.ray.dir_z = float(d.z());
  rh.ray.tnear = 0.f;
  rh.ray.tfar = tfar;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.flags = 0;
  rh.ray.time = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  return rh;
}

// The outward normal at a hit: interpolated for triangles (deformed under a warp), the analytic
// one (Embree's Ng from IntersectFunc) for user geometry.
Eigen::Vector3d OutwardNormal(const Geom& g, const RTCRayHit& rh) {
  if (!g.triangles) return Eigen::Vector3d(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z).normalized();
  const uint32_t* t = &g.indices[3 * size_t(rh.hit.primID)];
  const double bu = rh.hit.u, bv = rh.hit.v, bw = 1 - bu - bv;
  const std::vector<float>& n = g.nd.empty() ? g.n0 : g.nd;
  return (bw * V3(n, t[0]) + bu * V3(n, t[1]) + bv * V3(n, t[2])).normalized();
}

// Resolves a hit of ray rh (origin o, unit direction dir). The viewer is at *eye (a camera
// centre) or, without one, back along the ray.
Hit ResolveHit(const Tracer::Impl& impl, const RTCRayHit& rh, const Eigen::Vector3d* eye);

struct TraceContext {
  const Tracer::Impl& impl;
  const Scene& scene;
  const TracerOptions& options;
};

double IorOf(const Scene& scene, int material) {
  return material < 0 ? 1.0 : scene.materials[material].ior;
}

// The media a ray is inside, innermost last (nested dielectrics: a liquid in a glass).
struct Media {
  static constexpr int kMax = 4;
  int8_t m[kMax];
  int count = 0;
  int Top() const { return count ? m[count - 1] : -1; }
  // Inside material `mat` after this crossing (entering) or outside it (leaving).
  Media After(int mat, bool entering) const {
    Media r = *this;
    if (entering) {
      if (r.count < kMax) r.m[r.count++] = int8_t(mat);
      return r;
    }
    for (int i = r.count - 1; i >= 0; --i)
      if (r.m[i] == mat) {
        for (int k = i; k + 1 < r.count; ++k) r.m[k] = r.m[k + 1];
        --r.count;
        break;
      }
    return r;
  }
};

Eigen::Vector3f Absorb(const Scene& scene, int medium, double length) {
  if (medium < 0) return Eigen::Vector3f::Ones();
  const Eigen::Vector3f& s = scene.materials[medium].absorption_per_m;
  return Eigen::Vector3f(std::exp(-s.x() * length), std::exp(-s.y() * length),
                         std::exp(-s.z() * length));
}

void StoreVec(float* out, const Eigen::Vector3d& v) {
  out[0] = float(v.x()), out[1] = float(v.y()), out[2] = float(v.z());
}

// Follows the specular chain that starts where a ray of unit direction `dir` met the dielectric
// `first` (sim/tracer.h's header comment), appending the surfaces and escapes it reaches.
void TraceChain(const TraceContext& c, uint32_t pixel, const Hit& first, const Eigen::Vector3d& dir,
                std::vector<ChainVertex>* vertices, std::vector<ChainEscape>* escapes) {
  struct Pending {
    Eigen::Vector3d o, d;
    Eigen::Vector3f w;
    int depth;
    Media media;
  };
  // Every branch of a chain ends within max_specular_depth interfaces; beyond that, at most
  // kMaxRays rays of one sample are followed and the rest dropped (the depth and throughput
  // limits end the chains of every scene here far sooner).
  constexpr int kMaxRays = 256;
  std::vector<Pending> stack;
  const double eps = c.options.shadow_offset_m;
  auto split = [&](const Hit& h, const Eigen::Vector3d& d, const Eigen::Vector3f& w, int depth,
                   const Media& media) {
    if (depth >= c.options.max_specular_depth) return;
    const int mat = h.g->material_index;
    const bool entering = d.dot(h.n_out) < 0;
    const Eigen::Vector3d nf = entering ? h.n_out : Eigen::Vector3d(-h.n_out);  // incoming side
    const Media inside = media.After(mat, entering);
    const double n1 = IorOf(c.scene, media.Top()), n2 = IorOf(c.scene, inside.Top());
    const double cos_i = std::clamp(-d.dot(nf), 0.0, 1.0);
    double cos_t;
    const double f = FresnelDielectric(cos_i, n1, n2, &cos_t);
    const Eigen::Vector3f wr = w * float(f), wt = w * float(1 - f);
    if (wr.maxCoeff() >= c.options.min_throughput)
      stack.push_back({h.p + eps * nf, (d + 2 * cos_i * nf).normalized(), wr, depth + 1, media});
    if (f < 1 && wt.maxCoeff() >= c.options.min_throughput) {
      const double eta = n1 / n2;
      const Eigen::Vector3d t = (eta * d + (eta * cos_i - cos_t) * nf).normalized();
      stack.push_back({h.p - eps * nf, t, wt, depth + 1, inside});
    }
  };
  split(first, dir, Eigen::Vector3f::Ones(), 0, Media());
  RTCIntersectContext ctx;
  for (int rays = 0; !stack.empty() && rays < kMaxRays; ++rays) {
    const Pending r = stack.back();
    stack.pop_back();
    RTCRayHit rh = MakeRay(r.o, r.d, std::numeric_limits<float>::infinity());
    rtcInitIntersectContext(&ctx);
    rtcIntersect1(c.impl.scene, &ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) {
      ChainEscape e;
      e.pixel = pixel;
      for (int k = 0; k < 3; ++k) e.weight[k] = r.w[k];
      StoreVec(e.origin, r.o);
      StoreVec(e.dir, r.d);
      escapes->push_back(e);
      continue;
    }
    const Eigen::Vector3f w = r.w.cwiseProduct(Absorb(c.scene, r.media.Top(), double(rh.ray.tfar)));
    const Hit h = ResolveHit(c.impl, rh, nullptr);
    if (h.g->material->dielectric()) {
      split(h, r.d, w, r.depth, r.media);
      continue;
    }
    if (w.maxCoeff() < c.options.min_throughput) continue;
    ChainVertex v;
    v.pixel = pixel;
    v.material = h.g->material_index;
    for (int k = 0; k < 3; ++k) v.weight[k] = w[k], v.albedo[k] = h.albedo[k];
    StoreVec(v.p, h.p);
    StoreVec(v.g, h.geo);
    StoreVec(v.n, h.n);
    StoreVec(v.t, h.t);
    StoreVec(v.wo, -r.d);
    vertices->push_back(v);
  }
}

}  // namespace

void Tracer::TraceView(const CameraIntrinsics& camera, const Rigid3d& cam_from_acq,
                       ViewGeometry* view) const {
  const int w = camera.width, h = camera.height, spp = options_.samples_per_pixel;
  view->Resize(w, h, spp);
  view->camera = camera;
  view->cam_from_acq = cam_from_acq;
  const Rigid3d acq_from_cam = cam_from_acq.Inverse();
  const Eigen::Vector3d center = acq_from_cam.translation;
  view->camera_center_in_acq = center;
  const Eigen::Matrix3d rot = acq_from_cam.RotationMatrix();
  const Impl& impl = *impl_;
  const TraceContext context{impl, scene_, options_};
  const auto rays = impl_->RaysFor(camera, spp);
  std::vector<std::vector<ChainVertex>> row_chain(impl.dielectric ? h : 0);
  std::vector<std::vector<ChainEscape>> row_escapes(impl.dielectric ? h : 0);
  ParallelFor(h, [&](int64_t y) {
    RTCIntersectContext ctx;
    for (int x = 0; x < w; ++x) {
      int hits = 0;
      for (int s = 0; s < spp; ++s) {
        const size_t i = (size_t(y) * w + x) * spp + s;
        const Eigen::Vector3d d =
            (rot * Eigen::Vector3d(rays->x[i], rays->y[i], rays->z[i])).normalized();
        RTCRayHit rh = MakeRay(center, d, std::numeric_limits<float>::infinity());
        rtcInitIntersectContext(&ctx);
        rtcIntersect1(impl.scene, &ctx, &rh);
        if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
        const Hit hit = ResolveHit(impl, rh, &center);
        const Eigen::Vector3d &p = hit.p, &geo = hit.geo, &n = hit.n, &t = hit.t;
        view->material[i] = hit.g->material_index;
        view->px[i] = float(p.x()), view->py[i] = float(p.y()), view->pz[i] = float(p.z());
        view->gx[i] = float(geo.x()), view->gy[i] = float(geo.y()), view->gz[i] = float(geo.z());
        view->nx[i] = float(n.x()), view->ny[i] = float(n.y()), view->nz[i] = float(n.z());
        view->tx[i] = float(t.x()), view->ty[i] = float(t.y()), view->tz[i] = float(t.z());
        view->ar[i] = hit.albedo.x(), view->ag[i] = hit.albedo.y(), view->ab[i] = hit.albedo.z();
        ++hits;
        if (hit.g->material->dielectric()) {
          const Eigen::Vector3d dir(rh.ray.dir_x, rh.ray.dir_y, rh.ray.dir_z);
          TraceChain(context, uint32_t(size_t(y) * w + x), hit, dir.normalized(), &row_chain[y],
                     &row_escapes[y]);
        }
      }
      view->alpha[size_t(y) * w + x] = float(hits) / spp;
    }
  });
  if (!impl.dielectric) return;
  view->chain_row.assign(size_t(h) + 1, 0);
  view->escape_row.assign(size_t(h) + 1, 0);
  for (int y = 0; y < h; ++y) {
    view->chain_row[y + 1] = view->chain_row[y] + uint32_t(row_chain[y].size());
    view->escape_row[y + 1] = view->escape_row[y] + uint32_t(row_escapes[y].size());
  }
  view->chain.reserve(view->chain_row[h]);
  view->escapes.reserve(view->escape_row[h]);
  for (int y = 0; y < h; ++y) {
    view->chain.insert(view->chain.end(), row_chain[y].begin(), row_chain[y].end());
    view->escapes.insert(view->escapes.end(), row_escapes[y].begin(), row_escapes[y].end());
  }
}

namespace {

Hit ResolveHit(const Tracer::Impl& impl, const RTCRayHit& rh, const Eigen::Vector3d* eye) {
  Hit hit;
  const Geom& g = *impl.geoms[rh.hit.geomID];
  hit.g = &g;
  const Eigen::Vector3d o(rh.ray.org_x, rh.ray.org_y, rh.ray.org_z);
  const Eigen::Vector3d dir(rh.ray.dir_x, rh.ray.dir_y, rh.ray.dir_z);
  const Eigen::Vector3d p = o + double(rh.ray.tfar) * dir;
  Eigen::Vector3d geo(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
  geo.normalize();
  Eigen::Vector3d p0 = p, n0;
  if (g.triangles) {
    const uint32_t* t = &g.indices[3 * size_t(rh.hit.primID)];
    const double bu = rh.hit.u, bv = rh.hit.v, bw = 1 - bu - bv;
    n0 = (bw * V3(g.n0, t[0]) + bu * V3(g.n0, t[1]) + bv * V3(g.n0, t[2])).normalized();
    if (impl.warp) p0 = bw * V3(g.p0, t[0]) + bu * V3(g.p0, t[1]) + bv * V3(g.p0, t[2]);
    hit.n_out = g.nd.empty() ? n0 : OutwardNormal(g, rh);
  } else {
    n0 = geo;  // the user geometry's Ng is the analytic normal
    // Refine the hit in double: Embree's tfar is a float.
    double th;
    if (IntersectGeom(g, o, dir, 0.0, kInf, &th)) {
      p0 = o + th * dir;
      n0 = g.acq_from_shape_rot * NormalLocal(*g.shape, g.shape_from_acq * p0);
    }
    hit.n_out = n0;
  }
  // Tangent from the material's rule, in the part frame, projected onto the tangent plane.
  const Eigen::Vector3d p_part = g.part_from_acq * p0;
  const Material& m = *g.material;
  const Eigen::Vector3d axis_part = m.tangent_kind == TangentKind::kCircumferential
                                        ? Eigen::Vector3d(-p_part.y(), p_part.x(), 0)
                                        : m.tangent_axis;
  const Eigen::Vector3d axis = g.part->acq_from_part.rotation * axis_part;
  Eigen::Vector3d t0 = axis - axis.dot(n0) * n0;
  if (t0.norm() < 1e-9) {
    Eigen::Vector3d b;
    TangentFrame(n0, &t0, &b);
  }
  t0.normalize();
  Eigen::Vector3d n = n0, t = t0;
  if (impl.warp) {
    // Shading in the rotated frame: f(p0; L l, L v) needs n = L^T n0, t = L^T t0.
    const Eigen::Matrix3d L = impl.warp->rotation(p0, n0, t0);
    n = L.transpose() * n0;
    t = L.transpose() * t0;
  }
  const Eigen::Vector3d wo = eye ? Eigen::Vector3d((*eye - p).normalized()) : Eigen::Vector3d(-dir);
  if (geo.dot(wo) < 0) geo = -geo;
  if (n.dot(geo) < 0) n = -n;  // meshes with the other winding
  hit.p = p;
  hit.geo = geo;
  hit.n = n;
  hit.t = t;
  hit.albedo = m.diffuse.Eval(p_part);
  return hit;
}

// The fraction of a light's radiance that reaches `org` along unit `wi` within tmax, through
// dielectrics (1 - F per crossing, unbent, and their absorption) and through the translucent
// material `from_material` itself; 0 when anything else is in the way.
Eigen::Vector3f Transmittance(const TraceContext& c, Eigen::Vector3d org, const Eigen::Vector3d& wi,
                              double tmax, int from_material) {
  Eigen::Vector3f tr = Eigen::Vector3f::Ones();
  Media media;
  RTCIntersectContext ctx;
  const double eps = c.options.shadow_offset_m;
  for (int crossing = 0; crossing < 64; ++crossing) {
    RTCRayHit rh = MakeRay(org, wi, float(tmax));
    rtcInitIntersectContext(&ctx);
    rtcIntersect1(c.impl.scene, &ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return tr;
    const Geom& g = *c.impl.geoms[rh.hit.geomID];
    const double th = rh.ray.tfar;
    const Material& m = *g.material;
    if (m.dielectric()) {
      const Eigen::Vector3d n = OutwardNormal(g, rh);
      const bool entering = wi.dot(n) < 0;
      const Media after = media.After(g.material_index, entering);
      // The unbent ray's angle is taken as the one on the interface's optically thinner side,
      // where a refracted ray would meet it (F is the same for the conjugate angle on the
      // denser side): a straight ray through a parallel slab then gets the slab's (1 - F)^2,
      // and no total internal reflection that the bent ray would not have.
      const double na = IorOf(c.scene, media.Top()), nb = IorOf(c.scene, after.Top());
      const double f =
          FresnelDielectric(std::min(1.0, std::abs(wi.dot(n))), std::min(na, nb), std::max(na, nb));
      tr = tr.cwiseProduct(Absorb(c.scene, media.Top(), th)) * float(1 - f);
      media = after;
    } else if (!(m.translucent() && g.material_index == from_material)) {
      return Eigen::Vector3f::Zero();
    }
    if (tr.maxCoeff() < 1e-7f) return Eigen::Vector3f::Zero();
    org += (th + eps) * wi;
    tmax -= th + eps;
    if (tmax <= 0) return tr;
  }
  return Eigen::Vector3f::Zero();
}

// A sample's shadow ray towards one light, and what its shading needs once the ray is traced.
struct ShadowQuery {
  RTCRay ray;  // tfar < 0 once traced: something is in the way
  Eigen::Vector3d org, wi;
  double ci = 0, scale = 0, tmax = 0;
};

// The first half of the radiance one light adds at a surface point: false when none can arrive
// (a dielectric, whose lobes are deltas that chains carry, or a point facing away); else the
// shadow ray to trace. light(p, &wi, &scale, &tmax) gives the unit direction to the light, the
// irradiance factor per unit intensity at normal incidence (1/d^2, or 1), and how far the
// shadow ray goes.
template <typename Light>
bool ShadowRay(const TraceContext& c, const Material& m, const Eigen::Vector3d& p,
               const Eigen::Vector3d& g, const Eigen::Vector3d& n, Light&& light, ShadowQuery* q) {
  if (m.dielectric()) return false;
  light(p, &q->wi, &q->scale, &q->tmax);
  q->ci = n.dot(q->wi);
  if (q->ci <= 0 && !(q->ci < 0 && m.translucent())) return false;
  const double eps = c.options.shadow_offset_m;
  q->org = p + (g.dot(q->wi) >= 0 ? eps : -eps) * g;
  q->ray = MakeRay(q->org, q->wi, float(q->tmax)).ray;
  return true;
}

// The second half, once the shadow ray is traced: the radiance before the pixel's 1/spp.
Eigen::Vector3f ShadeLit(const TraceContext& c, int mi, const Eigen::Vector3d& n,
                         const Eigen::Vector3d& t, const Eigen::Vector3f& albedo,
                         const Eigen::Vector3d& wo, const Eigen::Vector3f& intensity,
                         const ShadowQuery& q) {
  const Material& m = c.scene.materials[mi];
  Eigen::Vector3f tr = Eigen::Vector3f::Ones();
  if (q.ray.tfar < 0) {
    // Something is in the way; through glass (or the translucent sheet itself) some light passes.
    if (!c.impl.transmissive) return Eigen::Vector3f::Zero();
    tr = Transmittance(c, q.org, q.wi, q.tmax, mi);
    if (tr.maxCoeff() <= 0) return Eigen::Vector3f::Zero();
  }
  const Eigen::Vector3d b = n.cross(t);
  const Eigen::Vector3d wi_l(q.wi.dot(t), q.wi.dot(b), q.ci);
  const Eigen::Vector3d wo_l(wo.dot(t), wo.dot(b), wo.dot(n));
  const Eigen::Vector3f f = EvalBrdf(m, albedo, wi_l, wo_l);
  Eigen::Vector3f r = f.cwiseProduct(intensity) * float(std::abs(q.ci) * q.scale);
  if (c.impl.transmissive) r = r.cwiseProduct(tr);
  return r;
}

// The radiance one light adds at a surface point (a chain vertex), its shadow ray traced alone.
template <typename Light>
Eigen::Vector3f ShadePoint(const TraceContext& c, int mi, const Eigen::Vector3d& p,
                           const Eigen::Vector3d& g, const Eigen::Vector3d& n,
                           const Eigen::Vector3d& t, const Eigen::Vector3f& albedo,
                           const Eigen::Vector3d& wo, const Eigen::Vector3f& intensity,
                           RTCIntersectContext* ctx, Light&& light) {
  ShadowQuery q;
  if (!ShadowRay(c, c.scene.materials[mi], p, g, n, light, &q)) return Eigen::Vector3f::Zero();
  rtcInitIntersectContext(ctx);
  rtcOccluded1(c.impl.scene, ctx, &q.ray);
  return ShadeLit(c, mi, n, t, albedo, wo, intensity, q);
}

Eigen::Vector3d Vec(const float* v) { return Eigen::Vector3d(v[0], v[1], v[2]); }

// One light's contribution to every sample of a view, chain vertices included. A row's primary
// samples send their shadow rays to Embree as one coherent stream (rtcOccluded1M: the rays of
// neighbouring samples towards one light traverse the scene together); each sample's radiance is
// then added to its pixel in sample order, as one ray at a time would.
template <typename Light>
void ShadeSamples(const TraceContext& c, const ViewGeometry& v, const Eigen::Vector3f& intensity,
                  float* rgb, Light&& light) {
  const Eigen::Vector3d cam = v.camera_center_in_acq;
  const float inv_spp = 1.f / v.spp;
  ParallelFor(v.height, [&](int64_t y) {
    RTCIntersectContext ctx;
    struct {
      std::vector<ShadowQuery> queries;
      std::vector<size_t> sample;  // the sample index of each query
      std::vector<Eigen::Vector3f> sums;
    } row;
    row.queries.reserve(size_t(v.width) * v.spp);
    row.sample.reserve(size_t(v.width) * v.spp);
    const size_t first = size_t(y) * v.width * v.spp;
    for (size_t i = first; i < first + size_t(v.width) * v.spp; ++i) {
      const int mi = v.material[i];
      if (mi < 0) continue;
      ShadowQuery q;
      if (!ShadowRay(c, c.scene.materials[mi], Eigen::Vector3d(v.px[i], v.py[i], v.pz[i]),
                     Eigen::Vector3d(v.gx[i], v.gy[i], v.gz[i]),
                     Eigen::Vector3d(v.nx[i], v.ny[i], v.nz[i]), light, &q))
        continue;
      row.queries.push_back(q);
      row.sample.push_back(i);
    }
    if (!row.queries.empty()) {
      rtcInitIntersectContext(&ctx);
      ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
      rtcOccluded1M(c.impl.scene, &ctx, &row.queries[0].ray, unsigned(row.queries.size()),
                    sizeof(ShadowQuery));
    }
    row.sums.assign(size_t(v.width), Eigen::Vector3f::Zero());
    for (size_t k = 0; k < row.queries.size(); ++k) {
      const size_t i = row.sample[k];
      const Eigen::Vector3d p(v.px[i], v.py[i], v.pz[i]);
      row.sums[(i - first) / size_t(v.spp)] += ShadeLit(
          c, v.material[i], Eigen::Vector3d(v.nx[i], v.ny[i], v.nz[i]),
          Eigen::Vector3d(v.tx[i], v.ty[i], v.tz[i]), Eigen::Vector3f(v.ar[i], v.ag[i], v.ab[i]),
          (cam - p).normalized(), intensity, row.queries[k]);
    }
    for (int x = 0; x < v.width; ++x) {
      float* out = rgb + 3 * (size_t(y) * v.width + x);
      for (int k = 0; k < 3; ++k) out[k] += row.sums[size_t(x)][k] * inv_spp;
    }
    if (v.chain_row.empty()) return;
    for (uint32_t k = v.chain_row[y]; k < v.chain_row[y + 1]; ++k) {
      const ChainVertex& cv = v.chain[k];
      const Eigen::Vector3f r =
          ShadePoint(c, cv.material, Vec(cv.p), Vec(cv.g), Vec(cv.n), Vec(cv.t),
                     Eigen::Vector3f(cv.albedo[0], cv.albedo[1], cv.albedo[2]), Vec(cv.wo),
                     intensity, &ctx, light);
      float* out = rgb + 3 * size_t(cv.pixel);
      for (int j = 0; j < 3; ++j) out[j] += r[j] * cv.weight[j] * inv_spp;
    }
  });
}

// Adds, per escape, weight * radiance(origin, dir) / spp.
template <typename Radiance>
void AddEscapes(const ViewGeometry& v, float* rgb, Radiance&& radiance) {
  if (v.escape_row.empty()) return;
  const float inv_spp = 1.f / v.spp;
  ParallelFor(v.height, [&](int64_t y) {
    for (uint32_t k = v.escape_row[y]; k < v.escape_row[y + 1]; ++k) {
      const ChainEscape& e = v.escapes[k];
      const Eigen::Vector3f r = radiance(Vec(e.origin), Vec(e.dir));
      float* out = rgb + 3 * size_t(e.pixel);
      for (int j = 0; j < 3; ++j) out[j] += r[j] * e.weight[j] * inv_spp;
    }
  });
}

}  // namespace

void Tracer::ShadeLamp(const ViewGeometry& v, const Eigen::Vector3d& lamp,
                       const Eigen::Vector3f& intensity, float* rgb) const {
  const TraceContext c{*impl_, scene_, options_};
  ShadeSamples(c, v, intensity, rgb,
               [&](const Eigen::Vector3d& p, Eigen::Vector3d* wi, double* scale, double* tmax) {
                 *wi = lamp - p;
                 const double d2 = wi->squaredNorm(), d = std::sqrt(d2);
                 *wi /= d;
                 *scale = 1 / d2;
                 *tmax = d * (1 - 1e-6);
               });
  const double r = options_.lamp_radius_m;
  if (r <= 0) return;
  // The lamp as a sphere of radius r emitting intensity I: radiance I / (pi r^2) where seen.
  const Eigen::Vector3f seen = intensity / float(kPi * r * r);
  AddEscapes(v, rgb, [&](const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
    const Eigen::Vector3d oc = lamp - o;
    const double along = oc.dot(d);
    if (along <= 0 || oc.squaredNorm() - along * along > r * r) return Eigen::Vector3f(0, 0, 0);
    return seen;
  });
}

void Tracer::ShadeDirectional(const ViewGeometry& v, const Eigen::Vector3d& to_light,
                              const Eigen::Vector3f& irradiance, float* rgb) const {
  const Eigen::Vector3d dir = to_light.normalized();
  const TraceContext c{*impl_, scene_, options_};
  ShadeSamples(c, v, irradiance, rgb,
               [&](const Eigen::Vector3d&, Eigen::Vector3d* wi, double* scale, double* tmax) {
                 *wi = dir;
                 *scale = 1;
                 *tmax = std::numeric_limits<float>::infinity();
               });
}

void Tracer::ShadeEnvironment(const ViewGeometry& v, const std::vector<Eigen::Vector3d>& to_light,
                              const std::vector<Eigen::Vector3f>& irradiance, float* rgb) const {
  if (to_light.size() != irradiance.size())
    throw RuntimeError("ShadeEnvironment: one irradiance per direction is needed");
  for (size_t i = 0; i < to_light.size(); ++i)
    if (irradiance[i].maxCoeff() > 0) ShadeDirectional(v, to_light[i], irradiance[i], rgb);
}

void Tracer::AddBackground(const ViewGeometry& v, const Eigen::Vector3f& radiance, float* rgb,
                           const BacklightPlate* plate) const {
  for (size_t p = 0; p < v.alpha.size(); ++p)
    for (int k = 0; k < 3; ++k) rgb[3 * p + k] += (1.f - v.alpha[p]) * radiance[k];
  if (!plate) {
    AddEscapes(v, rgb, [&](const Eigen::Vector3d&, const Eigen::Vector3d&) { return radiance; });
    return;
  }
  // The plate's plane in the camera frame, z = depth, framed by the image's borders.
  const double depth = (v.cam_from_acq * Eigen::Vector3d::Zero()).z() + plate->distance_m;
  const Eigen::Matrix3d rot = v.cam_from_acq.RotationMatrix();
  AddEscapes(v, rgb, [&](const Eigen::Vector3d& o, const Eigen::Vector3d& d) {
    const Eigen::Vector3d oc = v.cam_from_acq * o, dc = rot * d;
    if (dc.z() <= 0 || oc.z() >= depth) return plate->room_radiance;
    const Eigen::Vector3d q = oc + (depth - oc.z()) / dc.z() * dc;
    Eigen::Vector2d uv;
    if (!v.camera.Project(q, &uv) || uv.x() < -0.5 || uv.y() < -0.5 || uv.x() > v.width - 0.5 ||
        uv.y() > v.height - 0.5)
      return plate->room_radiance;
    return radiance;
  });
}

bool Tracer::Occluded(const Eigen::Vector3d& from, const Eigen::Vector3d& to) const {
  const Eigen::Vector3d d = to - from;
  const double len = d.norm();
  if (len <= 0) return false;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay ray = MakeRay(from, d / len, float(len)).ray;
  rtcOccluded1(impl_->scene, &ctx, &ray);
  return ray.tfar < 0;
}

}  // namespace srf::sim
