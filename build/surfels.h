#pragma once
// Surfels on the hull's surface: positions, normals, tangent frames stored as
// modified Rodrigues parameters (core/surfels.h), radii that close the surface, and reference
// colours from the images.
//
// Sampling. Every triangle of the hull mesh is cut into n^2 congruent sub-triangles (n the
// smallest with the longest edge / n <= delta = spacing / 3) whose centroids are dense samples,
// each carrying the mesh's interpolated normal. Samples are binned into a grid of cells of side
// `spacing`; each occupied cell gives one surfel, at the dense sample nearest to the cell's mean
// (so every surfel lies on the hull), with the normalized mean normal of the cell's samples. Its
// radius is `overlap` times the largest distance to a sample of its cell plus delta: every
// surface point is within delta of a sample and every sample within the radius of its surfel,
// so the balls of the surfels cover the hull; the overlap (1.25 by default) closes the wedges
// that flat discs leave where the hull bends between neighbours, so a ray crossing the hull
// meets a disc. For a target count the spacing is adjusted (a few secant steps on
// count ~ spacing^-2); the count reached is reported, within a few percent of the target.
//
// Orientation: the frame R0 = (u0, v0, n0) with (u0, v0) from core TangentFrame(n0), stored as
// MRPs (|sigma| <= 1 for every normal, the downward ones included).
//
// Colour: the mean over the lamps of each view's images, averaged over the views that see the
// surfel (facing the camera, and within the tolerance of the view's visibility depth at its
// pixel), weighted by the cosine to the camera; then exposed so that the 99th percentile of
// the surfels' luminance is 0.8 and sRGB-encoded to 8 bits.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "build/hull.h"
#include "core/camera.h"
#include "core/geometry.h"
#include "core/image.h"
#include "core/surfels.h"

namespace srf::build {

struct SurfelOptions {
  int64_t surfels = 0;    // target count; 0: use spacing
  double spacing = 0;     // metres between surfels; 0: the hull's finest cell
  double overlap = 1.25;  // radius factor over the exact cover of the surfel's grid cell
  template <typename V>
  void Visit(V&& v) {
    v("surfels", surfels, "surfels: target count (0: use --spacing)");
    v("spacing", spacing, "surfels: spacing in metres (0: the hull's finest cell)");
    v("overlap", overlap, "surfels: radius factor over the exact cover of each grid cell (>= 1)");
  }
  std::string Check() const;
};

struct SurfelStats {
  double spacing = 0;  // used
  int64_t samples = 0;
  double mean_radius = 0, max_radius = 0;
  double seconds = 0;
};

// Surfels at the given spacing (metres) on the mesh; colours grey until SurfelColourer.
// normals (optional) gets the unit normals the frames were built from, before MRP storage.
SurfelSet SampleSurfels(const TriangleMeshF& mesh, double spacing, double overlap = 1.25,
                        SurfelStats* stats = nullptr, Eigen::Matrix3Xd* normals = nullptr);
// At options.surfels (adjusting the spacing) or at options.spacing, else at default_spacing.
SurfelSet SurfelsOnHull(const TriangleMeshF& mesh, const SurfelOptions& options,
                        double default_spacing, SurfelStats* stats = nullptr);

// Reference colours, one view at a time.
class SurfelColourer {
 public:
  explicit SurfelColourer(const SurfelSet& surfels);
  // mean_rgb: the mean over the view's lamps (RGB); depth: the view's visibility map.
  void AddView(const CameraIntrinsics& camera, const Rigid3d& cam_from_acq, const Image& mean_rgb,
               const Image& depth);
  // Writes the colours (surfels no view saw stay mid grey) and returns how many had a view.
  int64_t Apply(SurfelSet* surfels) const;

 private:
  const SurfelSet& surfels_;
  std::vector<double> sum_;  // 3 per surfel
  std::vector<double> weight_;
};

}  // namespace srf::build
