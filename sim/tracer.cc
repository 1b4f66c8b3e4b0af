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
  // Triangles: the undeformed vertices and normals in acq (p0, n0) and the indices.
  std::vector<float> p0, n0;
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
bool IntersectLocal(ShapeKind kind, const Eigen::Vector3d& e, const Eigen::Vector3d& o,
                    const Eigen::Vector3d& d, double tmin, double tmax, double* t_hit) {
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

Eigen::Vector3d NormalLocal(ShapeKind kind, const Eigen::Vector3d& e, const Eigen::Vector3d& p) {
  switch (kind) {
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
  return IntersectLocal(g.shape->kind, g.shape->size, o, d, tmin, tmax, t);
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
    const Eigen::Vector3d n = g.acq_from_shape_rot * NormalLocal(g.shape->kind, g.shape->size,
                                                                 g.shape_from_acq * (o + t * d));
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
        acc[i] = g->acq_from_shape_rot * NormalLocal(g->shape->kind, g->shape->size, pts[i]);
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
  material.assign(n, -1);
  for (auto* v : {&px, &py, &pz, &gx, &gy, &gz, &nx, &ny, &nz, &tx, &ty, &tz, &ar, &ag, &ab})
    v->assign(n, 0.f);
  alpha.assign(size_t(w) * h, 0.f);
}

Tracer::Tracer(const Scene& scene, TracerOptions options, const SurfaceMap* warp)
    : scene_(scene), options_(options), impl_(std::make_unique<Impl>()) {
  if (options_.samples_per_pixel < 1 || options_.samples_per_pixel > 1024)
    throw RuntimeError("samples_per_pixel must be in 1..1024");
  if (warp && (!warp->point || !warp->rotation))
    throw RuntimeError("a SurfaceMap needs both its point and rotation functions");
  impl_->warp = warp;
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

void Tracer::TraceView(const CameraIntrinsics& camera, const Rigid3d& cam_from_acq,
                       ViewGeometry* view) const {
  const int w = camera.width, h = camera.height, spp = options_.samples_per_pixel;
  view->Resize(w, h, spp);
  const Rigid3d acq_from_cam = cam_from_acq.Inverse();
  const Eigen::Vector3d center = acq_from_cam.translation;
  view->camera_center_in_acq = center;
  const Eigen::Matrix3d rot = acq_from_cam.RotationMatrix();
  const Impl& impl = *impl_;
  const auto rays = impl_->RaysFor(camera, spp);
  ParallelFor(h, [&](int64_t y) {
    RTCIntersectContext ctx;
    for (int x = 0; x < w; ++x) {
      int hits = 0;
      for (int s = 0; s < spp; ++s) {
        const size_t i = (size_t(y) * w + x) * spp + s;
        const Eigen::Vector3d d =
            (rot * Eigen::Vector3d(rays->x[i], rays->y[i], rays->z[i])).normalized();
        RTCRayHit rh;
        rh.ray.org_x = float(center.x());
        rh.ray.org_y = float(center.y());
        rh.ray.org_z = float(center.z());
        rh.ray.dir_x = float(d.x());
        rh.ray.dir_y = float(d.y());
        rh.ray.dir_z = float(d.z());
        rh.ray.tnear = 0.f;
        rh.ray.tfar = std::numeric_limits<float>::infinity();
        rh.ray.mask = 0xFFFFFFFFu;
        rh.ray.flags = 0;
        rh.ray.time = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        rtcInitIntersectContext(&ctx);
        rtcIntersect1(impl.scene, &ctx, &rh);
        if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
        const Geom& g = *impl.geoms[rh.hit.geomID];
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
        } else {
          n0 = geo;  // the user geometry's Ng is the analytic normal
          // Refine the hit in double: Embree's tfar is a float.
          double th;
          if (IntersectGeom(g, o, dir, 0.0, kInf, &th)) {
            p0 = o + th * dir;
            n0 = g.acq_from_shape_rot *
                 NormalLocal(g.shape->kind, g.shape->size, g.shape_from_acq * p0);
          }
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
        const Eigen::Vector3d wo = (center - p).normalized();
        if (geo.dot(wo) < 0) geo = -geo;
        if (n.dot(geo) < 0) n = -n;  // meshes with the other winding
        const Eigen::Vector3f albedo = m.diffuse.Eval(p_part);
        view->material[i] = g.material_index;
        view->px[i] = float(p.x()), view->py[i] = float(p.y()), view->pz[i] = float(p.z());
        view->gx[i] = float(geo.x()), view->gy[i] = float(geo.y()), view->gz[i] = float(geo.z());
        view->nx[i] = float(n.x()), view->ny[i] = float(n.y()), view->nz[i] = float(n.z());
        view->tx[i] = float(t.x()), view->ty[i] = float(t.y()), view->tz[i] = float(t.z());
        view->ar[i] = albedo.x(), view->ag[i] = albedo.y(), view->ab[i] = albedo.z();
        ++hits;
      }
      view->alpha[size_t(y) * w + x] = float(hits) / spp;
    }
  });
}

namespace {

// One light's contribution to every sample of a view. light(p, &wi, &scale, &tmax) gives the
// unit direction to the light, the irradiance factor per unit intensity at normal incidence
// (1/d^2, or 1), and how far the shadow ray goes.
template <typename Light>
void ShadeSamples(const Tracer::Impl& impl, const Scene& scene, const ViewGeometry& v, double eps,
                  const Eigen::Vector3f& intensity, float* rgb, Light&& light) {
  const Eigen::Vector3d c = v.camera_center_in_acq;
  const float inv_spp = 1.f / v.spp;
  ParallelFor(v.height, [&](int64_t y) {
    RTCIntersectContext ctx;
    for (int x = 0; x < v.width; ++x) {
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      for (int s = 0; s < v.spp; ++s) {
        const size_t i = (size_t(y) * v.width + x) * v.spp + s;
        const int mi = v.material[i];
        if (mi < 0) continue;
        const Eigen::Vector3d p(v.px[i], v.py[i], v.pz[i]);
        const Eigen::Vector3d n(v.nx[i], v.ny[i], v.nz[i]);
        Eigen::Vector3d wi;
        double scale, tmax;
        light(p, &wi, &scale, &tmax);
        const double ci = n.dot(wi);
        if (ci <= 0) continue;
        const Eigen::Vector3d g(v.gx[i], v.gy[i], v.gz[i]);
        const Eigen::Vector3d org = p + (g.dot(wi) >= 0 ? eps : -eps) * g;
        RTCRay ray;
        ray.org_x = float(org.x());
        ray.org_y = float(org.y());
        ray.org_z = float(org.z());
        ray.dir_x = float(wi.x());
        ray.dir_y = float(wi.y());
        ray.dir_z = float(wi.z());
        ray.tnear = 0.f;
        ray.tfar = float(tmax);
        ray.mask = 0xFFFFFFFFu;
        ray.flags = 0;
        ray.time = 0;
        rtcInitIntersectContext(&ctx);
        rtcOccluded1(impl.scene, &ctx, &ray);
        if (ray.tfar < 0) continue;
        const Eigen::Vector3d t(v.tx[i], v.ty[i], v.tz[i]);
        const Eigen::Vector3d b = n.cross(t);
        const Eigen::Vector3d wo = (c - p).normalized();
        const Eigen::Vector3d wi_l(wi.dot(t), wi.dot(b), ci);
        const Eigen::Vector3d wo_l(wo.dot(t), wo.dot(b), wo.dot(n));
        const Eigen::Vector3f f =
            EvalBrdf(scene.materials[mi], Eigen::Vector3f(v.ar[i], v.ag[i], v.ab[i]), wi_l, wo_l);
        sum += f.cwiseProduct(intensity) * float(ci * scale);
      }
      float* out = rgb + 3 * (size_t(y) * v.width + x);
      for (int k = 0; k < 3; ++k) out[k] += sum[k] * inv_spp;
    }
  });
}

}  // namespace

void Tracer::ShadeLamp(const ViewGeometry& v, const Eigen::Vector3d& lamp,
                       const Eigen::Vector3f& intensity, float* rgb) const {
  ShadeSamples(*impl_, scene_, v, options_.shadow_offset_m, intensity, rgb,
               [&](const Eigen::Vector3d& p, Eigen::Vector3d* wi, double* scale, double* tmax) {
                 *wi = lamp - p;
                 const double d2 = wi->squaredNorm(), d = std::sqrt(d2);
                 *wi /= d;
                 *scale = 1 / d2;
                 *tmax = d * (1 - 1e-6);
               });
}

void Tracer::ShadeDirectional(const ViewGeometry& v, const Eigen::Vector3d& to_light,
                              const Eigen::Vector3f& irradiance, float* rgb) const {
  const Eigen::Vector3d dir = to_light.normalized();
  ShadeSamples(*impl_, scene_, v, options_.shadow_offset_m, irradiance, rgb,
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

void Tracer::AddBackground(const ViewGeometry& v, const Eigen::Vector3f& radiance,
                           float* rgb) const {
  for (size_t p = 0; p < v.alpha.size(); ++p)
    for (int k = 0; k < 3; ++k) rgb[3 * p + k] += (1.f - v.alpha[p]) * radiance[k];
}

bool Tracer::Occluded(const Eigen::Vector3d& from, const Eigen::Vector3d& to) const {
  const Eigen::Vector3d d = to - from;
  const double len = d.norm();
  if (len <= 0) return false;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay ray;
  ray.org_x = float(from.x());
  ray.org_y = float(from.y());
  ray.org_z = float(from.z());
  ray.dir_x = float(d.x() / len);
  ray.dir_y = float(d.y() / len);
  ray.dir_z = float(d.z() / len);
  ray.tnear = 0.f;
  ray.tfar = float(len);
  ray.mask = 0xFFFFFFFFu;
  ray.flags = 0;
  ray.time = 0;
  rtcOccluded1(impl_->scene, &ctx, &ray);
  return ray.tfar < 0;
}

}  // namespace srf::sim
