#pragma once
// The simulator's truth for a deformed frame: the scene warped by
// a core/warp.h warp, each surface point's original material evaluated in the frame rotated by
// the rigid rotation L the paper derives from the warp (eqs. 7-10), here from the exact Jacobian
// (core/shading_frame.h: the same construction the renderer applies to central differences).
//
//   const Warp warp = LoadWarpStack("wave.yaml").At(t);
//   const SurfaceMap map = WarpSurfaceMap(warp);
//   const Tracer tracer(scene, options, &map);   // traces p* = warp(p0), shades f(p0; L l, L v)

#include "core/image.h"
#include "core/warp.h"
#include "sim/sim_world.h"
#include "sim/tracer.h"

namespace srf::sim {

// The warp is copied into the map. The rest frame at a hit is (t0, n0 x t0, n0), t0 the
// material's tangent, so the anisotropic lobes turn with the surface as the paper intends.
SurfaceMap WarpSurfaceMap(const Warp& warp);

// The truth of view (camera, table step) of the warped scene under lamp direction j (as
// SimWorld::RenderView, whose camera, lamps and backdrop it uses): the warp acts in the acq
// frame. Traces the warped geometry anew on each call (truth: correctness over cost).
Image RenderWarpedView(const SimWorld& world, const Warp& warp, int camera, int step,
                       int lamp_direction, Image* alpha = nullptr);

}  // namespace srf::sim
