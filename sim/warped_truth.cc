#include "sim/warped_truth.h"

#include <memory>

#include "core/shading_frame.h"

namespace srf::sim {

SurfaceMap WarpSurfaceMap(const Warp& warp) {
  auto w = std::make_shared<const Warp>(warp);
  SurfaceMap map;
  map.point = [w](const Eigen::Vector3d& p0) { return w->Evaluate(p0); };
  map.rotation = [w](const Eigen::Vector3d& p0, const Eigen::Vector3d& n0,
                     const Eigen::Vector3d& t0) {
    Eigen::Matrix3d r0;
    r0 << t0, n0.cross(t0), n0;
    Eigen::Matrix3d acq_from_object;
    // Every fall-back of ShadingRotationFromJacobian still yields a rotation (never NaN). Eqs.
    // 8–9 as printed, on the material's own tangent frame (core/shading_frame.h).
    ShadingRotationFromJacobian(w->Jacobian(p0), r0, &acq_from_object,
                                FrameConstruction::kBisector);
    return acq_from_object;
  };
  return map;
}

Image RenderWarpedView(const SimWorld& world, const Warp& warp, int camera, int step,
                       int lamp_direction, Image* alpha) {
  const WorldSnapshot s = world.ViewSnapshot(camera, step, lamp_direction);
  const SurfaceMap map = WarpSurfaceMap(warp);
  const Tracer tracer(world.scene(), world.tracer().options(), &map);
  const CameraIntrinsics& in = world.true_rig().cameras.at(camera).intrinsics;
  ViewGeometry view;
  tracer.TraceView(in, world.CamFromAcq(camera, s.table_deg), &view);
  Image img(in.width, in.height, 3);
  for (size_t j = 0; j < s.lamps_on.size(); ++j)
    if (s.lamps_on[j])
      tracer.ShadeLamp(view, world.LampInAcq(int(j), s.arm_deg, s.table_deg),
                       world.scene().lamp_intensity, img.data.data());
  tracer.AddBackground(view, world.scene().backdrop_radiance, img.data.data());
  if (alpha) {
    *alpha = Image(in.width, in.height, 1);
    alpha->data = view.alpha;
  }
  return img;
}

}  // namespace srf::sim
